//! Box against box: the 15 axes of the separating axis theorem, each axis' gap a lower bound
//! of the distance.

use super::proxy::WorldProxy;
use super::segment::{dot, sub};

/// The separating-axis frame of two boxes: `b`'s centre in `a`'s axes, the rotation from
/// `b`'s axes to `a`'s, and its absolute values.
type SatFrame = ([f32; 3], [[f32; 3]; 3], [[f32; 3]; 3]);

fn sat_frame(a: &WorldProxy, b: &WorldProxy) -> SatFrame {
    let t = sub(b.c, a.c);
    let ta = [dot(t, a.axes[0]), dot(t, a.axes[1]), dot(t, a.axes[2])];
    let mut rm = [[0.0f32; 3]; 3];
    let mut ar = [[0.0f32; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            rm[i][j] = dot(a.axes[i], b.axes[j]);
            ar[i][j] = rm[i][j].abs();
        }
    }
    (ta, rm, ar)
}

/// `box_separation(a, b) > need`, stopping at the first axis that shows it (face axes
/// first) and without the square roots: an edge axis' gap `(d - ra - rb) / sqrt(len2)`
/// exceeds `need >= 0` exactly when `d - ra - rb > 0` and `(d - ra - rb)^2 > need^2 len2`.
pub fn boxes_apart(a: &WorldProxy, b: &WorldProxy, need: f32) -> bool {
    if need < 0.0 {
        return box_separation(a, b) > need;
    }
    let (ta, rm, ar) = sat_frame(a, b);
    let (ea, eb) = (a.half, b.half);
    for i in 0..3 {
        let rb = eb[0] * ar[i][0] + eb[1] * ar[i][1] + eb[2] * ar[i][2];
        if ta[i].abs() - ea[i] - rb > need {
            return true;
        }
    }
    for j in 0..3 {
        let ra = ea[0] * ar[0][j] + ea[1] * ar[1][j] + ea[2] * ar[2][j];
        let d = ta[0] * rm[0][j] + ta[1] * rm[1][j] + ta[2] * rm[2][j];
        if d.abs() - ra - eb[j] > need {
            return true;
        }
    }
    let need2 = need * need;
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            let len2 = 1.0 - rm[i][j] * rm[i][j];
            if len2 < 1e-6 {
                continue;
            }
            let ra = ea[i1] * ar[i2][j] + ea[i2] * ar[i1][j];
            let rb = eb[j1] * ar[i][j2] + eb[j2] * ar[i][j1];
            let d = (ta[i2] * rm[i1][j] - ta[i1] * rm[i2][j]).abs();
            let g = d - ra - rb;
            if g > 0.0 && g * g > need2 * len2 {
                return true;
            }
        }
    }
    false
}

/// A lower bound of the distance between two boxes: the largest gap along the 15 axes of the
/// separating axis theorem (negative when they overlap).
pub fn box_separation(a: &WorldProxy, b: &WorldProxy) -> f32 {
    let (ta, rm, ar) = sat_frame(a, b);
    let (ea, eb) = (a.half, b.half);
    let mut best = f32::NEG_INFINITY;
    for i in 0..3 {
        let rb = eb[0] * ar[i][0] + eb[1] * ar[i][1] + eb[2] * ar[i][2];
        best = best.max(ta[i].abs() - ea[i] - rb);
    }
    for j in 0..3 {
        let ra = ea[0] * ar[0][j] + ea[1] * ar[1][j] + ea[2] * ar[2][j];
        let d = ta[0] * rm[0][j] + ta[1] * rm[1][j] + ta[2] * rm[2][j];
        best = best.max(d.abs() - ra - eb[j]);
    }
    for i in 0..3 {
        let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
            // |a_i x b_j| for unit axes; near-parallel axes give no usable direction.
            let len2 = 1.0 - rm[i][j] * rm[i][j];
            if len2 < 1e-6 {
                continue;
            }
            let ra = ea[i1] * ar[i2][j] + ea[i2] * ar[i1][j];
            let rb = eb[j1] * ar[i][j2] + eb[j2] * ar[i][j1];
            let d = (ta[i2] * rm[i1][j] - ta[i1] * rm[i2][j]).abs();
            best = best.max((d - ra - rb) / len2.sqrt());
        }
    }
    best
}
