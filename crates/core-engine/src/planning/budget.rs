//! How much a query may spend: wall-clock time for production, a count of configuration
//! checks for tests and reproducible runs.
//!
//! A time budget makes the answer depend on the machine: a slow machine stops the search
//! earlier than a fast one. A check budget stops after the same work everywhere, so a query
//! and its seed give the same answer (or the same failure) on every machine; tests use it,
//! and speed is measured by the benchmarks, never asserted.

use std::time::{Duration, Instant};

/// A query's budget.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Budget {
    /// Wall-clock time from the call, everything included (production).
    Time(Duration),
    /// Configuration checks, planning and exact validation together (the same answer on
    /// every machine).
    Checks(u64),
    /// Whichever of the two is spent first: a check cap for the answer, a wall-clock net
    /// for a machine that is too slow (then the answer can depend on it).
    Either {
        /// Wall-clock time from the call.
        time: Duration,
        /// Configuration checks.
        checks: u64,
    },
}

impl From<Duration> for Budget {
    fn from(d: Duration) -> Self {
        Budget::Time(d)
    }
}

impl std::fmt::Display for Budget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Budget::Time(d) => write!(f, "time budget of {:.1} ms", d.as_secs_f64() * 1e3),
            Budget::Checks(n) => write!(f, "budget of {n} configuration checks"),
            Budget::Either { time, checks } => write!(
                f,
                "budget of {checks} configuration checks or {:.1} ms",
                time.as_secs_f64() * 1e3
            ),
        }
    }
}

/// A budget started: when it is spent.
#[derive(Debug, Clone, Copy)]
pub struct Deadline {
    at: Option<Instant>,
    checks: Option<u64>,
}

impl Deadline {
    /// `budget` from `start`.
    pub fn new(budget: Budget, start: Instant) -> Self {
        match budget {
            Budget::Time(d) => Self {
                // A budget too long to add is no limit.
                at: start.checked_add(d),
                checks: None,
            },
            Budget::Checks(n) => Self {
                at: None,
                checks: Some(n),
            },
            Budget::Either { time, checks } => Self {
                at: start.checked_add(time),
                checks: Some(checks),
            },
        }
    }

    /// Whether the budget is spent after `checks` configuration checks.
    #[inline]
    pub fn passed(&self, checks: u64) -> bool {
        self.checks.is_some_and(|limit| checks >= limit)
            || self.at.is_some_and(|t| Instant::now() >= t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_check_budget_is_spent_by_checks_and_never_by_time() {
        let d = Deadline::new(Budget::Checks(10), Instant::now());
        assert!(!d.passed(9));
        assert!(d.passed(10));
        let t = Deadline::new(Budget::Time(Duration::ZERO), Instant::now());
        assert!(t.passed(0), "a zero time budget is spent at once");
        let long = Deadline::new(Budget::Time(Duration::MAX), Instant::now());
        assert!(
            !long.passed(u64::MAX),
            "an unrepresentable deadline is no limit"
        );
        let either = Budget::Either {
            time: Duration::MAX,
            checks: 5,
        };
        let e = Deadline::new(either, Instant::now());
        assert!(!e.passed(4) && e.passed(5), "the checks end it");
        let clock = Budget::Either {
            time: Duration::ZERO,
            checks: u64::MAX,
        };
        assert!(
            Deadline::new(clock, Instant::now()).passed(0),
            "the clock ends it"
        );
        assert_eq!(
            Budget::from(Duration::from_millis(50)).to_string(),
            "time budget of 50.0 ms"
        );
        assert_eq!(
            Budget::Checks(300).to_string(),
            "budget of 300 configuration checks"
        );
    }
}
