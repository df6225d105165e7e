//! The 3D static filter on a k-d tree: O(N log M) per frame after an O(M log M) build.
//!
//! The tree is implicit, a bucket k-d tree: the baseline points are reordered in one flat
//! array so that every range `lo..hi` of more than [`LEAF_SIZE`] points splits at its middle
//! `mid` into `lo..mid` (coordinates `<= s`) and `mid..hi` (`>= s`) along the range's widest
//! axis, with the split `s` and axis stored at index `mid`. Every point lies in a leaf, so a
//! query walks to its leaf without distance tests on the way, and that leaf is the next
//! query's first guess (consecutive pixels are neighbours in space; a tree walk is a chain of
//! dependent cache misses). No pointers, memory reused across rebuilds, and no
//! axis-degenerate splits on flat scenes (a floor has no height to split).
//!
//! A far subtree is skipped only when the `f32` square of the query's offset from the split
//! plane, computed as in [`within`], exceeds `r2`. Rounding is monotone and the distance sum
//! is at least each of its terms, so no skipped point could have passed: the answer is the
//! brute force's, bit for bit.

use crate::error::{CoreError, Result};
use crate::sensing::PointCloud;

use super::reference::{radius_squared, within};
use super::util::{check_cloud, retain_dynamic};

/// Ranges of at most this many points are leaves, scanned linearly.
pub const LEAF_SIZE: usize = 24;

/// A k-d tree over baseline points answering "is this point within `r` of one of them".
#[derive(Debug, Clone)]
pub struct KdTree {
    radius: f32,
    r2: f32,
    points: Vec<[f32; 3]>,
    /// Split value and axis of the node whose range has its middle at this index (unused
    /// where no node does).
    nodes: Vec<(f32, u8)>,
    lo: [f32; 3],
    hi: [f32; 3],
}

impl KdTree {
    /// An empty tree (every point dynamic) for `radius` metres.
    pub fn new(radius: f32) -> Result<Self> {
        Ok(Self {
            radius,
            r2: radius_squared(radius)?,
            points: Vec::new(),
            nodes: Vec::new(),
            lo: [0.0; 3],
            hi: [0.0; 3],
        })
    }

    /// Rebuilds the tree over `baseline` (non-finite points skipped), reusing its memory.
    /// On error the tree is left empty.
    pub fn build(&mut self, baseline: &[[f32; 3]], radius: f32) -> Result<()> {
        let r2 = radius_squared(radius)?;
        self.points.clear();
        self.nodes.clear();
        self.radius = radius;
        self.r2 = r2;
        if baseline.len() > u32::MAX as usize {
            return Err(CoreError::StaticFilter(format!(
                "a baseline of {} points is too large for the k-d tree (at most {}); \
                 capture it from fewer frames",
                baseline.len(),
                u32::MAX
            )));
        }
        self.points
            .extend(baseline.iter().filter(|p| p.iter().all(|c| c.is_finite())));
        self.nodes.resize(self.points.len(), (0.0, 0));
        let (lo, hi) = bounds(&self.points);
        self.lo = lo;
        self.hi = hi;
        build_range(&mut self.points, &mut self.nodes, lo, hi);
        tracing::debug!(
            points = self.points.len(),
            radius,
            "static filter k-d tree built"
        );
        Ok(())
    }

    /// Whether `p` is within the radius of some baseline point (exactly the brute force's
    /// answer for the same baseline and radius).
    #[inline]
    pub fn is_static(&self, p: [f32; 3]) -> bool {
        self.is_static_near(p, &mut (0, 0))
    }

    /// [`is_static`](Self::is_static) that first scans `hint`, the leaf where the previous
    /// query found its match, and updates it. Only a real match answers early: the result is
    /// the same with any hint.
    #[inline]
    fn is_static_near(&self, p: [f32; 3], hint: &mut (u32, u32)) -> bool {
        let leaf = self
            .points
            .get(hint.0 as usize..hint.1 as usize)
            .unwrap_or(&[]);
        if leaf.iter().any(|&b| within(p, b, self.r2)) {
            return true;
        }
        self.walk(p, hint)
    }

    #[inline(never)]
    fn walk(&self, p: [f32; 3], hint: &mut (u32, u32)) -> bool {
        if self.points.is_empty() || !p.iter().all(|c| c.is_finite()) {
            return false;
        }
        // The bounding box is the first split: every point lies on the far side of its faces.
        for ((&c, &lo), &hi) in p.iter().zip(&self.lo).zip(&self.hi) {
            let d = if c < lo {
                c - lo
            } else if c > hi {
                c - hi
            } else {
                continue;
            };
            if d * d > self.r2 {
                return false;
            }
        }
        // Depth-first with the near side first; the depth is at most log2(M) + 1 < 64.
        let mut stack = [(0u32, 0u32); 64];
        stack[0] = (0, self.points.len() as u32);
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let (lo, hi) = (stack[top].0 as usize, stack[top].1 as usize);
            if hi - lo <= LEAF_SIZE {
                if self.points[lo..hi].iter().any(|&b| within(p, b, self.r2)) {
                    *hint = stack[top];
                    return true;
                }
                continue;
            }
            let mid = lo + (hi - lo) / 2;
            let (split, a) = self.nodes[mid];
            let d = p[a as usize] - split;
            let (near, far) = if d < 0.0 {
                ((lo, mid), (mid, hi))
            } else {
                ((mid, hi), (lo, mid))
            };
            // Both halves are non-empty: a range above LEAF_SIZE splits into two.
            if d * d <= self.r2 {
                stack[top] = (far.0 as u32, far.1 as u32);
                top += 1;
            }
            stack[top] = (near.0 as u32, near.1 as u32);
            top += 1;
        }
        false
    }

    /// Writes the dynamic points of `input` into `out` (cleared first, capacity kept), in
    /// input order with their pixels; returns how many.
    pub fn filter(&self, input: &PointCloud, out: &mut PointCloud) -> Result<usize> {
        check_cloud(input)?;
        let mut hint = (0, 0);
        Ok(retain_dynamic(input, out, |p| {
            self.is_static_near(p, &mut hint)
        }))
    }

    /// Counts the dynamic points of `input`.
    pub fn count_dynamic(&self, input: &PointCloud) -> usize {
        let mut hint = (0, 0);
        input
            .points
            .iter()
            .filter(|&&p| !self.is_static_near(p, &mut hint))
            .count()
    }

    /// The radius, metres.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Baseline points held (finite ones only).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the tree holds no baseline point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

fn bounds(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// Splits `points` at its middle along the widest axis of `lo..hi` (the range's bounds) and
/// recurses; the recursion depth is log2 of the length.
fn build_range(points: &mut [[f32; 3]], nodes: &mut [(f32, u8)], lo: [f32; 3], hi: [f32; 3]) {
    if points.len() <= LEAF_SIZE {
        return;
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let a = if extent[0] >= extent[1] && extent[0] >= extent[2] {
        0
    } else if extent[1] >= extent[2] {
        1
    } else {
        2
    };
    let mid = points.len() / 2;
    points.select_nth_unstable_by(mid, |p, q| p[a].total_cmp(&q[a]));
    let split = points[mid][a];
    // No descendant node has its middle at `mid`: the right half's ranges that start there
    // are longer than one point, so their middles lie further right.
    nodes[mid] = (split, a as u8);
    let (left, right) = points.split_at_mut(mid);
    let (left_nodes, right_nodes) = nodes.split_at_mut(mid);
    // Halving the box along the split axis is cheap and tight enough to pick the next axis.
    let mut left_hi = hi;
    left_hi[a] = split;
    let mut right_lo = lo;
    right_lo[a] = split;
    build_range(left, left_nodes, lo, left_hi);
    build_range(right, right_nodes, right_lo, hi);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filtering::reference;

    #[test]
    fn empty_tree_and_far_points_are_dynamic() {
        let mut tree = KdTree::new(0.02).unwrap();
        assert!(!tree.is_static([0.0; 3]));
        tree.build(&[[0.0; 3]], 0.02).unwrap();
        assert!(tree.is_static([0.0, 0.0, 0.02]));
        assert!(!tree.is_static([0.0, 0.0, 0.0201]));
        // Enough points for inner nodes, with many ties on the split values.
        let line: Vec<[f32; 3]> = (0..100)
            .map(|i| [(i / 10) as f32 * 0.1, 0.0, 0.0])
            .collect();
        tree.build(&line, 0.02).unwrap();
        assert!(!tree.is_static([0.45, 0.0, 0.0]) && tree.is_static([0.41, 0.0, 0.0]));
        assert!(!tree.is_static([1e30, 0.0, 0.0]));
        assert!(!tree.is_static([f32::NAN, 0.0, 0.0]));
    }

    #[test]
    fn flat_dense_baseline_matches_the_oracle() {
        // A floor: every z equal, many equal x and y coordinates (ties at the splits).
        let baseline: Vec<[f32; 3]> = (0..60)
            .flat_map(|i| (0..60).map(move |j| [i as f32 * 0.01, j as f32 * 0.01, 0.0]))
            .collect();
        let mut tree = KdTree::new(0.015).unwrap();
        tree.build(&baseline, 0.015).unwrap();
        assert_eq!(tree.len(), 3600);
        for i in 0..3000 {
            let t = i as f32 * 0.37;
            let p = [
                (t.sin() * 0.35 + 0.3),
                (t.cos() * 0.35 + 0.3),
                (t * 0.1).sin() * 0.03,
            ];
            assert_eq!(
                tree.is_static(p),
                reference::is_static(&baseline, 0.015 * 0.015, p),
                "{p:?}"
            );
        }
    }
}
