//! Sensing: camera models and depth frames to world-frame point clouds.
//!
//! - [`camera`]: [`CameraModel`] (FOV or explicit intrinsics, radial or planar depth, the
//!   report's camera frame or the optical frame) with exact `f64` pixel/point conversions.
//! - [`projector`]: [`DepthProjector`], a camera at a pose with its precomputed ray table,
//!   turning `f32` metre or `u16` millimetre frames into a reused [`PointCloud`].
//! - [`uncertainty`]: the sensing uncertainty `Z_d` a camera's noise model supports.
//! - [`virtual_camera`]: [`RayCastCamera`], ray-cast depth and label images of a
//!   [`RenderScene`] with a seeded Kinect-like noise model, behind the [`DepthRenderer`] trait.
//!
//! A depth frame is row-major, pixel `(u, v)` at `v * width + u`. Values that are zero,
//! negative, NaN, infinite or outside the camera's range produce no point; such pixels are
//! never evidence of free space.

pub mod camera;
pub mod projector;
pub mod uncertainty;
pub mod virtual_camera;

pub use camera::{CameraModel, DepthKind, FovAxis, FrameConvention, Intrinsics};
pub use projector::{DepthProjector, PointCloud, ProjectionStats};
pub use uncertainty::{NOISE_SIGMAS, SensingBudget, sensing_budget};
pub use virtual_camera::{
    DepthFrame, DepthRenderer, KinectNoise, NoiseModel, RayCastCamera, RenderScene, RenderStats,
};
