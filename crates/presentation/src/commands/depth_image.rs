//! Depth images on disk: colour-mapped PNG with its colour bar, 16-bit millimetre PNG, raw
//! `f32`.

use std::io::{BufWriter, Write};
use std::path::Path;

use reflex_core::sensing::DepthFrame;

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

/// Width added right of the image for the colour bar and its labels, pixels.
const BAR_PANEL: u32 = 130;
/// The smallest height of the written image (room for the bar's labels), pixels.
const MIN_HEIGHT: u32 = 240;

/// Writes a colour-mapped depth PNG: the frame on the left (near red, far blue, no depth
/// black), and on the right a colour bar with its range in metres written beside it. The
/// colours span the frame's valid depths. Returns that range (`None` when no pixel is
/// valid; the bar then says so).
pub fn write_colour_png(frame: &DepthFrame, path: &Path) -> Result<Option<(f32, f32)>, CliError> {
    let (lo, hi) = frame
        .depth
        .iter()
        .filter(|d| d.is_finite() && **d > 0.0)
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
    let range = (lo <= hi).then_some((lo, hi));
    let span = (hi - lo).max(1e-6) as f64;
    let (w, h) = (frame.width, frame.height);
    let (cw, ch) = (w + BAR_PANEL, h.max(MIN_HEIGHT));
    let mut rgb = vec![255u8; (cw * ch * 3) as usize];
    for v in 0..h {
        for u in 0..w {
            let d = frame.depth[(v * w + u) as usize];
            // Near is warm: reverse the map.
            let c = if d.is_finite() && d > 0.0 {
                colour(1.0 - (d - lo) as f64 / span)
            } else {
                [0, 0, 0]
            };
            let i = ((v * cw + u) * 3) as usize;
            rgb[i..i + 3].copy_from_slice(&c);
        }
    }
    draw_colour_bar(&mut rgb, (cw, ch), w, range)
        .map_err(crate::report::font::draw_error(&path.display().to_string()))?;
    crate::report::font::write_rgb_png(&rgb, cw, ch, path)?;
    Ok(range)
}

fn draw_colour_bar(
    rgb: &mut [u8],
    size: (u32, u32),
    left: u32,
    range: Option<(f32, f32)>,
) -> Result<(), Box<dyn std::error::Error>> {
    use crate::report::font::FAMILY;
    use plotters::prelude::*;
    crate::report::font::register();
    let root = BitMapBackend::with_buffer(rgb, size).into_drawing_area();
    let x0 = left as i32 + 14;
    let (top, bottom) = (34i32, size.1 as i32 - 40);
    let font = (FAMILY, 14).into_font();
    root.draw(&Text::new("depth (m)", (x0, 10), font.clone()))?;
    match range {
        Some((lo, hi)) => {
            for y in top..=bottom {
                let x = (y - top) as f64 / (bottom - top).max(1) as f64;
                let [r, g, b] = colour(1.0 - x);
                root.draw(&Rectangle::new(
                    [(x0, y), (x0 + 22, y + 1)],
                    RGBColor(r, g, b).filled(),
                ))?;
            }
            root.draw(&Rectangle::new([(x0, top), (x0 + 22, bottom)], BLACK))?;
            let ticks = 5;
            for k in 0..=ticks {
                let f = k as f64 / ticks as f64;
                let y = top + ((bottom - top) as f64 * f) as i32;
                let d = lo as f64 + (hi - lo) as f64 * f;
                root.draw(&PathElement::new(vec![(x0 + 22, y), (x0 + 28, y)], BLACK))?;
                root.draw(&Text::new(
                    format!("{d:.3}"),
                    (x0 + 32, y - 7),
                    font.clone(),
                ))?;
            }
        }
        None => root.draw(&Text::new("no valid depth", (x0, top), font.clone()))?,
    }
    root.draw(&Text::new(
        "black: no depth",
        (x0 - 8, size.1 as i32 - 22),
        font,
    ))?;
    root.present()?;
    Ok(())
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
