//! The safety log and its audit: one [`SafetySample`] per controller step (what speed and
//! separation monitoring saw and decided), and [`audit`], which checks the ISO/TS 15066
//! invariant over a log.
//!
//! The invariant: a robot that moves towards an obstacle is never closer to it than the
//! protective separation distance `S_p`. A step [`SafetySample::violates`] it when all of
//! these hold:
//!
//! - the robot closes on the nearest obstacle faster than the audit's speed epsilon
//!   ([`SafetySample::approach_speed`]);
//! - it is not in a commanded stopping ramp ([`SafetySample::stopping`]: the controller has
//!   already ordered the stop and the robot brakes as fast as the stopping model allows);
//! - the measured separation is below `S_p` (as the controller computed it, every term);
//! - the obstacle has been visible for longer than the reaction time `T_r` (an obstacle that
//!   appears inside `S_p`, e.g. from behind an occluder, cannot be reacted to sooner).
//!
//! The audit does not trust the logged `S_p`: it recomputes it from the logged primitive
//! terms (`v_h`, `v_r`, the latency budget `T_frame + T_age + T_proc + T_cmd`, `T_b`, `T_s`,
//! `C`, `Z_d`, `Z_r`; [`Separation::recompute`]), judges every step against the larger of
//! the two, and counts the steps whose logged `S_p`, `S_h`, `S_r`, `S_s` or `T_r` differ
//! from the recomputed ones ([`SsmAudit::term_mismatches`]): a log that does not add up.
//!
//! The simulator fills in [`SafetySample::true_separation`] from its ground truth; a host
//! leaves it `None`.

use std::io::Write;

use serde::Serialize;

use crate::control::State;
use crate::control::ssm::Separation;

pub use crate::control::ssm::SPEED_EPSILON;

/// One controller step of the safety log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SafetySample {
    /// Time of the tick, seconds.
    pub t: f64,
    /// State after the tick.
    pub state: State,
    /// Speed scale of the robot's motion over the next control period (the executor's, after
    /// the tick's command), [0, 1].
    pub speed_scale: f64,
    /// The speed scale the controller steers towards.
    pub target_scale: f64,
    /// A commanded stopping ramp: the target is 0 for a stop and the robot still moves.
    pub stopping: bool,
    /// The robot's fastest point speed at this scale, m/s.
    pub robot_speed: f64,
    /// The robot's speed towards the nearest obstacle point at this scale (the rate at
    /// which the separation falls), m/s; negative when it moves away; `None` without an
    /// obstacle.
    pub approach_speed: Option<f64>,
    /// Measured separation: nearest obstacle point to the robot, metres.
    pub measured_separation: Option<f64>,
    /// `S_p` with every term, as the controller computed it for the nearest obstacle: for the
    /// highest speed scale the robot can reach by the next tick (at least `speed_scale`).
    pub separation: Option<Separation>,
    /// The clearance the controller adds to `S_p` for its stop threshold, metres.
    pub clearance: f64,
    /// When the nearest obstacle was first seen, seconds.
    pub visible_since: Option<f64>,
    /// Age of the oldest camera's last good frame at the tick, seconds.
    pub frame_age: Option<f64>,
    /// True separation (nearest obstacle present, ground truth), metres; from a simulator.
    pub true_separation: Option<f64>,
}

impl SafetySample {
    /// `S_p - measured separation` when the step breaks the invariant (see the module docs),
    /// with `epsilon` the speed below which the robot does not count as moving.
    pub fn violation(&self, epsilon: f64) -> Option<f64> {
        let d = self.measured_separation?;
        let sep = self.separation?;
        let approach = self.approach_speed?;
        let since = self.visible_since.unwrap_or(self.t);
        let moving_towards = approach > epsilon && self.robot_speed > epsilon;
        let (recomputed, _, _, _, t_r) = sep.recompute();
        let s_p = sep.s_p.max(recomputed);
        let past_reaction = self.t - since > sep.reaction_time.min(t_r);
        (moving_towards && !self.stopping && d < s_p && past_reaction).then_some(s_p - d)
    }

    /// Whether the logged `S_p` and its sums differ from the ones recomputed from the
    /// primitive terms (relative tolerance 1e-9, absolute 1e-12 m).
    pub fn terms_mismatch(&self) -> bool {
        let Some(sep) = self.separation else {
            return false;
        };
        let (s_p, s_h, s_r, s_s, t_r) = sep.recompute();
        let off =
            |logged: f64, again: f64| !(logged - again).abs().le(&(1e-12 + 1e-9 * again.abs()));
        off(sep.s_p, s_p)
            || off(sep.s_h, s_h)
            || off(sep.s_r, s_r)
            || off(sep.s_s, s_s)
            || off(sep.reaction_time, t_r)
    }

    /// Whether the step breaks the invariant, with the default [`SPEED_EPSILON`].
    pub fn violates(&self) -> bool {
        self.violation(SPEED_EPSILON).is_some()
    }
}

/// A step that broke the invariant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Violation {
    /// Time, seconds.
    pub t: f64,
    /// State after the tick.
    pub state: State,
    /// Measured separation, metres.
    pub measured_separation: f64,
    /// `S_p` the step is judged against (the larger of the logged and the recomputed), metres.
    pub s_p: f64,
    /// `S_p` minus the measured separation, metres.
    pub shortfall: f64,
    /// The robot's speed towards the obstacle, m/s.
    pub approach_speed: f64,
    /// True separation, metres (simulator).
    pub true_separation: Option<f64>,
}

/// The audit of a safety log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SsmAudit {
    /// Steps audited.
    pub steps: u64,
    /// Steps that broke the invariant.
    pub violations: u64,
    /// The one with the largest shortfall (first of equals).
    pub worst: Option<Violation>,
    /// Steps whose logged `S_p` (or `S_h`, `S_r`, `S_s`, `T_r`) differs from the one
    /// recomputed from the logged terms: 0 for a log that adds up.
    pub term_mismatches: u64,
    /// The first such step's time, seconds.
    pub first_mismatch: Option<f64>,
    /// Speed epsilon used, m/s.
    pub speed_epsilon: f64,
}

/// Audits `log` with the speed epsilon `epsilon` (m/s).
pub fn audit(log: &[SafetySample], epsilon: f64) -> SsmAudit {
    let mut violations = 0;
    let mut worst: Option<Violation> = None;
    let mut term_mismatches = 0;
    let mut first_mismatch = None;
    for s in log {
        if s.terms_mismatch() {
            term_mismatches += 1;
            first_mismatch.get_or_insert(s.t);
        }
        let Some(shortfall) = s.violation(epsilon) else {
            continue;
        };
        violations += 1;
        if worst.is_none_or(|w| shortfall > w.shortfall) {
            worst = Some(Violation {
                t: s.t,
                state: s.state,
                measured_separation: s.measured_separation.unwrap_or(f64::NAN),
                s_p: s.measured_separation.map_or(f64::NAN, |d| d + shortfall),
                shortfall,
                approach_speed: s.approach_speed.unwrap_or(0.0),
                true_separation: s.true_separation,
            });
        }
    }
    SsmAudit {
        steps: log.len() as u64,
        violations,
        worst,
        term_mismatches,
        first_mismatch,
        speed_epsilon: epsilon,
    }
}

/// The columns of `safety.csv`, in order (documented in the README).
pub const CSV_COLUMNS: [&str; 30] = [
    "t",
    "state",
    "speed_scale",
    "target_scale",
    "stopping",
    "robot_speed",
    "approach_speed",
    "measured_separation",
    "s_p",
    "s_h",
    "s_r",
    "s_s",
    "c",
    "z_d",
    "z_r",
    "v_h",
    "v_h_tracked",
    "v_r",
    "t_r",
    "t_frame",
    "t_age",
    "t_proc",
    "t_cmd",
    "t_b",
    "t_s",
    "clearance",
    "true_separation",
    "frame_age",
    "visible_since",
    "violation",
];

/// Writes `log` as CSV: a header of [`CSV_COLUMNS`], then one row per step; an absent value
/// is an empty field; numbers in Rust's shortest round-trip form (so the file is as
/// deterministic as the run).
pub fn write_csv(log: &[SafetySample], mut out: impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", CSV_COLUMNS.join(","))?;
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for s in log {
        let sep = s.separation;
        let term = |f: fn(&Separation) -> f64| opt(sep.as_ref().map(f));
        let fields = [
            s.t.to_string(),
            s.state.as_str().to_string(),
            s.speed_scale.to_string(),
            s.target_scale.to_string(),
            s.stopping.to_string(),
            s.robot_speed.to_string(),
            opt(s.approach_speed),
            opt(s.measured_separation),
            term(|x| x.s_p),
            term(|x| x.s_h),
            term(|x| x.s_r),
            term(|x| x.s_s),
            term(|x| x.c),
            term(|x| x.z_d),
            term(|x| x.z_r),
            term(|x| x.obstacle_speed),
            sep.map_or(String::new(), |x| x.speed_known.to_string()),
            term(|x| x.robot_speed),
            term(|x| x.reaction_time),
            term(|x| x.t_frame),
            term(|x| x.t_age),
            term(|x| x.t_proc),
            term(|x| x.t_cmd),
            term(|x| x.brake_delay),
            term(|x| x.stopping_time),
            s.clearance.to_string(),
            opt(s.true_separation),
            opt(s.frame_age),
            opt(s.visible_since),
            s.violates().to_string(),
        ];
        writeln!(out, "{}", fields.join(","))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A consistent `S_p` of `s_p` metres: the robot at 0.5 m/s, an unknown obstacle at
    /// 1.6 m/s, `T_r` all frame period, `T_s = 0.2 s` without brake delay, and `Z_d` making
    /// up the rest (so the terms add up).
    fn separation(s_p: f64, reaction_time: f64) -> Separation {
        let (v_h, v_r, t_s) = (1.6, 0.5, 0.2);
        let s_h = v_h * (reaction_time + t_s);
        let s_r = v_r * reaction_time;
        let s_s = v_r * 0.5 * t_s;
        Separation {
            s_h,
            s_r,
            s_s,
            c: 0.0,
            z_d: s_p - s_h - s_r - s_s,
            z_r: 0.0,
            s_p,
            obstacle_speed: v_h,
            speed_known: false,
            robot_speed: v_r,
            t_frame: reaction_time,
            t_age: 0.0,
            t_proc: 0.0,
            t_cmd: 0.0,
            reaction_time,
            brake_delay: 0.0,
            stopping_time: t_s,
        }
    }

    fn sample(t: f64, d: f64, approach: f64) -> SafetySample {
        SafetySample {
            t,
            state: State::Executing,
            speed_scale: 1.0,
            target_scale: 1.0,
            stopping: false,
            robot_speed: 0.5,
            approach_speed: Some(approach),
            measured_separation: Some(d),
            separation: Some(separation(0.4, 0.05)),
            clearance: 0.1,
            visible_since: Some(0.0),
            frame_age: Some(0.01),
            true_separation: Some(d + 0.01),
        }
    }

    #[test]
    fn a_step_violates_only_when_moving_towards_inside_s_p_after_the_reaction_time() {
        assert_eq!(
            sample(1.0, 0.3, 0.2).violation(SPEED_EPSILON),
            Some(0.4 - 0.3)
        );
        // Outside S_p.
        assert!(!sample(1.0, 0.45, 0.2).violates());
        // Moving away, or too slowly.
        assert!(!sample(1.0, 0.3, -0.2).violates());
        assert!(!sample(1.0, 0.3, 0.001).violates());
        // In a commanded stopping ramp.
        assert!(
            !SafetySample {
                stopping: true,
                ..sample(1.0, 0.3, 0.2)
            }
            .violates()
        );
        // Seen for less than the reaction time (0.05 s).
        assert!(
            !SafetySample {
                visible_since: Some(0.96),
                ..sample(1.0, 0.3, 0.2)
            }
            .violates()
        );
        assert!(
            SafetySample {
                visible_since: Some(0.9),
                ..sample(1.0, 0.3, 0.2)
            }
            .violates()
        );
        // No obstacle.
        assert!(
            !SafetySample {
                measured_separation: None,
                separation: None,
                approach_speed: None,
                ..sample(1.0, 0.3, 0.2)
            }
            .violates()
        );
    }

    #[test]
    fn the_audit_counts_violations_and_keeps_the_worst() {
        let log = [
            sample(0.0, 0.5, 0.2),
            sample(1.0, 0.35, 0.2),
            sample(1.1, 0.2, 0.2),
            sample(1.2, 0.3, 0.2),
            sample(1.3, 0.1, -0.2),
        ];
        let a = audit(&log, SPEED_EPSILON);
        assert_eq!(a.steps, 5);
        assert_eq!(a.violations, 3);
        let w = a.worst.unwrap();
        assert_eq!(w.t, 1.1);
        assert!((w.shortfall - 0.2).abs() < 1e-12);
        assert_eq!(w.true_separation, Some(0.2 + 0.01));
    }

    #[test]
    fn a_log_whose_s_p_does_not_add_up_is_flagged_and_judged_by_its_terms() {
        let good = sample(1.0, 0.35, 0.2);
        assert!(!good.terms_mismatch());
        let a = audit(&[good], SPEED_EPSILON);
        assert_eq!((a.violations, a.term_mismatches), (1, 0));
        // Corrupted: the logged total says 0.3 m although the terms add up to 0.4 m. The
        // step (measured 0.35 m) looks fine by the logged total, but not by its terms.
        let mut sep = good.separation.unwrap();
        sep.s_p = 0.3;
        let bad = SafetySample {
            separation: Some(sep),
            ..good
        };
        assert!(bad.terms_mismatch());
        let a = audit(&[sample(0.5, 1.0, 0.2), bad], SPEED_EPSILON);
        assert_eq!(a.term_mismatches, 1);
        assert_eq!(a.first_mismatch, Some(1.0));
        assert_eq!(a.violations, 1, "judged against the recomputed 0.4 m");
        let w = a.worst.unwrap();
        assert!((w.s_p - 0.4).abs() < 1e-12 && (w.shortfall - 0.05).abs() < 1e-12);
        // A corrupted term (the obstacle's speed halved in S_h but not in v_h) is a
        // mismatch too, as is a reaction time that is not the sum of its latencies.
        let mut sep = good.separation.unwrap();
        sep.s_h *= 0.5;
        sep.s_p -= sep.s_h;
        assert!(
            SafetySample {
                separation: Some(sep),
                ..good
            }
            .terms_mismatch()
        );
        let mut sep = good.separation.unwrap();
        sep.t_proc = 0.01;
        assert!(
            SafetySample {
                separation: Some(sep),
                ..good
            }
            .terms_mismatch()
        );
    }

    #[test]
    fn the_csv_has_its_documented_columns_and_empty_fields_for_absent_values() {
        let none = SafetySample {
            measured_separation: None,
            separation: None,
            approach_speed: None,
            true_separation: None,
            ..sample(0.5, 0.3, 0.2)
        };
        let mut out = Vec::new();
        write_csv(&[sample(1.0, 0.3, 0.2), none], &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        assert_eq!(lines[0], CSV_COLUMNS.join(","));
        let row: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(row.len(), CSV_COLUMNS.len());
        let col = |name: &str| CSV_COLUMNS.iter().position(|c| *c == name).unwrap();
        assert_eq!(row[col("state")], "executing");
        assert_eq!(row[col("measured_separation")], "0.3");
        assert_eq!(row[col("s_p")], "0.4");
        assert_eq!(row[col("violation")], "true");
        let row: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(row.len(), CSV_COLUMNS.len());
        assert_eq!(row[col("s_p")], "");
        assert_eq!(row[col("violation")], "false");
    }
}
