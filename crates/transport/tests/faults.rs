//! Faults of the network are faults of the sensor: each fault is injected through Zenoh (a
//! test publisher on its own free localhost port, multicast off) into an engine node that
//! ticks on joint states, as on a real cell, and each ends in the watchdog's protective stop
//! that a camera fault gives; exact duplicates change nothing. The publisher waits for the
//! command of each joint state before it sends the next, so the run does not depend on the
//! machine's speed; only the vanished-publisher case waits (bounded) for the node's own
//! wall-clock watchdog.

use std::path::{Path, PathBuf};
use std::time::Duration;

use reflex_sim::simulation::BASELINE_FRAMES;
use reflex_sim::{Scenario, SimOptions, World};
use reflex_transport::engine::Counters;
use reflex_transport::node::{EngineOutput, Inlet, Outlet, ServeOptions, serve};
use reflex_transport::wire::{CommandMsg, Compression, DepthFormat, DepthMeta, Kind};
use reflex_transport::{Clock, Engine, Keys, NetConfig};

const SIZE: (u32, u32) = (128, 106);
/// The fault starts at this step (the robot is moving by then).
const FAULT_STEP: u64 = 40;
const STEPS: u64 = 120;

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/quiet_cell.ron")
}

/// What the publisher does to step `k`'s messages.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    None,
    /// Frames stamped this much before their capture.
    Late(f64),
    /// Each frame stamped as the previous step's frame: before the camera's last.
    OutOfOrder,
    /// Each frame sent twice, the same message.
    Duplicated,
    /// The last frame sent again with a new sequence number and its old stamp (a frozen
    /// driver's output, as a camera fault gives).
    Frozen,
    /// No frames any more (lost on the way).
    Missing,
    /// The camera's clock jumps this far ahead.
    CameraClockJump(f64),
    /// The robot's clock jumps this far back.
    JointClockJump(f64),
    /// Nothing at all any more: the publisher vanished.
    Vanished,
}

struct Run {
    commands: Vec<CommandMsg>,
    counters: Counters,
}

fn run(fault: Fault) -> Run {
    let port = reflex_transport::net::free_local_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let keys = Keys::new(&format!("fault-{port}"), "arm").unwrap();
    let options = SimOptions {
        camera_size: Some(SIZE),
        react: true,
        ..Default::default()
    };
    let loaded = Scenario::load(&scenario()).unwrap();
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let mut world = World::new(&loaded, &robot, &options.world()).unwrap();
    // The engine's controller, built as the simulator builds its own; its baseline comes
    // over the network.
    let spec = loaded.scenario.controller_spec(world.seed());
    let controller = reflex_app::Controller::with_robot(
        &spec,
        &loaded.source,
        robot.clone(),
        options.controller(),
    )
    .unwrap();

    let engine_net = NetConfig {
        listen: vec![endpoint.clone()],
        multicast: false,
        ..Default::default()
    };
    let engine_keys = keys.clone();
    // The node's wall-clock watchdog only where the fault needs it: elsewhere a slow step of
    // this test must not add a tick.
    let watchdog = matches!(fault, Fault::Vanished | Fault::JointClockJump(_));
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_node = stop.clone();
    let node = std::thread::spawn(move || {
        let session = engine_net.open().unwrap();
        let mut engine = Engine::new(controller, Clock::Joints);
        let options = ServeOptions {
            keys: engine_keys,
            diagnostics_period: Duration::from_millis(100),
            input_timeout: if watchdog {
                Duration::from_millis(100)
            } else {
                Duration::from_secs(1_000_000)
            },
            exit_idle: None,
            max_run: Some(Duration::from_secs(600)),
            stop: Some(stop_node),
        };
        serve(&session, &mut engine, Clock::Joints, &options, None).unwrap();
        engine.counters().clone()
    });

    let session = NetConfig {
        connect: vec![endpoint],
        multicast: false,
        ..Default::default()
    }
    .open()
    .unwrap();
    let inlet = Inlet::new(&session, &keys).unwrap();
    let mut out = Outlet::new(&session, true);
    let meta = DepthMeta::for_camera(
        world.camera_names()[0],
        world.camera_model(0).unwrap(),
        DepthFormat::F32,
        Compression::None,
    );
    let (depth_key, baseline_key) = (keys.depth(&meta.camera), keys.baseline(&meta.camera));
    out.declare(&depth_key).unwrap();
    out.declare(&baseline_key).unwrap();
    out.declare(&keys.joints()).unwrap();
    inlet
        .diagnostics_until(Duration::from_secs(30), |_| true)
        .unwrap();
    let frames = world.baseline_frames(0, BASELINE_FRAMES).unwrap();
    loop {
        let bm = DepthMeta {
            step: frames.len() as u64,
            ..meta.clone()
        };
        for f in &frames {
            out.depth(&baseline_key, Kind::Baseline, 0.0, &bm, f)
                .unwrap();
        }
        if inlet
            .diagnostics_until(Duration::from_secs(2), |v| v["ready"] == true)
            .is_ok()
        {
            break;
        }
    }

    let mut q = robot.start.clone();
    let mut commands = Vec::new();
    let mut last_frame: Option<(f64, Vec<f32>)> = None;
    let mut previous_stamp = None;
    let wait = Duration::from_secs(30);
    for step in 0..STEPS {
        let faulty = step >= FAULT_STEP;
        let t = world.begin_step().unwrap();
        world.set_joints(&q).unwrap();
        let delivered = !world.capture().unwrap().is_empty();
        if faulty && fault == Fault::Vanished {
            break;
        }
        let jt = match fault {
            Fault::JointClockJump(d) if faulty => t - d,
            _ => t,
        };
        out.joints(&keys.joints(), jt, &q).unwrap();
        // The engine ticks on the joint state; refused joints give no tick to wait for.
        let ticked = !(faulty && matches!(fault, Fault::JointClockJump(_)));
        if ticked {
            let c = next_command(&inlet, wait);
            q.copy_from_slice(&c.setpoint);
            commands.push(c);
        }
        if delivered {
            let (stamp, depth) = world.delivered_frame(0).unwrap();
            let depth = depth.to_vec();
            let send = |out: &mut Outlet, stamp: f64, d: &[f32]| {
                out.depth(&depth_key, Kind::Depth, stamp, &meta, d).unwrap();
            };
            match fault {
                _ if !faulty => send(&mut out, stamp, &depth),
                Fault::None => send(&mut out, stamp, &depth),
                Fault::Late(d) => send(&mut out, stamp - d, &depth),
                Fault::OutOfOrder => send(&mut out, previous_stamp.unwrap_or(0.0) - 1e-3, &depth),
                Fault::Duplicated => {
                    let bytes = out
                        .encode_depth(&depth_key, Kind::Depth, stamp, &meta, &depth)
                        .unwrap()
                        .to_vec();
                    out.put_raw(&depth_key, &bytes).unwrap();
                    out.put_raw(&depth_key, &bytes).unwrap();
                }
                Fault::Frozen => {
                    let (s, d) = last_frame.clone().unwrap();
                    send(&mut out, s, &d);
                }
                Fault::Missing => {}
                Fault::CameraClockJump(d) => send(&mut out, stamp + d, &depth),
                Fault::JointClockJump(_) => send(&mut out, stamp, &depth),
                Fault::Vanished => unreachable!(),
            }
            if !(faulty && fault == Fault::Frozen) {
                last_frame = Some((stamp, depth));
            }
            previous_stamp = Some(stamp);
        }
        world.end_step().unwrap();
    }
    if matches!(fault, Fault::Vanished | Fault::JointClockJump(_)) {
        // Only the node's watchdog can answer now: wait for its stop, bounded.
        let deadline = std::time::Instant::now() + Duration::from_secs(20);
        while std::time::Instant::now() < deadline {
            if let Some(EngineOutput::Command(c, _)) =
                inlet.next(Duration::from_millis(200)).unwrap()
            {
                let stop = c.stop;
                commands.push(c);
                if stop {
                    break;
                }
            }
        }
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(inlet);
    drop(session);
    let counters = node.join().unwrap();
    Run { commands, counters }
}

fn next_command(inlet: &Inlet, wait: Duration) -> CommandMsg {
    loop {
        match inlet.next(wait).unwrap() {
            Some(EngineOutput::Command(c, _)) => return c,
            Some(_) => {}
            None => panic!("the engine sent no command within {wait:?}"),
        }
    }
}

/// The watchdog's reasons (a camera's or the joints' fault) the commands gave, in order, from
/// the fault on: each with a stop.
fn fault_reasons(run: &Run) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for c in run.commands.iter().skip(FAULT_STEP as usize) {
        let r = c.reason.as_str();
        if matches!(
            r,
            "camera_stale"
                | "stale_frame"
                | "frozen_frame"
                | "joints_stale"
                | "depth_invalid"
                | "frame_size"
        ) {
            assert!(c.stop, "a fault without a stop: {c:?}");
            if out.last() != Some(&r) {
                out.push(r);
            }
        }
    }
    out
}

fn stop_reason(run: &Run) -> Option<&str> {
    fault_reasons(run).first().copied()
}

#[test]
fn a_clean_run_gives_the_commands_of_the_same_calls_in_one_process() {
    let r = run(Fault::None);
    assert_eq!(r.commands.len() as u64, STEPS);
    let net: Vec<String> = r
        .commands
        .iter()
        .map(|c| format!("{}:{}:{}:{:?}", c.state, c.reason, c.stop, c.setpoint))
        .collect();
    assert_eq!(net, local());
    assert!(fault_reasons(&r).is_empty());
    assert!(r.counters.frames > 30, "{:?}", r.counters);
    let c = &r.counters;
    assert_eq!(
        (
            c.duplicates,
            c.out_of_order,
            c.frames_ahead,
            c.frames_rejected
        ),
        (0, 0, 0, 0),
        "{c:?}"
    );
}

#[test]
fn exact_duplicates_are_dropped_and_change_nothing() {
    let clean = run(Fault::None);
    let dup = run(Fault::Duplicated);
    assert!(dup.counters.duplicates > 10, "{:?}", dup.counters);
    assert_eq!(dup.commands, clean.commands, "duplicates changed a command");
}

#[test]
fn late_frames_stop_the_robot_as_stale_frames() {
    let r = run(Fault::Late(0.3));
    // The first late frame is also before the camera's last: dropped, the camera goes stale
    // (the stop's reason); the later ones reach the watchdog, which refuses them as stale and
    // keeps the robot stopped.
    assert!(
        !fault_reasons(&r).is_empty(),
        "no protective stop: {:?}",
        r.counters
    );
    assert!(r.counters.frames_rejected > 0, "{:?}", r.counters);
}

#[test]
fn out_of_order_frames_are_dropped_and_the_camera_goes_stale() {
    let r = run(Fault::OutOfOrder);
    assert_eq!(stop_reason(&r), Some("camera_stale"), "{:?}", r.counters);
    assert!(r.counters.out_of_order > 0);
}

#[test]
fn resent_old_frames_stop_the_robot_as_a_frozen_camera() {
    let r = run(Fault::Frozen);
    assert_eq!(stop_reason(&r), Some("frozen_frame"), "{:?}", r.counters);
}

#[test]
fn missing_frames_stop_the_robot_as_a_stale_camera() {
    let r = run(Fault::Missing);
    assert_eq!(stop_reason(&r), Some("camera_stale"), "{:?}", r.counters);
}

#[test]
fn a_camera_clock_ahead_drops_its_frames_and_the_camera_goes_stale() {
    let r = run(Fault::CameraClockJump(1.0));
    assert_eq!(stop_reason(&r), Some("camera_stale"), "{:?}", r.counters);
    assert!(r.counters.frames_ahead > 0);
}

#[test]
fn a_robot_clock_jumping_back_is_refused_and_the_watchdog_stops() {
    let r = run(Fault::JointClockJump(1.0));
    assert!(r.counters.joints_refused > 0, "{:?}", r.counters);
    assert!(r.counters.watchdog_ticks > 0, "{:?}", r.counters);
    assert!(
        matches!(stop_reason(&r), Some("joints_stale" | "camera_stale")),
        "{:?} {:?}",
        stop_reason(&r),
        r.counters
    );
}

#[test]
fn a_vanished_publisher_ends_in_a_stop_for_stale_joints() {
    let r = run(Fault::Vanished);
    assert!(r.counters.watchdog_ticks > 0, "{:?}", r.counters);
    assert!(
        matches!(stop_reason(&r), Some("joints_stale" | "camera_stale")),
        "{:?} {:?}",
        stop_reason(&r),
        r.counters
    );
}

/// The same calls as the network run, made in this process: the oracle of the clean run.
/// Joints, tick, then the step's frames (they arrive after the joint state that ticks).
fn local() -> Vec<String> {
    let options = SimOptions {
        camera_size: Some(SIZE),
        react: true,
        ..Default::default()
    };
    let loaded = Scenario::load(&scenario()).unwrap();
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let mut world = World::new(&loaded, &robot, &options.world()).unwrap();
    let mut c =
        reflex_sim::scenario_controller(&loaded, robot.clone(), &mut world, options.controller())
            .unwrap();
    let mut q = robot.start.clone();
    let mut out = Vec::new();
    for _ in 0..STEPS {
        let t = world.begin_step().unwrap();
        world.set_joints(&q).unwrap();
        let delivered = !world.capture().unwrap().is_empty();
        c.push_joints(t, &q).unwrap();
        let cmd = c.tick(t).unwrap();
        out.push(format!(
            "{}:{}:{}:{:?}",
            cmd.state.as_str(),
            cmd.reason.as_str(),
            cmd.stop,
            cmd.setpoint
        ));
        q.copy_from_slice(cmd.setpoint);
        if delivered {
            let (s, d) = world.delivered_frame(0).unwrap();
            c.push_frame(0, t, s, d).unwrap();
        }
        world.end_step().unwrap();
    }
    out
}
