//! Building a [`RobotModel`] from URDF text.
//!
//! urdf-rs parses the XML; everything else is done here: mesh URIs resolve through
//! [`PackageRoots`] (urdf-rs would call ROS tools), the tree is checked and put in order, mimic
//! chains are resolved, and collision geometry becomes parry shapes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Unit, Vector3};

use crate::error::{CoreError, Result};
use crate::math::pose_from_xyz_rpy;

use super::geometry::{CollisionShape, MeshMode, Obb};
use super::joint::{Joint, JointKind, JointLimits, Mimic};
use super::mesh::load_mesh;
use super::model::{Link, RobotModel, ValueSource};
use super::packages::{PackageRoots, Resolution};

/// How to load a model.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Folders searched for `package://` URIs, in order.
    pub package_roots: PackageRoots,
    /// How collision meshes become shapes.
    pub mesh_mode: MeshMode,
}

impl RobotModel {
    /// Loads a URDF file. Relative mesh paths resolve against the file's folder.
    pub fn from_urdf_file(path: &Path, options: &LoadOptions) -> Result<RobotModel> {
        let text = std::fs::read_to_string(path).map_err(|source| CoreError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let base_dir = path.parent().map(Path::to_path_buf);
        build(
            &text,
            &path.display().to_string(),
            base_dir.as_deref(),
            options,
        )
    }

    /// Loads URDF text. `base_dir` is where relative mesh paths resolve (`None`: the current
    /// directory).
    pub fn from_urdf_str(
        text: &str,
        base_dir: Option<&Path>,
        options: &LoadOptions,
    ) -> Result<RobotModel> {
        build(text, "<string>", base_dir, options)
    }
}

fn build(
    text: &str,
    origin: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<RobotModel> {
    let model_error = |message: String| CoreError::UrdfModel {
        origin: origin.to_string(),
        message,
    };
    // Check well-formedness first: roxmltree reports line and column, serde-xml does not.
    if let Err(e) = roxmltree::Document::parse(text) {
        return Err(CoreError::UrdfParse {
            origin: origin.to_string(),
            message: e.to_string(),
        });
    }
    let urdf = urdf_rs::read_from_string(text).map_err(|e| CoreError::UrdfParse {
        origin: origin.to_string(),
        message: e.to_string(),
    })?;
    if urdf.links.is_empty() {
        return Err(model_error("the robot has no <link>".into()));
    }

    // Names must be unique.
    let mut link_by_name: HashMap<&str, usize> = HashMap::new();
    for (i, link) in urdf.links.iter().enumerate() {
        if link_by_name.insert(link.name.as_str(), i).is_some() {
            return Err(model_error(format!(
                "link '{}' is defined twice",
                link.name
            )));
        }
    }
    let mut joint_by_name: HashMap<&str, usize> = HashMap::new();
    for (i, joint) in urdf.joints.iter().enumerate() {
        if joint_by_name.insert(joint.name.as_str(), i).is_some() {
            return Err(model_error(format!(
                "joint '{}' is defined twice",
                joint.name
            )));
        }
    }

    // Parent/child structure (URDF link indices), one parent per link, exactly one root.
    let mut parent_joint_of: Vec<Option<usize>> = vec![None; urdf.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); urdf.links.len()];
    for (j, joint) in urdf.joints.iter().enumerate() {
        let find = |name: &str, role: &str| {
            link_by_name.get(name).copied().ok_or_else(|| {
                model_error(format!(
                    "joint '{}' names {role} link '{name}', which does not exist",
                    joint.name
                ))
            })
        };
        let parent = find(&joint.parent.link, "parent")?;
        let child = find(&joint.child.link, "child")?;
        if let Some(other) = parent_joint_of[child] {
            return Err(model_error(format!(
                "link '{}' is the child of both '{}' and '{}'",
                joint.child.link, urdf.joints[other].name, joint.name
            )));
        }
        parent_joint_of[child] = Some(j);
        children[parent].push(j);
    }
    let roots: Vec<usize> = (0..urdf.links.len())
        .filter(|&l| parent_joint_of[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [root] => *root,
        [] => {
            return Err(model_error(
                "every link has a parent: the joints form a cycle".into(),
            ));
        }
        many => {
            return Err(model_error(format!(
                "the model has {} root links ({}); a robot is one tree",
                many.len(),
                many.iter()
                    .map(|&l| urdf.links[l].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    };

    // Tree order: breadth first from the root; URDF link index -> model link index.
    let mut order = vec![root];
    let mut k = 0;
    while k < order.len() {
        for &j in &children[order[k]] {
            order.push(link_by_name[urdf.joints[j].child.link.as_str()]);
        }
        k += 1;
    }
    if order.len() != urdf.links.len() {
        return Err(model_error(
            "some links are not connected to the root".into(),
        ));
    }
    let mut model_index = vec![0usize; urdf.links.len()];
    for (new, &old) in order.iter().enumerate() {
        model_index[old] = new;
    }

    // Joints.
    let mut joints = Vec::with_capacity(urdf.joints.len());
    for joint in &urdf.joints {
        joints.push(convert_joint(joint, &link_by_name, &model_index).map_err(model_error)?);
    }
    resolve_mimics(&urdf.joints, &joint_by_name, &mut joints).map_err(model_error)?;

    let independent: Vec<usize> = joints
        .iter()
        .enumerate()
        .filter(|(_, j)| j.is_independent())
        .map(|(i, _)| i)
        .collect();
    let slot_of = |joint: usize| independent.iter().position(|&j| j == joint);

    // Links with geometry, in tree order.
    let mut links = Vec::with_capacity(order.len());
    let mut sources = Vec::with_capacity(order.len());
    for &old in &order {
        let urdf_link = &urdf.links[old];
        let shapes = link_shapes(urdf_link, base_dir, options)?;
        warn_missing_visuals(urdf_link, base_dir, options);
        let obb = Obb::enclosing(&shapes);
        let parent_joint = parent_joint_of[old];
        sources.push(match parent_joint.map(|j| &joints[j]) {
            None => ValueSource::Fixed,
            Some(joint) if joint.kind == JointKind::Fixed => ValueSource::Fixed,
            Some(joint) => match joint.mimic {
                Some(m) => ValueSource::Mimic {
                    leader: slot_of(m.leader).expect("mimic leaders are independent"),
                    multiplier: m.multiplier,
                    offset: m.offset,
                },
                None => ValueSource::Independent(
                    slot_of(parent_joint.expect("checked above")).expect("independent joint"),
                ),
            },
        });
        links.push(Link {
            name: urdf_link.name.clone(),
            parent_joint,
            shapes,
            obb,
        });
    }

    Ok(RobotModel {
        name: urdf.name.clone(),
        links,
        joints,
        independent,
        sources,
    })
}

fn convert_joint(
    joint: &urdf_rs::Joint,
    link_by_name: &HashMap<&str, usize>,
    model_index: &[usize],
) -> std::result::Result<Joint, String> {
    let kind = match joint.joint_type {
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        ref other => {
            return Err(format!(
                "joint '{}' has type {other:?}, which Reflex does not model (supported: revolute, \
                 continuous, prismatic, fixed)",
                joint.name
            ));
        }
    };
    let origin = pose_from_xyz_rpy(joint.origin.xyz.0, joint.origin.rpy.0);
    if !origin.translation.vector.iter().all(|v| v.is_finite()) {
        return Err(format!("joint '{}' has a non-finite <origin>", joint.name));
    }
    let axis = Vector3::from(joint.axis.xyz.0);
    let axis = if kind.is_movable() {
        Unit::try_new(axis, 1e-12)
            .ok_or_else(|| format!("joint '{}' has a zero or non-finite <axis>", joint.name))?
    } else {
        Unit::new_unchecked(Vector3::x())
    };
    let limit = &joint.limit;
    let velocity = if limit.velocity.is_finite() && limit.velocity > 0.0 {
        limit.velocity
    } else {
        f64::INFINITY
    };
    let effort = if limit.effort.is_finite() && limit.effort > 0.0 {
        limit.effort
    } else {
        f64::INFINITY
    };
    let limits = match kind {
        JointKind::Revolute | JointKind::Prismatic => {
            if !(limit.lower.is_finite() && limit.upper.is_finite() && limit.lower <= limit.upper) {
                return Err(format!(
                    "joint '{}' has <limit lower={} upper={}>: both must be finite and lower must not exceed upper",
                    joint.name, limit.lower, limit.upper
                ));
            }
            JointLimits {
                lower: limit.lower,
                upper: limit.upper,
                velocity,
                effort,
            }
        }
        JointKind::Continuous => JointLimits {
            velocity,
            effort,
            ..JointLimits::UNBOUNDED
        },
        JointKind::Fixed => JointLimits::UNBOUNDED,
    };
    Ok(Joint {
        name: joint.name.clone(),
        kind,
        parent: model_index[link_by_name[joint.parent.link.as_str()]],
        child: model_index[link_by_name[joint.child.link.as_str()]],
        origin,
        axis,
        limits,
        mimic: None,
    })
}

/// Fills `Joint::mimic`, following chains (a mimic of a mimic) down to an independent leader.
fn resolve_mimics(
    urdf_joints: &[urdf_rs::Joint],
    joint_by_name: &HashMap<&str, usize>,
    joints: &mut [Joint],
) -> std::result::Result<(), String> {
    // Direct relations first.
    let mut direct: Vec<Option<(usize, f64, f64)>> = vec![None; joints.len()];
    for (j, joint) in urdf_joints.iter().enumerate() {
        let Some(m) = &joint.mimic else { continue };
        let leader = *joint_by_name.get(m.joint.as_str()).ok_or_else(|| {
            format!(
                "joint '{}' mimics '{}', which does not exist",
                joint.name, m.joint
            )
        })?;
        if !joints[j].kind.is_movable() || !joints[leader].kind.is_movable() {
            return Err(format!(
                "joint '{}' mimics '{}': both must be movable joints",
                joint.name, m.joint
            ));
        }
        let multiplier = m.multiplier.unwrap_or(1.0);
        let offset = m.offset.unwrap_or(0.0);
        if !multiplier.is_finite() || !offset.is_finite() {
            return Err(format!("joint '{}' has a non-finite <mimic>", joint.name));
        }
        direct[j] = Some((leader, multiplier, offset));
    }
    for j in 0..joints.len() {
        let Some((mut leader, mut multiplier, mut offset)) = direct[j] else {
            continue;
        };
        let mut steps = 0;
        while let Some((next, m2, o2)) = direct[leader] {
            // value_j = m * (m2 * next + o2) + o
            offset += multiplier * o2;
            multiplier *= m2;
            leader = next;
            steps += 1;
            if steps > joints.len() {
                return Err(format!(
                    "the mimic joints starting at '{}' form a cycle",
                    joints[j].name
                ));
            }
        }
        joints[j].mimic = Some(Mimic {
            leader,
            multiplier,
            offset,
        });
    }
    Ok(())
}

fn mesh_path(
    uri: &str,
    link: &str,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<PathBuf> {
    match options.package_roots.resolve(uri, base_dir) {
        Resolution::Found(path) => Ok(path),
        Resolution::NotFound(searched) => Err(CoreError::MeshNotFound {
            uri: uri.to_string(),
            link: link.to_string(),
            searched,
        }),
    }
}

fn link_shapes(
    link: &urdf_rs::Link,
    base_dir: Option<&Path>,
    options: &LoadOptions,
) -> Result<Vec<CollisionShape>> {
    let bad = |message: String| CoreError::UrdfModel {
        origin: format!("link '{}'", link.name),
        message,
    };
    let positive = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(bad(format!(
                "<collision> {what} must be a positive number, got {v}"
            )))
        }
    };
    let mut shapes = Vec::with_capacity(link.collision.len());
    for collision in &link.collision {
        let origin = pose_from_xyz_rpy(collision.origin.xyz.0, collision.origin.rpy.0);
        let shape = match &collision.geometry {
            urdf_rs::Geometry::Box { size } => {
                for (axis, v) in ["x", "y", "z"].iter().zip(size.0) {
                    positive(&format!("box size {axis}"), v)?;
                }
                CollisionShape::cuboid(origin, size.0)
            }
            urdf_rs::Geometry::Sphere { radius } => {
                CollisionShape::sphere(origin, positive("sphere radius", *radius)?)
            }
            urdf_rs::Geometry::Cylinder { radius, length } => CollisionShape::cylinder(
                origin,
                positive("cylinder radius", *radius)?,
                positive("cylinder length", *length)?,
            ),
            urdf_rs::Geometry::Capsule { radius, length } => CollisionShape::capsule(
                origin,
                positive("capsule radius", *radius)?,
                positive("capsule length", *length)?,
            ),
            urdf_rs::Geometry::Mesh { filename, scale } => {
                let path = mesh_path(filename, &link.name, base_dir, options)?;
                let scale = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
                if scale.iter().any(|s| !s.is_finite() || *s == 0.0) {
                    return Err(bad(format!(
                        "mesh '{filename}' has a zero or non-finite scale"
                    )));
                }
                let mesh = load_mesh(&path, scale, &link.name)?;
                let source = path.display().to_string();
                let degenerate = || CoreError::Mesh {
                    path: path.clone(),
                    link: link.name.clone(),
                    message: "the mesh spans no volume (all vertices on a plane or a line)".into(),
                };
                match options.mesh_mode {
                    MeshMode::ConvexHull => {
                        CollisionShape::convex_hull(origin, &mesh.vertices, source)
                            .ok_or_else(degenerate)?
                            .with_surface(&mesh.vertices, &mesh.triangles)
                    }
                    MeshMode::TriMesh => {
                        CollisionShape::trimesh(origin, mesh.vertices, mesh.triangles, source)
                            .ok_or_else(degenerate)?
                    }
                }
            }
        };
        shapes.push(shape);
    }
    Ok(shapes)
}

/// Visual meshes are not needed for collision: a missing one is reported, not fatal.
fn warn_missing_visuals(link: &urdf_rs::Link, base_dir: Option<&Path>, options: &LoadOptions) {
    for visual in &link.visual {
        if let urdf_rs::Geometry::Mesh { filename, .. } = &visual.geometry
            && let Resolution::NotFound(searched) =
                options.package_roots.resolve(filename, base_dir)
        {
            tracing::warn!(
                link = %link.name,
                uri = %filename,
                searched = ?searched,
                "visual mesh not found; skipped (collision geometry is unaffected)"
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn load(text: &str) -> Result<RobotModel> {
        RobotModel::from_urdf_str(text, None, &LoadOptions::default())
    }

    fn robot(body: &str) -> String {
        format!(r#"<?xml version="1.0"?><robot name="t">{body}</robot>"#)
    }

    const CHAIN: &str = r#"
        <link name="base"/>
        <link name="slider"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
        <link name="wheel"/>
        <link name="follower"/>
        <link name="follower2"/>
        <joint name="slide" type="prismatic">
          <parent link="base"/><child link="slider"/><axis xyz="0 0 2"/>
          <limit lower="-0.5" upper="0.5" velocity="1" effort="10"/>
        </joint>
        <joint name="spin" type="continuous">
          <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/>
          <parent link="slider"/><child link="wheel"/><axis xyz="0 0 1"/>
          <limit velocity="2" effort="1"/>
        </joint>
        <joint name="copy" type="prismatic">
          <parent link="base"/><child link="follower"/><axis xyz="1 0 0"/>
          <limit lower="-2" upper="2" velocity="1" effort="1"/>
          <mimic joint="slide" multiplier="2" offset="0.1"/>
        </joint>
        <joint name="copy_of_copy" type="prismatic">
          <parent link="base"/><child link="follower2"/><axis xyz="0 1 0"/>
          <limit lower="-5" upper="5" velocity="1" effort="1"/>
          <mimic joint="copy" multiplier="-1"/>
        </joint>"#;

    #[test]
    fn prismatic_continuous_and_mimic_chains() {
        let model = load(&robot(CHAIN)).unwrap();
        assert_eq!(model.dof(), 2, "slide and spin; the mimics follow");
        let copy2 = &model.joints()[model.joint_index("copy_of_copy").unwrap()];
        let m = copy2.mimic.unwrap();
        assert_eq!(model.joints()[m.leader].name, "slide");
        assert_eq!((m.multiplier, m.offset), (-2.0, -0.1));
        let spin = &model.joints()[model.joint_index("spin").unwrap()];
        assert!(spin.limits.lower.is_infinite() && spin.limits.velocity == 2.0);

        let q = model
            .positions_from_named(&[("slide".into(), 0.25), ("spin".into(), 10.0)])
            .unwrap();
        let mut poses = model.pose_buffer();
        model.forward_kinematics(&q, &mut poses).unwrap();
        let at = |name: &str| poses[model.link_index(name).unwrap()];
        // The axis is normalised: 0.25 along (0, 0, 2) is 0.25 m up.
        assert!((at("slider").translation.vector - Vector3::new(0.0, 0.0, 0.25)).norm() < 1e-12);
        assert!((at("follower").translation.vector - Vector3::new(0.6, 0.0, 0.0)).norm() < 1e-12);
        assert!((at("follower2").translation.vector - Vector3::new(0.0, -0.6, 0.0)).norm() < 1e-12);
        // The wheel turns about its own Z by pi/2 (origin) + 10 rad.
        let (_, _, yaw) = at("wheel").rotation.euler_angles();
        let expected = (std::f64::consts::FRAC_PI_2 + 10.0)
            .sin()
            .atan2((std::f64::consts::FRAC_PI_2 + 10.0).cos());
        assert!((yaw - expected).abs() < 1e-12);
        assert_eq!(
            model.all_joint_values(&q).unwrap(),
            vec![0.25, 10.0, 0.6, -0.6]
        );
    }

    #[test]
    fn named_values_are_checked() {
        let model = load(&robot(CHAIN)).unwrap();
        let err = model
            .positions_from_named(&[("nope".into(), 0.0)])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown joint 'nope'") && err.contains("slide, spin"),
            "{err}"
        );
        let err = model
            .positions_from_named(&[("slide".into(), 0.7)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("outside its limits [-0.5, 0.5]"), "{err}");
        let err = model
            .positions_from_named(&[("slide".into(), f64::NAN)])
            .unwrap_err()
            .to_string();
        assert!(err.contains("not a finite number"), "{err}");
        // A mimic joint may be named when it agrees with its leader.
        assert!(
            model
                .positions_from_named(&[("slide".into(), 0.2), ("copy".into(), 0.5)])
                .is_ok()
        );
        let err = model
            .positions_from_named(&[("slide".into(), 0.2), ("copy".into(), 0.4)])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("mimics 'slide'") && err.contains("set 'slide' instead"),
            "{err}"
        );
        assert!(model.check_positions(&[0.0]).is_err());
        assert!(model.check_positions(&[0.6, 0.0]).is_err());
        assert!(
            model.check_positions(&[0.4, 100.0]).is_ok(),
            "continuous joints have no limits"
        );
        let mut short = vec![reflex_pose(); 2];
        assert!(model.forward_kinematics(&[0.0, 0.0], &mut short).is_err());
    }

    #[test]
    fn joints_not_named_take_their_home_value() {
        // Limits that exclude zero on both sides, as the Panda's fourth joint has.
        let model = load(&robot(
            r#"<link name="a"/><link name="b"/><link name="c"/><link name="d"/>
               <joint name="up" type="revolute"><parent link="a"/><child link="b"/>
                 <limit lower="0.5" upper="1" velocity="1" effort="1"/></joint>
               <joint name="down" type="prismatic"><parent link="b"/><child link="c"/>
                 <limit lower="-2" upper="-1" velocity="1" effort="1"/></joint>
               <joint name="free" type="continuous"><parent link="c"/><child link="d"/></joint>"#,
        ))
        .unwrap();
        assert_eq!(model.home_positions(), vec![0.5, -1.0, 0.0]);
        let q = model.positions_from_named(&[]).unwrap();
        assert_eq!(q, model.home_positions());
        model.check_positions(&q).unwrap();
        let q = model
            .positions_from_named(&[("down".into(), -1.5)])
            .unwrap();
        assert_eq!(q, vec![0.5, -1.5, 0.0]);
        assert!(model.check_positions(&model.zero_positions()).is_err());
    }

    fn reflex_pose() -> crate::math::Pose {
        crate::math::Pose::identity()
    }

    #[test]
    fn structural_errors_name_the_culprit() {
        let cases: &[(&str, &str)] = &[
            (
                r#"<link name="a"/><link name="a"/>"#,
                "link 'a' is defined twice",
            ),
            (
                r#"<link name="a"/><joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint>"#,
                "child link 'b', which does not exist",
            ),
            (r#"<link name="a"/><link name="b"/>"#, "2 root links (a, b)"),
            (
                r#"<link name="a"/><link name="b"/>
                   <joint name="j" type="floating"><parent link="a"/><child link="b"/></joint>"#,
                "does not model",
            ),
            (
                r#"<link name="a"/><link name="b"/>
                   <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/>
                   <limit lower="0" upper="1" velocity="1" effort="1"/></joint>"#,
                "zero or non-finite <axis>",
            ),
            (
                r#"<link name="a"/><link name="b"/>
                   <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
                   <limit lower="1" upper="0" velocity="1" effort="1"/></joint>"#,
                "lower must not exceed upper",
            ),
            (
                r#"<link name="a"/><link name="b"/>
                   <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
                   <limit lower="0" upper="1" velocity="1" effort="1"/><mimic joint="ghost"/></joint>"#,
                "mimics 'ghost', which does not exist",
            ),
            (
                r#"<link name="a"><collision><geometry><sphere radius="-1"/></geometry></collision></link>"#,
                "sphere radius must be a positive number",
            ),
            (r#""#, "no <link>"),
        ];
        for (body, expected) in cases {
            let err = load(&robot(body)).unwrap_err().to_string();
            assert!(err.contains(expected), "expected '{expected}' in: {err}");
        }
        let err = load("<robot name='x'><link name='a'>")
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("invalid URDF <string>"), "{err}");
    }

    #[test]
    fn missing_mesh_lists_every_place_searched() {
        let text = robot(
            r#"<link name="a"><collision><geometry><mesh filename="package://pkg/m.stl"/></geometry></collision></link>"#,
        );
        let options = LoadOptions {
            package_roots: PackageRoots::new(["/no/such/root", "/another/root"]),
            ..Default::default()
        };
        let err = RobotModel::from_urdf_str(&text, None, &options)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("mesh 'package://pkg/m.stl' of link 'a' not found"),
            "{err}"
        );
        assert!(
            err.contains("/no/such/root/pkg/m.stl, /another/root/pkg/m.stl"),
            "{err}"
        );
    }
}
