//! A small planning problem set for the project's arm (`assets/robots/reflex_arm6.urdf`):
//! start and goal configurations on either side of a box pillar (a scene shape) with a
//! camera-like point cloud obstacle (the surface of a floating box) above and beside it. Used
//! by the tests and the benchmark (`cargo bench -p reflex-core --bench planning`).

use parry3d::shape::{Cuboid, SharedShape};

use crate::collision::SceneShape;
use crate::math::pose_from_xyz_rpy;

use super::rng::Rng;

/// One query.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Name for reports.
    pub name: String,
    /// Start joint vector.
    pub start: Vec<f64>,
    /// Goal joint vector.
    pub goal: Vec<f64>,
}

/// Obstacles and queries.
#[derive(Debug, Clone)]
pub struct ProblemSet {
    /// Static shapes (floor, pillar).
    pub scene: Vec<SceneShape>,
    /// Obstacle points (world frame).
    pub cloud: Vec<[f32; 3]>,
    /// Inflation of the points (clearance), metres.
    pub inflation: f32,
    /// The queries.
    pub problems: Vec<Problem>,
}

fn cuboid(name: &str, center: [f64; 3], half: [f32; 3]) -> SceneShape {
    SceneShape {
        name: name.into(),
        pose: pose_from_xyz_rpy(center, [0.0; 3]),
        shape: SharedShape::new(Cuboid::new(parry3d::math::Vec3::new(
            half[0], half[1], half[2],
        ))),
    }
}

/// `n` points on the surface of an axis-aligned box, as a depth camera would see an object
/// from all sides (deterministic for `seed`).
pub fn box_surface_cloud(center: [f32; 3], half: [f32; 3], n: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let face = rng.below(6);
            let axis = face / 2;
            let mut p = [0.0f32; 3];
            for k in 0..3 {
                p[k] = center[k] + half[k] * rng.uniform(-1.0, 1.0) as f32;
            }
            p[axis] = center[axis]
                + if face.is_multiple_of(2) {
                    -half[axis]
                } else {
                    half[axis]
                };
            p
        })
        .collect()
}

/// The reflex_arm6 set: a floor, a pillar in front of the robot, a 20,000-point box in the
/// way above it, and `count` start/goal pairs swinging the arm from its right to its left
/// (joint 1 from about -1.3 to +1.3 rad) with varied shoulder, elbow and wrist angles.
pub fn reflex_arm6_set(count: usize) -> ProblemSet {
    let scene = vec![
        cuboid("floor", [0.0, 0.0, -0.06], [2.0, 2.0, 0.05]),
        cuboid("pillar", [0.55, 0.0, 0.25], [0.08, 0.08, 0.25]),
    ];
    let cloud = box_surface_cloud([0.5, 0.0, 0.75], [0.1, 0.15, 0.1], 20_000, 42);
    let mut rng = Rng::new(2024);
    let problems = (0..count)
        .map(|i| {
            let mut q = |side: f64| {
                vec![
                    side * rng.uniform(1.0, 1.5),
                    rng.uniform(0.3, 0.8),
                    rng.uniform(0.2, 0.8),
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(0.2, 1.0),
                    rng.uniform(-1.0, 1.0),
                ]
            };
            let start = q(-1.0);
            let goal = q(1.0);
            Problem {
                name: format!("swing-{i}"),
                start,
                goal,
            }
        })
        .collect();
    ProblemSet {
        scene,
        cloud,
        inflation: 0.03,
        problems,
    }
}
