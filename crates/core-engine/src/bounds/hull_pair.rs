//! Hull against hull, before GJK: a certified separation along a given axis, and a vertex
//! that certifies closeness. Both cost one pass over the vertices (or one grid read), where
//! parry's GJK on two hulls of a few hundred vertices runs a dozen such passes; a caller that
//! keeps the axis (and the vertex) of the last answer per pair settles most of the next
//! queries of a planner's edge, whose configurations differ by millimetres, with them.
//!
//! Both answers are exact up to `f32` rounding (callers subtract a slack): the gap between
//! the two hulls' projections on any unit axis is at most their distance, and the distance
//! from one vertex of a hull to the other hull is at least theirs.

use super::affine::Affine32;
use super::distance_grid::DistanceGrid;

/// A hull's vertices in its own frame, as structure of arrays padded to whole lanes.
#[derive(Debug, Clone, PartialEq)]
pub struct HullCloud {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    count: usize,
}

/// Lanes of the support scan.
const LANES: usize = 8;

impl HullCloud {
    /// The cloud of `vertices`; `None` for none (or a non-finite one).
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
        })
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

/// An upper bound of the distance between hull `a` (its distance grid, placed by `pa`) and
/// vertex `k` of hull `b` placed by `pb`, so of the hulls' distance; `None` where the vertex
/// lies beyond `a`'s grid.
#[inline]
pub fn vertex_reach(
    a: &DistanceGrid,
    pa: &Affine32,
    b: &HullCloud,
    pb: &Affine32,
    k: usize,
) -> Option<f32> {
    a.upper_bound(pa.apply_inverse(pb.apply(b.vertex(k))))
}

/// The vertex of `b` with the least [`vertex_reach`] to `a`, with that bound.
pub fn nearest_vertex(
    a: &DistanceGrid,
    pa: &Affine32,
    b: &HullCloud,
    pb: &Affine32,
) -> Option<(usize, f32)> {
    (0..b.len())
        .filter_map(|k| vertex_reach(a, pa, b, pb, k).map(|r| (k, r)))
        .min_by(|x, y| x.1.total_cmp(&y.1))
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
        for (p0, p1) in edges(a, pa) {
            for &(q0, q1) in &edges(b, pb) {
                let (cp, cq) = crate::bounds::segment::closest_points(p0, p1, q0, q1);
                let d = [cp[0] - cq[0], cp[1] - cq[1], cp[2] - cq[2]];
                best = best.min((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
            }
        }
        best
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(120))]

        /// On random hulls, poses and axes, the separation never exceeds the distance (by
        /// brute force), and along the axis of parry's closest points it comes near it; a
        /// vertex's reach is never below it.
        #[test]
        fn separation_and_reach_bound_the_distance(
            seed in 0u64..1_000_000,
            t in prop::array::uniform3(-0.4f64..0.4),
            axis in prop::array::uniform3(-1.0f64..1.0),
            angle in -3.2f64..3.2,
            probe in prop::array::uniform3(-1.0f32..1.0),
        ) {
            let (ha, va) = hull(seed, 40, [0.15, 0.08, 0.05]);
            let (hb, vb) = hull(seed + 7, 30, [0.06, 0.12, 0.07]);
            let (a, b) = (HullCloud::new(&va).unwrap(), HullCloud::new(&vb).unwrap());
            let (fa, fb) = (pose([0.0; 3], [0.0, 0.0, 1.0], 0.3), pose(t, axis, angle));
            let (pa, pb) = (Affine32::from_pose(&fa), Affine32::from_pose(&fb));
            let (ba, bb) = (HullBounds::of(&ha).unwrap(), HullBounds::of(&hb).unwrap());
            let truth = brute_distance(&ba, &pa, &bb, &pb);
            let len = (probe[0] * probe[0] + probe[1] * probe[1] + probe[2] * probe[2]).sqrt();
            prop_assume!(len > 1e-3);
            let unit = probe.map(|c| c / len);
            prop_assert!(separation(&a, &pa, &b, &pb, unit) <= truth + 1e-5);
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
            if let Some((_, reach)) = nearest_vertex(&ba.grid, &pa, &b, &pb) {
                prop_assert!(reach >= truth - 1e-5, "reach {reach} truth {truth}");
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
