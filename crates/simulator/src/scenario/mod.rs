//! Scenario files: one RON file describes a cell (robot, static scene, cameras, obstacles and
//! their flows, the robot's task, safety parameters, injected faults, simulation settings).
//!
//! The robot, scene, cameras, task and safety are written exactly as in a controller
//! configuration ([`reflex_app::config`]): a scenario is that configuration plus what only a
//! simulation has. Every struct denies unknown fields. Lengths are metres, times seconds,
//! angles radians, except where a field's name ends in `_deg` (degrees).
//!
//! Paths (URDF, package roots, meshes) resolve against the scenario file's folder, then each of
//! its parent folders (so `assets/robots/...` works from `scenarios/`), then the current
//! directory.
//!
//! | module | owns |
//! | --- | --- |
//! | [`obstacle`] | [`ObstacleSpec`], [`FlowSpec`]: what moves and how |
//! | [`fault`] | [`FaultSpec`], [`FaultKind`]: injected camera faults |
//! | [`camera_error`] | [`CameraErrorSpec`]: calibration error, transport delay, dropped frames |

pub mod camera_error;
pub mod fault;
pub mod obstacle;

use std::path::Path;

use reflex_app::Result;
use reflex_app::config::cell::{unique_name, validate_parts};
use reflex_app::config::text::read_text;
use reflex_app::config::{
    CameraSpec, ControllerSpec, RobotSpec, SafetySpec, Source, StaticSpec, TaskSpec, parse_ron,
};
use serde::{Deserialize, Serialize};

pub use camera_error::CameraErrorSpec;
pub use fault::{FaultKind, FaultSpec};
pub use obstacle::{FlowSpec, GRAVITY, ObstacleSpec, TimedPoint};

/// Clock and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Length of one step, seconds.
    pub time_step: f64,
    /// Simulated time, seconds.
    pub duration: f64,
    /// Seed of every random number (camera noise).
    #[serde(default)]
    pub seed: u64,
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the scenario.
    pub name: String,
    /// One or two sentences on what it shows.
    #[serde(default)]
    pub description: String,
    /// The robot.
    pub robot: RobotSpec,
    /// Static bodies.
    #[serde(default)]
    pub scene: Vec<StaticSpec>,
    /// Depth cameras.
    #[serde(default)]
    pub cameras: Vec<CameraSpec>,
    /// Moving obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The robot's task.
    pub task: TaskSpec,
    /// Safety parameters.
    #[serde(default)]
    pub safety: SafetySpec,
    /// Injected input faults (for testing the watchdog end to end).
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// What the cameras do that the controller is not told (calibration error, transport
    /// delay, dropped frames); at most one entry per camera.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub camera_errors: Vec<CameraErrorSpec>,
    /// Clock and seed.
    pub simulation: SimulationSpec,
}

/// A parsed scenario with where it came from (for resolving paths and for messages).
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The contents.
    pub scenario: Scenario,
    /// Its origin and the folder its paths resolve against.
    pub source: Source,
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<LoadedScenario> {
        let text = read_text(path, "read scenario")?;
        let source = Source::file(path);
        let scenario = Self::parse(&text, &source.origin)?;
        Ok(LoadedScenario { scenario, source })
    }

    /// Parses and checks scenario text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario> {
        let scenario: Scenario = parse_ron(text, origin)?;
        scenario.validate(origin)?;
        Ok(scenario)
    }

    /// The controller's configuration this scenario describes: its robot, cameras, static
    /// scene, task and safety, ticked at the simulation's time step, seeded with `seed`.
    pub fn controller_spec(&self, seed: u64) -> ControllerSpec {
        ControllerSpec {
            robot: self.robot.clone(),
            cameras: self.cameras.clone(),
            scene: self.scene.clone(),
            task: self.task.clone(),
            safety: self.safety.clone(),
            control_period: self.simulation.time_step,
            seed,
        }
    }

    /// Checks values that parse but cannot be used (non-finite numbers, non-positive sizes,
    /// duplicate names, empty flows, ...).
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        let sim = &self.simulation;
        for (name, v) in [
            ("simulation.time_step", sim.time_step),
            ("simulation.duration", sim.duration),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(source.invalid(name, format!("must be a positive number, got {v}")));
            }
        }
        if sim.duration / sim.time_step > 10_000_000.0 {
            return Err(source.invalid(
                "simulation.duration",
                format!(
                    "{} s at steps of {} s is over 10 million steps: shorten it or take longer steps",
                    sim.duration, sim.time_step
                ),
            ));
        }
        // A camera faster than the clock would deliver several frames per step, of which the
        // simulation shows one: say so instead of silently running at the step rate.
        for (i, c) in self.cameras.iter().enumerate() {
            if c.rate_hz.is_finite() && c.rate_hz * sim.time_step > 1.0 + 1e-9 {
                return Err(source.invalid(
                    format!("cameras[{i}] '{}'.rate_hz", c.name),
                    format!(
                        "{} Hz is faster than the simulation's time step of {} s allows (at most {} Hz): lower the rate or shorten the step",
                        c.rate_hz,
                        sim.time_step,
                        1.0 / sim.time_step
                    ),
                ));
            }
        }
        let mut names = Vec::new();
        validate_parts(
            &self.robot,
            &self.scene,
            &self.cameras,
            &self.task,
            &self.safety,
            origin,
            &mut names,
        )?;
        for (i, o) in self.obstacles.iter().enumerate() {
            let at = format!("obstacles[{i}] '{}'", o.name);
            unique_name(&mut names, &o.name, &at, origin)?;
            o.validate(&at, origin)?;
        }
        for (i, f) in self.faults.iter().enumerate() {
            let (kind, camera, from, to) = f.parts();
            let at = format!("faults[{i}] {kind}");
            if !self.cameras.iter().any(|c| c.name == camera) {
                return Err(source.invalid(
                    format!("{at}.camera"),
                    format!(
                        "no camera '{camera}'; the cameras are: {}",
                        self.cameras
                            .iter()
                            .map(|c| c.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            if !(from.is_finite() && to.is_finite() && from >= 0.0 && to > from) {
                return Err(source.invalid(
                    at,
                    format!("needs 0 <= from < to (seconds), got from {from}, to {to}"),
                ));
            }
        }
        for (i, e) in self.camera_errors.iter().enumerate() {
            let at = format!("camera_errors[{i}]");
            if !self.cameras.iter().any(|c| c.name == e.camera) {
                return Err(source.invalid(
                    format!("{at}.camera"),
                    format!(
                        "no camera '{}'; the cameras are: {}",
                        e.camera,
                        self.cameras
                            .iter()
                            .map(|c| c.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            if self.camera_errors[..i].iter().any(|o| o.camera == e.camera) {
                return Err(source.invalid(
                    format!("{at}.camera"),
                    format!("camera '{}' has errors given twice", e.camera),
                ));
            }
            e.validate(&at, origin)?;
        }
        Ok(())
    }

    /// The errors of camera `name` (none: a perfect camera).
    pub fn camera_error(&self, name: &str) -> Option<&CameraErrorSpec> {
        self.camera_errors.iter().find(|e| e.camera == name)
    }
}
