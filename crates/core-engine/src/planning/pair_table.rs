//! Precomputed answers for link pairs whose relative pose depends on at most two joints
//! (upper arm and forearm across the elbow and the forearm roll; forearm and flange across
//! the wrist), and for a link moved by at most two joints against a static scene box (the
//! shoulder and the upper arm against the floor or the table under the robot): the planning
//! test of such a pair becomes one table read in most configurations.
//!
//! The table covers the two joints' sampling bounds with a grid of cells. A cell is
//! `Free` when the cheap `f32` bounds at its centre are apart by the gap plus the most any
//! point of either link can move within the cell (the motion radii times the half widths),
//! `Hit` when the parts known to lie inside the shapes are closer than the gap less that
//! motion, and `Unknown` otherwise (the test runs as without a table). The cells are proven
//! by a quadtree, coarse cells first, so the proofs cost in proportion to the contour of
//! the contact region, not to the number of cells.

use std::sync::Arc;

use super::fast_fk::{Affine32, FastFk};
use crate::bounds::proxy::{ShapeProxy, WorldProxy, apart, surely_within_moved};

/// Cells along each joint (a power of two keeps the quadtree's halves whole).
const CELLS: usize = 256;

/// Most proof nodes of a self pair's table; cells not reached stay `Unknown` (bounds the
/// planner's construction time).
pub const MAX_NODES: usize = 40_000;

/// A cell's answer, two bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Cell {
    /// Not settled: run the pair's test.
    Unknown = 0,
    /// Farther apart than the gap everywhere in the cell.
    Free = 1,
    /// Closer than the gap everywhere in the cell.
    Hit = 2,
}

/// The table of one link pair (see the module docs).
#[derive(Debug, Clone)]
pub struct PairTable {
    /// The joint slots (positions in `q`) and the cells along each (`dims[1]` is 1 for a
    /// pair moved by one joint).
    slots: [usize; 2],
    dims: [usize; 2],
    lower: [f64; 2],
    inv_step: [f64; 2],
    /// Two bits per cell, row-major (first slot fastest).
    bits: Arc<[u8]>,
    /// Proof nodes its construction visited.
    nodes: usize,
}

/// What the proofs need: the chain, the links' shapes' cheap bounds, the relative motion
/// radius of each slot and the gap.
pub struct TableInputs<'a> {
    /// `f32` forward kinematics of the robot.
    pub fk: &'a FastFk,
    /// The link and its shapes' bounds (link frame).
    pub link: (usize, &'a [ShapeProxy]),
    /// What it is tested against.
    pub partner: Partner<'a>,
    /// Per slot: how far any point of either link moves relative to the other per radian
    /// (or metre) of that slot.
    pub radii: &'a [f64],
    /// The slots that move one link relative to the other (one or two).
    pub slots: &'a [usize],
    /// Sampling bounds of every slot.
    pub bounds: &'a (Vec<f64>, Vec<f64>),
    /// The planning test's gap (metres).
    pub gap: f32,
    /// A finer proof for what the cheap bounds leave open (mesh hulls against a box), given
    /// the link poses at a cell's centre and the most any point of the link moves within
    /// the cell: `Free` or `Hit` for the whole cell, else `Unknown`.
    pub refine: Option<&'a Refine<'a>>,
    /// Most proof nodes (cells not reached stay `Unknown`; bounds the construction time).
    pub max_nodes: usize,
}

/// A table's finer proof (see [`TableInputs::refine`]).
pub type Refine<'a> = dyn Fn(&[Affine32], f32) -> Cell + 'a;

/// The other side of a table's pair.
#[derive(Debug, Clone, Copy)]
pub enum Partner<'a> {
    /// Another link and its shapes' bounds (link frame).
    Link(usize, &'a [ShapeProxy]),
    /// Shapes that never move (a static scene box), placed in the world.
    Fixed(&'a [WorldProxy]),
}

impl PairTable {
    /// Proves the table's cells; `None` when the pair does not qualify (no or more than two
    /// slots, unbounded slots, no shapes).
    pub fn build(inputs: &TableInputs<'_>) -> Option<Self> {
        let TableInputs {
            fk,
            link: (a, pa),
            partner,
            radii,
            slots,
            bounds: (lower, upper),
            gap,
            refine,
            max_nodes,
        } = *inputs;
        let partner_len = match partner {
            Partner::Link(_, pb) => pb.len(),
            Partner::Fixed(wb) => wb.len(),
        };
        if slots.is_empty() || slots.len() > 2 || pa.is_empty() || partner_len == 0 {
            return None;
        }
        let finite = |s: usize| lower[s].is_finite() && upper[s].is_finite() && upper[s] > lower[s];
        if !slots.iter().all(|&s| finite(s)) {
            return None;
        }
        let slot = |k: usize| slots[k.min(slots.len() - 1)];
        let dims = [CELLS, if slots.len() == 2 { CELLS } else { 1 }];
        let step = |k: usize| (upper[slot(k)] - lower[slot(k)]) / dims[k] as f64;
        let mut table = Self {
            slots: [slot(0), slot(1)],
            dims,
            lower: [lower[slot(0)], lower[slot(1)]],
            inv_step: [1.0 / step(0), 1.0 / step(1)],
            bits: Arc::from(vec![0u8; (dims[0] * dims[1]).div_ceil(4)]),
            nodes: 0,
        };
        let mut bits = vec![0u8; (dims[0] * dims[1]).div_ceil(4)];
        // Other slots at their middle (they move both links rigidly).
        let mut q: Vec<f64> = lower
            .iter()
            .zip(upper)
            .map(|(l, u)| 0.5 * (l + u))
            .collect();
        let mut poses = vec![Affine32::IDENTITY; fk.link_count()];
        let mut wa = vec![WorldProxy::default(); pa.len()];
        let mut wb = match partner {
            Partner::Link(_, pb) => vec![WorldProxy::default(); pb.len()],
            Partner::Fixed(wb) => wb.to_vec(),
        };
        // Cell ranges [i0, i1) x [j0, j1), coarse first.
        let mut stack = vec![([0usize, 0usize], dims)];
        let mut nodes = 0;
        while let Some((start, end)) = stack.pop() {
            nodes += 1;
            if nodes > max_nodes {
                break;
            }
            let mut slack = 0.0f64;
            for k in 0..slots.len() {
                let (lo, hi) = (
                    table.lower[k] + start[k] as f64 * step(k),
                    table.lower[k] + end[k] as f64 * step(k),
                );
                q[slots[k]] = 0.5 * (lo + hi);
                // A hair wider than the cell: a lookup may round a value on a cell border
                // into its neighbour.
                slack += (0.5 * (hi - lo) * (1.0 + 1e-9) + 1e-12) * radii[slots[k]];
            }
            if !fk.poses(&q, &mut poses) {
                return None;
            }
            for (w, p) in wa.iter_mut().zip(pa) {
                *w = p.place(&poses[a]);
            }
            if let Partner::Link(b, pb) = partner {
                for (w, p) in wb.iter_mut().zip(pb) {
                    *w = p.place(&poses[b]);
                }
            }
            let slack = slack as f32;
            let answer = if wa
                .iter()
                .all(|x| wb.iter().all(|y| apart(x, y, gap + slack)))
            {
                Cell::Free
            } else if wa
                .iter()
                .any(|x| wb.iter().any(|y| surely_within_moved(x, y, gap, slack)))
            {
                Cell::Hit
            } else if let Some(refine) = refine {
                refine(&poses, slack)
            } else {
                Cell::Unknown
            };
            let size = [end[0] - start[0], end[1] - start[1]];
            if answer != Cell::Unknown {
                for j in start[1]..end[1] {
                    for i in start[0]..end[0] {
                        let c = i + dims[0] * j;
                        bits[c / 4] |= (answer as u8) << (2 * (c % 4));
                    }
                }
            } else if size[0] > 1 || size[1] > 1 {
                // Halve the side that moves the links more.
                let moved = |k: usize| size[k] as f64 * step(k) * radii[slot(k)];
                let k = if size[1] > 1 && (size[0] == 1 || moved(1) > moved(0)) {
                    1
                } else {
                    0
                };
                let mid = start[k] + size[k] / 2;
                let mut left_end = end;
                left_end[k] = mid;
                let mut right_start = start;
                right_start[k] = mid;
                stack.push((right_start, end));
                stack.push((start, left_end));
            }
        }
        table.bits = Arc::from(bits);
        table.nodes = nodes.min(max_nodes);
        Some(table)
    }

    /// Proof nodes its construction visited (at most [`TableInputs::max_nodes`]).
    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// The answer for configuration `q` (`Unknown` outside the table's bounds, for a
    /// non-finite value or a `q` too short).
    #[inline]
    pub fn lookup(&self, q: &[f64]) -> Cell {
        let (Some(&u), Some(&v)) = (q.get(self.slots[0]), q.get(self.slots[1])) else {
            return Cell::Unknown;
        };
        let x = (u - self.lower[0]) * self.inv_step[0];
        let y = (v - self.lower[1]) * self.inv_step[1];
        // Also false for NaN.
        if !(x >= 0.0 && x < self.dims[0] as f64 && y >= 0.0 && y < self.dims[1] as f64) {
            return Cell::Unknown;
        }
        let c = x as usize + self.dims[0] * (y as usize);
        match (self.bits[c / 4] >> (2 * (c % 4))) & 3 {
            1 => Cell::Free,
            2 => Cell::Hit,
            _ => Cell::Unknown,
        }
    }

    /// Shares of the cells that are free, hit and unknown (for reports and tests).
    pub fn shares(&self) -> [f64; 3] {
        let n = self.dims[0] * self.dims[1];
        let mut count = [0usize; 3];
        for c in 0..n {
            count[((self.bits[c / 4] >> (2 * (c % 4))) & 3) as usize] += 1;
        }
        [
            count[1] as f64 / n as f64,
            count[2] as f64 / n as f64,
            count[0] as f64 / n as f64,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::DisabledPairs;
    use crate::planning::test_support::{arm, round_shape_distance};
    use crate::planning::{Checker, CheckerConfig, Rng};

    /// The arm's elbow pair (upper arm and forearm: elbow and forearm roll) and wrist pair
    /// (forearm and flange: the two wrist joints) get tables that settle most cells, and
    /// every settled answer agrees with the exact distance of the shapes (an f64 oracle),
    /// at 20,000 random configurations.
    #[test]
    fn arm_tables_agree_with_the_exact_distance() {
        let model = arm();
        let config = CheckerConfig::default();
        let gap = config.edge_resolution;
        let checker =
            Checker::new(model.clone().into(), &DisabledPairs::none(), config.clone()).unwrap();
        let tables = checker.pair_tables();
        let pairs: Vec<_> = tables.iter().map(|t| t.0).collect();
        assert!(
            pairs.contains(&(2, 4)) && pairs.contains(&(4, 6)),
            "{pairs:?}"
        );
        for (pair, [free, hit, unknown]) in &tables {
            assert!((free + hit + unknown - 1.0).abs() < 1e-12);
            assert!(free + hit > 0.8, "{pair:?}: free {free} hit {hit}");
        }
        // The same tables, rebuilt, to read them directly.
        let mut rng = Rng::new(21);
        let mut poses = model.pose_buffer();
        let (mut settled, mut hits, mut total) = (0, 0, 0);
        for _ in 0..20_000 {
            let q: Vec<f64> = model
                .independent_joints()
                .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
                .collect();
            model
                .forward_kinematics_from(&config.base, &q, &mut poses)
                .unwrap();
            for ((a, b), answer) in checker.pair_table_answers(&q) {
                let links = model.links();
                let d = links[a]
                    .shapes
                    .iter()
                    .flat_map(|sa| links[b].shapes.iter().map(move |sb| (sa, sb)))
                    .map(|(sa, sb)| {
                        round_shape_distance(sa, &poses[a], sb, &poses[b])
                            .expect("the arm's pairs have an exact oracle")
                    })
                    .fold(f64::INFINITY, f64::min);
                total += 1;
                match answer {
                    Cell::Free => {
                        settled += 1;
                        assert!(d > gap, "{a}-{b} free at {q:?} but {d} m apart");
                    }
                    Cell::Hit => {
                        settled += 1;
                        hits += 1;
                        assert!(d < gap, "{a}-{b} hit at {q:?} but {d} m apart");
                    }
                    Cell::Unknown => {}
                }
            }
        }
        assert!(settled as f64 > 0.8 * total as f64, "{settled} of {total}");
        assert!(hits > 0, "random configurations fold the elbow");
        // Outside the bounds and for NaN: unknown.
        let mut q = vec![0.0; model.dof()];
        q[2] = 1e3;
        q[4] = f64::NAN;
        for (_, answer) in checker.pair_table_answers(&q) {
            assert_eq!(answer, Cell::Unknown);
        }
    }
}
