//! Depth images and point clouds on disk: colour-mapped PNG, 16-bit millimetre PNG, raw `f32`
//! and binary PLY (written by hand).

use std::io::{BufWriter, Write};
use std::path::Path;

use reflex_core::sensing::{DepthFrame, DepthProjector, PointCloud};

use crate::error::CliError;

fn create(path: &Path) -> Result<BufWriter<std::fs::File>, CliError> {
    std::fs::File::create(path)
        .map(BufWriter::new)
        .map_err(|e| {
            CliError::Output(std::io::Error::new(
                e.kind(),
                format!("{}: {e}", path.display()),
            ))
        })
}

fn png_error(path: &Path, e: png::EncodingError) -> CliError {
    CliError::Output(std::io::Error::other(format!("{}: {e}", path.display())))
}

/// Turbo-like colour map (polynomial fit), `x` in `[0, 1]`: near is red, far is blue.
fn colour(x: f64) -> [u8; 3] {
    let x = x.clamp(0.0, 1.0);
    let r = 0.13572138
        + x * (4.6153926
            + x * (-42.66032258 + x * (132.13108234 + x * (-152.94239396 + x * 59.28637943))));
    let g = 0.09140261
        + x * (2.19418839
            + x * (4.84296658 + x * (-14.18503333 + x * (4.27729857 + x * 2.82956604))));
    let b = 0.1066733
        + x * (12.64194608
            + x * (-60.58204836 + x * (110.36276771 + x * (-89.90310912 + x * 27.34824973))));
    [r, g, b].map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// Writes a colour-mapped depth PNG: near red, far blue, invalid black. Returns the depth range
/// the colours span (`None` when no pixel is valid).
pub fn write_colour_png(frame: &DepthFrame, path: &Path) -> Result<Option<(f32, f32)>, CliError> {
    let (lo, hi) = frame
        .depth
        .iter()
        .filter(|d| **d > 0.0)
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
    let range = (lo <= hi).then_some((lo, hi));
    let span = (hi - lo).max(1e-6) as f64;
    let mut data = Vec::with_capacity(frame.depth.len() * 3);
    for &d in &frame.depth {
        // Near is warm: reverse the map.
        let rgb = if d > 0.0 {
            colour(1.0 - (d - lo) as f64 / span)
        } else {
            [0, 0, 0]
        };
        data.extend_from_slice(&rgb);
    }
    let mut encoder = png::Encoder::new(create(path)?, frame.width, frame.height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| png_error(path, e))?;
    writer
        .write_image_data(&data)
        .map_err(|e| png_error(path, e))?;
    writer.finish().map_err(|e| png_error(path, e))?;
    Ok(range)
}

/// Writes depth as a 16-bit grayscale PNG in millimetres (0 = invalid, ROS `16UC1`).
pub fn write_mm_png(frame: &DepthFrame, path: &Path) -> Result<(), CliError> {
    let mut data = Vec::with_capacity(frame.depth.len() * 2);
    for &d in &frame.depth {
        let mm = if d > 0.0 {
            (d as f64 * 1000.0).round().min(65535.0) as u16
        } else {
            0
        };
        data.extend_from_slice(&mm.to_be_bytes());
    }
    let mut encoder = png::Encoder::new(create(path)?, frame.width, frame.height);
    encoder.set_color(png::ColorType::Grayscale);
    encoder.set_depth(png::BitDepth::Sixteen);
    let mut writer = encoder.write_header().map_err(|e| png_error(path, e))?;
    writer
        .write_image_data(&data)
        .map_err(|e| png_error(path, e))?;
    writer.finish().map_err(|e| png_error(path, e))?;
    Ok(())
}

/// Writes depth as raw little-endian `f32` metres, row-major (0 = invalid).
pub fn write_f32(frame: &DepthFrame, path: &Path) -> Result<(), CliError> {
    let mut out = create(path)?;
    for d in &frame.depth {
        out.write_all(&d.to_le_bytes())?;
    }
    out.flush()?;
    Ok(())
}

/// Back-projects a frame and writes the world points as a binary PLY with each point's label.
/// Returns the number of points.
pub fn write_ply(
    frame: &DepthFrame,
    projector: &DepthProjector,
    path: &Path,
) -> Result<usize, CliError> {
    let mut cloud = PointCloud::default();
    projector.project(&frame.depth, &mut cloud)?;
    let mut out = create(path)?;
    write!(
        out,
        "ply\nformat binary_little_endian 1.0\ncomment reflex virtual camera, world frame, metres\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
         property ushort label\nend_header\n",
        cloud.len()
    )?;
    for (p, &pixel) in cloud.points.iter().zip(&cloud.pixels) {
        for c in p {
            out.write_all(&c.to_le_bytes())?;
        }
        out.write_all(&frame.labels[pixel as usize].to_le_bytes())?;
    }
    out.flush()?;
    Ok(cloud.len())
}
