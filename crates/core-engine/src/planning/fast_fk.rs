//! Forward kinematics in `f32`, specialised for the planning check (the CAPT/VAMP recipe):
//! joint origins precomputed as `f32` 3x4 transforms, the sines and cosines of eight joints
//! at once ([`sin_cos_lanes`]), link poses composed as plain 3x3 + 3 arrays, and sphere
//! centres written straight into structure-of-arrays buffers (`x`, `y`, `z`), no nalgebra
//! isometries on the way.
//!
//! Accuracy: the joint angle is reduced in `f64`, its sine and cosine come out within
//! `2.5e-7` of libm's; the chain of `f32` products then stays within a few `1e-6` m over a
//! metre-scale arm
//! (tested below against [`RobotModel::forward_kinematics`] at `1e-5` m for every sphere
//! centre). The checker adds [`FK_SLACK`] to every planning radius so that rounding never
//! makes the sphere check unconservative.

use crate::math::Pose;
use crate::robot::{JointKind, RobotModel};

/// Added to every sphere radius of the `f32` checks, metres: bounds the `f32` rounding of
/// [`FastFk`] (tested at 1e-5 m) with a margin.
pub const FK_SLACK: f32 = 2e-5;

pub use crate::bounds::Affine32;

/// `(sin x, cos x)` in `f64` within a few `1e-16` for `|x|` up to about `1e6` (the libm call
/// was a tenth of a planning check): reduction by multiples of pi/2 (two-part constant),
/// then Taylor polynomials on `[-pi/4, pi/4]` (truncation below `1e-16`). Rounded to `f32`
/// afterwards, so this is exact enough.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !x.is_finite() || x.abs() > 1e6 {
        return x.sin_cos();
    }
    const PIO2_HI: f64 = 1.570_796_326_734_125_6; // first 33 bits of pi/2
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11; // pi/2 - PIO2_HI
    // Round to nearest (ties to even) by the 1.5 * 2^52 shift: no libm `round` call on
    // targets without SSE4.1, exact for |y| < 2^51.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let k = (x * std::f64::consts::FRAC_2_PI + SHIFT) - SHIFT;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let r2 = r * r;
    // sin r = r (1 - r^2/3! + r^4/5! - ... - r^14/15!), cos r = 1 - r^2/2! + ... + r^16/16!.
    let s = r
        * (1.0
            + r2 * (-1.0 / 6.0
                + r2 * (1.0 / 120.0
                    + r2 * (-1.0 / 5040.0
                        + r2 * (1.0 / 362_880.0
                            + r2 * (-1.0 / 39_916_800.0
                                + r2 * (1.0 / 6_227_020_800.0
                                    + r2 * (-1.0 / 1_307_674_368_000.0))))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0
                            + r2 * (1.0 / 479_001_600.0
                                + r2 * (-1.0 / 87_178_291_200.0
                                    + r2 * (1.0 / 20_922_789_888_000.0))))))));
    // Quadrant without branches (random angles mispredict a `match`): 0 (s, c),
    // 1 (c, -s), 2 (-s, -c), 3 (-c, s).
    let q = (k as i64) as u64;
    let swap = q & 1 != 0;
    let (s0, c0) = if swap { (c, s) } else { (s, c) };
    let sign = |negative: bool| f64::from_bits(((negative as u64) << 63) | 1f64.to_bits());
    (s0 * sign(q & 2 != 0), c0 * sign(q.wrapping_add(1) & 2 != 0))
}

/// Lanes of [`sin_cos_lanes`]: the joints of up to this many links are taken at once.
const LANES: usize = 8;

/// `(sin x, cos x)` of eight angles in `f32`, within 2.5e-7 of libm (tested): the reduction
/// of [`sin_cos`] by multiples of pi/2 in `f64` (exact enough for any joint angle), then
/// the short `f32` polynomials of Cephes' `sinf`/`cosf` on `[-pi/4, pi/4]` and the quadrant
/// from the bits of the shifted quotient. Written lane-wise without branches, so the
/// compiler runs the lanes as vectors; the separate Horner chains of a joint loop were a
/// fifth of a planning check. Lanes with `|x| > 1e6` or non-finite `x` take libm.
#[inline]
pub fn sin_cos_lanes(x: &[f64; LANES]) -> ([f32; LANES], [f32; LANES]) {
    const PIO2_HI: f64 = 1.570_796_326_734_125_6;
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let mut r = [0.0f32; LANES];
    let mut q = [0u32; LANES];
    for i in 0..LANES {
        let y = x[i] * std::f64::consts::FRAC_2_PI + SHIFT;
        q[i] = y.to_bits() as u32;
        let k = y - SHIFT;
        r[i] = ((x[i] - k * PIO2_HI) - k * PIO2_LO) as f32;
    }
    // The polynomials, then the quadrant by bit masks: separate loops of plain lane
    // arithmetic, which the compiler turns into vector instructions (with the select and
    // the sign flips in one loop body it kept every lane scalar).
    let (mut s, mut c) = ([0.0f32; LANES], [0.0f32; LANES]);
    for i in 0..LANES {
        let (r, z) = (r[i], r[i] * r[i]);
        s[i] = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
        c[i] = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    }
    let (mut sin, mut cos) = ([0.0f32; LANES], [0.0f32; LANES]);
    for i in 0..LANES {
        // Quadrant 0 (s, c), 1 (c, -s), 2 (-s, -c), 3 (-c, s).
        let swap = (q[i] & 1).wrapping_neg();
        let (sb, cb) = (s[i].to_bits(), c[i].to_bits());
        let (s0, c0) = ((sb & !swap) | (cb & swap), (cb & !swap) | (sb & swap));
        sin[i] = f32::from_bits(s0 ^ ((q[i] & 2) << 30));
        cos[i] = f32::from_bits(c0 ^ ((q[i].wrapping_add(1) & 2) << 30));
    }
    let far = x
        .iter()
        .fold(false, |far, x| far | x.is_nan() | (x.abs() > 1e6));
    if far {
        for i in 0..LANES {
            if x[i].is_nan() || x[i].abs() > 1e6 {
                let (s, c) = x[i].sin_cos();
                (sin[i], cos[i]) = (s as f32, c as f32);
            }
        }
    }
    (sin, cos)
}

/// A pose as four columns of four lanes (the rotation's three, then the translation; the
/// fourth lane 0), the working form of the chain: a column is one vector, so a product is a
/// few vector multiplies and adds. Each entry is the same sum of the same products, in the
/// same order, as [`Affine32`]'s row-major arithmetic: the results are equal bit for bit.
#[derive(Debug, Clone, Copy)]
struct Columns([[f32; 4]; 4]);

#[inline(always)]
fn scale(v: [f32; 4], k: f32) -> [f32; 4] {
    [v[0] * k, v[1] * k, v[2] * k, v[3] * k]
}

#[inline(always)]
fn add(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}

#[inline(always)]
fn sub(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}

impl Columns {
    #[inline(always)]
    fn of(a: &Affine32) -> Self {
        let r = &a.r;
        Self([
            [r[0], r[3], r[6], 0.0],
            [r[1], r[4], r[7], 0.0],
            [r[2], r[5], r[8], 0.0],
            [a.t[0], a.t[1], a.t[2], 0.0],
        ])
    }

    #[inline(always)]
    fn affine(&self) -> Affine32 {
        let c = &self.0;
        Affine32 {
            r: [
                c[0][0], c[1][0], c[2][0], c[0][1], c[1][1], c[2][1], c[0][2], c[1][2], c[2][2],
            ],
            t: [c[3][0], c[3][1], c[3][2]],
        }
    }

    /// The rotation applied to `v`: `col_0 v_0 + col_1 v_1 + col_2 v_2`.
    #[inline(always)]
    fn along(&self, v: [f32; 3]) -> [f32; 4] {
        let c = &self.0;
        add(add(scale(c[0], v[0]), scale(c[1], v[1])), scale(c[2], v[2]))
    }

    /// `self * (R, 0)` for a row-major rotation `r` (the translation kept).
    #[inline(always)]
    fn rotated(&self, r: &[f32; 9]) -> Self {
        let col = |j: usize| self.along([r[j], r[3 + j], r[6 + j]]);
        Self([col(0), col(1), col(2), self.0[3]])
    }

    /// `self * o`.
    #[inline(always)]
    fn compose(&self, o: &Affine32) -> Self {
        let mut out = self.rotated(&o.r);
        out.0[3] = self.translated(&o.t).0[3];
        out
    }

    /// `self * (I, t)`.
    #[inline(always)]
    fn translated(&self, t: &[f32; 3]) -> Self {
        let mut out = *self;
        out.0[3] = add(self.along(*t), self.0[3]);
        out
    }
}

#[derive(Debug, Clone, Copy)]
enum Motion {
    Fixed,
    /// About a coordinate axis (`axis` 0, 1, 2 for x, y, z; `negative` for the opposite
    /// direction): the rotation only mixes two columns of the pose (the same products as
    /// the general case without the zeros).
    RevoluteUnit {
        axis: usize,
        negative: bool,
    },
    Revolute([f64; 3]),
    Prismatic([f32; 3]),
}

#[derive(Debug, Clone, Copy)]
enum Source {
    Zero,
    Slot(usize),
    Mimic {
        slot: usize,
        multiplier: f64,
        offset: f64,
    },
}

#[derive(Debug, Clone)]
struct FkLink {
    parent: usize,
    origin: Affine32,
    /// The origin has the identity rotation (only its translation applies).
    translation_only: bool,
    motion: Motion,
    source: Source,
    /// The link whose pose this entry writes.
    link: usize,
    /// For a revolute joint: its entry in [`FastFk`]'s `angles` (the sines and cosines are
    /// taken for those alone, [`LANES`] at a time).
    angle: usize,
}

/// `f32` forward kinematics for one model (links in tree order, as the model's), for the
/// links with geometry: a link without shapes on a fixed joint is folded into its children's
/// joint origins (a flange between a wrist and a hand), and one without shapes below which
/// no link has any (a tool frame) is left out; their entries in `poses` are not written.
#[derive(Debug, Clone)]
pub struct FastFk {
    base: Affine32,
    /// The computed links, in tree order.
    links: Vec<FkLink>,
    /// The joint values of the computed revolute links, in their order (`FkLink::angle`).
    angles: Vec<Source>,
    /// Per link: its parent in the model's tree (`None` for the root).
    tree_parent: Vec<Option<usize>>,
    dof: usize,
}

impl FastFk {
    /// Precomputes the joint origins of `model` with the root link at `base`.
    pub fn new(model: &RobotModel, base: &Pose) -> Self {
        let joints = model.joints();
        let slot_of = |j: usize| model.independent.iter().position(|&k| k == j);
        let links = model
            .links()
            .iter()
            .skip(1)
            .map(|link| {
                let k = link.parent_joint.expect("only the root has no parent");
                let joint = &joints[k];
                let a = joint.axis.into_inner();
                let motion = match joint.kind {
                    JointKind::Fixed => Motion::Fixed,
                    JointKind::Revolute | JointKind::Continuous => {
                        let v = [a.x, a.y, a.z];
                        let unit = (0..3)
                            .find(|&k| v[k].abs() == 1.0 && (0..3).all(|m| m == k || v[m] == 0.0));
                        match unit {
                            Some(axis) => Motion::RevoluteUnit {
                                axis,
                                negative: v[axis] < 0.0,
                            },
                            None => Motion::Revolute(v),
                        }
                    }
                    JointKind::Prismatic => Motion::Prismatic([a.x as f32, a.y as f32, a.z as f32]),
                };
                let source = if joint.kind == JointKind::Fixed {
                    Source::Zero
                } else if let Some(m) = joint.mimic {
                    match slot_of(m.leader) {
                        Some(slot) => Source::Mimic {
                            slot,
                            multiplier: m.multiplier,
                            offset: m.offset,
                        },
                        None => Source::Zero,
                    }
                } else {
                    slot_of(k).map_or(Source::Zero, Source::Slot)
                };
                let origin = Affine32::from_pose(&joint.origin);
                FkLink {
                    parent: joint.parent,
                    translation_only: origin.r == Affine32::IDENTITY.r,
                    origin,
                    motion,
                    source,
                    link: joint.child,
                    angle: 0,
                }
            })
            .collect();
        let tree_parent = model
            .links()
            .iter()
            .map(|l| l.parent_joint.map(|j| joints[j].parent))
            .collect();
        let mut links = Self::for_geometry(model, links);
        let mut angles = Vec::new();
        for link in &mut links {
            if matches!(
                link.motion,
                Motion::RevoluteUnit { .. } | Motion::Revolute(_)
            ) {
                link.angle = angles.len();
                angles.push(link.source);
            }
        }
        Self {
            base: Affine32::from_pose(base),
            links,
            angles,
            tree_parent,
            dof: model.dof(),
        }
    }

    /// The entries worth computing (see [`FastFk`]): links without shapes on fixed joints
    /// folded into their children, then links without shapes and without computed children
    /// dropped, last first (a chain of them goes whole). Folding composes two `f32` origins
    /// once, which changes the poses by rounding only (well inside [`FK_SLACK`]).
    fn for_geometry(model: &RobotModel, mut links: Vec<FkLink>) -> Vec<FkLink> {
        let bare = |l: usize| model.links()[l].shapes.is_empty();
        let mut keep = vec![true; links.len()];
        for i in 0..links.len() {
            let l = links[i].link;
            if !bare(l) || !matches!(links[i].motion, Motion::Fixed) {
                continue;
            }
            let (parent, origin) = (links[i].parent, links[i].origin);
            for child in links.iter_mut().skip(i + 1).filter(|c| c.parent == l) {
                child.origin = origin.compose(&child.origin);
                child.parent = parent;
                child.translation_only = child.origin.r == Affine32::IDENTITY.r;
            }
            keep[i] = false;
        }
        for i in (0..links.len()).rev() {
            let l = links[i].link;
            let parent_of_kept = (i + 1..links.len()).any(|k| keep[k] && links[k].parent == l);
            if bare(l) && !parent_of_kept {
                keep[i] = false;
            }
        }
        links
            .into_iter()
            .zip(keep)
            .filter_map(|(link, keep)| keep.then_some(link))
            .collect()
    }

    /// The parent link of link `l` (`None` for the root or an index out of range).
    pub fn parent(&self, l: usize) -> Option<usize> {
        self.tree_parent.get(l).copied().flatten()
    }

    /// Number of links.
    pub fn link_count(&self) -> usize {
        self.tree_parent.len()
    }

    /// Number of links whose poses are computed (see [`FastFk`]).
    pub fn computed_links(&self) -> usize {
        self.links.len()
    }

    /// Writes the pose of every link with geometry (and of the links between them) for `q`
    /// into `poses` (one entry per link; see [`FastFk`] for those not written); false when
    /// `q` or `poses` has the wrong length.
    #[inline]
    pub fn poses(&self, q: &[f64], poses: &mut [Affine32]) -> bool {
        if q.len() != self.dof || poses.len() != self.tree_parent.len() {
            return false;
        }
        poses[0] = self.base;
        let value_of = |source: Source| match source {
            Source::Zero => 0.0,
            Source::Slot(s) => q[s],
            Source::Mimic {
                slot,
                multiplier,
                offset,
            } => multiplier * q[slot] + offset,
        };
        // The last pose stays in registers, as columns: in a chain the next link's parent is
        // the link just computed.
        let (mut last, mut last_link) = (Columns::of(&self.base), 0);
        // The sines and cosines of the revolute joints, a block of `LANES` taken when the
        // first of its joints comes (one block for most arms).
        let (mut sin, mut cos) = ([0.0f32; LANES], [0.0f32; LANES]);
        let mut block = usize::MAX;
        for link in &self.links {
            let parent = if link.parent == last_link {
                last
            } else {
                Columns::of(&poses[link.parent])
            };
            let mut pose = if link.translation_only {
                parent.translated(&link.origin.t)
            } else {
                parent.compose(&link.origin)
            };
            let revolute = matches!(
                link.motion,
                Motion::RevoluteUnit { .. } | Motion::Revolute(_)
            );
            if revolute && link.angle / LANES != block {
                block = link.angle / LANES;
                let mut values = [0.0f64; LANES];
                for (v, &source) in values.iter_mut().zip(&self.angles[block * LANES..]) {
                    *v = value_of(source);
                }
                (sin, cos) = sin_cos_lanes(&values);
            }
            // Read for every link (a fixed or prismatic one has entry 0 and ignores it).
            let (s, c) = (sin[link.angle % LANES], cos[link.angle % LANES]);
            match link.motion {
                Motion::Fixed => {}
                Motion::RevoluteUnit { axis, negative } => {
                    let s = if negative { -s } else { s };
                    // Rotating about axis k mixes columns i = k + 1 and j = k + 2 (mod 3):
                    // col_i' = c col_i + s col_j, col_j' = c col_j - s col_i.
                    let (i, j) = match axis {
                        0 => (1, 2),
                        1 => (2, 0),
                        _ => (0, 1),
                    };
                    let (x, y) = (pose.0[i], pose.0[j]);
                    pose.0[i] = add(scale(x, c), scale(y, s));
                    pose.0[j] = sub(scale(y, c), scale(x, s));
                }
                Motion::Revolute(a) => {
                    // Rodrigues in f64 (nine products), rounded once.
                    let (s, c) = (s as f64, c as f64);
                    let v = 1.0 - c;
                    let m = [
                        c + v * a[0] * a[0],
                        v * a[0] * a[1] - s * a[2],
                        v * a[0] * a[2] + s * a[1],
                        v * a[1] * a[0] + s * a[2],
                        c + v * a[1] * a[1],
                        v * a[1] * a[2] - s * a[0],
                        v * a[2] * a[0] - s * a[1],
                        v * a[2] * a[1] + s * a[0],
                        c + v * a[2] * a[2],
                    ];
                    pose = pose.rotated(&m.map(|x| x as f32));
                }
                Motion::Prismatic(a) => {
                    let d = value_of(link.source) as f32;
                    pose.0[3] = add(pose.0[3], scale(pose.along(a), d));
                }
            }
            poses[link.link] = pose.affine();
            (last, last_link) = (pose, link.link);
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::pose_from_xyz_rpy;
    use crate::planning::rng::Rng;
    use crate::planning::spheres::SphereModel;
    use crate::planning::test_support::arm;
    use nalgebra::Point3;

    #[test]
    fn sin_cos_matches_libm() {
        let mut rng = Rng::new(9);
        for i in 0..200_000 {
            let x = match i % 3 {
                0 => rng.uniform(-7.0, 7.0),
                1 => rng.uniform(-1e3, 1e3),
                _ => (i as f64 - 1e5) * std::f64::consts::FRAC_PI_4,
            };
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            let tol = 4e-16 * x.abs().max(1.0);
            assert!(
                (s - s0).abs() <= tol && (c - c0).abs() <= tol,
                "x {x}: {s} {c} vs {s0} {c0}"
            );
        }
        assert!(sin_cos(f64::NAN).0.is_nan());
        assert_eq!(sin_cos(1e300), 1e300f64.sin_cos());
    }

    #[test]
    fn sin_cos_lanes_match_libm() {
        let mut rng = Rng::new(12);
        let mut worst = 0.0f64;
        for i in 0..40_000 {
            let x: [f64; LANES] = std::array::from_fn(|k| match (i + k) % 4 {
                0 => rng.uniform(-7.0, 7.0),
                1 => rng.uniform(-1e3, 1e3),
                2 => ((i * LANES + k) as f64 - 1.6e5) * std::f64::consts::FRAC_PI_4,
                _ => rng.uniform(-1e6, 1e6),
            });
            let (s, c) = sin_cos_lanes(&x);
            for k in 0..LANES {
                let (s0, c0) = x[k].sin_cos();
                worst = worst
                    .max((s[k] as f64 - s0).abs())
                    .max((c[k] as f64 - c0).abs());
            }
        }
        assert!(worst < 2.5e-7, "worst {worst}");
        // Lanes past the reduction's range or not finite take libm, each on its own.
        let x = [f64::NAN, f64::INFINITY, 1e300, -2e6, 0.5, 0.0, 1e6, -1e6];
        let (s, c) = sin_cos_lanes(&x);
        assert!(s[0].is_nan() && c[0].is_nan() && s[1].is_nan() && c[1].is_nan());
        for k in 2..LANES {
            let (s0, c0) = x[k].sin_cos();
            assert!((s[k] as f64 - s0).abs() < 2.5e-7 && (c[k] as f64 - c0).abs() < 2.5e-7);
        }
    }

    #[test]
    fn f32_fk_agrees_with_the_model_for_every_sphere_centre() {
        let model = arm();
        let spheres = SphereModel::new(&model);
        let base = pose_from_xyz_rpy([0.3, -0.2, 0.1], [0.05, -0.1, 0.7]);
        let fk = FastFk::new(&model, &base);
        let mut p32 = vec![Affine32::IDENTITY; fk.link_count()];
        let mut p64 = model.pose_buffer();
        let mut rng = Rng::new(3);
        let mut worst = 0.0f64;
        for _ in 0..2000 {
            let q: Vec<f64> = model
                .independent_joints()
                .map(|j| rng.uniform(j.limits.lower, j.limits.upper))
                .collect();
            assert!(fk.poses(&q, &mut p32));
            model.forward_kinematics_from(&base, &q, &mut p64).unwrap();
            for (l, ls) in spheres.links().iter().enumerate() {
                for s in &ls.spheres {
                    let want = p64[l] * Point3::from(s.center);
                    let c = s.center;
                    let got = p32[l].apply([c.x as f32, c.y as f32, c.z as f32]);
                    worst = worst.max(miss(got, want));
                }
            }
        }
        assert!(worst < 1e-5, "worst sphere centre error {worst} m");
        assert!((worst as f32) < FK_SLACK);
        assert!(!fk.poses(&[0.0; 5], &mut p32), "wrong length is refused");
    }

    /// How far an `f32` point lies from the `f64` one it should be, metres.
    fn miss(got: [f32; 3], want: Point3<f64>) -> f64 {
        (Point3::new(got[0] as f64, got[1] as f64, got[2] as f64) - want).norm()
    }

    /// On the UR5 and the Panda (fixed flanges, tool frames, a mimic finger): every link
    /// with shapes where the model puts it, with the bare links folded or left out.
    #[test]
    fn folded_fk_places_every_link_with_shapes_on_the_real_robots() {
        use crate::planning::test_support::vendored_model;
        for urdf in [
            "ur_description/urdf/ur5_robot.urdf",
            "panda_description/urdf/panda.urdf",
        ] {
            let model = vendored_model(urdf);
            let base = pose_from_xyz_rpy([0.1, 0.2, -0.3], [0.3, 0.2, -0.4]);
            let fk = FastFk::new(&model, &base);
            assert!(
                fk.computed_links() < model.links().len() - 1,
                "{urdf}: nothing folded"
            );
            let mut p32 = vec![Affine32::IDENTITY; fk.link_count()];
            let mut p64 = model.pose_buffer();
            let mut rng = Rng::new(5);
            let mut worst = 0.0f64;
            for _ in 0..500 {
                let q: Vec<f64> = model
                    .independent_joints()
                    .map(|j| rng.uniform(j.limits.lower.max(-4.0), j.limits.upper.min(4.0)))
                    .collect();
                assert!(fk.poses(&q, &mut p32));
                model.forward_kinematics_from(&base, &q, &mut p64).unwrap();
                for (l, link) in model.links().iter().enumerate() {
                    if link.shapes.is_empty() {
                        continue;
                    }
                    // The link frame's origin and its three unit points.
                    for v in [
                        [0.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0],
                        [0.0, 1.0, 0.0],
                        [0.0, 0.0, 1.0],
                    ] {
                        let want = p64[l] * Point3::new(v[0], v[1], v[2]);
                        let got = p32[l].apply(v.map(|c| c as f32));
                        worst = worst.max(miss(got, want));
                    }
                }
            }
            assert!(worst < 1e-5, "{urdf}: worst error {worst} m");
            // The tree's parents are the model's, folded links included.
            for (l, link) in model.links().iter().enumerate() {
                let want = link.parent_joint.map(|j| model.joints()[j].parent);
                assert_eq!(fk.parent(l), want, "{urdf}: parent of {}", link.name);
            }
        }
    }

    /// The same chain with every fast path turned off (general Rodrigues, full compose).
    fn general(fk: &FastFk) -> FastFk {
        let mut g = fk.clone();
        for link in &mut g.links {
            link.translation_only = false;
            if let Motion::RevoluteUnit { axis, negative } = link.motion {
                let mut a = [0.0; 3];
                a[axis] = if negative { -1.0 } else { 1.0 };
                link.motion = Motion::Revolute(a);
            }
        }
        g
    }

    #[test]
    fn unit_axis_and_translation_fast_paths_equal_the_general_chain() {
        let model = arm();
        let base = pose_from_xyz_rpy([0.3, -0.2, 0.1], [0.05, -0.1, 0.7]);
        let fk = FastFk::new(&model, &base);
        assert!(
            fk.links
                .iter()
                .any(|l| matches!(l.motion, Motion::RevoluteUnit { .. }))
        );
        assert!(fk.links.iter().any(|l| l.translation_only));
        // Negative axes too: flip every unit axis.
        let mut flipped = fk.clone();
        for link in &mut flipped.links {
            if let Motion::RevoluteUnit { negative, .. } = &mut link.motion {
                *negative = !*negative;
            }
        }
        let mut rng = Rng::new(11);
        for fast in [fk, flipped] {
            let slow = general(&fast);
            let mut a = vec![Affine32::IDENTITY; fast.link_count()];
            let mut b = a.clone();
            for _ in 0..2000 {
                let q: Vec<f64> = model
                    .independent_joints()
                    .map(|j| rng.uniform(j.limits.lower - 1.0, j.limits.upper + 1.0))
                    .collect();
                assert!(fast.poses(&q, &mut a));
                assert!(slow.poses(&q, &mut b));
                for (x, y) in a.iter().zip(&b) {
                    // The same products less those with zeros: equal up to the sign of zero.
                    assert_eq!(x.r, y.r, "q {q:?}");
                    assert_eq!(x.t, y.t, "q {q:?}");
                }
            }
        }
    }

    #[test]
    fn affine_inverse_and_compose() {
        let pose = pose_from_xyz_rpy([0.3, -0.2, 0.1], [0.5, -0.1, 0.7]);
        let a = Affine32::from_pose(&pose);
        let id = a.compose(&a.inverse());
        for (x, y) in id.r.iter().zip(&Affine32::IDENTITY.r) {
            assert!((x - y).abs() < 1e-6);
        }
        assert!(id.t.iter().all(|t| t.abs() < 1e-6));
    }
}
