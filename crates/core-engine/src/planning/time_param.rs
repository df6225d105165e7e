//! Time parameterization of a piecewise-linear joint path within velocity and acceleration
//! limits.
//!
//! Each segment is traversed rest to rest with a synchronized trapezoidal profile: all joints
//! follow one path parameter `s` in `[0, 1]` with the largest speed `V = min_j v_j / |dq_j|` and
//! acceleration `A = min_j a_j / |dq_j|` that keep every joint within its limits; the result is
//! the time-optimal rest-to-rest motion along the straight segment. Stopping at each waypoint
//! keeps the robot exactly on the checked path (a blend would leave it), and shortcutting
//! leaves few waypoints.
//!
//! Limits: velocities from the URDF (`<limit velocity>`), scaled by `velocity_scale`; joints
//! without one use `default_velocity`. URDF has no acceleration limits, so they are a
//! parameter: `accelerations` per joint when given, else `v_j / acceleration_time` (full speed
//! in `acceleration_time` seconds, 0.25 s by default). The controller's stopping model must use
//! the same numbers: [`TimingConfig::limits`] gives them.

use crate::error::{CoreError, Result};
use crate::robot::RobotModel;

/// Limits of the time parameterization.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingConfig {
    /// Fraction of the URDF velocity limits used, in `(0, 1]` (default 1).
    pub velocity_scale: f64,
    /// Speed of joints whose URDF gives none (rad/s or m/s, default 1).
    pub default_velocity: f64,
    /// Per joint-vector entry acceleration limits (rad/s^2 or m/s^2); `None`: derived from
    /// `acceleration_time`.
    pub accelerations: Option<Vec<f64>>,
    /// Time to reach full speed when `accelerations` is `None`, seconds (default 0.25).
    pub acceleration_time: f64,
}

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            velocity_scale: 1.0,
            default_velocity: 1.0,
            accelerations: None,
            acceleration_time: 0.25,
        }
    }
}

impl TimingConfig {
    /// The velocity and acceleration limit of each joint-vector entry.
    pub fn limits(&self, model: &RobotModel) -> Result<(Vec<f64>, Vec<f64>)> {
        if !(self.velocity_scale > 0.0 && self.velocity_scale <= 1.0) {
            return Err(CoreError::Parameter {
                name: "velocity_scale",
                value: self.velocity_scale,
                message: "must be in (0, 1]".into(),
            });
        }
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(CoreError::Parameter {
                    name,
                    value: v,
                    message: "must be finite and > 0".into(),
                })
            }
        };
        positive("default_velocity", self.default_velocity)?;
        positive("acceleration_time", self.acceleration_time)?;
        let v: Vec<f64> = model
            .independent_joints()
            .map(|j| {
                let v = j.limits.velocity;
                let v = if v.is_finite() && v > 0.0 {
                    v
                } else {
                    self.default_velocity
                };
                v * self.velocity_scale
            })
            .collect();
        let a = match &self.accelerations {
            Some(a) => {
                if a.len() != v.len() {
                    return Err(CoreError::WrongLength {
                        what: "acceleration limits",
                        expected: v.len(),
                        actual: a.len(),
                    });
                }
                for (x, j) in a.iter().zip(model.independent_joints()) {
                    if !(x.is_finite() && *x > 0.0) {
                        return Err(CoreError::JointValue {
                            joint: j.name.clone(),
                            message: format!("acceleration limit {x} must be finite and > 0"),
                        });
                    }
                }
                a.clone()
            }
            None => v.iter().map(|v| v / self.acceleration_time).collect(),
        };
        Ok((v, a))
    }
}

/// One rest-to-rest segment.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Start time, seconds.
    pub start_time: f64,
    /// Duration, seconds.
    pub duration: f64,
    /// Start and end configurations.
    pub from: Vec<f64>,
    /// End configuration.
    pub to: Vec<f64>,
    /// Peak rate of the path parameter (1/s).
    pub peak_rate: f64,
    /// Rate of change of the path parameter's rate (1/s^2).
    pub accel: f64,
    /// Duration of the acceleration (and of the deceleration) phase, seconds.
    pub ramp: f64,
}

impl Segment {
    /// Path parameter, its rate and acceleration at local time `t` in `[0, duration]`.
    fn profile(&self, t: f64) -> (f64, f64, f64) {
        let t = t.clamp(0.0, self.duration);
        let (a, r, v) = (self.accel, self.ramp, self.peak_rate);
        if t < r {
            (0.5 * a * t * t, a * t, a)
        } else if t <= self.duration - r {
            (0.5 * a * r * r + v * (t - r), v, 0.0)
        } else {
            let left = self.duration - t;
            (1.0 - 0.5 * a * left * left, a * left, -a)
        }
    }
}

/// A timed joint trajectory: waypoints joined by rest-to-rest segments.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Segments in time order.
    pub segments: Vec<Segment>,
    /// Velocity limits used, per joint-vector entry.
    pub velocity_limits: Vec<f64>,
    /// Acceleration limits used, per joint-vector entry.
    pub acceleration_limits: Vec<f64>,
}

/// Position, velocity and acceleration at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryPoint {
    /// Time, seconds.
    pub time: f64,
    /// Joint vector.
    pub position: Vec<f64>,
    /// Joint velocities.
    pub velocity: Vec<f64>,
    /// Joint accelerations.
    pub acceleration: Vec<f64>,
}

impl Trajectory {
    /// Total duration, seconds.
    pub fn duration(&self) -> f64 {
        self.segments
            .last()
            .map(|s| s.start_time + s.duration)
            .unwrap_or(0.0)
    }

    /// The state at time `t` (clamped to `[0, duration]`); `None` for an empty trajectory.
    pub fn sample(&self, t: f64) -> Option<TrajectoryPoint> {
        let first = self.segments.first()?;
        let t = t.clamp(0.0, self.duration());
        // Segments are few: a partition point keeps the lookup O(log n) anyway.
        let i = self
            .segments
            .partition_point(|s| s.start_time + s.duration < t)
            .min(self.segments.len() - 1);
        let seg = if t <= first.start_time {
            first
        } else {
            &self.segments[i]
        };
        let (s, sd, sdd) = seg.profile(t - seg.start_time);
        let delta = seg.to.iter().zip(&seg.from).map(|(b, a)| b - a);
        Some(TrajectoryPoint {
            time: t,
            position: seg
                .from
                .iter()
                .zip(&seg.to)
                .map(|(a, b)| a + (b - a) * s)
                .collect(),
            velocity: delta.clone().map(|d| d * sd).collect(),
            acceleration: delta.map(|d| d * sdd).collect(),
        })
    }
}

/// Times a path (at least one waypoint) within `velocity` and `acceleration` limits.
pub fn parameterize(path: &[Vec<f64>], velocity: &[f64], acceleration: &[f64]) -> Trajectory {
    let mut segments = Vec::with_capacity(path.len().saturating_sub(1));
    let mut time = 0.0;
    for w in path.windows(2) {
        let (from, to) = (&w[0], &w[1]);
        let mut v_s = f64::INFINITY;
        let mut a_s = f64::INFINITY;
        for ((a, b), (v, acc)) in from.iter().zip(to).zip(velocity.iter().zip(acceleration)) {
            let d = (b - a).abs();
            if d > 0.0 {
                v_s = v_s.min(v / d);
                a_s = a_s.min(acc / d);
            }
        }
        if !v_s.is_finite() {
            continue; // A repeated waypoint: nothing to move.
        }
        // Rest to rest over s in [0, 1]: triangular when full speed is never reached.
        let (peak, ramp, duration) = if v_s * v_s / a_s >= 1.0 {
            let ramp = (1.0 / a_s).sqrt();
            (a_s * ramp, ramp, 2.0 * ramp)
        } else {
            let ramp = v_s / a_s;
            (v_s, ramp, 1.0 / v_s + ramp)
        };
        segments.push(Segment {
            start_time: time,
            duration,
            from: from.clone(),
            to: to.clone(),
            peak_rate: peak,
            accel: a_s,
            ramp,
        });
        time += duration;
    }
    if segments.is_empty()
        && let Some(q) = path.first()
    {
        segments.push(Segment {
            start_time: 0.0,
            duration: 0.0,
            from: q.clone(),
            to: q.clone(),
            peak_rate: 0.0,
            accel: 0.0,
            ramp: 0.0,
        });
    }
    Trajectory {
        segments,
        velocity_limits: velocity.to_vec(),
        acceleration_limits: acceleration.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits_hold_under_numerical_differentiation_and_ends_are_at_rest() {
        let path = vec![
            vec![0.0, 0.0, 0.0],
            vec![1.0, -0.5, 0.05],
            vec![1.0, 0.5, 2.0],
            vec![0.9, 0.5, 2.0],
        ];
        let v = [1.0, 2.0, 0.5];
        let a = [2.0, 1.0, 3.0];
        let traj = parameterize(&path, &v, &a);
        assert_eq!(traj.segments.len(), 3);
        let total = traj.duration();
        assert!(total > 0.0);
        let dt = 1e-3;
        let n = (total / dt).ceil() as usize;
        let q = |t: f64| traj.sample(t).unwrap().position;
        let mut peak_v = [0.0f64; 3];
        for i in 0..n {
            let t = i as f64 * dt;
            let (q0, q1, q2) = (q(t), q(t + dt), q(t + 2.0 * dt));
            for k in 0..3 {
                let vel = (q1[k] - q0[k]) / dt;
                let acc = (q2[k] - 2.0 * q1[k] + q0[k]) / (dt * dt);
                assert!(
                    vel.abs() <= v[k] * (1.0 + 1e-6) + 1e-9,
                    "t {t} joint {k}: v {vel}"
                );
                // Second differences straddling a switch of the acceleration average it: the
                // bound still holds.
                assert!(
                    acc.abs() <= a[k] * (1.0 + 1e-3) + 1e-6,
                    "t {t} joint {k}: a {acc}"
                );
                peak_v[k] = peak_v[k].max(vel.abs());
            }
            // Analytic velocities agree with differences.
            let s = traj.sample(t + dt).unwrap();
            for k in 0..3 {
                let fd = (q2[k] - q0[k]) / (2.0 * dt);
                assert!(
                    (s.velocity[k] - fd).abs() < 5e-3 * (1.0 + v[k]),
                    "t {t}: {} vs {fd}",
                    s.velocity[k]
                );
            }
        }
        // The slowest joint of the first segment reaches (close to) its limit: time-optimal.
        assert!(peak_v[0] > 0.95 * v[0], "{peak_v:?}");
        let start = traj.sample(0.0).unwrap();
        let end = traj.sample(total).unwrap();
        assert_eq!(start.position, path[0]);
        assert!(
            end.position
                .iter()
                .zip(&path[3])
                .all(|(a, b)| (a - b).abs() < 1e-12)
        );
        assert!(
            start
                .velocity
                .iter()
                .chain(&end.velocity)
                .all(|v| v.abs() < 1e-9)
        );
        // Waypoints are passed at rest.
        let t1 = traj.segments[1].start_time;
        assert!(
            traj.sample(t1)
                .unwrap()
                .velocity
                .iter()
                .all(|v| v.abs() < 1e-9)
        );
    }

    #[test]
    fn a_single_waypoint_is_a_zero_length_trajectory() {
        let traj = parameterize(&[vec![0.5, 0.5]], &[1.0, 1.0], &[1.0, 1.0]);
        assert_eq!(traj.duration(), 0.0);
        assert_eq!(traj.sample(3.0).unwrap().position, vec![0.5, 0.5]);
    }
}
