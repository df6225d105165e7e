//! Joint-space task execution: synchronized trapezoidal profiles between waypoints.
//!
//! For a segment from `a` to `b`, every joint follows `q_j(t) = a_j + (b_j - a_j) s(t)` with one
//! trapezoidal profile `s` from 0 to 1, so joints start and stop together. Its peak rate `V` and
//! acceleration `A` are the largest that keep every joint within its limits:
//! `A = min_j acc / |d_j|`, `V = min(min_j vel_j / |d_j|, sqrt(A))` (a triangle when
//! `V = sqrt(A)`), giving the segment time `T = 1 / V + V / A`.

/// One motion from a waypoint to the next, then a pause.
#[derive(Debug, Clone)]
struct Segment {
    from: Vec<f64>,
    to: Vec<f64>,
    /// Peak rate of `s`, 1/s, and its acceleration, 1/s^2 (0 for a motion of zero length).
    rate: f64,
    accel: f64,
    motion: f64,
    dwell: f64,
    target: usize,
}

impl Segment {
    fn new(from: &[f64], to: &[f64], vel: &[f64], acc: f64, dwell: f64, target: usize) -> Self {
        let (mut v, mut a) = (f64::INFINITY, f64::INFINITY);
        for ((x, y), vmax) in from.iter().zip(to).zip(vel) {
            let d = (y - x).abs();
            if d > 1e-12 {
                v = v.min(vmax / d);
                a = a.min(acc / d);
            }
        }
        let (rate, accel, motion) = if v.is_finite() {
            let rate = v.min(a.sqrt());
            (rate, a, 1.0 / rate + rate / a)
        } else {
            (0.0, 0.0, 0.0)
        };
        Self {
            from: from.to_vec(),
            to: to.to_vec(),
            rate,
            accel,
            motion,
            dwell,
            target,
        }
    }

    fn duration(&self) -> f64 {
        self.motion + self.dwell
    }

    /// Progress `s` at time `t` into the segment.
    fn progress(&self, t: f64) -> f64 {
        if self.motion <= 0.0 || t >= self.motion {
            return 1.0;
        }
        let (v, a, total) = (self.rate, self.accel, self.motion);
        let ramp = v / a;
        let s = if t < ramp {
            0.5 * a * t * t
        } else if t > total - ramp {
            let r = total - t;
            1.0 - 0.5 * a * r * r
        } else {
            0.5 * a * ramp * ramp + v * (t - ramp)
        };
        s.clamp(0.0, 1.0)
    }

    fn sample(&self, t: f64, out: &mut [f64]) {
        let s = self.progress(t);
        for ((o, x), y) in out.iter_mut().zip(&self.from).zip(&self.to) {
            *o = x + (y - x) * s;
        }
    }
}

/// A task as a timeline: a lead-in from the start joints to the first waypoint, then the cycle
/// through every waypoint back to the first (repeated, or once).
#[derive(Debug, Clone)]
pub struct Trajectory {
    names: Vec<String>,
    lead_in: Segment,
    cycle: Vec<Segment>,
    cycle_time: f64,
    repeat: bool,
}

impl Trajectory {
    /// Builds the timeline. `velocity` holds each joint's speed limit (already scaled),
    /// `acceleration` the common acceleration limit; both must be positive.
    pub fn new(
        start: &[f64],
        waypoints: &[(String, Vec<f64>)],
        velocity: &[f64],
        acceleration: f64,
        dwell: f64,
        repeat: bool,
    ) -> Self {
        let names: Vec<String> = waypoints.iter().map(|(n, _)| n.clone()).collect();
        let lead_in = Segment::new(start, &waypoints[0].1, velocity, acceleration, dwell, 0);
        let n = waypoints.len();
        let mut cycle = Vec::new();
        let legs = if repeat && n > 1 { n } else { n - 1 };
        for k in 0..legs {
            let next = (k + 1) % n;
            cycle.push(Segment::new(
                &waypoints[k].1,
                &waypoints[next].1,
                velocity,
                acceleration,
                dwell,
                next,
            ));
        }
        let cycle_time = cycle.iter().map(Segment::duration).sum();
        Self {
            names,
            lead_in,
            cycle,
            cycle_time,
            repeat: repeat && cycle_time > 0.0,
        }
    }

    /// Duration of one cycle (0 for a single waypoint), seconds.
    pub fn cycle_time(&self) -> f64 {
        self.cycle_time
    }

    /// Fastest joint speed anywhere on the path at full scale, rad/s (or m/s).
    pub fn peak_joint_speed(&self) -> f64 {
        std::iter::once(&self.lead_in)
            .chain(&self.cycle)
            .flat_map(|s| {
                s.from
                    .iter()
                    .zip(&s.to)
                    .map(move |(a, b)| s.rate * (b - a).abs())
            })
            .fold(0.0, f64::max)
    }

    /// Whether the cycle repeats.
    pub fn is_repeating(&self) -> bool {
        self.repeat
    }

    /// Whether the task has ended (a task that does not repeat, past its last waypoint).
    pub fn is_done(&self, t: f64) -> bool {
        !self.repeat && t >= self.lead_in.duration() + self.cycle_time
    }

    /// Duration of the lead-in to the first waypoint, seconds.
    pub fn lead_in_time(&self) -> f64 {
        self.lead_in.duration()
    }

    /// Names of the waypoints.
    pub fn waypoint_names(&self) -> &[String] {
        &self.names
    }

    /// Joint vector at time `t` into `out`; returns how many waypoint arrivals happened up to
    /// `t` (a monotonic counter) and the index of the last waypoint reached, if any.
    pub fn sample(&self, t: f64, out: &mut [f64]) -> (u64, Option<usize>) {
        let t = t.max(0.0);
        if t < self.lead_in.motion {
            self.lead_in.sample(t, out);
            return (0, None);
        }
        let after = t - self.lead_in.duration();
        if after < 0.0 || self.cycle.is_empty() {
            self.lead_in.sample(t, out);
            return (1, Some(0));
        }
        let (laps, mut tc) = if self.repeat {
            let laps = (after / self.cycle_time).floor();
            (laps as u64, after - laps * self.cycle_time)
        } else if after >= self.cycle_time {
            let last = self.cycle.last().expect("cycle is not empty");
            last.sample(f64::INFINITY, out);
            return (1 + self.cycle.len() as u64, Some(last.target));
        } else {
            (0, after)
        };
        let mut reached = 1 + laps * self.cycle.len() as u64;
        // Every lap starts at the first waypoint.
        let mut last_target = 0;
        for seg in &self.cycle {
            if tc < seg.duration() {
                seg.sample(tc, out);
                if tc >= seg.motion {
                    return (reached + 1, Some(seg.target));
                }
                return (reached, Some(last_target));
            }
            tc -= seg.duration();
            reached += 1;
            last_target = seg.target;
        }
        // Rounding at the very end of a lap.
        let last = self.cycle.last().expect("cycle is not empty");
        last.sample(f64::INFINITY, out);
        (reached, Some(last.target))
    }
}

/// Executes a [`Trajectory`] with a speed scale: path time advances at `s` times real time,
/// and `s` moves towards its target at no more than `rate` per second (the stopping model's
/// rate), so a stop is a deceleration ramp along the path, never a jump.
#[derive(Debug, Clone)]
pub struct Executor {
    trajectory: Trajectory,
    tau: f64,
    scale: f64,
    rate: f64,
}

impl Executor {
    /// An executor at path time 0, at rest, whose scale changes at most `rate` per second.
    pub fn new(trajectory: Trajectory, rate: f64) -> Self {
        Self {
            trajectory,
            tau: 0.0,
            scale: 0.0,
            rate: if rate > 0.0 { rate } else { f64::INFINITY },
        }
    }

    /// The trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.trajectory
    }

    /// Path time reached, seconds.
    pub fn path_time(&self) -> f64 {
        self.tau
    }

    /// Speed scale now.
    pub fn speed_scale(&self) -> f64 {
        self.scale
    }

    /// Advances real time by `dt` with the scale heading for `target` (clamped to [0, 1]);
    /// writes the joints and returns what [`Trajectory::sample`] returns.
    pub fn advance(&mut self, dt: f64, target: f64, out: &mut [f64]) -> (u64, Option<usize>) {
        let target = if target.is_finite() {
            target.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let max_step = self.rate * dt;
        let next = if (target - self.scale).abs() <= max_step {
            target
        } else if target > self.scale {
            self.scale + max_step
        } else {
            self.scale - max_step
        };
        // Exact for a linear ramp of the scale.
        self.tau += 0.5 * (self.scale + next) * dt;
        self.scale = next;
        self.trajectory.sample(self.tau, out)
    }

    /// Joints `ahead` seconds of path time from now, into `out`.
    pub fn preview(&self, ahead: f64, out: &mut [f64]) {
        self.trajectory.sample(self.tau + ahead.max(0.0), out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn finite_difference_max(traj: &Trajectory, dof: usize, t_end: f64) -> (Vec<f64>, Vec<f64>) {
        let dt = 1e-3;
        let mut q0 = vec![0.0; dof];
        let mut q1 = vec![0.0; dof];
        let mut q2 = vec![0.0; dof];
        let (mut vmax, mut amax) = (vec![0.0f64; dof], vec![0.0f64; dof]);
        let mut t = 0.0;
        while t < t_end {
            traj.sample(t, &mut q0);
            traj.sample(t + dt, &mut q1);
            traj.sample(t + 2.0 * dt, &mut q2);
            for j in 0..dof {
                vmax[j] = vmax[j].max(((q1[j] - q0[j]) / dt).abs());
                amax[j] = amax[j].max(((q2[j] - 2.0 * q1[j] + q0[j]) / (dt * dt)).abs());
            }
            t += dt;
        }
        (vmax, amax)
    }

    #[test]
    fn joints_start_and_stop_together_within_their_limits() {
        let wps = vec![
            ("a".to_string(), vec![1.0, -0.5, 0.2]),
            ("b".to_string(), vec![-0.5, 0.5, 0.2]),
        ];
        let vel = [1.0, 0.5, 2.0];
        let traj = Trajectory::new(&[0.0, 0.0, 0.0], &wps, &vel, 4.0, 0.25, true);
        let (vmax, amax) = finite_difference_max(&traj, 3, 3.0 * traj.cycle_time());
        for j in 0..3 {
            assert!(vmax[j] <= vel[j] * 1.01, "joint {j}: speed {}", vmax[j]);
            assert!(
                amax[j] <= 4.0 * 1.05 + 1e-9,
                "joint {j}: acceleration {}",
                amax[j]
            );
        }
        // Some joint reaches its limit on the long leg (time-optimal for the slowest joint).
        assert!(vmax.iter().zip(&vel).any(|(v, l)| *v > 0.95 * l));
        let mut q = vec![0.0; 3];
        let (n, at) = traj.sample(traj.lead_in_time() - 0.1, &mut q);
        assert_eq!((n, at), (1, Some(0)));
        assert!((q[0] - 1.0).abs() < 1e-12 && (q[1] + 0.5).abs() < 1e-12);
        let (n, _) = traj.sample(traj.lead_in_time() + 2.5 * traj.cycle_time(), &mut q);
        assert_eq!(n, 1 + 4 + 1);
    }

    #[test]
    fn a_stop_is_a_ramp_within_the_rate() {
        let wps = vec![("a".to_string(), vec![1.0]), ("b".to_string(), vec![-1.0])];
        let traj = Trajectory::new(&[0.0], &wps, &[1.0], 4.0, 0.0, true);
        let mut ex = Executor::new(traj, 2.0);
        let mut q = vec![0.0];
        let dt = 0.01;
        for _ in 0..100 {
            ex.advance(dt, 1.0, &mut q);
        }
        assert_eq!(ex.speed_scale(), 1.0);
        let mut last = q[0];
        let mut speeds = Vec::new();
        for _ in 0..60 {
            ex.advance(dt, 0.0, &mut q);
            speeds.push((q[0] - last).abs() / dt);
            last = q[0];
        }
        assert_eq!(ex.speed_scale(), 0.0, "at rest after 1 / rate = 0.5 s");
        // The scale fell by 0.02 per step: no jump anywhere.
        for w in speeds.windows(2) {
            assert!((w[1] - w[0]).abs() <= 0.02 * 1.0 + 4.0 * dt + 1e-9, "{w:?}");
        }
        let tau = ex.path_time();
        ex.advance(dt, 0.0, &mut q);
        assert_eq!(ex.path_time(), tau, "at rest the path time stands still");
    }

    #[test]
    fn without_repeat_the_robot_stays_at_the_last_waypoint() {
        let wps = vec![("a".to_string(), vec![0.5]), ("b".to_string(), vec![1.0])];
        let traj = Trajectory::new(&[0.0], &wps, &[1.0], 2.0, 0.0, false);
        let mut q = vec![0.0];
        let (n, at) = traj.sample(100.0, &mut q);
        assert_eq!((n, at, q[0]), (2, Some(1), 1.0));
    }
}
