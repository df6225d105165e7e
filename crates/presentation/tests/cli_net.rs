//! The cell over the network, on localhost: `reflex serve` and `reflex sim --publish` in their
//! own processes, each on its own free 127.0.0.1 port with multicast scouting off (parallel
//! tests never see each other). Lockstep makes the run independent of the machine's speed;
//! every wait is bounded, and the processes stop by themselves.

#![cfg(feature = "transport")]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use reflex_sim::events::write_jsonl;
use reflex_sim::{SimOptions, Simulation};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reflex() -> Command {
    Command::new(env!("CARGO_BIN_EXE_reflex"))
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("reflex-net-{}-{name}", std::process::id()))
}

/// Waits for a child at most `limit`, killing it past that (the test then fails).
fn wait_bounded(mut child: Child, limit: Duration, what: &str) -> Output {
    let start = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if start.elapsed() > limit {
            child.kill().ok();
            let o = child.wait_with_output().unwrap();
            panic!(
                "{what} did not stop within {limit:?}:\n{}\n{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn in_process_log(scenario: &Path, size: (u32, u32)) -> (Vec<u8>, u64) {
    let options = SimOptions {
        camera_size: Some(size),
        react: true,
        ..Default::default()
    };
    let mut sim = Simulation::open_with(scenario, &options).unwrap();
    let summary = sim.run_to_end().unwrap();
    let mut log = Vec::new();
    write_jsonl(&sim.drain_events(), &mut log).unwrap();
    (log, summary.contacts)
}

fn assert_same_log(net: &[u8], local: &[u8]) {
    if net != local {
        let (h, s) = (String::from_utf8_lossy(net), String::from_utf8_lossy(local));
        let first = h.lines().zip(s.lines()).position(|(a, b)| a != b);
        panic!(
            "the logs differ ({} vs {} lines), first at line {first:?}:\nnet:   {:?}\nlocal: {:?}",
            h.lines().count(),
            s.lines().count(),
            first.and_then(|k| h.lines().nth(k)),
            first.and_then(|k| s.lines().nth(k)),
        );
    }
}

struct Cell {
    port: u16,
    cell: String,
}

impl Cell {
    fn new(tag: &str) -> Self {
        Self {
            port: reflex_transport::net::free_local_port().unwrap(),
            cell: format!("test-{tag}-{}", std::process::id()),
        }
    }

    fn serve(&self, scenario: &Path, extra: &[&str]) -> Child {
        reflex()
            .arg("serve")
            .arg(scenario)
            .args(["--clock", "ticks", "--size", "128x106", "--no-multicast"])
            .args(["--cell", &self.cell])
            .arg("--listen")
            .arg(format!("tcp/127.0.0.1:{}", self.port))
            .args(["--exit-idle", "5", "--max-run", "600"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }

    fn sim(&self, scenario: &Path, extra: &[&str]) -> Child {
        reflex()
            .args(["sim"])
            .arg(scenario)
            .args([
                "--publish",
                "--size",
                "128x106",
                "--no-multicast",
                "--timeout",
                "60",
            ])
            .args(["--cell", &self.cell])
            .arg("--connect")
            .arg(format!("tcp/127.0.0.1:{}", self.port))
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    }
}

fn text(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// The engine, the robot's process and one process per camera group; the robot's output.
fn split_cell(
    cell: &Cell,
    scenario: &Path,
    camera_groups: &[&str],
    serve_extra: &[&str],
    events: &Path,
) -> Output {
    let engine = cell.serve(scenario, serve_extra);
    let cameras: Vec<Child> = camera_groups
        .iter()
        .map(|g| cell.sim(scenario, &["--role", "cameras", "--cameras", g]))
        .collect();
    let robot = cell.sim(
        scenario,
        &[
            "--role",
            "robot",
            "--events",
            events.to_str().unwrap(),
            "--json",
        ],
    );
    let robot_out = wait_bounded(robot, Duration::from_secs(600), "reflex sim --role robot");
    for (c, g) in cameras.into_iter().zip(camera_groups) {
        let o = wait_bounded(c, Duration::from_secs(60), "reflex sim --role cameras");
        assert!(o.status.success(), "cameras {g}: {}", text(&o));
    }
    let engine_out = wait_bounded(engine, Duration::from_secs(120), "reflex serve");
    assert!(robot_out.status.success(), "robot: {}", text(&robot_out));
    assert!(engine_out.status.success(), "serve: {}", text(&engine_out));
    robot_out
}

#[test]
fn two_camera_publishers_an_engine_and_the_robot_log_what_one_process_logs() {
    let scenario = repo().join("scenarios/two_cameras.ron");
    let cell = Cell::new("two");
    let events = tmp("two.jsonl");
    let out = split_cell(&cell, &scenario, &["kinect", "overhead"], &[], &events);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["contacts"], 0, "{summary}");
    let net = std::fs::read(&events).unwrap();
    std::fs::remove_file(&events).ok();
    let (local, _) = in_process_log(&scenario, (128, 106));
    assert_same_log(&net, &local);
}

#[test]
fn bin_picking_over_three_processes_logs_what_one_process_logs_and_replays_bit_for_bit() {
    let scenario = repo().join("scenarios/bin_picking.ron");
    let cell = Cell::new("bin");
    let events = tmp("bin.jsonl");
    let recording = tmp("bin.mcap");
    let sim_out = split_cell(
        &cell,
        &scenario,
        &["kinect"],
        &["--record", recording.to_str().unwrap()],
        &events,
    );
    let summary: serde_json::Value = serde_json::from_slice(&sim_out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", text(&sim_out)));
    assert_eq!(summary["contacts"], 0, "{summary}");
    let net = std::fs::read(&events).unwrap();
    std::fs::remove_file(&events).ok();
    let (local, contacts) = in_process_log(&scenario, (128, 106));
    assert_eq!(contacts, 0);
    assert!(
        net.split(|b| *b == b'\n')
            .any(|l| l.starts_with(b"{\"event\":\"state_changed\"")),
        "the network run's log has no state change"
    );
    assert_same_log(&net, &local);

    // The recording replays to the same commands, bit for bit.
    let replay = reflex()
        .arg("replay")
        .arg(&recording)
        .arg("--json")
        .output()
        .unwrap();
    assert!(replay.status.success(), "replay: {}", text(&replay));
    let doc: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(doc["equal"], true, "{doc}");
    assert!(doc["recorded_commands"].as_u64().unwrap() > 100, "{doc}");
    assert_eq!(doc["recorded_commands"], doc["replayed_commands"], "{doc}");

    // A damaged recording is refused with a clear error, not a panic.
    let bytes = std::fs::read(&recording).unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let bad = reflex().arg("replay").arg(&cut).output().unwrap();
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("recording"),
        "{}",
        text(&bad)
    );
    std::fs::remove_file(&cut).ok();
    std::fs::remove_file(&recording).ok();
}

#[test]
fn network_flags_that_cannot_work_are_refused_with_what_to_do() {
    let scenario = repo().join("scenarios/bin_picking.ron");
    let cases: [(&[&str], &str); 4] = [
        (&["serve", "--listen", "udp/1.2.3.4:1"], "tcp/HOST:PORT"),
        (&["serve", "--cell", "a/b"], "cannot be a key chunk"),
        (&["serve", "--client"], "needs a router"),
        (&["sim"], "give --publish"),
    ];
    for (args, needle) in cases {
        let o = reflex()
            .arg(args[0])
            .arg(&scenario)
            .args(&args[1..])
            .args(["--no-multicast", "--size", "8x8"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn a_task_file_that_holds_no_task_is_refused_before_anything_is_sent() {
    let bad = tmp("bad_task.ron");
    std::fs::write(
        &bad,
        "(waypoints: [(name: \"x\", joints_deg: [0, NaN])], acceleration: 1.0)",
    )
    .unwrap();
    let empty = tmp("empty_task.ron");
    std::fs::write(&empty, "(hello: 1)").unwrap();
    for (file, needle) in [(&bad, "not a finite number"), (&empty, "holds no task")] {
        let o = reflex()
            .arg("task")
            .arg(file)
            .args(["--no-multicast", "--timeout", "1"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{err}");
    }
    std::fs::remove_file(&bad).ok();
    std::fs::remove_file(&empty).ok();
}

/// `reflex task` against a running cell: a good task is accepted, a bad one refused with its
/// reason (exit 2), and the engine's recording, task messages included, replays bit for bit.
#[test]
fn reflex_task_sends_a_task_to_a_running_engine_and_the_recording_replays() {
    let scenario = repo().join("scenarios/quiet_cell.ron");
    let cell = Cell::new("task");
    let recording = tmp("task.mcap");
    let good = tmp("home_task.ron");
    std::fs::write(
        &good,
        "(waypoints: [(name: \"home\", joints_deg: [0, 4.8, 20.4, 0, 64.9, 0])], velocity_scale: 0.15, acceleration: 4.0, repeat: false)",
    )
    .unwrap();
    let bad = tmp("short_task.ron");
    std::fs::write(
        &bad,
        "(waypoints: [(name: \"short\", joints: [0.1, 0.2, 0.3])], acceleration: 4.0)",
    )
    .unwrap();
    let engine = cell.serve(&scenario, &["--record", recording.to_str().unwrap()]);
    let sim = cell.sim(&scenario, &["--json"]);
    let task = |file: &Path| {
        reflex()
            .arg("task")
            .arg(file)
            .args(["--no-multicast", "--timeout", "60", "--cell", &cell.cell])
            .arg("--connect")
            .arg(format!("tcp/127.0.0.1:{}", cell.port))
            .output()
            .unwrap()
    };
    let accepted = task(&good);
    let refused = task(&bad);
    let sim_out = wait_bounded(sim, Duration::from_secs(600), "reflex sim");
    let engine_out = wait_bounded(engine, Duration::from_secs(120), "reflex serve");
    std::fs::remove_file(&good).ok();
    std::fs::remove_file(&bad).ok();
    assert!(accepted.status.success(), "{}", text(&accepted));
    assert!(
        String::from_utf8_lossy(&accepted.stdout).contains("accepted"),
        "{}",
        text(&accepted)
    );
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    assert!(
        String::from_utf8_lossy(&refused.stderr).contains("3 values given"),
        "{}",
        text(&refused)
    );
    assert!(sim_out.status.success(), "sim: {}", text(&sim_out));
    assert!(engine_out.status.success(), "serve: {}", text(&engine_out));
    let replay = reflex()
        .arg("replay")
        .arg(&recording)
        .arg("--json")
        .output()
        .unwrap();
    std::fs::remove_file(&recording).ok();
    assert!(replay.status.success(), "replay: {}", text(&replay));
    let doc: serde_json::Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(doc["equal"], true, "{doc}");
    assert_eq!(doc["recorded_commands"], doc["replayed_commands"], "{doc}");
}
