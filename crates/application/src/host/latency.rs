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

/// Wall-clock processing times of the frames so far.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyStats {
    /// `T_proc`, the bound, seconds.
    pub budget: f64,
    hist: Vec<u32>,
    samples: u64,
    over_budget: u64,
    max: f64,
    sum: f64,
    planning_ticks: u64,
}

/// A summary of [`LatencyStats`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LatencySummary {
    /// `T_proc`, seconds.
    pub budget: f64,
    /// Periods with at least one frame, measured.
    pub samples: u64,
    /// Of those, over the budget.
    pub over_budget: u64,
    /// Median, seconds (upper edge of its 10 us bin).
    pub p50: f64,
    /// 99th percentile, seconds.
    pub p99: f64,
    /// Slowest, seconds.
    pub max: f64,
    /// Mean, seconds.
    pub mean: f64,
    /// Ticks that called the planner (not measured against the budget).
    pub planning_ticks: u64,
}

impl LatencyStats {
    /// Empty statistics against the bound `budget` (seconds).
    pub fn new(budget: f64) -> Self {
        Self {
            budget,
            hist: vec![0; BINS + 1],
            samples: 0,
            over_budget: 0,
            max: 0.0,
            sum: 0.0,
            planning_ticks: 0,
        }
    }

    /// Records one frame's processing time; true when it is over the budget.
    pub fn record(&mut self, seconds: f64) -> bool {
        let s = seconds.max(0.0);
        let bin = ((s / BIN) as usize).min(BINS);
        self.hist[bin] += 1;
        self.samples += 1;
        self.sum += s;
        self.max = self.max.max(s);
        let over = s > self.budget;
        if over {
            self.over_budget += 1;
        }
        over
    }

    /// Counts a tick that called the planner.
    pub fn planning_tick(&mut self) {
        self.planning_ticks += 1;
    }

    /// Frames over the budget so far.
    pub fn over_budget(&self) -> u64 {
        self.over_budget
    }

    /// The `q`-quantile (0 to 1), seconds: the upper edge of the bin that holds it (the
    /// maximum for the last bin); 0 without samples.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.samples == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.samples as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (k, &n) in self.hist.iter().enumerate() {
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

    /// The summary.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary {
            budget: self.budget,
            samples: self.samples,
            over_budget: self.over_budget,
            p50: self.quantile(0.5),
            p99: self.quantile(0.99),
            max: self.max,
            mean: if self.samples > 0 {
                self.sum / self.samples as f64
            } else {
                0.0
            },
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
        // 1, 2, ..., 100 ms: the 90 from 11 ms on are over 10 ms.
        let mut over = 0;
        for k in 1..=100 {
            over += s.record(k as f64 * 1e-3) as u64;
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
        // Above 100 ms the last bin reports the maximum.
        s.record(0.5);
        assert_eq!(s.quantile(1.0), 0.5);
        assert_eq!(LatencyStats::new(0.01).quantile(0.5), 0.0);
    }
}
