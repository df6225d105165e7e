//! Joint-space RRT-Connect (Kuffner and LaValle 2000): two trees, from the start and from the
//! goal, each extension of one followed by a greedy connection of the other.
//!
//! Deterministic for a seed: the only randomness is [`Rng`], nearest neighbours are found by a
//! linear scan in insertion order (ties keep the older node), and no hash map is iterated.
//! The metric is the Euclidean norm of `w_j * dq_j`, with `w_j` the Lipschitz radii of the edge
//! bound (a floor of 5% of the largest keeps light joints from being free), so the step size
//! reads as metres of link motion.

use super::budget::Deadline;
use super::checker::Checker;
use super::rng::Rng;

/// Parameters of the tree search.
#[derive(Debug, Clone, PartialEq)]
pub struct RrtConfig {
    /// Longest edge added by one extension, in the weighted metric (metres of link motion,
    /// default 0.6).
    pub max_step: f64,
    /// Iteration cap (one sample, one extension, one connection attempt); with a generous
    /// time budget the cap alone decides, so results are identical for a seed (default 20000).
    pub max_iterations: usize,
}

impl Default for RrtConfig {
    fn default() -> Self {
        Self {
            max_step: 0.6,
            max_iterations: 20_000,
        }
    }
}

/// How a search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchEnd {
    /// The trees met.
    Connected,
    /// The iteration cap was reached.
    IterationCap,
    /// The time budget ran out.
    Deadline,
}

/// Counters of one search.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SearchStats {
    /// Iterations run.
    pub iterations: usize,
    /// Nodes in both trees together.
    pub nodes: usize,
}

struct Tree {
    dof: usize,
    q: Vec<f64>,
    parent: Vec<u32>,
}

impl Tree {
    fn new(root: &[f64]) -> Self {
        Self {
            dof: root.len(),
            q: root.to_vec(),
            parent: vec![u32::MAX],
        }
    }
    fn len(&self) -> usize {
        self.parent.len()
    }
    fn node(&self, i: usize) -> &[f64] {
        &self.q[i * self.dof..(i + 1) * self.dof]
    }
    fn push(&mut self, q: &[f64], parent: usize) -> usize {
        self.q.extend_from_slice(q);
        self.parent.push(parent as u32);
        self.len() - 1
    }
    fn nearest(&self, target: &[f64], w: &[f64]) -> usize {
        let mut best = (f64::INFINITY, 0);
        for i in 0..self.len() {
            let d = weighted_sq(self.node(i), target, w);
            if d < best.0 {
                best = (d, i);
            }
        }
        best.1
    }
    /// Root to node `i`.
    fn path_to(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = vec![self.node(i).to_vec()];
        while self.parent[i] != u32::MAX {
            i = self.parent[i] as usize;
            out.push(self.node(i).to_vec());
        }
        out.reverse();
        out
    }
}

fn weighted_sq(a: &[f64], b: &[f64], w: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .zip(w)
        .map(|((x, y), w)| (w * (x - y)).powi(2))
        .sum()
}

#[derive(PartialEq)]
enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

struct Search<'a> {
    checker: &'a mut Checker,
    weights: Vec<f64>,
    step: f64,
    scratch: Vec<f64>,
}

impl Search<'_> {
    fn extend(&mut self, tree: &mut Tree, target: &[f64]) -> Extend {
        let near = tree.nearest(target, &self.weights);
        let from = tree.node(near).to_vec();
        let dist = weighted_sq(&from, target, &self.weights).sqrt();
        let reached = dist <= self.step;
        if reached {
            self.scratch.copy_from_slice(target);
        } else {
            let f = self.step / dist;
            for ((s, a), b) in self.scratch.iter_mut().zip(&from).zip(target) {
                *s = a + (b - a) * f;
            }
        }
        let q_new = std::mem::take(&mut self.scratch);
        let ok = self.checker.edge_valid(&from, &q_new, false);
        let out = if ok {
            let i = tree.push(&q_new, near);
            if reached {
                Extend::Reached(i)
            } else {
                Extend::Advanced(i)
            }
        } else {
            Extend::Trapped
        };
        self.scratch = q_new;
        out
    }

    fn connect(&mut self, tree: &mut Tree, target: &[f64]) -> Extend {
        loop {
            match self.extend(tree, target) {
                Extend::Advanced(_) => continue,
                other => return other,
            }
        }
    }
}

/// Searches a path from `start` to `goal` (both already valid) with samples drawn uniformly in
/// `[lower, upper]`. Returns the waypoints (start first, goal last) when the trees meet.
#[allow(clippy::too_many_arguments)]
pub fn rrt_connect(
    checker: &mut Checker,
    rng: &mut Rng,
    start: &[f64],
    goal: &[f64],
    lower: &[f64],
    upper: &[f64],
    config: &RrtConfig,
    deadline: &Deadline,
) -> (Option<Vec<Vec<f64>>>, SearchEnd, SearchStats) {
    let radii = checker.motion_radii().to_vec();
    let floor = 0.05 * radii.iter().copied().fold(0.0, f64::max);
    let weights: Vec<f64> = radii.iter().map(|r| r.max(floor).max(1e-6)).collect();
    let mut search = Search {
        checker,
        weights,
        step: config.max_step,
        scratch: vec![0.0; start.len()],
    };
    let mut a = Tree::new(start);
    let mut b = Tree::new(goal);
    // `a` grows from the start while this is false.
    let mut swapped = false;
    let mut sample = vec![0.0; start.len()];
    let mut stats = SearchStats::default();
    let mut end = SearchEnd::IterationCap;
    while stats.iterations < config.max_iterations {
        if deadline.passed(search.checker.checks) {
            end = SearchEnd::Deadline;
            break;
        }
        stats.iterations += 1;
        for ((s, lo), hi) in sample.iter_mut().zip(lower).zip(upper) {
            *s = rng.uniform(*lo, *hi);
        }
        let new = match search.extend(&mut a, &sample) {
            Extend::Trapped => None,
            Extend::Advanced(i) | Extend::Reached(i) => Some(i),
        };
        if let Some(i) = new {
            let q = a.node(i).to_vec();
            if let Extend::Reached(j) = search.connect(&mut b, &q) {
                let mut from_a = a.path_to(i);
                let mut from_b = b.path_to(j);
                from_b.pop(); // the shared configuration
                from_b.reverse();
                from_a.extend(from_b);
                if swapped {
                    from_a.reverse();
                }
                stats.nodes = a.len() + b.len();
                return (Some(from_a), SearchEnd::Connected, stats);
            }
        }
        std::mem::swap(&mut a, &mut b);
        swapped = !swapped;
    }
    stats.nodes = a.len() + b.len();
    (None, end, stats)
}
