//! Collision-free paths in joint space, fast enough to replan while the robot waits.
//!
//! A query runs: input checks (length, finite values, joint limits, each error naming the
//! joint) -> start and goal checks (a clear error when either is in collision) -> the straight
//! edge, else [`rrt_connect`] -> [`shortcut`] (pruning, random shortcuts, Laplacian
//! smoothing) -> exact validation of the final path -> [`time_param`].
//!
//! | file | owns |
//! | --- | --- |
//! | [`spheres`] | the robot as conservative spheres per link (VAMP style), the Lipschitz radii of the edge resolution bound |
//! | [`obstacles`] | obstacle points in a flat grid (SoA, counting sort, distance-transform lower bounds), per-group inflation for clearance and predicted motion |
//! | [`pair_table`] | precomputed planning answers for link pairs moved by at most two joints (elbow, wrist) |
//! | [`checker`] | configuration and edge validity (a folder, one file per test: self pairs, scene, points, exact validation, edges): spheres vs. points, the cheap shape bounds of [`crate::bounds`] then parry vs. scene shapes and for self-collision (SRDF pairs; pairs that never meet within the limits left out of planning) |
//! | [`rrt_connect`] | the seeded, deterministic bidirectional tree search |
//! | [`shortcut`] | pruning, random shortcuts, smoothing |
//! | [`time_param`] | rest-to-rest synchronized trapezoids within velocity and acceleration limits |
//! | [`ik`] | damped least squares IK with several seeds, joint limits respected |
//! | [`problems`] | the benchmark's problem set on the project's arm |
//! | [`planner`] | [`Planner`], the API the controller and the C ABI call |
//! | [`rng`] | xoshiro256** (no `rand`), so a seed gives the same path bit for bit |
//! | [`budget`] | a query's [`Budget`]: wall-clock time (production) or configuration checks (the same answer on every machine) |
//!
//! Guarantees: edges are checked at a resolution such that no point of the robot moves more
//! than [`CheckerConfig::edge_resolution`] between checks, and the planning check pads every
//! sphere and exact test by half of it, so planned edges are free along their whole length
//! (see [`checker`]). The final path is also checked with the exact parry shapes every
//! [`CheckerConfig::validation_resolution`] of link motion. Determinism: a [`Budget::Checks`] query and its seed give the same answer on every
//! machine; a [`Budget::Time`] query is reproducible bit for bit only when it ends before the
//! budget (on the iteration cap or a success).
//!
//! ```no_run
//! use std::time::Duration;
//! use reflex_core::planning::{Planner, PlannerConfig};
//! # fn demo(model: reflex_core::robot::RobotModel, cloud: &[[f32; 3]]) -> reflex_core::Result<()> {
//! let mut planner = Planner::new(model, PlannerConfig::default())?;
//! planner.set_obstacle_points(cloud, 0.05)?;
//! let path = planner.plan(&[0.0; 6], &[1.0, 0.5, 0.2, 0.0, 0.3, 0.0], Duration::from_millis(50))?;
//! println!("{} waypoints, {:.2} s", path.waypoints.len(), path.trajectory.duration());
//! # Ok(()) }
//! ```

pub mod budget;
pub mod checker;
pub mod fast_fk;
pub mod ik;
pub mod obstacles;
pub mod pair_table;
pub mod planner;
pub mod problems;
pub mod rng;
pub mod rrt_connect;
pub mod shortcut;
pub mod spheres;
pub mod time_param;

#[cfg(test)]
pub(crate) mod test_support;
#[cfg(test)]
mod tests;

pub use budget::Budget;
pub use checker::{Checker, CheckerConfig};
pub use ik::{IkConfig, IkSolution, solve_ik, solve_ik_with};
pub use obstacles::{ObstacleGrid, ObstacleGroup};
pub use planner::{PlanStats, PlannedPath, Planner, PlannerConfig};
pub use rng::Rng;
pub use rrt_connect::RrtConfig;
pub use spheres::{LinkSpheres, Sphere, SphereModel};
pub use time_param::{Segment, TimingConfig, Trajectory, TrajectoryPoint, parameterize};
