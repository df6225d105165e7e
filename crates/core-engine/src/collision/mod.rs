//! Collision and distance queries: the robot against the dynamic points, against static scene
//! shapes, and against itself.
//!
//! - [`points`]: [`PointDetector`], robot links (exact shapes) vs. the points that survived
//!   filtering: `Clear`, `NearMiss` or `Collision`, the minimum distance, the link, both
//!   closest points and the distance per link. Broad phase by per-link bounds; exact
//!   distances from parry3d point queries.
//! - [`clusters`]: [`ClusterFilter`], connected components on a voxel grid, so isolated noise
//!   points never stop the robot, and the obstacles as clusters (count, centroid, bounds).
//! - [`scene`]: the robot against static [`SceneShape`]s and self-collision with the
//!   SRDF's disabled pairs ([`srdf`]), or pairs computed from the model as MoveIt's setup
//!   assistant does ([`disabled_pairs`]).
//! - [`reference`]: brute-force oracles (every point against every shape) for tests and
//!   benchmarks; not a production path.
//!
//! Queries take link poses from forward kinematics; shapes carry no pose of their own.

pub mod clusters;
pub mod disabled_pairs;
pub mod points;
pub mod reference;
pub mod scene;
pub mod srdf;

pub use clusters::{Cluster, ClusterFilter, ClusterParams};
pub use disabled_pairs::{
    DEFAULT_PAIR_SAMPLES, DisabledPair, PairReason, PairReport, PairSampling,
};
pub use points::{ClosestPair, Detection, DetectionParams, PointDetector, Verdict};
pub use scene::{RobotCollider, SceneShape};
pub use srdf::{DisabledPairs, NamedState};
