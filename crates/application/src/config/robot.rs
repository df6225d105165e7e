//! The robot: its URDF, where `package://` meshes are found, where it stands, the tool it
//! carries and the joints it starts at. One description for scenario files and the
//! controller's configuration.

use std::path::PathBuf;

use reflex_core::Pose;
use reflex_core::collision::{DisabledPairs, NamedState, PairReport, PairSampling};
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
    /// worth of degrees, so use `start_joints` for them). Absent (and no `start_joints`): the
    /// SRDF's named state (`home`, `ready`, `default` or its first `group_state`), else zero
    /// clamped into each joint's limits.
    #[serde(default)]
    pub start_joints_deg: Option<Vec<f64>>,
    /// Joint vector at time 0 in radians or metres (instead of `start_joints_deg`).
    #[serde(default)]
    pub start_joints: Option<Vec<f64>>,
    /// The robot's SRDF: its `disable_collisions` pairs are never checked for
    /// self-collision. Absent: the pairs are computed once at load, from the model with its
    /// tool, as MoveIt's setup assistant does (adjacent links, pairs touching at the home
    /// position, pairs touching always or never over 10,000 seeded random configurations).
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
    /// Link pairs never checked for self-collision (from the SRDF, else computed).
    pub disabled_pairs: DisabledPairs,
    /// Where `disabled_pairs` came from.
    pub pair_source: PairSource,
}

/// Where a robot's disabled self-collision pairs came from.
#[derive(Debug, Clone, PartialEq)]
pub enum PairSource {
    /// The SRDF file at this path.
    Srdf(PathBuf),
    /// Computed from the model and its tool (no SRDF given), each pair with its reason.
    Computed(PairReport),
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

    /// Loads the URDF (and its meshes), the tool, the start joints and the disabled pairs
    /// (the SRDF's, else computed: see [`RobotSpec::srdf`]).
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
        let mut start = joint_vector(
            &model,
            &self.start_joints,
            &self.start_joints_deg,
            "robot.start_joints",
            source,
        )?;
        // No start given: the SRDF's named state (home, ready, default or its first), which
        // its authors chose free of collisions, rather than zero clamped into the limits (the
        // Panda's is in self-collision).
        if let (None, None, Some(srdf)) = (&self.start_joints, &self.start_joints_deg, &self.srdf) {
            let path = source.resolve(srdf, "robot.srdf")?;
            let states = NamedState::from_srdf_file(&path, &model)?;
            if let Some(state) = NamedState::start_state(&states) {
                start = model.positions_from_named(&state.joints).map_err(|e| {
                    source.invalid(
                        "robot.srdf",
                        format!("group_state '{}' of {}: {e}", state.name, path.display()),
                    )
                })?;
            }
        }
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
        let (disabled_pairs, pair_source) = match &self.srdf {
            Some(srdf) => {
                let path = source.resolve(srdf, "robot.srdf")?;
                let pairs = DisabledPairs::from_srdf_file(&path, &model)?;
                (pairs, PairSource::Srdf(path))
            }
            None => {
                // The tool moves with its link, so it takes part in the sampling.
                let with_tool;
                let sampled = match &tool {
                    Some(t) => {
                        with_tool = model.with_attached_shape(t.link_index, t.shape.clone())?;
                        &with_tool
                    }
                    None => &model,
                };
                let (pairs, report) = DisabledPairs::compute(sampled, &PairSampling::default())?;
                (pairs, PairSource::Computed(report))
            }
        };
        Ok(Robot {
            model,
            base,
            tool,
            start,
            disabled_pairs,
            pair_source,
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

#[cfg(test)]
mod tests {
    use std::path::Path;

    use reflex_core::collision::PairReason;

    use super::*;
    use crate::config::parse_ron;

    fn load(srdf: &str) -> Result<Robot> {
        let text = format!(
            r#"(urdf: "assets/robots/reflex_arm6.urdf", {srdf}
                tool: (name: "gripper", link: "tool0", shape: Cylinder(radius: 0.03, length: 0.12),
                       pose: XyzRpy(xyz: (0.06, 0.0, 0.0), rpy_deg: (0.0, 90.0, 0.0))))"#
        );
        let spec: RobotSpec = parse_ron(&text, "<test>").unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        spec.load(&Source::text("<test>", Some(&root)))
    }

    #[test]
    fn without_start_joints_the_srdf_named_state_is_the_start() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let panda = |extra: &str| -> Result<Robot> {
            let text = format!(
                r#"(urdf: "assets/robots/example-robot-data/robots/panda_description/urdf/panda.urdf",
                    package_roots: ["assets/robots"], {extra})"#
            );
            let spec: RobotSpec = parse_ron(&text, "<test>").unwrap();
            spec.load(&Source::text("<test>", Some(&root)))
        };
        let srdf =
            r#"srdf: "assets/robots/example-robot-data/robots/panda_description/srdf/panda.srdf","#;
        let robot = panda(srdf).unwrap();
        let j4 = robot
            .model
            .independent_joints()
            .position(|j| j.name == "panda_joint4")
            .unwrap();
        let finger = robot
            .model
            .independent_joints()
            .position(|j| j.name == "panda_finger_joint1")
            .unwrap();
        // The SRDF's "default" state, not zero clamped into the limits.
        assert_eq!(robot.start[j4], -2.35619);
        assert_eq!(robot.start[finger], 0.001);
        // Its start is free of self-collision.
        let collider =
            reflex_core::collision::RobotCollider::new(&robot.model, &robot.disabled_pairs);
        let mut poses = robot.model.pose_buffer();
        robot
            .model
            .forward_kinematics(&robot.start, &mut poses)
            .unwrap();
        assert_eq!(collider.self_collision(&robot.model, &poses), None);
        // Given start joints win over the SRDF's state; without an SRDF: home.
        let given = panda(&format!(
            "{srdf} start_joints: [0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.02],"
        ))
        .unwrap();
        assert_eq!(given.start[j4], -1.0);
        assert_eq!(
            panda("").unwrap().start,
            panda("").unwrap().model.home_positions()
        );
    }

    #[test]
    fn pairs_are_computed_with_the_tool_without_an_srdf_and_read_with_one() {
        let robot = load("").unwrap();
        let PairSource::Computed(report) = &robot.pair_source else {
            panic!("no SRDF: computed, got {:?}", robot.pair_source);
        };
        assert_eq!(robot.disabled_pairs.len(), report.disabled.len());
        let m = &robot.model;
        let reason = |a: &str, b: &str| {
            let (a, b) = (m.link_index(a).unwrap(), m.link_index(b).unwrap());
            report
                .disabled
                .iter()
                .find(|p| (p.link_a, p.link_b) == (a.min(b), a.max(b)))
                .map(|p| p.reason)
        };
        // tool0 has no geometry of its own: its pairs exist because the tool is on it.
        assert_eq!(reason("link_6", "tool0"), Some(PairReason::Adjacent));
        assert_eq!(reason("link_5", "tool0"), Some(PairReason::Never));
        assert_eq!(reason("base_link", "link_1"), Some(PairReason::Adjacent));

        let dir = std::env::temp_dir().join(format!("reflex-app-srdf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("arm.srdf");
        std::fs::write(
            &good,
            r#"<robot name="reflex_arm6"><disable_collisions link1="link_1" link2="link_3"/></robot>"#,
        )
        .unwrap();
        let robot = load(&format!("srdf: {:?},", good.display().to_string())).unwrap();
        assert_eq!(robot.pair_source, PairSource::Srdf(good.clone()));
        assert_eq!(robot.disabled_pairs.len(), 1);

        let other = dir.join("other.srdf");
        std::fs::write(
            &other,
            "<robot name=\"ur5\">\n<disable_collisions link1=\"link_1\" link2=\"wrist_1_link\"/></robot>",
        )
        .unwrap();
        let e = load(&format!("srdf: {:?},", other.display().to_string()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("other.srdf") && e.contains("line 2") && e.contains("'wrist_1_link'"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
