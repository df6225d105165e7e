//! `timeline.png`: the controller's run as a chart drawn with plotters (bitmap backend, the
//! bundled font), encoded with the `png` crate.
//!
//! Title: scenario, seed, duration. Top panel, separation in metres against time in seconds:
//! true separation (blue), measured separation (orange) and the stop threshold clearance +
//! `S_p` (grey, dashed look by thinner line); the distance axis spans every value drawn, so
//! nothing is clipped. Bottom panel: the speed scale, 0 to 1. Behind both, bands coloured by
//! the controller's state; every state that occurs is in the legend.

use std::path::Path;

use plotters::prelude::*;
use reflex_app::control::State;
use reflex_sim::simulation::TimelineRow;

use super::font::{FAMILY, draw_error, register, write_rgb_png};
use crate::error::CliError;

/// Image size, pixels.
pub const WIDTH: u32 = 1200;
pub const HEIGHT: u32 = 720;

const TRUE: RGBColor = RGBColor(30, 80, 220);
const MEASURED: RGBColor = RGBColor(240, 140, 20);
const THRESHOLD: RGBColor = RGBColor(110, 110, 110);
const SPEED: RGBColor = RGBColor(30, 150, 60);

/// The band colour of a state.
fn state_colour(s: State) -> RGBColor {
    match s {
        State::Stopping | State::Fault => RGBColor(255, 170, 170),
        s if s.moves() => RGBColor(205, 240, 205),
        _ => RGBColor(255, 225, 160),
    }
}

/// Contiguous runs of one value: `(start time, end time, value)`.
fn state_runs(rows: &[TimelineRow], dt: f64) -> Vec<(f64, f64, State)> {
    let mut runs: Vec<(f64, f64, State)> = Vec::new();
    for r in rows {
        match runs.last_mut() {
            Some(last) if last.2 == r.state => last.1 = r.t + dt,
            _ => runs.push((r.t, r.t + dt, r.state)),
        }
    }
    runs
}

/// Pieces of a series where it has values (a missing value breaks the line).
fn segments(
    rows: &[TimelineRow],
    value: impl Fn(&TimelineRow) -> Option<f64>,
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for r in rows {
        match value(r).filter(|v| v.is_finite()) {
            Some(v) => out.last_mut().expect("one").push((r.t, v)),
            None if !out.last().expect("one").is_empty() => out.push(Vec::new()),
            None => {}
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// Writes the chart (see the module docs) for a run of `title` with step `dt`.
pub fn write_timeline_png(
    rows: &[TimelineRow],
    title: &str,
    dt: f64,
    path: &Path,
) -> Result<(), CliError> {
    register();
    let mut rgb = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    draw(rows, title, dt, &mut rgb).map_err(draw_error(&path.display().to_string()))?;
    write_rgb_png(&rgb, WIDTH, HEIGHT, path)
}

/// A line of the top panel: legend name, colour, value per row.
type Series = (&'static str, RGBColor, fn(&TimelineRow) -> Option<f64>);

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw(rows: &[TimelineRow], title: &str, dt: f64, rgb: &mut [u8]) -> DrawResult {
    let root = BitMapBackend::with_buffer(rgb, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FAMILY, 24).into_font().style(FontStyle::Bold))?;
    let (upper, lower) = root.split_vertically((HEIGHT as f64 * 0.62) as u32);
    let t_end = rows.last().map_or(1.0, |r| r.t + dt).max(dt.max(1e-3));
    let series: [Series; 3] = [
        ("true separation (ground truth)", TRUE, |r| r.true_distance),
        ("measured separation", MEASURED, |r| r.measured_distance),
        ("stop threshold: clearance + S_p", THRESHOLD, |r| {
            r.threshold
        }),
    ];
    let y_max = rows
        .iter()
        .flat_map(|r| [r.true_distance, r.measured_distance, r.threshold])
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.1f64, f64::max)
        * 1.05;
    let runs = state_runs(rows, dt);
    let label_font = (FAMILY, 16).into_font();
    let tick_font = (FAMILY, 14).into_font();

    let mut top = ChartBuilder::on(&upper)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..t_end, 0f64..y_max)?;
    top.configure_mesh()
        .x_desc("time (s)")
        .y_desc("separation (m)")
        .axis_desc_style(label_font.clone())
        .label_style(tick_font.clone())
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    top.draw_series(runs.iter().map(|&(a, b, s)| {
        Rectangle::new([(a, 0.0), (b, y_max)], state_colour(s).mix(0.55).filled())
    }))?;
    for (name, colour, value) in series {
        let width = if colour == THRESHOLD { 1 } else { 2 };
        top.draw_series(
            segments(rows, value)
                .into_iter()
                .map(move |s| PathElement::new(s, colour.stroke_width(width))),
        )?
        .label(name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], colour.stroke_width(3)));
    }
    // The states that occur, as legend entries.
    let mut seen: Vec<State> = Vec::new();
    for &(_, _, s) in &runs {
        if !seen.contains(&s) {
            seen.push(s);
        }
    }
    for s in seen {
        let c = state_colour(s).mix(0.55);
        top.draw_series(std::iter::empty::<Rectangle<(f64, f64)>>())?
            .label(format!("state: {}", s.as_str()))
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 24, y + 6)], c.filled()));
    }
    top.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(tick_font.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;

    let (s_lo, s_hi) = rows
        .iter()
        .map(|r| r.speed_scale)
        .filter(|v| v.is_finite())
        .fold((0.0f64, 1.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let mut bottom = ChartBuilder::on(&lower)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..t_end, s_lo..s_hi * 1.02)?;
    bottom
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("speed scale (0 to 1)")
        .axis_desc_style(label_font)
        .label_style(tick_font.clone())
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    bottom.draw_series(runs.iter().map(|&(a, b, s)| {
        Rectangle::new(
            [(a, s_lo), (b, s_hi * 1.02)],
            state_colour(s).mix(0.55).filled(),
        )
    }))?;
    bottom
        .draw_series(
            segments(rows, |r| Some(r.speed_scale))
                .into_iter()
                .map(|s| PathElement::new(s, SPEED.stroke_width(2))),
        )?
        .label("speed scale")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], SPEED.stroke_width(3)));
    bottom
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(tick_font)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
