//! Path shortening and smoothing, every change checked with the planning check so the path
//! stays collision-free:
//!
//! - [`prune`]: greedy, from each waypoint jump to the farthest later one it sees directly.
//! - [`shortcut`]: random shortcuts between two points anywhere on the path (not only
//!   waypoints), the classic "partial shortcut" that removes the detours of RRT.
//! - [`smooth`]: Laplacian passes, each interior waypoint pulled halfway to the midpoint of
//!   its neighbours when both new edges are valid: shorter, gentler corners, no new waypoints
//!   (each waypoint is a stop for the rest-to-rest time parameterization).
//!
//! Joint limits hold throughout: every new point is a convex combination of points within the
//! limits.

use super::budget::Deadline;

use super::checker::Checker;
use super::rng::Rng;

/// Length of a path in joint space (Euclidean, radians or metres).
pub fn path_length(path: &[Vec<f64>]) -> f64 {
    path.windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .sum()
}

/// Greedy visibility pruning.
pub fn prune(checker: &mut Checker, path: &mut Vec<Vec<f64>>) {
    if path.len() < 3 {
        return;
    }
    let mut out = vec![path[0].clone()];
    let mut i = 0;
    while i < path.len() - 1 {
        let mut j = path.len() - 1;
        while j > i + 1 && !checker.edge_valid(&path[i], &path[j], false) {
            j -= 1;
        }
        out.push(path[j].clone());
        i = j;
    }
    *path = out;
}

/// The point at arc length `s` of the path (measured in the checker's travel metric):
/// (segment index, point).
fn point_at(path: &[Vec<f64>], cumulative: &[f64], s: f64) -> (usize, Vec<f64>) {
    let seg = cumulative
        .partition_point(|&c| c <= s)
        .saturating_sub(1)
        .min(path.len() - 2);
    let len = cumulative[seg + 1] - cumulative[seg];
    let t = if len > 0.0 {
        ((s - cumulative[seg]) / len).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = path[seg]
        .iter()
        .zip(&path[seg + 1])
        .map(|(a, b)| a + (b - a) * t)
        .collect();
    (seg, q)
}

/// Consecutive failed shortcut attempts after which [`shortcut`] stops: by then the path is
/// as short as random shortcuts make it, and each further attempt costs a long edge check.
pub const MAX_MISSES: usize = 12;

/// `iterations` random shortcut attempts (stops early at `deadline`, or after
/// [`MAX_MISSES`] failures in a row).
pub fn shortcut(
    checker: &mut Checker,
    rng: &mut Rng,
    path: &mut Vec<Vec<f64>>,
    iterations: usize,
    deadline: &Deadline,
) {
    let mut misses = 0;
    for _ in 0..iterations {
        if path.len() < 3 || misses >= MAX_MISSES || deadline.passed(checker.checks) {
            return;
        }
        let mut cumulative = vec![0.0];
        for w in path.windows(2) {
            let last = *cumulative.last().unwrap_or(&0.0);
            cumulative.push(last + checker.travel(&w[0], &w[1]));
        }
        let total = *cumulative.last().unwrap_or(&0.0);
        if total <= 0.0 {
            return;
        }
        let (mut s1, mut s2) = (rng.uniform(0.0, total), rng.uniform(0.0, total));
        if s1 > s2 {
            std::mem::swap(&mut s1, &mut s2);
        }
        let (i, q1) = point_at(path, &cumulative, s1);
        let (j, q2) = point_at(path, &cumulative, s2);
        if j <= i {
            continue; // same segment: already straight
        }
        misses += 1;
        if checker.edge_valid(&q1, &q2, false) {
            misses = 0;
            let mut next = Vec::with_capacity(path.len());
            next.extend_from_slice(&path[..=i]);
            next.push(q1);
            next.push(q2);
            next.extend_from_slice(&path[j + 1..]);
            // Drop points that coincide with a neighbour (shortcut at a waypoint).
            next.dedup_by(|a, b| a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() < 1e-12));
            *path = next;
        }
    }
}

/// `passes` Laplacian smoothing passes (stops early at `deadline`).
pub fn smooth(checker: &mut Checker, path: &mut [Vec<f64>], passes: usize, deadline: &Deadline) {
    for _ in 0..passes {
        let mut changed = false;
        for i in 1..path.len().saturating_sub(1) {
            if deadline.passed(checker.checks) {
                return;
            }
            let candidate: Vec<f64> = path[i]
                .iter()
                .zip(path[i - 1].iter().zip(&path[i + 1]))
                .map(|(q, (a, b))| q + 0.5 * (0.5 * (a + b) - q))
                .collect();
            // The first edge check covers the candidate itself (an edge checks its end).
            if checker.edge_valid(&path[i - 1], &candidate, false)
                && checker.edge_valid(&candidate, &path[i + 1], false)
            {
                path[i] = candidate;
                changed = true;
            }
        }
        if !changed {
            return;
        }
    }
}
