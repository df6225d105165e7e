//! The robot's task: named joint-space waypoints, executed with synchronized trapezoidal
//! profiles within the URDF velocity limits, each as fast as the limits allow or in the time
//! the waypoint's `duration` gives (a timed joint trajectory).

use reflex_core::robot::RobotModel;
use serde::{Deserialize, Serialize};

use super::robot::joint_vector;
use super::text::Source;
use crate::error::Result;
use crate::trajectory::Trajectory;

fn default_one() -> f64 {
    1.0
}
fn default_true() -> bool {
    true
}

/// A named joint-space waypoint of the task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Name (approach, pick, lift, place, return, ...).
    pub name: String,
    /// Joint vector in degrees (revolute joints), in the order of the model's joint vector.
    #[serde(default)]
    pub joints_deg: Option<Vec<f64>>,
    /// Joint vector in radians or metres (instead of `joints_deg`).
    #[serde(default)]
    pub joints: Option<Vec<f64>>,
    /// Seconds the motion to this waypoint takes (a timed task), at least what the velocity
    /// and acceleration limits allow; absent: as fast as they allow. For the first waypoint
    /// it times the motion from the last one (the cycle's closing leg).
    #[serde(default)]
    pub duration: Option<f64>,
}

/// The robot's task: a cycle of joint-space waypoints, executed with synchronized trapezoidal
/// profiles within the URDF velocity limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Waypoints in order; after the last one the cycle goes back to the first.
    pub waypoints: Vec<WaypointSpec>,
    /// Fraction of each joint's URDF velocity limit used (0 to 1].
    #[serde(default = "default_one")]
    pub velocity_scale: f64,
    /// Joint acceleration limit, rad/s^2 (or m/s^2), the same for every joint.
    pub acceleration: f64,
    /// Pause at each waypoint, seconds.
    #[serde(default)]
    pub dwell: f64,
    /// Whether the cycle repeats (otherwise the robot stops at the last waypoint).
    #[serde(default = "default_true")]
    pub repeat: bool,
}

impl TaskSpec {
    /// Checks values that parse but cannot be used.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        let task = self;
        if task.waypoints.is_empty() {
            return Err(source.invalid("task.waypoints", "needs at least one waypoint"));
        }
        if !(task.velocity_scale.is_finite()
            && task.velocity_scale > 0.0
            && task.velocity_scale <= 1.0)
        {
            return Err(source.invalid(
                "task.velocity_scale",
                format!(
                    "is a fraction of the URDF velocity limits: give a number in (0, 1], got {}",
                    task.velocity_scale
                ),
            ));
        }
        if !(task.acceleration.is_finite() && task.acceleration > 0.0) {
            return Err(source.invalid(
                "task.acceleration",
                format!("must be a positive number, got {}", task.acceleration),
            ));
        }
        if !(task.dwell.is_finite() && task.dwell >= 0.0) {
            return Err(source.invalid("task.dwell", format!("must be >= 0 s, got {}", task.dwell)));
        }
        for (i, w) in task.waypoints.iter().enumerate() {
            let at = format!("task.waypoints[{i}] '{}'", w.name);
            match (&w.joints, &w.joints_deg) {
                (Some(v), None) | (None, Some(v)) => {
                    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                        return Err(source.invalid(at, format!("{x} is not a finite number")));
                    }
                }
                _ => {
                    return Err(source.invalid(
                        at,
                        "give exactly one of joints (radians) or joints_deg (degrees)",
                    ));
                }
            }
        }
        for (i, w) in task.waypoints.iter().enumerate() {
            if let Some(d) = w.duration
                && !(d.is_finite() && d > 0.0)
            {
                return Err(source.invalid(
                    format!("task.waypoints[{i}] '{}'.duration", w.name),
                    format!("must be a positive number of seconds, got {d}"),
                ));
            }
        }
        Ok(())
    }

    /// The waypoints as joint vectors of `model` (length and limits checked).
    pub fn waypoints(
        &self,
        model: &RobotModel,
        source: &Source,
    ) -> Result<Vec<(String, Vec<f64>)>> {
        let mut out = Vec::new();
        for (i, w) in self.waypoints.iter().enumerate() {
            let at = format!("task.waypoints[{i}] '{}'", w.name);
            out.push((
                w.name.clone(),
                joint_vector(model, &w.joints, &w.joints_deg, &at, source)?,
            ));
        }
        Ok(out)
    }

    /// The task's trajectory from `start`: every joint's URDF velocity limit times
    /// `velocity_scale`, the common acceleration, the dwell.
    pub fn trajectory(
        &self,
        model: &RobotModel,
        start: &[f64],
        source: &Source,
    ) -> Result<Trajectory> {
        let waypoints = self.waypoints(model, source)?;
        let mut velocity = Vec::new();
        for j in model.independent_joints() {
            let v = j.limits.velocity;
            if !(v.is_finite() && v > 0.0) {
                return Err(source.invalid(
                    "task",
                    format!(
                        "joint '{}' has no velocity limit in the URDF ({v}); the task needs one",
                        j.name
                    ),
                ));
            }
            velocity.push(v * self.velocity_scale);
        }
        let durations: Vec<Option<f64>> = self.waypoints.iter().map(|w| w.duration).collect();
        Trajectory::timed(
            start,
            &waypoints,
            &durations,
            &velocity,
            self.acceleration,
            self.dwell,
            self.repeat,
        )
        .map_err(|(k, fastest)| {
            source.invalid(
                format!("task.waypoints[{k}] '{}'.duration", self.waypoints[k].name),
                format!(
                    "{} s is shorter than the {fastest:.3} s the velocity and acceleration limits allow: give at least that",
                    durations[k].unwrap_or_default()
                ),
            )
        })
    }
}
