//! One description of each thing, in one text syntax (RON): poses and shapes, cameras, the
//! robot, the task, the safety parameters, and the controller's whole configuration. Scenario
//! files (`reflex-sim`), camera files (`reflex process`) and the C ABI's configuration text
//! all parse these types, so a camera or a robot is written the same way everywhere.
//!
//! | module | owns |
//! | --- | --- |
//! | [`text`] | RON parsing with file, line, column, field and hint; path search |
//! | [`pose`] | [`PoseSpec`], [`ShapeSpec`] and their checks |
//! | [`camera`] | [`CameraSpec`]: intrinsics, depth kind, range, frame, pose, rate, noise |
//! | [`robot`] | [`RobotSpec`]: URDF, package roots, base, tool, start joints, SRDF (else computed pairs) |
//! | [`task`] | [`TaskSpec`]: named joint waypoints |
//! | [`safety`] | [`SafetySpec`]: clearance, filters, stopping model, SSM terms |
//! | [`cell`] | [`ControllerSpec`]: all of the above plus the control period |
//!
//! Lengths are metres, times seconds, angles radians, except where a field's name ends in
//! `_deg`. Every struct refuses unknown fields.

pub mod camera;
pub mod cell;
pub mod pose;
pub mod robot;
pub mod safety;
pub mod task;
pub mod text;

pub use camera::{CameraModelSpec, CameraSpec, DepthSpec, FovAxisSpec, FrameSpec, NoiseSpec};
pub use cell::{ControllerSpec, StaticSpec};
pub use pose::{PoseSpec, ShapeSpec, build_shape, pose_from_spec};
pub use robot::{PairSource, Robot, RobotSpec, Tool, ToolSpec};
pub use safety::{SafetySpec, StaticFilterSpec, StoppingSpec};
pub use task::{TaskSpec, WaypointSpec};
pub use text::{Source, parse_ron, resolve_path};
