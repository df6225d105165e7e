//! Safety parameters of the reactive controller: clearance, filters, the stopping model and
//! the terms of speed and separation monitoring (ISO/TS 15066).

use serde::{Deserialize, Serialize};

use super::text::Source;
use crate::control::ReactorConfig;
use crate::error::Result;

fn default_clearance() -> f64 {
    0.10
}
fn default_padding() -> f64 {
    0.02
}
fn default_filter_radius() -> f64 {
    0.03
}

fn default_hold() -> f64 {
    0.5
}
fn default_unknown_speed() -> f64 {
    1.6
}
fn default_slow_band() -> f64 {
    0.3
}
fn default_sensing() -> f64 {
    0.05
}
fn default_robot_uncertainty() -> f64 {
    0.01
}
fn default_latency() -> f64 {
    crate::control::ssm::DEFAULT_PROCESSING_LATENCY
}
fn default_evade_horizon() -> f64 {
    1.5
}

/// How the robot stops (its stopping-time and stopping-distance model).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoppingSpec {
    /// Joint deceleration the robot can give, rad/s^2 (absent: twice `task.acceleration`).
    #[serde(default)]
    pub max_deceleration: Option<f64>,
    /// Delay before braking begins, seconds.
    #[serde(default)]
    pub brake_delay: f64,
}

/// Bounds on every camera's extrinsic calibration error (where the camera truly sits against
/// the pose it is configured with). They widen the robot filter's padding, so that the
/// robot's own points stay filtered, and `Z_d`, so that obstacle points count as displaced.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSpec {
    /// Error of a camera's position, at most (the norm), metres.
    #[serde(default)]
    pub position: f64,
    /// Error of a camera's orientation, at most (the rotation's angle), degrees.
    #[serde(default)]
    pub rotation_deg: f64,
}

impl CalibrationSpec {
    /// How far the error can move a point `range` metres from the camera, metres.
    pub fn displacement(&self, range: f64) -> f64 {
        self.position + range * self.rotation_deg.to_radians()
    }
}

/// The static-environment filter a controller runs on each camera's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum StaticFilterSpec {
    /// Each pixel's depth against the camera's baseline depth at that pixel and its
    /// neighbours, within the camera noise model's tolerance, before any point is made: only
    /// the pixels that changed become points. Cheaper than `Voxel` (`reflex bench`, 512 x 424:
    /// 0.58 / 0.75 / 1.01 ms per frame for the arm, the UR5 and the Panda against 1.61 /
    /// 1.98 / 2.24 ms); it needs what a controller has anyway, a fixed camera and its baseline
    /// frames.
    #[default]
    Pixel,
    /// Each point against the baseline's points within `filter_radius`, on a voxel grid.
    Voxel,
}

impl StaticFilterSpec {
    /// The core's method.
    pub fn method(self) -> reflex_core::filtering::StaticMethod {
        match self {
            Self::Pixel => reflex_core::filtering::StaticMethod::Pixel,
            Self::Voxel => reflex_core::filtering::StaticMethod::Voxel,
        }
    }
}

/// Safety parameters of the reactive controller (see `reflex_app::control`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// Distance below which an obstacle is a near miss, metres; kept on top of `S_p`.
    #[serde(default = "default_clearance")]
    pub clearance: f64,
    /// Padding of the robot's shapes in the robot filter, metres.
    #[serde(default = "default_padding")]
    pub robot_padding: f64,
    /// Radius of the static-environment filter, metres (the `Voxel` method's; the `Pixel`
    /// method compares each pixel's depth with its baseline within the noise model's
    /// tolerance instead).
    #[serde(default = "default_filter_radius")]
    pub filter_radius: f64,
    /// How the static filter drops the cell's static surfaces (default `Pixel`).
    #[serde(default)]
    pub static_filter: StaticFilterSpec,
    /// The robot's stopping model.
    #[serde(default)]
    pub stopping: StoppingSpec,
    /// The path must be clear this long before the robot resumes, seconds.
    #[serde(default = "default_hold")]
    pub resume_hold: f64,
    /// Look-ahead horizon, seconds.
    #[serde(default = "default_hold")]
    pub lookahead: f64,
    /// Obstacle speed assumed until tracked, m/s (ISO/TS 15066 uses 1.6).
    #[serde(default = "default_unknown_speed")]
    pub unknown_speed: f64,
    /// Slow-down band above the protective distance, metres.
    #[serde(default = "default_slow_band")]
    pub slow_band: f64,
    /// `C`, intrusion distance, metres.
    #[serde(default)]
    pub intrusion: f64,
    /// `Z_d`, sensing uncertainty, metres. When the controller is built it is compared with
    /// what every camera's noise model gives at its working range
    /// (`reflex_core::sensing::uncertainty`); below, the controller uses the model's value
    /// and warns.
    #[serde(default = "default_sensing")]
    pub sensing_uncertainty: f64,
    /// Step in which the cameras deliver depth, metres (0: floating point; 0.001 for
    /// millimetre depth such as ROS `16UC1`): its half is part of `Z_d`'s budget.
    #[serde(default)]
    pub depth_resolution: f64,
    /// `Z_r`, robot position uncertainty, metres (the robot padding is added).
    #[serde(default = "default_robot_uncertainty")]
    pub robot_uncertainty: f64,
    /// `T_proc` of the latency budget: bound on a frame's processing (pipeline plus the
    /// control step that decides on it), seconds; the host controller measures every frame
    /// against it (`Controller::latency`).
    #[serde(default = "default_latency")]
    pub processing_latency: f64,
    /// `T_age` of the latency budget: bound on a frame's age when it arrives (capture to
    /// arrival: driver, transport), seconds; a frame that arrives older is counted.
    #[serde(default)]
    pub frame_latency: f64,
    /// Part of `T_cmd` (with the control period): the robot controller's delay in acting on
    /// a command, seconds.
    #[serde(default)]
    pub command_latency: f64,
    /// Evasion: how far ahead a stopped robot looks for an obstacle that will reach it along
    /// its tracked velocity, seconds (0: no retreats; the robot only stops).
    #[serde(default = "default_evade_horizon")]
    pub evade_horizon: f64,
    /// Bounds on the cameras' calibration error (default: none).
    #[serde(default)]
    pub calibration: CalibrationSpec,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            clearance: default_clearance(),
            robot_padding: default_padding(),
            filter_radius: default_filter_radius(),
            static_filter: StaticFilterSpec::default(),
            stopping: StoppingSpec::default(),
            resume_hold: default_hold(),
            lookahead: default_hold(),
            unknown_speed: default_unknown_speed(),
            slow_band: default_slow_band(),
            intrusion: 0.0,
            sensing_uncertainty: default_sensing(),
            depth_resolution: 0.0,
            robot_uncertainty: default_robot_uncertainty(),
            processing_latency: default_latency(),
            frame_latency: 0.0,
            command_latency: 0.0,
            evade_horizon: default_evade_horizon(),
            calibration: CalibrationSpec::default(),
        }
    }
}

impl SafetySpec {
    /// Checks every value (finite, non-negative; positive where it must be).
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        let s = self;
        for (name, v) in [
            ("safety.clearance", s.clearance),
            ("safety.robot_padding", s.robot_padding),
            ("safety.filter_radius", s.filter_radius),
            ("safety.stopping.brake_delay", s.stopping.brake_delay),
            ("safety.resume_hold", s.resume_hold),
            ("safety.unknown_speed", s.unknown_speed),
            ("safety.slow_band", s.slow_band),
            ("safety.intrusion", s.intrusion),
            ("safety.sensing_uncertainty", s.sensing_uncertainty),
            ("safety.robot_uncertainty", s.robot_uncertainty),
            ("safety.processing_latency", s.processing_latency),
            ("safety.frame_latency", s.frame_latency),
            ("safety.command_latency", s.command_latency),
            ("safety.depth_resolution", s.depth_resolution),
            ("safety.evade_horizon", s.evade_horizon),
            ("safety.calibration.position", s.calibration.position),
            (
                "safety.calibration.rotation_deg",
                s.calibration.rotation_deg,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(source.invalid(name, format!("must be a finite number >= 0, got {v}")));
            }
        }
        if s.calibration.rotation_deg > 10.0 {
            return Err(source.invalid(
                "safety.calibration.rotation_deg",
                format!(
                    "{} degrees is not a calibration error but a wrong pose: give the camera's \
                     pose (at most 10 degrees of error are taken)",
                    s.calibration.rotation_deg
                ),
            ));
        }
        if !(s.lookahead.is_finite() && s.lookahead > 0.0) {
            return Err(source.invalid(
                "safety.lookahead",
                format!("must be a positive number, got {}", s.lookahead),
            ));
        }
        if let Some(d) = s.stopping.max_deceleration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(source.invalid(
                "safety.stopping.max_deceleration",
                format!("must be a positive number, got {d}"),
            ));
        }
        Ok(())
    }

    /// The controller's parameters with these safety settings, for a task whose fastest
    /// joint moves at `reference_joint_speed` with `task_acceleration`, ticked every
    /// `control_period` seconds.
    pub fn reactor_config(
        &self,
        reference_joint_speed: f64,
        task_acceleration: f64,
        control_period: f64,
    ) -> ReactorConfig {
        let mut cfg = ReactorConfig::new(reference_joint_speed, task_acceleration, control_period);
        cfg.clearance = self.clearance;
        cfg.pipeline.robot_filter.padding = self.robot_padding;
        cfg.pipeline.static_filter.radius = self.filter_radius as f32;
        cfg.pipeline.static_method = self.static_filter.method();
        cfg.stopping.max_deceleration = self
            .stopping
            .max_deceleration
            .unwrap_or(2.0 * task_acceleration);
        cfg.stopping.brake_delay = self.stopping.brake_delay;
        cfg.resume_hold = self.resume_hold;
        cfg.lookahead.horizon = self.lookahead;
        cfg.ssm.unknown_speed = self.unknown_speed;
        cfg.ssm.slow_band = self.slow_band;
        cfg.ssm.intrusion = self.intrusion;
        cfg.ssm.sensing_uncertainty = self.sensing_uncertainty;
        cfg.ssm.robot_uncertainty = self.robot_uncertainty;
        cfg.ssm.processing_latency = self.processing_latency;
        cfg.ssm.frame_latency = self.frame_latency;
        cfg.ssm.command_latency = self.command_latency;
        cfg.evade_horizon = self.evade_horizon;
        cfg
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_calibration(position: f64, rotation_deg: f64) -> SafetySpec {
        SafetySpec {
            calibration: CalibrationSpec {
                position,
                rotation_deg,
            },
            ..Default::default()
        }
    }

    #[test]
    fn the_static_filter_is_per_pixel_unless_the_cell_asks_for_voxels() {
        let method = |s: &SafetySpec| s.reactor_config(1.0, 4.0, 0.01).pipeline.static_method;
        use reflex_core::filtering::StaticMethod;
        assert_eq!(method(&SafetySpec::default()), StaticMethod::Pixel);
        let voxel: SafetySpec = ron::from_str("(static_filter: Voxel)").unwrap();
        assert_eq!(method(&voxel), StaticMethod::Voxel);
        let pixel: SafetySpec = ron::from_str("(clearance: 0.1)").unwrap();
        assert_eq!(method(&pixel), StaticMethod::Pixel);
        let bad = ron::from_str::<SafetySpec>("(static_filter: KdTree)")
            .unwrap_err()
            .to_string();
        assert!(bad.contains("Pixel") && bad.contains("Voxel"), "{bad}");
    }

    #[test]
    fn calibration_bounds_are_checked_by_name() {
        assert!(with_calibration(0.005, 0.5).validate("cell.ron").is_ok());
        for (spec, field) in [
            (with_calibration(-0.001, 0.0), "safety.calibration.position"),
            (
                with_calibration(f64::NAN, 0.0),
                "safety.calibration.position",
            ),
            (
                with_calibration(0.0, -1.0),
                "safety.calibration.rotation_deg",
            ),
            (
                with_calibration(0.0, 45.0),
                "safety.calibration.rotation_deg",
            ),
        ] {
            let e = spec.validate("cell.ron").unwrap_err().to_string();
            assert!(e.contains(field) && e.contains("cell.ron"), "{e}");
        }
    }

    #[test]
    fn a_calibration_error_moves_a_point_by_its_position_and_its_arc() {
        let c = CalibrationSpec {
            position: 0.004,
            rotation_deg: 0.5,
        };
        assert!((c.displacement(2.0) - (0.004 + 2.0 * 0.5f64.to_radians())).abs() < 1e-15);
        assert_eq!(CalibrationSpec::default().displacement(3.0), 0.0);
    }

    #[test]
    fn calibration_is_read_from_a_scenario_s_safety_block() {
        let spec: SafetySpec =
            ron::from_str("(calibration: (position: 0.003, rotation_deg: 0.2))").unwrap();
        assert_eq!(spec.calibration.position, 0.003);
        assert_eq!(spec.calibration.rotation_deg, 0.2);
        assert!(ron::from_str::<SafetySpec>("(calibration: (angle: 1.0))").is_err());
    }
}
