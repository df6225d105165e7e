//! The robot: its URDF, where `package://` meshes are found, where it stands, the tool it
//! carries and the joints it starts at. One description for scenario files and the
//! controller's configuration.

use reflex_core::Pose;
use reflex_core::collision::DisabledPairs;
use reflex_core::robot::{CollisionShape, LoadOptions, MeshMode, PackageRoots, RobotModel};
use serde::{Deserialize, Serialize};

use super::pose::{PoseSpec, ShapeSpec, build_shape, check_pose, check_shape, pose_from_spec};
use super::text::Source;
use crate::error::Result;

/// A tool attached to a robot link (rendered and measured as part of the robot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// Name of the tool (its label is `tool/NAME`).
    pub name: String,
    /// The link it is fixed to (for example `tool0`).
    pub link: String,
    /// Its shape.
    pub shape: ShapeSpec,
    /// Its pose in the link frame.
    #[serde(default)]
    pub pose: PoseSpec,
}

/// The robot of the cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// The URDF file.
    pub urdf: String,
    /// Folders searched for `package://` URIs.
    #[serde(default)]
    pub package_roots: Vec<String>,
    /// Pose of the robot's root link in the world.
    #[serde(default)]
    pub base: PoseSpec,
    /// Joint vector at time 0, degrees (revolute joints; prismatic ones take millimetres'
    /// worth of degrees, so use `start_joints` for them). Absent: zero, clamped into each
    /// joint's limits.
    #[serde(default)]
    pub start_joints_deg: Option<Vec<f64>>,
    /// Joint vector at time 0 in radians or metres (instead of `start_joints_deg`).
    #[serde(default)]
    pub start_joints: Option<Vec<f64>>,
    /// The robot's SRDF: its `disable_collisions` pairs are never checked for
    /// self-collision (absent: every pair is).
    #[serde(default)]
    pub srdf: Option<String>,
    /// Use triangle meshes instead of convex hulls for mesh links.
    #[serde(default)]
    pub trimesh: bool,
    /// A tool fixed to a link.
    #[serde(default)]
    pub tool: Option<ToolSpec>,
}

/// A tool on a loaded robot.
#[derive(Debug, Clone)]
pub struct Tool {
    /// The tool's name.
    pub name: String,
    /// The link it is fixed to.
    pub link: String,
    /// Index of that link in the model.
    pub link_index: usize,
    /// Its shape, posed in the link frame.
    pub shape: CollisionShape,
}

/// A robot loaded from its description.
#[derive(Debug, Clone)]
pub struct Robot {
    /// The kinematic and collision model.
    pub model: RobotModel,
    /// Pose of the root link in the world.
    pub base: Pose,
    /// The tool, if any.
    pub tool: Option<Tool>,
    /// The joint vector at time 0 (checked against the limits).
    pub start: Vec<f64>,
    /// Link pairs never checked for self-collision (from the SRDF).
    pub disabled_pairs: DisabledPairs,
}

impl RobotSpec {
    /// Checks what can be checked without reading files.
    pub fn validate(&self, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        check_pose(&self.base, "robot.base", origin)?;
        if self.start_joints.is_some() && self.start_joints_deg.is_some() {
            return Err(source.invalid("robot", "give start_joints or start_joints_deg, not both"));
        }
        for v in [&self.start_joints, &self.start_joints_deg]
            .into_iter()
            .flatten()
        {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(
                    source.invalid("robot.start_joints", format!("{x} is not a finite number"))
                );
            }
        }
        if let Some(tool) = &self.tool {
            let at = format!("robot.tool '{}'", tool.name);
            check_shape(&tool.shape, &format!("{at}.shape"), origin)?;
            check_pose(&tool.pose, &format!("{at}.pose"), origin)?;
        }
        Ok(())
    }

    /// Loads the URDF (and its meshes), the tool and the start joints.
    pub fn load(&self, source: &Source) -> Result<Robot> {
        let urdf = source.resolve(&self.urdf, "robot.urdf")?;
        let mut roots = Vec::new();
        for (i, r) in self.package_roots.iter().enumerate() {
            roots.push(source.resolve(r, &format!("robot.package_roots[{i}]"))?);
        }
        let load = LoadOptions {
            package_roots: PackageRoots::new(roots),
            mesh_mode: if self.trimesh {
                MeshMode::TriMesh
            } else {
                MeshMode::ConvexHull
            },
        };
        let model = RobotModel::from_urdf_file(&urdf, &load)?;
        let base = pose_from_spec(&self.base).map_err(|m| source.invalid("robot.base", m))?;
        let start = joint_vector(
            &model,
            &self.start_joints,
            &self.start_joints_deg,
            "robot.start_joints",
            source,
        )?;
        let disabled_pairs = match &self.srdf {
            Some(srdf) => {
                DisabledPairs::from_srdf_file(&source.resolve(srdf, "robot.srdf")?, &model)?
            }
            None => DisabledPairs::none(),
        };
        let tool = match &self.tool {
            Some(tool) => {
                let at = format!("robot.tool '{}'", tool.name);
                let link_index = model.link_index(&tool.link).ok_or_else(|| {
                    source.invalid(
                        format!("{at}.link"),
                        format!(
                            "the robot has no link '{}'; its links are: {}",
                            tool.link,
                            model
                                .links()
                                .iter()
                                .map(|l| l.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })?;
                let pose = pose_from_spec(&tool.pose)
                    .map_err(|m| source.invalid(format!("{at}.pose"), m))?;
                Some(Tool {
                    name: tool.name.clone(),
                    link: tool.link.clone(),
                    link_index,
                    shape: build_shape(&tool.shape, pose, true, source, &at)?,
                })
            }
            None => None,
        };
        Ok(Robot {
            model,
            base,
            tool,
            start,
            disabled_pairs,
        })
    }
}

/// A joint vector given in radians (`rad`) or degrees (`deg`), checked against the model:
/// its length and its limits. Neither given: the model's home position (zero clamped into the
/// limits). `at` names the field in messages.
pub fn joint_vector(
    model: &RobotModel,
    rad: &Option<Vec<f64>>,
    deg: &Option<Vec<f64>>,
    at: &str,
    source: &Source,
) -> Result<Vec<f64>> {
    let q = match (rad, deg) {
        (Some(q), _) => q.clone(),
        (None, Some(d)) => d.iter().map(|x| x.to_radians()).collect(),
        (None, None) => model.home_positions(),
    };
    if q.len() != model.dof() {
        let names: Vec<&str> = model
            .independent_joints()
            .map(|j| j.name.as_str())
            .collect();
        return Err(source.invalid(
            at,
            format!(
                "{} values given, the robot '{}' has {} joints: {}",
                q.len(),
                model.name(),
                model.dof(),
                names.join(", ")
            ),
        ));
    }
    model
        .check_positions(&q)
        .map_err(|e| source.invalid(at, e.to_string()))?;
    Ok(q)
}
