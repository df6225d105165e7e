//! The controller's whole configuration: what a host fills in (or writes as a RON file)
//! to get a [`crate::Controller`] without a scenario file.
//!
//! ```ron
//! (
//!     robot: (urdf: "assets/robots/reflex_arm6.urdf", base: XyzRpy(xyz: (0, 0, 0))),
//!     cameras: [(name: "kinect", model: Fov(width: 512, height: 424, fov_deg: 70.0),
//!                pose: LookAt(eye: (2.2, 0.0, 1.8), target: (0.4, 0.0, 0.5)), rate_hz: 30.0)],
//!     scene: [(name: "table", shape: Box(size: (1.2, 0.8, 0.05)), pose: XyzRpy(xyz: (0.6, 0, 0.4)))],
//!     task: (waypoints: [(name: "pick", joints_deg: [0, 30, 60, 0, 90, 0]),
//!                        (name: "place", joints_deg: [90, 30, 60, 0, 90, 0])],
//!            acceleration: 2.0),
//!     safety: (clearance: 0.10),   // every field optional, see SafetySpec
//!     control_period: 0.01,
//! )
//! ```
//!
//! A scenario file holds the same `robot`, `cameras`, `scene`, `task` and `safety` fields in
//! the same syntax.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::camera::CameraSpec;
use super::pose::{PoseSpec, ShapeSpec, check_pose, check_shape};
use super::robot::RobotSpec;
use super::safety::SafetySpec;
use super::task::TaskSpec;
use super::text::{Source, parse_ron, read_text};
use crate::error::Result;

/// A body of the static scene (known to the planner; the static filter learns the rest from
/// the baseline frames).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticSpec {
    /// Unique name (the label's name).
    pub name: String,
    /// Its shape.
    pub shape: ShapeSpec,
    /// Its pose in the world.
    #[serde(default)]
    pub pose: PoseSpec,
}

impl StaticSpec {
    /// The static scene as collision shapes, named as in the file (meshes as triangle
    /// meshes: the planner's and the ground truth's view); paths resolve against `source`.
    pub fn scene_shapes(
        scene: &[StaticSpec],
        source: &Source,
    ) -> crate::error::Result<Vec<reflex_core::collision::SceneShape>> {
        scene
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let at = format!("scene[{i}] '{}'", s.name);
                let pose = super::pose::pose_from_spec(&s.pose)
                    .map_err(|m| source.invalid(format!("{at}.pose"), m))?;
                let shape = super::pose::build_shape(&s.shape, pose, false, source, &at)?;
                Ok(reflex_core::collision::SceneShape {
                    name: s.name.clone(),
                    pose: shape.pose,
                    shape: shape.shape,
                })
            })
            .collect()
    }
}

/// Everything a [`crate::Controller`] is built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// The robot.
    pub robot: RobotSpec,
    /// The depth cameras, in the order their indices take.
    #[serde(default)]
    pub cameras: Vec<CameraSpec>,
    /// Static bodies the planner keeps clear of.
    #[serde(default)]
    pub scene: Vec<StaticSpec>,
    /// The task.
    pub task: TaskSpec,
    /// Safety parameters.
    #[serde(default)]
    pub safety: SafetySpec,
    /// How often the host ticks the controller, seconds; each tick's setpoint is for one period
    /// later.
    pub control_period: f64,
    /// Seed of the planner's random numbers.
    #[serde(default)]
    pub seed: u64,
}

impl ControllerSpec {
    /// Reads and checks a configuration file; paths in it resolve against its folder.
    pub fn load(path: &Path) -> Result<(ControllerSpec, Source)> {
        let text = read_text(path, "read controller configuration")?;
        let source = Source::file(path);
        Ok((Self::parse(&text, &source.origin)?, source))
    }

    /// Parses and checks configuration text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<ControllerSpec> {
        let spec: ControllerSpec = parse_ron(text, origin)?;
        spec.validate(origin)?;
        Ok(spec)
    }

    /// Checks values that parse but cannot be used.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        if !(self.control_period.is_finite() && self.control_period > 0.0) {
            return Err(source.invalid(
                "control_period",
                format!(
                    "must be a positive number of seconds, got {}",
                    self.control_period
                ),
            ));
        }
        validate_parts(
            &self.robot,
            &self.scene,
            &self.cameras,
            &self.task,
            &self.safety,
            origin,
            &mut Vec::new(),
        )
    }
}

/// Checks the parts a controller configuration and a scenario share; `names` collects the
/// names seen (names are unique across scene bodies and cameras, and the scenario adds its
/// obstacles).
pub fn validate_parts(
    robot: &RobotSpec,
    scene: &[StaticSpec],
    cameras: &[CameraSpec],
    task: &TaskSpec,
    safety: &SafetySpec,
    origin: &str,
    names: &mut Vec<(String, String)>,
) -> Result<()> {
    robot.validate(origin)?;
    for (i, s) in scene.iter().enumerate() {
        let at = format!("scene[{i}] '{}'", s.name);
        unique_name(names, &s.name, &at, origin)?;
        check_shape(&s.shape, &format!("{at}.shape"), origin)?;
        check_pose(&s.pose, &format!("{at}.pose"), origin)?;
    }
    for (i, c) in cameras.iter().enumerate() {
        let at = format!("cameras[{i}] '{}'", c.name);
        unique_name(names, &c.name, &at, origin)?;
        c.validate(&at, origin)?;
    }
    task.validate(origin)?;
    safety.validate(origin)
}

/// Refuses an empty name or one already in `names`, else records it.
pub fn unique_name(
    names: &mut Vec<(String, String)>,
    name: &str,
    at: &str,
    origin: &str,
) -> Result<()> {
    let source = Source::text(origin, None);
    if name.is_empty() {
        return Err(source.invalid(at, "name must not be empty"));
    }
    if let Some((_, first)) = names.iter().find(|(n, _)| n == name) {
        return Err(source.invalid(
            at,
            format!("name '{name}' is already used by {first}: names must be unique"),
        ));
    }
    names.push((name.to_string(), at.to_string()));
    Ok(())
}
