//! The task as a network input: a new task published on `reflex/<cell>/robot/<robot>/task`
//! reaches a running engine node through Zenoh (a test publisher on its own free localhost
//! port, multicast off); the engine accepts it, the robot comes to rest and its commands
//! follow the new goal. A bad task is refused with a `task_refused` event and nothing else
//! changes. The node records every call: the recording replays to the same commands, bit for
//! bit, and without the refused task the commands are the same. The publisher waits for the
//! command of each joint state before it sends the next, so the run does not depend on the
//! machine's speed.

use std::path::{Path, PathBuf};
use std::time::Duration;

use reflex_app::config::{TaskSpec, parse_ron};
use reflex_sim::simulation::BASELINE_FRAMES;
use reflex_sim::{Scenario, SimOptions, World};
use reflex_transport::engine::Counters;
use reflex_transport::node::{EngineOutput, Inlet, Outlet, ServeOptions, serve};
use reflex_transport::record::{self, OwnedCall, Recorder};
use reflex_transport::wire::{self, CommandMsg, Compression, DepthFormat, DepthMeta, Header, Kind};
use reflex_transport::{Clock, Engine, Keys, NetConfig};

/// At 128 x 106 this cell has false stops (the robot's own points at that resolution); at
/// 256 x 212 it runs clear, as the test needs.
const SIZE: (u32, u32) = (256, 212);
/// The new task goes out at the first step from this one on with the robot moving.
const GOOD_FROM: u64 = 40;
const BAD_AT: u64 = 330;
const STEPS: u64 = 360;
const HOME_DEG: [f64; 6] = [0.0, 4.8, 20.4, 0.0, 64.9, 0.0];

/// A command message as a replay compares it: the tick's time (the header's stamp) and the
/// body (not the sequence number or the send time).
fn comparable(msg: &[u8]) -> Vec<u8> {
    [&msg[16..24], &msg[wire::HEADER_LEN..]].concat()
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/quiet_cell.ron")
}

fn task(ron: &str) -> TaskSpec {
    parse_ron(ron, "<test>").unwrap()
}

/// The next command and the events before it.
fn next_command(inlet: &Inlet) -> (CommandMsg, Vec<String>) {
    let wait = Duration::from_secs(30);
    let mut events = Vec::new();
    loop {
        match inlet.next(wait).unwrap() {
            Some(EngineOutput::Command(c, _)) => return (c, events),
            Some(EngineOutput::Event(_, line)) => events.push(line),
            Some(_) => {}
            None => panic!("the engine sent no command within {wait:?}"),
        }
    }
}

fn controller(loaded: &reflex_sim::LoadedScenario, world: &World) -> reflex_app::Controller {
    let options = SimOptions {
        camera_size: Some(SIZE),
        react: true,
        ..Default::default()
    };
    let spec = loaded.scenario.controller_spec(world.seed());
    reflex_app::Controller::new(&spec, &loaded.source, options.controller()).unwrap()
}

#[test]
fn a_task_sent_over_zenoh_is_executed_a_bad_one_refused_and_the_recording_replays() {
    let port = reflex_transport::net::free_local_port().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let keys = Keys::new(&format!("task-{port}"), "arm").unwrap();
    let options = SimOptions {
        camera_size: Some(SIZE),
        react: true,
        ..Default::default()
    };
    let loaded = Scenario::load(&scenario()).unwrap();
    let robot = loaded.scenario.robot.load(&loaded.source).unwrap();
    let mut world = World::new(&loaded, &robot, &options.world()).unwrap();
    let recording = std::env::temp_dir().join(format!("reflex-task-{}.mcap", std::process::id()));

    let engine_net = NetConfig {
        listen: vec![endpoint.clone()],
        multicast: false,
        ..Default::default()
    };
    let (engine_keys, rec_path) = (keys.clone(), recording.clone());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop_node = stop.clone();
    let engine_controller = controller(&loaded, &world);
    let node = std::thread::spawn(move || -> Counters {
        let session = engine_net.open().unwrap();
        let mut engine = Engine::new(engine_controller, Clock::Joints);
        let options = ServeOptions {
            keys: engine_keys,
            diagnostics_period: Duration::from_millis(100),
            input_timeout: Duration::from_secs(1_000_000),
            exit_idle: None,
            max_run: Some(Duration::from_secs(600)),
            stop: Some(stop_node),
        };
        let mut rec = Recorder::create(&rec_path, &serde_json::json!({"test": "task"})).unwrap();
        serve(
            &session,
            &mut engine,
            Clock::Joints,
            &options,
            Some(&mut rec),
        )
        .unwrap();
        rec.finish().unwrap();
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
    for key in [&depth_key, &baseline_key, &keys.joints(), &keys.task()] {
        out.declare(key).unwrap();
    }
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

    let good = task(&format!(
        "(waypoints: [(name: \"home\", joints_deg: {HOME_DEG:?})], velocity_scale: 0.15, acceleration: 4.0, repeat: false)"
    ));
    // Three joints for a six-joint robot.
    let bad = task("(waypoints: [(name: \"short\", joints: [0.1, 0.2, 0.3])], acceleration: 4.0)");
    let mut q = robot.start.clone();
    let mut commands = Vec::new();
    let mut events: Vec<(u64, String)> = Vec::new();
    let mut good_at = None;
    for step in 0..STEPS {
        let moving = commands
            .last()
            .is_some_and(|c: &CommandMsg| c.speed_scale > 0.5);
        if good_at.is_none() && step >= GOOD_FROM && moving {
            out.task(&keys.task(), 0.0, &good).unwrap();
            good_at = Some(step);
        }
        if step == BAD_AT {
            out.task(&keys.task(), 0.0, &bad).unwrap();
        }
        let t = world.begin_step().unwrap();
        world.set_joints(&q).unwrap();
        let delivered = !world.capture().unwrap().is_empty();
        out.joints(&keys.joints(), t, &q).unwrap();
        let (c, ev) = next_command(&inlet);
        q.copy_from_slice(&c.setpoint);
        commands.push(c);
        events.extend(ev.into_iter().map(|e| (step, e)));
        if delivered {
            let (stamp, depth) = world.delivered_frame(0).unwrap();
            out.depth(&depth_key, Kind::Depth, stamp, &meta, depth)
                .unwrap();
        }
        world.end_step().unwrap();
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    drop(inlet);
    drop(session);
    let counters = node.join().unwrap();
    let refusals: Vec<&String> = events
        .iter()
        .map(|e| &e.1)
        .filter(|l| l.contains("task_"))
        .collect();
    assert_eq!(
        (counters.tasks, counters.tasks_refused),
        (1, 1),
        "{counters:?} {refusals:?}"
    );

    let kind = |line: &str| -> String {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        v["event"].as_str().unwrap().to_string()
    };
    let task_events: Vec<(u64, String, &str)> = events
        .iter()
        .filter(|(_, l)| kind(l).starts_with("task_"))
        .map(|(s, l)| (*s, kind(l), l.as_str()))
        .collect();
    let names: Vec<&str> = task_events.iter().map(|e| e.1.as_str()).collect();
    assert_eq!(
        names,
        ["task_accepted", "task_started", "task_refused"],
        "{task_events:?}"
    );
    // Accepted with the step's command; the robot came to rest first, then started.
    let (accepted, started, refused) = (task_events[0].0, task_events[1].0, task_events[2].0);
    let good_at = good_at.expect("the robot moved by then");
    assert!(good_at < 200, "the robot moved only from step {good_at}");
    assert_eq!(accepted, good_at);
    assert!(started > accepted, "{task_events:?}");
    for c in &commands[accepted as usize..started as usize] {
        assert_eq!(
            c.target_scale, 0.0,
            "step {}: the target is 0 until it starts",
            c.step
        );
    }
    assert_eq!(commands[started as usize].speed_scale, 0.0);
    assert_eq!(refused, BAD_AT);
    assert!(
        task_events[2].2.contains("3 values given"),
        "{}",
        task_events[2].2
    );
    // The commands followed the new goal and the new task ended there.
    let last = commands.last().unwrap();
    let changes: Vec<&(u64, String)> = events
        .iter()
        .filter(|(_, l)| l.contains("state_changed"))
        .collect();
    for (x, g) in last.setpoint.iter().zip(HOME_DEG) {
        assert!((x - g.to_radians()).abs() < 1e-9, "{last:?} {changes:?}");
    }
    assert!(last.task_done, "{last:?}");
    assert_eq!(last.state, "completed");

    // The recording has both task messages, and replays to the same commands, bit for bit.
    let rec = record::read(&recording).unwrap();
    std::fs::remove_file(&recording).ok();
    let tasks: Vec<&str> = rec
        .calls
        .iter()
        .filter_map(|c| match c {
            OwnedCall::Task(_, text) => Some(text.as_str()),
            _ => None,
        })
        .collect();
    assert_eq!(tasks.len(), 2);
    let replay = |calls: &mut dyn Iterator<Item = &OwnedCall>| -> Vec<Vec<u8>> {
        let mut engine = Engine::new(controller(&loaded, &world), Clock::Joints);
        let mut out = Vec::new();
        let mut bodies = Vec::new();
        for call in calls {
            if let Some(tick) = engine.apply(&call.as_call(), &mut |_| {}).unwrap() {
                let h = Header {
                    kind: Kind::Command,
                    seq: 0,
                    stamp: engine.last_tick().unwrap(),
                    sent_ns: 0,
                };
                wire::encode_command(&mut out, &h, &tick.command).unwrap();
                bodies.push(comparable(&out));
            }
        }
        bodies
    };
    let recorded: Vec<Vec<u8>> = rec.commands.iter().map(|c| comparable(c)).collect();
    assert_eq!(recorded.len(), STEPS as usize);
    assert!(
        replay(&mut rec.calls.iter()) == recorded,
        "the replay differs"
    );
    // Without the refused task: the same commands (but for the event count of its tick).
    let without: Vec<Vec<u8>> = replay(
        &mut rec
            .calls
            .iter()
            .filter(|c| !matches!(c, OwnedCall::Task(_, text) if text.contains("short"))),
    );
    let strip = |b: &[u8]| {
        let mut c = wire::decode_command(&b[8..]).unwrap();
        c.events = 0;
        c
    };
    assert_eq!(without.len(), recorded.len());
    for (k, (a, b)) in without.iter().zip(&recorded).enumerate() {
        assert_eq!(strip(a), strip(b), "command {k}");
    }
}
