//! The host-driven controller on its own (no simulator): a synthetic camera looking down at a
//! floor, the project's arm, a two-waypoint task. Bad inputs are errors that change nothing;
//! an obstacle in view stops the robot; the same inputs give the same commands.

use std::path::{Path, PathBuf};

use reflex_app::config::Source;
use reflex_app::control::{Reason, State};
use reflex_app::{AppError, ControlEvent, Controller, ControllerOptions, ControllerSpec};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const CONFIG: &str = r#"(
    robot: (urdf: "assets/robots/reflex_arm6.urdf", base: XyzRpy(xyz: (0, 0, 0))),
    cameras: [(
        name: "top",
        model: Intrinsics(width: 40, height: 30, fx: 30.0, fy: 30.0, cx: 19.5, cy: 14.5),
        depth: Planar,
        frame: Optical,
        // Three metres above the robot, looking straight down (optical Z down).
        pose: XyzRpy(xyz: (0.3, 0.0, 3.0), rpy_deg: (180.0, 0.0, 0.0)),
        rate_hz: 50.0,
    )],
    task: (
        waypoints: [
            (name: "a", joints_deg: [30, 20, 10, 0, 30, 0]),
            (name: "b", joints_deg: [-30, 20, 10, 0, 30, 0]),
        ],
        velocity_scale: 0.5,
        acceleration: 3.0,
    ),
    control_period: 0.02,
)"#;

fn controller() -> Controller {
    let source = Source::text("<test>", Some(&root()));
    let spec = ControllerSpec::parse(CONFIG, "<test>").unwrap();
    let mut c = Controller::new(&spec, &source, deterministic()).unwrap();
    let floor = vec![3.0f32; 40 * 30];
    let start = c.setpoint().to_vec();
    c.set_baseline(0, &[&floor, &floor], &start).unwrap();
    c
}

/// A depth frame of the floor with a block `height` metres tall under pixels `u0..u1, v0..v1`.
fn frame_with_block(height: f32, (u0, u1): (usize, usize), (v0, v1): (usize, usize)) -> Vec<f32> {
    let mut d = vec![3.0f32; 40 * 30];
    for v in v0..v1 {
        for u in u0..u1 {
            d[v * 40 + u] = 3.0 - height;
        }
    }
    d
}

/// Runs `steps` periods with the robot at its setpoints; `frame(k)` is pushed at every
/// second step. Returns the states and the setpoints.
fn run(
    c: &mut Controller,
    steps: usize,
    frame: impl Fn(usize) -> Vec<f32>,
) -> Vec<(State, Vec<f64>)> {
    let period = c.control_period();
    let mut out = Vec::new();
    let mut q = c.setpoint().to_vec();
    for k in 1..=steps {
        let t = k as f64 * period;
        c.push_joints(t, &q).unwrap();
        if k % 2 == 1 {
            c.push_frame(0, t, t, &frame(k)).unwrap();
        }
        let cmd = c.tick(t).unwrap();
        q.copy_from_slice(cmd.setpoint);
        out.push((cmd.state, q.clone()));
    }
    out
}

/// The tests' options: replanning ends on its caps, never on the clock, so no outcome
/// depends on the machine's speed.
fn deterministic() -> ControllerOptions {
    ControllerOptions {
        deterministic_planning: true,
        ..Default::default()
    }
}

#[test]
fn an_empty_cell_runs_the_task_and_the_same_inputs_give_the_same_setpoints() {
    let mut a = controller();
    let first = run(&mut a, 150, |_| vec![3.0; 1200]);
    assert!(
        first.iter().any(|(s, _)| *s == State::Executing),
        "{:?}",
        first.last()
    );
    let moved = first
        .last()
        .unwrap()
        .1
        .iter()
        .zip(&first[0].1)
        .any(|(x, y)| (x - y).abs() > 0.05);
    assert!(moved, "the setpoint moved along the task");
    let stats = a.stats();
    assert!(stats.waypoints_reached >= 1, "{stats:?}");
    let mut b = controller();
    let second = run(&mut b, 150, |_| vec![3.0; 1200]);
    assert_eq!(first, second, "same inputs, same setpoints, bit for bit");
    assert_eq!(a.drain_events(), b.drain_events());
}

#[test]
fn a_block_next_to_the_robot_stops_it() {
    let mut c = controller();
    // Empty for 0.6 s, then a 1.2 m tall block appears right beside the base.
    let states = run(&mut c, 100, |k| {
        if k < 30 {
            vec![3.0; 1200]
        } else {
            frame_with_block(1.2, (16, 24), (11, 19))
        }
    });
    let events = c.drain_events();
    let stop = events.iter().find_map(|e| match e {
        ControlEvent::StateChanged(s) if s.to == State::Stopping => Some(s.clone()),
        _ => None,
    });
    let stop = stop.unwrap_or_else(|| panic!("no stop: {events:?}"));
    assert!(
        stop.t >= 0.6 - 1e-9,
        "stopped before the block came: {stop:?}"
    );
    assert!(
        matches!(
            stop.reason,
            Reason::NearMiss | Reason::ProtectiveDistance | Reason::CollisionPredicted
        ),
        "{stop:?}"
    );
    // The robot comes to rest: while it is stopped its setpoint does not change.
    let stopped: Vec<usize> = (1..states.len())
        .filter(|&k| states[k].0 == State::Stopped)
        .collect();
    assert!(!stopped.is_empty(), "never stopped: {events:?}");
    for k in stopped {
        assert_eq!(
            states[k].1,
            states[k - 1].1,
            "moving while stopped at step {k}"
        );
    }
}

fn assert_refused_and_unchanged(
    c: &mut Controller,
    err: AppError,
    what: &str,
    variant: fn(&AppError) -> bool,
) {
    assert!(variant(&err), "{what}: {err:?}");
    assert!(!err.to_string().is_empty(), "{what}: no message");
    let _ = c;
}

#[test]
fn bad_inputs_are_errors_that_change_nothing() {
    let mut c = controller();
    let mut clean = controller();
    let q = c.setpoint().to_vec();
    let floor = vec![3.0f32; 1200];
    for ctl in [&mut c, &mut clean] {
        ctl.push_joints(0.02, &q).unwrap();
        ctl.push_frame(0, 0.02, 0.02, &floor).unwrap();
        ctl.tick(0.02).unwrap();
    }
    let wl = |e: &AppError| matches!(e, AppError::WrongLength(_));
    let ooo = |e: &AppError| matches!(e, AppError::OutOfOrder(_));
    let req = |e: &AppError| matches!(e, AppError::Request(_));
    let cam = |e: &AppError| matches!(e, AppError::UnknownCamera(_));
    let e = c.push_joints(0.04, &q[..3]).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "short joints", wl);
    let mut nan = q.clone();
    nan[2] = f64::NAN;
    let e = c.push_joints(0.04, &nan).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "NaN joint", req);
    let e = c.push_joints(f64::INFINITY, &q).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "infinite time", req);
    let e = c.push_joints(0.01, &q).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "joint time backwards", ooo);
    let e = c.push_frame(1, 0.04, 0.04, &floor).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "camera 1", cam);
    assert!(matches!(c.camera_index("side"), Err(AppError::UnknownCamera(m)) if m.contains("top")));
    let e = c.push_frame(0, 0.04, 0.05, &floor).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "stamp after arrival", ooo);
    let e = c.push_frame(0, 0.04, 0.01, &floor).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "stamp before the last", ooo);
    let e = c.push_frame(0, 0.01, 0.01, &floor).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "arrival before the last tick", ooo);
    let e = c.tick(0.02).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "tick not after the last", ooo);
    let e = c.tick(f64::NAN).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "NaN tick", req);
    let e = c.set_baseline(0, &[], &q).unwrap_err();
    assert_refused_and_unchanged(&mut c, e, "no baseline frame", req);
    // After every refusal the controller goes on exactly as one that saw none of them.
    let a = run_from(&mut c, 0.02);
    let b = run_from(&mut clean, 0.02);
    assert_eq!(a, b);
    assert_eq!(c.drain_events(), clean.drain_events());
}

fn run_from(c: &mut Controller, t0: f64) -> Vec<Vec<f64>> {
    let mut q = c.setpoint().to_vec();
    let mut out = Vec::new();
    for k in 1..=40 {
        let t = t0 + k as f64 * 0.02;
        c.push_joints(t, &q).unwrap();
        c.push_frame(0, t, t, &vec![3.0f32; 1200]).unwrap();
        q.copy_from_slice(c.tick(t).unwrap().setpoint);
        out.push(q.clone());
    }
    out
}

#[test]
fn configuration_errors_name_the_line_and_the_field() {
    let bad = CONFIG.replace("control_period: 0.02", "control_period: 0.02, speed: 3");
    let e = ControllerSpec::parse(&bad, "cell.ron")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cell.ron:") && e.contains("speed"), "{e}");
    let bad = CONFIG.replace("control_period: 0.02", "control_period: -1.0");
    let e = ControllerSpec::parse(&bad, "cell.ron")
        .unwrap_err()
        .to_string();
    assert!(e.contains("control_period") && e.contains("-1"), "{e}");
    let bad = CONFIG.replace("rate_hz: 50.0", "rate_hz: 0.0");
    let e = ControllerSpec::parse(&bad, "cell.ron")
        .unwrap_err()
        .to_string();
    assert!(e.contains("cameras[0] 'top'.rate_hz"), "{e}");
    let bad = CONFIG.replace(
        "control_period: 0.02",
        "control_period: 0.02, safety: (evade_horizon: -1.0)",
    );
    let e = ControllerSpec::parse(&bad, "cell.ron")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("safety.evade_horizon") && e.contains("-1"),
        "{e}"
    );
    let bad = CONFIG.replace("[30, 20, 10, 0, 30, 0]", "[30, 20, 10]");
    let spec = ControllerSpec::parse(&bad, "cell.ron").unwrap();
    let source = Source::text("cell.ron", Some(&root()));
    let e = Controller::new(&spec, &source, deterministic())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("task.waypoints[0] 'a'") && e.contains("6 joints"),
        "{e}"
    );
    let bad = CONFIG.replace("reflex_arm6.urdf", "no_such_robot.urdf");
    let spec = ControllerSpec::parse(&bad, "cell.ron").unwrap();
    let e = Controller::new(&spec, &source, deterministic())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no_such_robot.urdf") && e.contains("searched"),
        "{e}"
    );
}

#[test]
fn a_robot_whose_zero_pose_is_outside_its_limits_starts_inside_them() {
    // The Panda's fourth joint cannot be at zero; a URDF written here has the same property.
    let dir = std::env::temp_dir().join(format!("reflex-limits-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = dir.join("bent.urdf");
    std::fs::write(
        &urdf,
        r#"<robot name="bent">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="arm"><collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.03" length="0.4"/></geometry></collision></link>
  <joint name="elbow" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="-0.1" velocity="2.0" effort="10"/></joint>
</robot>"#,
    )
    .unwrap();
    let text = format!(
        r#"(robot: (urdf: "{}"), task: (waypoints: [(name: "w", joints: [-1.0])], acceleration: 2.0), control_period: 0.01)"#,
        urdf.display()
    );
    let spec = ControllerSpec::parse(&text, "bent.ron").unwrap();
    let c = Controller::new(&spec, &Source::text("bent.ron", None), deterministic()).unwrap();
    assert_eq!(c.setpoint(), &[-0.1], "zero clamped into [-3.0, -0.1]");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn a_timed_task_takes_the_durations_it_is_given_and_refuses_impossible_ones() {
    let fastest = {
        let spec = ControllerSpec::parse(CONFIG, "<test>").unwrap();
        let c = Controller::new(
            &spec,
            &Source::text("<test>", Some(&root())),
            deterministic(),
        )
        .unwrap();
        c.stats().unobstructed_cycle_time
    };
    let timed = CONFIG
        .replace(
            "(name: \"a\", joints_deg",
            "(name: \"a\", duration: 4.0, joints_deg",
        )
        .replace(
            "(name: \"b\", joints_deg",
            "(name: \"b\", duration: 5.0, joints_deg",
        );
    let spec = ControllerSpec::parse(&timed, "<test>").unwrap();
    let source = Source::text("<test>", Some(&root()));
    let c = Controller::new(&spec, &source, deterministic()).unwrap();
    assert!(
        fastest < 9.0,
        "the fastest cycle ({fastest} s) is shorter than the timed one"
    );
    assert!(
        (c.stats().unobstructed_cycle_time - 9.0).abs() < 1e-9,
        "{:?}",
        c.stats()
    );
    let too_fast = CONFIG.replace(
        "(name: \"b\", joints_deg",
        "(name: \"b\", duration: 0.01, joints_deg",
    );
    let spec = ControllerSpec::parse(&too_fast, "<test>").unwrap();
    let e = Controller::new(&spec, &source, deterministic())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("task.waypoints[1] 'b'.duration") && e.contains("at least"),
        "{e}"
    );
    let negative = CONFIG.replace(
        "(name: \"b\", joints_deg",
        "(name: \"b\", duration: -1.0, joints_deg",
    );
    let e = ControllerSpec::parse(&negative, "<test>")
        .unwrap_err()
        .to_string();
    assert!(e.contains("'b'.duration"), "{e}");
}

#[test]
#[ignore = "needs the Panda in ../shared/robots; .ci/run runs it with --ignored"]
fn the_panda_with_its_srdf_runs_from_a_controller_configuration() {
    let shared = root().join("../shared/robots");
    let config = format!(
        r#"(
        robot: (
            urdf: "{0}/example-robot-data/robots/panda_description/urdf/panda.urdf",
            package_roots: ["{0}"],
            srdf: "{0}/example-robot-data/robots/panda_description/srdf/panda.srdf",
        ),
        cameras: [(name: "top", model: Intrinsics(width: 40, height: 30, fx: 30.0, fy: 30.0, cx: 19.5, cy: 14.5),
                   depth: Planar, frame: Optical, pose: XyzRpy(xyz: (0.3, 0.0, 3.0), rpy_deg: (180.0, 0.0, 0.0)), rate_hz: 50.0)],
        task: (waypoints: [(name: "a", joints: [0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.8, 0.0]),
                           (name: "b", joints: [0.8, 0.2, 0.0, -1.8, 0.0, 1.9, 0.8, 0.0])],
               acceleration: 2.0),
        control_period: 0.02,
    )"#,
        shared.display()
    );
    let spec = ControllerSpec::parse(&config, "panda.ron").unwrap();
    let source = Source::text("panda.ron", None);
    let mut c = Controller::new(&spec, &source, deterministic()).unwrap();
    // No start given: the SRDF's named state "default" (not zero, which the fourth joint's
    // upper limit of -0.0698 excludes).
    assert_eq!(c.dof(), 8, "seven arm joints and the independent finger");
    // The SRDF's own digits, not approximations of pi to replace by constants.
    #[allow(clippy::approx_constant)]
    let srdf_default = [0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398, 0.001];
    assert_eq!(c.setpoint(), srdf_default, "{:?}", c.setpoint());
    let floor = vec![3.0f32; 1200];
    let start = c.setpoint().to_vec();
    c.set_baseline(0, &[&floor], &start).unwrap();
    let states = run(&mut c, 120, |_| vec![3.0; 1200]);
    assert!(
        states.iter().any(|(s, _)| *s == State::Executing),
        "{:?}",
        c.drain_events()
    );
    assert!(c.stats().waypoints_reached >= 1, "{:?}", c.stats());
    // A missing SRDF names the field and the places searched.
    let bad = config.replace("panda.srdf", "no_such.srdf");
    let spec = ControllerSpec::parse(&bad, "panda.ron").unwrap();
    let e = Controller::new(&spec, &source, deterministic())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("robot.srdf") && e.contains("no_such.srdf"),
        "{e}"
    );
}

#[test]
fn the_safety_log_records_every_step_and_a_block_that_stops_the_robot_breaks_no_rule() {
    use reflex_app::host::safety::{SPEED_EPSILON, audit};
    let mut c = controller();
    assert!(c.safety_sample().is_none(), "no tick, no sample");
    // Empty for 0.6 s, then a 1.2 m tall block appears right beside the base.
    let period = c.control_period();
    let mut q = c.setpoint().to_vec();
    let mut log = Vec::new();
    for k in 1..=100usize {
        let t = k as f64 * period;
        c.push_joints(t, &q).unwrap();
        if k % 2 == 1 {
            let frame = if k < 30 {
                vec![3.0; 1200]
            } else {
                frame_with_block(1.2, (16, 24), (11, 19))
            };
            c.push_frame(0, t, t, &frame).unwrap();
        }
        let cmd = c.tick(t).unwrap();
        q.copy_from_slice(cmd.setpoint);
        let (state, scale, measured) = (cmd.state, cmd.speed_scale, cmd.min_distance);
        let s = *c.safety_sample().unwrap();
        assert_eq!(s.t, t);
        assert_eq!(s.state, state);
        assert_eq!(s.speed_scale, scale);
        assert_eq!(s.measured_separation, measured);
        assert_eq!(s.true_separation, None, "only a simulator knows the truth");
        // Frames come every other step, stamped on arrival.
        if let Some(age) = s.frame_age {
            assert!((-1e-9..period + 1e-9).contains(&age), "{s:?}");
        }
        log.push(s);
    }
    let before: Vec<_> = log.iter().filter(|s| s.t < 0.59).collect();
    assert!(before.iter().all(|s| s.measured_separation.is_none()));
    assert!(
        before.iter().any(|s| s.robot_speed > 0.05),
        "the robot moved"
    );
    let seen: Vec<_> = log
        .iter()
        .filter(|s| s.measured_separation.is_some())
        .collect();
    assert!(!seen.is_empty());
    for s in &seen {
        assert!(s.visible_since.is_some_and(|v| v >= 0.6 - 1e-9 && v <= s.t));
        let sep = s.separation.unwrap();
        assert!(sep.s_p > 0.0 && sep.reaction_time > 0.0);
        assert!(s.approach_speed.is_some());
    }
    // The stop is a commanded ramp, then the robot is at rest.
    assert!(log.iter().any(|s| s.stopping), "no stopping ramp");
    for s in log.iter().filter(|s| s.state == State::Stopped) {
        assert_eq!(s.robot_speed, 0.0, "{s:?}");
        assert!(!s.violates());
    }
    assert_eq!(audit(&log, SPEED_EPSILON).violations, 0);
}

/// The latency budget's rule for a period over `T_proc`, made deterministic with a bound of
/// 0 s (every period takes some time): counted always; with the enforcement on, the frames
/// are refused as stale and the robot stops for it.
#[test]
fn a_period_over_the_processing_bound_is_counted_and_stops_the_robot_when_enforced() {
    let config = CONFIG.replace(
        "control_period: 0.02,",
        "control_period: 0.02,\n    safety: (processing_latency: 0.0),",
    );
    let spec = ControllerSpec::parse(&config, "<test>").unwrap();
    let source = Source::text("<test>", Some(&root()));
    for enforce in [false, true] {
        let options = ControllerOptions {
            enforce_processing_bound: enforce,
            ..deterministic()
        };
        let mut c = Controller::new(&spec, &source, options).unwrap();
        let floor = vec![3.0f32; 40 * 30];
        let start = c.setpoint().to_vec();
        c.set_baseline(0, &[&floor], &start).unwrap();
        let states = run(&mut c, 60, |_| vec![3.0; 1200]);
        let l = c.latency().summary();
        assert_eq!(l.samples, 30, "one period per frame");
        assert_eq!(l.over_budget, l.samples, "{l:?}");
        assert!(l.max > 0.0 && l.p99 <= l.max && l.p50 <= l.p99, "{l:?}");
        let faults: Vec<Reason> = c
            .drain_events()
            .into_iter()
            .filter_map(|e| match e {
                ControlEvent::StateChanged(s) if s.to == State::Fault => Some(s.reason),
                _ => None,
            })
            .collect();
        if enforce {
            assert_eq!(faults.first(), Some(&Reason::StaleFrame), "{states:?}");
            // The rule acts after the tick that measured it: the first period starts the
            // task, the next one is a protective stop and stays one.
            assert_eq!(states[0].0, State::Executing);
            assert!(
                states[1..].iter().all(|(s, _)| *s == State::Fault),
                "{states:?}"
            );
        } else {
            assert!(faults.is_empty(), "{faults:?}");
            assert!(states.iter().any(|(s, _)| *s == State::Executing));
        }
    }
}

/// Frames that arrive older than the budget's `T_age` are counted (host times).
#[test]
fn frames_older_than_the_frame_age_bound_are_counted() {
    let mut c = controller();
    let period = c.control_period();
    let mut q = c.setpoint().to_vec();
    for k in 1..=20 {
        let t = k as f64 * period;
        c.push_joints(t, &q).unwrap();
        if k % 2 == 1 {
            // Every other frame arrives 5 ms after its capture.
            let age = if k % 4 == 1 { 0.005 } else { 0.0 };
            c.push_frame(0, t, t - age, &[3.0f32; 1200]).unwrap();
        }
        q.copy_from_slice(c.tick(t).unwrap().setpoint);
    }
    let (late, worst) = c.frame_ages();
    assert_eq!(late, 5);
    assert!((worst.unwrap() - 0.005).abs() < 1e-12);
}

fn task(ron: &str) -> reflex_app::config::TaskSpec {
    reflex_app::config::parse_ron(ron, "<task>").unwrap()
}

/// One period with the robot at its setpoint and the empty floor in view: `(state, speed
/// scale, target scale, setpoint)`.
fn step(c: &mut Controller, k: usize, q: &mut [f64]) -> (State, f64, f64, Vec<f64>) {
    let t = k as f64 * c.control_period();
    c.push_joints(t, q).unwrap();
    if k % 2 == 1 {
        c.push_frame(0, t, t, &[3.0f32; 1200]).unwrap();
    }
    let cmd = c.tick(t).unwrap();
    q.copy_from_slice(cmd.setpoint);
    (cmd.state, cmd.speed_scale, cmd.target_scale, q.to_vec())
}

/// A new task given while the robot moves: accepted, the robot ramps down along its current
/// path (never a jump), then runs the new task from where it came to rest to its goal.
#[test]
fn a_new_task_starts_at_rest_and_the_setpoints_go_to_its_goal() {
    let mut c = controller();
    let mut q = c.setpoint().to_vec();
    let mut k = 0;
    while k < 60 {
        k += 1;
        step(&mut c, k, &mut q);
    }
    let (_, scale_before, _, _) = step(&mut c, 61, &mut q);
    assert!(
        scale_before > 0.2,
        "the robot moves when the task comes: {scale_before}"
    );
    c.drain_events();
    let goal_deg = [0.0, 30.0, 0.0, 0.0, 20.0, 0.0];
    let t = 61.0 * c.control_period();
    c.set_task(
        t,
        &task(
            "(waypoints: [(name: \"c\", joints_deg: [0, 30, 0, 0, 20, 0])], velocity_scale: 0.3, acceleration: 2.0, repeat: false)",
        ),
        "<task>",
    )
    .unwrap();
    assert!(c.task_pending());
    let mut last_scale = scale_before;
    let mut started_at = None;
    let mut events = Vec::new();
    for k in 62..=600 {
        let (state, scale, target, sp) = step(&mut c, k, &mut q);
        events.extend(c.drain_events());
        if started_at.is_none() {
            assert_eq!(
                target, 0.0,
                "step {k}: the target is 0 until the new task starts"
            );
            assert!(
                scale <= last_scale + 1e-12,
                "step {k}: {scale} after {last_scale}"
            );
            last_scale = scale;
            if events
                .iter()
                .any(|e| matches!(e, ControlEvent::TaskStarted(_)))
            {
                assert_eq!(scale, 0.0, "the new task starts at rest");
                started_at = Some((k, sp.clone()));
            }
        }
        let _ = state;
    }
    let (k0, _) = started_at.expect("the new task started");
    assert!(
        k0 > 62,
        "the robot needed time to come to rest: started at {k0}"
    );
    assert!(!c.task_pending());
    let names: Vec<&str> = events
        .iter()
        .filter_map(|e| match e {
            ControlEvent::TaskAccepted(_) => Some("accepted"),
            ControlEvent::TaskStarted(_) => Some("started"),
            ControlEvent::TaskRefused(_) => Some("refused"),
            _ => None,
        })
        .collect();
    assert_eq!(names, ["accepted", "started"]);
    let json = events
        .iter()
        .find(|e| matches!(e, ControlEvent::TaskAccepted(_)))
        .unwrap()
        .to_json_line();
    assert!(
        json.starts_with("{\"event\":\"task_accepted\"") && json.contains("\"waypoints\":[\"c\"]"),
        "{json}"
    );
    // At the new goal, and the (non-repeating) task completed there.
    for (x, g) in q.iter().zip(goal_deg) {
        assert!((x - f64::to_radians(g)).abs() < 1e-9, "{q:?}");
    }
    assert_eq!(c.state(), State::Completed);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, ControlEvent::WaypointReached(w) if w.waypoint == "c")),
        "{events:?}"
    );
}

/// Bad tasks are refused with their reason (as an error and as a `task_refused` event), and
/// nothing else changes: the setpoints are those of a controller that never got them, bit
/// for bit.
#[test]
fn a_bad_task_is_refused_with_its_reason_and_nothing_else_changes() {
    let bad = [
        (
            "(waypoints: [(name: \"x\", joints_deg: [0, 30, 0])], acceleration: 2.0)",
            "3 values given",
        ),
        (
            "(waypoints: [(name: \"x\", joints_deg: [0, 300, 0, 0, 0, 0])], acceleration: 2.0)",
            "outside [-1.92, 1.92]",
        ),
        (
            "(waypoints: [(name: \"x\", joints: [0, NaN, 0, 0, 0, 0])], acceleration: 2.0)",
            "not a finite number",
        ),
        (
            "(waypoints: [(name: \"x\", joints_deg: [-150, 30, 0, 0, 20, 0])], velocity_scale: 1.0, acceleration: 3.0)",
            "stopping model",
        ),
        (
            "(waypoints: [(name: \"x\", joints_deg: [0, 30, 0, 0, 20, 0])], velocity_scale: 0.3, acceleration: 30.0)",
            "task.acceleration",
        ),
        (
            "(waypoints: [], acceleration: 2.0)",
            "at least one waypoint",
        ),
    ];
    let mut a = controller();
    let mut b = controller();
    let (mut qa, mut qb) = (a.setpoint().to_vec(), b.setpoint().to_vec());
    let mut refused = Vec::new();
    for k in 1..=200 {
        if k == 60 {
            let t = 59.0 * a.control_period();
            for (ron, needle) in bad {
                let err = a.set_task(t, &task(ron), "<task>").unwrap_err().to_string();
                assert!(err.contains(needle), "{ron}: {err}");
                assert!(!a.task_pending());
            }
        }
        let ra = step(&mut a, k, &mut qa);
        let rb = step(&mut b, k, &mut qb);
        assert_eq!(ra, rb, "step {k}: the refused tasks changed nothing");
        let mut ea = a.drain_events();
        let eb = b.drain_events();
        refused.extend(
            ea.iter()
                .filter(|e| matches!(e, ControlEvent::TaskRefused(_)))
                .cloned(),
        );
        ea.retain(|e| !matches!(e, ControlEvent::TaskRefused(_)));
        assert_eq!(ea, eb, "step {k}");
    }
    assert_eq!(refused.len(), bad.len());
    for (e, (_, needle)) in refused.iter().zip(bad) {
        let line = e.to_json_line();
        assert!(
            line.starts_with("{\"event\":\"task_refused\"") && line.contains(needle),
            "{line}"
        );
    }
    // A task time before the last tick is the host's error: no event, nothing changes.
    let err = a
        .set_task(
            0.0,
            &task(
                "(waypoints: [(name: \"x\", joints_deg: [0, 30, 0, 0, 20, 0])], acceleration: 2.0)",
            ),
            "<task>",
        )
        .unwrap_err();
    assert!(matches!(err, AppError::OutOfOrder(_)), "{err}");
    assert!(a.drain_events().is_empty());
}
