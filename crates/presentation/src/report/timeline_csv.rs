//! `timeline.csv`: the controller's per-step series behind `timeline.png`, one row per step.
//!
//! Columns: `t_s` (time, seconds, rounded to the time step), `state`, `speed_scale` (0 to 1),
//! `true_distance_m` (ground truth, nearest obstacle present), `measured_distance_m`,
//! `threshold_m` (clearance + `S_p` of the nearest tracked obstacle). An empty cell is a value
//! that does not exist at that step (no obstacle present, none measured).

use std::io::Write;
use std::path::Path;

use reflex_sim::simulation::TimelineRow;

use super::schema::round_to_step;
use crate::error::CliError;

/// The header line.
pub const HEADER: &str = "t_s,state,speed_scale,true_distance_m,measured_distance_m,threshold_m";

/// Writes the rows as CSV (see the module docs).
pub fn write(rows: &[TimelineRow], time_step: f64, path: &Path) -> Result<(), CliError> {
    let file = std::fs::File::create(path).map_err(|e| {
        CliError::Output(std::io::Error::new(
            e.kind(),
            format!("{}: {e}", path.display()),
        ))
    })?;
    let mut out = std::io::BufWriter::new(file);
    write_to(rows, time_step, &mut out)?;
    out.flush()?;
    Ok(())
}

fn cell(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => format!("{v}"),
        _ => String::new(),
    }
}

/// Writes the CSV text to `out`.
pub fn write_to(rows: &[TimelineRow], time_step: f64, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{HEADER}")?;
    for r in rows {
        writeln!(
            out,
            "{},{},{},{},{},{}",
            round_to_step(r.t, time_step),
            r.state.as_str(),
            r.speed_scale,
            cell(r.true_distance),
            cell(r.measured_distance),
            cell(r.threshold)
        )?;
    }
    Ok(())
}
