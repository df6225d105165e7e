//! Hull against hull: a certified separation along a given axis, and a boolean GJK whose
//! answers are proofs. Both read the hulls' vertices as structure of arrays, eight lanes at
//! a time, with the `f32` poses the planner already has: a separation is one pass over each
//! hull, a GJK step two. A caller that keeps the last separating axis per pair settles most
//! of the next queries of a planner's edge, whose configurations differ by millimetres, with
//! one pass; the rest get GJK, started from a point inside each hull.
//!
//! Every answer is exact up to `f32` rounding (callers give a slack): the gap between the
//! two hulls' projections on any unit axis is at most their distance; a tetrahedron of
//! support points around the origin (its sub-volumes' signs checked) puts the origin in the
//! difference set.

use super::affine::Affine32;

/// A hull's vertices in its own frame, as structure of arrays padded to whole lanes, and
/// its edge graph (from its triangulation) for supports by hill climbing.
#[derive(Debug, Clone, PartialEq)]
pub struct HullCloud {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    count: usize,
    /// Neighbours of vertex `k`: `adjacent[first[k]..first[k + 1]]` (empty: no graph, the
    /// supports scan every vertex).
    first: Vec<u32>,
    adjacent: Vec<u32>,
    /// The vertices farthest along the frame's six half axes: the climbs start from the
    /// best of them ([`HullCloud::support_seeded`]).
    seeds: [u32; 6],
}

/// Lanes of the support scan.
const LANES: usize = 8;

impl HullCloud {
    /// The cloud of `vertices`, without an edge graph; `None` for none (or a non-finite
    /// one).
    pub fn new(vertices: &[[f32; 3]]) -> Option<Self> {
        if vertices.is_empty() || vertices.iter().flatten().any(|c| !c.is_finite()) {
            return None;
        }
        let padded = vertices.len().div_ceil(LANES) * LANES;
        // Repeating the first vertex changes no maximum.
        let at = |k: usize| vertices[if k < vertices.len() { k } else { 0 }];
        Some(Self {
            x: (0..padded).map(|k| at(k)[0]).collect(),
            y: (0..padded).map(|k| at(k)[1]).collect(),
            z: (0..padded).map(|k| at(k)[2]).collect(),
            count: vertices.len(),
            first: Vec::new(),
            adjacent: Vec::new(),
            seeds: std::array::from_fn(|k| {
                let (axis, sign) = (k / 2, if k % 2 == 0 { 1.0 } else { -1.0 });
                let mut best = 0;
                for (i, v) in vertices.iter().enumerate() {
                    if sign * v[axis] > sign * vertices[best][axis] {
                        best = i;
                    }
                }
                best as u32
            }),
        })
    }

    /// The hull of `points` (parry's triangulation): its vertices and the edge graph of its
    /// triangles, a superset of the polytope's edges (face diagonals included), so that a
    /// linear function climbing along them stops only at its maximum.
    pub fn of_points(points: &[parry3d::math::Vec3]) -> Option<Self> {
        let (vertices, triangles) = parry3d::transformation::convex_hull(points);
        let vertices: Vec<[f32; 3]> = vertices.iter().map(|v| [v.x, v.y, v.z]).collect();
        let mut cloud = Self::new(&vertices)?;
        let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); vertices.len()];
        for t in &triangles {
            for (u, v) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                if (u as usize) < vertices.len() && (v as usize) < vertices.len() {
                    neighbours[u as usize].push(v);
                    neighbours[v as usize].push(u);
                }
            }
        }
        // Every vertex must be reachable from every other, else climbing could stop short.
        if triangles.is_empty() || neighbours.iter().any(|n| n.is_empty()) {
            return Some(cloud);
        }
        cloud.first.push(0);
        for n in &mut neighbours {
            n.sort_unstable();
            n.dedup();
            cloud.adjacent.extend_from_slice(n);
            cloud.first.push(cloud.adjacent.len() as u32);
        }
        Some(cloud)
    }

    /// The vertex of largest `d . v` (hull frame) by climbing the edge graph from vertex
    /// `start` (any vertex gives the same value; a nearby one, as the previous support of a
    /// slowly turning direction, takes fewer steps): `(index, vertex)`. Without a graph,
    /// [`support_vertex`](Self::support_vertex).
    #[inline]
    pub fn support_from(&self, d: [f32; 3], start: usize) -> (usize, [f32; 3]) {
        if self.first.is_empty() {
            let v = self.support_vertex(d);
            return (0, v);
        }
        let value = |k: usize| d[0] * self.x[k] + d[1] * self.y[k] + d[2] * self.z[k];
        let mut at = start.min(self.count - 1);
        let mut best = value(at);
        // Each move strictly raises the value, so the climb ends (at most once per vertex).
        loop {
            let mut next = at;
            for &n in &self.adjacent[self.first[at] as usize..self.first[at + 1] as usize] {
                let v = value(n as usize);
                if v > best {
                    best = v;
                    next = n as usize;
                }
            }
            if next == at {
                return (at, self.vertex(at));
            }
            at = next;
        }
    }

    /// [`support_from`](Self::support_from) starting from the best of the vertices
    /// farthest along the frame's half axes (a few steps from the answer, where vertex 0 may
    /// be across the hull).
    #[inline]
    pub fn support_seeded(&self, d: [f32; 3]) -> (usize, [f32; 3]) {
        let value = |k: u32| {
            let k = k as usize;
            d[0] * self.x[k] + d[1] * self.y[k] + d[2] * self.z[k]
        };
        let mut start = self.seeds[0];
        for &k in &self.seeds[1..] {
            if value(k) > value(start) {
                start = k;
            }
        }
        self.support_from(d, start as usize)
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether there are none (never, once built).
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Vertex `k`.
    #[inline]
    pub fn vertex(&self, k: usize) -> [f32; 3] {
        [self.x[k], self.y[k], self.z[k]]
    }

    /// The vertex of largest `d . v` (in the hull's frame), first of equals.
    #[inline]
    pub fn support_vertex(&self, d: [f32; 3]) -> [f32; 3] {
        // Branch-free lanes of `f32` values and `u32` indices (one width, so that the
        // compares and selects vectorize).
        let mut best = [f32::NEG_INFINITY; LANES];
        let mut at = [0u32; LANES];
        let mut base = 0u32;
        for ((x, y), z) in self
            .x
            .chunks_exact(LANES)
            .zip(self.y.chunks_exact(LANES))
            .zip(self.z.chunks_exact(LANES))
        {
            for k in 0..LANES {
                let v = d[0] * x[k] + d[1] * y[k] + d[2] * z[k];
                let higher = v > best[k];
                best[k] = if higher { v } else { best[k] };
                at[k] = if higher { base + k as u32 } else { at[k] };
            }
            base += LANES as u32;
        }
        let mut k = 0;
        for lane in 1..LANES {
            if best[lane] > best[k] || (best[lane] == best[k] && at[lane] < at[k]) {
                k = lane;
            }
        }
        self.vertex(at[k] as usize)
    }

    /// The hull placed in a box's frame by `to_box` against the box `[-half, half]`: a
    /// lower bound of their distance (the largest gap between the two projections on the
    /// box's three axes, negative where all three overlap), an upper bound (the nearest
    /// vertex's distance to the box, 0 for a vertex inside), and the centre of the hull's
    /// bounding box in the box's frame. One pass over the vertices, eight lanes at a time.
    #[inline]
    pub fn box_bounds(&self, to_box: &Affine32, half: [f32; 3]) -> (f32, f32, [f32; 3]) {
        let (m, t) = (&to_box.r, &to_box.t);
        let mut lo = [[f32::INFINITY; LANES]; 3];
        let mut hi = [[f32::NEG_INFINITY; LANES]; 3];
        let mut near = [f32::INFINITY; LANES];
        for ((x, y), z) in self
            .x
            .chunks_exact(LANES)
            .zip(self.y.chunks_exact(LANES))
            .zip(self.z.chunks_exact(LANES))
        {
            for k in 0..LANES {
                let mut d2 = 0.0f32;
                for a in 0..3 {
                    let c = m[3 * a] * x[k] + m[3 * a + 1] * y[k] + m[3 * a + 2] * z[k] + t[a];
                    lo[a][k] = if c < lo[a][k] { c } else { lo[a][k] };
                    hi[a][k] = if c > hi[a][k] { c } else { hi[a][k] };
                    let out = (c.abs() - half[a]).max(0.0);
                    d2 += out * out;
                }
                near[k] = if d2 < near[k] { d2 } else { near[k] };
            }
        }
        let mut lower = f32::NEG_INFINITY;
        let mut centre = [0.0; 3];
        for a in 0..3 {
            let least = lo[a].iter().fold(f32::INFINITY, |m, &v| m.min(v));
            let most = hi[a].iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
            lower = lower.max(least - half[a]).max(-half[a] - most);
            centre[a] = 0.5 * (least + most);
        }
        let upper = near.iter().fold(f32::INFINITY, |m, &v| m.min(v)).sqrt();
        (lower, upper, centre)
    }

    /// The support value `max_v d . v` (in the hull's frame).
    #[inline]
    pub fn support(&self, d: [f32; 3]) -> f32 {
        let mut best = [f32::NEG_INFINITY; LANES];
        for ((x, y), z) in self
            .x
            .chunks_exact(LANES)
            .zip(self.y.chunks_exact(LANES))
            .zip(self.z.chunks_exact(LANES))
        {
            for k in 0..LANES {
                let v = d[0] * x[k] + d[1] * y[k] + d[2] * z[k];
                best[k] = if v > best[k] { v } else { best[k] };
            }
        }
        best.iter()
            .fold(f32::NEG_INFINITY, |m, &v| if v > m { v } else { m })
    }
}

/// The gap between hull `a` placed by `pa` and hull `b` placed by `pb` along the unit axis
/// `axis` (in `a`'s frame, pointing from `a` towards `b`): a lower bound of their distance
/// where positive; negative where their projections overlap.
#[inline]
pub fn separation(
    a: &HullCloud,
    pa: &Affine32,
    b: &HullCloud,
    pb: &Affine32,
    axis: [f32; 3],
) -> f32 {
    let n = pa.rotate(axis);
    let dot = |u: [f32; 3], v: [f32; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let top_of_a = dot(n, pa.t) + a.support(axis);
    let down = pb.rotate_back([-n[0], -n[1], -n[2]]);
    let bottom_of_b = dot(n, pb.t) - b.support(down);
    bottom_of_b - top_of_a
}

/// [`separation`] with the supports found by climbing from the vertices `starts` (the last
/// query's supports of this pair: along an edge the axis and the poses barely move, so the
/// climb takes a step or two where a scan reads every vertex); returns the same gap and the
/// supports' vertices for the next query.
#[inline]
pub fn separation_from(
    a: &HullCloud,
    pa: &Affine32,
    b: &HullCloud,
    pb: &Affine32,
    axis: [f32; 3],
    starts: (usize, usize),
) -> (f32, (usize, usize)) {
    let n = pa.rotate(axis);
    let (ia, va) = a.support_from(axis, starts.0);
    let top_of_a = dot(n, pa.t) + dot(axis, va);
    let down = pb.rotate_back([-n[0], -n[1], -n[2]]);
    let (ib, vb) = b.support_from(down, starts.1);
    let bottom_of_b = dot(n, pb.t) - dot(down, vb);
    (bottom_of_b - top_of_a, (ia, ib))
}

/// Whether the segment `p q` meets the box `[-half, half]` (its own frame): the segment
/// clipped by the three slabs (Liang and Barsky) keeps a part.
#[inline]
pub fn segment_meets_box(p: [f32; 3], q: [f32; 3], half: [f32; 3]) -> bool {
    let (mut enter, mut exit) = (0f32, 1f32);
    for a in 0..3 {
        let d = q[a] - p[a];
        if d == 0.0 {
            if p[a].abs() > half[a] {
                return false;
            }
            continue;
        }
        let (t0, t1) = ((-half[a] - p[a]) / d, (half[a] - p[a]) / d);
        let (t0, t1) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
        enter = enter.max(t0);
        exit = exit.min(t1);
        if enter > exit {
            return false;
        }
    }
    true
}

/// What [`gjk_within`] proved of two hulls and a gap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Proof {
    /// Farther apart than the gap (by the slack).
    Apart,
    /// Closer than the gap (by the slack).
    Close,
    /// Neither within the iterations.
    Open,
}

/// The boolean GJK (Gilbert, Johnson and Keerthi's simplex search; the case analysis of
/// Muratori's formulation) on the Minkowski difference `B - A` grown by a ball of radius
/// `grow`: whether the origin lies in it, which is whether the hulls are within `grow` of
/// each other. Hull `a` placed by `pa`, `b` by `pb`; `start` is a point of `B - A` (world
/// frame). Returns:
/// - `(Proof::Close, _)` when a tetrahedron of support points encloses the origin (checked
///   by the signs of its four sub-volumes, not only by the search's face tests): the hulls
///   are within `grow`;
/// - `(Proof::Apart, n)` when a support plane leaves the origin out by more than `slack`:
///   the hulls are farther apart than `grow + slack` along the unit `n` (from `a` towards
///   `b`, world frame);
/// - `(Proof::Open, _)` otherwise (a degenerate simplex, or the step cap): ask the exact
///   query.
pub fn gjk_within(
    a: (&HullCloud, &Affine32),
    b: (&HullCloud, &Affine32),
    start: [f32; 3],
    grow: f32,
    slack: f32,
) -> (Proof, [f32; 3]) {
    gjk_within_from(a, b, start, grow, slack, (0, 0))
}

/// [`gjk_within`] with the first supports climbing from the vertices `starts` (a caller's
/// remembered supports of the pair; the answer does not depend on them, only its cost).
pub fn gjk_within_from(
    (a, pa): (&HullCloud, &Affine32),
    (b, pb): (&HullCloud, &Affine32),
    start: [f32; 3],
    grow: f32,
    slack: f32,
    starts: (usize, usize),
) -> (Proof, [f32; 3]) {
    const STEPS: usize = 32;
    // Each support climbs from the last one's vertex (the directions turn slowly).
    let (mut at_a, mut at_b) = starts;
    let mut support = |d: [f32; 3]| -> [f32; 3] {
        let len = dot(d, d).sqrt();
        let (ia, va) = a.support_from(pa.rotate_back(neg(d)), at_a);
        let (ib, vb) = b.support_from(pb.rotate_back(d), at_b);
        (at_a, at_b) = (ia, ib);
        let low_a = pa.apply(va);
        let top_b = pb.apply(vb);
        let g = if len > 0.0 { grow / len } else { 0.0 };
        [
            top_b[0] - low_a[0] + g * d[0],
            top_b[1] - low_a[1] + g * d[1],
            top_b[2] - low_a[2] + g * d[2],
        ]
    };
    // Separated: the support along `d` is below the origin by more than the slack.
    let apart = |w: [f32; 3], d: [f32; 3]| {
        let len = dot(d, d).sqrt();
        (len > 0.0 && dot(w, d) < -slack * len).then(|| neg(d).map(|c| c / len))
    };
    let mut d = if dot(start, start) > 0.0 {
        neg(start)
    } else {
        [1.0, 0.0, 0.0]
    };
    // The simplex, newest first: `s[..n]`.
    let mut s = [[0.0f32; 3]; 4];
    let c = support(neg(d));
    // `c` is the support against `-d`, i.e. along `start`; search from it towards the origin.
    s[0] = c;
    let mut n = 1;
    d = neg(c);
    for _ in 0..STEPS {
        if dot(d, d) <= 1e-20 {
            return (Proof::Open, [0.0; 3]);
        }
        let w = support(d);
        if let Some(axis) = apart(w, d) {
            return (Proof::Apart, axis);
        }
        if dot(w, d) < 0.0 {
            // Separated, but within the slack of touching.
            return (Proof::Open, [0.0; 3]);
        }
        // Push `w` as the newest point.
        s.copy_within(0..3, 1);
        s[0] = w;
        n += 1;
        match n {
            2 => {
                let (a0, b0) = (s[0], s[1]);
                let ab = sub(b0, a0);
                let ao = neg(a0);
                if dot(ab, ao) > 0.0 {
                    d = cross(cross(ab, ao), ab);
                } else {
                    n = 1;
                    d = ao;
                }
            }
            3 => {
                (n, d) = triangle(&mut s);
            }
            _ => {
                let (a0, b0, c0, d0) = (s[0], s[1], s[2], s[3]);
                let (ab, ac, ad) = (sub(b0, a0), sub(c0, a0), sub(d0, a0));
                let ao = neg(a0);
                let abc = cross(ab, ac);
                let acd = cross(ac, ad);
                let adb = cross(ad, ab);
                if dot(abc, ao) > 0.0 {
                    s = [a0, b0, c0, [0.0; 3]];
                } else if dot(acd, ao) > 0.0 {
                    s = [a0, c0, d0, [0.0; 3]];
                } else if dot(adb, ao) > 0.0 {
                    s = [a0, d0, b0, [0.0; 3]];
                } else {
                    return if encloses_origin(a0, b0, c0, d0) {
                        (Proof::Close, [0.0; 3])
                    } else {
                        (Proof::Open, [0.0; 3])
                    };
                }
                (n, d) = triangle(&mut s);
            }
        }
    }
    (Proof::Open, [0.0; 3])
}

/// The triangle case of [`gjk_within`]: `s[0]` newest. Keeps the feature nearest the origin
/// (an edge, or the triangle wound so that the next point lies on its normal's side) and
/// returns its size and the next search direction.
fn triangle(s: &mut [[f32; 3]; 4]) -> (usize, [f32; 3]) {
    let (a, b, c) = (s[0], s[1], s[2]);
    let (ab, ac, ao) = (sub(b, a), sub(c, a), neg(a));
    let abc = cross(ab, ac);
    let edge = |s: &mut [[f32; 3]; 4], other: [f32; 3]| {
        let e = sub(other, a);
        if dot(e, ao) > 0.0 {
            s[1] = other;
            (2, cross(cross(e, ao), e))
        } else {
            (1, ao)
        }
    };
    if dot(cross(abc, ac), ao) > 0.0 {
        if dot(ac, ao) > 0.0 {
            s[1] = c;
            return (2, cross(cross(ac, ao), ac));
        }
        return edge(s, b);
    }
    if dot(cross(ab, abc), ao) > 0.0 {
        return edge(s, b);
    }
    if dot(abc, ao) > 0.0 {
        (3, abc)
    } else {
        s[1] = c;
        s[2] = b;
        (3, neg(abc))
    }
}

/// Whether the origin lies strictly inside the tetrahedron `a b c d`: the four sub-volumes
/// with the origin in place of one vertex all have the whole's sign.
fn encloses_origin(a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3]) -> bool {
    let vol = |p: [f32; 3], q: [f32; 3], r: [f32; 3], s: [f32; 3]| {
        dot(sub(q, p), cross(sub(r, p), sub(s, p)))
    };
    let o = [0.0; 3];
    let whole = vol(a, b, c, d);
    if whole.abs() <= 1e-18 {
        return false;
    }
    [
        vol(o, b, c, d),
        vol(a, o, c, d),
        vol(a, b, o, d),
        vol(a, b, c, o),
    ]
    .iter()
    .all(|&v| v * whole > 0.0)
}

#[inline(always)]
fn dot(u: [f32; 3], v: [f32; 3]) -> f32 {
    u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
}

#[inline(always)]
fn sub(u: [f32; 3], v: [f32; 3]) -> [f32; 3] {
    [u[0] - v[0], u[1] - v[1], u[2] - v[2]]
}

#[inline(always)]
fn neg(u: [f32; 3]) -> [f32; 3] {
    [-u[0], -u[1], -u[2]]
}

#[inline(always)]
fn cross(u: [f32; 3], v: [f32; 3]) -> [f32; 3] {
    [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::HullBounds;
    use crate::math::parry_seam::to_parry_pose;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use parry3d::math::Vec3;
    use parry3d::shape::ConvexPolyhedron;
    use proptest::prelude::*;

    /// A random convex hull: points on a squashed sphere.
    fn hull(seed: u64, n: usize, scale: [f32; 3]) -> (ConvexPolyhedron, Vec<[f32; 3]>) {
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
        };
        let points: Vec<Vec3> = (0..n)
            .map(|_| {
                let v = Vec3::new(next(), next(), next()).normalize_or_zero();
                Vec3::new(v.x * scale[0], v.y * scale[1], v.z * scale[2])
            })
            .collect();
        let h = ConvexPolyhedron::from_convex_hull(&points).unwrap();
        let vertices = h.points().iter().map(|p| [p.x, p.y, p.z]).collect();
        (h, vertices)
    }

    fn pose(t: [f64; 3], axis: [f64; 3], angle: f64) -> Isometry3<f64> {
        let axis = Vector3::from(axis)
            .try_normalize(1e-9)
            .unwrap_or(Vector3::z());
        Isometry3::from_parts(
            Translation3::from(Vector3::from(t)),
            UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle),
        )
    }

    /// The distance of two placed hulls by brute force: a closest pair of two convex
    /// polytopes is vertex against facet or edge against edge.
    fn brute_distance(a: &HullBounds, pa: &Affine32, b: &HullBounds, pb: &Affine32) -> f32 {
        let mut best = f32::INFINITY;
        let a_to_b = pb.inverse().compose(pa);
        let b_to_a = pa.inverse().compose(pb);
        for k in 0..a.cloud.len() {
            best = best.min(b.planes.distance(a_to_b.apply(a.cloud.vertex(k))));
        }
        for k in 0..b.cloud.len() {
            best = best.min(a.planes.distance(b_to_a.apply(b.cloud.vertex(k))));
        }
        let edges = |h: &HullBounds, p: &Affine32| -> Vec<([f32; 3], [f32; 3])> {
            h.planes
                .triangles()
                .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
                .map(|(u, v)| (p.apply(u), p.apply(v)))
                .collect()
        };
        // Crossing: an edge of one through a facet of the other (the vertex and edge
        // distances above miss a rod through a plate).
        let facets = |h: &HullBounds, p: &Affine32| -> Vec<[[f32; 3]; 3]> {
            h.planes
                .triangles()
                .map(|t| t.map(|v| p.apply(v)))
                .collect()
        };
        for (edges, facets) in [(edges(a, pa), facets(b, pb)), (edges(b, pb), facets(a, pa))] {
            for &(p0, p1) in &edges {
                if facets.iter().any(|t| segment_crosses_triangle(p0, p1, t)) {
                    return 0.0;
                }
            }
        }
        for (p0, p1) in edges(a, pa) {
            for &(q0, q1) in &edges(b, pb) {
                let (cp, cq) = crate::bounds::segment::closest_points(p0, p1, q0, q1);
                let d = [cp[0] - cq[0], cp[1] - cq[1], cp[2] - cq[2]];
                best = best.min((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
            }
        }
        best
    }

    /// Whether segment `p0 p1` meets triangle `t` (Moller-Trumbore, in `f64`).
    fn segment_crosses_triangle(p0: [f32; 3], p1: [f32; 3], t: &[[f32; 3]; 3]) -> bool {
        let v = |p: [f32; 3]| Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let (o, dir) = (v(p0), v(p1) - v(p0));
        let (e1, e2) = (v(t[1]) - v(t[0]), v(t[2]) - v(t[0]));
        let h = dir.cross(&e2);
        let det = e1.dot(&h);
        if det.abs() < 1e-15 {
            return false;
        }
        let s = o - v(t[0]);
        let u = s.dot(&h) / det;
        let q = s.cross(&e1);
        let w = dir.dot(&q) / det;
        let along = e2.dot(&q) / det;
        (0.0..=1.0).contains(&u) && w >= 0.0 && u + w <= 1.0 && (0.0..=1.0).contains(&along)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(120))]

        /// On random hulls, poses and axes, the separation never exceeds the distance (by
        /// brute force), and along the axis of parry's closest points it comes near it;
        /// GJK proves only what is true.
        #[test]
        fn separation_and_gjk_bound_the_distance(
            seed in 0u64..1_000_000,
            t in prop::array::uniform3(-0.4f64..0.4),
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in -3.2f64..3.2,
            probe in prop::array::uniform3(-1.0f32..1.0),
        ) {
            let (ha, _) = hull(seed, 40, [0.15, 0.08, 0.05]);
            let (hb, _) = hull(seed + 7, 30, [0.06, 0.12, 0.07]);
            let (a, b) = (HullCloud::of_points(ha.points()).unwrap(), HullCloud::of_points(hb.points()).unwrap());
            let (fa, fb) = (pose([0.0; 3], [0.0, 0.0, 1.0], 0.3), pose(t, axis, angle));
            let (pa, pb) = (Affine32::from_pose(&fa), Affine32::from_pose(&fb));
            let (ba, bb) = (HullBounds::of(&ha).unwrap(), HullBounds::of(&hb).unwrap());
            let truth = brute_distance(&ba, &pa, &bb, &pb);
            let len = (probe[0] * probe[0] + probe[1] * probe[1] + probe[2] * probe[2]).sqrt();
            prop_assume!(len > 1e-3);
            let unit = probe.map(|c| c / len);
            prop_assert!(separation(&a, &pa, &b, &pb, unit) <= truth + 1e-5);
            // Climbing from any vertices gives the scans' gap, to the bit.
            let starts = ((seed % a.len() as u64) as usize, (seed % b.len() as u64) as usize);
            let (climbed, _) = separation_from(&a, &pa, &b, &pb, unit, starts);
            prop_assert_eq!(climbed.to_bits(), separation(&a, &pa, &b, &pb, unit).to_bits());
            if truth > 1e-3 {
                let cp = parry3d::query::closest_points(
                    &to_parry_pose(&fa), &ha, &to_parry_pose(&fb), &hb, 10.0,
                ).unwrap();
                if let parry3d::query::ClosestPoints::WithinMargin(p1, p2) = cp {
                    let n = (p2 - p1).normalize();
                    let local = pa.rotate_back([n.x, n.y, n.z]);
                    let sep = separation(&a, &pa, &b, &pb, local);
                    prop_assert!(sep <= truth + 1e-5);
                    // Near: GJK stops within its own tolerance.
                    prop_assert!(sep >= 0.5 * truth, "sep {sep} truth {truth}");
                }
            }
            // GJK's proofs, from the difference of the hulls' first vertices.
            let start = {
                let (u, w) = (pa.apply(a.vertex(0)), pb.apply(b.vertex(0)));
                [w[0] - u[0], w[1] - u[1], w[2] - u[2]]
            };
            for gap in [0.0f32, 0.01, 0.05] {
                let (proof, axis) = gjk_within((&a, &pa), (&b, &pb), start, gap, 1e-5);
                match proof {
                    Proof::Apart => {
                        prop_assert!(truth > gap, "gjk apart at {gap}: {truth}");
                        let sep = separation(&a, &pa, &b, &pb, pa.rotate_back(axis));
                        prop_assert!(sep > gap, "its axis separates: {sep} at {gap}");
                    }
                    Proof::Close => prop_assert!(truth <= gap + 1e-5, "gjk close at {gap}: {truth}"),
                    Proof::Open => {}
                }
            }
        }
    }

    /// GJK decides nearly every pair of random hulls at random poses, near and far, and
    /// every decision is the brute force's.
    #[test]
    fn gjk_decides_nearly_everything_and_rightly() {
        let mut rng = crate::planning::Rng::new(11);
        let (mut decided, mut total) = (0usize, 0usize);
        for case in 0..300u64 {
            let (ha, _) = hull(case, 40, [0.15, 0.08, 0.05]);
            let (hb, _) = hull(case + 1000, 30, [0.06, 0.12, 0.07]);
            let (a, b) = (
                HullCloud::of_points(ha.points()).unwrap(),
                HullCloud::of_points(hb.points()).unwrap(),
            );
            let (ba, bb) = (HullBounds::of(&ha).unwrap(), HullBounds::of(&hb).unwrap());
            let t = [0, 1, 2].map(|_| rng.uniform(-0.3, 0.3));
            let axis = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0));
            let fb = pose(t, axis, rng.uniform(-3.0, 3.0));
            let (pa, pb) = (Affine32::IDENTITY, Affine32::from_pose(&fb));
            let truth = brute_distance(&ba, &pa, &bb, &pb);
            let start = {
                let (u, w) = (pa.apply(a.vertex(0)), pb.apply(b.vertex(0)));
                [w[0] - u[0], w[1] - u[1], w[2] - u[2]]
            };
            for gap in [0.0f32, 0.01] {
                total += 1;
                match gjk_within((&a, &pa), (&b, &pb), start, gap, 1e-5).0 {
                    Proof::Apart => {
                        assert!(truth > gap, "case {case}: apart at {gap}, {truth}");
                        decided += 1;
                    }
                    Proof::Close => {
                        assert!(truth <= gap + 1e-5, "case {case}: close at {gap}, {truth}");
                        decided += 1;
                    }
                    Proof::Open => {}
                }
            }
        }
        assert!(decided * 100 >= total * 95, "{decided} of {total} decided");
    }

    /// Climbing the edge graph from any vertex reaches the largest projection, as the scan
    /// of every vertex finds it.
    #[test]
    fn climbing_finds_the_scans_support() {
        let mut rng = crate::planning::Rng::new(5);
        for case in 0..40u64 {
            let (h, v) = hull(case, 80, [0.2, 0.05, 0.1]);
            let climb = HullCloud::of_points(h.points()).unwrap();
            assert!(!climb.first.is_empty(), "a graph for a solid hull");
            let scan = HullCloud::new(&v).unwrap();
            for _ in 0..50 {
                let d = [0, 1, 2].map(|_| rng.uniform(-1.0, 1.0) as f32);
                let start = rng.below(climb.len());
                let (_, top) = climb.support_from(d, start);
                let value = d[0] * top[0] + d[1] * top[1] + d[2] * top[2];
                assert!(
                    (value - scan.support(d)).abs() <= 1e-6,
                    "case {case}: {value} vs {}",
                    scan.support(d)
                );
            }
        }
    }

    #[test]
    fn support_is_the_largest_projection() {
        let (_, v) = hull(3, 37, [0.2, 0.1, 0.3]);
        let cloud = HullCloud::new(&v).unwrap();
        assert_eq!(cloud.len(), v.len());
        for d in [[1.0, 0.0, 0.0], [0.3, -0.7, 0.2], [0.0, 0.0, -1.0]] {
            let brute = v
                .iter()
                .map(|p| d[0] * p[0] + d[1] * p[1] + d[2] * p[2])
                .fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(cloud.support(d), brute);
        }
        assert!(HullCloud::new(&[]).is_none());
        assert!(HullCloud::new(&[[f32::NAN, 0.0, 0.0]]).is_none());
    }
}
