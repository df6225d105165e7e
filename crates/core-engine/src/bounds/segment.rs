//! Segments: the closest points of two (the core of every capsule test), and the proofs of
//! a convex distance along a segment (a ternary search with its Lipschitz constant).

#[inline(always)]
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The closest points of segments `p0 p1` and `q0 q1` (by clamped parameters, Ericson's
/// Real-Time Collision Detection 5.1.9).
pub fn closest_points(
    p0: [f32; 3],
    p1: [f32; 3],
    q0: [f32; 3],
    q1: [f32; 3],
) -> ([f32; 3], [f32; 3]) {
    let d1 = sub(p1, p0);
    let d2 = sub(q1, q0);
    let r = sub(p0, q0);
    let a = dot(d1, d1);
    let e = dot(d2, d2);
    let f = dot(d2, r);
    const EPS: f32 = 1e-12;
    let (s, t) = if a <= EPS && e <= EPS {
        (0.0, 0.0)
    } else if a <= EPS {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = dot(d1, r);
        if e <= EPS {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let mut s = if denom > EPS {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    let cp = [p0[0] + d1[0] * s, p0[1] + d1[1] * s, p0[2] + d1[2] * s];
    let cq = [q0[0] + d2[0] * t, q0[1] + d2[1] * t, q0[2] + d2[2] * t];
    (cp, cq)
}

/// Distance between segments `p0 p1` and `q0 q1`.
pub fn segment_distance(p0: [f32; 3], p1: [f32; 3], q0: [f32; 3], q1: [f32; 3]) -> f32 {
    let (cp, cq) = closest_points(p0, p1, q0, q1);
    let d = sub(cp, cq);
    dot(d, d).sqrt()
}

/// Ternary search steps of the capsule vs. box test (the bracket shrinks to (2/3)^n).
pub(crate) const TERNARY_STEPS: usize = 24;

/// The search of [`segment_box_below`] for any convex distance `f` along a segment of
/// length `len` (its slope bound).
pub(crate) fn convex_below(f: impl Fn(f32) -> f32, len: f32, r: f32, limit: f32) -> bool {
    let below = |x: f32| x - r < limit;
    if below(f(0.0)) || below(f(1.0)) {
        return true;
    }
    const ROUNDING: f32 = 1e-4;
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..TERNARY_STEPS {
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        let (f1, f2) = (f(m1), f(m2));
        if below(f1) || below(f2) {
            return true;
        }
        let lower = f1.max(f2) - len * (2.0 / 3.0) * (hi - lo) - ROUNDING;
        if lower - r >= limit {
            return false;
        }
        if f1 < f2 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    false
}

/// Whether a convex `f` on `[0, 1]` with slope at most `len` stays above `need`: a ternary
/// search brackets the minimum; the value at the bracket's middle less `len` times half the
/// bracket is a lower bound there. Stops as soon as that bound exceeds `need` (true) or a
/// sample is within `need` (false); false after the last step.
pub(crate) fn convex_above(f: impl Fn(f32) -> f32, len: f32, need: f32) -> bool {
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..TERNARY_STEPS {
        let m = 0.5 * (lo + hi);
        let fm = f(m);
        if fm <= need {
            return false;
        }
        if fm - len * 0.5 * (hi - lo) > need {
            return true;
        }
        let m1 = lo + (hi - lo) / 3.0;
        let m2 = hi - (hi - lo) / 3.0;
        let (f1, f2) = (f(m1), f(m2));
        if f1 <= need || f2 <= need {
            return false;
        }
        if f1 < f2 {
            hi = m2;
        } else if f1 > f2 {
            lo = m1;
        } else {
            lo = m1;
            hi = m2;
        }
    }
    false
}
