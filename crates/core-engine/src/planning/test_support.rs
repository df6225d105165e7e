//! Models and scenes shared by the planning tests.

use std::path::PathBuf;

use crate::robot::{LoadOptions, PackageRoots, RobotModel};

pub(crate) fn arm() -> RobotModel {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/reflex_arm6.urdf");
    RobotModel::from_urdf_file(&path, &LoadOptions::default()).expect("the project's arm loads")
}

/// A robot vendored in `assets/robots` (the UR5 and the Panda, `relative` to
/// `example-robot-data/robots`), its meshes found there.
pub(crate) fn vendored_model(relative: &str) -> RobotModel {
    let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots");
    let options = LoadOptions {
        package_roots: PackageRoots::new([assets.clone()]),
        ..Default::default()
    };
    let path = assets.join("example-robot-data/robots").join(relative);
    RobotModel::from_urdf_file(&path, &options).expect("vendored model loads")
}

/// `../shared` beside the checkout (or `REFLEX_SHARED_DIR`); panics when missing, so an
/// ignored test that asked for it never passes silently.
pub(crate) fn shared_robots() -> PathBuf {
    let dir = std::env::var_os("REFLEX_SHARED_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let robots = dir.join("robots");
    assert!(
        robots.is_dir(),
        "this test needs the shared robot models in {} (set REFLEX_SHARED_DIR)",
        robots.display()
    );
    robots
}

pub(crate) fn shared_model(relative: &str) -> RobotModel {
    let robots = shared_robots();
    let options = LoadOptions {
        package_roots: PackageRoots::new([robots.clone()]),
        ..Default::default()
    };
    RobotModel::from_urdf_file(&robots.join(relative), &options).expect("shared model loads")
}

/// The exact distance (f64) between two primitive shapes placed by link poses `pa` and `pb`,
/// where at least one is round (a sphere or a capsule): a ternary search along the round
/// one's segment (the distance to a convex shape is convex along it) over the exact
/// point-to-shape distance of the other (box, sphere, capsule or cylinder, each written
/// from its definition), less the round one's radius. `None` for other pairs (meshes, or
/// two shapes with flat faces). An oracle independent of the checker's `f32` bounds.
pub(crate) fn round_shape_distance(
    a: &crate::robot::CollisionShape,
    pa: &crate::math::Pose,
    b: &crate::robot::CollisionShape,
    pb: &crate::math::Pose,
) -> Option<f64> {
    use crate::robot::ShapeKind;
    use nalgebra::{Point3, Vector3};
    // The segment and radius of a round shape, world frame.
    let round = |s: &crate::robot::CollisionShape, p: &crate::math::Pose| {
        let frame = p * s.pose;
        match s.kind {
            ShapeKind::Sphere { radius } => {
                let c = frame * Point3::origin();
                Some((c, c, radius))
            }
            ShapeKind::Capsule {
                radius,
                half_length,
            } => Some((
                frame * Point3::new(0.0, 0.0, -half_length),
                frame * Point3::new(0.0, 0.0, half_length),
                radius,
            )),
            _ => None,
        }
    };
    let (seg, other, other_pose) = match round(a, pa) {
        Some(seg) => (seg, b, pb),
        None => (round(b, pb)?, a, pa),
    };
    let frame = other_pose * other.pose;
    let to_other = |x: Point3<f64>| -> Option<f64> {
        let l = frame.inverse_transform_point(&x).coords;
        Some(match other.kind {
            ShapeKind::Box { half_extents } => {
                let e: Vector3<f64> = l.abs() - half_extents;
                e.map(|v| v.max(0.0)).norm()
            }
            ShapeKind::Sphere { radius } => (l.norm() - radius).max(0.0),
            ShapeKind::Capsule {
                radius,
                half_length,
            } => {
                let z = l.z.clamp(-half_length, half_length);
                ((l - Vector3::new(0.0, 0.0, z)).norm() - radius).max(0.0)
            }
            // parry's cylinder (the shape frame's Y axis, see `CollisionShape::cylinder`).
            ShapeKind::Cylinder {
                radius,
                half_length,
            } => {
                let radial = (l.x.hypot(l.z) - radius).max(0.0);
                let axial = (l.y.abs() - half_length).max(0.0);
                radial.hypot(axial)
            }
            _ => return None,
        })
    };
    let (p0, p1, r) = seg;
    // Every point has a distance once the kind is supported.
    to_other(p0)?;
    let d = convex_min_f64(|t| to_other(p0 + (p1 - p0) * t).unwrap_or(f64::NAN));
    Some(d - r)
}

/// The minimum over `[0, 1]` of a convex `f`, by 200 ternary steps (to the f64 rounding),
/// the ends included: the oracles' search along a segment.
pub(crate) fn convex_min_f64(f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..200 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if f(m1) < f(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0))
}
