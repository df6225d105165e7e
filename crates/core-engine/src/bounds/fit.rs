//! Boxes that contain a shape, fitted once at load time: the oriented box every cheap bound
//! starts from.

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};

use crate::robot::CollisionShape;

/// A box around `shape` with the given axes (link frame): centre and half extents.
fn fit_box(shape: &CollisionShape, axes: &Rotation3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let mut center = Vector3::zeros();
    let mut half = Vector3::zeros();
    for k in 0..3 {
        let axis = axes.matrix().column(k).into_owned();
        let hi = shape.support(&axis);
        let lo = -shape.support(&-axis);
        center += axis * (0.5 * (hi + lo));
        half[k] = 0.5 * (hi - lo).max(0.0);
    }
    (center, half)
}

/// Principal axes of a mesh's vertices in the link frame (`None` for primitives).
fn principal_axes(shape: &CollisionShape) -> Option<Rotation3<f64>> {
    if shape.vertices.len() < 4 {
        return None;
    }
    let pts: Vec<Vector3<f64>> = shape
        .vertices
        .iter()
        .map(|v| (shape.pose * nalgebra::Point3::new(v[0] as f64, v[1] as f64, v[2] as f64)).coords)
        .collect();
    let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &pts {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let mut m = eig.eigenvectors;
    if m.determinant() < 0.0 {
        let c = -m.column(2);
        m.set_column(2, &c);
    }
    let r = Rotation3::from_matrix_unchecked(m);
    // Re-orthonormalise against rounding.
    Some(UnitQuaternion::from_rotation_matrix(&r).to_rotation_matrix())
}

/// A box that contains `shape` (link frame): axes, centre, half extents. Candidate
/// orientations: the shape's own frame (exact for boxes and cylinders), the link's OBB, the
/// mesh's principal axes; the smallest box wins, and the shape's own frame wins ties
/// within `1e-5` relative (a cylinder's box is the same turned about its axis, but for the
/// `f32` rounding of the support points, and its own frame keeps its axis on a box axis,
/// which the self-collision bounds place cheaply).
pub fn bounding_box(
    shape: &CollisionShape,
    link_axes: Option<UnitQuaternion<f64>>,
) -> (Rotation3<f64>, Vector3<f64>, Vector3<f64>) {
    let mut candidates = vec![shape.pose.rotation.to_rotation_matrix()];
    if let Some(q) = link_axes {
        candidates.push(q.to_rotation_matrix());
    }
    if let Some(r) = principal_axes(shape) {
        candidates.push(r);
    }
    let volume = |h: &Vector3<f64>| h.x * h.y * h.z;
    candidates
        .into_iter()
        .map(|axes| {
            let (c, h) = fit_box(shape, &axes);
            (axes, c, h)
        })
        .reduce(|best, next| {
            if volume(&next.2) < volume(&best.2) * (1.0 - 1e-5) {
                next
            } else {
                best
            }
        })
        .expect("at least one candidate")
}
