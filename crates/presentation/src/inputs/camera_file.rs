//! Camera files: one camera in the syntax of a scenario's `cameras` entry
//! ([`reflex_app::config::CameraSpec`]), as RON or, by extension, JSON (serde's external
//! tagging: `{"model": {"Fov": {...}}, "pose": {"Matrix": [...]}}`).
//!
//! ```ron
//! (
//!     name: "kinect",
//!     rate_hz: 30.0,                                        // what the watchdog expects
//!     model: Fov(width: 512, height: 424, fov_deg: 70.0),   // or Intrinsics(width, height, fx, fy, cx, cy)
//!     depth: Radial,                                        // Radial (default) | Planar
//!     range: Some((0.5, 4.5)),
//!     frame: Report,                                        // Report (default) | Optical
//!     pose: LookAt(eye: (2.0, 0.0, 1.6), target: (0.0, 0.0, 0.6)),
//!     // or Matrix([16 numbers, row-major]) or XyzRpy(xyz: (..), rpy_deg: (..))
//! )
//! ```

use std::path::Path;

use reflex_app::config::CameraSpec;
use reflex_core::Pose;
use reflex_core::sensing::CameraModel;

use crate::error::CliError;

/// A camera read from a file: its model and its pose in the world.
#[derive(Debug, Clone)]
pub struct CameraSetup {
    pub model: CameraModel,
    pub camera_to_world: Pose,
}

/// Reads a `.ron` or `.json` camera file.
pub fn read_camera_file(path: &Path) -> Result<CameraSetup, CliError> {
    let where_ = path.display();
    let spec = match path.extension().and_then(|e| e.to_str()) {
        Some("ron") => CameraSpec::load(path)?.0,
        Some("json") => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| CliError::Input(format!("cannot read camera file {where_}: {e}")))?;
            let spec: CameraSpec = serde_json::from_str(&text).map_err(|e| {
                CliError::Input(format!(
                    "camera file {where_}:{}:{}: {e}",
                    e.line(),
                    e.column()
                ))
            })?;
            spec.validate("camera", &where_.to_string())?;
            spec
        }
        _ => {
            return Err(CliError::Input(format!(
                "camera file {where_}: unknown format; use a .ron or .json file"
            )));
        }
    };
    let model = spec
        .model(None)
        .map_err(|e| CliError::Input(format!("camera file {where_}: {e}")))?;
    let camera_to_world = spec
        .camera_to_world()
        .map_err(|e| CliError::Input(format!("camera file {where_}: pose: {e}")))?;
    Ok(CameraSetup {
        model,
        camera_to_world,
    })
}

/// Refuses a camera file name that is neither `.ron` nor `.json`.
pub fn check_extension(path: &Path) -> Result<(), CliError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("ron" | "json") => Ok(()),
        _ => Err(CliError::Input(format!(
            "camera file {}: give a name ending in .ron or .json",
            path.display()
        ))),
    }
}

/// Writes a camera as a camera file (RON or JSON, by extension) that [`read_camera_file`]
/// reads back to the same model and pose.
pub fn write_camera_file(spec: &CameraSpec, path: &Path) -> Result<(), CliError> {
    check_extension(path)?;
    let text = if path.extension().and_then(|e| e.to_str()) == Some("json") {
        let mut t = serde_json::to_string_pretty(spec).map_err(std::io::Error::from)?;
        t.push('\n');
        t
    } else {
        let mut t =
            ron::ser::to_string_pretty(spec, ron::ser::PrettyConfig::default()).map_err(|e| {
                CliError::Output(std::io::Error::other(format!("{}: {e}", path.display())))
            })?;
        t.push('\n');
        t
    };
    std::fs::write(path, text).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })
}
