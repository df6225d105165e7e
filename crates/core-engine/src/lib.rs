//! # reflex-core: the engine of Reflex
//!
//! Everything a host needs to turn depth frames into "the robot is about to hit something":
//! no I/O except reading model files, no global state, no threads of its own. Hosts (the
//! application crate, the C ABI) own time, scenarios and configuration.
//!
//! | module | owns |
//! | --- | --- |
//! | [`bounds`] | cheap conservative bounds of shapes, built once and shared by the filter, the renderer and the detector (hull face planes) |
//! | [`robot`] | URDF loading (package roots, STL/OBJ/DAE meshes), the kinematic tree, forward kinematics, collision shapes and per-link OBBs |
//! | [`sensing`] | camera models (the report's Kinect convention and real cameras), depth frames to world point clouds |
//! | [`collision`] | robot vs. dynamic points (clear / near miss / collision, distances, closest points), noise clusters, robot vs. scene shapes and self-collision (SRDF pairs, or pairs computed as MoveIt does) |
//! | [`filtering`] | Filter 1, the robot's own points (padded OBBs or exact shapes); Filter 2, the static environment: a K-frame baseline, voxel-grid, k-d tree and per-pixel methods, and the brute-force oracle |
//! | [`pipeline`] | the frame loop: generate, robot filter, static filter, noise clusters, detection, with reused buffers and per-stage times |
//! | [`planning`] | collision-free paths: the robot as spheres vs. a points grid, RRT-Connect (seeded), shortcutting and smoothing, exact validation, time parameterization within velocity and acceleration limits, damped least squares IK |
//! | [`math`] | the [`math::Pose`] type of the core's surface and the one seam to parry's glam types |
//! | [`error`] | [`CoreError`], the crate's one error type |
//!
//! Conventions: SI units, right-handed frames, world Z up. Poses are nalgebra `Isometry3<f64>`;
//! point clouds are flat `[f32; 3]` arrays. Inputs from users are checked and turned into
//! [`CoreError`]s; nothing here panics on bad input.

pub mod bounds;
pub mod collision;
pub mod error;
pub mod filtering;
pub mod math;
pub mod pipeline;
pub mod planning;
pub mod robot;
pub mod sensing;

pub use error::{CoreError, Result};
pub use math::Pose;
