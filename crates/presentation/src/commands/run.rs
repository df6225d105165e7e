//! `reflex run`: a scenario from start to end, with a summary and (with `--out`) a report
//! folder: `summary.json`, `events.jsonl`, `timeline.png` and `.csv`, depth PNGs and PLY
//! clouds per pipeline stage at chosen times (docs/outputs.md).

use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use reflex_sim::events::write_jsonl;
use reflex_sim::{SimOptions, Simulation, Summary};

use crate::cli::RunArgs;
use crate::commands::depth_image;
use crate::error::CliError;

/// The scenario `reflex run` uses without an argument.
pub const DEFAULT_SCENARIO: &str = "scenarios/bin_picking.ron";

pub fn run(args: &RunArgs) -> Result<(), CliError> {
    let path = args
        .scenario
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_SCENARIO));
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        return Err(CliError::Input(format!(
            "--duration must be a positive number of seconds, got {d}"
        )));
    }
    for &t in &args.snapshots {
        if !(t.is_finite() && t >= 0.0) {
            return Err(CliError::Input(format!(
                "--snapshot must be a time >= 0 s, got {t}"
            )));
        }
    }
    let options = SimOptions {
        seed: args.seed.or(args.perturb),
        duration: args.duration,
        react: !args.no_react,
        camera_size: args.camera_size,
        renderer: crate::commands::renderer::choose(args.renderer)?,
        ..Default::default()
    };
    let mut sim = match args.perturb {
        None => Simulation::open_with(&path, &options)?,
        Some(seed) => {
            let ranges = match &args.perturbations {
                Some(file) => reflex_sim::randomize::RandomizeConfig::load(file)?,
                None => Default::default(),
            };
            let loaded = reflex_sim::Scenario::load(&path)?;
            let robot = loaded.scenario.robot.load(&loaded.source)?;
            let randomizer = reflex_sim::randomize::Randomizer::new(loaded, &robot, ranges)?;
            let perturbed = randomizer.perturb(seed)?;
            if let Some(file) = &args.write_scenario {
                let text = reflex_sim::randomize::to_ron(&perturbed.scenario)
                    .map_err(|e| CliError::Input(format!("cannot write the scenario: {e}")))?;
                std::fs::write(file, text).map_err(|e| {
                    CliError::Output(std::io::Error::new(
                        e.kind(),
                        format!("{}: {e}", file.display()),
                    ))
                })?;
            }
            Simulation::with_robot(perturbed, robot, &options)?
        }
    };
    let total_time = sim.world().total_steps() as f64 * sim.scenario().simulation.time_step;

    let mut report = match &args.out {
        Some(dir) => Some(Report::create(
            args.force,
            dir,
            &args.snapshots,
            total_time,
            &mut sim,
        )?),
        None => None,
    };
    let mut recording = match &args.record {
        Some(path) => Some((
            crate::report::mcap::Recorder::create(path, &sim)?,
            crate::report::stage_pipeline::StagePipeline::new(&mut sim)?,
        )),
        None => None,
    };
    let progress = std::io::stderr().is_terminal().then(|| {
        let bar = indicatif::ProgressBar::new(sim.world().total_steps());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} steps")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        bar.set_message(sim.scenario().name.clone());
        bar
    });

    let started = Instant::now();
    while !sim.is_finished() {
        let step = sim.step()?;
        if let Some((recorder, stages)) = &mut recording {
            recorder.step(&sim, &step.captured, stages)?;
        }
        if let Some(report) = &mut report {
            let events = sim.drain_events();
            let stopped = events.iter().any(|e| {
                matches!(e, reflex_sim::Event::StateChanged(s)
                    if matches!(s.to, reflex_app::control::State::Stopping | reflex_app::control::State::Fault))
            });
            report.events(&events)?;
            for &camera in &step.captured {
                report.snapshot(&sim, camera, step.t)?;
            }
            if stopped {
                report.stop_snapshot(&sim, step.t)?;
            }
        } else {
            sim.drain_events();
        }
        if let Some(bar) = &progress
            && sim.world().steps() % 10 == 0
        {
            bar.set_position(sim.world().steps());
        }
    }
    if let Some(bar) = progress {
        bar.finish_and_clear();
    }
    if let Some((recorder, _)) = recording {
        recorder.finish()?;
    }
    let wall = started.elapsed().as_secs_f64();
    let summary = sim.summary();
    if let Some(report) = &mut report {
        report.events(&sim.drain_events())?;
        report.finish(&summary)?;
        if summary.control.is_some() {
            report.safety_csv(sim.safety_log())?;
            crate::report::plot::write_timeline_png(
                sim.timeline(),
                &format!(
                    "{} (seed {}): separation and speed over {} s",
                    summary.scenario,
                    summary.seed,
                    crate::report::schema::round_to_step(summary.simulated_time, summary.time_step)
                ),
                summary.time_step,
                &report.dir.join("timeline.png"),
            )?;
            crate::report::timeline_csv::write(
                sim.timeline(),
                summary.time_step,
                &report.dir.join("timeline.csv"),
            )?;
        }
    }

    let mut out = std::io::stdout().lock();
    if args.json {
        out.write_all(
            crate::report::summary::to_json(&summary)
                .map_err(std::io::Error::from)?
                .as_bytes(),
        )?;
    } else {
        print_summary(&mut out, &summary, wall)?;
        if let Some(control) = &summary.control {
            print_control(&mut out, &summary, control, sim.controller())?;
        }
        if let Some(report) = &report {
            writeln!(
                out,
                "report: {} ({} snapshot files)",
                report.dir.display(),
                report.written
            )?;
        }
    }
    Ok(())
}

fn print_control(
    out: &mut impl Write,
    s: &Summary,
    c: &reflex_sim::events::ControlSummary,
    controller: Option<&reflex_app::Controller>,
) -> std::io::Result<()> {
    let min_true = s
        .obstacles
        .iter()
        .filter_map(|o| o.min_distance)
        .fold(None, |m: Option<f64>, d| Some(m.map_or(d, |m| m.min(d))));
    let opt = |v: Option<f64>, unit: &str| match v {
        Some(v) => format!("{v:.3} {unit}"),
        None => "n/a".to_string(),
    };
    writeln!(out, "reactive controller:")?;
    let rows = [
        (
            "task completed",
            if c.task_completed {
                "yes".to_string()
            } else {
                "no".to_string()
            },
        ),
        (
            "cycle time",
            format!(
                "{} (unobstructed {:.3} s)",
                opt(c.cycle_time, "s"),
                c.unobstructed_cycle_time
            ),
        ),
        ("ground-truth contacts", s.contacts.to_string()),
        (
            "contacts moving/stationary",
            format!(
                "{} robot moving, {} robot stationary; {} of them avoidable (the others: never \
                 seen, first seen inside clearance + S_p, on a link no joint moves, or on one \
                 its only joint cannot turn out of the obstacle)",
                c.contacts_moving,
                c.contacts_stationary,
                c.contact_records
                    .iter()
                    .filter(|r| r.unavoidable.is_none())
                    .count()
            ),
        ),
        (
            "SSM violations",
            match &c.ssm_audit.worst {
                None => format!("0 of {} steps", c.ssm_audit.steps),
                Some(w) => format!(
                    "{} of {} steps; worst at {:.3} s ({}): measured {:.3} m < S_p {:.3} m, closing at {:.3} m/s",
                    c.ssm_audit.violations,
                    c.ssm_audit.steps,
                    w.t,
                    w.state.as_str(),
                    w.measured_separation,
                    w.s_p,
                    w.approach_speed
                ),
            },
        ),
        (
            "S_p log check",
            format!(
                "{} step(s) whose logged S_p does not add up from its terms",
                c.ssm_audit.term_mismatches
            ),
        ),
        ("min true separation", opt(min_true, "m")),
        ("min measured separation", opt(c.min_measured_distance, "m")),
        ("stops (obstacles)", c.stops.to_string()),
        ("false stops", c.false_stops.to_string()),
        ("protective stops (faults)", c.fault_stops.to_string()),
        (
            "detection latency",
            if c.detection_latencies.is_empty() {
                "n/a (no true entry into clearance + S_p while moving)".to_string()
            } else {
                let max = c
                    .detection_latencies
                    .iter()
                    .copied()
                    .fold(f64::MIN, f64::max);
                let mean =
                    c.detection_latencies.iter().sum::<f64>() / c.detection_latencies.len() as f64;
                format!(
                    "mean {mean:.3} s, max {max:.3} s over {} entries (true entry into clearance + S_p while moving -> stop decision)",
                    c.detection_latencies.len()
                )
            },
        ),
        ("latency budget", {
            let l = &c.latency_budget;
            format!(
                "T_r {:.1} ms = frame period {:.1} + frame age {:.1} + processing {:.1} + command {:.1}; then brake delay {:.1} ms",
                l.reaction_time * 1e3,
                l.frame_period * 1e3,
                l.frame_age * 1e3,
                l.processing * 1e3,
                l.command * 1e3,
                l.brake_delay * 1e3
            )
        }),
        ("Z_d", {
            c.sensing_budget
                .iter()
                .map(|b| {
                    format!(
                        "{:.3} m (camera {}: model {:.4} m at {:.2} m)",
                        b.z_d, b.camera, b.z_d_model, b.range
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        }),
        ("missed entries", c.missed_entries.to_string()),
        ("state changes", c.transitions.to_string()),
        ("replans", c.replans.to_string()),
        ("final state", format!("{:?}", c.final_state).to_lowercase()),
    ];
    for (k, v) in rows {
        writeln!(out, "  {k:<26} {v}")?;
    }
    for r in &c.contact_records {
        writeln!(
            out,
            "    contact at {:.3} s with {} ({}): robot {} ({:.3} m/s at contact, {:.3} m/s at most)",
            r.t,
            r.obstacle,
            r.state.as_str(),
            if r.robot_moving {
                "moving"
            } else {
                "stationary"
            },
            r.speed_at_contact,
            r.max_robot_speed
        )?;
    }
    if let Some(ctrl) = controller {
        let t = ctrl.reactor().timing();
        if t.frames > 0 {
            let n = t.frames as f64 * 1e-3;
            let total = t.total;
            writeln!(
                out,
                "  pipeline per frame (wall)  generate {:.2} ms, robot filter {:.2} ms, static filter {:.2} ms, clusters {:.2} ms, detect {:.2} ms; worst {:.2} ms (modelled latency {:.1} ms)",
                total.generate / n,
                total.robot_filter / n,
                total.static_filter / n,
                total.clusters / n,
                total.detect / n,
                t.worst * 1e3,
                c.modelled_latency * 1e3
            )?;
        }
        let l = ctrl.latency().summary();
        if l.samples > 0 {
            writeln!(
                out,
                "  processing per period (wall, frames + tick)  p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; {} of {} periods over T_proc = {:.1} ms",
                l.p50 * 1e3,
                l.p99 * 1e3,
                l.max * 1e3,
                l.over_budget,
                l.samples,
                l.budget * 1e3
            )?;
            if l.over_budget > 0 {
                writeln!(
                    out,
                    "  note: S_p assumed T_proc = {:.1} ms; on this machine some periods took longer: raise safety.processing_latency above the p99 (the simulation itself stays deterministic: it uses the modelled T_proc)",
                    l.budget * 1e3
                )?;
            }
        }
        if let Some(p) = ctrl.replan_stats().filter(|p| p.queries > 0) {
            writeln!(
                out,
                "  planner queries (wall)     {} ({} found), mean {:.2} ms, worst {:.2} ms, {} over the budget",
                p.queries,
                p.found,
                p.total / p.queries as f64 * 1e3,
                p.worst * 1e3,
                p.over_budget
            )?;
        }
    }
    Ok(())
}

fn print_summary(out: &mut impl Write, s: &Summary, wall: f64) -> std::io::Result<()> {
    writeln!(
        out,
        "scenario {} (seed {}): {:.2} s simulated in {} steps of {} s ({wall:.2} s wall time)",
        s.scenario, s.seed, s.simulated_time, s.steps, s.time_step
    )?;
    writeln!(out, "task: {} waypoint arrivals", s.waypoints_reached)?;
    writeln!(out, "cameras (drawn by the {}):", s.camera_renderer)?;
    for c in &s.cameras {
        writeln!(
            out,
            "  {:<12} {:>4} x {:<4} {:>5.1} Hz  {:>5} frames ({} with obstacle pixels)",
            c.name, c.width, c.height, c.rate_hz, c.frames, c.frames_with_obstacle
        )?;
    }
    writeln!(out, "obstacles (ground truth, parry3d distances):")?;
    if s.obstacles.is_empty() {
        writeln!(out, "  none")?;
    }
    for o in &s.obstacles {
        let min = match (o.min_distance, o.min_distance_time, &o.min_distance_link) {
            (Some(d), Some(t), Some(link)) => format!("min distance {d:.3} m at {t:.2} s ({link})"),
            _ => "never present".to_string(),
        };
        let contact = match (o.first_contact, &o.first_contact_link) {
            (Some(t), Some(link)) => format!(
                "{} contact(s), first at {t:.2} s with {link}, {} steps in contact",
                o.contacts, o.contact_steps
            ),
            _ => "no contact".to_string(),
        };
        writeln!(out, "  {:<12} {min}; {contact}", o.name)?;
    }
    writeln!(out, "contacts: {}", s.contacts)
}

/// The `--out` folder being written.
struct Report {
    dir: PathBuf,
    events: BufWriter<std::fs::File>,
    /// Snapshot times still to write, per camera.
    pending: Vec<Vec<f64>>,
    written: usize,
    stages: crate::report::stage_pipeline::StagePipeline,
}

impl Report {
    fn create(
        force: bool,
        dir: &Path,
        snapshots: &[f64],
        total_time: f64,
        sim: &mut Simulation,
    ) -> Result<Self, CliError> {
        let cameras = sim.world().camera_names().len();
        crate::report::out_dir::prepare(dir, force)?;
        let path = dir.join("events.jsonl");
        let events = std::fs::File::create(&path).map_err(|e| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })?;
        let mut times: Vec<f64> = if snapshots.is_empty() {
            vec![total_time / 2.0]
        } else {
            snapshots.to_vec()
        };
        times.sort_by(f64::total_cmp);
        Ok(Self {
            dir: dir.to_path_buf(),
            events: BufWriter::new(events),
            pending: vec![times; cameras],
            written: 0,
            stages: crate::report::stage_pipeline::StagePipeline::new(sim)?,
        })
    }

    fn events(&mut self, events: &[reflex_sim::Event]) -> Result<(), CliError> {
        write_jsonl(events, &mut self.events)?;
        Ok(())
    }

    /// Writes the frame just captured by `camera` if a snapshot time has come.
    fn snapshot(&mut self, sim: &Simulation, camera: usize, t: f64) -> Result<(), CliError> {
        let due = self.pending[camera].first().is_some_and(|&s| t + 1e-9 >= s);
        if !due {
            return Ok(());
        }
        while self.pending[camera].first().is_some_and(|&s| t + 1e-9 >= s) {
            self.pending[camera].remove(0);
        }
        self.write_frame(
            sim,
            camera,
            &format!("{}_t{:07.3}", sim.world().camera_names()[camera], t),
        )
    }

    /// Writes a camera's latest frame as `depth_STEM.png` (colour, with its colour bar),
    /// `depth_STEM.mm.png` (16-bit millimetres) and `cloud_STEM_N_STAGE.ply` per pipeline
    /// stage (nothing when the camera has no frame yet).
    fn write_frame(&mut self, sim: &Simulation, camera: usize, stem: &str) -> Result<(), CliError> {
        let Some((frame, _)) = sim.world().camera_frame(camera) else {
            return Ok(());
        };
        depth_image::write_colour_png(frame, &self.dir.join(format!("depth_{stem}.png")))?;
        depth_image::write_mm_png(frame, &self.dir.join(format!("depth_{stem}.mm.png")))?;
        let clouds = self
            .stages
            .write(sim, camera, &self.dir.join(format!("cloud_{stem}")))?;
        self.written += 2 + clouds.len();
        Ok(())
    }

    /// Writes every camera's latest frame at a stop decision (depth PNG and PLY).
    fn stop_snapshot(&mut self, sim: &Simulation, t: f64) -> Result<(), CliError> {
        for camera in 0..sim.world().camera_names().len() {
            let stem = format!("stop_{}_t{:07.3}", sim.world().camera_names()[camera], t);
            self.write_frame(sim, camera, &stem)?;
        }
        Ok(())
    }

    /// Writes the controller's safety log as `safety.csv`.
    fn safety_csv(&mut self, log: &[reflex_app::host::SafetySample]) -> Result<(), CliError> {
        let path = self.dir.join("safety.csv");
        let io = |e: std::io::Error| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        };
        let file = std::fs::File::create(&path).map_err(io)?;
        let mut w = BufWriter::new(file);
        reflex_app::host::safety::write_csv(log, &mut w).map_err(io)?;
        w.flush().map_err(io)?;
        Ok(())
    }

    fn finish(&mut self, summary: &Summary) -> Result<(), CliError> {
        self.events.flush()?;
        let path = self.dir.join("summary.json");
        let text = crate::report::summary::to_json(summary).map_err(std::io::Error::from)?;
        std::fs::write(&path, text).map_err(|e| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })?;
        Ok(())
    }
}
