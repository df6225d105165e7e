//! The envelope of every JSON document `reflex` writes: a `schema` name and a `version`
//! before the document's own fields (see docs/outputs.md). A version changes when a field is
//! renamed, removed or changes meaning; added fields keep it.

use serde::Serialize;

/// `reflex run --json` and `summary.json`.
pub const RUN_SUMMARY: &str = "reflex.run.summary";
/// `reflex inspect --json`.
pub const INSPECT: &str = "reflex.inspect";
/// `reflex process --json`.
pub const PROCESS: &str = "reflex.process";
/// `reflex plan --json`.
pub const PLAN: &str = "reflex.plan";
/// `reflex bench --json`.
pub const BENCH: &str = "reflex.bench";
/// `reflex bench --planning --json`.
pub const BENCH_PLANNING: &str = "reflex.bench.planning";

/// `reflex bench --latency --json`.
pub const BENCH_LATENCY: &str = "reflex.bench.latency";

/// The version of every schema above (they move together while the project is young).
pub const VERSION: u32 = 1;

/// A document: `{"schema": NAME, "version": N, ...the body's fields}`.
#[derive(Debug, Serialize)]
pub struct Document<'a, T: Serialize> {
    pub schema: &'static str,
    pub version: u32,
    #[serde(flatten)]
    pub body: &'a T,
}

impl<'a, T: Serialize> Document<'a, T> {
    pub fn new(schema: &'static str, body: &'a T) -> Self {
        Self {
            schema,
            version: VERSION,
            body,
        }
    }

    /// Pretty JSON with a final newline.
    pub fn to_pretty(&self) -> Result<String, serde_json::Error> {
        let mut text = serde_json::to_string_pretty(self)?;
        text.push('\n');
        Ok(text)
    }

    /// Writes [`to_pretty`](Self::to_pretty)'s text to `out` (the `--json` of a command).
    pub fn write_pretty(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        out.write_all(self.to_pretty().map_err(std::io::Error::from)?.as_bytes())
    }

    /// One line of JSON with a final newline.
    pub fn to_line(&self) -> Result<String, serde_json::Error> {
        let mut text = serde_json::to_string(self)?;
        text.push('\n');
        Ok(text)
    }
}

/// A time rounded to a multiple of the time step `dt` (seconds): `431 * 0.01` is written
/// `4.31`, not `4.3100000000000005`. The step count is rounded, then divided by the steps per
/// second when that is a whole number (the usual case), which gives the nearest double to the
/// decimal time.
pub fn round_to_step(t: f64, dt: f64) -> f64 {
    if !(t.is_finite() && dt.is_finite() && dt > 0.0) {
        return t;
    }
    let steps = (t / dt).round();
    let per_second = 1.0 / dt;
    if (per_second - per_second.round()).abs() < 1e-9 && per_second.round() >= 1.0 {
        steps / per_second.round()
    } else {
        // A step that does not divide a second: round to nanoseconds instead.
        ((steps * dt) * 1e9).round() / 1e9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_round_to_the_step_and_print_short() {
        assert_eq!(format!("{}", round_to_step(431.0 * 0.01, 0.01)), "4.31");
        assert_eq!(
            format!("{}", round_to_step(4.3100000000000005, 0.01)),
            "4.31"
        );
        assert_eq!(format!("{}", round_to_step(0.1 + 0.2, 0.05)), "0.3");
        assert_eq!(round_to_step(1.234, 0.003), 1.233);
        assert!(round_to_step(f64::NAN, 0.01).is_nan());
    }

    #[test]
    fn a_document_puts_schema_and_version_first() {
        #[derive(Serialize)]
        struct Body {
            a: u32,
        }
        let text = Document::new(PLAN, &Body { a: 7 }).to_line().unwrap();
        assert_eq!(text, "{\"schema\":\"reflex.plan\",\"version\":1,\"a\":7}\n");
    }
}
