//! `reflex run` and `reflex render`: outputs and exit codes.

use std::path::{Path, PathBuf};
use std::process::Output;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("reflex-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn run_writes_the_report_folder_and_a_json_summary() {
    let dir = temp("run");
    let out = dir.join("report");
    let o = reflex(&[
        "run",
        "scenarios/quiet_cell.ron",
        "--duration",
        "0.2",
        "--snapshot",
        "0.1",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["scenario"], "quiet_cell");
    assert_eq!(summary["steps"], 20);
    assert_eq!(summary["cameras"][0]["frames"], 7);
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk, summary);
    let events = std::fs::read_to_string(out.join("events.jsonl")).unwrap();
    assert!(events.lines().count() >= 9, "{events}");
    // The safety log: the documented header and one row per step; the audit in the summary.
    let csv = std::fs::read_to_string(out.join("safety.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], reflex_app::host::safety::CSV_COLUMNS.join(","));
    assert_eq!(lines.len(), 1 + 20, "{csv}");
    assert!(lines[1..].iter().all(|l| l.ends_with(",false")), "{csv}");
    let control = &summary["control"];
    assert_eq!(control["ssm_audit"]["steps"], 20);
    assert_eq!(control["ssm_audit"]["violations"], 0);
    assert_eq!(control["contacts_moving"], 0);
    assert_eq!(control["contacts_stationary"], 0);
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .any(|n| n.starts_with("depth_kinect_t") && n.ends_with(".png")),
        "{names:?}"
    );
    let ply = names
        .iter()
        .find(|n| n.ends_with(".ply"))
        .expect("a PLY cloud");
    let bytes = std::fs::read(out.join(ply)).unwrap();
    assert!(bytes.starts_with(b"ply\nformat binary_little_endian 1.0\n"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_without_argument_uses_the_default_scenario_and_prints_a_summary() {
    let o = reflex(&["run", "--duration", "0.05", "--seed", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("scenario bin_picking (seed 3)"), "{text}");
    assert!(
        text.contains("kinect") && text.contains("agv_box") && text.contains("contacts: 0"),
        "{text}"
    );
}

#[test]
fn render_writes_colour_and_raw_depth() {
    let dir = temp("render");
    let png = dir.join("depth.png");
    let o = reflex(&[
        "render",
        "scenarios/two_cameras.ron",
        "--camera",
        "overhead",
        "--time",
        "0.1",
        "--raw",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(png.exists());
    let raw = std::fs::read(dir.join("depth.f32")).unwrap();
    assert_eq!(raw.len(), 320 * 240 * 4);
    // Straight down from 2.3 m onto the table top (0.75 m) or the bin: planar depth.
    let centre = 120 * 320 + 160;
    let d = f32::from_le_bytes(raw[centre * 4..centre * 4 + 4].try_into().unwrap());
    assert!(d > 1.3 && d < 1.6, "centre depth {d}");
    assert!(Path::new(&dir.join("depth.mm.png")).exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    let dir = temp("bad");
    let bad = dir.join("bad.ron");
    let text = std::fs::read_to_string(repo().join("scenarios/quiet_cell.ron"))
        .unwrap()
        .replace("rate_hz: 30.0,", "rate_hz: 30.0, fps: 30,");
    std::fs::write(&bad, text).unwrap();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["run".into(), "no/such/scenario.ron".into()],
            "no/such/scenario.ron",
        ),
        (
            vec!["run".into(), bad.display().to_string()],
            "unknown field `fps`",
        ),
        (
            vec![
                "render".into(),
                "scenarios/bin_picking.ron".into(),
                "--camera".into(),
                "nope".into(),
                "--out".into(),
                dir.join("x.png").display().to_string(),
            ],
            "kinect",
        ),
        (vec!["run".into(), "--duration=-1".into()], "--duration"),
    ];
    for (args, needle) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = reflex(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(needle),
            "{args:?}: {err}"
        );
    }
    let o = reflex(&["run", bad.to_str().unwrap()]);
    let err = stderr(&o);
    let line = std::fs::read_to_string(&bad)
        .unwrap()
        .lines()
        .position(|l| l.contains("fps"))
        .unwrap()
        + 1;
    assert!(err.contains(&format!("bad.ron:{line}:")), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
