//! `reflex sweep`: a few randomized runs whose table adds up from the per-run rows, the same
//! document for any number of jobs, a row that `reflex run --perturb` reproduces, the files
//! of `--out`, and bad input refused.

use std::process::Output;

use serde_json::Value;

fn reflex(args: &[&str]) -> Output {
    reflex_tests::run_in_workspace(env!("CARGO_BIN_EXE_reflex"), args, &[])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Quick runs: small images, 2 s of the cell.
const QUICK: [&str; 4] = ["--duration", "2", "--camera-size", "128x106"];

fn sweep_json(jobs: &str) -> Value {
    let mut args = vec![
        "sweep",
        "scenarios/bin_picking.ron",
        "scenarios/ur5_bin_picking.ron",
        "--runs",
        "2",
        "--seed",
        "7",
        "--jobs",
        jobs,
        "--json",
    ];
    args.extend(QUICK);
    let o = reflex(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

#[test]
fn the_table_adds_up_from_the_rows_and_a_row_reproduces() {
    let doc = sweep_json("2");
    assert_eq!(doc["schema"], "reflex.sweep");
    assert_eq!(doc["runs_per_cell"], 2);
    let runs = doc["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 4);
    let seeds: Vec<u64> = runs.iter().map(|r| u(&r["seed"])).collect();
    assert_eq!(seeds, [7, 8, 7, 8]);
    let cells = doc["table"]["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2);
    assert_eq!(cells[0]["scenario"], "bin_picking");
    assert_eq!(cells[1]["scenario"], "ur5_bin_picking");
    let total = &doc["table"]["total"];
    for field in [
        "runs",
        "contacts_moving",
        "contacts_stationary",
        "ssm_violations",
        "stops",
        "false_stops",
        "protective_stops",
        "tasks_completed",
    ] {
        let by_cells: u64 = cells.iter().map(|c| u(&c[field])).sum();
        assert_eq!(u(&total[field]), by_cells, "{field}");
    }
    for (field, row_field) in [
        ("contacts_moving", "contacts_moving"),
        ("contacts_stationary", "contacts_stationary"),
        ("ssm_violations", "ssm_violations"),
        ("stops", "stops"),
        ("false_stops", "false_stops"),
        ("protective_stops", "protective_stops"),
    ] {
        let by_rows: u64 = runs.iter().map(|r| u(&r[row_field])).sum();
        assert_eq!(u(&total[field]), by_rows, "{field}");
    }
    let completed = runs.iter().filter(|r| r["task_completed"] == true).count() as u64;
    assert_eq!(u(&total["tasks_completed"]), completed);
    let worst = runs
        .iter()
        .filter_map(|r| r["min_true_separation"].as_f64())
        .fold(f64::INFINITY, f64::min);
    if worst.is_finite() {
        assert_eq!(total["worst_separation"].as_f64().unwrap(), worst);
    }
    let mean_availability = runs
        .iter()
        .map(|r| r["availability"].as_f64().unwrap())
        .sum::<f64>()
        / 4.0;
    assert!((total["availability"].as_f64().unwrap() - mean_availability).abs() < 1e-12);
    // Each row names the command that reproduces it; running it gives the row's figures.
    let row = &runs[3];
    let command = row["reproduce"].as_str().unwrap();
    assert_eq!(
        command,
        "reflex run scenarios/ur5_bin_picking.ron --perturb 8 --camera-size 128x106 --duration 2"
    );
    let args: Vec<&str> = command.split(' ').skip(1).chain(["--json"]).collect();
    let o = reflex(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: Value = serde_json::from_slice(&o.stdout).unwrap();
    let control = &summary["control"];
    for field in [
        "contacts_moving",
        "contacts_stationary",
        "stops",
        "false_stops",
    ] {
        assert_eq!(control[field], row[field], "{field}");
    }
    assert_eq!(control["ssm_audit"]["violations"], row["ssm_violations"]);
    assert_eq!(control["fault_stops"], row["protective_stops"]);
    assert_eq!(control["task_completed"], row["task_completed"]);
    let obstacles: Vec<&str> = summary["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["name"].as_str().unwrap())
        .collect();
    let row_obstacles: Vec<&str> = row["obstacles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    assert_eq!(obstacles, row_obstacles);
}

#[test]
fn one_job_or_two_give_the_same_document() {
    assert_eq!(sweep_json("1"), sweep_json("2"));
}

#[test]
fn the_table_prints_and_out_writes_every_file() {
    let dir = std::env::temp_dir().join(format!("reflex-cli-{}-sweep", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    let out = dir.join("sweep");
    let mut args = vec![
        "sweep",
        "scenarios/quiet_cell.ron",
        "--runs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(QUICK);
    let o = reflex(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for words in [
        "scenario",
        "contacts mov/stat",
        "SSM viol.",
        "false stops",
        "availability",
        "quiet_cell",
        "all",
    ] {
        assert!(text.contains(words), "{words}: {text}");
    }
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(doc["runs"].as_array().unwrap().len(), 2);
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.lines().next().unwrap().starts_with("scenario,seed,"));
    let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
    assert!(text.starts_with(&table), "{table}\n---\n{text}");
    // An earlier sweep is kept unless --force.
    let o = reflex(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    args.push("--force");
    assert!(reflex(&args).status.success());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_is_refused_before_any_run() {
    for (args, words) in [
        (
            vec!["sweep", "scenarios/quiet_cell.ron", "--runs", "0"],
            "--runs",
        ),
        (vec!["sweep", "scenarios/nope.ron"], "nope.ron"),
        (
            vec!["sweep", "scenarios/quiet_cell.ron", "--camera-size", "12x"],
            "12x",
        ),
        (
            vec![
                "sweep",
                "scenarios/quiet_cell.ron",
                "--perturbations",
                "scenarios/nope.ron",
            ],
            "nope.ron",
        ),
    ] {
        let o = reflex(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(words), "{args:?}: {}", stderr(&o));
    }
}
