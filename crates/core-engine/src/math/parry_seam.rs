//! The seam between nalgebra (`f64`, the core's surface) and parry3d's glam types (`f32`).
//!
//! Nothing outside this module converts poses or vectors between the two worlds, so a change of
//! parry's math backend touches one file.

use nalgebra::{Point3, Vector3};
use parry3d::math::{Pose as ParryPose, Rot3, Vec3};

use super::Pose;

/// A core pose as a parry pose (narrowed to `f32`).
pub fn to_parry_pose(pose: &Pose) -> ParryPose {
    let t = pose.translation.vector;
    let q = pose.rotation.quaternion();
    ParryPose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// A parry pose as a core pose (widened to `f64`).
pub fn from_parry_pose(pose: &ParryPose) -> Pose {
    let t = pose.translation;
    let q = pose.rotation;
    Pose::from_parts(
        nalgebra::Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q.w as f64, q.x as f64, q.y as f64, q.z as f64,
        )),
    )
}

/// A core vector as a parry vector.
pub fn to_parry_vec(v: &Vector3<f64>) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}

/// A flat `[f32; 3]` point as a parry vector.
pub fn array_to_parry(p: [f32; 3]) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

/// A parry vector as a core point (widened to `f64`).
pub fn from_parry_point(v: Vec3) -> Point3<f64> {
    Point3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// A parry vector as a core vector (widened to `f64`).
pub fn from_parry_vec(v: Vec3) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_from_xyz_rpy;

    #[test]
    fn poses_transform_points_alike_on_both_sides() {
        let pose = pose_from_xyz_rpy([0.4, -1.2, 2.0], [0.3, -1.1, 2.5]);
        let parry = to_parry_pose(&pose);
        let p = Point3::new(0.25, 0.5, -0.75);
        let expected = pose * p;
        let got = from_parry_point(parry.transform_point(to_parry_vec(&p.coords)));
        assert!((got - expected).norm() < 1e-6, "{got} vs {expected}");
        let back = from_parry_pose(&parry);
        assert!(((back * p) - expected).norm() < 1e-6);
    }
}
