//! Reflex's GPU depth camera: the virtual camera of [`reflex_core::sensing`] rasterized on wgpu.
//!
//! [`GpuCamera`] implements [`DepthRenderer`](reflex_core::sensing::DepthRenderer), the trait
//! of the CPU ray caster [`RayCastCamera`](reflex_core::sensing::RayCastCamera), and gives the
//! same frames within the tolerance its tests measure: every body's triangles are placed in the
//! camera's frame and drawn through the same pinhole (each pixel sampled at its centre, as the
//! CPU camera's ray passes through it), the fragment writes the exact radial or planar depth of
//! the point it sees and the body's label, and the CPU camera's own range and noise function
//! ([`apply_noise`](reflex_core::sensing::virtual_camera::apply_noise)) turns that exact depth
//! into the frame, seeded the same way.
//!
//! What differs, by construction:
//! - curved primitives are tessellated ([`geometry::SAGITTA`]): depth within a fraction of a
//!   millimetre away from silhouettes, masks that differ on some silhouette pixels;
//! - a body nearer than [`NEAR`] to the optical centre is clipped (the CPU camera sees it);
//! - a camera inside a body sees its far side (the CPU camera reads 0: inside a solid);
//! - results depend on the driver's rasterizer and float rounding, so they are the same run to
//!   run on one machine but not bit for bit across machines: the simulator keeps the CPU
//!   camera as its default for that reason, and takes this one when asked.
//!
//! This crate owns the device and its buffers; it trusts the core's camera model and scene
//! (checked there) and checks only what the GPU adds (adapter, image size, drawable shapes).

pub mod error;
pub mod geometry;

mod camera;

pub use camera::{GpuCamera, GpuContext, NEAR};
pub use error::{GpuError, Result};
