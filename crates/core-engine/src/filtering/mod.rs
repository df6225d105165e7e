//! Filtering: the steps of the loop that drop points which are not obstacles.
//!
//! Filter 1, the robot's own points: [`robot`], [`RobotFilter`] (padded OBBs, or the exact
//! shapes after the OBB pass, attached objects included).
//!
//! Filter 2, the static environment (a baseline captured with no intruder), lives here:
//!
//! - [`static_env`]: [`StaticFilter`], the baseline plus the [`StaticMethod`] the caller picks,
//!   with its parameters ([`StaticFilterConfig`]). Start here.
//! - [`voxel`]: [`VoxelGrid`], "within `r` of a baseline point" on a dense CSR grid with an
//!   octant fast path (O(N) per frame; hashed above a memory limit).
//! - [`kdtree`]: [`KdTree`], the same rule on an implicit k-d tree (O(N log M)).
//! - [`pixel`]: [`PixelBackground`], per-pixel depth against a K-frame median for a fixed
//!   camera, with the [`DepthNoiseModel`] tolerance (O(1) per point).
//! - [`reference`]: the report's O(N x M) brute force, the oracle of tests and benchmarks, and
//!   [`within`], the one definition of the radius rule that all 3D methods share, so their
//!   answers agree bit for bit.
//!
//! Every filter writes the points it keeps (the dynamic ones) into a caller's
//! [`PointCloud`](crate::sensing::PointCloud), cleared first and reused, in input order with
//! their pixels: nothing is allocated per frame.

pub mod kdtree;
pub mod pixel;
pub mod reference;
pub mod robot;
pub mod static_env;
pub mod voxel;

mod util;

#[cfg(test)]
mod tests;

pub use kdtree::KdTree;
pub use pixel::{DepthNoiseModel, PixelBackground};
pub use reference::within;
pub use robot::{AttachedObject, RobotFilter, RobotFilterMode, RobotFilterParams};
pub use static_env::{StaticFilter, StaticFilterConfig, StaticMethod};
pub use voxel::VoxelGrid;
