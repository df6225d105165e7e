//! Processing time per frame, measured against the latency budget's `T_proc`.
//!
//! A frame's processing time is the wall-clock time from the start of its
//! [`crate::Controller::push_frame`] to the end of the [`crate::Controller::tick`] that decides on it
//! (frames pushed in the same period share that tick: the first one's time counts every
//! push after it). Ticks that call the planner are kept apart (`planning_ticks`): the
//! planner runs only with the robot at rest, so it is not on the path from a frame to a stop.
//!
//! The rule for a frame over the bound: it is counted (`over_budget`) and logged (a
//! `tracing` warning on the first and every power-of-two count); with
//! [`crate::ControllerOptions::enforce_processing_bound`] the cameras of that period are
//! also refused as `stale_frame` (a protective stop until a frame within the bound arrives),
//! since the decision rested on data older than `S_p` assumes. Wall-clock time never
//! changes a decision otherwise, so a simulation stays reproducible (the simulator leaves
//! the enforcement off).
//!
//! Percentiles come from a fixed histogram (10 us bins up to 100 ms), filled without
//! allocating.

use serde::Serialize;

/// Width of one histogram bin, seconds.
const BIN: f64 = 1e-5;
/// Bins: 0 to 100 ms, and one above.
const BINS: usize = 10_000;

/// A histogram of durations (10 us bins up to 100 ms, one above), its maximum and sum.
#[derive(Debug, Clone, PartialEq)]
struct Hist {
    bins: Vec<u32>,
    samples: u64,
    max: f64,
    sum: f64,
}

impl Hist {
    fn new() -> Self {
        Self {
            bins: vec![0; BINS + 1],
            samples: 0,
            max: 0.0,
            sum: 0.0,
        }
    }

    fn record(&mut self, s: f64) {
        let bin = ((s / BIN) as usize).min(BINS);
        self.bins[bin] += 1;
        self.samples += 1;
        self.sum += s;
        self.max = self.max.max(s);
    }

    /// The upper edge of the bin holding the `q`-quantile (the maximum in the last bin).
    fn quantile(&self, q: f64) -> f64 {
        if self.samples == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.samples as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (k, &n) in self.bins.iter().enumerate() {
            seen += n as u64;
            if seen >= rank {
                return if k == BINS {
                    self.max
                } else {
                    ((k + 1) as f64 * BIN).min(self.max)
                };
            }
        }
        self.max
    }
}

/// Wall-clock processing times of the frames so far.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyStats {
    /// `T_proc`, the bound, seconds.
    pub budget: f64,
    /// Frames' pushes plus the tick: what `T_proc` bounds.
    total: Hist,
    /// The pushes alone (the perception pipeline and tracking).
    frames: Hist,
    /// The tick alone (distances, `S_p`, look-ahead, the state machine).
    tick: Hist,
    over_budget: u64,
    planning_ticks: u64,
}

/// A summary of [`LatencyStats`], seconds (percentiles: upper edge of their 10 us bin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    /// `T_proc`.
    pub budget: f64,
    /// Periods with at least one frame, measured.
    pub samples: u64,
    /// Of those, over the budget.
    pub over_budget: u64,
    /// Median of a period's processing (pushes plus tick).
    pub p50: f64,
    /// Its 99th percentile.
    pub p99: f64,
    /// Its slowest.
    pub max: f64,
    /// Its mean.
    pub mean: f64,
    /// 99th percentile of the pushes alone (pipeline, tracking).
    pub frames_p99: f64,
    /// 99th percentile of the tick alone.
    pub tick_p99: f64,
    /// Ticks that called the planner (not measured against the budget).
    pub planning_ticks: u64,
}

impl LatencyStats {
    /// Empty statistics against the bound `budget` (seconds).
    pub fn new(budget: f64) -> Self {
        Self {
            budget,
            total: Hist::new(),
            frames: Hist::new(),
            tick: Hist::new(),
            over_budget: 0,
            planning_ticks: 0,
        }
    }

    /// Records one period: its frames' pushes and its tick, seconds; true when the sum is
    /// over the budget.
    pub fn record(&mut self, frames: f64, tick: f64) -> bool {
        let (f, k) = (frames.max(0.0), tick.max(0.0));
        self.frames.record(f);
        self.tick.record(k);
        self.total.record(f + k);
        let over = f + k > self.budget;
        if over {
            self.over_budget += 1;
        }
        over
    }

    /// Counts a tick that called the planner.
    pub fn planning_tick(&mut self) {
        self.planning_ticks += 1;
    }

    /// Periods over the budget so far.
    pub fn over_budget(&self) -> u64 {
        self.over_budget
    }

    /// The `q`-quantile (0 to 1) of a period's processing, seconds; 0 without samples.
    pub fn quantile(&self, q: f64) -> f64 {
        self.total.quantile(q)
    }

    /// The summary.
    pub fn summary(&self) -> LatencySummary {
        let t = &self.total;
        LatencySummary {
            budget: self.budget,
            samples: t.samples,
            over_budget: self.over_budget,
            p50: t.quantile(0.5),
            p99: t.quantile(0.99),
            max: t.max,
            mean: if t.samples > 0 {
                t.sum / t.samples as f64
            } else {
                0.0
            },
            frames_p99: self.frames.quantile(0.99),
            tick_p99: self.tick.quantile(0.99),
            planning_ticks: self.planning_ticks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_and_overruns_of_known_samples() {
        let mut s = LatencyStats::new(0.010);
        // Periods of 1, 2, ..., 100 ms (half pushes, half tick): the 90 from 11 ms on are
        // over 10 ms.
        let mut over = 0;
        for k in 1..=100 {
            over += s.record(k as f64 * 0.5e-3, k as f64 * 0.5e-3) as u64;
        }
        assert_eq!(over, 90);
        let sum = s.summary();
        assert_eq!(sum.samples, 100);
        assert_eq!(sum.over_budget, 90);
        // The 50th of 100 is 50 ms; bins are 10 us wide (upper edge).
        assert!((sum.p50 - 0.050).abs() <= 1.1e-5, "{}", sum.p50);
        assert!((sum.p99 - 0.099).abs() <= 1.1e-5, "{}", sum.p99);
        assert_eq!(sum.max, 0.1);
        assert!((sum.mean - 0.0505).abs() < 1e-12);
        assert!(
            (sum.frames_p99 - 0.0495).abs() <= 1.1e-5,
            "{}",
            sum.frames_p99
        );
        assert!((sum.tick_p99 - 0.0495).abs() <= 1.1e-5, "{}", sum.tick_p99);
        // Above 100 ms the last bin reports the maximum.
        s.record(0.25, 0.25);
        assert_eq!(s.quantile(1.0), 0.5);
        assert_eq!(LatencyStats::new(0.01).quantile(0.5), 0.0);
    }
}
