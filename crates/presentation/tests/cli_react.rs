//! `reflex run` with and without the reactive controller.

use std::path::PathBuf;
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn run_prints_the_controller_table_and_no_react_leaves_it_out() {
    let out = std::env::temp_dir().join(format!("reflex-cli-{}-react", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_reflex"))
        .args([
            "run",
            "scenarios/quiet_cell.ron",
            "--duration",
            "0.5",
            "--out",
        ])
        .arg(&out)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for row in [
        "task completed",
        "ground-truth contacts",
        "false stops",
        "detection latency",
        "replans",
    ] {
        assert!(text.contains(row), "{row}: {text}");
    }
    assert!(out.join("timeline.png").exists());
    let o = Command::new(env!("CARGO_BIN_EXE_reflex"))
        .args([
            "run",
            "scenarios/quiet_cell.ron",
            "--duration",
            "0.2",
            "--no-react",
            "--json",
        ])
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(o.status.success());
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(summary.get("control").is_none());
}
