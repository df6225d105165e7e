//! `reflex plan`: paths for shipped scenarios, JSON output, one-line errors with exit code 2.

use std::path::PathBuf;
use std::process::{Command, Output};

fn reflex(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reflex"))
        .args(args)
        .current_dir(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.."))
        .output()
        .expect("the binary runs")
}

#[test]
fn plan_prints_a_path_and_json_is_one_object() {
    let o = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--time",
        "1",
    ]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        text.contains("length") && text.contains("planning"),
        "{text}"
    );
    let o = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--json",
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let w = v["waypoints"].as_array().unwrap();
    assert!(w.len() >= 2);
    assert_eq!(w[0], v["from"]);
    assert_eq!(w[w.len() - 1], v["to"]);
    assert!(v["length"].as_f64().unwrap() > 0.0);
    assert!(v["planning_checks"].as_u64().unwrap() > 0);
    // Deterministic for a seed.
    let again = reflex(&[
        "plan",
        "scenarios/bin_picking.ron",
        "--from",
        "home",
        "--to",
        "place",
        "--json",
        "--seed",
        "3",
    ]);
    let u: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(u["waypoints"], v["waypoints"]);
}

#[test]
fn bad_input_is_one_line_and_exit_code_2() {
    for args in [
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "nowhere",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "1,2",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "1,x,3,4,5,6",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "9,0,0,0,0,0",
            "--to",
            "home",
        ],
        vec![
            "plan",
            "scenarios/bin_picking.ron",
            "--from",
            "home",
            "--to",
            "home",
            "--time=-1",
        ],
        vec!["plan", "no_such.ron", "--from", "home", "--to", "home"],
    ] {
        let o = reflex(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error:"), "{err}");
    }
}
