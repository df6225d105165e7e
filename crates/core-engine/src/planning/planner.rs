//! The planner: one object per robot that holds the scene and the obstacle points, and answers
//! "a collision-free, timed path from here to there" queries.

use std::sync::Arc;
use std::time::Instant;

use crate::collision::{DisabledPairs, SceneShape};
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::robot::RobotModel;

use super::budget::{Budget, Deadline};
use super::checker::{Checker, CheckerConfig};
use super::ik::{IkConfig, IkSolution, sampling_bounds, solve_ik_with};
use super::obstacles::ObstacleGroup;
use super::rng::Rng;
use super::rrt_connect::{RrtConfig, SearchEnd, rrt_connect};
use super::shortcut::{path_length, prune, shortcut, smooth};
use super::time_param::{TimingConfig, Trajectory, parameterize};

/// Everything the planner can be told.
#[derive(Debug, Clone)]
pub struct PlannerConfig {
    /// Collision checking (resolutions, scene margin, grid, robot base pose).
    pub checker: CheckerConfig,
    /// Pairs never checked for self-collision: an SRDF's, or [`DisabledPairs::compute`]'s
    /// (default: none; parent and child links are never checked anyway).
    pub disabled_pairs: DisabledPairs,
    /// The tree search.
    pub rrt: RrtConfig,
    /// Random shortcut attempts after the search (default 20: on the benchmark more attempts
    /// shorten the joint-space path by 2 % but add waypoints, each a stop of the rest-to-rest
    /// timing, so the trajectories get longer, and they cost most of the query time).
    pub shortcut_iterations: usize,
    /// Laplacian smoothing passes (default 4).
    pub smoothing_passes: usize,
    /// Velocity and acceleration limits of the trajectory.
    pub timing: TimingConfig,
    /// Inverse kinematics for Cartesian goals.
    pub ik: IkConfig,
    /// Seed of the planner's random numbers; a query and its seed give the same path bit for
    /// bit as long as the time budget does not cut the search short (default 1).
    pub seed: u64,
    /// Start tolerance (default true): a start that violates the obstacle points' inflation
    /// while its exact shapes are free of the points, the scene and itself (a robot stopped
    /// inside the clearance) is accepted, and the path first moves away: see
    /// [`Planner::plan`]. A start in exact collision is always refused.
    pub start_tolerance: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            checker: CheckerConfig::default(),
            disabled_pairs: DisabledPairs::none(),
            rrt: RrtConfig::default(),
            shortcut_iterations: 20,
            smoothing_passes: 4,
            timing: TimingConfig::default(),
            ik: IkConfig::default(),
            seed: 1,
            start_tolerance: true,
        }
    }
}

/// Counters and timings of one query.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanStats {
    /// RRT-Connect iterations (0 when the straight edge was free).
    pub iterations: usize,
    /// Nodes in both trees.
    pub tree_nodes: usize,
    /// Planning checks (spheres) made by the search and smoothing.
    pub planning_checks: u64,
    /// Exact checks made by the final validation.
    pub validation_checks: u64,
    /// Waypoints straight from the search.
    pub raw_waypoints: usize,
    /// Joint-space length of the search's path.
    pub raw_length: f64,
    /// Joint-space length of the final path (radians or metres, Euclidean).
    pub length: f64,
    /// Search time (tree growth), seconds.
    pub search_time: f64,
    /// Shortcutting and smoothing time, seconds.
    pub smoothing_time: f64,
    /// Exact validation time, seconds.
    pub validation_time: f64,
    /// Whole query, time parameterization included, seconds.
    pub total_time: f64,
    /// Start tolerance used, metres: how far the start intruded into the points' inflation
    /// (0 for a start outside it). When > 0 the path begins with the escape (see
    /// [`Planner::plan`]).
    pub start_relief: f64,
    /// Waypoints after the start that belong to the escape (0 without one; the last of them
    /// is the first configuration outside the clearance).
    pub escape_waypoints: usize,
}

/// A planned path.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPath {
    /// Waypoints, start first and goal last, each within the joint limits; every straight
    /// edge between them passed the planning check and the exact validation.
    pub waypoints: Vec<Vec<f64>>,
    /// The waypoints timed within the velocity and acceleration limits.
    pub trajectory: Trajectory,
    /// Counters and timings.
    pub stats: PlanStats,
}

/// A motion planner for one robot (see the [module docs](super)).
#[derive(Debug, Clone)]
pub struct Planner {
    checker: Checker,
    config: PlannerConfig,
    lower: Vec<f64>,
    upper: Vec<f64>,
    velocity: Vec<f64>,
    acceleration: Vec<f64>,
}

impl Planner {
    /// A planner for `model` with checked parameters; no scene, no obstacle points.
    pub fn new(model: impl Into<Arc<RobotModel>>, config: PlannerConfig) -> Result<Self> {
        let model = model.into();
        if !(config.rrt.max_step.is_finite() && config.rrt.max_step > 0.0) {
            return Err(CoreError::Parameter {
                name: "max_step",
                value: config.rrt.max_step,
                message: "must be finite and > 0".into(),
            });
        }
        let (velocity, acceleration) = config.timing.limits(&model)?;
        let (lower, upper) = sampling_bounds(&model);
        let checker = Checker::new(model, &config.disabled_pairs, config.checker.clone())?;
        Ok(Self {
            checker,
            config,
            lower,
            upper,
            velocity,
            acceleration,
        })
    }

    /// The robot.
    pub fn model(&self) -> &Arc<RobotModel> {
        self.checker.model()
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// Changes the seed of the next queries.
    pub fn set_seed(&mut self, seed: u64) {
        self.config.seed = seed;
    }

    /// The collision checker (for direct configuration checks and benchmarks).
    pub fn checker_mut(&mut self) -> &mut Checker {
        &mut self.checker
    }

    /// The velocity and acceleration limits of the trajectories (per joint-vector entry); the
    /// controller's stopping model uses the same.
    pub fn limits(&self) -> (&[f64], &[f64]) {
        (&self.velocity, &self.acceleration)
    }

    /// Replaces the static scene shapes (see [`Checker::set_scene`]: it proves tables for
    /// the boxes, within a node budget; set the scene once, not per frame).
    pub fn set_scene(&mut self, scene: &[SceneShape]) {
        self.checker.set_scene(scene);
    }

    /// Replaces the obstacle points with one set, kept `inflation` metres away.
    pub fn set_obstacle_points(&mut self, points: &[[f32; 3]], inflation: f32) -> Result<()> {
        self.checker
            .set_obstacles(&[ObstacleGroup { points, inflation }])
    }

    /// Replaces the obstacle points with several sets, each with its own inflation (for
    /// example clusters moving at different speeds: [`ObstacleGroup::moving`]).
    pub fn set_obstacle_groups(&mut self, groups: &[ObstacleGroup<'_>]) -> Result<()> {
        self.checker.set_obstacles(groups)
    }

    /// Whether `q` passes the planning check (the joint vector is checked first).
    pub fn is_valid(&mut self, q: &[f64]) -> Result<bool> {
        self.check_input("configuration", q)?;
        Ok(self.checker.valid(q))
    }

    /// The planning edge test with every point's inflation reduced by `relief` (an escape
    /// from a start inside the clearance); the full inflation is back afterwards.
    fn edge_valid_relieved(&mut self, a: &[f64], b: &[f64], relief: f32) -> bool {
        self.checker.set_point_relief(relief);
        let ok = self.checker.edge_valid(a, b, false);
        self.checker.set_point_relief(0.0);
        ok
    }

    fn check_input(&self, which: &str, q: &[f64]) -> Result<()> {
        let model = self.checker.model();
        if q.len() != model.dof() {
            return Err(CoreError::WrongLength {
                what: "joint vector",
                expected: model.dof(),
                actual: q.len(),
            });
        }
        for (value, joint) in q.iter().zip(model.independent_joints()) {
            if !value.is_finite() {
                return Err(CoreError::JointValue {
                    joint: joint.name.clone(),
                    message: format!("{which}: value {value} is not a finite number"),
                });
            }
            if !joint.limits.contains(*value) {
                return Err(CoreError::JointValue {
                    joint: joint.name.clone(),
                    message: format!(
                        "{which}: value {value} is outside the joint limits [{}, {}]",
                        joint.limits.lower, joint.limits.upper
                    ),
                });
            }
        }
        Ok(())
    }

    /// A collision-free, timed path from `from` to `to` (joint vectors within the limits),
    /// searched for at most `budget` (shortcutting and the exact validation included: a query
    /// that runs out of time during validation fails with [`CoreError::NoPathFound`]).
    ///
    /// Start tolerance ([`PlannerConfig::start_tolerance`]): a start whose spheres intrude
    /// `d` metres into the points' inflation, while its exact shapes touch no point, no scene
    /// shape and not themselves, is accepted. The path then begins with an escape edge
    /// checked with every point's inflation reduced by `d` (so along it the robot never comes
    /// closer to the points than it was at the start), that ends at the first configuration
    /// passing the full check. When no straight move gets out (a deep intrusion), the escape
    /// is a chain of short edges, each one lowering the deepest intrusion (or the summed
    /// squares of all) and checked with the inflation reduced by the deepest intrusion at
    /// its own start, so the robot still never comes closer than before ([`PlanStats::escape_waypoints`] counts them). The rest of the path
    /// is planned, shortened and validated with the full inflation. A start in exact collision, or one refused for the scene or
    /// self-collision, is an error as before.
    pub fn plan(
        &mut self,
        from: &[f64],
        to: &[f64],
        budget: impl Into<Budget>,
    ) -> Result<PlannedPath> {
        let t0 = Instant::now();
        let budget = budget.into();
        self.check_input("start", from)?;
        self.check_input("goal", to)?;
        let deadline = Deadline::new(budget, t0);
        self.checker.checks = 0;
        self.checker.set_point_relief(0.0);
        let mut relief = 0.0f32;
        if !self.checker.valid(from)
            && self.config.start_tolerance
            && self.checker.valid_exact_raw_points(from)
        {
            let d = self.checker.point_penetration(from) + 1e-4;
            self.checker.set_point_relief(d);
            if self.checker.valid(from) {
                relief = d;
            }
            self.checker.set_point_relief(0.0);
        }
        if relief == 0.0 && !self.checker.valid(from) {
            let detail = self
                .checker
                .explain(from, true)
                .unwrap_or_else(|| "unknown contact".into());
            return Err(CoreError::ConfigurationInCollision {
                which: "start",
                detail,
            });
        }
        if !self.checker.valid(to) {
            let detail = self
                .checker
                .explain(to, true)
                .unwrap_or_else(|| "unknown contact".into());
            return Err(CoreError::ConfigurationInCollision {
                which: "goal",
                detail,
            });
        }
        let mut rng = Rng::new(self.config.seed);
        let mut stats = PlanStats {
            start_relief: relief as f64,
            ..Default::default()
        };
        // Leaving a stop inside the clearance: the escape first (waypoints from the start to
        // the first configuration outside the clearance, and the relief of each edge), then
        // plan from its end.
        let escape = if relief > 0.0 {
            let found = match self.escape(from, to, relief, &mut rng, &deadline) {
                Some(q) => Some((vec![from.to_vec(), q], vec![relief])),
                None => self.escape_descent(from, to, relief, &mut rng, &deadline),
            };
            match found {
                Some(e) => Some(e),
                None => {
                    return Err(CoreError::NoPathFound {
                        reason: format!(
                            "the start is {:.1} mm inside the clearance and no move out of it was found",
                            relief as f64 * 1e3
                        ),
                        iterations: 0,
                        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
                    });
                }
            }
        } else {
            None
        };
        let from: &[f64] = match &escape {
            Some((w, _)) => w.last().expect("an escape has an end"),
            None => from,
        };
        let raw = if self.checker.edge_valid(from, to, false) {
            vec![from.to_vec(), to.to_vec()]
        } else {
            // Sample within the limits, widened to hold start and goal (continuous joints).
            let lower: Vec<f64> = self
                .lower
                .iter()
                .zip(from.iter().zip(to))
                .map(|(l, (a, b))| l.min(*a).min(*b))
                .collect();
            let upper: Vec<f64> = self
                .upper
                .iter()
                .zip(from.iter().zip(to))
                .map(|(u, (a, b))| u.max(*a).max(*b))
                .collect();
            let (path, end, search) = rrt_connect(
                &mut self.checker,
                &mut rng,
                from,
                to,
                &lower,
                &upper,
                &self.config.rrt,
                &deadline,
            );
            stats.iterations = search.iterations;
            stats.tree_nodes = search.nodes;
            match path {
                Some(p) => p,
                None => {
                    return Err(CoreError::NoPathFound {
                        reason: match end {
                            SearchEnd::Deadline => format!("{budget} spent"),
                            _ => format!(
                                "iteration cap of {} reached",
                                self.config.rrt.max_iterations
                            ),
                        },
                        iterations: search.iterations,
                        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
                    });
                }
            }
        };
        stats.search_time = t0.elapsed().as_secs_f64();
        stats.raw_waypoints = raw.len();
        stats.raw_length = path_length(&raw);

        let t1 = Instant::now();
        let mut path = raw.clone();
        prune(&mut self.checker, &mut path);
        shortcut(
            &mut self.checker,
            &mut rng,
            &mut path,
            self.config.shortcut_iterations,
            &deadline,
        );
        prune(&mut self.checker, &mut path);
        smooth(
            &mut self.checker,
            &mut path,
            self.config.smoothing_passes,
            &deadline,
        );
        stats.smoothing_time = t1.elapsed().as_secs_f64();
        stats.planning_checks = self.checker.checks;

        // The exact shapes have the last word; the sphere check is conservative, so this
        // fails only at the validation's finer resolution, in which case the unsmoothed path
        // is the fallback.
        let t2 = Instant::now();
        // The checks count on through the validation: a check budget covers both.
        let checks_before_validation = self.checker.checks;
        let spent = |t0: Instant| CoreError::NoPathFound {
            reason: format!("{budget} spent during the exact validation"),
            iterations: stats.iterations,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
        };
        if let Some((waypoints, reliefs)) = &escape {
            // The escape edges, exactly, each with its start tolerance.
            self.checker.set_point_relief(relief);
            let mut ok = self.checker.valid_exact(&waypoints[0]);
            for (w, r) in waypoints.windows(2).zip(reliefs) {
                if !ok {
                    break;
                }
                self.checker.set_point_relief(*r);
                ok = self.checker.edge_valid(&w[0], &w[1], true);
            }
            self.checker.set_point_relief(0.0);
            if !ok {
                return Err(CoreError::NoPathFound {
                    reason: "the escape from the clearance failed the exact validation".into(),
                    iterations: stats.iterations,
                    elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
                });
            }
        }
        match self.checker.path_valid_exact_until(&path, Some(&deadline)) {
            Some(true) => {}
            None => return Err(spent(t0)),
            Some(false) => match self.checker.path_valid_exact_until(&raw, Some(&deadline)) {
                Some(true) => path = raw,
                None => return Err(spent(t0)),
                Some(false) => {
                    return Err(CoreError::NoPathFound {
                        reason: "the path failed the exact validation".into(),
                        iterations: stats.iterations,
                        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
                    });
                }
            },
        }
        if let Some((waypoints, _)) = escape {
            stats.escape_waypoints = waypoints.len() - 1;
            // `path` starts at the escape's end.
            let mut full = waypoints;
            full.pop();
            full.extend(path);
            path = full;
        }
        stats.validation_checks = self.checker.checks - checks_before_validation;
        stats.validation_time = t2.elapsed().as_secs_f64();
        stats.length = path_length(&path);
        let trajectory = parameterize(&path, &self.velocity, &self.acceleration);
        stats.total_time = t0.elapsed().as_secs_f64();
        Ok(PlannedPath {
            waypoints: path,
            trajectory,
            stats,
        })
    }

    /// The end of the escape edge for a start `relief` metres inside the clearance: straight
    /// moves from `from`, toward the goal first, then toward random configurations, probed
    /// every two edge resolutions of travel (at most 0.5 m) with the tolerance on; the first
    /// probe that passes the full check ends the escape.
    fn escape(
        &mut self,
        from: &[f64],
        to: &[f64],
        relief: f32,
        rng: &mut Rng,
        deadline: &Deadline,
    ) -> Option<Vec<f64>> {
        const TRIES: usize = 64;
        const MAX_TRAVEL: f64 = 0.5;
        let step = 2.0 * self.config.checker.edge_resolution;
        let mut target = to.to_vec();
        for attempt in 0..TRIES {
            if attempt > 0 {
                if deadline.passed(self.checker.checks) {
                    return None;
                }
                for (k, t) in target.iter_mut().enumerate() {
                    let lo = self.lower[k].min(from[k]);
                    let hi = self.upper[k].max(from[k]);
                    *t = rng.uniform(lo, hi);
                }
            }
            let total = self.checker.travel(from, &target);
            if total <= 0.0 {
                continue;
            }
            let mut prev = from.to_vec();
            let mut k = 1usize;
            loop {
                let t = (k as f64 * step / total).min(1.0);
                let q: Vec<f64> = from
                    .iter()
                    .zip(&target)
                    .map(|(a, b)| a + (b - a) * t)
                    .collect();
                if !self.edge_valid_relieved(&prev, &q, relief) {
                    break;
                }
                if self.checker.valid(&q) {
                    return Some(q);
                }
                if t >= 1.0 || k as f64 * step > MAX_TRAVEL {
                    break;
                }
                prev = q;
                k += 1;
            }
        }
        None
    }

    /// The escape for a start too deep in the clearance for one straight move: greedy
    /// descent on the intrusion. Each round tries moves (12 edge resolutions of travel, 4,
    /// 1.5 or 0.5 where all longer ones fail) down the slope of the summed squared
    /// intrusions ([`Planner::intrusion_slope_move`]), toward the goal and toward random
    /// configurations, each checked with the inflation reduced by the intrusion at the
    /// round's start, and keeps the one that lowers the deepest intrusion most, or else the
    /// slope's move when none lowers it; it ends at the first move that passes the full
    /// check. Returns the waypoints (the start first) and the relief of each edge.
    fn escape_descent(
        &mut self,
        from: &[f64],
        to: &[f64],
        relief: f32,
        rng: &mut Rng,
        deadline: &Deadline,
    ) -> Option<(Vec<Vec<f64>>, Vec<f32>)> {
        const ROUNDS: usize = 64;
        const CANDIDATES: usize = 12;
        // Long moves first (the travel bound overstates the motion near the obstacle); shorter
        // ones where every long one is blocked.
        let res = self.config.checker.edge_resolution;
        let ladder = [12.0 * res, 4.0 * res, 1.5 * res, 0.5 * res];
        let mut waypoints = vec![from.to_vec()];
        let mut reliefs = Vec::new();
        let mut current = relief;
        let mut target = vec![0.0; from.len()];
        let mut best_q = vec![0.0; from.len()];
        let mut q = vec![0.0; from.len()];
        for _ in 0..ROUNDS {
            if deadline.passed(self.checker.checks) {
                return None;
            }
            let cur = waypoints.last().expect("the start").clone();
            // Down the slope of the summed squared intrusions first: every intruding sphere
            // moves it, where moves judged by the deepest one alone can stall (the UR5
            // lifted beside the AGV in `ur5_bin_picking` stopped near 50 mm of 118).
            let slope = self.intrusion_slope_move(&cur, current, &ladder);
            if let Some((q, _, _)) = &slope
                && self.checker.valid(q)
            {
                reliefs.push(current);
                waypoints.push(q.clone());
                return Some((waypoints, reliefs));
            }
            let mut best = f32::INFINITY;
            for (c, step) in
                (0..ladder.len() * CANDIDATES).map(|i| (i % CANDIDATES, ladder[i / CANDIDATES]))
            {
                if c == 0 && best < f32::INFINITY {
                    break;
                }
                if c == 0 {
                    target.copy_from_slice(to);
                } else {
                    for (k, t) in target.iter_mut().enumerate() {
                        let lo = self.lower[k].min(from[k]).min(to[k]);
                        let hi = self.upper[k].max(from[k]).max(to[k]);
                        *t = rng.uniform(lo, hi);
                    }
                }
                let total = self.checker.travel(&cur, &target);
                if total <= 0.0 {
                    continue;
                }
                let f = (step / total).min(1.0);
                for ((x, a), b) in q.iter_mut().zip(&cur).zip(&target) {
                    *x = a + (b - a) * f;
                }
                if !self.edge_valid_relieved(&cur, &q, current) {
                    continue;
                }
                if self.checker.valid(&q) {
                    reliefs.push(current);
                    waypoints.push(q);
                    return Some((waypoints, reliefs));
                }
                let pen = self.checker.point_penetration(&q);
                if pen < best {
                    best = pen;
                    best_q.copy_from_slice(&q);
                }
            }
            // Progress or give up: the deepest intrusion must shrink, or else the summed
            // squares (never with the deepest one past the round's relief: the edges were
            // checked with it).
            let shrinks = best < current - 2e-4;
            match slope {
                Some((q, deepest, _)) if deepest < best || !shrinks => {
                    (best, best_q) = (deepest, q)
                }
                _ if !shrinks => return None,
                _ => {}
            }
            reliefs.push(current);
            waypoints.push(best_q.clone());
            current = (best + 1e-4).min(current);
        }
        None
    }

    /// A move from `cur` down the slope of the summed squared intrusions
    /// ([`Checker::point_intrusion`], forward differences), the longest of `ladder` (travel
    /// bounds) whose edge passes the planning check with the inflation reduced by `relief`
    /// and that lowers the sum by at least 1 %: its end, deepest intrusion and sum.
    fn intrusion_slope_move(
        &mut self,
        cur: &[f64],
        relief: f32,
        ladder: &[f64],
    ) -> Option<(Vec<f64>, f32, f32)> {
        const STEP: f64 = 1e-4;
        let (_, sum) = self.checker.point_intrusion(cur);
        if sum <= 0.0 {
            return None;
        }
        let mut q = cur.to_vec();
        let mut slope = vec![0.0; cur.len()];
        for k in 0..cur.len() {
            q[k] = cur[k] + STEP;
            slope[k] = -((self.checker.point_intrusion(&q).1 - sum) as f64) / STEP;
            q[k] = cur[k];
        }
        let ahead: Vec<f64> = cur.iter().zip(&slope).map(|(a, g)| a + g).collect();
        let total = self.checker.travel(cur, &ahead);
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        for &step in ladder {
            let f = step / total;
            for (k, x) in q.iter_mut().enumerate() {
                *x = (cur[k] + slope[k] * f).clamp(self.lower[k], self.upper[k]);
            }
            if !self.edge_valid_relieved(cur, &q, relief) {
                continue;
            }
            let (deepest, after) = self.checker.point_intrusion(&q);
            if after < 0.99 * sum {
                return Some((q, deepest, after));
            }
        }
        None
    }

    /// Solves IK for `link` at `target` (world frame), keeping only solutions that pass the
    /// planning check; `from` is the first seed (so the nearest branch tends to win).
    pub fn solve_ik(&mut self, from: &[f64], link: &str, target: &Pose) -> Result<IkSolution> {
        self.check_input("IK seed", from)?;
        let model = self.checker.model().clone();
        let base = self.checker.config().base;
        let checker = &mut self.checker;
        solve_ik_with(&model, &base, link, target, &[from], &self.config.ik, |q| {
            checker.valid(q)
        })
    }

    /// A path from `from` to a configuration that puts `link` at `target` (IK, then
    /// [`Planner::plan`]); the IK time counts against a time budget (a check budget is the
    /// planning query's alone).
    pub fn plan_to_pose(
        &mut self,
        from: &[f64],
        link: &str,
        target: &Pose,
        budget: impl Into<Budget>,
    ) -> Result<PlannedPath> {
        let t0 = Instant::now();
        let goal = self.solve_ik(from, link, target)?;
        let left = match budget.into() {
            Budget::Time(d) => Budget::Time(d.saturating_sub(t0.elapsed())),
            Budget::Either { time, checks } => Budget::Either {
                time: time.saturating_sub(t0.elapsed()),
                checks,
            },
            checks => checks,
        };
        let mut path = self.plan(from, &goal.q, left)?;
        path.stats.total_time = t0.elapsed().as_secs_f64();
        Ok(path)
    }
}
