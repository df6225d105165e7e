//! `reflex inspect`: a robot model as tables or one JSON object.

use std::io::Write;

use reflex_core::math::rotation_row_major;
use reflex_core::robot::{JointKind, LoadOptions, PackageRoots, RobotModel, ShapeKind};
use serde_json::{Value, json};

use crate::cli::InspectArgs;
use crate::commands::parse_joint_values;
use crate::error::CliError;

pub fn run(args: &InspectArgs) -> Result<(), CliError> {
    let options = LoadOptions {
        package_roots: PackageRoots::with_environment(args.package_paths.iter().cloned()),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(&args.urdf, &options)?;
    let named = parse_joint_values(&args.joints)?;
    let q = model.positions_from_named(&named)?;
    for joint in model.independent_joints().zip(&q) {
        if !joint.0.limits.contains(*joint.1) {
            tracing::warn!(joint = %joint.0.name, value = joint.1, "value outside the joint limits");
        }
    }
    let mut poses = model.pose_buffer();
    model.forward_kinematics(&q, &mut poses)?;

    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &to_json(&model, &poses))
            .map_err(std::io::Error::from)?;
        writeln!(out)?;
    } else {
        print_tables(&mut out, &model, &q, &poses)?;
    }
    Ok(())
}

/// JSON numbers cannot be infinite: an absent limit is `null`.
fn finite(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn to_json(model: &RobotModel, poses: &[reflex_core::Pose]) -> Value {
    let joints: Vec<Value> = model
        .joints()
        .iter()
        .map(|j| {
            json!({
                "name": j.name,
                "type": j.kind.as_str(),
                "lower": finite(j.limits.lower),
                "upper": finite(j.limits.upper),
                "velocity": finite(j.limits.velocity),
                "mimic": j.mimic.map(|m| json!({
                    "joint": model.joints()[m.leader].name,
                    "multiplier": m.multiplier,
                    "offset": m.offset,
                })),
            })
        })
        .collect();
    let links: Vec<Value> = model
        .links()
        .iter()
        .zip(poses)
        .map(|(link, pose)| {
            let t = pose.translation.vector;
            json!({
                "name": link.name,
                "translation": [t.x, t.y, t.z],
                "rotation": rotation_row_major(pose),
                "shapes": link.shapes.len(),
                "obb": link.obb.map(|obb| {
                    let world = obb.transformed(pose);
                    let c = world.pose.translation.vector;
                    json!({
                        "center": [c.x, c.y, c.z],
                        "half_extents": [obb.half_extents.x, obb.half_extents.y, obb.half_extents.z],
                        "rotation": rotation_row_major(&world.pose),
                    })
                }),
            })
        })
        .collect();
    json!({ "robot": model.name(), "joints": joints, "links": links })
}

fn describe(kind: &ShapeKind) -> String {
    match kind {
        ShapeKind::Box { half_extents: h } => {
            format!("box {:.3} x {:.3} x {:.3}", 2.0 * h.x, 2.0 * h.y, 2.0 * h.z)
        }
        ShapeKind::Sphere { radius } => format!("sphere r {radius:.3}"),
        ShapeKind::Cylinder {
            radius,
            half_length,
        } => {
            format!("cylinder r {radius:.3} l {:.3}", 2.0 * half_length)
        }
        ShapeKind::Capsule {
            radius,
            half_length,
        } => {
            format!("capsule r {radius:.3} l {:.3}", 2.0 * half_length)
        }
        ShapeKind::ConvexMesh {
            source,
            hull_vertices,
        } => {
            format!("convex hull ({hull_vertices} vertices) of {source}")
        }
        ShapeKind::TriMesh { source, triangles } => {
            format!("mesh ({triangles} triangles) {source}")
        }
    }
}

fn print_tables(
    out: &mut impl Write,
    model: &RobotModel,
    q: &[f64],
    poses: &[reflex_core::Pose],
) -> std::io::Result<()> {
    writeln!(
        out,
        "robot {}: {} links, {} joints, {} degrees of freedom",
        model.name(),
        model.links().len(),
        model.joints().len(),
        model.dof()
    )?;
    writeln!(out, "\njoints")?;
    writeln!(
        out,
        "  {:<24} {:<10} {:>10} {:>10} {:>10}  value",
        "name", "type", "lower", "upper", "velocity"
    )?;
    let values = model
        .all_joint_values(q)
        .expect("q was built for this model");
    for (joint, value) in model.joints().iter().zip(values) {
        let limit = |v: f64| {
            if v.is_finite() {
                format!("{v:.4}")
            } else {
                "-".into()
            }
        };
        let mimic = joint
            .mimic
            .map(|m| format!("  (mimics {})", model.joints()[m.leader].name))
            .unwrap_or_default();
        let value = if joint.kind == JointKind::Fixed {
            "-".to_string()
        } else {
            format!("{value:.4}")
        };
        writeln!(
            out,
            "  {:<24} {:<10} {:>10} {:>10} {:>10}  {value}{mimic}",
            joint.name,
            joint.kind.as_str(),
            limit(joint.limits.lower),
            limit(joint.limits.upper),
            limit(joint.limits.velocity),
        )?;
    }
    writeln!(out, "\nlinks (world pose at these joint values)")?;
    for (link, pose) in model.links().iter().zip(poses) {
        let t = pose.translation.vector;
        let (r, p, y) = pose.rotation.euler_angles();
        writeln!(
            out,
            "  {:<24} xyz [{:>8.4} {:>8.4} {:>8.4}]  rpy [{:>7.4} {:>7.4} {:>7.4}]",
            link.name, t.x, t.y, t.z, r, p, y
        )?;
        for shape in &link.shapes {
            writeln!(out, "      {}", describe(&shape.kind))?;
        }
        if let Some(obb) = link.obb {
            let h = obb.half_extents;
            writeln!(
                out,
                "      obb {:.3} x {:.3} x {:.3}",
                2.0 * h.x,
                2.0 * h.y,
                2.0 * h.z
            )?;
        }
    }
    Ok(())
}
