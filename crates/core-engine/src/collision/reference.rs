//! Brute-force detection: every point against every shape of every link. O(N x shapes); the
//! oracle that [`super::PointDetector`] is tested and benchmarked against.

use crate::math::Pose;
use crate::math::parry_seam::array_to_parry;
use crate::robot::RobotModel;

/// Smallest distance from any point to each link (0 inside; `INFINITY` for links without
/// shapes or with no points).
pub fn link_distances(model: &RobotModel, poses: &[Pose], points: &[[f32; 3]]) -> Vec<f64> {
    model
        .links()
        .iter()
        .zip(poses)
        .map(|(link, pose)| {
            let mut best = f64::INFINITY;
            for shape in &link.shapes {
                let parry_pose = shape.parry_pose(pose);
                for p in points {
                    let d = shape
                        .shape
                        .distance_to_point(&parry_pose, array_to_parry(*p), true);
                    best = best.min(d as f64);
                }
            }
            best
        })
        .collect()
}
