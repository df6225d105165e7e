//! What the planner's self-collision test remembers of hull pairs (mesh links): per pair of
//! hulls, the axis that separated them last and the vertex that proved them close last
//! ([`crate::bounds::hull_pair`]). The configurations of an edge differ by millimetres, so
//! the last answer's certificate usually settles the next query in one pass over the
//! vertices, where GJK takes a dozen. Certificates are exact; a query they do not settle
//! goes to parry, whose answer renews them. The answers never depend on what is
//! remembered, only their cost does (up to GJK's own tolerance where parry decides).

use std::sync::Arc;

use parry3d::query::ClosestPoints;

use crate::bounds::hull_pair::{nearest_vertex, separation, vertex_reach};
use crate::bounds::segment;
use crate::bounds::{Affine32, HullBounds};
use crate::robot::RobotModel;

use crate::bounds::proxy::{Inner, PROXY_SLACK, ShapeProxy};

/// Hulls above which nothing is remembered (the tables grow with the square).
const MAX_HULLS: usize = 128;

/// No witness.
const NONE: u32 = u32::MAX;
/// Witness flag: the vertex belongs to the first hull (tested against the second's grid).
const FIRST: u32 = 1 << 31;

/// See the module docs.
#[derive(Debug, Clone)]
pub struct HullPairs {
    /// Per shape (in the checker's proxy order): its hull's index.
    slot: Vec<Option<u32>>,
    /// Per hull: its bounds and its pose in its link's frame.
    hulls: Vec<(Arc<HullBounds>, Affine32)>,
    /// Per hull: the segment of its inner capsule (link frame), whose closest points to
    /// another's give a first candidate axis when none is remembered.
    spine: Vec<Option<([f32; 3], [f32; 3])>>,
    /// Per ordered hull pair (`first * hulls + second`): the last separating axis in the
    /// first hull's frame (zero: none) and the last witness vertex.
    axis: Vec<[f32; 3]>,
    witness: Vec<u32>,
}

impl HullPairs {
    /// The hulls of `model`'s links, in link then shape order (`proxies`: the shapes' cheap
    /// bounds in the same order).
    pub fn new(model: &RobotModel, proxies: &[ShapeProxy]) -> Self {
        let mut slot = Vec::new();
        let mut hulls = Vec::new();
        let mut spine = Vec::new();
        let shapes = model.links().iter().flat_map(|l| &l.shapes);
        for (shape, proxy) in shapes.zip(proxies) {
            slot.push(shape.hull.as_ref().map(|h| {
                hulls.push((h.clone(), Affine32::from_pose(&shape.pose)));
                spine.push(match proxy.inner {
                    Inner::Capsule(a, b, _) => Some((a, b)),
                    _ => None,
                });
                (hulls.len() - 1) as u32
            }));
        }
        let n = if hulls.len() <= MAX_HULLS {
            hulls.len() * hulls.len()
        } else {
            0
        };
        Self {
            slot,
            hulls,
            spine,
            axis: vec![[0.0; 3]; n],
            witness: vec![NONE; n],
        }
    }

    /// Whether shapes `i` and `j` are both hulls.
    #[inline]
    pub fn both(&self, i: usize, j: usize) -> bool {
        self.slot[i].is_some() && self.slot[j].is_some()
    }

    /// The hulls' world poses and their pair's table index.
    #[inline]
    fn placed(&self, i: usize, j: usize, la: &Affine32, lb: &Affine32) -> Option<Placed> {
        let (hi, hj) = (self.slot[i]? as usize, self.slot[j]? as usize);
        let key = (!self.axis.is_empty()).then(|| hi * self.hulls.len() + hj);
        Some(Placed {
            hi,
            hj,
            pa: la.compose(&self.hulls[hi].1),
            pb: lb.compose(&self.hulls[hj].1),
            key,
        })
    }

    /// Whether hull shapes `i` (of the link placed by `la`) and `j` (by `lb`) are closer
    /// than `gap`, by the remembered certificates: `Some(false)` proven apart, `Some(true)`
    /// proven close (only for `gap > 0`), `None` not settled.
    #[inline]
    pub fn certify(
        &self,
        i: usize,
        j: usize,
        la: &Affine32,
        lb: &Affine32,
        gap: f32,
    ) -> Option<bool> {
        let p = self.placed(i, j, la, lb)?;
        let key = p.key?;
        let (a, b) = (&self.hulls[p.hi].0, &self.hulls[p.hj].0);
        let apart =
            |axis: [f32; 3]| separation(&a.cloud, &p.pa, &b.cloud, &p.pb, axis) > gap + PROXY_SLACK;
        let axis = self.axis[key];
        if axis != [0.0; 3] && apart(axis) {
            return Some(false);
        }
        // The direction between the spines' closest points: nearly the separating one for
        // two elongated links side by side, whatever the configuration.
        if let (Some((a0, a1)), Some((b0, b1))) = (self.spine[p.hi], self.spine[p.hj]) {
            let (cp, cq) =
                segment::closest_points(la.apply(a0), la.apply(a1), lb.apply(b0), lb.apply(b1));
            let d = [cq[0] - cp[0], cq[1] - cp[1], cq[2] - cp[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len > 1e-6 && apart(p.pa.rotate_back(d.map(|c| c / len))) {
                return Some(false);
            }
        }
        let w = self.witness[key];
        if gap > 0.0 && w != NONE {
            let k = (w & !FIRST) as usize;
            let reach = if w & FIRST != 0 {
                vertex_reach(&b.grid, &p.pb, &a.cloud, &p.pa, k)
            } else {
                vertex_reach(&a.grid, &p.pa, &b.cloud, &p.pb, k)
            };
            if reach.is_some_and(|r| r + PROXY_SLACK <= gap) {
                return Some(true);
            }
        }
        None
    }

    /// Renews the pair's certificates from parry's answer `found` (closest points in the
    /// world) and whether it was a contact at `gap`.
    pub fn learn(
        &mut self,
        (i, j): (usize, usize),
        la: &Affine32,
        lb: &Affine32,
        found: &ClosestPoints,
        hit: bool,
        gap: f32,
    ) {
        let Some(p) = self.placed(i, j, la, lb) else {
            return;
        };
        let Some(key) = p.key else {
            return;
        };
        if let ClosestPoints::WithinMargin(p1, p2) = found {
            let d = *p2 - *p1;
            let len = d.length();
            if len > 1e-6 {
                self.axis[key] = p.pa.rotate_back([d.x / len, d.y / len, d.z / len]);
            }
        }
        if !(hit && gap > 0.0) {
            return;
        }
        let (a, b) = (&self.hulls[p.hi].0, &self.hulls[p.hj].0);
        let close = |r: f32| r + PROXY_SLACK <= gap;
        self.witness[key] = match nearest_vertex(&a.grid, &p.pa, &b.cloud, &p.pb) {
            Some((k, r)) if close(r) => k as u32,
            _ => match nearest_vertex(&b.grid, &p.pb, &a.cloud, &p.pa) {
                Some((k, r)) if close(r) => k as u32 | FIRST,
                _ => NONE,
            },
        };
    }
}

/// A hull pair placed for one query.
struct Placed {
    hi: usize,
    hj: usize,
    pa: Affine32,
    pb: Affine32,
    key: Option<usize>,
}
