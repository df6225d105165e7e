//! `reflex sweep`: randomized variants of scenarios run in parallel
//! ([`reflex_sim::sweep::sweep`]), one table on stdout, a progress bar on stderr, and with
//! `--out` the table and every run on disk (`sweep.json`, `runs.csv`, `table.txt`).

use std::io::Write;
use std::path::Path;

use reflex_sim::sweep::{RunRow, SWEEP_SCHEMA, SweepOptions, SweepReport, TableRow};

use crate::cli::SweepArgs;
use crate::error::CliError;
use crate::report::schema::Document;

/// The files `--out` writes.
const OUT_FILES: [&str; 3] = ["sweep.json", "runs.csv", "table.txt"];

pub fn run(args: &SweepArgs) -> Result<(), CliError> {
    if args.runs == 0 {
        return Err(CliError::Input("--runs must be at least 1".into()));
    }
    if args.jobs == Some(0) {
        return Err(CliError::Input("--jobs must be at least 1".into()));
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration must be a positive number of seconds, got {d}"
        )));
    }
    let ranges = match &args.perturbations {
        Some(file) => reflex_sim::randomize::RandomizeConfig::load(file)?,
        None => Default::default(),
    };
    if let Some(dir) = &args.out {
        prepare(dir, args.force)?;
    }
    let mut reproduce_args = Vec::new();
    if let Some(file) = &args.perturbations {
        reproduce_args.push(format!("--perturbations {}", file.display()));
    }
    if let Some((w, h)) = args.camera_size {
        reproduce_args.push(format!("--camera-size {w}x{h}"));
    }
    if let Some(d) = args.duration {
        reproduce_args.push(format!("--duration {d}"));
    }
    let options = SweepOptions {
        runs: args.runs,
        first_seed: args.seed,
        jobs: args.jobs,
        ranges,
        camera_size: args.camera_size,
        duration: args.duration,
        reproduce_args,
    };
    let total = args.runs * args.scenarios.len() as u64;
    let bar = crate::report::progress::bar(total, "sweep".into(), "runs");
    let progress = |row: &RunRow| {
        if let Some(bar) = &bar {
            bar.inc(1);
            if !row.contacts.is_empty() || row.ssm_violations > 0 {
                bar.set_message(format!(
                    "sweep (last finding: {} seed {})",
                    row.scenario, row.seed
                ));
            }
        }
    };
    let report = reflex_sim::sweep::sweep(&args.scenarios, &options, &progress)?;
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let mut table = Vec::new();
    write_table(&mut table, &report)?;
    if let Some(dir) = &args.out {
        let json = Document::new(SWEEP_SCHEMA, &report)
            .to_pretty()
            .map_err(std::io::Error::from)?;
        write_file(&dir.join("sweep.json"), json.as_bytes())?;
        let mut csv = Vec::new();
        write_runs_csv(&mut csv, &report.runs)?;
        write_file(&dir.join("runs.csv"), &csv)?;
        write_file(&dir.join("table.txt"), &table)?;
    }
    let mut out = std::io::stdout().lock();
    if args.json {
        Document::new(SWEEP_SCHEMA, &report).write_pretty(&mut out)?;
    } else {
        out.write_all(&table)?;
        if let Some(dir) = &args.out {
            writeln!(out, "written: {} ({})", dir.display(), OUT_FILES.join(", "))?;
        }
    }
    Ok(())
}

/// A new or empty folder, or (with `force`) one holding only an earlier sweep's files.
fn prepare(dir: &Path, force: bool) -> Result<(), CliError> {
    let shown = dir.display();
    if !dir.exists() {
        return std::fs::create_dir_all(dir)
            .map_err(|e| CliError::Output(std::io::Error::new(e.kind(), format!("{shown}: {e}"))));
    }
    if !dir.is_dir() {
        return Err(CliError::Input(format!(
            "--out {shown} is a file, not a folder"
        )));
    }
    let names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| CliError::Input(format!("--out {shown}: cannot read: {e}")))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    let only_sweep = names.iter().all(|n| OUT_FILES.contains(&n.as_str()));
    match (only_sweep, force) {
        (true, true) => Ok(()),
        (true, false) => Err(CliError::Input(format!(
            "--out {shown} holds an earlier sweep: give --force to replace it, or another folder"
        ))),
        (false, _) => Err(CliError::Input(format!(
            "--out {shown} is not empty and holds other files than a sweep's: give an empty or new folder"
        ))),
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), CliError> {
    std::fs::write(path, bytes).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })
}

fn opt(v: Option<f64>, digits: usize, unit: &str) -> String {
    match v {
        Some(v) => format!("{v:.digits$}{unit}"),
        None => "n/a".into(),
    }
}

fn pct(v: f64) -> String {
    format!("{:.1} %", v * 100.0)
}

/// The table: one line per cell and one for all, then every contact and every run with an
/// SSM violation with the command that reproduces it.
pub fn write_table(out: &mut impl Write, report: &SweepReport) -> std::io::Result<()> {
    let t = &report.table;
    writeln!(
        out,
        "sweep: {} runs per scenario, seeds {}..{}",
        report.runs_per_cell,
        report.first_seed,
        report.first_seed + report.runs_per_cell - 1
    )?;
    let header = [
        "scenario",
        "runs",
        "contacts mov/stat",
        "avoidable mov/stat",
        "SSM viol.",
        "stops",
        "false stops",
        "protective",
        "completed",
        "worst sep.",
        "cycle/unobstr.",
        "availability",
        "worst frame age",
    ];
    let mut rows: Vec<[String; 13]> = Vec::new();
    let line = |r: &TableRow| -> [String; 13] {
        [
            r.scenario.clone(),
            if r.failed_runs > 0 {
                format!("{} ({} failed)", r.runs, r.failed_runs)
            } else {
                r.runs.to_string()
            },
            format!("{}/{}", r.contacts_moving, r.contacts_stationary),
            format!("{}/{}", r.avoidable_moving, r.avoidable_stationary),
            format!("{} ({} runs)", r.ssm_violations, r.runs_with_violation),
            r.stops.to_string(),
            format!("{} ({})", r.false_stops, pct(r.false_stop_share)),
            r.protective_stops.to_string(),
            pct(r.completion),
            opt(r.worst_separation, 3, " m"),
            opt(r.mean_cycle_ratio, 2, "x"),
            pct(r.availability),
            opt(r.worst_frame_age.map(|a| a * 1e3), 0, " ms"),
        ]
    };
    for r in &t.cells {
        rows.push(line(r));
    }
    rows.push(line(&t.total));
    let widths: Vec<usize> = (0..header.len())
        .map(|k| {
            rows.iter()
                .map(|r| r[k].chars().count())
                .chain(std::iter::once(header[k].len()))
                .max()
                .unwrap_or(0)
        })
        .collect();
    let print = |out: &mut dyn Write, cells: &[&str]| -> std::io::Result<()> {
        let mut s = String::new();
        for (k, c) in cells.iter().enumerate() {
            if k == 0 {
                s.push_str(&format!("{c:<w$}", w = widths[k]));
            } else {
                s.push_str(&format!("  {c:>w$}", w = widths[k]));
            }
        }
        writeln!(out, "{}", s.trim_end())
    };
    print(out, &header)?;
    for (i, r) in rows.iter().enumerate() {
        if i + 1 == rows.len() && rows.len() > 1 {
            writeln!(
                out,
                "{}",
                "-".repeat(widths.iter().sum::<usize>() + 2 * (widths.len() - 1))
            )?;
        }
        let cells: Vec<&str> = r.iter().map(String::as_str).collect();
        print(out, &cells)?;
    }
    let findings: Vec<&RunRow> = report
        .runs
        .iter()
        .filter(|r| !r.contacts.is_empty() || r.ssm_violations > 0 || r.error.is_some())
        .collect();
    if !findings.is_empty() {
        writeln!(out, "runs with a contact, an SSM violation or an error:")?;
    }
    for r in findings {
        if let Some(e) = &r.error {
            writeln!(out, "  {} seed {}: failed: {e}", r.scenario, r.seed)?;
        }
        for c in &r.contacts {
            writeln!(
                out,
                "  {} seed {}: contact at {:.2} s, {} with {} ({}), robot {} ({:.3} m/s), {}",
                r.scenario,
                r.seed,
                c.t,
                c.obstacle,
                c.link.as_deref().unwrap_or("?"),
                c.state.as_str(),
                if c.robot_moving {
                    "moving"
                } else {
                    "stationary"
                },
                c.speed_at_contact,
                match c.unavoidable {
                    None => "avoidable",
                    Some(reflex_sim::events::Unavoidable::NeverSeen) => "unavoidable: never seen",
                    Some(reflex_sim::events::Unavoidable::SeenInsideProtective) => {
                        "unavoidable: first seen inside clearance + S_p"
                    }
                    Some(reflex_sim::events::Unavoidable::FixedLink) => {
                        "unavoidable: a link no joint moves"
                    }
                    Some(reflex_sim::events::Unavoidable::NoEscape) => {
                        "unavoidable: the obstacle reached the link at every value of its one joint"
                    }
                }
            )?;
        }
        if r.ssm_violations > 0 {
            writeln!(
                out,
                "  {} seed {}: {} SSM violation steps",
                r.scenario, r.seed, r.ssm_violations
            )?;
        }
        writeln!(out, "    reproduce: {}", r.reproduce)?;
    }
    Ok(())
}

/// One CSV row per run.
fn write_runs_csv(out: &mut impl Write, runs: &[RunRow]) -> std::io::Result<()> {
    writeln!(
        out,
        "scenario,seed,error,obstacles,contacts_moving,contacts_stationary,ssm_violations,stops,false_stops,protective_stops,task_completed,cycle_time,unobstructed_cycle_time,min_true_separation,availability,max_frame_age,frames_dropped,reproduce"
    )?;
    let o = |v: Option<f64>| v.map(|x| x.to_string()).unwrap_or_default();
    let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
    for r in runs {
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            quote(&r.scenario),
            r.seed,
            quote(r.error.as_deref().unwrap_or("")),
            quote(&r.obstacles.join(" ")),
            r.contacts_moving,
            r.contacts_stationary,
            r.ssm_violations,
            r.stops,
            r.false_stops,
            r.protective_stops,
            r.task_completed,
            o(r.cycle_time),
            r.unobstructed_cycle_time,
            o(r.min_true_separation),
            r.availability,
            o(r.max_frame_age),
            r.frames_dropped,
            quote(&r.reproduce)
        )?;
    }
    Ok(())
}
