//! The run's timeline as a PNG line chart, drawn straight into pixels and encoded with the
//! `png` crate (no plotting crate: plotters with its font stack is heavy to build on the
//! project's 2-core machines, and the chart needs lines only).
//!
//! Top panel, 0 to 1.5 m: true separation (blue), measured separation (orange), the stop
//! threshold clearance + `S_p` (grey). Bottom panel, 0 to 1: the robot's speed scale (green).
//! Vertical lines mark state changes: red into `stopping` or `fault`, green back into motion,
//! light grey any other. Grid lines every 0.25 m / 0.25 and every second.

use std::path::Path;

use reflex_app::control::State;
use reflex_sim::simulation::TimelineRow;

use crate::error::CliError;

const W: usize = 1200;
const H: usize = 600;
const TOP: (usize, usize) = (10, 390);
const BOTTOM: (usize, usize) = (410, 590);
const LEFT: usize = 10;
const RIGHT: usize = W - 10;
const MAX_DISTANCE: f64 = 1.5;

struct Canvas {
    rgb: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < W && y < H {
            let i = (y * W + x) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn vline(&mut self, x: usize, y0: usize, y1: usize, c: [u8; 3]) {
        for y in y0..=y1 {
            self.set(x, y, c);
        }
    }

    fn hline(&mut self, y: usize, c: [u8; 3]) {
        for x in LEFT..=RIGHT {
            self.set(x, y, c);
        }
    }

    /// A thick line between two points (Bresenham, 2 px).
    fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        let (mut x, mut y) = a;
        let (dx, dy) = ((b.0 - a.0).abs(), -(b.1 - a.1).abs());
        let (sx, sy) = (
            if a.0 < b.0 { 1 } else { -1 },
            if a.1 < b.1 { 1 } else { -1 },
        );
        let mut err = dx + dy;
        loop {
            for (ox, oy) in [(0, 0), (1, 0), (0, 1)] {
                if x + ox >= 0 && y + oy >= 0 {
                    self.set((x + ox) as usize, (y + oy) as usize, c);
                }
            }
            if (x, y) == b {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
}

/// Writes the timeline chart (see the module docs).
pub fn write_timeline_png(rows: &[TimelineRow], path: &Path) -> Result<(), CliError> {
    let mut c = Canvas {
        rgb: vec![255; W * H * 3],
    };
    let t_end = rows.last().map_or(1.0, |r| r.t).max(1e-3);
    let xt = |t: f64| LEFT as f64 + (RIGHT - LEFT) as f64 * (t / t_end);
    let y_dist = |d: f64| {
        let f = (d / MAX_DISTANCE).clamp(0.0, 1.0);
        TOP.1 as f64 - (TOP.1 - TOP.0) as f64 * f
    };
    let y_scale = |s: f64| BOTTOM.1 as f64 - (BOTTOM.1 - BOTTOM.0) as f64 * s.clamp(0.0, 1.0);
    let grid = [225, 225, 225];
    for k in 0..=6 {
        c.hline(y_dist(k as f64 * 0.25) as usize, grid);
    }
    for k in 0..=4 {
        c.hline(y_scale(k as f64 * 0.25) as usize, grid);
    }
    for s in 0..=(t_end.floor() as usize) {
        let x = xt(s as f64) as usize;
        c.vline(x, TOP.0, TOP.1, grid);
        c.vline(x, BOTTOM.0, BOTTOM.1, grid);
    }
    // State changes.
    for w in rows.windows(2) {
        if w[0].state != w[1].state {
            let colour = match w[1].state {
                State::Stopping | State::Fault => [220, 30, 30],
                s if s.moves() => [30, 170, 60],
                _ => [190, 190, 190],
            };
            let x = xt(w[1].t) as usize;
            c.vline(x, TOP.0, TOP.1, colour);
            c.vline(x, BOTTOM.0, BOTTOM.1, colour);
        }
    }
    let series = |c: &mut Canvas,
                  value: &dyn Fn(&TimelineRow) -> Option<f64>,
                  y: &dyn Fn(f64) -> f64,
                  colour: [u8; 3]| {
        let mut last: Option<(i64, i64)> = None;
        for r in rows {
            match value(r) {
                Some(v) if v.is_finite() => {
                    let p = (xt(r.t) as i64, y(v) as i64);
                    if let Some(l) = last {
                        c.line(l, p, colour);
                    }
                    last = Some(p);
                }
                _ => last = None,
            }
        }
    };
    series(&mut c, &|r| r.threshold, &y_dist, [150, 150, 150]);
    series(&mut c, &|r| r.measured_distance, &y_dist, [240, 140, 20]);
    series(&mut c, &|r| r.true_distance, &y_dist, [30, 80, 220]);
    series(&mut c, &|r| Some(r.speed_scale), &y_scale, [30, 160, 60]);

    let file = std::fs::File::create(path).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), W as u32, H as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let fail = |e: png::EncodingError| {
        CliError::Output(std::io::Error::other(format!("{}: {e}", path.display())))
    };
    let mut writer = encoder.write_header().map_err(fail)?;
    writer.write_image_data(&c.rgb).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(())
}
