//! The robot model: URDF loading, the kinematic tree, forward kinematics and collision geometry.
//!
//! - [`packages`]: resolving `package://` and relative mesh URIs without ROS tools.
//! - [`mesh`]: STL, OBJ and DAE files into triangle buffers (DAE up-axis applied).
//! - [`geometry`]: parry3d collision shapes per link and oriented bounding boxes.
//! - [`joint`]: joint kinds, limits, mimic relations.
//! - [`model`] and [`kinematics`]: the [`RobotModel`] and its allocation-free forward kinematics.
//!
//! Trust: a [`RobotModel`] is checked when built (one tree, unique names, valid limits, mimic
//! chains resolved), so its methods only check what the caller passes in.

pub mod geometry;
pub mod joint;
pub mod kinematics;
pub mod mesh;
pub mod model;
pub mod packages;
pub mod urdf;

pub use geometry::{CollisionShape, MeshMode, Obb, ShapeKind};
pub use joint::{Joint, JointKind, JointLimits, Mimic};
pub use model::{Link, RobotModel};
pub use packages::{PackageRoots, Resolution};
pub use urdf::LoadOptions;
