//! `reflex bench --planning`: the planner on problems built from the shipped scenarios, robot
//! by robot (the project's arm, the UR5, the Panda).
//!
//! For each scenario with an intruder, the scene is taken at several times while the
//! obstacle is in the cell (static shapes, the obstacle's shape, and the points the
//! scenario's cameras see of it). Each pair of consecutive task waypoints is a problem, solved
//! twice: around the obstacle as a shape, and around its camera points (the grid build from a
//! new cloud included in the time). One core, a 50 ms budget per query. Configuration checks
//! per second are measured on random configurations against each scene's cloud.
//!
//! `--planning --robot URDF` measures any robot without a scenario: seeded random problems
//! between valid configurations above a floor, around a 20,000-point cloud (the surface of a
//! 0.3 m box in its workspace).

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use reflex_core::planning::{CheckerConfig, Planner, PlannerConfig};
use reflex_sim::{SimOptions, Simulation};
use serde::Serialize;

use crate::cli::BenchArgs;
use crate::commands::plan::{collect_scene, resolve_joints};
use crate::error::CliError;
use crate::report::schema::{self, Document};

/// The robots and the scenarios their problems come from.
const GROUPS: [(&str, &[&str]); 3] = [
    ("arm", &["bin_picking", "two_cameras", "drone_flyover"]),
    ("ur5", &["ur5_bin_picking"]),
    ("panda", &["panda_cell"]),
];
pub(crate) const BUDGET: Duration = Duration::from_millis(50);
const CHECK_SAMPLES: usize = 2000;

#[derive(Default)]
pub(crate) struct Results {
    /// Problems whose start or goal is itself in collision (no path can exist): not counted.
    infeasible: usize,
    attempts: usize,
    successes: usize,
    times: Vec<f64>,
    lengths: Vec<f64>,
    checks: u64,
    check_time: f64,
    /// Failed queries, in words (scenario, time, waypoints, the planner's reason).
    failures: Vec<String>,
}

impl Results {
    pub(crate) fn record(
        &mut self,
        outcome: reflex_core::Result<reflex_core::planning::PlannedPath>,
        seconds: f64,
        what: impl FnOnce() -> String,
    ) {
        match outcome {
            Err(reflex_core::CoreError::ConfigurationInCollision { .. }) => self.infeasible += 1,
            Err(e) => {
                self.attempts += 1;
                self.failures.push(format!("{}: {e}", what()));
            }
            Ok(path) => {
                self.attempts += 1;
                self.successes += 1;
                self.times.push(seconds);
                self.lengths.push(path.stats.length);
                self.checks += path.stats.planning_checks + path.stats.validation_checks;
                self.check_time += path.stats.total_time;
            }
        }
    }
}

pub(crate) fn percentile(values: &[f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

pub fn run(args: &BenchArgs) -> Result<(), CliError> {
    let root = Path::new("scenarios");
    if !root.is_dir() {
        return Err(CliError::Input(
            "reflex bench --planning reads scenarios/ from the current folder: run it from the repository root".into(),
        ));
    }
    if let Some(urdf) = &args.robot {
        return crate::commands::bench_planning_any::run(args, urdf);
    }
    let mut groups = Vec::new();
    for (robot, scenarios) in GROUPS {
        let mut shapes = Results::default();
        let mut points = Results::default();
        let mut checks_per_second = Vec::new();
        let mut problems = 0;
        for name in scenarios {
            let path = root.join(format!("{name}.ron"));
            let mut sim = Simulation::open_with(&path, &SimOptions::default())?;
            let waypoints: Vec<String> = sim
                .scenario()
                .task
                .waypoints
                .iter()
                .map(|w| w.name.clone())
                .collect();
            let dt = sim.scenario().simulation.time_step;
            let end = sim.world().total_steps() as f64 * dt;
            let config = PlannerConfig {
                checker: CheckerConfig {
                    base: *sim.world().robot_base(),
                    ..Default::default()
                },
                disabled_pairs: sim.world().disabled_pairs().clone(),
                ..Default::default()
            };
            let mut planner = Planner::new(sim.world().robot().clone(), config)?;
            let mut next_snapshot = 0.0;
            let progress = crate::report::progress::bar(
                sim.world().total_steps(),
                format!("{robot}: {name}"),
                "steps",
            );
            while !sim.is_finished() && sim.time() < end {
                sim.step()?;
                if let Some(bar) = &progress {
                    bar.set_position(sim.world().steps());
                }
                if sim.time() + 1e-9 < next_snapshot {
                    continue;
                }
                let (scene, obstacles, cloud) = collect_scene(&sim)?;
                if obstacles.is_empty() || cloud.is_empty() {
                    next_snapshot = sim.time() + dt;
                    continue;
                }
                next_snapshot = sim.time() + 0.5;
                let clearance = sim.scenario().safety.clearance as f32;
                let queries: Vec<(Vec<f64>, Vec<f64>)> = waypoints
                    .windows(2)
                    .map(|w| {
                        Ok((
                            resolve_joints(&sim, &w[0], "from")?,
                            resolve_joints(&sim, &w[1], "to")?,
                        ))
                    })
                    .collect::<Result<_, CliError>>()?;
                for (k, (from, to)) in queries.iter().enumerate() {
                    problems += 1;
                    let what = || {
                        format!(
                            "{name} at {:.1} s, {} -> {}",
                            sim.time(),
                            waypoints[k],
                            waypoints[k + 1]
                        )
                    };
                    // Around the obstacle's shape.
                    let mut with_shape = scene.clone();
                    with_shape.extend(obstacles.iter().cloned());
                    planner.set_scene(&with_shape);
                    planner.set_obstacle_points(&[], clearance)?;
                    let t = Instant::now();
                    let outcome = planner.plan(from, to, BUDGET);
                    let seconds = t.elapsed().as_secs_f64();
                    shapes.record(outcome, seconds, what);
                    // Around its camera points: a new cloud, so the grid build counts.
                    planner.set_scene(&scene);
                    let t = Instant::now();
                    planner.set_obstacle_points(&cloud, clearance)?;
                    let outcome = planner.plan(from, to, BUDGET);
                    let seconds = t.elapsed().as_secs_f64();
                    points.record(outcome, seconds, what);
                }
                // Configuration checks per second against this cloud, random configurations.
                let (lower, upper): (Vec<f64>, Vec<f64>) = sim
                    .world()
                    .robot()
                    .independent_joints()
                    .map(|j| (j.limits.lower.max(-3.1), j.limits.upper.min(3.1)))
                    .unzip();
                let mut state = 0x9e37_79b9_7f4a_7c15u64;
                let mut next = || {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    (state >> 11) as f64 / (1u64 << 53) as f64
                };
                let configs: Vec<Vec<f64>> = (0..CHECK_SAMPLES)
                    .map(|_| {
                        lower
                            .iter()
                            .zip(&upper)
                            .map(|(lo, hi)| lo + (hi - lo) * next())
                            .collect()
                    })
                    .collect();
                let t = Instant::now();
                for q in &configs {
                    let _ = planner.is_valid(q)?;
                }
                checks_per_second.push(CHECK_SAMPLES as f64 / t.elapsed().as_secs_f64());
            }
            if let Some(bar) = progress {
                bar.finish_and_clear();
            }
        }
        groups.push(Group {
            robot: robot.to_string(),
            scenarios: scenarios.iter().map(|s| s.to_string()).collect(),
            problems,
            shapes,
            points,
            cps: percentile(&checks_per_second, 0.5),
        });
    }
    print(args, &groups)
}

/// One robot's results.
pub(crate) struct Group {
    pub robot: String,
    pub scenarios: Vec<String>,
    pub problems: usize,
    pub shapes: Results,
    pub points: Results,
    /// Random configuration checks per second against the camera points (median).
    pub cps: f64,
}

/// `reflex bench --planning --json` (schema `reflex.bench.planning`, one line).
#[derive(Serialize)]
struct BenchPlanningJson {
    budget_ms: f64,
    robots: Vec<RobotJson>,
}

#[derive(Serialize)]
struct RobotJson {
    robot: String,
    scenarios: Vec<String>,
    problems: usize,
    rows: [RowJson; 2],
    random_configuration_checks_per_second: f64,
}

#[derive(Serialize)]
struct RowJson {
    robot: String,
    obstacles_as: &'static str,
    problems: usize,
    infeasible_skipped: usize,
    success_rate: f64,
    median_ms: f64,
    p95_ms: f64,
    median_length_rad: f64,
    checks_per_second_while_planning: f64,
    failures: Vec<String>,
}

pub(crate) fn print(args: &BenchArgs, groups: &[Group]) -> Result<(), CliError> {
    let ms = |s: f64| s * 1e3;
    let row = |robot: &str, name: &'static str, r: &Results| RowJson {
        robot: robot.to_string(),
        obstacles_as: name,
        problems: r.attempts,
        infeasible_skipped: r.infeasible,
        success_rate: r.successes as f64 / r.attempts.max(1) as f64,
        median_ms: ms(percentile(&r.times, 0.5)),
        p95_ms: ms(percentile(&r.times, 0.95)),
        median_length_rad: percentile(&r.lengths, 0.5),
        checks_per_second_while_planning: r.checks as f64 / r.check_time.max(1e-12),
        failures: r.failures.clone(),
    };
    let mut out = std::io::stdout().lock();
    if args.json {
        let doc = BenchPlanningJson {
            budget_ms: ms(BUDGET.as_secs_f64()),
            robots: groups
                .iter()
                .map(|g| RobotJson {
                    robot: g.robot.clone(),
                    scenarios: g.scenarios.clone(),
                    problems: g.problems,
                    rows: [
                        row(&g.robot, "shapes", &g.shapes),
                        row(&g.robot, "points", &g.points),
                    ],
                    random_configuration_checks_per_second: g.cps,
                })
                .collect(),
        };
        out.write_all(
            Document::new(schema::BENCH_PLANNING, &doc)
                .to_line()
                .map_err(std::io::Error::from)?
                .as_bytes(),
        )?;
        return Ok(());
    }
    writeln!(
        out,
        "reflex bench --planning: consecutive task waypoints, scene every 0.5 s while the obstacle is in the cell; {} ms budget, one core",
        BUDGET.as_millis()
    )?;
    writeln!(out)?;
    writeln!(
        out,
        "| robot | problems from | obstacles as | success | infeasible (skipped) | median ms | p95 ms | median length rad | checks/s while planning | random checks/s vs the cloud |"
    )?;
    writeln!(
        out,
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
    )?;
    for g in groups {
        for (name, r) in [
            ("shapes", &g.shapes),
            ("camera points (grid build included)", &g.points),
        ] {
            if r.attempts + r.infeasible == 0 {
                continue;
            }
            writeln!(
                out,
                "| {} | {} ({} problems) | {name} | {}/{} | {} | {:.2} | {:.2} | {:.3} | {:.0} | {:.0} |",
                g.robot,
                g.scenarios.join(", "),
                g.problems,
                r.successes,
                r.attempts,
                r.infeasible,
                ms(percentile(&r.times, 0.5)),
                ms(percentile(&r.times, 0.95)),
                percentile(&r.lengths, 0.5),
                r.checks as f64 / r.check_time.max(1e-12),
                g.cps
            )?;
        }
    }
    for g in groups {
        for (name, r) in [("shapes", &g.shapes), ("camera points", &g.points)] {
            for f in &r.failures {
                writeln!(out, "failed ({}, {name}): {f}", g.robot)?;
            }
        }
    }
    writeln!(
        out,
        "\nInfeasible: the start or goal waypoint itself lies in the obstacle's clearance at that moment."
    )?;
    Ok(())
}
