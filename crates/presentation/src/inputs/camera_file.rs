//! Camera description files (RON or JSON, by extension).
//!
//! ```ron
//! (
//!     width: 512, height: 424,
//!     fov_deg: 70.0,            // or fx, fy, cx, cy
//!     fov_axis: diagonal,       // diagonal (default) | horizontal | vertical
//!     depth: radial,            // radial (default) | planar
//!     eye: (2.0, 0.0, 1.6), target: (0.0, 0.0, 0.6), up: (0.0, 0.0, 1.0),
//!     // or camera_to_world: [16 numbers, row-major]
//!     min_range: 0.5, max_range: 4.5,
//!     frame: report,            // report (X down, Y left, Z forward) | optical
//! )
//! ```

use std::path::Path;

use nalgebra::Vector3;
use reflex_core::Pose;
use reflex_core::math::{look_at, pose_from_row_major_4x4};
use reflex_core::sensing::{CameraModel, DepthKind, FovAxis, FrameConvention, Intrinsics};
use serde::Deserialize;

use crate::error::CliError;

#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
enum FovAxisField {
    #[default]
    Diagonal,
    Horizontal,
    Vertical,
}

#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
enum DepthField {
    #[default]
    Radial,
    Planar,
}

#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
enum FrameField {
    #[default]
    Report,
    Optical,
}

/// The file's fields, as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    width: u32,
    height: u32,
    fov_deg: Option<f64>,
    #[serde(default)]
    fov_axis: Option<FovAxisField>,
    fx: Option<f64>,
    fy: Option<f64>,
    cx: Option<f64>,
    cy: Option<f64>,
    #[serde(default)]
    depth: DepthField,
    camera_to_world: Option<Vec<f64>>,
    eye: Option<[f64; 3]>,
    target: Option<[f64; 3]>,
    up: Option<[f64; 3]>,
    min_range: Option<f64>,
    max_range: Option<f64>,
    #[serde(default)]
    frame: FrameField,
}

/// A camera read from a file: its model and its pose in the world.
#[derive(Debug, Clone)]
pub struct CameraSetup {
    pub model: CameraModel,
    pub camera_to_world: Pose,
}

/// Reads a `.ron` or `.json` camera file.
pub fn read_camera_file(path: &Path) -> Result<CameraSetup, CliError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("cannot read camera file {}: {e}", path.display())))?;
    let where_ = path.display();
    let file: CameraFile = match path.extension().and_then(|e| e.to_str()) {
        Some("json") => serde_json::from_str(&text).map_err(|e| {
            CliError::Input(format!(
                "camera file {where_}:{}:{}: {e}",
                e.line(),
                e.column()
            ))
        })?,
        Some("ron") => ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(&text)
            .map_err(|e| {
                CliError::Input(format!(
                    "camera file {where_}:{}:{}: {}",
                    e.span.start.line, e.span.start.col, e.code
                ))
            })?,
        _ => {
            return Err(CliError::Input(format!(
                "camera file {where_}: unknown format; use a .ron or .json file"
            )));
        }
    };
    build(file).map_err(|e| CliError::Input(format!("camera file {where_}: {e}")))
}

fn build(f: CameraFile) -> Result<CameraSetup, String> {
    let depth = match f.depth {
        DepthField::Radial => DepthKind::Radial,
        DepthField::Planar => DepthKind::Planar,
    };
    let explicit = [f.fx, f.fy, f.cx, f.cy];
    let model = match (f.fov_deg, explicit) {
        (Some(_), e) if e.iter().any(Option::is_some) => {
            return Err("give either fov_deg or fx, fy, cx, cy, not both".into());
        }
        (Some(fov), _) => {
            let axis = match f.fov_axis.unwrap_or_default() {
                FovAxisField::Diagonal => FovAxis::Diagonal,
                FovAxisField::Horizontal => FovAxis::Horizontal,
                FovAxisField::Vertical => FovAxis::Vertical,
            };
            CameraModel::from_fov(f.width, f.height, fov.to_radians(), axis, depth)
        }
        (None, [Some(fx), Some(fy), Some(cx), Some(cy)]) => {
            if f.fov_axis.is_some() {
                return Err("fov_axis applies only with fov_deg".into());
            }
            CameraModel::from_intrinsics(f.width, f.height, Intrinsics { fx, fy, cx, cy }, depth)
        }
        (None, _) => return Err("give fov_deg, or all four of fx, fy, cx, cy".into()),
    }
    .map_err(|e| e.to_string())?;
    let model = match (f.min_range, f.max_range) {
        (None, None) => model,
        (min, max) => model
            .with_range(min.unwrap_or(0.0), max.unwrap_or(f64::INFINITY))
            .map_err(|e| e.to_string())?,
    };
    let model = model.with_frame(match f.frame {
        FrameField::Report => FrameConvention::Report,
        FrameField::Optical => FrameConvention::Optical,
    });
    let look = [f.eye, f.target, f.up];
    let camera_to_world = match (f.camera_to_world, look) {
        (Some(_), l) if l.iter().any(Option::is_some) => {
            return Err("give either camera_to_world or eye/target/up, not both".into());
        }
        (Some(m), _) => {
            let m: [f64; 16] = m.try_into().map_err(|m: Vec<f64>| {
                format!("camera_to_world needs 16 numbers, got {}", m.len())
            })?;
            pose_from_row_major_4x4(&m).ok_or(
                "camera_to_world is not a rigid transform (rotation must be orthonormal with \
                 determinant 1, last row 0 0 0 1)",
            )?
        }
        (None, [Some(eye), Some(target), up]) => {
            let up = up.unwrap_or([0.0, 0.0, 1.0]);
            look_at(Vector3::from(eye), Vector3::from(target), Vector3::from(up)).ok_or(
                "eye, target and up do not define a view (eye equals target, or up is parallel \
                 to the viewing direction)",
            )?
        }
        (None, _) => {
            return Err("give camera_to_world, or eye and target (and optionally up)".into());
        }
    };
    Ok(CameraSetup {
        model,
        camera_to_world,
    })
}
