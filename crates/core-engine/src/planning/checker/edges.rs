//! Edges and paths: the steps by the motion radii, visited in bisection order.

use crate::planning::budget::Deadline;

use super::Checker;

/// Visits `1..=n` coarse to fine (the end, then midpoints of ever smaller intervals); stops at
/// the first `false`.
pub(super) fn bisection_order(n: usize, mut f: impl FnMut(usize) -> bool) -> bool {
    if !f(n) {
        return false;
    }
    let mut stride = n.next_power_of_two();
    while stride > 1 {
        let half = stride / 2;
        let mut i = half;
        while i < n {
            if !f(i) {
                return false;
            }
            i += stride;
        }
        stride = half;
    }
    true
}

impl Checker {
    /// Whether the straight joint-space edge `a -> b` is valid: every step (see the module
    /// docs) passes [`Checker::valid`] (`exact = false`, with the edge resolution) or
    /// [`Checker::valid_exact`] (`exact = true`, with the validation resolution). The end
    /// `a` is assumed checked; `b` is checked.
    pub fn edge_valid(&mut self, a: &[f64], b: &[f64], exact: bool) -> bool {
        let delta = if exact {
            self.config.validation_resolution
        } else {
            self.config.edge_resolution
        };
        let steps = ((self.travel(a, b) / delta).ceil() as usize).max(1);
        let mut q = std::mem::take(&mut self.at.q_tmp);
        let ok = bisection_order(steps, |i| {
            let t = i as f64 / steps as f64;
            for ((qk, x), y) in q.iter_mut().zip(a).zip(b) {
                *qk = x + (y - x) * t;
            }
            if i == steps {
                q.copy_from_slice(b);
            }
            if exact {
                self.valid_exact(&q)
            } else {
                self.valid(&q)
            }
        });
        self.at.q_tmp = q;
        ok
    }

    /// Whether every edge of `path` passes the exact check at the validation resolution
    /// (the first waypoint included).
    pub fn path_valid_exact(&mut self, path: &[Vec<f64>]) -> bool {
        self.path_valid_exact_until(path, None) == Some(true)
    }

    /// [`Checker::path_valid_exact`] that gives up (`None`) once `deadline` is spent,
    /// checked between edges.
    pub fn path_valid_exact_until(
        &mut self,
        path: &[Vec<f64>],
        deadline: Option<&Deadline>,
    ) -> Option<bool> {
        let Some(first) = path.first() else {
            return Some(false);
        };
        if !self.valid_exact(first) {
            return Some(false);
        }
        for w in path.windows(2) {
            if deadline.is_some_and(|d| d.passed(self.checks)) {
                return None;
            }
            if !self.edge_valid(&w[0], &w[1], true) {
                return Some(false);
            }
        }
        Some(true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    pub(super) fn bisection_order_visits_each_step_once() {
        for n in 1..70 {
            let mut seen = vec![0; n + 1];
            assert!(bisection_order(n, |i| {
                seen[i] += 1;
                true
            }));
            assert_eq!(seen[0], 0);
            assert!(seen[1..].iter().all(|&c| c == 1), "n {n}: {seen:?}");
        }
        let mut calls = 0;
        assert!(!bisection_order(16, |i| {
            calls += 1;
            i != 8
        }));
        assert_eq!(calls, 2, "the end first, then the middle");
    }
}
