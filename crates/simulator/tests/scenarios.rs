//! The shipped scenarios load and run; ground truth, determinism and scenario-file errors.

use std::path::PathBuf;

use reflex_app::AppError;
use reflex_sim::events::write_jsonl;
use reflex_sim::{Event, Scenario, SimOptions, Simulation};

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name)
}

/// Small, slow cameras: the run is about the clock and ground truth, not pixels.
fn quick(duration: Option<f64>) -> SimOptions {
    SimOptions {
        duration,
        camera_size: Some((96, 80)),
        max_camera_rate_hz: Some(5.0),
        ..Default::default()
    }
}

#[test]
fn the_four_scenarios_load_and_run() {
    for name in [
        "bin_picking.ron",
        "drone_flyover.ron",
        "two_cameras.ron",
        "quiet_cell.ron",
    ] {
        let mut sim = Simulation::open_with(&scenario(name), &quick(Some(1.0)))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let summary = sim.run_to_end().unwrap();
        assert_eq!(summary.steps, 100, "{name}");
        assert!((summary.simulated_time - 1.0).abs() < 1e-9);
        for c in &summary.cameras {
            // At the first step, then every 0.2 s up to 1.0 s.
            assert_eq!(c.frames, 6, "{name}: camera {} at 5 Hz for 1 s", c.name);
        }
        let events = sim.drain_events();
        assert!(matches!(events.first(), Some(Event::Started { .. })));
        assert!(matches!(events.last(), Some(Event::Finished { .. })));
        // The robot moved.
        assert!(
            sim.joint_positions().iter().any(|q| q.abs() > 1e-3),
            "{name}"
        );
    }
}

#[test]
fn bin_picking_without_a_controller_records_a_contact() {
    let options = SimOptions {
        capture: false,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let agv = &summary.obstacles[0];
    assert_eq!(agv.name, "agv_box");
    assert!(agv.contacts >= 1, "{agv:?}");
    assert_eq!(agv.min_distance, Some(0.0));
    let t = agv.first_contact.unwrap();
    assert!(t > 3.0 && t < 9.0, "contact mid-cycle, at {t} s");
    assert!(summary.waypoints_reached >= 5, "the task ran: {summary:?}");
    let events = sim.drain_events();
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::ContactBegan { obstacle, .. } if obstacle == "agv_box"))
    );
}

#[test]
fn quiet_cell_records_no_contact() {
    let options = SimOptions {
        capture: false,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&scenario("quiet_cell.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    assert!(summary.obstacles.is_empty());
    assert_eq!(summary.contacts, 0);
    assert!(summary.waypoints_reached >= 5);
}

#[test]
fn the_drone_hits_the_blind_arm_and_the_kinect_sees_it() {
    let mut sim = Simulation::open_with(&scenario("drone_flyover.ron"), &quick(Some(6.0))).unwrap();
    let summary = sim.run_to_end().unwrap();
    let drone = &summary.obstacles[0];
    // Its flight line crosses the space the arm sweeps over the bin: without a controller the
    // drone meets the arm.
    assert!(drone.contacts >= 1, "{drone:?}");
    assert!(summary.cameras[0].frames_with_obstacle > 0, "{summary:?}");
}

fn log_bytes(seed: Option<u64>) -> (Vec<u8>, String) {
    let options = SimOptions {
        seed,
        duration: Some(0.5),
        camera_size: Some((128, 106)),
        max_camera_rate_hz: Some(10.0),
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&scenario("bin_picking.ron"), &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let mut bytes = Vec::new();
    write_jsonl(&sim.drain_events(), &mut bytes).unwrap();
    (bytes, serde_json::to_string(&summary).unwrap())
}

#[test]
fn same_seed_same_event_log_bytes_other_seed_other_noise() {
    let (a, sa) = log_bytes(None);
    let (b, sb) = log_bytes(None);
    assert_eq!(a, b, "the same scenario and seed give the same log");
    assert_eq!(sa, sb);
    let (c, _) = log_bytes(Some(12345));
    assert_ne!(a, c, "another seed gives other noise");
    let text = String::from_utf8(a).unwrap();
    assert!(
        text.lines()
            .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
    );
    assert!(text.contains("\"event\":\"frame\""));
    // Frames differ by their digests only (the noise), not by timing.
    let frames = |s: &str| -> Vec<String> {
        s.lines()
            .filter(|l| l.contains("\"frame\""))
            .map(|l| l.split("\"digest\"").next().unwrap().to_string())
            .collect()
    };
    let other = String::from_utf8(c).unwrap();
    assert_eq!(frames(&text).len(), frames(&other).len());
}

#[test]
fn two_cameras_the_obstacle_is_seen_by_only_one_at_times() {
    let options = SimOptions {
        camera_size: Some((128, 96)),
        max_camera_rate_hz: Some(10.0),
        ..Default::default()
    };
    let mut sim = Simulation::open_with(&scenario("two_cameras.ron"), &options).unwrap();
    sim.run_to_end().unwrap();
    let mut by_time: std::collections::BTreeMap<u64, [Option<usize>; 2]> = Default::default();
    for e in sim.drain_events() {
        if let Event::Frame {
            t,
            camera,
            obstacle_pixels,
            ..
        } = e
        {
            let slot = if camera == "kinect" { 0 } else { 1 };
            by_time.entry((t * 1000.0).round() as u64).or_default()[slot] = Some(obstacle_pixels);
        }
    }
    let both: Vec<[usize; 2]> = by_time
        .values()
        .filter_map(|v| Some([v[0]?, v[1]?]))
        .collect();
    assert!(both.len() > 50, "frames at the same times: {}", both.len());
    assert!(both.iter().any(|[k, o]| *k > 0 && *o == 0), "kinect only");
    assert!(both.iter().any(|[k, o]| *k > 0 && *o > 0), "both");
}

fn parse_err(text: &str) -> AppError {
    Scenario::parse(text, "test.ron").unwrap_err()
}

fn minimal() -> String {
    std::fs::read_to_string(scenario("quiet_cell.ron")).unwrap()
}

#[test]
fn unknown_fields_are_errors_with_line_column_field_and_hint() {
    let text = minimal().replace(
        "rate_hz: 30.0,",
        "rate_hz: 30.0,\n            frame_rate: 30.0,",
    );
    let e = parse_err(&text);
    let line = text.lines().position(|l| l.contains("frame_rate")).unwrap() + 1;
    match &e {
        AppError::Syntax {
            file,
            line: l,
            column,
            field,
            hint,
            ..
        } => {
            assert_eq!(file, "test.ron");
            assert_eq!(*l, line);
            assert_eq!(*column, 13);
            assert_eq!(field.as_deref(), Some("frame_rate"));
            assert!(hint.contains("`rate_hz`"), "{hint}");
        }
        other => panic!("{other}"),
    }
    let msg = e.to_string();
    assert!(
        msg.starts_with(&format!("test.ron:{line}:13: unknown field `frame_rate`")),
        "{msg}"
    );
}

#[test]
fn wrong_types_name_the_field() {
    let text = minimal().replace("time_step: 0.01", "time_step: \"fast\"");
    let e = parse_err(&text);
    let line = text.lines().position(|l| l.contains("\"fast\"")).unwrap() + 1;
    match &e {
        AppError::Syntax { line: l, field, .. } => {
            assert_eq!(*l, line);
            assert_eq!(field.as_deref(), Some("time_step"));
        }
        other => panic!("{other}"),
    }
    let text = minimal().replace("noise: KinectV2(),", "noise: Kinect(),");
    let msg = parse_err(&text).to_string();
    assert!(
        msg.contains("unknown variant `Kinect`") && msg.contains("`KinectV2`"),
        "{msg}"
    );
    assert!(msg.contains("(field 'noise')"), "{msg}");
}

#[test]
fn missing_fields_and_bad_values_are_named() {
    let text = minimal().replace("rate_hz: 30.0,", "");
    let msg = parse_err(&text).to_string();
    assert!(
        msg.contains("missing field `rate_hz`") && msg.contains("hint:"),
        "{msg}"
    );
    let text = minimal().replace("time_step: 0.01", "time_step: -0.01");
    let msg = parse_err(&text).to_string();
    assert!(
        msg.contains("simulation.time_step") && msg.contains("positive"),
        "{msg}"
    );
    let text = minimal().replace("velocity_scale: 0.3", "velocity_scale: 3.0");
    let msg = parse_err(&text).to_string();
    assert!(msg.contains("task.velocity_scale"), "{msg}");
    let text = minimal().replace("(name: \"table\"", "(name: \"floor\"");
    let msg = parse_err(&text).to_string();
    assert!(
        msg.contains("scene[1] 'floor'") && msg.contains("unique"),
        "{msg}"
    );
}

#[test]
fn missing_files_say_what_and_where_they_were_looked_for() {
    let e = Scenario::load(&scenario("no_such.ron")).unwrap_err();
    assert!(e.to_string().contains("no_such.ron"), "{e}");
    let dir = std::env::temp_dir().join(format!("reflex-app-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad_urdf.ron");
    std::fs::write(
        &file,
        minimal().replace("assets/robots/reflex_arm6.urdf", "assets/robots/nope.urdf"),
    )
    .unwrap();
    let e = Simulation::open(&file).unwrap_err().to_string();
    assert!(
        e.contains("robot.urdf") && e.contains("nope.urdf") && e.contains("searched"),
        "{e}"
    );
    // Waypoints of the wrong length name the waypoint and the joints.
    std::fs::write(
        &file,
        minimal()
            .replace(
                "assets/robots",
                &format!("{}/../../assets/robots", env!("CARGO_MANIFEST_DIR")),
            )
            .replace("[28.6, 60.7, -11.3, 0.0, 40.6, 0.0]", "[28.6, 60.7]"),
    )
    .unwrap();
    let e = Simulation::open(&file).unwrap_err().to_string();
    assert!(e.contains("'pick'") && e.contains("joint_1"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_camera_faster_than_the_time_step_is_refused() {
    // rate_hz: 1e9 used to run silently at the step rate (100 Hz here).
    let text = minimal().replace("rate_hz: 30.0,", "rate_hz: 1e9,");
    let msg = parse_err(&text).to_string();
    assert!(
        msg.contains("rate_hz") && msg.contains("faster than the simulation's time step"),
        "{msg}"
    );
    assert!(msg.contains("at most 100 Hz"), "{msg}");
    // The step's own rate is allowed.
    let text = minimal().replace("rate_hz: 30.0,", "rate_hz: 100.0,");
    assert!(Scenario::parse(&text, "test.ron").is_ok());
}
