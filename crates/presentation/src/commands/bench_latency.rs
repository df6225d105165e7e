//! `reflex bench --latency`: the processing time per frame that the latency budget's
//! `T_proc` (`safety.processing_latency`) bounds, measured as the controller measures it
//! (`reflex_app::host::latency`: from a frame's push to the end of the tick that decides on
//! it), over simulated runs of the shipped cells with the project's arm, the UR5 and the
//! Panda at full resolution. Each cell runs twice: alone, and under load (every other core
//! kept busy by spinning threads, so the controller's thread shares the machine). Ticks that
//! call the planner (robot at rest) are counted apart. The rendering of the virtual cameras
//! is not measured.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use reflex_app::host::LatencySummary;
use reflex_sim::{SimOptions, Simulation};
use serde::Serialize;

use crate::cli::BenchArgs;
use crate::error::CliError;
use crate::report::schema::{self, Document};

/// The cells measured: (robot, scenario).
const CELLS: [(&str, &str); 3] = [
    ("arm", "bin_picking"),
    ("ur5", "ur5_bin_picking"),
    ("panda", "panda_cell"),
];

#[derive(Serialize)]
struct Row {
    robot: &'static str,
    scenario: &'static str,
    load: &'static str,
    width: u32,
    height: u32,
    latency: LatencySummary,
}

#[derive(Serialize)]
struct LatencyJson {
    machine: String,
    seconds: f64,
    busy_threads: usize,
    rows: Vec<Row>,
}

/// Keeps `n` threads spinning until dropped.
struct Load {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Load {
    fn new(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 1u64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
                        }
                        std::hint::black_box(x);
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    let seconds = args.seconds.unwrap_or(6.0);
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(CliError::Input(format!(
            "--seconds must be a positive number of simulated seconds, got {}",
            seconds
        )));
    }
    let root = Path::new("scenarios");
    if !root.is_dir() {
        return Err(CliError::Input(
            "reflex bench --latency reads scenarios/ from the current folder: run it from the repository root".into(),
        ));
    }
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let busy = cores.saturating_sub(1).max(1);
    let mut rows = Vec::new();
    for (robot, name) in CELLS {
        for load in ["idle", "loaded"] {
            let _load = (load == "loaded").then(|| Load::new(busy));
            let options = SimOptions {
                react: true,
                duration: Some(seconds),
                ..Default::default()
            };
            let mut sim = Simulation::open_with(&root.join(format!("{name}.ron")), &options)?;
            sim.run_to_end()?;
            let c = sim.controller().expect("the run has a controller");
            let cam = &c.cameras()[0].model;
            rows.push(Row {
                robot,
                scenario: name,
                load,
                width: cam.width(),
                height: cam.height(),
                latency: c.latency().summary(),
            });
        }
    }
    let doc = LatencyJson {
        machine: crate::commands::bench::machine(),
        seconds,
        busy_threads: busy,
        rows,
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        Document::new(schema::BENCH_LATENCY, &doc).write_pretty(&mut out)?;
    } else {
        print_table(&mut out, &doc)?;
    }
    Ok(())
}

fn print_table(out: &mut impl Write, doc: &LatencyJson) -> std::io::Result<()> {
    writeln!(
        out,
        "reflex bench --latency: frame push to the end of its tick, {} simulated s per cell; loaded = {} spinning thread(s)",
        doc.seconds, doc.busy_threads
    )?;
    writeln!(out, "machine: {}", doc.machine)?;
    writeln!(out)?;
    writeln!(
        out,
        "| robot | scenario | load | resolution | periods | p50 ms | p99 ms | max ms | frames p99 ms | tick p99 ms | over T_proc | T_proc ms | planning ticks |"
    )?;
    writeln!(
        out,
        "| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )?;
    for r in &doc.rows {
        let l = &r.latency;
        writeln!(
            out,
            "| {} | {} | {} | {}x{} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {:.1} | {} |",
            r.robot,
            r.scenario,
            r.load,
            r.width,
            r.height,
            l.samples,
            l.p50 * 1e3,
            l.p99 * 1e3,
            l.max * 1e3,
            l.frames_p99 * 1e3,
            l.tick_p99 * 1e3,
            l.over_budget,
            l.budget * 1e3,
            l.planning_ticks
        )?;
    }
    Ok(())
}
