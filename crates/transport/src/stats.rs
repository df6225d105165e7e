//! Latency from a frame's publication to the command that used it (wall clock, for
//! diagnostics and the benchmark; never for decisions), and durations of one stage.

use std::collections::VecDeque;

/// Frames waiting for a command, and the latencies measured.
#[derive(Debug, Clone, Default)]
pub struct Latency {
    pending: Vec<u64>,
    /// `(publication, duration)`, ns (publication 0: a duration of its own).
    samples_ns: VecDeque<(u64, u64)>,
}

/// Kept samples at most (the oldest go first).
const MAX_SAMPLES: usize = 1 << 16;

impl Latency {
    /// A frame published at `sent_ns` went into the controller.
    pub fn pending(&mut self, sent_ns: u64) {
        if sent_ns > 0 {
            self.pending.push(sent_ns);
        }
    }

    /// A command published at `sent_ns` used the pending frames.
    pub fn used(&mut self, sent_ns: u64) {
        for k in 0..self.pending.len() {
            let p = self.pending[k];
            self.keep(p, sent_ns.saturating_sub(p));
        }
        self.pending.clear();
    }

    /// One measured duration, ns.
    pub fn push(&mut self, ns: u64) {
        self.keep(0, ns);
    }

    fn keep(&mut self, sent_ns: u64, ns: u64) {
        if self.samples_ns.len() == MAX_SAMPLES {
            self.samples_ns.pop_front();
        }
        self.samples_ns.push_back((sent_ns, ns));
    }

    /// The samples, ns, oldest first.
    pub fn samples_ns(&self) -> Vec<u64> {
        self.samples_ns.iter().map(|s| s.1).collect()
    }

    /// `{count, median, p99, max}` in ms (null fields without samples).
    pub fn summary_ms(&self) -> serde_json::Value {
        Self::summary(self.samples_ns())
    }

    /// Like [`Latency::summary_ms`], of the frames published at or after `from_ns` only
    /// (a run's steady state, without its start).
    pub fn summary_from_ms(&self, from_ns: u64) -> serde_json::Value {
        Self::summary(
            self.samples_ns
                .iter()
                .filter(|s| s.0 >= from_ns)
                .map(|s| s.1)
                .collect(),
        )
    }

    fn summary(mut s: Vec<u64>) -> serde_json::Value {
        s.sort_unstable();
        let q = |f: f64| {
            (!s.is_empty()).then(|| s[((s.len() - 1) as f64 * f).round() as usize] as f64 / 1e6)
        };
        serde_json::json!({
            "count": s.len(),
            "median": q(0.5),
            "p99": q(0.99),
            "max": q(1.0),
        })
    }
}
