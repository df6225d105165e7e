//! The robot against itself: pair tables, bounding spheres, the cheap shape bounds
//! ([`crate::bounds::proxy`]), the fine spheres, the hull pairs' certificates, then parry.

use parry3d::query;

use crate::bounds::proxy::{PROXY_SLACK, apart, surely_within};
use crate::bounds::segment::segment_distance;

use super::Checker;
use crate::planning::pair_table::Cell;

/// How far past the gap GJK reports closest points between two hulls, metres: their
/// direction becomes the pair's separating axis for the next queries.
pub(super) const HULL_SEARCH: f32 = 0.5;

/// What the cheap tests say of a link pair.
enum Cheap {
    /// Proven apart.
    Apart,
    /// Proven in contact.
    Hit,
    /// Not settled: the shape pairs left to the exact test (bit `ia * shapes_of_b + ib`).
    Open(u64),
}

/// Whether two sphere runs (SoA, world frame) overlap somewhere.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(super) fn runs_overlap(
    x: &[f32],
    y: &[f32],
    z: &[f32],
    r: &[f32],
    a: std::ops::Range<usize>,
    b: std::ops::Range<usize>,
) -> bool {
    for i in a {
        let (px, py, pz, pr) = (x[i], y[i], z[i], r[i]);
        let mut any = false;
        // Branch-free inner loop (vectorised), one test per sphere of `a`.
        for j in b.clone() {
            let dx = px - x[j];
            let dy = py - y[j];
            let dz = pz - z[j];
            let t = pr + r[j];
            any |= dx * dx + dy * dy + dz * dz <= t * t;
        }
        if any {
            return true;
        }
    }
    false
}

impl Checker {
    /// The planning self-collision test: the first SRDF pair whose shapes are closer than
    /// the edge resolution (each shape grown by half of it, like the spheres).
    ///
    /// Spheres alone would be too coarse here: a box covered by spheres bulges by a few
    /// centimetres, and a folded elbow brings the wrist that close to the upper arm in
    /// common poses. So: bounding spheres first, then the cheap `f32` box and capsule bounds
    /// ([`crate::bounds::proxy`]) per shape pair, then the fine spheres, and parry only for the
    /// shape pairs none of them settled.
    pub(super) fn self_spheres(&mut self) -> Option<(usize, usize)> {
        let gap = 2.0 * self.pad;
        // Two passes, the same answer: the cheap tests of every pair first (a contact they
        // prove ends the check before any exact test), then the exact tests of the pairs
        // they left open, the pair that failed last first (random configurations fail on
        // the same few pairs).
        self.at.open_pairs.clear();
        // Bounding spheres apart settle a pair (and no table would say otherwise: their
        // radii carry the padding); a first pass over every pair at once, branch-free,
        // leaves the few that come close (up to 64 pairs; beyond, every pair is visited).
        let pairs = self.pairs.plan_pairs.len();
        let near = if pairs <= 64 {
            let [x, y, z, r] = &self.at.bounding_soa;
            let mut near = 0u64;
            for (k, &(a, b)) in self.pairs.plan_pairs.iter().enumerate() {
                let d2 = (x[a] - x[b]).powi(2) + (y[a] - y[b]).powi(2) + (z[a] - z[b]).powi(2);
                near |= ((d2 <= (r[a] + r[b]) * (r[a] + r[b])) as u64) << k;
            }
            near
        } else {
            u64::MAX
        };
        for k in 0..pairs {
            if k < 64 && near & (1 << k) == 0 {
                continue;
            }
            let (a, b) = self.pairs.plan_pairs[k];
            match self.pairs.plan_tables[k]
                .as_ref()
                .map(|t| t.lookup(&self.at.q_cur))
            {
                Some(Cell::Free) => continue,
                Some(Cell::Hit) => return Some((a, b)),
                _ => {}
            }
            match self.pair_cheap(a, b, gap, true) {
                Cheap::Apart => {}
                Cheap::Hit => return Some((a, b)),
                Cheap::Open(mask) => self.at.open_pairs.push((k, mask)),
            }
        }
        if let Some(first) = self
            .at
            .open_pairs
            .iter()
            .position(|&(k, _)| k == self.at.last_failed_pair)
        {
            self.at.open_pairs.swap(0, first);
        }
        for n in 0..self.at.open_pairs.len() {
            let (k, mask) = self.at.open_pairs[n];
            let (a, b) = self.pairs.plan_pairs[k];
            if self.pair_exact(a, b, gap, mask) {
                self.at.last_failed_pair = k;
                return Some((a, b));
            }
        }
        None
    }

    /// Whether links `a` and `b` are closer than `gap` (`padded`: the planning test, spheres
    /// grown by the padding; else the exact test, `gap` 0, touching counts).
    pub(super) fn pair_collides(&mut self, a: usize, b: usize, gap: f32, padded: bool) -> bool {
        match self.pair_cheap(a, b, gap, padded) {
            Cheap::Apart => false,
            Cheap::Hit => true,
            Cheap::Open(mask) => self.pair_exact(a, b, gap, mask),
        }
    }

    /// The cheap tests of links `a` and `b` at `gap` (as [`Checker::pair_collides`]):
    /// bounding spheres, the links' capsules, the shapes' cheap bounds, the fine spheres.
    fn pair_cheap(&mut self, a: usize, b: usize, gap: f32, padded: bool) -> Cheap {
        let (Some((ca, ra)), Some((cb, rb))) = (self.bounding_world(a), self.bounding_world(b))
        else {
            return Cheap::Apart;
        };
        // The bounding radii carry the padding; for the exact test they are merely loose.
        let d2 = (ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2) + (ca[2] - cb[2]).powi(2);
        if d2 > (ra + rb) * (ra + rb) {
            return Cheap::Apart;
        }
        // The links' capsules (each holds all of its link's shapes) apart: so are the links,
        // and no shape's bounds need placing.
        if let (Some(ca), Some(cb)) = (self.pairs.link_capsule[a], self.pairs.link_capsule[b]) {
            let (la, lb) = (&self.at.pose32[a], &self.at.pose32[b]);
            let d = segment_distance(
                la.apply(ca.0),
                la.apply(ca.1),
                lb.apply(cb.0),
                lb.apply(cb.1),
            );
            if d - ca.2 - cb.2 > gap + PROXY_SLACK {
                return Cheap::Apart;
            }
        }
        // Cheap bounds per shape pair; `open` counts the pairs they could not separate.
        self.ensure_proxies(a);
        self.ensure_proxies(b);
        let (pa, pb) = (
            self.pairs.link_proxies[a].clone(),
            self.pairs.link_proxies[b].clone(),
        );
        let mut open = 0u64;
        for (ia, i) in pa.clone().enumerate() {
            for (ib, j) in pb.clone().enumerate() {
                let (wa, wb) = (&self.at.world_proxies[i], &self.at.world_proxies[j]);
                if !apart(wa, wb, gap) {
                    // Parts inside both shapes that are already this close: a contact.
                    if surely_within(wa, wb, gap) {
                        return Cheap::Hit;
                    }
                    // At most 64 shape pairs are tracked; beyond, every pair goes to parry.
                    let bit = ia * pb.len() + ib;
                    open |= if bit < 64 { 1 << bit } else { u64::MAX };
                }
            }
        }
        if open == 0 {
            return Cheap::Apart;
        }
        self.ensure_link(a);
        self.ensure_link(b);
        let radius = if padded {
            &self.fine.sphere_radius
        } else {
            &self.fine.exact_radius
        };
        if !runs_overlap(
            &self.at.wx,
            &self.at.wy,
            &self.at.wz,
            radius,
            self.fine.link_range[a].clone(),
            self.fine.link_range[b].clone(),
        ) {
            return Cheap::Apart;
        }
        Cheap::Open(open)
    }

    /// Exact parry test of a link pair: closer than `gap` (intersecting when `gap` is 0),
    /// only for the shape pairs set in `open` (bit `ia * shapes_of_b + ib`).
    pub(super) fn pair_exact(&mut self, a: usize, b: usize, gap: f32, open: u64) -> bool {
        let model = self.model.clone();
        let links = model.links();
        let nb = links[b].shapes.len();
        let (first_a, first_b) = (
            self.pairs.link_proxies[a].start,
            self.pairs.link_proxies[b].start,
        );
        for (ia, sa) in links[a].shapes.iter().enumerate() {
            for (ib, sb) in links[b].shapes.iter().enumerate() {
                let bit = ia * nb + ib;
                if bit < 64 && open & (1 << bit) == 0 {
                    continue;
                }
                let (i, j) = (first_a + ia, first_b + ib);
                let (la, lb) = (self.at.pose32[a], self.at.pose32[b]);
                // Two hulls: the certificates first (they need no `f64` poses).
                let both = self.pairs.hull_pairs.both(i, j);
                if both && let Some(answer) = self.pairs.hull_pairs.certify((i, j), &la, &lb, gap) {
                    if answer {
                        return true;
                    }
                    continue;
                }
                self.ensure_poses();
                let (pa, pb) = (
                    sa.parry_pose(&self.at.poses[a]),
                    sb.parry_pose(&self.at.poses[b]),
                );
                let hit = if both {
                    // GJK with its closest points (they renew the certificates).
                    let found = query::closest_points(
                        &pa,
                        sa.shape.as_ref(),
                        &pb,
                        sb.shape.as_ref(),
                        gap + HULL_SEARCH,
                    );
                    let hit = match &found {
                        Ok(query::ClosestPoints::Intersecting) => true,
                        Ok(query::ClosestPoints::WithinMargin(p1, p2)) => {
                            (*p2 - *p1).length() <= gap
                        }
                        Ok(query::ClosestPoints::Disjoint) => false,
                        Err(_) => true,
                    };
                    if let Ok(found) = &found {
                        self.pairs.hull_pairs.learn((i, j), &la, &lb, found);
                    }
                    hit
                } else if gap > 0.0 {
                    query::distance(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                        .map(|d| d.distance <= gap)
                        .unwrap_or(true)
                } else {
                    query::intersection_test(&pa, sa.shape.as_ref(), &pb, sb.shape.as_ref())
                        .map(|r| r.intersecting)
                        .unwrap_or(true)
                };
                if hit {
                    return true;
                }
            }
        }
        false
    }

    /// Whether links `a` and `b` are closer than `gap` by parry alone, every shape pair (the
    /// reference for the tests of the cheap bounds); `None` for a wrong-length `q`.
    pub fn pair_closer_than_exact(
        &mut self,
        q: &[f64],
        a: usize,
        b: usize,
        gap: f32,
    ) -> Option<bool> {
        if !self.update(q) {
            return None;
        }
        Some(self.pair_exact(a, b, gap, u64::MAX))
    }

    /// Whether links `a` and `b` are closer than `gap` by the checker's layered test
    /// (bounding spheres, cheap bounds, fine spheres, parry); `None` for a wrong-length `q`.
    pub fn pair_closer_than(&mut self, q: &[f64], a: usize, b: usize, gap: f32) -> Option<bool> {
        if !self.update(q) {
            return None;
        }
        Some(self.pair_collides(a, b, gap, gap > 0.0))
    }

    /// The self-collision pairs the exact test checks (SRDF and adjacent pairs removed).
    pub fn self_pairs(&self) -> &[(usize, usize)] {
        &self.pairs.sphere_pairs
    }

    /// The pairs the planning test checks: [`Checker::self_pairs`] less those proven farther
    /// apart than the edge resolution in every configuration within the joint limits.
    pub fn planning_self_pairs(&self) -> &[(usize, usize)] {
        &self.pairs.plan_pairs
    }

    /// The planning pairs with a table of precomputed answers ([`PairTable`](crate::planning::pair_table::PairTable)), each with the
    /// shares of its cells that are free, hit and unknown.
    pub fn pair_tables(&self) -> Vec<((usize, usize), [f64; 3])> {
        self.pairs
            .plan_pairs
            .iter()
            .zip(&self.pairs.plan_tables)
            .filter_map(|(&pair, t)| t.as_ref().map(|t| (pair, t.shares())))
            .collect()
    }

    /// Each table's answer at `q` (see [`Checker::pair_tables`]).
    pub fn pair_table_answers(&self, q: &[f64]) -> Vec<((usize, usize), Cell)> {
        self.pairs
            .plan_pairs
            .iter()
            .zip(&self.pairs.plan_tables)
            .filter_map(|(&pair, t)| t.as_ref().map(|t| (pair, t.lookup(q))))
            .collect()
    }

    /// The sphere-only self-collision test: the first SRDF pair whose padded spheres overlap
    /// (conservative: tested against the exact shapes).
    pub fn self_collision_spheres(&mut self, q: &[f64]) -> Option<(usize, usize)> {
        if !self.update(q) {
            return None;
        }
        for k in 0..self.pairs.sphere_pairs.len() {
            let (a, b) = self.pairs.sphere_pairs[k];
            self.ensure_link(a);
            self.ensure_link(b);
            if runs_overlap(
                &self.at.wx,
                &self.at.wy,
                &self.at.wz,
                &self.fine.sphere_radius,
                self.fine.link_range[a].clone(),
                self.fine.link_range[b].clone(),
            ) {
                return Some((a, b));
            }
        }
        None
    }

    /// The exact self-collision test: parry intersection tests for the pairs the cheap
    /// bounds and the (unpadded) spheres do not settle.
    pub(super) fn self_exact(&mut self) -> Option<(usize, usize)> {
        for k in 0..self.pairs.sphere_pairs.len() {
            let (a, b) = self.pairs.sphere_pairs[k];
            if self.pair_collides(a, b, 0.0, false) {
                return Some((a, b));
            }
        }
        None
    }
}
