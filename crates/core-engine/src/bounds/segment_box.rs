//! Segment against box (a capsule against an oriented box): the box's face axes first, then a
//! ternary search on the convex distance along the segment, corrected by its Lipschitz
//! constant, so that "apart" and "below" are proofs.

use super::proxy::WorldProxy;
use super::segment::{TERNARY_STEPS, convex_above, convex_below, dot, sub};

/// The distance from the point at parameter `t` of segment `p0 p1` to box `b` (worked in
/// the box's frame), and the segment's length.
fn box_distance_along(p0: [f32; 3], p1: [f32; 3], b: &WorldProxy) -> (impl Fn(f32) -> f32, f32) {
    let local = |p: [f32; 3]| {
        let d = sub(p, b.c);
        [dot(d, b.axes[0]), dot(d, b.axes[1]), dot(d, b.axes[2])]
    };
    let (a, e) = (local(p0), local(p1));
    let d = sub(e, a);
    let h = b.half;
    let f = move |t: f32| {
        let mut s = 0.0f32;
        for k in 0..3 {
            let x = ((a[k] + d[k] * t).abs() - h[k]).max(0.0);
            s += x * x;
        }
        s.sqrt()
    };
    (f, dot(d, d).sqrt())
}

/// Whether `segment_box_upper(p0, p1, b) - r < limit`, with early exits: `true` at the first
/// sampled distance `d` with `d - r < limit` (the smallest sample then passes too, the
/// subtraction being monotone), `false` once a Lipschitz lower bound of the distance in
/// the bracket (every bracket point lies within 2/3 of its width of both samples; the
/// segment's length bounds the slope), less a rounding margin, shows that no sample can get
/// there. `false` is the "not known" answer, so the second exit is safe in any case.
pub fn segment_box_below(p0: [f32; 3], p1: [f32; 3], b: &WorldProxy, r: f32, limit: f32) -> bool {
    let (f, len) = box_distance_along(p0, p1, b);
    convex_below(f, len, r, limit)
}

/// An upper bound of the distance from segment `p0 p1` to box `b`: the smallest distance
/// sampled by a ternary search for the minimum.
pub fn segment_box_upper(p0: [f32; 3], p1: [f32; 3], b: &WorldProxy) -> f32 {
    let (f, _) = box_distance_along(p0, p1, b);
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    let mut best = f(0.0).min(f(1.0));
    for _ in 0..TERNARY_STEPS {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        let (f1, f2) = (f(m1), f(m2));
        best = best.min(f1).min(f2);
        if best <= 0.0 {
            return 0.0;
        }
        if f1 < f2 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    best
}

/// Whether segment `p0 p1` is farther than `need` from box `b`. The distance along the
/// segment is convex, so a ternary search brackets its minimum; the value at the bracket's
/// middle less the Lipschitz constant (the segment's length) times half the bracket is a
/// lower bound. Stops as soon as that bound exceeds `need` (apart) or a sampled distance is
/// within `need` (not apart).
pub fn segment_box_apart(p0: [f32; 3], p1: [f32; 3], b: &WorldProxy, need: f32) -> bool {
    let local = |p: [f32; 3]| {
        let d = sub(p, b.c);
        [dot(d, b.axes[0]), dot(d, b.axes[1]), dot(d, b.axes[2])]
    };
    let (a, e) = (local(p0), local(p1));
    let h = b.half;
    // Face axes of the box first: the segment's extent along each against the box's.
    let mut face = f32::NEG_INFINITY;
    for k in 0..3 {
        let (lo, hi) = (a[k].min(e[k]), a[k].max(e[k]));
        face = face.max(lo - h[k]).max(-h[k] - hi);
    }
    if face > need {
        return true;
    }
    let d = sub(e, a);
    let f = |t: f32| {
        let mut s = 0.0f32;
        for k in 0..3 {
            let x = ((a[k] + d[k] * t).abs() - h[k]).max(0.0);
            s += x * x;
        }
        s.sqrt()
    };
    convex_above(f, dot(d, d).sqrt(), need)
}

/// A lower bound of the distance from segment `p0 p1` to box `b` within `1e-6` of the
/// truth (bisection on [`segment_box_apart`]; for tests and diagnostics).
pub fn segment_box_distance(p0: [f32; 3], p1: [f32; 3], b: &WorldProxy) -> f32 {
    let (mut lo, mut hi) = (0.0f32, 10.0f32);
    if !segment_box_apart(p0, p1, b, 0.0) {
        return 0.0;
    }
    while hi - lo > 1e-6 {
        let m = 0.5 * (lo + hi);
        if segment_box_apart(p0, p1, b, m) {
            lo = m;
        } else {
            hi = m;
        }
    }
    lo
}
