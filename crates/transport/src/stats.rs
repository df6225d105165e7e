//! Latency from a frame's publication to the command that used it (wall clock, for
//! diagnostics and the benchmark; never for decisions).

/// Frames waiting for a command, and the latencies measured.
#[derive(Debug, Clone, Default)]
pub struct Latency {
    pending: Vec<u64>,
    samples_ns: Vec<u64>,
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
        for p in self.pending.drain(..) {
            if self.samples_ns.len() == MAX_SAMPLES {
                self.samples_ns.remove(0);
            }
            self.samples_ns.push(sent_ns.saturating_sub(p));
        }
    }

    /// The samples, ns.
    pub fn samples_ns(&self) -> &[u64] {
        &self.samples_ns
    }

    /// `{count, median, p99, max}` in ms (null fields without samples).
    pub fn summary_ms(&self) -> serde_json::Value {
        let mut s = self.samples_ns.clone();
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
