//! The watchdog: are the controller's inputs good enough to trust "no obstacle"?
//!
//! A fault is raised when
//! - a camera delivered no frame for more than `stale_periods` of its periods (`camera_stale`);
//! - a frame's timestamp is older than the latest joint state by more than
//!   `stamp_tolerance_periods` of the camera's periods (`stale_frame`), or did not advance past
//!   the previous frame's (`frozen_frame`);
//! - a frame has the wrong number of pixels (`frame_size`);
//! - fewer than `min_valid_fraction` of the pixels that were valid in the camera's baseline
//!   are valid (`depth_invalid`): pixels the camera cannot see (0, NaN, infinite, negative)
//!   are never free space, so a mostly blind frame cannot clear the robot;
//! - joint states stopped arriving for longer than `joint_timeout` (`joints_stale`).
//!
//! A bad frame is not processed. A camera's fault clears with its next good frame; the
//! controller then waits for the hold time with the path clear before it recovers.

use crate::control::state::Reason;

/// Parameters of the watchdog.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WatchdogParams {
    /// A camera is stale after this many periods without a frame (default 2).
    pub stale_periods: f64,
    /// A frame older than the joint state by more than this many periods is stale (default 1.5).
    pub stamp_tolerance_periods: f64,
    /// Share of the baseline's valid pixels that must be valid (default 0.5).
    pub min_valid_fraction: f64,
    /// Joint states older than this are stale, seconds (default 0.05).
    pub joint_timeout: f64,
}

impl Default for WatchdogParams {
    fn default() -> Self {
        Self {
            stale_periods: 2.0,
            stamp_tolerance_periods: 1.5,
            min_valid_fraction: 0.5,
            joint_timeout: 0.05,
        }
    }
}

#[derive(Debug, Clone)]
struct CameraWatch {
    period: f64,
    pixels: usize,
    baseline_valid: usize,
    last_arrival: Option<f64>,
    last_stamp: Option<f64>,
    bad: Option<Reason>,
}

/// One fault found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Why.
    pub reason: Reason,
    /// The camera concerned (`None`: joint states).
    pub camera: Option<usize>,
}

/// Watches every input.
#[derive(Debug, Clone, Default)]
pub struct Watchdog {
    params: WatchdogParams,
    cameras: Vec<CameraWatch>,
    joints: Option<f64>,
    started: Option<f64>,
}

impl Watchdog {
    /// A watchdog with no camera.
    pub fn new(params: WatchdogParams) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    /// Adds a camera of `pixels` pixels delivering at `rate_hz`.
    pub fn add_camera(&mut self, rate_hz: f64, pixels: usize) {
        self.cameras.push(CameraWatch {
            period: 1.0 / rate_hz,
            pixels,
            baseline_valid: pixels,
            last_arrival: None,
            last_stamp: None,
            bad: None,
        });
    }

    /// Sets the number of valid pixels of a camera's baseline.
    pub fn set_baseline_valid(&mut self, camera: usize, valid: usize) {
        if let Some(c) = self.cameras.get_mut(camera) {
            c.baseline_valid = valid;
        }
    }

    /// Raises the number of valid pixels of a camera's baseline to `valid` if below (a view
    /// added to the baseline).
    pub fn raise_baseline_valid(&mut self, camera: usize, valid: usize) {
        if let Some(c) = self.cameras.get_mut(camera) {
            c.baseline_valid = c.baseline_valid.max(valid);
        }
    }

    /// A joint state arrived at time `t`.
    pub fn joints(&mut self, t: f64) {
        self.joints = Some(t);
        self.started.get_or_insert(t);
    }

    /// Judges a frame arriving at time `now` with timestamp `stamp`: `Ok` to process it, or
    /// the fault. Every frame counts as an arrival (a camera sending garbage is not silent).
    pub fn frame(
        &mut self,
        camera: usize,
        now: f64,
        stamp: f64,
        depth: &[f32],
    ) -> Result<(), Reason> {
        let p = self.params;
        let joints = self.joints;
        let Some(c) = self.cameras.get_mut(camera) else {
            return Err(Reason::FrameSize);
        };
        c.last_arrival = Some(now);
        let verdict = if depth.len() != c.pixels {
            Err(Reason::FrameSize)
        } else if !stamp.is_finite() || c.last_stamp.is_some_and(|s| stamp <= s) {
            Err(Reason::FrozenFrame)
        } else if joints.is_some_and(|j| j - stamp > p.stamp_tolerance_periods * c.period) {
            Err(Reason::StaleFrame)
        } else {
            // Finite and positive, as one branch-free comparison per pixel (NaN compares
            // false), so that the count can vectorise.
            let valid: usize = depth
                .iter()
                .map(|&d| usize::from(d > 0.0 && d < f32::INFINITY))
                .sum();
            if (valid as f64) < p.min_valid_fraction * c.baseline_valid as f64 {
                Err(Reason::DepthInvalid)
            } else {
                Ok(())
            }
        };
        if stamp.is_finite() && c.last_stamp.is_none_or(|s| stamp > s) {
            c.last_stamp = Some(stamp);
        }
        c.bad = verdict.err();
        verdict
    }

    /// Refuses a frame of `camera` arriving at `now` for `reason` after the fact (a frame of
    /// the wrong size that the host layer refused, one processed too slowly): the camera is
    /// in fault until its next good frame.
    pub fn reject(&mut self, camera: usize, now: f64, reason: Reason) {
        if let Some(c) = self.cameras.get_mut(camera) {
            c.last_arrival = Some(now);
            c.bad = Some(reason);
        }
    }

    /// The first fault at time `t` (cameras in order, then joints), if any.
    pub fn check(&self, t: f64) -> Option<Fault> {
        let p = self.params;
        let since = self.started.unwrap_or(t);
        for (i, c) in self.cameras.iter().enumerate() {
            if let Some(reason) = c.bad {
                return Some(Fault {
                    reason,
                    camera: Some(i),
                });
            }
            let last = c.last_arrival.unwrap_or(since);
            if t - last > p.stale_periods * c.period + 1e-9 {
                return Some(Fault {
                    reason: Reason::CameraStale,
                    camera: Some(i),
                });
            }
        }
        match self.joints {
            Some(j) if t - j <= p.joint_timeout + 1e-9 => None,
            _ => Some(Fault {
                reason: Reason::JointsStale,
                camera: None,
            }),
        }
    }

    /// Whether every camera has delivered a good frame.
    pub fn all_cameras_seen(&self) -> bool {
        self.cameras
            .iter()
            .all(|c| c.last_stamp.is_some() && c.bad.is_none())
    }

    /// The slowest camera's period, seconds (0 without cameras).
    pub fn slowest_period(&self) -> f64 {
        self.cameras.iter().map(|c| c.period).fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_input_fault_is_named() {
        let mut w = Watchdog::new(WatchdogParams::default());
        w.add_camera(10.0, 4);
        w.joints(0.0);
        assert_eq!(w.frame(0, 0.0, 0.0, &[1.0; 4]), Ok(()));
        assert_eq!(w.check(0.0), None);
        assert_eq!(
            w.check(0.15),
            Some(Fault {
                reason: Reason::JointsStale,
                camera: None
            })
        );
        w.joints(0.15);
        assert_eq!(w.check(0.15), None);
        w.joints(0.25);
        assert_eq!(w.check(0.25).unwrap().reason, Reason::CameraStale);
        assert_eq!(w.frame(0, 0.25, 0.0, &[1.0; 4]), Err(Reason::FrozenFrame));
        assert_eq!(w.frame(0, 0.25, 0.05, &[1.0; 4]), Err(Reason::StaleFrame));
        assert_eq!(w.frame(0, 0.25, 0.25, &[1.0; 3]), Err(Reason::FrameSize));
        assert_eq!(
            w.frame(0, 0.26, 0.26, &[f32::NAN, 0.0, -1.0, 2.0]),
            Err(Reason::DepthInvalid)
        );
        assert_eq!(w.check(0.26).unwrap().reason, Reason::DepthInvalid);
        assert_eq!(
            w.frame(0, 0.27, 0.27, &[1.0, 1.0, f32::INFINITY, 2.0]),
            Ok(())
        );
        assert_eq!(w.check(0.27), None);
    }

    #[test]
    fn a_frame_refused_after_the_fact_faults_its_camera_until_a_good_frame() {
        let mut w = Watchdog::new(WatchdogParams::default());
        w.add_camera(10.0, 4);
        w.add_camera(10.0, 4);
        w.joints(0.0);
        assert_eq!(w.frame(0, 0.0, 0.0, &[1.0; 4]), Ok(()));
        assert_eq!(w.frame(1, 0.0, 0.0, &[1.0; 4]), Ok(()));
        w.reject(1, 0.02, Reason::FrameSize);
        assert_eq!(
            w.check(0.02),
            Some(Fault {
                reason: Reason::FrameSize,
                camera: Some(1)
            })
        );
        assert!(!w.all_cameras_seen());
        // The fault holds while no good frame comes; the next good one clears it.
        w.joints(0.2);
        assert_eq!(w.frame(0, 0.2, 0.2, &[1.0; 4]), Ok(()));
        assert_eq!(w.check(0.2).unwrap().reason, Reason::FrameSize);
        assert_eq!(w.frame(1, 0.21, 0.21, &[1.0; 4]), Ok(()));
        assert_eq!(w.check(0.21), None);
        assert!(w.all_cameras_seen());
        // An unknown camera is ignored.
        w.reject(7, 0.3, Reason::StaleFrame);
        assert_eq!(w.check(0.21), None);
    }
}
