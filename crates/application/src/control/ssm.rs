//! Speed and separation monitoring after ISO/TS 15066 (clause 5.5.4).
//!
//! The protective separation distance is
//! `S_p = S_h + S_r + S_s + C + Z_d + Z_r`, each term named here and in the event log:
//!
//! | term | here | meaning |
//! | --- | --- | --- |
//! | `S_h` | `v_h (T_r + T_s)` | the obstacle's travel while the system reacts and the robot stops; `v_h` is the tracked speed plus a margin, or 1.6 m/s (the standard's walking speed) while unknown |
//! | `S_r` | `v_r T_r` | the robot's travel during the reaction time |
//! | `S_s` | `v_r (T_b + (T_s - T_b) / 2)` | the robot's stopping distance: brake delay `T_b` at speed, then a linear ramp to rest |
//! | `C` | parameter | intrusion distance (reach of a body part past the sensed surface) |
//! | `Z_d` | parameter | position uncertainty of the sensed obstacle (depth noise, voxel size) |
//! | `Z_r` | parameter + robot filter padding | robot position uncertainty; the padding hides points that close to the robot |
//!
//! `T_r`, the reaction time, is the latency budget: four named terms, each in the log.
//!
//! | term | here | meaning |
//! | --- | --- | --- |
//! | `T_frame` | `1 / rate_hz` of the slowest camera | an obstacle that appears just after a capture is seen by the next one |
//! | `T_age` | `frame_latency` (parameter) | capture to arrival at the controller (driver, transport): the age of a frame when it arrives |
//! | `T_proc` | `processing_latency` (parameter) | the frame through the pipeline plus the control step that decides on it |
//! | `T_cmd` | control period + `command_latency` (parameter) | waiting for the tick that acts, then the robot controller taking the command |
//!
//! `T_r = T_frame + T_age + T_proc + T_cmd`; the brake delay `T_b` follows inside `T_s`.
//! The bounds are parameters, not wall-clock readings, so that a run stays bit-for-bit
//! reproducible; the host [`crate::Controller`] measures the real processing time of every
//! frame against `T_proc` and counts what exceeds it (see `LatencyStats`).
//! `T_s`, the stopping time, comes from the [`StoppingModel`]: the speed scale falls linearly
//! at the rate that keeps every joint within its deceleration limit.
//!
//! The controller computes `S_p` for the highest speed scale the robot can reach before its
//! next tick (the scale now plus one control period at the stopping model's rate), so an
//! accelerating robot is covered. Below `clearance + S_p` the robot stops. In a band above it the speed scale falls linearly
//! from 1 at `clearance + S_p(1) + band` to `min_scale` at `clearance + S_p(0)`, so that `S_p`
//! shrinks as the robot slows.

use serde::Serialize;

/// Robot speeds at or below this are "not moving" for speed and separation monitoring (a
/// retreat may not close on an obstacle inside `S_p` faster), the safety log's audit and the
/// contact classification, m/s.
pub const SPEED_EPSILON: f64 = 0.005;

/// Parameters of speed and separation monitoring.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsmParams {
    /// Speed assumed for an obstacle whose speed is not known yet, m/s (ISO 13855: 1.6).
    pub unknown_speed: f64,
    /// Added to every tracked speed (estimation error), m/s.
    pub speed_margin: f64,
    /// `C`, intrusion distance, metres.
    pub intrusion: f64,
    /// `Z_d`, sensing uncertainty, metres.
    pub sensing_uncertainty: f64,
    /// `Z_r`, robot position uncertainty, metres (the robot filter padding is added to it).
    pub robot_uncertainty: f64,
    /// Width of the slow-down band above the protective distance, metres.
    pub slow_band: f64,
    /// Lowest speed scale in the band (below: stop), (0, 1].
    pub min_scale: f64,
    /// `T_proc`: bound on a frame's processing (pipeline + the control step), seconds.
    pub processing_latency: f64,
    /// `T_age`: bound on a frame's age when it arrives (capture to arrival), seconds.
    pub frame_latency: f64,
    /// Added to the control period in `T_cmd`: the robot controller's delay in acting on a
    /// command, seconds.
    pub command_latency: f64,
}

impl Default for SsmParams {
    fn default() -> Self {
        Self {
            unknown_speed: 1.6,
            speed_margin: 0.1,
            intrusion: 0.0,
            sensing_uncertainty: 0.05,
            robot_uncertainty: 0.01,
            slow_band: 0.3,
            min_scale: 0.2,
            processing_latency: DEFAULT_PROCESSING_LATENCY,
            frame_latency: 0.0,
            command_latency: 0.0,
        }
    }
}

/// Default `T_proc`, seconds: the design budget (DESIGN.md: generate + filters + detection
/// under 2.5 ms per 512 x 424 frame on one core) with room for the control step. Measured
/// (`reflex bench --latency`, release, the shipped cells at 512 x 424, pushes plus tick per
/// period) on the 2-core development VM while other builds kept it at a load average of
/// 9 to 14, the p99 was 31 to 111 ms alone and up to 308 ms with the other core busy
/// (README, "The latency budget"): this default is not covered there. A host sets
/// `safety.processing_latency` above the p99 its own machine measures; the controller counts
/// every period over it and can refuse those frames
/// (`ControllerOptions::enforce_processing_bound`).
pub const DEFAULT_PROCESSING_LATENCY: f64 = 0.010;

/// How the robot stops: the speed scale of its path falls at a constant rate after a brake
/// delay. The rate keeps every joint within `max_deceleration`:
/// joint acceleration is `q''(tau) s^2 + q'(tau) s'`, at most `task_acceleration + v_ref rate`
/// (with `v_ref` the fastest joint speed of the path at full scale), so
/// `rate = (max_deceleration - task_acceleration) / v_ref`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoppingModel {
    /// Joint deceleration the robot can give, rad/s^2.
    pub max_deceleration: f64,
    /// The task's joint acceleration, rad/s^2.
    pub task_acceleration: f64,
    /// Fastest joint speed of the path at full scale, rad/s.
    pub reference_joint_speed: f64,
    /// Delay before braking starts, seconds.
    pub brake_delay: f64,
}

impl StoppingModel {
    /// The rate at which the speed scale may change, 1/s.
    pub fn scale_rate(&self) -> f64 {
        let spare =
            (self.max_deceleration - self.task_acceleration).max(0.1 * self.max_deceleration);
        if self.reference_joint_speed > 1e-9 {
            spare / self.reference_joint_speed
        } else {
            f64::INFINITY
        }
    }

    /// Time to rest from speed scale `s`, seconds.
    pub fn stopping_time(&self, s: f64) -> f64 {
        let rate = self.scale_rate();
        self.brake_delay
            + if rate.is_finite() {
                s.max(0.0) / rate
            } else {
                0.0
            }
    }
}

/// What the protective distance is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SsmInputs {
    /// Tracked obstacle speed, m/s (`None`: not known yet).
    pub obstacle_speed: Option<f64>,
    /// The robot's fastest point speed at full scale over the look-ahead, m/s.
    pub robot_speed_full: f64,
    /// Speed scale the distance is computed for.
    pub speed_scale: f64,
    /// Frame period of the camera(s), seconds (the slowest one).
    pub frame_period: f64,
    /// Control period, seconds.
    pub control_period: f64,
    /// Robot filter padding, metres (part of `Z_r`).
    pub robot_padding: f64,
}

/// The protective separation distance and its terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Separation {
    /// `S_h`, metres.
    pub s_h: f64,
    /// `S_r`, metres.
    pub s_r: f64,
    /// `S_s`, metres.
    pub s_s: f64,
    /// `C`, metres.
    pub c: f64,
    /// `Z_d`, metres.
    pub z_d: f64,
    /// `Z_r`, metres.
    pub z_r: f64,
    /// `S_p`, the sum, metres.
    pub s_p: f64,
    /// `v_h` used, m/s.
    pub obstacle_speed: f64,
    /// Whether `v_h` was tracked (false: the 1.6 m/s default).
    pub speed_known: bool,
    /// `v_r` used, m/s.
    pub robot_speed: f64,
    /// `T_frame`: frame period of the slowest camera, seconds.
    pub t_frame: f64,
    /// `T_age`: frame age bound at arrival, seconds.
    pub t_age: f64,
    /// `T_proc`: processing bound, seconds.
    pub t_proc: f64,
    /// `T_cmd`: control period plus command latency, seconds.
    pub t_cmd: f64,
    /// `T_r = T_frame + T_age + T_proc + T_cmd`, seconds.
    pub reaction_time: f64,
    /// `T_b`: brake delay (the start of `T_s`), seconds.
    pub brake_delay: f64,
    /// `T_s`, seconds.
    pub stopping_time: f64,
}

impl Separation {
    /// `S_p` recomputed from the primitive terms (speeds, times, constants), independently
    /// of the stored sums: `(S_p, S_h, S_r, S_s, T_r)`. The safety audit compares it with
    /// what was logged.
    pub fn recompute(&self) -> (f64, f64, f64, f64, f64) {
        let t_r = self.t_frame + self.t_age + self.t_proc + self.t_cmd;
        let s_h = self.obstacle_speed * (t_r + self.stopping_time);
        let s_r = self.robot_speed * t_r;
        let s_s = self.robot_speed
            * (self.brake_delay + 0.5 * (self.stopping_time - self.brake_delay).max(0.0));
        (
            s_h + s_r + s_s + self.c + self.z_d + self.z_r,
            s_h,
            s_r,
            s_s,
            t_r,
        )
    }
}

/// `S_p` and its terms.
pub fn protective_distance(p: &SsmParams, stop: &StoppingModel, i: &SsmInputs) -> Separation {
    let s = i.speed_scale.clamp(0.0, 1.0);
    let (v_h, known) = match i.obstacle_speed {
        Some(v) => (v + p.speed_margin, true),
        None => (p.unknown_speed, false),
    };
    let v_r = i.robot_speed_full * s;
    let (t_frame, t_age, t_proc) = (i.frame_period, p.frame_latency, p.processing_latency);
    let t_cmd = i.control_period + p.command_latency;
    let t_r = t_frame + t_age + t_proc + t_cmd;
    let t_s = stop.stopping_time(s);
    let s_h = v_h * (t_r + t_s);
    let s_r = v_r * t_r;
    let s_s = v_r * (stop.brake_delay + 0.5 * (t_s - stop.brake_delay));
    let c = p.intrusion;
    let z_d = p.sensing_uncertainty;
    let z_r = p.robot_uncertainty + i.robot_padding;
    Separation {
        s_h,
        s_r,
        s_s,
        c,
        z_d,
        z_r,
        s_p: s_h + s_r + s_s + c + z_d + z_r,
        obstacle_speed: v_h,
        speed_known: known,
        robot_speed: v_r,
        t_frame,
        t_age,
        t_proc,
        t_cmd,
        reaction_time: t_r,
        brake_delay: stop.brake_delay,
        stopping_time: t_s,
    }
}

/// The speed scale the slow-down band allows at measured distance `d` (1: no slowing; below
/// `min_scale` the caller stops instead).
pub fn band_scale(p: &SsmParams, clearance: f64, d: f64, at_rest: f64, at_full: f64) -> f64 {
    let low = clearance + at_rest;
    let high = clearance + at_full + p.slow_band;
    if d >= high {
        return 1.0;
    }
    if high <= low {
        return p.min_scale;
    }
    (p.min_scale + (1.0 - p.min_scale) * (d - low) / (high - low)).clamp(p.min_scale, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> StoppingModel {
        StoppingModel {
            max_deceleration: 8.0,
            task_acceleration: 4.0,
            reference_joint_speed: 1.0,
            brake_delay: 0.05,
        }
    }

    #[test]
    fn terms_add_up_and_follow_the_standard() {
        let p = SsmParams::default();
        let i = SsmInputs {
            obstacle_speed: None,
            robot_speed_full: 1.0,
            speed_scale: 1.0,
            frame_period: 1.0 / 30.0,
            control_period: 0.01,
            robot_padding: 0.02,
        };
        let s = protective_distance(&p, &model(), &i);
        assert!((model().scale_rate() - 4.0).abs() < 1e-12);
        assert!((s.stopping_time - 0.3).abs() < 1e-12);
        let t_r = 1.0 / 30.0 + 0.01 + 0.01;
        assert!((s.reaction_time - t_r).abs() < 1e-12);
        assert!(
            (s.s_h - 1.6 * (t_r + 0.3)).abs() < 1e-12,
            "unknown speed is 1.6 m/s"
        );
        assert!((s.s_r - t_r).abs() < 1e-12);
        assert!((s.s_s - (0.05 + 0.125)).abs() < 1e-12);
        assert!((s.z_r - 0.03).abs() < 1e-12);
        let sum = s.s_h + s.s_r + s.s_s + s.c + s.z_d + s.z_r;
        assert!((s.s_p - sum).abs() < 1e-12);
        // A tracked slow obstacle and a slower robot give a smaller distance.
        let slow = protective_distance(
            &p,
            &model(),
            &SsmInputs {
                obstacle_speed: Some(0.5),
                speed_scale: 0.5,
                ..i
            },
        );
        assert!(slow.s_p < s.s_p && slow.speed_known);
        assert!((slow.obstacle_speed - 0.6).abs() < 1e-12);
    }

    /// ISO/TS 15066 (5.5.4.2.3) by hand, with every term non-zero: a robot whose fastest
    /// joint moves at 1.5 rad/s, decelerating at 6 rad/s^2 with a task acceleration of
    /// 2 rad/s^2 (scale rate (6 - 2) / 1.5 = 8/3 per second), a 40 ms brake delay, a 15 Hz
    /// camera, 20 ms processing and a 10 ms control period.
    #[test]
    fn s_p_matches_a_hand_calculation_with_all_six_terms() {
        let p = SsmParams {
            unknown_speed: 1.6,
            speed_margin: 0.2,
            intrusion: 0.085,
            sensing_uncertainty: 0.04,
            robot_uncertainty: 0.015,
            slow_band: 0.3,
            min_scale: 0.2,
            processing_latency: 0.020,
            frame_latency: 0.0,
            command_latency: 0.0,
        };
        let stop = StoppingModel {
            max_deceleration: 6.0,
            task_acceleration: 2.0,
            reference_joint_speed: 1.5,
            brake_delay: 0.04,
        };
        // T_r = 1/15 + 0.020 + 0.010 = 0.0966667 s for every case.
        let t_r = 1.0 / 15.0 + 0.020 + 0.010;
        // (tracked speed, robot speed at full scale, scale) -> hand values
        // (v_h, v_r, T_s, S_h, S_r, S_s, S_p).
        let cases = [
            // Tracked 0.8 m/s (+0.2 margin), robot 1.2 m/s at full speed:
            // T_s = 0.04 + 1 / (8/3) = 0.415; S_h = 1.0 (0.0966667 + 0.415) = 0.5116667;
            // S_r = 1.2 * 0.0966667 = 0.116; S_s = 1.2 (0.04 + 0.375 / 2) = 0.273;
            // S_p = 0.5116667 + 0.116 + 0.273 + 0.085 + 0.04 + 0.035 = 1.0606667.
            (
                Some(0.8),
                1.2,
                1.0,
                1.0,
                1.2,
                0.415,
                0.5116667,
                0.116,
                0.273,
                1.0606667,
            ),
            // Unknown speed (1.6 m/s), robot at half scale (0.6 m/s):
            // T_s = 0.04 + 0.5 * 0.375 = 0.2275; S_h = 1.6 (0.0966667 + 0.2275) = 0.5186667;
            // S_r = 0.6 * 0.0966667 = 0.058; S_s = 0.6 (0.04 + 0.1875 / 2) = 0.08025;
            // S_p = 0.5186667 + 0.058 + 0.08025 + 0.16 = 0.8169167.
            (
                None, 1.2, 0.5, 1.6, 0.6, 0.2275, 0.5186667, 0.058, 0.08025, 0.8169167,
            ),
            // At rest: only the obstacle's travel over T_r + T_b and the constants.
            // S_h = 1.0 (0.0966667 + 0.04) = 0.1366667; S_p = 0.1366667 + 0.16 = 0.2966667.
            (
                Some(0.8),
                1.2,
                0.0,
                1.0,
                0.0,
                0.04,
                0.1366667,
                0.0,
                0.0,
                0.2966667,
            ),
        ];
        for (v, v_full, scale, v_h, v_r, t_s, s_h, s_r, s_s, s_p) in cases {
            let i = SsmInputs {
                obstacle_speed: v,
                robot_speed_full: v_full,
                speed_scale: scale,
                frame_period: 1.0 / 15.0,
                control_period: 0.010,
                robot_padding: 0.020,
            };
            let s = protective_distance(&p, &stop, &i);
            let near = |a: f64, b: f64| (a - b).abs() < 1e-6;
            assert!(near(s.reaction_time, t_r), "{s:?}");
            assert!(near(s.obstacle_speed, v_h), "{s:?}");
            assert_eq!(s.speed_known, v.is_some());
            assert!(near(s.robot_speed, v_r), "{s:?}");
            assert!(near(s.stopping_time, t_s), "{s:?}");
            assert!(near(s.s_h, s_h), "S_h {} vs {s_h}", s.s_h);
            assert!(near(s.s_r, s_r), "S_r {} vs {s_r}", s.s_r);
            assert!(near(s.s_s, s_s), "S_s {} vs {s_s}", s.s_s);
            assert!(near(s.c, 0.085) && near(s.z_d, 0.04), "{s:?}");
            assert!(
                near(s.z_r, 0.035),
                "Z_r is the uncertainty plus the padding: {s:?}"
            );
            assert!(near(s.s_p, s_p), "S_p {} vs {s_p}", s.s_p);
        }
    }

    #[test]
    fn the_band_scales_speed_between_rest_and_full_distance() {
        let p = SsmParams::default();
        assert_eq!(band_scale(&p, 0.1, 2.0, 0.2, 0.5), 1.0);
        assert_eq!(band_scale(&p, 0.1, 0.3, 0.2, 0.5), p.min_scale);
        let mid = band_scale(&p, 0.1, 0.6, 0.2, 0.5);
        assert!(mid > p.min_scale && mid < 1.0);
    }
}
