//! The planner behind the controller's `Replanning` state: [`PlanningReplanner`], a
//! [`Replanner`] backed by [`reflex_core::planning::Planner`].
//!
//! A request carries the robot's joints, the fused obstacles with the points of their
//! clusters, and the task's goal (the waypoint the robot heads for) and previous waypoint.
//!
//! - **Detour** (the usual case): plan from the joints now to the goal around the static scene
//!   shapes and every obstacle's points, each kept `clearance + margin + v T` away
//!   ([`ObstacleGroup::moving`]: `v` the obstacle's tracked speed, `T` the path's duration,
//!   first assumed [`ReplanConfig::assumed_duration`], then, when the planned path takes
//!   longer, its own duration in a second query). A *parked* obstacle (tracked speed below
//!   [`ReplanConfig::parked_speed`]) is kept `clearance + S_p(at rest) + parked_margin` away
//!   instead: the robot then passes it slowed in the band, never stopped again beside it. The
//!   answer is [`Replan::NewPath`]; the host follows it and the task continues from the goal.
//! - **Retreat** (an obstacle keeps approaching the standing robot): a retreat configuration is
//!   chosen that is clear of every obstacle's *swept* path (its points moved along its tracked
//!   velocity over the evasion horizon plus the assumed duration): the previous waypoint, the
//!   goal, else the nearest of [`ReplanConfig::retreat_samples`] seeded random configurations.
//!   The path to it is planned against the points now, inflated by their speed times the
//!   path's duration (so during the retreat no obstacle can reach it), starting inside the
//!   clearance if need be (the planner's start tolerance: the first edge never comes closer to
//!   the points). The timed path is then checked against every obstacle moving along its
//!   tracked velocity (allowing for the robot's lag behind the path as it ramps up from
//!   rest, [`ReplanRequest::follow_lag`]): it must keep the evasion clearance from each at
//!   every moment (or, from one already inside it, its distance now). A retreat the
//!   obstacle would still overtake is refused, even where standing still would be hit too:
//!   the robot would meet the obstacle moving instead of at rest. The nearest
//!   [`RETREAT_TRIES`] goals are tried in turn. The answer is [`Replan::Retreat`].
//!
//! - **Resume**: when the original path ahead has been clear for the hold time (and the robot
//!   is on it), [`Replan::ResumeOriginal`]: no detour is needed.
//!
//! No path: [`Replan::NoPath`] (the controller waits and asks again, backing off from every
//! frame to every [`crate::control::reactor::MAX_RETRY_FRAMES`] frames while no path is found).
//!
//! Determinism: each query is seeded from [`ReplanConfig::seed`] and a call counter, and the
//! search ends on its iteration cap ([`ReplanConfig::max_iterations`]) or its check cap
//! ([`ReplanConfig::max_checks`]), never on the clock: the wall-clock limit handed to the
//! planner is [`ReplanConfig::budget`] times [`WALL_CLOCK_SAFETY`], a safety net only, and
//! with [`ReplanConfig::wall_clock`] off (the simulator's runs) there is none, so the same
//! seed gives the same path bit for bit on every machine.
//! The nominal budget (50 ms by default) is what the iteration cap is sized for (a query here
//! takes about 15 ms median); queries over it are counted in [`ReplanStats`] (wall clock,
//! kept out of the event log).

use std::time::{Duration, Instant};

use reflex_core::Pose;
use reflex_core::collision::{DisabledPairs, SceneShape};
use reflex_core::planning::{
    Budget, CheckerConfig, ObstacleGroup, PlannedPath, Planner, PlannerConfig, Rng,
};
use reflex_core::robot::{CollisionShape, RobotModel};

use crate::control::lookahead;
use crate::control::replanner::{Replan, ReplanRequest, ReplanStats, Replanner};
use crate::control::tracking::Obstacle;
use crate::error::Result;

/// One obstacle's points, its speed (m/s) and velocity.
type PointSet = (Vec<[f32; 3]>, f64, [f64; 3]);

/// Retreat goals tried (each a planner query) before the robot stays stopped.
pub const RETREAT_TRIES: usize = 3;

/// Time step of the retreat's check against moving obstacles, seconds.
const RETREAT_CHECK_STEP: f64 = 0.02;

/// Whether the robot, following `trajectory` from rest (up to [`ReplanRequest::follow_lag`]
/// later than its own timing says), stays clear of every obstacle's box moved along its
/// tracked velocity: at every moment it keeps `clearance` from it, or, where the obstacle is
/// already inside `clearance`, at least its distance now. A retreat that the obstacle would
/// still reach is refused: the robot would meet it moving, where staying meets it at rest
/// (ISO/TS 15066 speed and separation monitoring asks for the robot to be stopped before any
/// contact).
fn retreat_keeps_off(
    request: &ReplanRequest<'_>,
    trajectory: &reflex_core::planning::Trajectory,
    clearance: f64,
) -> bool {
    let mut moving = request.robot.clone();
    if moving.place(request.joints).is_err() {
        return false;
    }
    // Per obstacle: what the retreat must keep, from the standing robot to the box where it
    // is now.
    let floors: Vec<f64> = request
        .obstacles
        .iter()
        .map(|o| moving.box_distance_moving(&o.min, &o.max).0.min(clearance) - 1e-3)
        .collect();
    let duration = trajectory.duration();
    let lag = request.follow_lag.max(0.0);
    let steps = (duration / RETREAT_CHECK_STEP).ceil().max(1.0) as usize;
    for k in 0..=steps {
        let tau = duration * k as f64 / steps as f64;
        let Some(point) = trajectory.sample(tau) else {
            return false;
        };
        if moving.place(&point.position).is_err() {
            return false;
        }
        for (o, floor) in request.obstacles.iter().zip(&floors) {
            // Where the robot is at `tau` of its path, the obstacle is somewhere over
            // [tau, tau + lag]: the hull of the box at both ends.
            let (a, b) = (o.velocity * tau, o.velocity * (tau + lag));
            let min = [
                o.min[0] + a.x.min(b.x),
                o.min[1] + a.y.min(b.y),
                o.min[2] + a.z.min(b.z),
            ];
            let max = [
                o.max[0] + a.x.max(b.x),
                o.max[1] + a.y.max(b.y),
                o.max[2] + a.z.max(b.z),
            ];
            if moving.box_distance_moving(&min, &max).0 < *floor {
                return false;
            }
        }
    }
    true
}

/// Whether the robot, leaving rest on `trajectory` (up to [`ReplanRequest::follow_lag`] behind
/// its timing), passes the look-ahead a robot leaving rest gets
/// ([`ReplanRequest::lookahead`]): a detour that fails it would be stopped again at once.
fn leaves_rest_clear(
    request: &ReplanRequest<'_>,
    trajectory: &reflex_core::planning::Trajectory,
) -> bool {
    if request.lookahead.is_empty() {
        return true;
    }
    let params = request.lookahead_params;
    let steps = (params.horizon / params.step).round().max(1.0) as usize;
    let mut preview = Vec::with_capacity(steps);
    for k in 1..=steps {
        let ahead = params.step * k as f64;
        let tau = (ahead - request.follow_lag).clamp(0.0, trajectory.duration());
        let Some(point) = trajectory.sample(tau) else {
            return false;
        };
        preview.push((ahead, point.position));
    }
    let mut robot = request.robot.clone();
    matches!(
        lookahead::check(&mut robot, &preview, request.lookahead, request.clearance),
        Ok(None)
    )
}

/// Whether a tracked obstacle is parked: its speed is known and below `threshold`.
fn is_parked(o: &Obstacle, threshold: f64) -> bool {
    o.speed.is_some_and(|v| v < threshold)
}

/// The wall-clock limit handed to the planner is the nominal budget times this (a safety net:
/// the iteration cap ends searches first).
pub const WALL_CLOCK_SAFETY: u32 = 40;

/// Parameters of the planning replanner.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplanConfig {
    /// Nominal planning budget per query (default 50 ms); see the module docs.
    pub budget: Duration,
    /// Iteration cap of the tree search (default 1500): what ends a failing search.
    pub max_iterations: usize,
    /// Configuration checks per query at most (default 1,000,000, far above what the
    /// iteration cap lets a query make): the machine-independent end of a query.
    pub max_checks: u64,
    /// Whether the wall-clock net ([`WALL_CLOCK_SAFETY`] times the budget) also ends a query
    /// (default true: a host on a machine too slow for its cell still gets an answer in
    /// time). Off, a query's answer never depends on the machine's speed.
    pub wall_clock: bool,
    /// Distance a detour keeps from a moving obstacle's points beyond the clearance, metres
    /// (default 0.05): room for the controller's protective distance on the new path.
    pub margin: f64,
    /// An obstacle whose tracked speed is known and below this is parked, m/s (default 0.05,
    /// above the tracker's noise on a standing box).
    pub parked_speed: f64,
    /// Distance a detour keeps from a parked obstacle's points beyond the clearance plus its
    /// protective distance at rest, metres (default 0.03): the hysteresis that lets the robot
    /// follow the detour, slowed in the band, without being stopped again where it passes
    /// the obstacle.
    pub parked_margin: f64,
    /// Path duration assumed for the first query's motion inflation, seconds (default 1.0).
    pub assumed_duration: f64,
    /// Random retreat candidates tried when neither waypoint is clear (default 300).
    pub retreat_samples: usize,
    /// Random retreat candidates lie within this of the joints now, radians (default 1.2).
    pub retreat_range: f64,
    /// The retreat's path keeps the evasion clearance plus the obstacles' travel over this
    /// long from their points now, seconds (default 0.2).
    pub retreat_reaction: f64,
    /// Seed of the queries (the scenario's seed).
    pub seed: u64,
    /// Fraction of the joints' velocity limits the paths use (the task's), in (0, 1].
    pub velocity_scale: f64,
    /// Acceleration limit of every joint (the task's), rad/s^2.
    pub acceleration: f64,
    /// Link pairs never checked against each other (the robot's SRDF, else computed).
    pub disabled_pairs: DisabledPairs,
}

impl Default for ReplanConfig {
    fn default() -> Self {
        Self {
            budget: Duration::from_millis(50),
            max_iterations: 1500,
            max_checks: 1_000_000,
            wall_clock: true,
            margin: 0.05,
            parked_speed: 0.05,
            parked_margin: 0.03,
            assumed_duration: 1.0,
            retreat_samples: 300,
            retreat_range: 1.2,
            retreat_reaction: 0.2,
            seed: 1,
            velocity_scale: 1.0,
            acceleration: 4.0,
            disabled_pairs: DisabledPairs::none(),
        }
    }
}

/// A [`Replanner`] that plans around the obstacles (see the module docs).
pub struct PlanningReplanner {
    planner: Planner,
    config: ReplanConfig,
    calls: u64,
    /// The last query failed because its start touches the static scene (or an obstacle).
    start_blocked: bool,
    stats: ReplanStats,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl std::fmt::Debug for PlanningReplanner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlanningReplanner")
            .field("calls", &self.calls)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl PlanningReplanner {
    /// A replanner for `model` at `base` with an optional tool `(link index, shape)` (planned
    /// around like a link) among the static `scene` shapes.
    pub fn new(
        model: &RobotModel,
        base: Pose,
        tool: Option<(usize, CollisionShape)>,
        scene: &[SceneShape],
        config: ReplanConfig,
    ) -> Result<Self> {
        let model = match tool {
            Some((link, shape)) => model.with_attached_shape(link, shape)?,
            None => model.clone(),
        };
        let mut pc = PlannerConfig {
            checker: CheckerConfig {
                base,
                ..Default::default()
            },
            seed: config.seed,
            disabled_pairs: config.disabled_pairs.clone(),
            ..Default::default()
        };
        pc.rrt.max_iterations = config.max_iterations.max(1);
        pc.timing.velocity_scale = config.velocity_scale;
        pc.timing.accelerations = Some(vec![config.acceleration; model.dof()]);
        let (lower, upper): (Vec<f64>, Vec<f64>) = model
            .independent_joints()
            .map(|j| {
                let (lo, hi) = (j.limits.lower, j.limits.upper);
                if lo.is_finite() && hi.is_finite() {
                    (lo, hi)
                } else {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                }
            })
            .unzip();
        let mut planner = Planner::new(model, pc)?;
        planner.set_scene(scene);
        Ok(Self {
            planner,
            config,
            calls: 0,
            start_blocked: false,
            stats: ReplanStats::default(),
            lower,
            upper,
        })
    }

    /// Wall-clock statistics so far.
    pub fn stats(&self) -> ReplanStats {
        self.stats
    }

    fn query(&mut self, from: &[f64], to: &[f64]) -> Option<PlannedPath> {
        let seed = self
            .config
            .seed
            .wrapping_mul(0x9e37_79b9_7f4a_7c15)
            .wrapping_add(self.calls);
        self.calls += 1;
        self.start_blocked = false;
        self.planner.set_seed(seed);
        let t0 = Instant::now();
        let budget = if self.config.wall_clock {
            Budget::Either {
                time: self.config.budget * WALL_CLOCK_SAFETY,
                checks: self.config.max_checks,
            }
        } else {
            Budget::Checks(self.config.max_checks)
        };
        let result = self.planner.plan(from, to, budget);
        let spent = t0.elapsed();
        self.stats.queries += 1;
        self.stats.worst = self.stats.worst.max(spent.as_secs_f64());
        self.stats.total += spent.as_secs_f64();
        if spent > self.config.budget {
            self.stats.over_budget += 1;
        }
        match &result {
            Ok(path) => tracing::debug!(
                call = self.calls,
                ms = spent.as_secs_f64() * 1e3,
                duration = path.trajectory.duration(),
                "replanner query found a path"
            ),
            Err(e) => tracing::debug!(
                call = self.calls,
                ms = spent.as_secs_f64() * 1e3,
                from = ?from,
                to = ?to,
                "replanner query failed: {e}"
            ),
        }
        let path = match result {
            Ok(path) => path,
            Err(reflex_core::CoreError::ConfigurationInCollision { which: "start", .. }) => {
                self.start_blocked = true;
                return None;
            }
            Err(_) => return None,
        };
        Some(path)
    }

    /// Sets the obstacles: each obstacle's points (with `sweep`, also its points moved along
    /// its tracked velocity over `sweep` seconds), kept `inflation[k] + speed * time_ahead`
    /// away (`time_ahead`: the whole path's duration without a sweep; with one, only the
    /// margin for the velocity's uncertainty).
    fn set_obstacles(
        &mut self,
        sets: &[PointSet],
        inflation: &[f64],
        time_ahead: f64,
        sweep: Option<f64>,
    ) -> Result<()> {
        let mut swept: Vec<Vec<[f32; 3]>> = Vec::new();
        if let Some(horizon) = sweep {
            for (points, speed, v) in sets {
                let steps = ((speed * horizon) / 0.04).ceil().clamp(0.0, 200.0) as usize;
                let mut out = Vec::with_capacity(points.len() * (steps + 1));
                for k in 0..=steps {
                    let t = if steps == 0 {
                        0.0
                    } else {
                        horizon * k as f64 / steps as f64
                    };
                    let s = [(v[0] * t) as f32, (v[1] * t) as f32, (v[2] * t) as f32];
                    out.extend(
                        points
                            .iter()
                            .map(|p| [p[0] + s[0], p[1] + s[1], p[2] + s[2]]),
                    );
                }
                swept.push(out);
            }
        }
        let groups: Vec<ObstacleGroup<'_>> = if sweep.is_some() {
            swept
                .iter()
                .zip(sets)
                .zip(inflation)
                .map(|((p, (_, speed, _)), inf)| {
                    ObstacleGroup::moving(p, *inf as f32, *speed as f32, time_ahead as f32)
                })
                .collect()
        } else {
            sets.iter()
                .zip(inflation)
                .map(|((p, speed, _), inf)| {
                    ObstacleGroup::moving(p, *inf as f32, *speed as f32, time_ahead as f32)
                })
                .collect()
        };
        self.planner.set_obstacle_groups(&groups)?;
        Ok(())
    }

    fn detour(
        &mut self,
        request: &ReplanRequest<'_>,
        sets: &[PointSet],
        goal: &[f64],
    ) -> Result<Replan> {
        // A parked obstacle stays where it is while the robot passes it: the detour keeps the
        // protective distance at rest from it, so the robot, slowed in the band, is not
        // stopped again beside it. A moving one is kept off its swept path with the margin.
        let inflation: Vec<f64> = request
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let rest = request.protective_at_rest.get(k).copied().unwrap_or(0.0);
                if is_parked(o, self.config.parked_speed) {
                    request.clearance + rest + self.config.parked_margin
                } else {
                    request.clearance + self.config.margin
                }
            })
            .collect();
        let mut assumed = self.config.assumed_duration;
        for _ in 0..2 {
            // A moving obstacle is kept away from where its tracked velocity takes it over
            // the path's duration (its swept path), not from a sphere of radius `v T` around
            // it: an obstacle passing by or moving away leaves a path, where the sphere would
            // swallow the standing robot and the goal until it is metres away (a fast drone:
            // 1.5 m/s x 1 s), and every retry would fail.
            self.set_obstacles(
                sets,
                &inflation,
                self.config.retreat_reaction,
                Some(assumed),
            )?;
            // A goal inside an obstacle's inflation has no path: say so before any search
            // (the planner would first weigh the start against every swept point). The call
            // counts as a query for the seeds of the later ones.
            if !self.planner.is_valid(goal).unwrap_or(false) {
                tracing::debug!("replanner: the goal is inside an obstacle's inflation");
                self.calls += 1;
                return Ok(Replan::NoPath);
            }
            let Some(PlannedPath {
                waypoints: path,
                trajectory,
                ..
            }) = self.query(request.joints, goal)
            else {
                if self.start_blocked {
                    // The robot stands touching the static scene (the tool at a part in the
                    // bin: a grasp): no planned path leaves such a start, the task's own path
                    // does. Wait until that path is clear (the controller then asks with
                    // `original_clear`: resume it).
                    self.stats.start_blocked += 1;
                }
                return Ok(Replan::NoPath);
            };
            // Only a moving obstacle makes the path's duration matter (its sweep); a parked
            // one's tracked speed is noise.
            let duration = trajectory.duration();
            let moving = sets
                .iter()
                .zip(request.obstacles)
                .any(|(s, o)| s.1 > 1e-3 && !is_parked(o, self.config.parked_speed));
            if duration <= assumed + 1e-9 || !moving {
                if !leaves_rest_clear(request, &trajectory) {
                    tracing::debug!(
                        "replanner: the detour's first moments are within an obstacle's reach"
                    );
                    return Ok(Replan::NoPath);
                }
                self.stats.found += 1;
                return Ok(Replan::NewPath(path));
            }
            assumed = duration;
        }
        Ok(Replan::NoPath)
    }

    fn retreat(&mut self, request: &ReplanRequest<'_>, sets: &[PointSet]) -> Result<Replan> {
        let clearance = request.evade_clearance;
        let horizon = request.evade_horizon + self.config.assumed_duration;
        // The path: against the points now, inflated by what they travel in the first
        // moments of the retreat (the rest is the goal's job: clear of the swept path).
        // (Keeping the path itself off the swept path too was tried: the retreats then
        // failed and the AGV of `bin_picking` reached the standing arm.)
        let inflation = vec![clearance; sets.len()];
        self.set_obstacles(sets, &inflation, self.config.retreat_reaction, None)?;
        let mut shapes_at = request.robot.clone();
        let mut clear_of_sweep = |q: &[f64]| -> bool {
            if shapes_at.place(q).is_err() {
                return false;
            }
            request.obstacles.iter().all(|o| {
                let n = ((o.speed.unwrap_or(0.0) * horizon) / 0.05)
                    .ceil()
                    .clamp(0.0, 100.0) as usize;
                (0..=n).all(|k| {
                    let t = if n == 0 {
                        0.0
                    } else {
                        horizon * k as f64 / n as f64
                    };
                    let s = o.velocity * t;
                    let min = [o.min[0] + s.x, o.min[1] + s.y, o.min[2] + s.z];
                    let max = [o.max[0] + s.x, o.max[1] + s.y, o.max[2] + s.z];
                    shapes_at.box_distance_moving(&min, &max).0 >= clearance
                })
            })
        };
        // Retreat goals, best first: the previous waypoint, the goal, then the nearest few
        // random configurations clear of every swept path.
        let mut goals: Vec<Vec<f64>> = Vec::new();
        for c in [request.previous, request.goal].into_iter().flatten() {
            if c.len() == request.joints.len()
                && self.planner.is_valid(c).unwrap_or(false)
                && clear_of_sweep(c)
            {
                goals.push(c.to_vec());
            }
        }
        let mut rng = Rng::new(self.config.seed ^ 0x5eed_0fe7_a5e0 ^ self.calls);
        // The nearest RETREAT_TRIES candidates, nearest first.
        let mut nearest: Vec<(f64, Vec<f64>)> = Vec::with_capacity(RETREAT_TRIES + 1);
        for _ in 0..self.config.retreat_samples {
            // Near the joints now: a short retreat.
            let q: Vec<f64> = (0..request.joints.len())
                .map(|k| {
                    let r = self.config.retreat_range;
                    let lo = self.lower[k].max(request.joints[k] - r);
                    let hi = self.upper[k].min(request.joints[k] + r);
                    rng.uniform(lo, hi.max(lo))
                })
                .collect();
            let d: f64 = q
                .iter()
                .zip(request.joints)
                .map(|(a, b)| (a - b) * (a - b))
                .sum();
            if nearest.len() == RETREAT_TRIES && nearest.last().is_some_and(|b| b.0 <= d) {
                continue;
            }
            if self.planner.is_valid(&q).unwrap_or(false) && clear_of_sweep(&q) {
                let at = nearest.partition_point(|b| b.0 <= d);
                nearest.insert(at, (d, q));
                nearest.truncate(RETREAT_TRIES);
            }
        }
        goals.extend(nearest.into_iter().map(|b| b.1));
        // A retreat must not carry the robot into an obstacle's way: its timed path is
        // checked against each obstacle moving along its tracked velocity and must keep the
        // evasion clearance from it (`retreat_keeps_off`; the first path to pass wins, the
        // robot stays stopped when none does).
        for goal in goals.iter().take(RETREAT_TRIES) {
            let Some(planned) = self.query(request.joints, goal) else {
                continue;
            };
            if retreat_keeps_off(request, &planned.trajectory, clearance) {
                self.stats.found += 1;
                return Ok(Replan::Retreat(planned.waypoints));
            }
            tracing::debug!("replanner: a retreat path would meet a moving obstacle; next goal");
        }
        Ok(Replan::NoPath)
    }

    fn answer(&mut self, request: &ReplanRequest<'_>) -> Result<Replan> {
        let sets: Vec<PointSet> = request
            .obstacles
            .iter()
            .map(|o| obstacle_points(request, o))
            .collect();
        if request.evade {
            return self.retreat(request, &sets);
        }
        if request.original_clear {
            return Ok(Replan::ResumeOriginal);
        }
        match request.goal {
            Some(goal) => {
                let goal = goal.to_vec();
                self.detour(request, &sets, &goal)
            }
            None => Ok(Replan::ResumeOriginal),
        }
    }
}

/// An obstacle's points (from its clusters), its speed (0 while unknown: the controller's
/// look-ahead covers a new obstacle with the unknown-speed default) and velocity.
fn obstacle_points(request: &ReplanRequest<'_>, o: &Obstacle) -> PointSet {
    let mut points = Vec::new();
    for &(cam, cl) in &o.members {
        let (Some(pts), Some(of)) = (request.points.get(cam), request.cluster_of.get(cam)) else {
            continue;
        };
        for (p, c) in pts.iter().zip(of.iter()) {
            if *c as usize == cl {
                points.push(*p);
            }
        }
    }
    let v = o.velocity;
    (points, o.speed.unwrap_or(0.0), [v.x, v.y, v.z])
}

impl Replanner for PlanningReplanner {
    fn replan(&mut self, request: &ReplanRequest<'_>) -> Replan {
        // A request the planner rejects (a joint outside its limits, a start in collision)
        // has no path now.
        self.answer(request).unwrap_or(Replan::NoPath)
    }

    fn plans_around(&self) -> bool {
        true
    }

    fn stats(&self) -> Option<ReplanStats> {
        Some(self.stats)
    }
}
