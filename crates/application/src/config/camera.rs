//! Depth cameras: intrinsics, depth kind, range, frame axes, pose, rate and noise, one
//! description shared by scenario files, camera files and the controller's configuration.
//!
//! ```ron
//! (
//!     name: "kinect",
//!     model: Fov(width: 512, height: 424, fov_deg: 70.0),   // or Intrinsics(width, height, fx, fy, cx, cy)
//!     depth: Radial,                 // Radial (default) | Planar
//!     range: Some((0.5, 4.5)),       // optional valid depth range, metres
//!     frame: Report,                 // Report (X down, Y left, Z forward; default) | Optical
//!     pose: LookAt(eye: (2.0, 0.0, 1.6), target: (0.0, 0.0, 0.6)),
//!     rate_hz: 30.0,
//!     noise: KinectV2(),             // None (default) | KinectV2(...): the virtual camera's noise
//! )
//! ```

use reflex_core::Pose;
use reflex_core::sensing::{
    CameraModel, DepthKind, FovAxis, FrameConvention, Intrinsics, KinectNoise, NoiseModel,
};
use serde::{Deserialize, Serialize};

use super::pose::{PoseSpec, check_pose, pose_from_spec};
use super::text::{Source, parse_ron, read_text};
use crate::error::Result;

/// Which image extent a field of view spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FovAxisSpec {
    /// The diagonal (the report's Kinect).
    #[default]
    Diagonal,
    /// The width.
    Horizontal,
    /// The height.
    Vertical,
}

/// Intrinsics of a camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CameraModelSpec {
    /// From a field of view: one focal length, principal point at the centre.
    Fov {
        width: u32,
        height: u32,
        fov_deg: f64,
        #[serde(default)]
        fov_axis: FovAxisSpec,
    },
    /// Explicit pinhole intrinsics in pixels.
    Intrinsics {
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    },
}

/// What depth values measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DepthSpec {
    /// Distance along the pixel's ray.
    #[default]
    Radial,
    /// Distance along the optical axis.
    Planar,
}

/// The camera frame's axes in which `pose` is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FrameSpec {
    /// X down the rows, Y left, Z forward (the report's frame; `LookAt` gives this one).
    #[default]
    Report,
    /// X right, Y down, Z forward (ROS optical frame).
    Optical,
}

fn kinect_sigma_a() -> f64 {
    KinectNoise::default().sigma_a
}
fn kinect_sigma_b() -> f64 {
    KinectNoise::default().sigma_b
}
fn kinect_min() -> f64 {
    KinectNoise::default().min_range
}
fn kinect_max() -> f64 {
    KinectNoise::default().max_range
}
fn kinect_jump() -> f64 {
    KinectNoise::default().edge_jump
}
fn kinect_dropout() -> f64 {
    KinectNoise::default().edge_dropout
}

/// The noise model of a camera.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NoiseSpec {
    /// Exact depth.
    #[default]
    None,
    /// Kinect v2-like: `KinectV2()` for the defaults (see `reflex_core::sensing::KinectNoise`),
    /// or any of the fields to change them.
    KinectV2 {
        #[serde(default = "kinect_sigma_a")]
        sigma_a: f64,
        #[serde(default = "kinect_sigma_b")]
        sigma_b: f64,
        #[serde(default = "kinect_min")]
        min_range: f64,
        #[serde(default = "kinect_max")]
        max_range: f64,
        #[serde(default = "kinect_jump")]
        edge_jump: f64,
        #[serde(default = "kinect_dropout")]
        edge_dropout: f64,
    },
}

/// A depth camera of the cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Unique name.
    pub name: String,
    /// Intrinsics.
    pub model: CameraModelSpec,
    /// Radial or planar depth.
    #[serde(default)]
    pub depth: DepthSpec,
    /// Valid depth range `(min, max)` of the camera model, metres (absent: unlimited; the
    /// noise model may add its own).
    #[serde(default)]
    pub range: Option<(f64, f64)>,
    /// Axes of the camera frame in which `pose` is given.
    #[serde(default)]
    pub frame: FrameSpec,
    /// Camera pose in the world.
    pub pose: PoseSpec,
    /// Frames per second (the watchdog's expectation).
    pub rate_hz: f64,
    /// Noise the virtual camera adds (a host's real camera has its own and ignores this).
    #[serde(default)]
    pub noise: NoiseSpec,
}

/// A camera model from its spec, resized to `size` if given (intrinsics scale with it).
impl CameraSpec {
    /// Reads a camera file (one `CameraSpec` in RON); the error names file, line and field.
    pub fn load(path: &std::path::Path) -> Result<(CameraSpec, Source)> {
        let text = read_text(path, "read camera file")?;
        let source = Source::file(path);
        let spec = Self::parse(&text, &source.origin)?;
        Ok((spec, source))
    }

    /// Parses and checks camera text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<CameraSpec> {
        let spec: CameraSpec = parse_ron(text, origin)?;
        spec.validate("camera", origin)?;
        Ok(spec)
    }

    /// Checks values that parse but cannot be used; `at` names the camera in messages.
    pub fn validate(&self, at: &str, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        if self.name.is_empty() {
            return Err(source.invalid(format!("{at}.name"), "name must not be empty"));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(source.invalid(
                format!("{at}.rate_hz"),
                format!("must be a positive number, got {}", self.rate_hz),
            ));
        }
        check_pose(&self.pose, &format!("{at}.pose"), origin)?;
        if let Some((lo, hi)) = self.range
            && !(lo.is_finite() && lo >= 0.0 && hi > lo)
        {
            return Err(source.invalid(
                format!("{at}.range"),
                format!("must be (min, max) with 0 <= min < max, got ({lo}, {hi})"),
            ));
        }
        self.model(None)
            .map_err(|e| source.invalid(format!("{at}.model"), e.to_string()))?;
        self.noise_model()
            .validate()
            .map_err(|e| source.invalid(format!("{at}.noise"), e.to_string()))?;
        Ok(())
    }

    /// The camera's model (resized to `size` if given), its pose and its rate (capped at
    /// `max_rate_hz` if given), errors naming `at` in `source`.
    pub fn resolve(
        &self,
        size: Option<(u32, u32)>,
        max_rate_hz: Option<f64>,
        at: &str,
        source: &Source,
    ) -> Result<(CameraModel, Pose, f64)> {
        let model = self
            .model(size)
            .map_err(|e| source.invalid(format!("{at}.model"), e.to_string()))?;
        let pose = self
            .camera_to_world()
            .map_err(|m| source.invalid(format!("{at}.pose"), m))?;
        let rate = match max_rate_hz {
            Some(max) if max > 0.0 => self.rate_hz.min(max),
            _ => self.rate_hz,
        };
        Ok((model, pose, rate))
    }

    /// The camera's pose in the world (checked by [`CameraSpec::validate`]).
    pub fn camera_to_world(&self) -> std::result::Result<Pose, String> {
        pose_from_spec(&self.pose)
    }

    /// The noise model of the virtual camera.
    pub fn noise_model(&self) -> NoiseModel {
        match self.noise {
            NoiseSpec::None => NoiseModel::None,
            NoiseSpec::KinectV2 {
                sigma_a,
                sigma_b,
                min_range,
                max_range,
                edge_jump,
                edge_dropout,
            } => NoiseModel::KinectV2(KinectNoise {
                sigma_a,
                sigma_b,
                min_range,
                max_range,
                edge_jump,
                edge_dropout,
            }),
        }
    }

    /// The camera model, resized to `size` if given (intrinsics scale with it).
    pub fn model(&self, size: Option<(u32, u32)>) -> reflex_core::Result<CameraModel> {
        let c = self;
        let kind = match c.depth {
            DepthSpec::Radial => DepthKind::Radial,
            DepthSpec::Planar => DepthKind::Planar,
        };
        let model = match &c.model {
            CameraModelSpec::Fov {
                width,
                height,
                fov_deg,
                fov_axis,
            } => {
                let (w, h) = size.unwrap_or((*width, *height));
                let axis = match fov_axis {
                    FovAxisSpec::Diagonal => FovAxis::Diagonal,
                    FovAxisSpec::Horizontal => FovAxis::Horizontal,
                    FovAxisSpec::Vertical => FovAxis::Vertical,
                };
                CameraModel::from_fov(w, h, fov_deg.to_radians(), axis, kind)?
            }
            CameraModelSpec::Intrinsics {
                width,
                height,
                fx,
                fy,
                cx,
                cy,
            } => {
                let (w, h) = size.unwrap_or((*width, *height));
                let (sx, sy) = (w as f64 / *width as f64, h as f64 / *height as f64);
                CameraModel::from_intrinsics(
                    w,
                    h,
                    Intrinsics {
                        fx: fx * sx,
                        fy: fy * sy,
                        cx: (cx + 0.5) * sx - 0.5,
                        cy: (cy + 0.5) * sy - 0.5,
                    },
                    kind,
                )?
            }
        };
        let model = match c.range {
            Some((lo, hi)) => model.with_range(lo, hi)?,
            None => model,
        };
        Ok(model.with_frame(match c.frame {
            FrameSpec::Report => FrameConvention::Report,
            FrameSpec::Optical => FrameConvention::Optical,
        }))
    }
}
