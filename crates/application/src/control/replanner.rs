//! The seam between the controller and a planner: what the `Replanning` state asks
//! ([`ReplanRequest`]), what a planner answers ([`Replan`]), and the [`Replanner`] trait. The
//! controller depends on this file only, never on a planner; [`super::replan`] implements it
//! with the core planner.

use super::lookahead::{InflatedBox, LookaheadParams, RobotShapes};
use super::tracking::Obstacle;

/// Wall-clock statistics of the planner calls (not deterministic; never logged).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReplanStats {
    /// Planner calls (queries, a detour may take two).
    pub queries: u64,
    /// Successful answers.
    pub found: u64,
    /// Queries slower than the nominal budget.
    pub over_budget: u64,
    /// Slowest query, seconds.
    pub worst: f64,
    /// All queries together, seconds.
    pub total: f64,
    /// Detours refused because the start touches the static scene.
    pub start_blocked: u64,
}

/// What the planner is asked when the path has cleared after a stop.
#[derive(Debug)]
pub struct ReplanRequest<'a> {
    /// Time.
    pub t: f64,
    /// The robot's joints now.
    pub joints: &'a [f64],
    /// The fused obstacles.
    pub obstacles: &'a [Obstacle],
    /// The obstacle points of each camera's last good frame (world frame).
    pub points: Vec<&'a [[f32; 3]]>,
    /// Per camera and point: the index of its cluster in that camera's frame (`u32::MAX`:
    /// none); an obstacle's `members` name these clusters.
    pub cluster_of: Vec<&'a [u32]>,
    /// The task waypoint to reach (the goal of a detour).
    pub goal: Option<&'a [f64]>,
    /// The task waypoint the robot came from (a retreat candidate).
    pub previous: Option<&'a [f64]>,
    /// An evasion: an obstacle keeps approaching the standing robot; plan a retreat.
    pub evade: bool,
    /// The controller's clearance, metres.
    pub clearance: f64,
    /// Per obstacle (parallel to `obstacles`): its protective separation distance `S_p` with
    /// the robot at rest, metres. A detour that keeps `clearance + S_p` at rest plus a margin
    /// from a parked obstacle can be followed without being stopped again.
    pub protective_at_rest: &'a [f64],
    /// The evasion horizon, seconds.
    pub evade_horizon: f64,
    /// Distance a retreat keeps from an obstacle's swept path, metres.
    pub evade_clearance: f64,
    /// How much later than its own timing the robot, starting from rest, follows a path,
    /// seconds: half the speed ramp from rest to full speed (a linear ramp of the speed
    /// scale lags the path by half its length) plus one control period (the command's
    /// delay).
    pub follow_lag: f64,
    /// The robot's shapes (links and tool), for the retreat's checks. Placed wherever the
    /// controller's tick last placed them (the look-ahead walks the preview), not
    /// necessarily at `joints`: place a clone before use.
    pub robot: &'a RobotShapes,
    /// Whether the original path ahead has been clear for the hold time (and the robot is on
    /// it): resuming it needs no new path.
    pub original_clear: bool,
    /// The obstacles as the look-ahead of a robot leaving rest sees them (able to go in any
    /// direction): a detour must pass that look-ahead over its first moments, or the robot
    /// would be stopped again as soon as it started.
    pub lookahead: &'a [InflatedBox],
    /// The look-ahead's horizon and step.
    pub lookahead_params: LookaheadParams,
}

/// The planner's answer.
#[derive(Debug, Clone, PartialEq)]
pub enum Replan {
    /// Resume the original path.
    ResumeOriginal,
    /// Follow this path (joint configurations, ending at the goal) instead.
    NewPath(Vec<Vec<f64>>),
    /// Move away along this path and hold at its end (an evasion).
    Retreat(Vec<Vec<f64>>),
    /// No path now: wait and ask again.
    NoPath,
}

/// The seam for the planner (issue 6): the `Replanning` state calls it.
pub trait Replanner: Send {
    /// Plans from the request.
    fn replan(&mut self, request: &ReplanRequest<'_>) -> Replan;

    /// Whether it plans around the obstacles (default false: it only resumes the original
    /// path). When true, the robot replans once its surroundings are clear, even while the
    /// original path stays blocked (see [`super::state`]).
    fn plans_around(&self) -> bool {
        false
    }

    /// Wall-clock statistics of its planner calls, if it keeps them (never logged: they are
    /// not deterministic).
    fn stats(&self) -> Option<ReplanStats> {
        None
    }
}

/// The planner used until one is set: always resume the original path.
#[derive(Debug, Clone, Copy, Default)]
pub struct ResumeOriginalPath;

impl Replanner for ResumeOriginalPath {
    fn replan(&mut self, _: &ReplanRequest<'_>) -> Replan {
        Replan::ResumeOriginal
    }
}
