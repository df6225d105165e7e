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
        Ok(())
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
        let Some(&b) = self.baseline.get(i) else {
            return false;
        };
        // A NaN baseline makes every comparison below false.
        let tol = self.noise.tolerance(b);
        let own = if self.accept_farther {
            d >= b - tol
        } else {
            (d - b).abs() <= tol
        };
        own || self.neighbour_matches(i, d)
    }

    #[cold]
    fn neighbour_matches(&self, i: usize, d: f32) -> bool {
        let (w, h) = (self.width, self.height);
        let (u, v) = (i % w, i / w);
        for vv in v.saturating_sub(1)..=(v + 1).min(h - 1) {
            for uu in u.saturating_sub(1)..=(u + 1).min(w - 1) {
                let j = vv * w + uu;
                if j != i {
                    let b = self.baseline[j];
                    if (d - b).abs() <= self.noise.tolerance(b) {
                        return true;
                    }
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
        let mut valid = 0;
        for (i, &d) in depth.iter().enumerate() {
            // Also false for NaN.
            if d >= lo && d <= hi {
                valid += 1;
                if !self.is_static_depth(i as u32, d) {
                    dynamic.push(i as u32);
                }
            }
        }
        Ok(valid)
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
