//! Outputs as a new user meets them: every JSON document names its schema and version, times
//! are written on the step grid, `--help` lists every command, `run --out` never mixes two
//! runs, `process` writes clouds per stage, and `render --camera-file` -> `process`
//! reproduces a scenario's frame exactly.

use std::path::{Path, PathBuf};
use std::process::Output;

use serde_json::Value;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn schema_of(v: &Value) -> (&str, u64) {
    (
        v["schema"].as_str().expect("a schema name"),
        v["version"].as_u64().expect("a version"),
    )
}

/// Every time in a document (keys `t`, `*_time`, `appeared_at`, `first_contact`,
/// `detection_latencies`), with its key; not inside `separation`, whose terms are durations
/// of the stopping model, not times of the run.
fn times(v: &Value, key: &str, out: &mut Vec<(String, Value)>) {
    // Durations of the stopping model and the latency budget are not run times.
    if key == "separation" || key == "latency_budget" {
        return;
    }
    let is_time = key == "t"
        || key.ends_with("_time")
        || key == "appeared_at"
        || key == "first_contact"
        || key == "detection_latencies";
    match v {
        Value::Object(m) => m.iter().for_each(|(k, v)| times(v, k, out)),
        Value::Array(a) => a.iter().for_each(|v| times(v, key, out)),
        Value::Number(_) if is_time => out.push((key.to_string(), v.clone())),
        _ => {}
    }
}

/// A time on the 0.01 s grid written as the shortest decimal of its step count.
fn on_grid(v: &Value) -> bool {
    let t = v.as_f64().unwrap();
    serde_json::to_string(v).unwrap() == format!("{:?}", (t / 0.01).round() / 100.0)
}

#[test]
fn help_lists_every_command() {
    let text = ok(&reflex(&["--help"]));
    for command in ["inspect", "run", "render", "process", "bench", "plan"] {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(&format!("{command} "))),
            "{command} missing from:\n{text}"
        );
    }
}

#[test]
fn run_documents_name_their_schema_and_times_sit_on_the_step_grid() {
    let dir = temp("run");
    let out = dir.join("report");
    let o = reflex(&[
        "run",
        "scenarios/bin_picking.ron",
        "--duration",
        "5",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = ok(&o);
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(schema_of(&v), ("reflex.run.summary", 1));
    // The default scenario stops (its AGV comes close) before 5 s.
    let stops = v["control"]["stop_records"].as_array().unwrap();
    assert!(!stops.is_empty(), "{text}");
    let stop_t = stops[0]["t"].clone();
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    let mut found = Vec::new();
    times(&v, "", &mut found);
    assert!(
        found.iter().any(|(k, t)| k == "t" && *t == stop_t),
        "the first stop's time {stop_t} among the summary's times: {found:?}"
    );
    // A step time is written as the step grid's short decimal, not 4.3100000000000005.
    let written = serde_json::to_string(&stop_t).unwrap();
    assert!(
        written.split('.').nth(1).is_none_or(|d| d.len() <= 2),
        "the first stop at {written}"
    );
    for (key, t) in &found {
        assert!(on_grid(t), "summary: {key} = {t}");
    }
    for line in events.lines() {
        let e: Value = serde_json::from_str(line).unwrap();
        assert!(on_grid(&e["t"]), "{line}");
    }
    let first: Value = serde_json::from_str(events.lines().next().unwrap()).unwrap();
    assert_eq!(first["event"], "started");
    assert_eq!(schema_of(&first), ("reflex.events", 1));
    assert_eq!(serde_json::from_str::<Value>(&summary).unwrap(), v);
    // The per-step series behind the plot.
    let csv = std::fs::read_to_string(out.join("timeline.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("t_s,state,speed_scale,true_distance_m,measured_distance_m,threshold_m")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(
        rows.len() as u64,
        v["steps"].as_u64().unwrap(),
        "one row per step"
    );
    assert!(rows.iter().all(|r| r.len() == 6));
    assert!(rows.iter().any(|r| r[1] == "stopping"));
    for r in &rows {
        let t: f64 = r[0].parse().unwrap();
        assert_eq!(r[0], format!("{}", (t / 0.01).round() / 100.0));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn run_out_refuses_an_earlier_run_unless_forced_and_force_cleans_it() {
    let dir = temp("force");
    let out = dir.join("report");
    let args = |extra: &[&str]| {
        let mut a = vec![
            "run",
            "scenarios/quiet_cell.ron",
            "--duration",
            "0.2",
            "--snapshot",
            "0.1",
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |extra: &[&str]| {
        let a = args(extra);
        reflex(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    ok(&run(&[]));
    let stale = out.join("depth_kinect_t999.000.png");
    std::fs::write(&stale, b"from an older run").unwrap();
    let again = run(&[]);
    assert_eq!(again.status.code(), Some(2));
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("earlier run") && err.contains("--force"),
        "{err}"
    );
    assert!(stale.is_file(), "a refused run touches nothing");
    ok(&run(&["--force"]));
    assert!(!stale.exists(), "--force removes the earlier run's files");
    assert!(out.join("summary.json").is_file());
    // A folder of something else is never cleaned.
    let other = dir.join("mine");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::write(other.join("notes.txt"), "keep").unwrap();
    let o = reflex(&[
        "run",
        "scenarios/quiet_cell.ron",
        "--duration",
        "0.1",
        "--out",
        other.to_str().unwrap(),
        "--force",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(other.join("notes.txt").is_file());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn inspect_and_plan_json_name_their_schema() {
    let v: Value = serde_json::from_str(&ok(&reflex(&[
        "inspect",
        "assets/robots/reflex_arm6.urdf",
        "--json",
    ])))
    .unwrap();
    assert_eq!(schema_of(&v), ("reflex.inspect", 1));
    assert_eq!(v["robot"], "reflex_arm6");
    let text = ok(&reflex(&[
        "plan",
        "scenarios/quiet_cell.ron",
        "--from",
        "home",
        "--to",
        "0.3,0,0,0,0,0",
        "--time",
        "0.5",
        "--json",
    ]));
    assert_eq!(text.lines().count(), 1, "one line");
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(schema_of(&v), ("reflex.plan", 1));
    assert_eq!(v["time"].to_string(), "0.5");
}

/// Reads a binary PLY written by reflex: its header lines and the points.
fn read_ply(path: &Path) -> (Vec<String>, Vec<[f32; 3]>) {
    let bytes = std::fs::read(path).unwrap();
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("a PLY header")
        + 11;
    let header: Vec<String> = String::from_utf8(bytes[..end].to_vec())
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    let n: usize = header
        .iter()
        .find_map(|l| l.strip_prefix("element vertex "))
        .unwrap()
        .parse()
        .unwrap();
    let stride = 12 + 3 + 2;
    assert_eq!(bytes.len() - end, n * stride, "{}", path.display());
    let points = bytes[end..]
        .chunks_exact(stride)
        .map(|c| [0, 1, 2].map(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap())))
        .collect();
    (header, points)
}

#[test]
fn render_camera_file_then_process_reproduces_the_scenario_frame_exactly() {
    let dir = temp("roundtrip");
    let png = dir.join("frame.png");
    let empty = dir.join("empty.png");
    for camera_file in ["camera.json", "camera.ron"] {
        let cam = dir.join(camera_file);
        let text = ok(&reflex(&[
            "render",
            "scenarios/bin_picking.ron",
            "--time",
            "4.5",
            "--raw",
            "--out",
            png.to_str().unwrap(),
            "--camera-file",
            cam.to_str().unwrap(),
        ]));
        let robot_args = text
            .lines()
            .find_map(|l| l.strip_prefix("the robot then (for reflex process): "))
            .expect("render says where the robot was")
            .to_string();
        ok(&reflex(&[
            "render",
            "scenarios/bin_picking.ron",
            "--raw",
            "--out",
            empty.to_str().unwrap(),
        ]));
        let clouds = dir.join(format!("clouds-{camera_file}"));
        let mut args: Vec<String> = [
            "process",
            "--camera",
            cam.to_str().unwrap(),
            "--robot",
            "assets/robots/reflex_arm6.urdf",
            "--baseline",
            dir.join("empty.f32").to_str().unwrap(),
            "--frame",
            dir.join("frame.f32").to_str().unwrap(),
            "--out",
            clouds.to_str().unwrap(),
            "--json",
        ]
        .map(String::from)
        .to_vec();
        args.extend(robot_args.split_whitespace().map(String::from));
        let v: Value = serde_json::from_str(&ok(&reflex(
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
        )))
        .unwrap();
        assert_eq!(schema_of(&v), ("reflex.process", 1));
        assert_eq!(v["base"]["translation"][2], 0.75, "the scenario's base");
        let frame = &v["frames"][0];
        // The box has arrived by 4.5 s: the pipeline finds obstacle points.
        assert!(frame["obstacle_points"].as_u64().unwrap() > 100, "{frame}");

        // The same frame straight from the simulator, projected by its own camera.
        let mut sim = reflex_sim::Simulation::open_with(
            &repo().join("scenarios/bin_picking.ron"),
            &reflex_sim::SimOptions {
                duration: Some(4.5),
                capture: false,
                ..Default::default()
            },
        )
        .unwrap();
        while sim.time() + 1e-9 < 4.5 && !sim.is_finished() {
            sim.step().unwrap();
        }
        let depth = sim.world_mut().capture_now(0).unwrap().depth.clone();
        let mut expected = reflex_core::sensing::PointCloud::default();
        sim.world()
            .camera_projector(0)
            .unwrap()
            .project(&depth, &mut expected)
            .unwrap();

        let stem = clouds.join("frame000_frame");
        let raw = stem.with_file_name("frame000_frame_1_raw.ply");
        let (header, points) = read_ply(&raw);
        assert!(header.iter().any(|l| l.starts_with("comment stage raw")));
        assert_eq!(points.len(), expected.len());
        assert_eq!(
            frame["points_generated"].as_u64().unwrap() as usize,
            expected.len()
        );
        assert!(
            points == expected.points,
            "{camera_file}: the processed frame's points differ from the simulator's"
        );
        // Each stage keeps no more than the one before.
        let counts: Vec<usize> = [
            "1_raw",
            "2_after_robot_filter",
            "3_after_static_filter",
            "4_obstacles",
        ]
        .iter()
        .map(|s| {
            read_ply(&stem.with_file_name(format!("frame000_frame_{s}.ply")))
                .1
                .len()
        })
        .collect();
        assert!(counts.windows(2).all(|w| w[0] >= w[1]), "{counts:?}");
        assert_eq!(counts[3] as u64, frame["obstacle_points"].as_u64().unwrap());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn process_warns_without_a_frame_and_on_a_frame_without_depth() {
    let dir = temp("noframe");
    let png = dir.join("empty.png");
    let cam = dir.join("camera.json");
    ok(&reflex(&[
        "render",
        "scenarios/quiet_cell.ron",
        "--raw",
        "--out",
        png.to_str().unwrap(),
        "--camera-file",
        cam.to_str().unwrap(),
    ]));
    let o = reflex(&[
        "process",
        "--camera",
        cam.to_str().unwrap(),
        "--robot",
        "assets/robots/reflex_arm6.urdf",
        "--baseline",
        dir.join("empty.f32").to_str().unwrap(),
    ]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("warning: no --frame given"), "{err}");
    let o = reflex(&[
        "process",
        "--camera",
        cam.to_str().unwrap(),
        "--robot",
        "assets/robots/reflex_arm6.urdf",
        "--baseline",
        dir.join("empty.f32").to_str().unwrap(),
        "--base",
        "1,2",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--base 1,2"));
    // An all-NaN frame is read and processed, with a warning that no point is not an
    // empty cell; a real frame gets none.
    let pixels = std::fs::metadata(dir.join("empty.f32")).unwrap().len() as usize / 4;
    let nan: Vec<u8> = (0..pixels).flat_map(|_| f32::NAN.to_le_bytes()).collect();
    std::fs::write(dir.join("nan.f32"), nan).unwrap();
    let process = |frame: &str| {
        reflex(&[
            "process",
            "--camera",
            cam.to_str().unwrap(),
            "--robot",
            "assets/robots/reflex_arm6.urdf",
            "--baseline",
            dir.join("empty.f32").to_str().unwrap(),
            "--frame",
            dir.join(frame).to_str().unwrap(),
        ])
    };
    let o = process("nan.f32");
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("nan.f32: no valid depth"), "{err}");
    let o = process("empty.f32");
    ok(&o);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("no valid depth"));
    std::fs::remove_dir_all(&dir).unwrap();
}
