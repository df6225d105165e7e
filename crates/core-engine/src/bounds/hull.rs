//! A convex hull as the intersection of its face planes.

use parry3d::shape::ConvexPolyhedron;

/// The face planes of a convex hull in its own frame: `[nx, ny, nz, d]` with unit normals,
/// the hull being `{x : n . x <= d for every plane}`, and its boundary triangles for exact
/// distances.
#[derive(Debug, Clone, PartialEq)]
pub struct HullPlanes {
    planes: Vec<[f32; 4]>,
    /// How far the hull's vertices lie below their own face's plane at most (0 for a clean
    /// hull): how much larger than the hull the planes' intersection can be.
    deviation: f32,
    /// Boundary triangles (their own planes are in `facets`).
    triangles: Vec<[[f32; 3]; 3]>,
    /// The triangles' planes and bounding spheres as lanes, what the distance query scans.
    facets: Facets,
}

/// Lanes per block of [`Facets`]: one pass of the scans (8 `f32`, one AVX register or two
/// SSE ones).
const LANES: usize = 8;

/// Per boundary triangle, in blocks of [`LANES`] (structure of arrays, so that the scans of
/// [`HullPlanes::closest_within`] vectorise): its own plane `n . x = d` (outward unit
/// normal) and a bounding sphere (`|p - c| - r` bounds the distance to the triangle from
/// below, which prunes the far side of the hull for distant points). The last block is
/// padded with planes no point is above (`d` infinite) and empty spheres.
#[derive(Debug, Clone, PartialEq)]
struct Facets {
    nx: Vec<[f32; LANES]>,
    ny: Vec<[f32; LANES]>,
    nz: Vec<[f32; LANES]>,
    d: Vec<[f32; LANES]>,
    cx: Vec<[f32; LANES]>,
    cy: Vec<[f32; LANES]>,
    cz: Vec<[f32; LANES]>,
    r: Vec<[f32; LANES]>,
}

impl Facets {
    fn new(planes: impl ExactSizeIterator<Item = [f32; 4]>, spheres: &[[f32; 4]]) -> Self {
        let blocks = planes.len().div_ceil(LANES);
        let mut f = Self {
            nx: vec![[0.0; LANES]; blocks],
            ny: vec![[0.0; LANES]; blocks],
            nz: vec![[0.0; LANES]; blocks],
            d: vec![[f32::INFINITY; LANES]; blocks],
            cx: vec![[0.0; LANES]; blocks],
            cy: vec![[0.0; LANES]; blocks],
            cz: vec![[0.0; LANES]; blocks],
            r: vec![[0.0; LANES]; blocks],
        };
        for (k, (n, s)) in planes.zip(spheres).enumerate() {
            let (b, l) = (k / LANES, k % LANES);
            (f.nx[b][l], f.ny[b][l], f.nz[b][l], f.d[b][l]) = (n[0], n[1], n[2], n[3]);
            (f.cx[b][l], f.cy[b][l], f.cz[b][l], f.r[b][l]) = (s[0], s[1], s[2], s[3]);
        }
        f
    }

    /// Block `b`'s heights of `p` above the planes.
    #[inline(always)]
    fn heights(&self, b: usize, p: [f32; 3]) -> [f32; LANES] {
        let (nx, ny, nz, d) = (&self.nx[b], &self.ny[b], &self.nz[b], &self.d[b]);
        std::array::from_fn(|l| nx[l] * p[0] + ny[l] * p[1] + nz[l] * p[2] - d[l])
    }
}

impl HullPlanes {
    /// The planes of `hull`. Each plane's offset is the largest `n . v` over all vertices, so
    /// the whole hull lies below every plane whatever its face list looks like.
    pub fn of(hull: &ConvexPolyhedron) -> Self {
        let (points, adjacent) = (hull.points(), hull.vertices_adj_to_face());
        let mut deviation = 0f32;
        let mut planes = Vec::with_capacity(hull.faces().len());
        for face in hull.faces() {
            let n = face.normal;
            let d = points
                .iter()
                .map(|&v| n.dot(v))
                .fold(f32::NEG_INFINITY, f32::max);
            let first = face.first_vertex_or_edge as usize;
            let count = face.num_vertices_or_edges as usize;
            let on_face = adjacent[first..first + count]
                .iter()
                .map(|&v| n.dot(points[v as usize]))
                .fold(f32::NEG_INFINITY, f32::max);
            deviation = deviation.max(d - on_face);
            planes.push([n.x, n.y, n.z, d]);
        }
        // The hull's own triangulation, not `to_trimesh`: that fans each merged face, whose
        // vertices parry merges with a tolerance, so a fan triangle can tilt off the face.
        let (vertices, indices) = parry3d::transformation::convex_hull(hull.points());
        let centroid = vertices
            .iter()
            .fold(parry3d::math::Vec3::ZERO, |a, &v| a + v)
            / vertices.len().max(1) as f32;
        let triangles: Vec<([[f32; 3]; 3], [f32; 4])> = indices
            .iter()
            .filter_map(|t| {
                let [a, b, c] = t.map(|i| vertices[i as usize]);
                let mut n = (b - a).cross(c - a);
                let len = n.length();
                if len.is_nan() || len <= 0.0 {
                    return None;
                }
                n /= len;
                // Outward, whatever the winding.
                if n.dot(a - centroid) < 0.0 {
                    n = -n;
                }
                Some((
                    [a, b, c].map(|v| [v.x, v.y, v.z]),
                    [n.x, n.y, n.z, n.dot(a)],
                ))
            })
            .collect();
        let spheres: Vec<[f32; 4]> = triangles
            .iter()
            .map(|(tri, _)| {
                let c: [f32; 3] =
                    std::array::from_fn(|k| (tri[0][k] + tri[1][k] + tri[2][k]) / 3.0);
                let r = tri
                    .iter()
                    .map(|v| {
                        let d = [v[0] - c[0], v[1] - c[1], v[2] - c[2]];
                        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                    })
                    .fold(0f32, f32::max);
                // Past the rounding of the centre and the radius.
                [c[0], c[1], c[2], r * (1.0 + 1e-5) + 1e-6]
            })
            .collect();
        let facets = Facets::new(triangles.iter().map(|(_, n)| *n), &spheres);
        let triangles = triangles.into_iter().map(|(t, _)| t).collect();
        Self {
            planes,
            deviation,
            triangles,
            facets,
        }
    }

    /// The exact distance from `p` (hull frame) to the hull, 0 inside: the nearest boundary
    /// triangle among those facing `p` (from outside, the nearest point of a convex set lies
    /// on a face whose plane `p` is above).
    pub fn distance(&self, p: [f32; 3]) -> f32 {
        self.closest(p).1
    }

    /// The closest point of the hull to `p` (hull frame; `p` itself inside) and the distance
    /// (0 inside), as [`distance`](Self::distance) finds it.
    pub fn closest(&self, p: [f32; 3]) -> ([f32; 3], f32) {
        self.closest_within(p, f32::INFINITY)
            .expect("every point is within an infinite limit")
    }

    /// [`closest`](Self::closest) where the hull may be within `limit` of `p`; `None` where
    /// `p` lies higher than `limit` above a facet's plane (then the distance exceeds it).
    pub fn closest_within(&self, p: [f32; 3], limit: f32) -> Option<([f32; 3], f32)> {
        // Inside: below every triangle's own plane (those are facets by construction, where
        // a face plane of a hull with a deviation might not be). The greatest height lane by
        // lane (a vector max), then the first triangle that has it (a plain scan's choice).
        let f = &self.facets;
        let mut highest = [f32::NEG_INFINITY; LANES];
        for b in 0..f.d.len() {
            let h = f.heights(b, p);
            for l in 0..LANES {
                highest[l] = if h[l] > highest[l] { h[l] } else { highest[l] };
            }
        }
        let high = highest
            .into_iter()
            .fold(f32::NEG_INFINITY, |m, h| if h > m { h } else { m });
        if high <= 0.0 {
            return Some((p, 0.0));
        }
        if high > limit {
            return None;
        }
        let top = (0..f.d.len())
            .find_map(|b| {
                let h = f.heights(b, p);
                (0..LANES).find(|&l| h[l] == high).map(|l| b * LANES + l)
            })
            .unwrap_or(0);
        // The triangle p is highest above is usually the nearest; any other can only be
        // nearer if p lies above its plane by less than the best distance so far (the plane
        // distance bounds the triangle's from below) and within its sphere's reach. A block's
        // candidates are found with the best at its start (the best only shrinks, so they
        // include every triangle a plain scan would try) and tried in order against the best
        // of the moment: the same triangles as a plain scan, the same answer.
        let mut best = closest_on_triangle(p, &self.triangles[top]);
        for b in 0..f.d.len() {
            let h = f.heights(b, p);
            let (cx, cy, cz, r) = (&f.cx[b], &f.cy[b], &f.cz[b], &f.r[b]);
            let mut dist2 = [0f32; LANES];
            let mut mask = 0u32;
            for l in 0..LANES {
                let d = [p[0] - cx[l], p[1] - cy[l], p[2] - cz[l]];
                let reach = best.1 + r[l];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                dist2[l] = d2;
                let open = h[l] >= 0.0 && h[l] < best.1 && d2 < reach * reach;
                mask |= (open as u32) << l;
            }
            while mask != 0 {
                let l = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                let k = b * LANES + l;
                let reach = best.1 + r[l];
                if k == top || h[l] >= best.1 || dist2[l] >= reach * reach {
                    continue;
                }
                let candidate = closest_on_triangle(p, &self.triangles[k]);
                if candidate.1 < best.1 {
                    best = candidate;
                }
            }
        }
        Some(best)
    }

    /// The hull's axis-aligned box in its own frame, `(lo, hi)`.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for tri in &self.triangles {
            for v in tri {
                for k in 0..3 {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
        }
        (lo, hi)
    }

    /// The number of boundary triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The boundary triangles.
    pub fn triangles(&self) -> impl Iterator<Item = &[[f32; 3]; 3]> {
        self.triangles.iter()
    }

    /// The planes, `[nx, ny, nz, d]`.
    pub fn planes(&self) -> &[[f32; 4]] {
        &self.planes
    }

    /// How far a vertex lies below its own face's plane at most (see [`HullPlanes::of`]).
    pub fn deviation(&self) -> f32 {
        self.deviation
    }

    /// How deep `p` (hull frame) lies inside the hull: its distance to the boundary where
    /// inside (the least height below a facet's own plane; the facets' half-spaces meet in
    /// the hull exactly), negative outside.
    pub fn depth(&self, p: [f32; 3]) -> f32 {
        // The padding's heights are minus infinity: depths of infinity, never the least.
        let f = &self.facets;
        let mut deepest = [f32::INFINITY; LANES];
        for b in 0..f.d.len() {
            let h = f.heights(b, p);
            for l in 0..LANES {
                deepest[l] = deepest[l].min(-h[l]);
            }
        }
        deepest.into_iter().fold(f32::INFINITY, f32::min)
    }

    /// A capsule inside the hull along the line `center + t axis`, `|t| <= half` (hull
    /// frame, `axis` a unit vector): segment ends and radius, the one of largest volume
    /// among 33 samples of the line for its ends. Depth is concave along a line in a convex
    /// set, so the segment's least depth is at an end: the radius is the smaller end depth,
    /// less `shrink`. `None` where no sample lies deeper than `shrink`.
    pub fn inner_capsule(
        &self,
        center: [f32; 3],
        axis: [f32; 3],
        half: f32,
        shrink: f32,
    ) -> Option<([f32; 3], [f32; 3], f32)> {
        const SAMPLES: usize = 33;
        let at = |k: usize| {
            let t = -half + 2.0 * half * k as f32 / (SAMPLES - 1) as f32;
            std::array::from_fn::<f32, 3, _>(|i| center[i] + t * axis[i])
        };
        let depth: Vec<f32> = (0..SAMPLES).map(|k| self.depth(at(k)) - shrink).collect();
        let step = 2.0 * half / (SAMPLES - 1) as f32;
        let mut best: Option<(f32, usize, usize, f32)> = None;
        for i in 0..SAMPLES {
            for j in i..SAMPLES {
                let r = depth[i].min(depth[j]);
                if r <= 0.0 {
                    continue;
                }
                let volume = r * r * ((j - i) as f32 * step + 4.0 / 3.0 * r);
                if best.is_none_or(|b| volume > b.0) {
                    best = Some((volume, i, j, r));
                }
            }
        }
        best.map(|(_, i, j, r)| (at(i), at(j), r))
    }

    /// The largest plane value `n . p - d`: a lower bound of the distance from `p` to the
    /// hull (a convex set lies below each of its supporting planes), negative only inside.
    #[inline]
    pub fn plane_bound(&self, p: [f32; 3]) -> f32 {
        plane_bound(&self.planes, p)
    }

    /// The planes moved to a pose (`rotation` columns as the hull frame's axes in the world,
    /// `translation` its origin), with the offsets taken relative to `origin` (a camera's
    /// centre): the form [`clip_ray`] takes.
    pub fn placed(
        &self,
        rotation: [[f32; 3]; 3],
        translation: [f32; 3],
        origin: [f32; 3],
    ) -> Vec<[f32; 4]> {
        let mut out = Vec::with_capacity(self.planes.len());
        self.place_into(rotation, translation, origin, &mut out);
        out
    }

    /// [`placed`](Self::placed) into a reused buffer (appends).
    pub fn place_into(
        &self,
        rotation: [[f32; 3]; 3],
        translation: [f32; 3],
        origin: [f32; 3],
        out: &mut Vec<[f32; 4]>,
    ) {
        let rel = [
            origin[0] - translation[0],
            origin[1] - translation[1],
            origin[2] - translation[2],
        ];
        for &[x, y, z, d] in &self.planes {
            // n_world = R n; the offset relative to the origin: d - n . (origin - t) in the
            // hull frame, which is d - n_local . R^T (origin - t).
            let n = [0, 1, 2].map(|i| rotation[i][0] * x + rotation[i][1] * y + rotation[i][2] * z);
            let along = n[0] * rel[0] + n[1] * rel[1] + n[2] * rel[2];
            out.push([n[0], n[1], n[2], d - along]);
        }
    }
}

/// The distance from `p` to the triangle `t`.
pub fn point_triangle_distance(p: [f32; 3], t: &[[f32; 3]; 3]) -> f32 {
    closest_on_triangle(p, t).1
}

/// The closest point of triangle `t` to `p` and its distance (Ericson, Real-Time Collision
/// Detection 5.1.5: by Voronoi regions).
pub fn closest_on_triangle(p: [f32; 3], t: &[[f32; 3]; 3]) -> ([f32; 3], f32) {
    let sub = |a: [f32; 3], b: [f32; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let at = |a: [f32; 3], d: [f32; 3], s: f32| [a[0] + s * d[0], a[1] + s * d[1], a[2] + s * d[2]];
    let [a, b, c] = *t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let (d3, d4) = (dot(ab, bp), dot(ac, bp));
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else {
            let vc = d1 * d4 - d3 * d2;
            if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
                at(a, ab, d1 / (d1 - d3))
            } else {
                let cp = sub(p, c);
                let (d5, d6) = (dot(ab, cp), dot(ac, cp));
                if d6 >= 0.0 && d5 <= d6 {
                    c
                } else {
                    let vb = d5 * d2 - d1 * d6;
                    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
                        at(a, ac, d2 / (d2 - d6))
                    } else {
                        let va = d3 * d6 - d5 * d4;
                        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
                            at(b, sub(c, b), (d4 - d3) / ((d4 - d3) + (d5 - d6)))
                        } else {
                            let denom = 1.0 / (va + vb + vc);
                            let (v, w) = (vb * denom, vc * denom);
                            at(at(a, ab, v), ac, w)
                        }
                    }
                }
            }
        }
    };
    let d = sub(p, closest);
    (closest, dot(d, d).sqrt())
}

/// The largest `n . p - d` over `planes`.
#[inline]
pub fn plane_bound(planes: &[[f32; 4]], p: [f32; 3]) -> f32 {
    planes
        .iter()
        .map(|n| n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - n[3])
        .fold(f32::NEG_INFINITY, f32::max)
}

/// The first `t >= 0` at which the ray `origin + t dir` is inside the hull given by `planes`
/// placed relative to `origin` (see [`HullPlanes::placed`]), if it is at most `max`. A ray
/// starting inside answers 0 (a solid hull). Exact up to `f32` rounding: the ray is clipped
/// by every plane (Cyrus-Beck).
#[inline]
pub fn clip_ray(planes: &[[f32; 4]], dir: [f32; 3], max: f32) -> Option<f32> {
    let (mut enter, mut exit) = (0f32, f32::INFINITY);
    for &[x, y, z, offset] in planes {
        // n . (origin + t dir) <= d  <=>  t (n . dir) <= offset.
        let den = x * dir[0] + y * dir[1] + z * dir[2];
        if den > 0.0 {
            exit = exit.min(offset / den);
        } else if den < 0.0 {
            enter = enter.max(offset / den);
        } else if offset < 0.0 {
            return None;
        }
        if enter > exit || enter > max {
            return None;
        }
    }
    Some(enter)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::parry_seam::to_parry_pose;
    use parry3d::math::{Pose as ParryPose, Vec3};
    use parry3d::query::{Ray, RayCast};
    use parry3d::shape::Cuboid;
    use proptest::prelude::*;

    fn cube_hull(h: f32) -> ConvexPolyhedron {
        let mut pts = Vec::new();
        for i in 0..8 {
            let s = |k: u32| if i & (1 << k) == 0 { -h } else { h };
            pts.push(Vec3::new(s(0), s(1), s(2)));
        }
        ConvexPolyhedron::from_convex_hull(&pts).unwrap()
    }

    #[test]
    fn a_cube_has_six_planes_at_its_half_extent() {
        let planes = HullPlanes::of(&cube_hull(0.5));
        assert!(planes.deviation() < 1e-6);
        // parry may split square faces; every plane still supports a face at 0.5.
        for p in planes.planes() {
            assert!((p[3] - 0.5).abs() < 1e-6, "{p:?}");
        }
        assert!((planes.plane_bound([0.0, 0.0, 0.0]) + 0.5).abs() < 1e-6);
        assert!((planes.plane_bound([2.0, 0.0, 0.0]) - 1.5).abs() < 1e-6);
    }

    proptest! {
        /// The exact distance agrees with the analytic one of a box (a hull of 8 corners).
        #[test]
        fn the_distance_matches_a_box(p in prop::array::uniform3(-2.0f32..2.0)) {
            let hull = HullPlanes::of(&cube_hull(0.4));
            let o = p.map(|x| (x.abs() - 0.4).max(0.0));
            let box_distance = (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt();
            prop_assert!((hull.distance(p) - box_distance).abs() < 1e-5,
                "{} vs {box_distance}", hull.distance(p));
            prop_assert!(hull.plane_bound(p) <= box_distance + 1e-5);
        }

        /// The clip against a box's planes matches the analytic cast against the box (parry's
        /// cuboid cast is analytic, unlike its hull cast).
        #[test]
        fn the_clip_matches_a_cuboid_cast(
            o in prop::array::uniform3(-3.0f32..3.0),
            d in prop::array::uniform3(-1.0f32..1.0),
            angle in -3.0f32..3.0,
            t in prop::array::uniform3(-0.5f32..0.5),
        ) {
            let norm = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            prop_assume!(norm > 0.1);
            let dir = [d[0] / norm, d[1] / norm, d[2] / norm];
            let hull = HullPlanes::of(&cube_hull(0.4));
            let rot = nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(nalgebra::Vector3::new(0.3, -0.5, 0.8)),
                angle as f64,
            );
            let m = rot.to_rotation_matrix();
            let r = [0, 1, 2].map(|i| [0, 1, 2].map(|k| m[(i, k)] as f32));
            let planes = hull.placed(r, t, o);
            let ours = clip_ray(&planes, dir, 100.0);
            let pose: ParryPose = to_parry_pose(&crate::math::Pose::from_parts(
                nalgebra::Translation3::new(t[0] as f64, t[1] as f64, t[2] as f64),
                rot,
            ));
            let ray = Ray::new(Vec3::new(o[0], o[1], o[2]), Vec3::new(dir[0], dir[1], dir[2]));
            let theirs = Cuboid::new(Vec3::splat(0.4)).cast_ray(&pose, &ray, 100.0, true);
            match (ours, theirs) {
                (Some(a), Some(b)) => prop_assert!((a - b).abs() < 1e-4, "{a} vs {b}"),
                (None, None) => {}
                // A ray grazing an edge may go either way within rounding.
                (a, b) => {
                    let hit = a.or(b).unwrap();
                    let p = [o[0] + hit * dir[0], o[1] + hit * dir[1], o[2] + hit * dir[2]];
                    let local = rot.inverse()
                        * nalgebra::Vector3::new((p[0] - t[0]) as f64, (p[1] - t[1]) as f64, (p[2] - t[2]) as f64);
                    prop_assert!(local.abs().max() > 0.4 - 1e-3, "{a:?} vs {b:?}: hit {local:?} is not on an edge");
                }
            }
        }
    }
}
