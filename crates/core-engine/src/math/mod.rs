//! Poses and rotations shared by every module, and the one seam to parry's glam types.
//!
//! The core speaks nalgebra in `f64` at its surface ([`Pose`]); parry3d 0.31 speaks glam in
//! `f32`. [`parry_seam`] is the only place that converts between the two.

pub mod parry_seam;

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A rigid transform (rotation then translation), metres and radians.
pub type Pose = Isometry3<f64>;

/// Rotation from URDF roll-pitch-yaw: fixed axes X then Y then Z, `R = Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// A pose from a translation and URDF roll-pitch-yaw angles.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        rotation_from_rpy(rpy[0], rpy[1], rpy[2]),
    )
}

/// The rotation of a pose as a row-major 3x3 matrix (the layout of reports and the C ABI).
pub fn rotation_row_major(pose: &Pose) -> [f64; 9] {
    let m = pose.rotation.to_rotation_matrix();
    let m = m.matrix();
    [
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
    ]
}

/// A pose from a row-major 4x4 homogeneous matrix; `None` where the upper 3x3 is not a rotation
/// (orthonormal with determinant +1 within `1e-6`) or the last row is not `0 0 0 1`.
pub fn pose_from_row_major_4x4(m: &[f64; 16]) -> Option<Pose> {
    if m.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let last_row_ok = m[12].abs() < 1e-9 && m[13].abs() < 1e-9 && m[14].abs() < 1e-9;
    if !last_row_ok || (m[15] - 1.0).abs() > 1e-9 {
        return None;
    }
    let r = nalgebra::Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let should_be_identity = r.transpose() * r;
    if (should_be_identity - nalgebra::Matrix3::identity())
        .abs()
        .max()
        > 1e-6
    {
        return None;
    }
    if (r.determinant() - 1.0).abs() > 1e-6 {
        return None;
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Some(Isometry3::from_parts(
        Translation3::new(m[3], m[7], m[11]),
        rotation,
    ))
}

/// A camera-style look-at pose: the returned pose maps the frame whose `forward` axis points from
/// `eye` to `target` and whose `down` axis is opposite `up`. `None` where `eye == target` or `up`
/// is parallel to the viewing direction.
///
/// The axes of the returned frame are (X down, Y left, Z forward): the camera frame of the
/// report (see [`crate::sensing`]).
pub fn look_at(eye: Vector3<f64>, target: Vector3<f64>, up: Vector3<f64>) -> Option<Pose> {
    let forward = target - eye;
    if forward.norm() < 1e-12 || up.norm() < 1e-12 {
        return None;
    }
    let z = forward.normalize();
    let left = up.cross(&z);
    if left.norm() < 1e-9 {
        return None;
    }
    let y = left.normalize();
    let x = y.cross(&z); // down = left x forward
    let r = nalgebra::Matrix3::from_columns(&[x, y, z]);
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Some(Isometry3::from_parts(Translation3::from(eye), rotation))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_matches_the_urdf_convention() {
        // URDF: R = Rz(y) * Ry(p) * Rx(r).
        let (r, p, y) = (0.3, -0.7, 1.9);
        let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), p)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        let got = rotation_from_rpy(r, p, y).to_rotation_matrix();
        assert!((got.matrix() - expected.matrix()).abs().max() < 1e-12);
    }

    #[test]
    fn row_major_4x4_round_trips_and_rejects_non_rotations() {
        let pose = pose_from_xyz_rpy([1.0, -2.0, 0.5], [0.1, 0.2, 0.3]);
        let r = rotation_row_major(&pose);
        let m = [
            r[0], r[1], r[2], 1.0, r[3], r[4], r[5], -2.0, r[6], r[7], r[8], 0.5, 0.0, 0.0, 0.0,
            1.0,
        ];
        let back = pose_from_row_major_4x4(&m).expect("a rotation");
        assert!((back.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-12);

        let mut scaled = m;
        scaled[0] *= 2.0;
        assert!(pose_from_row_major_4x4(&scaled).is_none());
        let mut mirrored = m;
        for v in &mut mirrored[0..3] {
            *v = -*v;
        }
        assert!(pose_from_row_major_4x4(&mirrored).is_none());
        let mut bad_last_row = m;
        bad_last_row[12] = 0.1;
        assert!(pose_from_row_major_4x4(&bad_last_row).is_none());
    }

    #[test]
    fn look_at_points_z_at_the_target_and_x_down() {
        let eye = Vector3::new(2.0, 0.0, 1.5);
        let pose = look_at(eye, Vector3::new(0.0, 0.0, 0.5), Vector3::z()).unwrap();
        let z = pose.rotation * Vector3::z();
        let x = pose.rotation * Vector3::x();
        let expected = (Vector3::new(0.0, 0.0, 0.5) - eye).normalize();
        assert!((z - expected).norm() < 1e-12);
        assert!(
            x.z < 0.0,
            "X points down the image, so it has a downward component"
        );
        assert!(look_at(eye, eye, Vector3::z()).is_none());
        assert!(look_at(eye, eye - Vector3::z(), Vector3::z()).is_none());
    }
}
