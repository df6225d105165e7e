//! The ranges the randomizer draws from: a RON file with every field optional (the defaults
//! below are the documented ranges), so a user sweeps their own cell with their own ranges.
//!
//! ```ron
//! // perturbations.ron: every field may be left out.
//! (
//!     scenario_obstacles: Perturb,     // Keep | Perturb | Drop
//!     speed: (0.2, 2.0),               // m/s, moving obstacles
//!     extra_obstacles: (0, 2),         // how many random obstacles join, inclusive
//!     kinds: (crossing: 3.0, conveyor_drop: 1.0, knocked_over: 1.0, thrown: 1.0),
//!     size: (0.1, 0.4),                // m, largest extent of a crossing obstacle
//!     camera_xyz: 0.005,               // m, calibration error per axis, at most
//!     latency: (0.0, 0.03),            // s, transport delay of each camera's frames
//!     frame_drop: (0.0, 0.01),         // probability that a frame is lost
//!     declare_calibration: true,       // the cell states its calibration error bound
//! )
//! ```

use std::path::Path;

use reflex_app::Result;
use reflex_app::config::Source;
use reflex_app::config::text::{parse_ron, read_text};
use serde::{Deserialize, Serialize};

use crate::scenario::camera_error::MAX_LATENCY;

/// A closed interval `(min, max)`, drawn uniformly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range(pub f64, pub f64);

impl Range {
    /// The lower end.
    pub fn min(&self) -> f64 {
        self.0
    }

    /// The upper end.
    pub fn max(&self) -> f64 {
        self.1
    }

    /// Whether `v` lies in the interval.
    pub fn contains(&self, v: f64) -> bool {
        self.0 <= v && v <= self.1
    }
}

/// What becomes of the scenario's own obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ScenarioObstacles {
    /// As written.
    Keep,
    /// Their paths shifted, their speeds redrawn, their sizes scaled, their start times
    /// jittered (an obstacle present from 0 s stays so, and stays on its height).
    #[default]
    Perturb,
    /// Removed: only the random obstacles remain.
    Drop,
}

/// How often each kind of random obstacle is drawn (relative weights, >= 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KindWeights {
    /// A box, sphere or cylinder crossing the cell in a straight line at a constant speed
    /// through a point of the robot's work space (an AGV's load, a person's arm, a drone).
    pub crossing: f64,
    /// A part leaving the end of a conveyor beside the work space: it flies off the belt,
    /// falls, lands, rolls or slides (physics).
    pub conveyor_drop: f64,
    /// A tall box standing beside the work space, knocked over towards it (physics).
    pub knocked_over: f64,
    /// A part thrown from outside the work space through a point of it (physics).
    pub thrown: f64,
}

impl Default for KindWeights {
    fn default() -> Self {
        Self {
            crossing: 3.0,
            conveyor_drop: 1.0,
            knocked_over: 1.0,
            thrown: 1.0,
        }
    }
}

/// The perturbation ranges (see the module docs). Lengths in metres, times in seconds,
/// speeds in m/s, angles in degrees.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizeConfig {
    /// What becomes of the scenario's own obstacles.
    pub scenario_obstacles: ScenarioObstacles,
    /// Speed of a moving obstacle (a scenario obstacle's new speed, a crossing obstacle's).
    pub speed: Range,
    /// Shift of a scenario obstacle's whole path, at most, per axis (x, y, z).
    pub path_offset: [f64; 3],
    /// Scale of a scenario obstacle's size.
    pub size_scale: Range,
    /// Shift of a scenario obstacle's start time, at most, either way (never below 0).
    pub start_jitter: f64,
    /// How many random obstacles join the cell (inclusive).
    pub extra_obstacles: (u32, u32),
    /// Relative weights of their kinds.
    pub kinds: KindWeights,
    /// When a random obstacle appears.
    pub start_time: Range,
    /// Largest extent of a crossing obstacle.
    pub size: Range,
    /// Largest extent of a part (conveyor, thrown).
    pub part_size: Range,
    /// Height of a box that is knocked over (its footprint is a quarter to a half of it).
    pub box_height: Range,
    /// Speed of the conveyor a part leaves.
    pub conveyor_speed: Range,
    /// Launch speed of a thrown part (before gravity adds to it).
    pub throw_speed: Range,
    /// Spin that knocks a box over, degrees per second.
    pub knock_spin_deg: Range,
    /// Elevation of a crossing obstacle's direction above or below horizontal, at most.
    pub elevation_deg: f64,
    /// How far outside the robot's task envelope (every body over one task cycle) a random
    /// obstacle starts, at least.
    pub entry_margin: f64,
    /// Calibration error of each camera's position, at most, per axis.
    pub camera_xyz: f64,
    /// Calibration error of each camera's orientation, at most, per axis.
    pub camera_rpy_deg: f64,
    /// Scale of each Kinect-like camera's noise (`sigma_a`, `sigma_b`).
    pub noise_scale: Range,
    /// Transport delay of each camera's frames.
    pub latency: Range,
    /// Probability that a frame is lost, per camera.
    pub frame_drop: Range,
    /// Whether the perturbed cell states the bound of its cameras' calibration errors in
    /// `safety.calibration`, as an integrator states the accuracy of their calibration
    /// (false: the controller is not told, a cell calibrated worse than it claims).
    pub declare_calibration: bool,
}

impl Default for RandomizeConfig {
    fn default() -> Self {
        Self {
            scenario_obstacles: ScenarioObstacles::Perturb,
            speed: Range(0.2, 2.0),
            path_offset: [0.25, 0.25, 0.1],
            size_scale: Range(0.7, 1.3),
            start_jitter: 1.0,
            extra_obstacles: (0, 2),
            kinds: KindWeights::default(),
            start_time: Range(0.5, 8.0),
            size: Range(0.1, 0.4),
            part_size: Range(0.04, 0.12),
            box_height: Range(0.3, 0.7),
            conveyor_speed: Range(0.1, 0.5),
            throw_speed: Range(1.0, 2.0),
            knock_spin_deg: Range(60.0, 180.0),
            elevation_deg: 20.0,
            entry_margin: 0.3,
            camera_xyz: 0.005,
            camera_rpy_deg: 0.3,
            noise_scale: Range(0.5, 2.0),
            latency: Range(0.0, 0.03),
            frame_drop: Range(0.0, 0.01),
            declare_calibration: true,
        }
    }
}

impl RandomizeConfig {
    /// Reads and checks a randomizer file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_text(path, "read randomizer ranges")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks randomizer text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Self> {
        let config: Self = parse_ron(text, origin)?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Checks every range: finite, `min <= max`, inside what the field can mean.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        let range = |name: &str, r: Range, lo: f64, hi: f64, what: &str| -> Result<()> {
            if !(r.0.is_finite() && r.1.is_finite()) {
                return Err(source.invalid(
                    name,
                    format!("({}, {}) is not a pair of finite numbers", r.0, r.1),
                ));
            }
            if r.0 > r.1 {
                return Err(source.invalid(
                    name,
                    format!("({}, {}): the minimum is above the maximum", r.0, r.1),
                ));
            }
            if r.0 < lo || r.1 > hi {
                return Err(
                    source.invalid(name, format!("({}, {}) must lie within {what}", r.0, r.1))
                );
            }
            Ok(())
        };
        let positive = |name: &str, r: Range| -> Result<()> {
            range(name, r, 0.0, f64::MAX, "(0, inf)")?;
            if r.0 <= 0.0 {
                return Err(source.invalid(name, format!("({}, {}) must be positive", r.0, r.1)));
            }
            Ok(())
        };
        let at_least_zero = |name: &str, v: f64| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(source.invalid(name, format!("must be a finite number >= 0, got {v}")))
            }
        };
        positive("speed", self.speed)?;
        positive("size_scale", self.size_scale)?;
        positive("size", self.size)?;
        positive("part_size", self.part_size)?;
        positive("box_height", self.box_height)?;
        positive("conveyor_speed", self.conveyor_speed)?;
        positive("throw_speed", self.throw_speed)?;
        positive("noise_scale", self.noise_scale)?;
        range(
            "knock_spin_deg",
            self.knock_spin_deg,
            0.0,
            3600.0,
            "[0, 3600] degrees per second",
        )?;
        range("start_time", self.start_time, 0.0, f64::MAX, "[0, inf) s")?;
        range(
            "latency",
            self.latency,
            0.0,
            MAX_LATENCY,
            &format!("[0, {MAX_LATENCY}] s"),
        )?;
        range("frame_drop", self.frame_drop, 0.0, 0.999, "[0, 1)")?;
        for (k, v) in self.path_offset.iter().enumerate() {
            at_least_zero(&format!("path_offset[{k}]"), *v)?;
        }
        at_least_zero("start_jitter", self.start_jitter)?;
        at_least_zero("entry_margin", self.entry_margin)?;
        at_least_zero("camera_xyz", self.camera_xyz)?;
        at_least_zero("camera_rpy_deg", self.camera_rpy_deg)?;
        if !(self.elevation_deg.is_finite() && (0.0..=80.0).contains(&self.elevation_deg)) {
            return Err(source.invalid(
                "elevation_deg",
                format!(
                    "must be between 0 and 80 degrees, got {}",
                    self.elevation_deg
                ),
            ));
        }
        let (lo, hi) = self.extra_obstacles;
        if lo > hi || hi > 16 {
            return Err(source.invalid(
                "extra_obstacles",
                format!("({lo}, {hi}) must be (min, max) with min <= max <= 16"),
            ));
        }
        let k = &self.kinds;
        for (name, w) in [
            ("kinds.crossing", k.crossing),
            ("kinds.conveyor_drop", k.conveyor_drop),
            ("kinds.knocked_over", k.knocked_over),
            ("kinds.thrown", k.thrown),
        ] {
            at_least_zero(name, w)?;
        }
        if hi > 0 && k.crossing + k.conveyor_drop + k.knocked_over + k.thrown <= 0.0 {
            return Err(source.invalid(
                "kinds",
                "every weight is 0, yet extra obstacles are asked for: give one kind a weight",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_gives_the_defaults_and_they_are_valid() {
        let c = RandomizeConfig::parse("()", "t.ron").unwrap();
        assert_eq!(c, RandomizeConfig::default());
        assert_eq!(c.speed, Range(0.2, 2.0));
    }

    #[test]
    fn bad_ranges_are_refused_with_the_field_named() {
        for (text, field, words) in [
            ("(speed: (2.0, 0.2))", "speed", "minimum is above"),
            ("(speed: (0.0, 1.0))", "speed", "positive"),
            ("(latency: (0.0, 5.0))", "latency", "within"),
            ("(frame_drop: (0.0, 1.0))", "frame_drop", "within"),
            ("(extra_obstacles: (3, 1))", "extra_obstacles", "min <= max"),
            ("(start_jitter: -1.0)", "start_jitter", ">= 0"),
            ("(elevation_deg: 95.0)", "elevation_deg", "between 0 and 80"),
            (
                "(kinds: (crossing: 0.0, conveyor_drop: 0.0, knocked_over: 0.0, thrown: 0.0))",
                "kinds",
                "every weight is 0",
            ),
        ] {
            let e = RandomizeConfig::parse(text, "ranges.ron")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("ranges.ron") && e.contains(field) && e.contains(words),
                "{text}: {e}"
            );
        }
        let e = RandomizeConfig::parse("(sped: (0.2, 2.0))", "ranges.ron")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sped"), "{e}");
    }
}
