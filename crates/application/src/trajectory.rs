//! Joint-space task execution: synchronized trapezoidal profiles between waypoints.
//!
//! For a segment from `a` to `b`, every joint follows `q_j(t) = a_j + (b_j - a_j) s(t)` with one
//! trapezoidal profile `s` from 0 to 1, so joints start and stop together. Its peak rate `V` and
//! acceleration `A` are the largest that keep every joint within its limits:
//! `A = min_j acc / |d_j|`, `V = min(min_j vel_j / |d_j|, sqrt(A))` (a triangle when
//! `V = sqrt(A)`), giving the segment time `T = 1 / V + V / A`. A segment given a duration `T`
//! (a timed task) keeps `A` and takes the slower peak rate that makes it last exactly `T`:
//! `V = (A T - sqrt(A^2 T^2 - 4 A)) / 2`, which exists when `T` is at least the fastest time.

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
    /// The fastest segment within the limits, or with `duration` the one lasting that long
    /// (`Err` with the fastest time when `duration` is shorter).
    fn timed(
        from: &[f64],
        to: &[f64],
        vel: &[f64],
        acc: f64,
        dwell: f64,
        target: usize,
        duration: Option<f64>,
    ) -> Result<Self, f64> {
        let mut seg = Self::new(from, to, vel, acc, dwell, target);
        let Some(t) = duration else { return Ok(seg) };
        if seg.motion <= 0.0 {
            // No motion: the duration is a pause.
            seg.dwell += t;
            return Ok(seg);
        }
        if t < seg.motion * (1.0 - 1e-12) {
            return Err(seg.motion);
        }
        let a = seg.accel;
        let disc = (a * a * t * t - 4.0 * a).max(0.0);
        seg.rate = (0.5 * (a * t - disc.sqrt())).min(seg.rate);
        seg.motion = 1.0 / seg.rate + seg.rate / a;
        Ok(seg)
    }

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
    joints: Vec<Vec<f64>>,
    start: Vec<f64>,
    velocity: Vec<f64>,
    acceleration: f64,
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
        let untimed = vec![None; waypoints.len()];
        Self::timed(
            start,
            waypoints,
            &untimed,
            velocity,
            acceleration,
            dwell,
            repeat,
        )
        .expect("untimed segments always exist")
    }

    /// Like [`Trajectory::new`], with the motion to waypoint `k` lasting `durations[k]`
    /// seconds where given (a timed task; the lead-in from the start is always the fastest).
    /// `Err((k, fastest))` when a duration is shorter than the limits allow.
    pub fn timed(
        start: &[f64],
        waypoints: &[(String, Vec<f64>)],
        durations: &[Option<f64>],
        velocity: &[f64],
        acceleration: f64,
        dwell: f64,
        repeat: bool,
    ) -> Result<Self, (usize, f64)> {
        let names: Vec<String> = waypoints.iter().map(|(n, _)| n.clone()).collect();
        let lead_in = Segment::new(start, &waypoints[0].1, velocity, acceleration, dwell, 0);
        let n = waypoints.len();
        let mut cycle = Vec::new();
        let legs = if repeat && n > 1 { n } else { n - 1 };
        for k in 0..legs {
            let next = (k + 1) % n;
            cycle.push(
                Segment::timed(
                    &waypoints[k].1,
                    &waypoints[next].1,
                    velocity,
                    acceleration,
                    dwell,
                    next,
                    durations.get(next).copied().flatten(),
                )
                .map_err(|fastest| (next, fastest))?,
            );
        }
        let cycle_time = cycle.iter().map(Segment::duration).sum();
        Ok(Self {
            names,
            joints: waypoints.iter().map(|(_, q)| q.clone()).collect(),
            start: start.to_vec(),
            velocity: velocity.to_vec(),
            acceleration,
            lead_in,
            cycle,
            cycle_time,
            repeat: repeat && cycle_time > 0.0,
        })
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

    /// Joints of waypoint `k`.
    pub fn waypoint(&self, k: usize) -> Option<&[f64]> {
        self.joints.get(k).map(Vec::as_slice)
    }

    /// The joints the task starts from (before the lead-in).
    pub fn start(&self) -> &[f64] {
        &self.start
    }

    /// Total duration: lead-in plus one cycle (the end of a task that does not repeat).
    pub fn duration(&self) -> f64 {
        self.lead_in.duration() + self.cycle_time
    }

    /// A single pass through `path` (its first entry is where it starts) with this task's
    /// velocity and acceleration limits and no dwell: the timing of a planned detour, so the
    /// stopping model, built from the same limits, holds on it too. `None` for fewer than two
    /// configurations.
    pub fn detour(&self, path: &[Vec<f64>]) -> Option<Trajectory> {
        if path.len() < 2 {
            return None;
        }
        let wps: Vec<(String, Vec<f64>)> = path[1..]
            .iter()
            .map(|q| ("detour".to_string(), q.clone()))
            .collect();
        Some(Trajectory::new(
            &path[0],
            &wps,
            &self.velocity,
            self.acceleration,
            0.0,
            false,
        ))
    }

    /// Where the task is heading at path time `tau`: the waypoint it moves to (during a dwell:
    /// the next one), the waypoint it came from (`None` on the lead-in) and the path time of the
    /// arrival. `None` when a task that does not repeat has ended.
    pub fn target_at(&self, tau: f64) -> Option<TaskTarget> {
        let tau = tau.max(0.0);
        if tau < self.lead_in.motion {
            return Some(TaskTarget {
                target: 0,
                previous: None,
                arrival: self.lead_in.motion,
            });
        }
        if self.cycle.is_empty() {
            return None;
        }
        let mut base = self.lead_in.duration();
        let after = (tau - base).max(0.0);
        if self.repeat {
            let laps = (after / self.cycle_time).floor();
            base += laps * self.cycle_time;
        } else if after >= self.cycle_time {
            return None;
        }
        let tc = tau - base;
        let n = self.cycle.len();
        let laps = if self.repeat { 2 } else { 1 };
        let mut start = 0.0;
        let mut previous = 0;
        for k in 0..n * laps {
            let seg = &self.cycle[k % n];
            // The motion of this segment is ahead (or under way).
            if tc < start + seg.motion {
                return Some(TaskTarget {
                    target: seg.target,
                    previous: Some(previous),
                    arrival: base + start + seg.motion,
                });
            }
            start += seg.duration();
            previous = seg.target;
        }
        None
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

/// Where a task is heading ([`Trajectory::target_at`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTarget {
    /// Index of the waypoint the task moves to.
    pub target: usize,
    /// Index of the waypoint it came from (`None` on the lead-in: it came from the start).
    pub previous: Option<usize>,
    /// Path time at which the task arrives at `target`.
    pub arrival: f64,
}

/// A planned path the executor follows instead of the task for a while.
#[derive(Debug, Clone)]
struct Detour {
    trajectory: Trajectory,
    tau: f64,
    /// Task path time to continue from at its end (the arrival at the task's target), or
    /// `None`: hold at its end (a retreat; a new plan takes the robot back to the task).
    join: Option<f64>,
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
    detour: Option<Detour>,
    scratch: Vec<f64>,
}

impl Executor {
    /// An executor at path time 0, at rest, whose scale changes at most `rate` per second.
    pub fn new(trajectory: Trajectory, rate: f64) -> Self {
        Self {
            trajectory,
            tau: 0.0,
            scale: 0.0,
            rate: if rate > 0.0 { rate } else { f64::INFINITY },
            detour: None,
            scratch: Vec::new(),
        }
    }

    /// Follows `path` (starting at the robot's joints now) from here, at the current speed
    /// scale, timed by [`Trajectory::detour`]. With `rejoin` the task continues at the end
    /// of the path from its current target's arrival (the path must end at that waypoint);
    /// without, the robot holds at the path's end ([`Executor::is_parked`]) until the next
    /// detour. Returns false (and changes nothing) for a path of fewer than two entries.
    pub fn follow(&mut self, path: &[Vec<f64>], rejoin: bool) -> bool {
        let Some(trajectory) = self.trajectory.detour(path) else {
            return false;
        };
        let join = if rejoin {
            self.detour
                .as_ref()
                .and_then(|d| d.join)
                .or_else(|| self.trajectory.target_at(self.tau).map(|t| t.arrival))
        } else {
            None
        };
        self.detour = Some(Detour {
            trajectory,
            tau: 0.0,
            join,
        });
        true
    }

    /// Whether the robot is on a planned detour.
    pub fn on_detour(&self) -> bool {
        self.detour.is_some()
    }

    /// Whether the robot holds at the end of a detour that does not rejoin the task.
    pub fn is_parked(&self) -> bool {
        self.detour
            .as_ref()
            .is_some_and(|d| d.join.is_none() && d.tau >= d.trajectory.duration())
    }

    /// The waypoint the task heads for (or will rejoin at), and the one it came from (the
    /// task's start on the lead-in); `None` when the task has ended.
    pub fn goal(&self) -> Option<(&[f64], &[f64])> {
        let tau = match &self.detour {
            Some(Detour { join: Some(j), .. }) => *j - 1e-9,
            _ => self.tau,
        };
        let t = self.trajectory.target_at(tau)?;
        let target = self.trajectory.waypoint(t.target)?;
        let previous = match t.previous {
            Some(k) => self.trajectory.waypoint(k)?,
            None => self.trajectory.start(),
        };
        Some((target, previous))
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
        // No time, no change: an unbounded rate (a task without motion) times 0 s is NaN.
        let max_step = if dt > 0.0 { self.rate * dt } else { 0.0 };
        let next = if (target - self.scale).abs() <= max_step {
            target
        } else if target > self.scale {
            self.scale + max_step
        } else {
            self.scale - max_step
        };
        // Exact for a linear ramp of the scale.
        let step = 0.5 * (self.scale + next) * dt;
        self.scale = next;
        if let Some(d) = &mut self.detour {
            d.tau += step;
            let end = d.trajectory.duration();
            if d.tau < end || d.join.is_none() {
                d.trajectory.sample(d.tau.min(end), out);
                self.scratch.resize(out.len(), 0.0);
                return self.trajectory.sample(self.tau, &mut self.scratch);
            }
            // The end of the detour: the task continues from the target's arrival.
            let rest = d.tau - end;
            self.tau = d.join.unwrap_or(self.tau) + rest;
            self.detour = None;
        } else {
            self.tau += step;
        }
        self.trajectory.sample(self.tau, out)
    }

    /// Joints `ahead` seconds of path time from now, into `out` (along a detour, then the
    /// task after it rejoins).
    pub fn preview(&self, ahead: f64, out: &mut [f64]) {
        let ahead = ahead.max(0.0);
        match &self.detour {
            Some(d) => {
                let end = d.trajectory.duration();
                match d.join {
                    Some(j) if d.tau + ahead > end => {
                        self.trajectory.sample(j + (d.tau + ahead - end), out);
                    }
                    _ => {
                        d.trajectory.sample((d.tau + ahead).min(end), out);
                    }
                }
            }
            None => {
                self.trajectory.sample(self.tau + ahead, out);
            }
        }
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
    fn a_timed_segment_lasts_its_duration_within_the_limits() {
        let wps = vec![("a".to_string(), vec![0.0]), ("b".to_string(), vec![1.0])];
        let fastest = Trajectory::new(&[0.0], &wps, &[1.0], 4.0, 0.0, true);
        // a -> b and back at 1 rad/s, 4 rad/s^2: 1.25 s each way.
        assert!((fastest.cycle_time() - 2.5).abs() < 1e-12);
        let traj =
            Trajectory::timed(&[0.0], &wps, &[None, Some(3.0)], &[1.0], 4.0, 0.0, true).unwrap();
        assert!(
            (traj.cycle_time() - (1.25 + 3.0)).abs() < 1e-9,
            "{}",
            traj.cycle_time()
        );
        // Within the limits all along, and at b exactly when it says.
        let (v, a) = finite_difference_max(&traj, 1, traj.duration().min(10.0));
        assert!(v[0] <= 1.0 + 1e-6 && a[0] <= 4.0 + 1e-3, "{v:?} {a:?}");
        let mut q = [0.0];
        traj.sample(0.0 + 3.0, &mut q);
        assert!((q[0] - 1.0).abs() < 1e-9, "{q:?}");
        let err = Trajectory::timed(&[0.0], &wps, &[None, Some(1.0)], &[1.0], 4.0, 0.0, true);
        assert_eq!(err.unwrap_err().0, 1);
    }

    #[test]
    fn an_unbounded_scale_rate_stays_finite_when_no_time_passes() {
        // A task without motion has no reference speed: its scale rate is unbounded.
        let q = [0.0, 0.0];
        let wps = [("rest".to_string(), q.to_vec())];
        let traj = Trajectory::new(&q, &wps, &[1.0, 1.0], 1.0, 0.0, false);
        let mut ex = Executor::new(traj, f64::INFINITY);
        let mut out = [0.0; 2];
        ex.advance(0.0, 0.0, &mut out);
        assert_eq!(ex.speed_scale(), 0.0);
        ex.advance(0.0, 1.0, &mut out);
        assert_eq!(ex.speed_scale(), 0.0, "no time passed");
        ex.advance(0.01, 1.0, &mut out);
        assert_eq!(
            ex.speed_scale(),
            1.0,
            "an unbounded rate reaches the target at once"
        );
        assert!(out.iter().all(|x| x.is_finite()));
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
