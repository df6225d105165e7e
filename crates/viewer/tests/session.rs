//! The viewer's model without a window: stepping, the classified cloud, the closest pair, the
//! planned path, and the replay of a run folder (matching, diverging, bad folders).

use std::path::{Path, PathBuf};

use reflex_sim::events::{LabelKind, write_jsonl};
use reflex_sim::{SimOptions, Simulation};
use reflex_viewer::session::classify::PointClass;
use reflex_viewer::session::replay::RunFolder;
use reflex_viewer::{Session, Source, ViewerError};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(name: &str) -> PathBuf {
    repo().join("scenarios").join(format!("{name}.ron"))
}

fn quick() -> SimOptions {
    SimOptions {
        react: true,
        camera_size: Some((128, 106)),
        ..Default::default()
    }
}

/// Steps until a camera's newest frame has at least `pixels` obstacle pixels (ground truth).
fn step_until_obstacle_seen(session: &mut Session, pixels: usize) -> bool {
    while session.step().unwrap() {
        let world = session.sim().world();
        let obstacle: Vec<u16> = world
            .labels()
            .iter()
            .filter(|l| l.kind == LabelKind::Obstacle)
            .map(|l| l.id)
            .collect();
        for i in 0..world.camera_count() {
            if let Some((frame, _)) = world.camera_frame(i) {
                let n = frame.labels.iter().filter(|l| obstacle.contains(l)).count();
                if n >= pixels {
                    return true;
                }
            }
        }
    }
    false
}

#[test]
fn obstacle_points_are_the_controllers_and_the_other_classes_mostly_the_truth() {
    let mut s = Session::open(&Source::Scenario(scenario("bin_picking")), &quick()).unwrap();
    assert!(
        step_until_obstacle_seen(&mut s, 150),
        "the AGV's box is never seen"
    );
    // The points drawn as obstacle points are exactly those the controller measured.
    let controller = s.sim().controller().unwrap();
    for (camera, cloud) in s.clouds().iter().enumerate() {
        let mut ours: Vec<[u32; 3]> = cloud
            .iter()
            .filter(|p| p.class == PointClass::Obstacle)
            .map(|p| p.position.map(f32::to_bits))
            .collect();
        let mut theirs: Vec<[u32; 3]> = controller
            .reactor()
            .obstacle_points(camera)
            .iter()
            .map(|p| p.map(f32::to_bits))
            .collect();
        ours.sort_unstable();
        theirs.sort_unstable();
        assert!(!theirs.is_empty());
        assert_eq!(ours, theirs, "camera {camera}");
    }
    let mut total = [0usize; 4];
    let mut agree = [0usize; 4];
    for cloud in s.clouds() {
        for p in cloud {
            total[p.class as usize] += 1;
            if p.truth == Some(p.class) {
                agree[p.class as usize] += 1;
            }
        }
    }
    // Most points the robot filter drops hit the robot, most the static filter drops hit the
    // static scene, and most obstacle points hit the obstacle (not all: in this frame about a
    // third of them hit the static scene yet pass both filters; the pipeline's doing, shown
    // as it is).
    for (class, share) in [
        (PointClass::Robot, 0.8),
        (PointClass::Static, 0.8),
        (PointClass::Obstacle, 0.5),
    ] {
        let (n, a) = (total[class as usize], agree[class as usize]);
        assert!(n > 0, "no {class:?} points: {total:?}");
        assert!(
            a as f64 >= share * n as f64,
            "{class:?}: {a} of {n} agree with the ground truth"
        );
    }
}

#[test]
fn history_records_every_step_with_the_closest_pair_and_the_path() {
    let mut s = Session::open(&Source::Scenario(scenario("bin_picking")), &quick()).unwrap();
    assert_eq!(s.history().len(), 1);
    let dynamics = s.sim().world().render_scene().dynamics().len();
    assert!(step_until_obstacle_seen(&mut s, 150));
    for _ in 0..30 {
        s.step().unwrap();
    }
    let steps = s.sim().world().steps() as usize;
    assert_eq!(s.history().len(), steps + 1);
    let last = s.history().last().unwrap();
    assert!((last.t - s.sim().time()).abs() < 1e-12);
    assert_eq!(last.bodies.len(), dynamics);
    assert_eq!(last.path.len(), 101, "the path ahead has its samples");
    // The closest pair: the robot point is on the named body, at the measured distance
    // from the obstacle point (the controller measures against the same surfaces, padded
    // by at most a few centimetres).
    let pair = s
        .history()
        .iter()
        .rev()
        .find_map(|r| r.closest.clone())
        .expect("a closest pair once the obstacle is seen");
    let d = ((pair.robot[0] - pair.obstacle[0]).powi(2)
        + (pair.robot[1] - pair.obstacle[1]).powi(2)
        + (pair.robot[2] - pair.obstacle[2]).powi(2))
    .sqrt() as f64;
    assert!(
        (d - pair.distance).abs() < 0.05,
        "drawn pair {d:.3} m, measured {:.3} m ({})",
        pair.distance,
        pair.link
    );
}

/// A run folder as `reflex run --out` writes its two documents the replay reads.
fn write_run(dir: &Path, path: &Path, options: &SimOptions) {
    let mut sim = Simulation::open_with(path, options).unwrap();
    let mut events = sim.drain_events();
    while !sim.is_finished() {
        sim.step().unwrap();
        events.extend(sim.drain_events());
    }
    let summary = sim.summary();
    std::fs::create_dir_all(dir).unwrap();
    let mut out = Vec::new();
    write_jsonl(&events, &mut out).unwrap();
    std::fs::write(dir.join("events.jsonl"), out).unwrap();
    let cameras: Vec<_> = summary
        .cameras
        .iter()
        .map(|c| serde_json::json!({"name": c.name, "width": c.width, "height": c.height}))
        .collect();
    let doc = serde_json::json!({
        "schema": "reflex.run.summary",
        "version": 1,
        "scenario": summary.scenario,
        "seed": summary.seed,
        "cameras": cameras,
        "control": if summary.control.is_some() { serde_json::json!({}) } else { serde_json::Value::Null },
    });
    std::fs::write(dir.join("summary.json"), doc.to_string()).unwrap();
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("reflex-viewer-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn a_replay_matches_its_recording_line_for_line() {
    let options = SimOptions {
        duration: Some(0.6),
        seed: Some(7),
        ..quick()
    };
    let dir = temp("replay");
    write_run(&dir, &scenario("bin_picking"), &options);
    let folder = RunFolder::open(&dir, Some(&scenario("bin_picking"))).unwrap();
    assert_eq!(folder.options.seed, Some(7));
    assert_eq!(folder.options.camera_size, Some((128, 106)));
    assert!(folder.options.react);
    let mut s = Session::open_run(&dir, Some(&scenario("bin_picking"))).unwrap();
    while s.step().unwrap() {}
    let (_, check) = s.replay().unwrap();
    assert_eq!(check.divergence(), None);
    assert_eq!(check.matched(), check.recorded());
    assert!(check.recorded() > 10);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_changed_recording_is_found_at_its_line() {
    let options = SimOptions {
        duration: Some(0.6),
        ..quick()
    };
    let dir = temp("tampered");
    write_run(&dir, &scenario("bin_picking"), &options);
    let path = dir.join("events.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let k = lines.iter().position(|l| l.contains("\"digest\"")).unwrap();
    // Another digest for the first frame: the replay must notice at that line.
    let at = lines[k].find("\"digest\":\"").unwrap() + 10;
    let c = if &lines[k][at..at + 1] == "0" {
        "1"
    } else {
        "0"
    };
    lines[k].replace_range(at..at + 1, c);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    let mut s = Session::open_run(&dir, Some(&scenario("bin_picking"))).unwrap();
    while s.step().unwrap() {}
    let d = s
        .replay()
        .unwrap()
        .1
        .divergence()
        .cloned()
        .expect("a divergence");
    assert_eq!(d.line, k + 1);
    assert_eq!(d.recorded.as_deref(), Some(lines[k].as_str()));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_sources_give_clear_errors() {
    let missing = Source::from_path(Path::new("/no/such/place.ron")).unwrap_err();
    assert!(
        missing.to_string().contains("no such file or folder"),
        "{missing}"
    );

    let empty = temp("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = RunFolder::open(&empty, None).unwrap_err();
    assert!(matches!(e, ViewerError::Input(_)));
    assert!(e.to_string().contains("not a run folder"), "{e}");

    std::fs::write(empty.join("summary.json"), "{\"schema\": \"other\"}").unwrap();
    std::fs::write(empty.join("events.jsonl"), "").unwrap();
    let e = RunFolder::open(&empty, None).unwrap_err().to_string();
    assert!(e.contains("reflex.run.summary"), "{e}");

    std::fs::write(
        empty.join("summary.json"),
        "{\"schema\": \"reflex.run.summary\", \"scenario\": \"no_such_cell\", \"seed\": 1}",
    )
    .unwrap();
    std::fs::write(empty.join("events.jsonl"), "{\"event\":\"started\"}\n").unwrap();
    let e = RunFolder::open(&empty, None).unwrap_err().to_string();
    assert!(
        e.contains("no_such_cell") && e.contains("--scenario"),
        "{e}"
    );
    // The wrong scenario for the run is refused, not replayed.
    let e = RunFolder::open(&empty, Some(&scenario("quiet_cell")))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no_such_cell") && e.contains("quiet_cell"),
        "{e}"
    );
    std::fs::remove_dir_all(&empty).ok();

    let bad = temp("bad.ron");
    std::fs::write(&bad, "(name: \"x\",").unwrap();
    assert!(Session::open(&Source::Scenario(bad.clone()), &quick()).is_err());
    std::fs::remove_file(&bad).ok();
}

#[test]
fn every_shipped_scenario_opens_and_its_bodies_tessellate() {
    for entry in std::fs::read_dir(repo().join("scenarios")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("ron") {
            continue;
        }
        let s = Session::open(&Source::Scenario(path.clone()), &quick())
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let meshes = reflex_viewer::meshes(&s).unwrap();
        let scene = s.sim().world().render_scene();
        assert_eq!(meshes.len(), scene.statics().len() + scene.dynamics().len());
        assert!(
            meshes.iter().all(|m| !m.is_empty() && m.len() % 3 == 0),
            "{}",
            path.display()
        );
        assert!(
            s.bodies()
                .iter()
                .any(|b| b.kind == Some(LabelKind::Robot) && b.link.is_some()),
            "{}: no robot bodies",
            path.display()
        );
    }
}
