//! Inverse kinematics: a joint vector that puts a named link at a target pose.
//!
//! Damped least squares (Levenberg-Marquardt style): `dq = J^T (J J^T + l^2 I)^-1 e` with the
//! 6-vector error `e` (position, then the rotation vector of `R_target R^T`, world frame) and
//! the damping `l` shrinking with the error, so iterations are robust far away and fast (close
//! to Gauss-Newton) near the solution. The Jacobian is taken by forward differences of the
//! forward kinematics, so mimic joints and any joint kind are handled alike. Each step is
//! clamped into the joint limits. Several seeds: the caller's first, then uniform random ones
//! from a seeded [`Rng`] (deterministic).

use nalgebra::{Matrix6, Vector6};

use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::robot::RobotModel;

use super::rng::Rng;

/// Parameters of the IK solver.
#[derive(Debug, Clone, PartialEq)]
pub struct IkConfig {
    /// Iterations per seed (default 100).
    pub max_iterations: usize,
    /// Random seeds tried after the given ones (default 32).
    pub random_seeds: usize,
    /// Converged when the position error is below this, metres (default 1e-6).
    pub position_tolerance: f64,
    /// Converged when the rotation error is below this, radians (default 1e-6).
    pub rotation_tolerance: f64,
    /// Largest damping factor (default 0.05).
    pub damping: f64,
    /// Seed of the random restarts (default 0).
    pub seed: u64,
}

impl Default for IkConfig {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            random_seeds: 32,
            position_tolerance: 1e-6,
            rotation_tolerance: 1e-6,
            damping: 0.05,
            seed: 0,
        }
    }
}

/// An IK solution.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    /// The joint vector (within limits).
    pub q: Vec<f64>,
    /// Remaining position error, metres.
    pub position_error: f64,
    /// Remaining rotation error, radians.
    pub rotation_error: f64,
    /// Iterations of the successful seed.
    pub iterations: usize,
    /// Index of the seed that converged (given seeds first, then random ones).
    pub seed_index: usize,
}

/// Bounds used for random seeds and clamping: the limits, or `[-pi, pi]` where unbounded.
pub(crate) fn sampling_bounds(model: &RobotModel) -> (Vec<f64>, Vec<f64>) {
    model
        .independent_joints()
        .map(|j| {
            let lo = if j.limits.lower.is_finite() {
                j.limits.lower
            } else {
                -std::f64::consts::PI
            };
            let hi = if j.limits.upper.is_finite() {
                j.limits.upper
            } else {
                std::f64::consts::PI
            };
            (lo, hi)
        })
        .unzip()
}

/// The 6-vector error from `current` to `target` (world frame).
fn pose_error(current: &Pose, target: &Pose) -> Vector6<f64> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Solves for `link` at `target` (world frame, robot root at `base`). Tries `seeds` (each must
/// be a valid joint vector) then `config.random_seeds` random ones; a converged solution is
/// returned only if `accept` says yes (for example "collision-free"), otherwise the search
/// goes on with the next seed.
pub fn solve_ik_with(
    model: &RobotModel,
    base: &Pose,
    link: &str,
    target: &Pose,
    seeds: &[&[f64]],
    config: &IkConfig,
    mut accept: impl FnMut(&[f64]) -> bool,
) -> Result<IkSolution> {
    let link_index = model
        .link_index(link)
        .ok_or_else(|| CoreError::InverseKinematics {
            link: link.to_string(),
            message: format!(
                "robot '{}' has no such link; its links are: {}",
                model.name(),
                model
                    .links()
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
    let finite = target.translation.vector.iter().all(|v| v.is_finite())
        && target.rotation.coords.iter().all(|v| v.is_finite());
    if !finite {
        return Err(CoreError::InverseKinematics {
            link: link.to_string(),
            message: "the target pose has non-finite values".into(),
        });
    }
    for seed in seeds {
        model.check_positions(seed)?;
    }
    let (lower, upper) = sampling_bounds(model);
    let mut rng = Rng::new(config.seed);
    let mut poses = model.pose_buffer();
    let mut best_error = f64::INFINITY;
    let mut rejected = 0;
    for seed_index in 0..seeds.len() + config.random_seeds {
        let mut q: Vec<f64> = match seeds.get(seed_index) {
            Some(s) => s.to_vec(),
            None => lower
                .iter()
                .zip(&upper)
                .map(|(lo, hi)| rng.uniform(*lo, *hi))
                .collect(),
        };
        if let Some((iterations, e)) = descend(
            model, base, link_index, target, &mut q, &lower, &upper, config, &mut poses,
        ) {
            if accept(&q) {
                return Ok(IkSolution {
                    q,
                    position_error: e.fixed_rows::<3>(0).norm(),
                    rotation_error: e.fixed_rows::<3>(3).norm(),
                    iterations,
                    seed_index,
                });
            }
            rejected += 1;
        } else {
            model.forward_kinematics_from(base, &q, &mut poses)?;
            best_error = best_error.min(pose_error(&poses[link_index], target).norm());
        }
    }
    Err(CoreError::InverseKinematics {
        link: link.to_string(),
        message: format!(
            "no solution from {} seeds ({} converged but were rejected, e.g. in collision; best \
             error of the others {:.3e}); the pose may be out of reach or outside the joint limits",
            seeds.len() + config.random_seeds,
            rejected,
            best_error
        ),
    })
}

/// Solves for `link` at `target` with no acceptance test (see [`solve_ik_with`]).
pub fn solve_ik(
    model: &RobotModel,
    base: &Pose,
    link: &str,
    target: &Pose,
    seeds: &[&[f64]],
    config: &IkConfig,
) -> Result<IkSolution> {
    solve_ik_with(model, base, link, target, seeds, config, |_| true)
}

/// Damped least squares from `q`; `Some((iterations, error))` when converged.
#[allow(clippy::too_many_arguments)]
fn descend(
    model: &RobotModel,
    base: &Pose,
    link: usize,
    target: &Pose,
    q: &mut [f64],
    lower: &[f64],
    upper: &[f64],
    config: &IkConfig,
    poses: &mut [Pose],
) -> Option<(usize, Vector6<f64>)> {
    let n = q.len();
    let h = 1e-7;
    let mut jac = nalgebra::DMatrix::<f64>::zeros(6, n);
    let mut probe = q.to_vec();
    for it in 0..config.max_iterations {
        model.forward_kinematics_from(base, q, poses).ok()?;
        let current = poses[link];
        let e = pose_error(&current, target);
        if e.fixed_rows::<3>(0).norm() < config.position_tolerance
            && e.fixed_rows::<3>(3).norm() < config.rotation_tolerance
        {
            return Some((it, e));
        }
        for j in 0..n {
            probe.copy_from_slice(q);
            // Step inwards at the upper limit so the probe stays within the limits.
            let step = if q[j] + h > upper[j] { -h } else { h };
            probe[j] += step;
            model.forward_kinematics_from(base, &probe, poses).ok()?;
            let d = pose_error(&current, &poses[link]) / step;
            jac.set_column(j, &d);
        }
        let lambda = config.damping * e.norm().min(1.0);
        let jjt: Matrix6<f64> = (&jac * jac.transpose())
            .fixed_view::<6, 6>(0, 0)
            .into_owned()
            + Matrix6::identity() * (lambda * lambda + 1e-12);
        let y = jjt.cholesky()?.solve(&e);
        let dq = jac.transpose() * y;
        // Long steps overshoot far from the solution: cap the largest joint change.
        let largest = dq.amax();
        let scale = if largest > 0.5 { 0.5 / largest } else { 1.0 };
        for j in 0..n {
            q[j] = (q[j] + dq[j] * scale).clamp(lower[j], upper[j]);
        }
    }
    model.forward_kinematics_from(base, q, poses).ok()?;
    let e = pose_error(&poses[link], target);
    (e.fixed_rows::<3>(0).norm() < config.position_tolerance
        && e.fixed_rows::<3>(3).norm() < config.rotation_tolerance)
        .then_some((config.max_iterations, e))
}
