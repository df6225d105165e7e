//! `reflex bench --planning --robot URDF`: the planner on any robot, without a scenario.
//!
//! The robot stands at the origin on a floor (its top 5 mm below the base). A 20,000-point
//! cloud covers the surface of a 0.3 m box in its workspace (half its reach out along X, at
//! half its reach high), inflated by 5 cm. Problems join pairs of seeded random valid
//! configurations; configuration checks per second are timed on random configurations.

use std::path::Path;
use std::time::Instant;

use reflex_core::collision::{DisabledPairs, PairSampling, SceneShape};
use reflex_core::planning::{Planner, PlannerConfig};
use reflex_core::robot::{CollisionShape, LoadOptions, PackageRoots, RobotModel};

use super::bench_planning::{BUDGET, Group, Results, print};
use crate::cli::BenchArgs;
use crate::error::CliError;

const PROBLEMS: usize = 60;
const CLOUD_POINTS: usize = 20_000;
const CHECK_SAMPLES: usize = 5_000;

/// xorshift64*: the same problems on every run.
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

pub fn run(args: &BenchArgs, urdf: &Path) -> Result<(), CliError> {
    let options = LoadOptions {
        package_roots: PackageRoots::with_environment(args.package_paths.iter().cloned()),
        ..Default::default()
    };
    let model = RobotModel::from_urdf_file(urdf, &options)?;
    let (disabled, _) = DisabledPairs::compute(&model, &PairSampling::default())?;
    // The reach: the farthest link origin from the base at home, at least 0.3 m.
    let mut poses = model.pose_buffer();
    model.forward_kinematics(&model.home_positions(), &mut poses)?;
    let reach = poses
        .iter()
        .map(|p| p.translation.vector.norm())
        .fold(0.3f64, f64::max);
    let floor = CollisionShape::cuboid(
        reflex_core::math::pose_from_xyz_rpy([0.0, 0.0, -0.015], [0.0; 3]),
        [8.0, 8.0, 0.02],
    );
    let floor = SceneShape {
        name: "floor".into(),
        pose: floor.pose,
        shape: floor.shape,
    };
    let centre = [0.5 * reach, 0.0, 0.5 * reach];
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let cloud: Vec<[f32; 3]> = (0..CLOUD_POINTS)
        .map(|_| {
            // A point on a random face of the 0.3 m box.
            let face = (rng.unit() * 6.0) as usize % 6;
            let (u, v) = (rng.unit() - 0.5, rng.unit() - 0.5);
            let mut p = [u * 0.3, v * 0.3, 0.0];
            p.rotate_right(face % 3);
            p[face % 3] = if face < 3 { 0.15 } else { -0.15 };
            [0, 1, 2].map(|k| (centre[k] + p[k]) as f32)
        })
        .collect();
    let config = PlannerConfig {
        disabled_pairs: disabled,
        ..Default::default()
    };
    let mut planner = Planner::new(model.clone(), config)?;
    planner.set_scene(std::slice::from_ref(&floor));
    planner.set_obstacle_points(&cloud, 0.05)?;
    let (lower, upper): (Vec<f64>, Vec<f64>) = model
        .independent_joints()
        .map(|j| (j.limits.lower.max(-3.1), j.limits.upper.min(3.1)))
        .unzip();
    let random = |rng: &mut Rng| -> Vec<f64> {
        lower
            .iter()
            .zip(&upper)
            .map(|(lo, hi)| lo + (hi - lo) * rng.unit())
            .collect()
    };
    // Checks per second on random configurations (valid or not).
    let configs: Vec<Vec<f64>> = (0..CHECK_SAMPLES).map(|_| random(&mut rng)).collect();
    let t = Instant::now();
    let mut valid = Vec::new();
    for q in &configs {
        if planner.is_valid(q)? {
            valid.push(q.clone());
        }
    }
    let cps = CHECK_SAMPLES as f64 / t.elapsed().as_secs_f64();
    if valid.len() < 2 {
        return Err(CliError::Input(format!(
            "only {} of {CHECK_SAMPLES} random configurations of '{}' are free of the floor, the cloud and itself: no problems to plan",
            valid.len(),
            model.name()
        )));
    }
    let mut points = Results::default();
    for k in 0..PROBLEMS {
        let from = &valid[(2 * k) % valid.len()];
        let to = &valid[(2 * k + 1) % valid.len()];
        let t = Instant::now();
        let outcome = planner.plan(from, to, BUDGET);
        let seconds = t.elapsed().as_secs_f64();
        points.record(outcome, seconds, || format!("problem {k}"));
    }
    print(
        args,
        &[Group {
            robot: model.name().to_string(),
            scenarios: vec![format!(
                "random valid start and goal, a {CLOUD_POINTS}-point box in reach"
            )],
            problems: PROBLEMS,
            shapes: Results::default(),
            points,
            cps,
        }],
    )
}
