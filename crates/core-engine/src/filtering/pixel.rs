//! The per-pixel static filter of a fixed camera: O(1) per point, no spatial search.
//!
//! The baseline is one depth per pixel: the median of that pixel's valid values over K frames
//! captured with no intruder (a pixel valid in fewer than a fraction of them has no baseline).
//! A point, known by its pixel `i` and its depth `d`, is **static** when
//!
//! 1. the baseline at `i` is valid and `d >= B_i - tol(B_i)`: at or beyond the baseline
//!    surface. Beyond it means background revealed, a surface the baseline could not see
//!    because something stood in front of it then (the robot, a part since picked). With
//!    [`PixelBackground::accept_farther`] off this is `|d - B_i| <= tol(B_i)` instead; or
//! 2. some 8-neighbour `j` of `i` has a valid baseline with `|d - B_j| <= tol(B_j)`: the same
//!    surface seen one pixel off (edges jitter by a pixel between frames, and this fills
//!    single-pixel holes of the baseline).
//!
//! Otherwise it is **dynamic**, in particular where the baseline pixel and its neighbours
//! have no valid depth: a point in front of a surface the baseline never measured (out of
//! range, a dropout region) is evidence of something, not of background. The price of rule 1
//! is that an intruder standing exactly where the baseline's occluder stood, but farther than
//! it, is taken for background: capture the baseline with the robot out of the way where
//! that matters.
//!
//! The tolerance comes from a [`DepthNoiseModel`], `tol(d) = a + b d^2`.

use crate::error::{CoreError, Result};
use crate::sensing::{CameraModel, DepthProjector, PointCloud};

use super::util::{check_cloud, retain_dynamic_pixels};

/// Depth tolerance of the per-pixel filter: `tol(d) = a + b * d^2`, metres.
///
/// The defaults fit a Kinect v2 (time of flight) over its 0.5 to 4.5 m range: its random
/// depth noise is about 1.5 mm at 1 m growing to about 5 mm at 4 m, and its systematic
/// errors (multipath near corners, temperature drift, flying pixels at edges) reach about a
/// centimetre. `a = 0.01 m` covers the distance-independent part with margin; `b = 0.0025 /m`
/// adds the growth with distance, giving 1.25 cm at 1 m, 2 cm at 2 m, 3.25 cm at 3 m and
/// 5 cm at 4 m, about 3 sigma of the noise plus the systematic part. An object closer than
/// that to the background is not separable from it by depth alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DepthNoiseModel {
    /// Constant part, metres.
    pub a: f32,
    /// Quadratic part, per metre (`b * d^2` is metres).
    pub b: f32,
}

impl Default for DepthNoiseModel {
    fn default() -> Self {
        Self::KINECT_V2
    }
}

impl DepthNoiseModel {
    /// The defaults, fitted to a Kinect v2 (see the type's documentation).
    pub const KINECT_V2: Self = Self { a: 0.01, b: 0.0025 };

    /// The tolerance for a camera with Kinect-like `noise`: [`Self::KINECT_V2`], fitted to the
    /// default noise, widened in proportion where the camera is noisier (the larger of the
    /// two ratios of its `sigma_a` and `sigma_b` to the default's), never narrowed.
    pub fn covering(noise: &crate::sensing::KinectNoise) -> Self {
        let reference = crate::sensing::KinectNoise::default();
        let scale = (noise.sigma_a / reference.sigma_a)
            .max(noise.sigma_b / reference.sigma_b)
            .max(1.0);
        Self {
            a: (Self::KINECT_V2.a as f64 * scale) as f32,
            b: (Self::KINECT_V2.b as f64 * scale) as f32,
        }
    }

    /// The tolerance at depth `d`, metres (NaN for a NaN depth, so comparisons fail).
    #[inline]
    pub fn tolerance(&self, d: f32) -> f32 {
        self.a + self.b * d * d
    }

    /// Checks that both parts are finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        for (name, value) in [("depth tolerance a", self.a), ("depth tolerance b", self.b)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(CoreError::Parameter {
                    name,
                    value: value as f64,
                    message: format!(
                        "must be finite and >= 0 (tolerance = a + b * depth^2; Kinect v2 \
                         defaults a = {} m, b = {} /m)",
                        Self::KINECT_V2.a,
                        Self::KINECT_V2.b
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Checks a fraction of baseline frames in `(0, 1]`.
pub(crate) fn check_fraction(min_fraction: f32) -> Result<()> {
    if !(min_fraction > 0.0 && min_fraction <= 1.0) {
        return Err(CoreError::Parameter {
            name: "baseline min_fraction",
            value: min_fraction as f64,
            message: "must be in (0, 1]: the share of baseline frames in which a pixel or voxel \
                      must be seen (0.5 keeps what most frames saw)"
                .into(),
        });
    }
    Ok(())
}

/// How many of `k` frames `min_fraction` asks for: at least one, at most all.
pub(crate) fn frames_needed(min_fraction: f32, k: usize) -> usize {
    ((min_fraction as f64 * k as f64).ceil() as usize).clamp(1, k.max(1))
}

/// Per-pixel median of `frames` into `out` (NaN where fewer than `min_fraction` of the frames
/// hold a valid depth for the camera). `samples` is scratch.
pub(crate) fn median_depth(
    frames: &[&[f32]],
    camera: &CameraModel,
    min_fraction: f32,
    out: &mut Vec<f32>,
    samples: &mut Vec<f32>,
) -> Result<()> {
    check_fraction(min_fraction)?;
    if frames.is_empty() {
        return Err(CoreError::StaticFilter(
            "no baseline frames given: pass at least one depth frame captured with no intruder"
                .into(),
        ));
    }
    let n = camera.pixel_count();
    for frame in frames {
        if frame.len() != n {
            return Err(CoreError::WrongLength {
                what: "baseline depth frame (width x height pixels)",
                expected: n,
                actual: frame.len(),
            });
        }
    }
    let need = frames_needed(min_fraction, frames.len());
    out.clear();
    for i in 0..n {
        samples.clear();
        samples.extend(
            frames
                .iter()
                .map(|f| f[i])
                .filter(|&d| camera.is_valid_depth(d as f64)),
        );
        let m = samples.len();
        let median = if m < need {
            f32::NAN
        } else if m == 1 {
            samples[0]
        } else {
            samples.sort_unstable_by(f32::total_cmp);
            if m % 2 == 1 {
                samples[m / 2]
            } else {
                0.5 * (samples[m / 2 - 1] + samples[m / 2])
            }
        };
        out.push(median);
    }
    Ok(())
}

/// The per-pixel background of one fixed camera (see the module documentation for the rule).
#[derive(Debug, Clone)]
pub struct PixelBackground {
    width: usize,
    height: usize,
    /// Median baseline depth per pixel, NaN where there is none.
    baseline: Vec<f32>,
    /// Per pixel `tol(B_i)` and `B_i - tol(B_i)` (NaN where no baseline), computed once per
    /// capture or rule change with the same float operations as the rule, so the hot loop
    /// reads them instead of recomputing: same bits, same answers.
    tol: Vec<f32>,
    lower: Vec<f32>,
    /// Per pixel an interval of depths outside which no pixel of its 3 x 3 neighbourhood can
    /// match by rule 2 (widened past float rounding; empty where all are NaN): the hot loop
    /// settles most pixels that fail rule 1 with it and runs the exact neighbour test only
    /// inside it.
    near_lo: Vec<f32>,
    near_hi: Vec<f32>,
    noise: DepthNoiseModel,
    accept_farther: bool,
    /// Camera origin and `ray / |ray|^2` per pixel: a point's depth is `(p - o) . ray'`.
    origin: [f32; 3],
    depth_rays: Vec<[f32; 3]>,
    samples: Vec<f32>,
}

impl PixelBackground {
    /// An empty background (every point dynamic) with a noise model; `accept_farther` turns
    /// on rule 1's "beyond the baseline is background".
    pub fn new(noise: DepthNoiseModel, accept_farther: bool) -> Result<Self> {
        noise.validate()?;
        Ok(Self {
            width: 0,
            height: 0,
            baseline: Vec::new(),
            tol: Vec::new(),
            lower: Vec::new(),
            near_lo: Vec::new(),
            near_hi: Vec::new(),
            noise,
            accept_farther,
            origin: [0.0; 3],
            depth_rays: Vec::new(),
            samples: Vec::new(),
        })
    }

    /// Changes the noise model and the farther rule, keeping the baseline.
    pub fn set_rule(&mut self, noise: DepthNoiseModel, accept_farther: bool) -> Result<()> {
        noise.validate()?;
        self.noise = noise;
        self.accept_farther = accept_farther;
        self.fill_tolerances();
        Ok(())
    }

    /// Recomputes `tol`, `lower`, `near_lo` and `near_hi` from the baseline and the noise
    /// model.
    fn fill_tolerances(&mut self) {
        self.tol.clear();
        self.lower.clear();
        for &b in &self.baseline {
            let tol = self.noise.tolerance(b);
            self.tol.push(tol);
            self.lower.push(b - tol);
        }
        // `|fl(d - b)| <= tol` implies `|d - b| <= tol (1 + 2^-23)`; the margin is orders of
        // magnitude above that and above the rounding of the bounds themselves (about
        // 1e-7 (|b| + tol)), so a match never falls outside. NaN baselines add nothing.
        let (w, h) = (self.width, self.height);
        self.near_lo.clear();
        self.near_hi.clear();
        self.near_lo.resize(self.baseline.len(), f32::INFINITY);
        self.near_hi.resize(self.baseline.len(), f32::NEG_INFINITY);
        for v in 0..h {
            for u in 0..w {
                let j = v * w + u;
                let (b, tol) = (self.baseline[j], self.tol[j]);
                if b.is_nan() || tol.is_nan() {
                    continue;
                }
                let margin = 1e-4 + 1e-5 * (b.abs() + tol);
                let (lo, hi) = (b - tol - margin, b + tol + margin);
                for vv in v.saturating_sub(1)..=(v + 1).min(h - 1) {
                    for uu in u.saturating_sub(1)..=(u + 1).min(w - 1) {
                        let i = vv * w + uu;
                        self.near_lo[i] = self.near_lo[i].min(lo);
                        self.near_hi[i] = self.near_hi[i].max(hi);
                    }
                }
            }
        }
    }

    /// Captures the baseline from `frames` (depth values as the camera gives them, each
    /// `width x height`) of the camera `projector` describes: the per-pixel median of the
    /// valid values, where at least `min_fraction` of the frames are valid. Reuses memory.
    /// On error the previous baseline is kept.
    pub fn capture(
        &mut self,
        frames: &[&[f32]],
        projector: &DepthProjector,
        min_fraction: f32,
    ) -> Result<()> {
        let camera = projector.model();
        // Validates everything before touching the old baseline.
        median_depth(
            frames,
            camera,
            min_fraction,
            &mut self.baseline,
            &mut self.samples,
        )?;
        self.width = camera.width() as usize;
        self.height = camera.height() as usize;
        self.fill_tolerances();
        self.origin = projector.origin();
        self.depth_rays.clear();
        for i in 0..camera.pixel_count() {
            let r = projector.world_ray(i);
            let n2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
            self.depth_rays.push([r[0] / n2, r[1] / n2, r[2] / n2]);
        }
        let valid = self.baseline.iter().filter(|d| !d.is_nan()).count();
        tracing::debug!(
            frames = frames.len(),
            valid,
            pixels = self.baseline.len(),
            "static filter pixel baseline captured"
        );
        Ok(())
    }

    /// The baseline depth per pixel (row-major), NaN where the baseline has none; empty
    /// before the first capture.
    pub fn baseline_depth(&self) -> &[f32] {
        &self.baseline
    }

    /// Image width and height of the captured baseline, pixels (zero before a capture).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The noise model.
    pub fn noise(&self) -> DepthNoiseModel {
        self.noise
    }

    /// Whether a point beyond the baseline depth counts as background (rule 1).
    pub fn accept_farther(&self) -> bool {
        self.accept_farther
    }

    /// Whether depth `d` at pixel `pixel` (row-major index) is static. A pixel outside the
    /// image, and a NaN depth, are dynamic.
    #[inline]
    pub fn is_static_depth(&self, pixel: u32, d: f32) -> bool {
        let i = pixel as usize;
        if i >= self.baseline.len() {
            return false;
        }
        // A NaN baseline makes every comparison below false.
        let own = if self.accept_farther {
            d >= self.lower[i]
        } else {
            (d - self.baseline[i]).abs() <= self.tol[i]
        };
        own || self.neighbour_matches(i % self.width, i / self.width, d)
    }

    /// Rule 2 at pixel `(u, v)`: some 8-neighbour's baseline within its tolerance of `d`.
    #[inline]
    fn neighbour_matches(&self, u: usize, v: usize, d: f32) -> bool {
        let (w, h) = (self.width, self.height);
        let (u0, u1) = (u.saturating_sub(1), (u + 1).min(w - 1));
        for vv in v.saturating_sub(1)..=(v + 1).min(h - 1) {
            let row = vv * w;
            for uu in u0..=u1 {
                let j = row + uu;
                // The pixel itself is rule 1's business (its test differs with
                // `accept_farther` on, bit for bit too).
                if (uu != u || vv != v) && (d - self.baseline[j]).abs() <= self.tol[j] {
                    return true;
                }
            }
        }
        false
    }

    /// Image-space pass for a frame of this camera: writes the row-major index of every pixel
    /// whose depth lies in `[lo, hi]` (the camera's valid range) and is not static into
    /// `dynamic` (cleared first, capacity kept); returns the number of valid pixels. Runs
    /// before back-projection, so only the dynamic pixels ever become points.
    pub fn dynamic_pixels(
        &self,
        depth: &[f32],
        lo: f32,
        hi: f32,
        dynamic: &mut Vec<u32>,
    ) -> Result<usize> {
        self.check_frame(depth)?;
        dynamic.clear();
        if self.baseline.is_empty() {
            // No capture yet: every valid pixel is dynamic.
            let mut valid = 0;
            for (i, &d) in depth.iter().enumerate() {
                // Also false for NaN.
                if d >= lo && d <= hi {
                    valid += 1;
                    dynamic.push(i as u32);
                }
            }
            return Ok(valid);
        }
        Ok(if self.accept_farther {
            self.dynamic_rows::<true>(depth, lo, hi, dynamic)
        } else {
            self.dynamic_rows::<false>(depth, lo, hi, dynamic)
        })
    }

    /// The body of [`dynamic_pixels`](Self::dynamic_pixels) once a baseline exists (`depth`
    /// has its size). Rule 1 and the range test run branch-free over blocks of `LANES`
    /// pixels (vectorizable); only the pixels that fail them, a few percent, take the
    /// neighbour test, with `(u, v)` known from the loop rather than divided out.
    fn dynamic_rows<const FARTHER: bool>(
        &self,
        depth: &[f32],
        lo: f32,
        hi: f32,
        dynamic: &mut Vec<u32>,
    ) -> usize {
        const LANES: usize = 16;
        let w = self.width;
        let mut valid = 0usize;
        // One pixel of the range test, rule 1 and the neighbourhood interval: (valid,
        // dynamic for sure, needs the exact neighbour test). Branch-free, so it vectorizes.
        let lane = |d: f32, b: f32, tol: f32, lower: f32, nlo: f32, nhi: f32| {
            let ok = d >= lo && d <= hi;
            let own = if FARTHER {
                d >= lower
            } else {
                (d - b).abs() <= tol
            };
            let near = d >= nlo && d <= nhi;
            let open = ok & !own;
            (ok, open & !near, open & near)
        };
        let rows = depth
            .chunks_exact(w)
            .zip(self.baseline.chunks_exact(w))
            .zip(self.tol.chunks_exact(w))
            .zip(self.lower.chunks_exact(w))
            .zip(self.near_lo.chunks_exact(w))
            .zip(self.near_hi.chunks_exact(w));
        for (v, (((((row_d, row_b), row_t), row_l), row_nlo), row_nhi)) in rows.enumerate() {
            let row = v * w;
            let mut u0 = 0;
            while u0 + LANES <= w {
                let r = u0..u0 + LANES;
                let (d, b, t) = (&row_d[r.clone()], &row_b[r.clone()], &row_t[r.clone()]);
                let (l, nlo, nhi) = (&row_l[r.clone()], &row_nlo[r.clone()], &row_nhi[r]);
                let (mut sure, mut check, mut count) = (0u32, 0u32, 0u32);
                for k in 0..LANES {
                    let (ok, s, c) = lane(d[k], b[k], t[k], l[k], nlo[k], nhi[k]);
                    count += ok as u32;
                    sure |= (s as u32) << k;
                    check |= (c as u32) << k;
                }
                valid += count as usize;
                // Ascending pixel order, as the output promises.
                let mut mask = sure | check;
                while mask != 0 {
                    let k = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    if check & (1 << k) == 0 || !self.neighbour_matches(u0 + k, v, d[k]) {
                        dynamic.push((row + u0 + k) as u32);
                    }
                }
                u0 += LANES;
            }
            // The rest of a row whose width is not a multiple of LANES.
            for u in u0..w {
                let d = row_d[u];
                let (ok, s, c) = lane(d, row_b[u], row_t[u], row_l[u], row_nlo[u], row_nhi[u]);
                valid += ok as usize;
                if s || (c && !self.neighbour_matches(u, v, d)) {
                    dynamic.push((row + u) as u32);
                }
            }
        }
        valid
    }

    /// The depth value that put world point `p` at `pixel` (`(p - origin) . ray / |ray|^2`:
    /// radial or planar, whichever the camera gives); NaN for a pixel outside the image.
    #[inline]
    pub fn depth_of(&self, pixel: u32, p: [f32; 3]) -> f32 {
        match self.depth_rays.get(pixel as usize) {
            Some(r) => {
                let o = self.origin;
                (p[0] - o[0]) * r[0] + (p[1] - o[1]) * r[1] + (p[2] - o[2]) * r[2]
            }
            None => f32::NAN,
        }
    }

    /// Whether a point of this camera's cloud is static, its depth recovered from the point.
    #[inline]
    pub fn is_static(&self, pixel: u32, p: [f32; 3]) -> bool {
        self.is_static_depth(pixel, self.depth_of(pixel, p))
    }

    /// Writes the dynamic points of `input` (a cloud of this camera, with its pixels) into
    /// `out` (cleared first, capacity kept), in input order; returns how many. The depth of
    /// each point is recovered from its position; [`filter_frame`](Self::filter_frame) reads
    /// it from the frame instead.
    pub fn filter(&self, input: &PointCloud, out: &mut PointCloud) -> Result<usize> {
        check_cloud(input)?;
        Ok(retain_dynamic_pixels(input, out, |p, pixel| {
            self.is_static(pixel, p)
        }))
    }

    /// Like [`filter`](Self::filter), with each point's depth read from `depth`, the frame the
    /// cloud was projected from (row-major, `width x height`).
    pub fn filter_frame(
        &self,
        depth: &[f32],
        input: &PointCloud,
        out: &mut PointCloud,
    ) -> Result<usize> {
        check_cloud(input)?;
        self.check_frame(depth)?;
        // Points are read only for the few dynamic pixels: half the memory traffic.
        out.clear();
        for (i, &pixel) in input.pixels.iter().enumerate() {
            let d = depth.get(pixel as usize).copied().unwrap_or(f32::NAN);
            if !self.is_static_depth(pixel, d) {
                out.push(input.points[i], pixel);
            }
        }
        Ok(out.len())
    }

    /// Counts the dynamic points of `input` (depth recovered from the points).
    pub fn count_dynamic(&self, input: &PointCloud) -> Result<usize> {
        check_cloud(input)?;
        Ok(input
            .points
            .iter()
            .zip(&input.pixels)
            .filter(|&(&p, &pixel)| !self.is_static(pixel, p))
            .count())
    }

    fn check_frame(&self, depth: &[f32]) -> Result<()> {
        // Before a capture any frame is accepted: every point is dynamic anyway.
        if !self.baseline.is_empty() && depth.len() != self.baseline.len() {
            return Err(CoreError::WrongLength {
                what: "depth frame for the pixel static filter (the baseline camera's size)",
                expected: self.baseline.len(),
                actual: depth.len(),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose;
    use crate::sensing::{DepthKind, FovAxis};
    use proptest::prelude::*;

    #[test]
    fn the_tolerance_covers_a_noisier_camera_in_proportion_and_never_narrows() {
        use crate::sensing::KinectNoise;
        let d = KinectNoise::default();
        assert_eq!(DepthNoiseModel::covering(&d), DepthNoiseModel::KINECT_V2);
        let quiet = KinectNoise {
            sigma_a: d.sigma_a / 2.0,
            sigma_b: d.sigma_b / 2.0,
            ..d
        };
        assert_eq!(
            DepthNoiseModel::covering(&quiet),
            DepthNoiseModel::KINECT_V2
        );
        // The larger ratio (3x on sigma_b) scales both parts.
        let noisy = KinectNoise {
            sigma_a: d.sigma_a * 1.5,
            sigma_b: d.sigma_b * 3.0,
            ..d
        };
        let t = DepthNoiseModel::covering(&noisy);
        assert!(
            (t.a - 0.03).abs() < 1e-6 && (t.b - 0.0075).abs() < 1e-6,
            "{t:?}"
        );
    }

    /// The rule as documented, written out plainly: the oracle of the fast image pass.
    fn oracle_static(bg: &PixelBackground, i: usize, d: f32) -> bool {
        let (w, h) = bg.size();
        let noise = bg.noise();
        let b = bg.baseline_depth()[i];
        let tol = noise.tolerance(b);
        let own = if bg.accept_farther() {
            d >= b - tol
        } else {
            (d - b).abs() <= tol
        };
        if own {
            return true;
        }
        let (u, v) = ((i % w) as i64, (i / w) as i64);
        for dv in -1..=1 {
            for du in -1..=1 {
                let (uu, vv) = (u + du, v + dv);
                if (du, dv) == (0, 0) || uu < 0 || vv < 0 || uu >= w as i64 || vv >= h as i64 {
                    continue;
                }
                let bj = bg.baseline_depth()[(vv * w as i64 + uu) as usize];
                if (d - bj).abs() <= noise.tolerance(bj) {
                    return true;
                }
            }
        }
        false
    }

    fn projector(w: u32, h: u32) -> DepthProjector {
        let cam = CameraModel::from_fov(w, h, 1.0, FovAxis::Horizontal, DepthKind::Planar)
            .unwrap()
            .with_range(0.3, 6.0)
            .unwrap();
        DepthProjector::new(cam, Pose::identity())
    }

    /// Frame depths that sit on the rule's borders: each pixel picks a baseline value of its
    /// neighbourhood and lands exactly on, or a few ulps around, `B - tol` or `B + tol`, or
    /// somewhere near, or on a dropout, NaN or out of range.
    fn frame_near(bg: &PixelBackground, seed: u64) -> Vec<f32> {
        let (w, h) = bg.size();
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        (0..w * h)
            .map(|i| {
                let r = next();
                let (u, v) = ((i % w) as i64, (i / w) as i64);
                let du = (r % 3) as i64 - 1;
                let dv = ((r >> 2) % 3) as i64 - 1;
                let (uu, vv) = (
                    (u + du).clamp(0, w as i64 - 1),
                    (v + dv).clamp(0, h as i64 - 1),
                );
                let b = bg.baseline_depth()[(vv * w as i64 + uu) as usize];
                let b = if b.is_nan() { 2.0 } else { b };
                let tol = bg.noise().tolerance(b);
                let ulps = ((r >> 8) % 5) as i32 - 2;
                let nudge = |x: f32| f32::from_bits((x.to_bits() as i32 + ulps) as u32);
                match (r >> 16) % 10 {
                    0 => nudge(b - tol),
                    1 => nudge(b + tol),
                    2 => nudge(bg.lower[(vv * w as i64 + uu) as usize].max(0.0)),
                    3 => b + ((r >> 24) % 1000) as f32 * 1e-4 - 0.05,
                    4 => f32::NAN,
                    5 => 0.0,
                    6 => 7.0,
                    7 => nudge(0.3),
                    _ => nudge(b),
                }
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn dynamic_pixels_equal_the_rule_pixel_by_pixel(
            w in 1u32..40,
            h in 1u32..8,
            seed in any::<u64>(),
            a in prop_oneof![Just(0.0f32), 0.0f32..0.05],
            b in prop_oneof![Just(0.0f32), 0.0f32..0.01],
            accept_farther in any::<bool>(),
        ) {
            let projector = projector(w, h);
            let n = (w * h) as usize;
            // Baseline: a few surfaces, with dropouts (0 and out of range give NaN).
            let mut state = seed | 1;
            let mut next = move || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                state
            };
            let levels = [1.0f32, 1.013, 2.0, 2.5, 0.0, 9.0];
            let base: Vec<f32> = (0..n).map(|_| levels[(next() % 6) as usize]).collect();
            let mut bg = PixelBackground::new(DepthNoiseModel { a, b }, accept_farther).unwrap();
            bg.capture(&[&base], &projector, 0.5).unwrap();
            let frame = frame_near(&bg, next());
            let (lo, hi) = projector.valid_interval();
            let mut dynamic = Vec::new();
            let valid = bg.dynamic_pixels(&frame, lo, hi, &mut dynamic).unwrap();
            let expected: Vec<u32> = (0..n)
                .filter(|&i| frame[i] >= lo && frame[i] <= hi)
                .filter(|&i| !oracle_static(&bg, i, frame[i]))
                .map(|i| i as u32)
                .collect();
            let expected_valid = frame.iter().filter(|&&d| d >= lo && d <= hi).count();
            prop_assert_eq!(valid, expected_valid);
            prop_assert_eq!(&dynamic, &expected);
            for (i, &d) in frame.iter().enumerate() {
                prop_assert_eq!(bg.is_static_depth(i as u32, d), oracle_static(&bg, i, d));
            }
            // A rule change recomputes the tables.
            bg.set_rule(DepthNoiseModel { a: a * 2.0, b }, !accept_farther).unwrap();
            bg.dynamic_pixels(&frame, lo, hi, &mut dynamic).unwrap();
            let expected: Vec<u32> = (0..n)
                .filter(|&i| frame[i] >= lo && frame[i] <= hi)
                .filter(|&i| !oracle_static(&bg, i, frame[i]))
                .map(|i| i as u32)
                .collect();
            prop_assert_eq!(&dynamic, &expected);
        }
    }

    #[test]
    fn before_a_capture_every_valid_pixel_is_dynamic() {
        let bg = PixelBackground::new(DepthNoiseModel::default(), true).unwrap();
        let mut dynamic = vec![7];
        let frame = [1.0, f32::NAN, 0.1, 2.0, 9.0];
        assert_eq!(
            bg.dynamic_pixels(&frame, 0.5, 4.5, &mut dynamic).unwrap(),
            2
        );
        assert_eq!(dynamic, vec![0, 3]);
        assert_eq!(bg.dynamic_pixels(&[], 0.5, 4.5, &mut dynamic).unwrap(), 0);
        assert!(dynamic.is_empty());
    }
}
