//! What the planner's self-collision test does with hull pairs (mesh links) before parry:
//! the separating axis that settled the pair last ([`separation`], one pass over each
//! hull's vertices), then the boolean GJK from a point inside each hull ([`gjk_within`],
//! proofs either way). The configurations of an edge differ by millimetres, so the last
//! axis usually settles the next query; GJK settles nearly all others. Proofs are exact (up to the `f32` slack); a pair neither settles
//! goes to parry, whose closest points renew the axis. The answers never depend on what is
//! remembered, only their cost does (up to GJK's own tolerance where parry decides).

use std::sync::Arc;

use parry3d::query::ClosestPoints;

use crate::bounds::hull_pair::{
    Proof, gjk_within, gjk_within_from, segment_meets_box, separation_from,
};
use crate::bounds::segment;
use crate::bounds::{Affine32, HullCloud};
use crate::robot::{CollisionShape, RobotModel};

use crate::bounds::proxy::{Inner, PROXY_SLACK, ShapeProxy};

/// Hulls above which nothing is remembered (the tables grow with the square).
const MAX_HULLS: usize = 128;

/// See the module docs.
#[derive(Debug, Clone)]
pub struct HullPairs {
    /// Per shape (in the checker's proxy order): its hull's index.
    slot: Vec<Option<u32>>,
    /// Per hull: its vertices and its pose in its link's frame (a mesh's hull, or a box's
    /// eight corners).
    hulls: Vec<(Arc<HullCloud>, Affine32)>,
    /// Per hull: the segment of its inner capsule (link frame), whose closest points to
    /// another's give a first candidate axis when none is remembered.
    spine: Vec<Option<([f32; 3], [f32; 3])>>,
    /// Per ordered hull pair (`first * hulls + second`): the last separating axis in the
    /// first hull's frame (zero: none).
    axis: Vec<[f32; 3]>,
    /// Per ordered hull pair: the vertices of the last supports along that axis, where the
    /// next climbs start.
    support_at: Vec<(u32, u32)>,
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
            slot.push(Self::cloud_of(shape).map(|cloud| {
                hulls.push((cloud, Affine32::from_pose(&shape.pose)));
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
            support_at: vec![(0, 0); n],
        }
    }

    /// The vertices whose hull is `shape` (its frame): a mesh's hull, a box's corners;
    /// `None` for other shapes.
    fn cloud_of(shape: &CollisionShape) -> Option<Arc<HullCloud>> {
        if let Some(hull) = &shape.hull {
            return Some(Arc::new(hull.cloud.clone()));
        }
        let half = shape.shape.as_cuboid()?.half_extents;
        let corners: Vec<parry3d::math::Vec3> = (0..8)
            .map(|k| {
                let at = |a: usize, h: f32| if k >> a & 1 == 1 { h } else { -h };
                parry3d::math::Vec3::new(at(0, half.x), at(1, half.y), at(2, half.z))
            })
            .collect();
        HullCloud::of_points(&corners).map(Arc::new)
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
    /// than `gap`: `Some(false)` proven apart, `Some(true)` proven close, `None` not settled
    /// (then ask parry and [`learn`](Self::learn) from its answer).
    #[inline]
    pub fn certify(
        &mut self,
        (i, j): (usize, usize),
        la: &Affine32,
        lb: &Affine32,
        gap: f32,
    ) -> Option<bool> {
        let p = self.placed(i, j, la, lb)?;
        let (a, b) = (&*self.hulls[p.hi].0, &*self.hulls[p.hj].0);
        let mut starts = (0, 0);
        if let Some(key) = p.key {
            let axis = self.axis[key];
            let (ia, ib) = self.support_at[key];
            starts = (ia as usize, ib as usize);
            if axis != [0.0; 3] {
                let (gap_along, at) = separation_from(a, &p.pa, b, &p.pb, axis, starts);
                self.support_at[key] = (at.0 as u32, at.1 as u32);
                starts = at;
                if gap_along > gap + PROXY_SLACK {
                    return Some(false);
                }
            }
        }
        // From a point inside each: the spines' closest points (nearly the separating
        // direction for two elongated links side by side), else a vertex of each.
        let (from, to) = match (self.spine[p.hi], self.spine[p.hj]) {
            (Some((a0, a1)), Some((b0, b1))) => {
                segment::closest_points(la.apply(a0), la.apply(a1), lb.apply(b0), lb.apply(b1))
            }
            _ => (p.pa.apply(a.vertex(0)), p.pb.apply(b.vertex(0))),
        };
        let start = [to[0] - from[0], to[1] - from[1], to[2] - from[2]];
        let (proof, dir) = gjk_within_from((a, &p.pa), (b, &p.pb), start, gap, PROXY_SLACK, starts);
        if let Some(key) = p.key
            && proof == Proof::Apart
        {
            self.axis[key] = p.pa.rotate_back(dir);
        }
        match proof {
            Proof::Apart => Some(false),
            Proof::Close => Some(true),
            Proof::Open => None,
        }
    }

    /// Whether hull shape `i` (of the link placed by `la`) and a scene box are closer than
    /// `gap`: `Some(false)` proven apart, `Some(true)` proven close, `None` not settled
    /// (ask parry), `None` too when shape `i` is no hull. First the hull's extreme vertices
    /// along the box's axes (their gap to the box, the segment between them through it),
    /// then one pass over every vertex in the box's frame ([`HullCloud::box_bounds`]: a
    /// vertex near the box is a contact), then the boolean GJK. Exact up to the `f32`
    /// slack.
    #[inline]
    pub fn certify_box(&self, i: usize, la: &Affine32, boxed: &BoxView, gap: f32) -> Option<bool> {
        self.certify_box_moved(i, la, boxed, gap, 0.0)
    }

    /// [`certify_box`](Self::certify_box) for every placement of the hull within `motion`
    /// of `la` (no point of it farther): `Some(false)` apart by more than `gap` from all of
    /// them, `Some(true)` closer than `gap` in all of them (a table cell's proof).
    pub fn certify_box_moved(
        &self,
        i: usize,
        la: &Affine32,
        boxed: &BoxView,
        gap: f32,
        motion: f32,
    ) -> Option<bool> {
        let hi = self.slot[i]? as usize;
        let (hull, local) = &self.hulls[hi];
        let pa = la.compose(local);
        let BoxView {
            corners,
            pose,
            to_box,
            half,
            thin_first,
        } = boxed;
        let half = *half;
        let into_box = to_box.compose(&pa);
        // The hull's extreme vertices along each box axis, thinnest first, by climbing its
        // edge graph (a few steps): their gap to the box's faces separates a link above a
        // slab, and the segment between them lies in the hull (convex), so one that enters
        // the box (shrunk by the slack and the motion) is a contact: a long link through a
        // slab has no vertex inside it.
        let inner = half.map(|h| h - motion - PROXY_SLACK);
        for &a in thin_first {
            let r = &into_box.r;
            let axis = [r[3 * a], r[3 * a + 1], r[3 * a + 2]];
            let (_, top) = hull.support_seeded(axis);
            let (_, bottom) = hull.support_seeded(axis.map(|c| -c));
            let (top, bottom) = (into_box.apply(top), into_box.apply(bottom));
            if (bottom[a] - half[a]).max(-half[a] - top[a]) > gap + motion + PROXY_SLACK {
                return Some(false);
            }
            if inner.iter().all(|&h| h > 0.0) && segment_meets_box(top, bottom, inner) {
                return Some(true);
            }
        }
        // One pass over every vertex: a vertex near the box is a contact.
        let (lower, upper, centre) = hull.box_bounds(&into_box, half);
        if lower > gap + motion + PROXY_SLACK {
            return Some(false);
        }
        if upper < gap - motion - PROXY_SLACK {
            return Some(true);
        }
        // GJK starts along the way from the hull's middle to the box point nearest it (box
        // frame, turned into the world's; a middle inside the box gives any direction).
        let way: [f32; 3] = std::array::from_fn(|a| centre[a].clamp(-half[a], half[a]) - centre[a]);
        let start = pose.rotate(way);
        let grow = gap + motion;
        match gjk_within((&**hull, &pa), (corners, pose), start, grow, PROXY_SLACK).0 {
            Proof::Apart => Some(false),
            // Within `gap + motion` proves a contact only without motion.
            Proof::Close if motion == 0.0 => Some(true),
            _ => None,
        }
    }

    /// Renews the pair's axis from parry's answer `found` (closest points in the world).
    pub fn learn(
        &mut self,
        (i, j): (usize, usize),
        la: &Affine32,
        lb: &Affine32,
        found: &ClosestPoints,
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
    }
}

/// A scene box as [`HullPairs::certify_box`] reads it, built once with the scene.
#[derive(Debug, Clone)]
pub struct BoxView {
    /// Its eight corners in its own frame.
    pub corners: HullCloud,
    /// Its pose in the world, and the inverse.
    pub pose: Affine32,
    pub to_box: Affine32,
    /// Its half extents.
    pub half: [f32; 3],
    /// Its axes, thinnest first (the first tried).
    pub thin_first: [usize; 3],
}

impl BoxView {
    /// The box of half extents `half` placed by `pose`.
    pub fn new(pose: Affine32, half: [f32; 3]) -> Option<Self> {
        let corners: Vec<[f32; 3]> = (0..8)
            .map(|k| std::array::from_fn(|a| if k >> a & 1 == 1 { half[a] } else { -half[a] }))
            .collect();
        let mut thin_first = [0, 1, 2];
        thin_first.sort_by(|&a, &b| half[a].total_cmp(&half[b]));
        Some(Self {
            corners: HullCloud::new(&corners)?,
            pose,
            to_box: pose.inverse(),
            half,
            thin_first,
        })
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
