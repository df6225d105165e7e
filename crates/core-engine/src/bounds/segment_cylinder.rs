//! Segment against cylinder (a capsule's or an inner capsule's axis against a cylinder shape):
//! the exact distance along the segment, bounded by a Lipschitz search.

use super::proxy::WorldProxy;
use super::segment::{convex_above, convex_below, dot, sub};

/// A placed cylinder: axis middle `m`, unit axis `u`, half height `h`, radius `r`.
#[derive(Debug, Clone, Copy)]
pub struct Cylinder {
    m: [f32; 3],
    u: [f32; 3],
    h: f32,
    r: f32,
}

impl Cylinder {
    /// The cylinder of a placed proxy (from its capsule's segment and radius), if it is one
    /// with an axis of positive length.
    #[inline]
    pub fn of(p: &WorldProxy) -> Option<Self> {
        if !p.cylinder {
            return None;
        }
        let (p0, p1, r) = p.capsule?;
        let d = sub(p1, p0);
        let len = dot(d, d).sqrt();
        if len.is_nan() || len <= 0.0 {
            return None;
        }
        let inv = 1.0 / len;
        Some(Self {
            m: [
                0.5 * (p0[0] + p1[0]),
                0.5 * (p0[1] + p1[1]),
                0.5 * (p0[2] + p1[2]),
            ],
            u: [d[0] * inv, d[1] * inv, d[2] * inv],
            h: 0.5 * len,
            r,
        })
    }

    /// The distance from the point at parameter `t` of segment `p0 p1` to the cylinder,
    /// and the segment's length. Worked in the cylinder's frame: the axial coordinate and
    /// the radial vector are linear in `t`.
    fn distance_along(&self, p0: [f32; 3], p1: [f32; 3]) -> (impl Fn(f32) -> f32, f32) {
        let split = |p: [f32; 3]| {
            let v = sub(p, self.m);
            let y = dot(v, self.u);
            (
                y,
                [
                    v[0] - y * self.u[0],
                    v[1] - y * self.u[1],
                    v[2] - y * self.u[2],
                ],
            )
        };
        let ((ya, wa), (ye, we)) = (split(p0), split(p1));
        let (dy, dw) = (ye - ya, sub(we, wa));
        let (h, r) = (self.h, self.r);
        let f = move |t: f32| {
            let w = [wa[0] + dw[0] * t, wa[1] + dw[1] * t, wa[2] + dw[2] * t];
            let radial = (dot(w, w).sqrt() - r).max(0.0);
            let axial = ((ya + dy * t).abs() - h).max(0.0);
            (radial * radial + axial * axial).sqrt()
        };
        let d = sub(p1, p0);
        (f, dot(d, d).sqrt())
    }
}

/// Whether segment `p0 p1` is farther than `need` from the cylinder (the search of
/// [`segment_box_apart`](super::segment_box::segment_box_apart) on the point-to-cylinder distance, which is convex along the
/// segment too).
pub fn segment_cylinder_apart(p0: [f32; 3], p1: [f32; 3], c: &Cylinder, need: f32) -> bool {
    let (f, len) = c.distance_along(p0, p1);
    convex_above(f, len, need)
}

/// Whether the smallest sampled distance from segment `p0 p1` to the cylinder, less `r`, is
/// below `limit` (the search of [`segment_box_below`](super::segment_box::segment_box_below)).
pub fn segment_cylinder_below(
    p0: [f32; 3],
    p1: [f32; 3],
    c: &Cylinder,
    r: f32,
    limit: f32,
) -> bool {
    let (f, len) = c.distance_along(p0, p1);
    convex_below(f, len, r, limit)
}
