//! `--renderer`: which depth renderer draws a scenario's cameras, and that the run says which.

use std::process::Output;

use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[("RUST_LOG", "info")])
}

/// The `--json` summary of a run that must succeed.
fn summary(args: &[&str]) -> (Value, String) {
    let o = reflex(args);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{args:?} failed: {stderr}");
    (serde_json::from_slice(&o.stdout).expect("JSON"), stderr)
}

const QUICK: [&str; 6] = [
    "run",
    "scenarios/bin_picking.ron",
    "--duration",
    "0.5",
    "--json",
    "--camera-size=128x106",
];

#[test]
fn cpu_is_the_ray_caster_and_the_summary_names_it() {
    let (v, _) = summary(&[&QUICK[..], &["--renderer", "cpu"]].concat());
    assert_eq!(v["camera_renderer"], "cpu ray caster");
}

#[test]
fn auto_chooses_one_and_says_which_and_why() {
    let (v, stderr) = summary(&QUICK);
    let chosen = v["camera_renderer"].as_str().unwrap();
    let line = stderr
        .lines()
        .find(|l| l.contains("cameras: the "))
        .unwrap_or_else(|| panic!("no log line of the choice in: {stderr}"));
    if chosen == "cpu ray caster" {
        assert!(
            line.contains("CPU ray caster ("),
            "the reason is given: {line}"
        );
    } else {
        assert!(chosen.starts_with("gpu depth camera on "), "{chosen}");
        assert!(line.contains("GPU depth camera on"), "{line}");
        assert!(
            !line.contains("software"),
            "auto never takes a software adapter"
        );
    }
}

#[test]
fn an_unknown_renderer_is_refused_with_the_choices() {
    let o = reflex(&[&QUICK[..], &["--renderer", "vulkan"]].concat());
    assert_eq!(o.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("auto") && stderr.contains("cpu") && stderr.contains("gpu"));
}

/// Needs a Vulkan driver (CI: lavapipe from mesa-vulkan-drivers).
#[test]
#[ignore = "needs a Vulkan adapter (Debian: mesa-vulkan-drivers); CI runs it"]
fn gpu_runs_the_default_cell_to_the_same_outcome_as_the_cpu_caster() {
    let run = |renderer: &str| {
        summary(&[
            "run",
            "scenarios/bin_picking.ron",
            "--json",
            "--camera-size=256x212",
            "--renderer",
            renderer,
        ])
        .0
    };
    let gpu = run("gpu");
    let cpu = run("cpu");
    let name = gpu["camera_renderer"].as_str().unwrap();
    assert!(name.starts_with("gpu depth camera on "), "{name}");
    assert_eq!(gpu["contacts"], 0, "no contact with the GPU camera");
    assert_eq!(gpu["cameras"][0]["frames"], cpu["cameras"][0]["frames"]);
    // The controller sees the same obstacle: it stops for it with either camera.
    assert!(gpu["control"]["stops"].as_u64().unwrap() >= 1);
    assert_eq!(gpu["control"]["ssm_audit"]["violations"], 0);
    assert_eq!(
        gpu["control"]["task_completed"], cpu["control"]["task_completed"],
        "gpu {} / cpu {}",
        gpu["control"], cpu["control"]
    );
}
