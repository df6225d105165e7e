//! Sweeps: many randomized runs of one or more cells, in parallel, scored and tabled.
//!
//! Run `k` of a cell is its scenario perturbed by the [`Randomizer`] with seed
//! `first_seed + k` (also the run's seed: camera noise, frame drops), run to its end with the
//! reactive controller, and scored by the simulator's own summary ([`Summary`], the safety
//! audit and the contact classification): a [`RunRow`] per run. The rows add up to a
//! [`TableRow`] per cell and one for all of them ([`SweepTable`]). Planning is deterministic
//! in the simulator (check budgets), each run owns its world and controller, and the rows are
//! kept in run order, so a sweep gives the same table on every machine and for any number of
//! jobs. Any row is reproduced alone by `reflex run SCENARIO --perturb SEED` ([`RunRow::reproduce`]).
//!
//! Definitions of the table's figures:
//!
//! - *contacts*: ground-truth contact episodes, split by whether the robot moved (above the
//!   audit's speed epsilon) at the contact or during it;
//! - *SSM violations*: steps of the safety log that break the speed and separation invariant
//!   ([`reflex_app::host::safety`]);
//! - *stops* and *false stops*: stops for obstacles, and those whose obstacle stayed truly
//!   beyond clearance + `S_p` (with its previewed path) until the robot moved again;
//!   *protective stops*: stops for input faults (stale, frozen or garbage frames);
//! - *task completion*: runs that finished their task's first full cycle;
//! - *worst separation*: the smallest true distance between the robot and an obstacle;
//! - *cycle time*: the first cycle's time over the same cycle unobstructed, averaged over the
//!   runs that completed it;
//! - *availability*: the share of the run's steps in which the robot was working (moving
//!   along its task: executing, slowed, resuming; or done with a task that does not repeat);
//! - *frame age*: the oldest camera's last good frame at a controller step, worst case (the
//!   frame-to-command latency of the step).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use reflex_app::config::Robot;
use reflex_app::control::State;
use serde::Serialize;

use crate::error::{Result, SimError};
use crate::events::{Summary, Unavoidable};
use crate::randomize::{RandomizeConfig, Randomizer};
use crate::scenario::Scenario;
use crate::simulation::{SimOptions, Simulation};

/// The schema name of a sweep's JSON document.
pub const SWEEP_SCHEMA: &str = "reflex.sweep";

/// How to sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepOptions {
    /// Runs per cell.
    pub runs: u64,
    /// Seed of each cell's first run (run `k` has `first_seed + k`).
    pub first_seed: u64,
    /// Runs at once (`None`: one per core).
    pub jobs: Option<usize>,
    /// The randomizer's ranges.
    pub ranges: RandomizeConfig,
    /// Image size instead of each camera's (intrinsics scale with it).
    pub camera_size: Option<(u32, u32)>,
    /// Duration instead of each scenario's, seconds.
    pub duration: Option<f64>,
    /// Arguments after `reflex run SCENARIO --perturb SEED` that reproduce a run with these
    /// options (the ranges file, the camera size, the duration), for [`RunRow::reproduce`].
    pub reproduce_args: Vec<String>,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self {
            runs: 10,
            first_seed: 1,
            jobs: None,
            ranges: RandomizeConfig::default(),
            camera_size: None,
            duration: None,
            reproduce_args: Vec::new(),
        }
    }
}

/// A contact of a run, as listed in its row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ContactRow {
    /// When it began, seconds.
    pub t: f64,
    /// The obstacle.
    pub obstacle: String,
    /// The robot link (or `tool/NAME`) it first touched.
    pub link: Option<String>,
    /// The controller's state then.
    pub state: State,
    /// Whether the robot moved at the contact or during it.
    pub robot_moving: bool,
    /// The robot's fastest point speed over the step into the contact, m/s.
    pub speed_at_contact: f64,
    /// Why no controller could have avoided it (`None`: one could have).
    pub unavoidable: Option<Unavoidable>,
}

impl ContactRow {
    /// Whether some controller could have avoided it.
    pub fn avoidable(&self) -> bool {
        self.unavoidable.is_none()
    }
}

/// One run's figures (see the module docs for their definitions).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunRow {
    /// The scenario's name.
    pub scenario: String,
    /// Its file.
    pub path: String,
    /// The seed (perturbation and run).
    pub seed: u64,
    /// Why the run could not be made (the other figures are then zero).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The obstacles of the perturbed cell.
    pub obstacles: Vec<String>,
    /// Contact episodes with the robot moving.
    pub contacts_moving: u64,
    /// Contact episodes with the robot at rest.
    pub contacts_stationary: u64,
    /// Every contact.
    pub contacts: Vec<ContactRow>,
    /// Steps of the safety log that break the SSM invariant.
    pub ssm_violations: u64,
    /// Stops for obstacles.
    pub stops: u64,
    /// Of those, false stops.
    pub false_stops: u64,
    /// Protective stops for input faults.
    pub protective_stops: u64,
    /// The task's first cycle was completed.
    pub task_completed: bool,
    /// Time of the first cycle, seconds.
    pub cycle_time: Option<f64>,
    /// The same cycle unobstructed, seconds.
    pub unobstructed_cycle_time: f64,
    /// Smallest true separation, metres.
    pub min_true_separation: Option<f64>,
    /// Share of steps the robot was working.
    pub availability: f64,
    /// Oldest frame at a controller step, seconds.
    pub max_frame_age: Option<f64>,
    /// Frames lost on the way to the controller, all cameras.
    pub frames_dropped: u64,
    /// The command that reproduces this run.
    pub reproduce: String,
}

/// The figures of many runs (one cell, or all).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableRow {
    /// The cell's name, or `all`.
    pub scenario: String,
    /// Runs made.
    pub runs: u64,
    /// Runs that could not be made.
    pub failed_runs: u64,
    /// Contact episodes with the robot moving.
    pub contacts_moving: u64,
    /// Contact episodes with the robot at rest.
    pub contacts_stationary: u64,
    /// Of the contacts with the robot moving, those some controller could have avoided.
    pub avoidable_moving: u64,
    /// Of the contacts with the robot at rest, those some motion could have avoided.
    pub avoidable_stationary: u64,
    /// Runs with a contact.
    pub runs_with_contact: u64,
    /// Steps that break the SSM invariant.
    pub ssm_violations: u64,
    /// Runs with such a step.
    pub runs_with_violation: u64,
    /// Stops for obstacles.
    pub stops: u64,
    /// Of those, false stops.
    pub false_stops: u64,
    /// `false_stops / stops` (0 without stops).
    pub false_stop_share: f64,
    /// Protective stops for input faults.
    pub protective_stops: u64,
    /// Runs that completed their task's first cycle.
    pub tasks_completed: u64,
    /// `tasks_completed / runs`.
    pub completion: f64,
    /// Smallest true separation over the runs, metres.
    pub worst_separation: Option<f64>,
    /// The seed of the run with it.
    pub worst_separation_seed: Option<u64>,
    /// Mean of cycle time / unobstructed cycle time over the completed runs.
    pub mean_cycle_ratio: Option<f64>,
    /// Mean availability.
    pub availability: f64,
    /// Oldest frame at a controller step, seconds.
    pub worst_frame_age: Option<f64>,
}

/// A sweep's table: one row per cell and one for all.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepTable {
    /// Per cell, in the order given.
    pub cells: Vec<TableRow>,
    /// All runs.
    pub total: TableRow,
}

/// A sweep's result: the table and every run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// The ranges the runs were drawn from.
    pub ranges: RandomizeConfig,
    /// Runs per cell.
    pub runs_per_cell: u64,
    /// The first run's seed.
    pub first_seed: u64,
    /// The table.
    pub table: SweepTable,
    /// Every run, cell by cell, in seed order.
    pub runs: Vec<RunRow>,
}

/// One cell to sweep: its scenario, robot and randomizer, loaded once.
struct Cell {
    path: PathBuf,
    name: String,
    robot: Robot,
    randomizer: Randomizer,
}

/// Sweeps `scenarios` with `options`, calling `progress` after each run (from the worker
/// that made it). The scenarios are read and checked first: a bad file fails the sweep
/// before any run; a run that fails later is a row with its error.
pub fn sweep(
    scenarios: &[PathBuf],
    options: &SweepOptions,
    progress: &(dyn Fn(&RunRow) + Sync),
) -> Result<SweepReport> {
    if scenarios.is_empty() {
        return Err(SimError::Request(
            "a sweep needs at least one scenario".into(),
        ));
    }
    if options.runs == 0 {
        return Err(SimError::Request("a sweep needs at least one run".into()));
    }
    let cells = scenarios
        .iter()
        .map(|path| {
            let loaded = Scenario::load(path)?;
            let robot = loaded.scenario.robot.load(&loaded.source)?;
            let name = loaded.scenario.name.clone();
            let randomizer = Randomizer::new(loaded, &robot, options.ranges.clone())?;
            Ok(Cell {
                path: path.clone(),
                name,
                robot,
                randomizer,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let jobs: Vec<(usize, u64)> = (0..cells.len())
        .flat_map(|c| (0..options.runs).map(move |k| (c, k)))
        .collect();
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = options.jobs {
        builder = builder.num_threads(n.max(1));
    }
    let pool = builder
        .build()
        .map_err(|e| SimError::Request(format!("cannot start the sweep's threads: {e}")))?;
    let rows: Vec<RunRow> = pool.install(|| {
        jobs.par_iter()
            .map(|&(c, k)| {
                let cell = &cells[c];
                let seed = options.first_seed.wrapping_add(k);
                let row = run_one(cell, seed, options);
                progress(&row);
                row
            })
            .collect()
    });
    let table = SweepTable {
        cells: cells
            .iter()
            .map(|c| {
                let of_cell: Vec<&RunRow> = rows
                    .iter()
                    .filter(|r| r.path == path_text(&c.path))
                    .collect();
                TableRow::of(&c.name, &of_cell)
            })
            .collect(),
        total: TableRow::of("all", &rows.iter().collect::<Vec<_>>()),
    };
    Ok(SweepReport {
        ranges: options.ranges.clone(),
        runs_per_cell: options.runs,
        first_seed: options.first_seed,
        table,
        runs: rows,
    })
}

fn path_text(p: &Path) -> String {
    p.display().to_string()
}

/// Makes one run of a cell: perturbed, simulated, scored.
fn run_one(cell: &Cell, seed: u64, options: &SweepOptions) -> RunRow {
    let path = path_text(&cell.path);
    let mut reproduce = format!("reflex run {path} --perturb {seed}");
    for a in &options.reproduce_args {
        reproduce.push(' ');
        reproduce.push_str(a);
    }
    let result = (|| -> Result<(Vec<String>, Summary, f64, Option<f64>)> {
        let loaded = cell.randomizer.perturb(seed)?;
        let obstacles = loaded
            .scenario
            .obstacles
            .iter()
            .map(|o| o.name.clone())
            .collect();
        let sim_options = SimOptions {
            seed: Some(seed),
            duration: options.duration,
            camera_size: options.camera_size,
            react: true,
            ..Default::default()
        };
        let mut sim = Simulation::with_robot(loaded, cell.robot.clone(), &sim_options)?;
        while !sim.is_finished() {
            sim.step()?;
            sim.drain_events();
        }
        let summary = sim.summary();
        let timeline = sim.timeline();
        let working = timeline
            .iter()
            .filter(|r| r.state.moves() || r.state == State::Completed)
            .count();
        let availability = if timeline.is_empty() {
            0.0
        } else {
            working as f64 / timeline.len() as f64
        };
        let max_frame_age = sim
            .safety_log()
            .iter()
            .filter_map(|s| s.frame_age)
            .reduce(f64::max);
        Ok((obstacles, summary, availability, max_frame_age))
    })();
    let mut row = RunRow {
        scenario: cell.name.clone(),
        path,
        seed,
        error: None,
        obstacles: Vec::new(),
        contacts_moving: 0,
        contacts_stationary: 0,
        contacts: Vec::new(),
        ssm_violations: 0,
        stops: 0,
        false_stops: 0,
        protective_stops: 0,
        task_completed: false,
        cycle_time: None,
        unobstructed_cycle_time: 0.0,
        min_true_separation: None,
        availability: 0.0,
        max_frame_age: None,
        frames_dropped: 0,
        reproduce,
    };
    match result {
        Err(e) => row.error = Some(e.to_string()),
        Ok((obstacles, s, availability, max_frame_age)) => {
            row.obstacles = obstacles;
            row.availability = availability;
            row.max_frame_age = max_frame_age;
            row.frames_dropped = s.cameras.iter().map(|c| c.frames_dropped).sum();
            row.min_true_separation = s
                .obstacles
                .iter()
                .filter_map(|o| o.min_distance)
                .reduce(f64::min);
            if let Some(c) = &s.control {
                row.contacts_moving = c.contacts_moving;
                row.contacts_stationary = c.contacts_stationary;
                row.contacts = c
                    .contact_records
                    .iter()
                    .map(|r| ContactRow {
                        t: r.t,
                        obstacle: r.obstacle.clone(),
                        link: (!r.link.is_empty()).then(|| r.link.clone()),
                        state: r.state,
                        robot_moving: r.robot_moving,
                        speed_at_contact: r.speed_at_contact,
                        unavoidable: r.unavoidable,
                    })
                    .collect();
                row.ssm_violations = c.ssm_audit.violations;
                row.stops = c.stops;
                row.false_stops = c.false_stops;
                row.protective_stops = c.fault_stops;
                row.task_completed = c.task_completed;
                row.cycle_time = c.cycle_time;
                row.unobstructed_cycle_time = c.unobstructed_cycle_time;
            }
        }
    }
    row
}

impl TableRow {
    /// The figures of `rows` under `name`.
    pub fn of(name: &str, rows: &[&RunRow]) -> Self {
        let ok: Vec<&&RunRow> = rows.iter().filter(|r| r.error.is_none()).collect();
        let sum = |f: &dyn Fn(&RunRow) -> u64| ok.iter().map(|r| f(r)).sum::<u64>();
        let count = |f: &dyn Fn(&RunRow) -> bool| ok.iter().filter(|r| f(r)).count() as u64;
        let stops = sum(&|r| r.stops);
        let false_stops = sum(&|r| r.false_stops);
        let tasks_completed = count(&|r| r.task_completed);
        let worst = ok
            .iter()
            .filter_map(|r| r.min_true_separation.map(|d| (d, r.seed)))
            .fold(None, |m: Option<(f64, u64)>, x| match m {
                Some(m) if m.0 <= x.0 => Some(m),
                _ => Some(x),
            });
        let ratios: Vec<f64> = ok
            .iter()
            .filter(|r| r.task_completed && r.unobstructed_cycle_time > 0.0)
            .filter_map(|r| r.cycle_time.map(|c| c / r.unobstructed_cycle_time))
            .collect();
        Self {
            scenario: name.to_string(),
            runs: rows.len() as u64,
            failed_runs: (rows.len() - ok.len()) as u64,
            contacts_moving: sum(&|r| r.contacts_moving),
            contacts_stationary: sum(&|r| r.contacts_stationary),
            avoidable_moving: sum(&|r| {
                r.contacts
                    .iter()
                    .filter(|c| c.robot_moving && c.avoidable())
                    .count() as u64
            }),
            avoidable_stationary: sum(&|r| {
                r.contacts
                    .iter()
                    .filter(|c| !c.robot_moving && c.avoidable())
                    .count() as u64
            }),
            runs_with_contact: count(&|r| !r.contacts.is_empty()),
            ssm_violations: sum(&|r| r.ssm_violations),
            runs_with_violation: count(&|r| r.ssm_violations > 0),
            stops,
            false_stops,
            false_stop_share: if stops > 0 {
                false_stops as f64 / stops as f64
            } else {
                0.0
            },
            protective_stops: sum(&|r| r.protective_stops),
            tasks_completed,
            completion: if ok.is_empty() {
                0.0
            } else {
                tasks_completed as f64 / ok.len() as f64
            },
            worst_separation: worst.map(|w| w.0),
            worst_separation_seed: worst.map(|w| w.1),
            mean_cycle_ratio: (!ratios.is_empty())
                .then(|| ratios.iter().sum::<f64>() / ratios.len() as f64),
            availability: if ok.is_empty() {
                0.0
            } else {
                ok.iter().map(|r| r.availability).sum::<f64>() / ok.len() as f64
            },
            worst_frame_age: ok.iter().filter_map(|r| r.max_frame_age).reduce(f64::max),
        }
    }
}
