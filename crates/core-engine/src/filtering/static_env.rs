//! Filter 2 of the pipeline as one type: [`StaticFilter`] holds a baseline of the static
//! environment and drops the points of a frame that belong to it, by the [`StaticMethod`]
//! the caller picks (the CLI's `--method voxel|kdtree|pixel|reference`).
//!
//! Baselines come in three forms, each explicit about what it needs:
//!
//! - [`StaticFilter::capture_baseline`]: K depth frames of one fixed camera with its
//!   [`DepthProjector`]. Per pixel, the median of the valid values (valid in at least
//!   `min_fraction` of the frames), which the pixel method uses as is and the 3D methods
//!   project into a baseline cloud. Every method can use this one.
//! - [`StaticFilter::capture_baseline_clouds`]: K world clouds (several cameras merged, a
//!   host's own points). A point is kept when its voxel (side `vote_voxel`) is occupied in at
//!   least `min_fraction` of the clouds, which drops noise that one frame saw and the others
//!   did not. One cloud is kept as it is. 3D methods only.
//! - [`StaticFilter::capture_baseline_points`]: exactly these points. 3D methods only.
//!
//! Capturing again (a part was picked, a fixture moved) reuses the memory of the previous
//! baseline; switching the method rebuilds only the index.
//!
//! A baseline from depth frames also keeps, per pixel, the baseline point it gave. The 3D
//! methods try that point first: a static point of a later frame almost always lies within
//! the radius of its own pixel's baseline point, and that one test (a streaming read, pixels
//! come in order) settles it. Only the rest go to the index. The shortcut only ever answers
//! "static" for a real baseline point within the radius ([`within`](super::within)), so the
//! answers stay exactly the brute force's, whatever camera the input came from.

use std::fmt;
use std::str::FromStr;

use crate::error::{CoreError, Result};
use crate::sensing::{DepthProjector, PointCloud};

use super::kdtree::KdTree;
use super::pixel::{self, DepthNoiseModel, PixelBackground};
use super::reference::{self, DEFAULT_RADIUS, radius_squared, within};
use super::util::{CellMap, check_cloud, retain_dynamic};
use super::voxel::{DEFAULT_MAX_DENSE_CELLS, VoxelGrid};

/// How the static filter decides that a point belongs to the baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum StaticMethod {
    /// Within the radius of a baseline point, on a voxel grid (O(N)).
    #[default]
    Voxel,
    /// Within the radius of a baseline point, on a k-d tree (O(N log M)); same answers.
    KdTree,
    /// Per-pixel depth against the baseline depth of a fixed camera (O(N), the fastest).
    Pixel,
    /// Within the radius, brute force (O(N x M)): the report's method, for checks only.
    Reference,
}

impl StaticMethod {
    /// Every method, in the order of the CLI's help.
    pub const ALL: [StaticMethod; 4] = [Self::Voxel, Self::KdTree, Self::Pixel, Self::Reference];

    /// The name that [`FromStr`] accepts.
    pub fn name(self) -> &'static str {
        match self {
            Self::Voxel => "voxel",
            Self::KdTree => "kdtree",
            Self::Pixel => "pixel",
            Self::Reference => "reference",
        }
    }

    /// Whether the method needs the baseline as depth frames of a fixed camera.
    pub fn needs_depth_frames(self) -> bool {
        self == Self::Pixel
    }
}

impl fmt::Display for StaticMethod {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StaticMethod {
    type Err = CoreError;

    /// `voxel`, `kdtree`, `pixel` or `reference` (ASCII case ignored).
    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| CoreError::UnknownStaticMethod { given: s.into() })
    }
}

/// Parameters of the static filter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticFilterConfig {
    /// 3D methods: a point within this distance of a baseline point is static, metres.
    pub radius: f32,
    /// K-frame baselines: the share of frames (0, 1] in which a pixel (frames) or a voxel
    /// (clouds) must be seen to be part of the baseline.
    pub min_fraction: f32,
    /// Cloud baselines: side of the voting voxels, metres; `None` for half the radius.
    pub vote_voxel: Option<f32>,
    /// Pixel method: the depth tolerance.
    pub noise: DepthNoiseModel,
    /// Pixel method: a point beyond the baseline depth is background revealed (static).
    pub accept_farther: bool,
    /// Voxel method: the most cells of a dense grid; a larger one is hashed instead.
    pub max_dense_cells: usize,
}

impl Default for StaticFilterConfig {
    fn default() -> Self {
        Self {
            radius: DEFAULT_RADIUS,
            min_fraction: 0.5,
            vote_voxel: None,
            noise: DepthNoiseModel::default(),
            accept_farther: true,
            max_dense_cells: DEFAULT_MAX_DENSE_CELLS,
        }
    }
}

impl StaticFilterConfig {
    /// Checks every parameter; the error names the first bad one and its value.
    pub fn validate(&self) -> Result<()> {
        radius_squared(self.radius)?;
        pixel::check_fraction(self.min_fraction)?;
        if let Some(v) = self.vote_voxel
            && !(v.is_finite() && v > 0.0)
        {
            return Err(CoreError::Parameter {
                name: "baseline vote_voxel",
                value: v as f64,
                message: "must be a positive voxel side in metres (leave it unset for half the \
                          radius)"
                    .into(),
            });
        }
        self.noise.validate()
    }

    /// The voting voxel side in use.
    pub fn vote_voxel_side(&self) -> f32 {
        self.vote_voxel.unwrap_or(self.radius * 0.5)
    }
}

/// The 3D methods' loop for a frame baseline: each point's own pixel first (see the module
/// documentation), then `is_static`. Few points are kept (a frame against its own baseline
/// is mostly static), so a predictable branch around the append writes only the kept points
/// instead of every one. Same output as the other filters, in input order.
#[inline]
fn retain_with_pixel_points(
    pixel_points: &[[f32; 3]],
    r2: f32,
    input: &PointCloud,
    out: &mut PointCloud,
    is_static: impl Fn(&[f32; 3]) -> bool,
) -> usize {
    out.clear();
    out.points.reserve(input.len());
    out.pixels.reserve(input.len());
    for (p, &pixel) in input.points.iter().zip(&input.pixels) {
        // Coordinates as scalars: an array copy here costs a stack round trip per point.
        if let Some(b) = pixel_points.get(pixel as usize)
            && within([p[0], p[1], p[2]], [b[0], b[1], b[2]], r2)
        {
            continue;
        }
        if !is_static(p) {
            out.push(*p, pixel);
        }
    }
    out.len()
}

/// Most voting cells from the origin along an axis: keys pack three axes into 63 bits.
const VOTE_HALF_RANGE: i64 = 1 << 20;

/// The static-environment filter: a baseline and the index of the selected method.
#[derive(Debug, Clone)]
pub struct StaticFilter {
    method: StaticMethod,
    config: StaticFilterConfig,
    r2: f32,
    /// The 3D baseline the radius methods answer against.
    baseline: Vec<[f32; 3]>,
    /// Whether the baseline came from depth frames (so the pixel method has one).
    from_frames: bool,
    /// Frame baselines: the baseline point of each pixel (NaN where none), tried first by the
    /// 3D methods. Empty for point and cloud baselines.
    pixel_points: Vec<[f32; 3]>,
    voxel: VoxelGrid,
    kdtree: KdTree,
    pixel: PixelBackground,
    // Capture scratch, kept for the next capture.
    cloud: PointCloud,
    votes: CellMap<(u32, u32)>,
}

impl StaticFilter {
    /// A filter with an empty baseline: every point is dynamic until a capture.
    pub fn new(method: StaticMethod, config: StaticFilterConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            method,
            config,
            r2: radius_squared(config.radius)?,
            baseline: Vec::new(),
            from_frames: false,
            pixel_points: Vec::new(),
            voxel: VoxelGrid::new(config.radius)?,
            kdtree: KdTree::new(config.radius)?,
            pixel: PixelBackground::new(config.noise, config.accept_farther)?,
            cloud: PointCloud::default(),
            votes: CellMap::default(),
        })
    }

    /// The method in use.
    pub fn method(&self) -> StaticMethod {
        self.method
    }

    /// The parameters in use.
    pub fn config(&self) -> &StaticFilterConfig {
        &self.config
    }

    /// The 3D baseline (what the radius methods compare against).
    pub fn baseline_points(&self) -> &[[f32; 3]] {
        &self.baseline
    }

    /// The per-pixel background, where the baseline came from depth frames.
    pub fn pixel_background(&self) -> Option<&PixelBackground> {
        self.from_frames.then_some(&self.pixel)
    }

    /// Switches the method, building its index from the baseline held. The pixel method needs
    /// a baseline captured from depth frames (or none yet); on error nothing changes.
    pub fn set_method(&mut self, method: StaticMethod) -> Result<()> {
        let previous = self.method;
        self.method = method;
        if let Err(e) = self.rebuild() {
            self.method = previous;
            return Err(e);
        }
        Ok(())
    }

    /// Changes the parameters and rebuilds the index (a new radius, a new tolerance). The
    /// baseline is kept: `min_fraction` and `vote_voxel` apply from the next capture.
    pub fn set_config(&mut self, config: StaticFilterConfig) -> Result<()> {
        config.validate()?;
        self.config = config;
        self.r2 = radius_squared(config.radius)?;
        self.pixel.set_rule(config.noise, config.accept_farther)?;
        self.rebuild()
    }

    /// Captures the baseline from K depth frames of one fixed camera (no intruder in view),
    /// replacing the previous one. Frames hold depth values as the camera gives them
    /// (`projector.model()`'s size and depth kind). Works for every method.
    pub fn capture_baseline(
        &mut self,
        frames: &[&[f32]],
        projector: &DepthProjector,
    ) -> Result<()> {
        self.pixel
            .capture(frames, projector, self.config.min_fraction)?;
        self.from_frames = true;
        // NaN (no baseline) pixels produce no point.
        projector.project(self.pixel.baseline_depth(), &mut self.cloud)?;
        self.baseline.clear();
        self.baseline.extend_from_slice(&self.cloud.points);
        self.pixel_points.clear();
        self.pixel_points
            .resize(projector.model().pixel_count(), [f32::NAN; 3]);
        for (&p, &pixel) in self.cloud.points.iter().zip(&self.cloud.pixels) {
            self.pixel_points[pixel as usize] = p;
        }
        self.rebuild()
    }

    /// Captures a 3D baseline from K world clouds by voxel voting (see the module
    /// documentation), replacing the previous one. Not for the pixel method.
    pub fn capture_baseline_clouds(&mut self, clouds: &[&PointCloud]) -> Result<()> {
        self.check_3d("capture_baseline_clouds")?;
        if clouds.is_empty() {
            return Err(CoreError::StaticFilter(
                "no baseline clouds given: pass at least one cloud captured with no intruder"
                    .into(),
            ));
        }
        let need = pixel::frames_needed(self.config.min_fraction, clouds.len());
        if need > 1 {
            self.count_votes(clouds)?;
        }
        let side = self.config.vote_voxel_side();
        self.baseline.clear();
        for cloud in clouds {
            for &p in &cloud.points {
                if !p.iter().all(|c| c.is_finite()) {
                    continue;
                }
                // Keys were checked while counting.
                let keep = need <= 1
                    || vote_key(p, side)
                        .ok()
                        .and_then(|k| self.votes.get(&k))
                        .is_some_and(|&(_, n)| n as usize >= need);
                if keep {
                    self.baseline.push(p);
                }
            }
        }
        self.from_frames = false;
        self.pixel_points.clear();
        self.rebuild()
    }

    /// Takes exactly `points` as the 3D baseline, replacing the previous one. Not for the
    /// pixel method.
    pub fn capture_baseline_points(&mut self, points: &[[f32; 3]]) -> Result<()> {
        self.check_3d("capture_baseline_points")?;
        self.baseline.clear();
        self.baseline.extend_from_slice(points);
        self.from_frames = false;
        self.pixel_points.clear();
        self.rebuild()
    }

    /// Writes the dynamic points of `input` into `out` (cleared first, capacity kept: no
    /// allocation once it has grown), in input order with their pixels; returns how many.
    /// The pixel method recovers each point's depth from its position and pixel.
    pub fn filter(&self, input: &PointCloud, out: &mut PointCloud) -> Result<usize> {
        match self.method {
            StaticMethod::Voxel if !self.pixel_points.is_empty() => {
                check_cloud(input)?;
                Ok(retain_with_pixel_points(
                    &self.pixel_points,
                    self.r2,
                    input,
                    out,
                    |p| self.voxel.is_static(*p),
                ))
            }
            StaticMethod::KdTree if !self.pixel_points.is_empty() => {
                check_cloud(input)?;
                Ok(retain_with_pixel_points(
                    &self.pixel_points,
                    self.r2,
                    input,
                    out,
                    |p| self.kdtree.is_static(*p),
                ))
            }
            StaticMethod::Voxel => self.voxel.filter(input, out),
            StaticMethod::KdTree => self.kdtree.filter(input, out),
            StaticMethod::Pixel => self.pixel.filter(input, out),
            StaticMethod::Reference => {
                check_cloud(input)?;
                let (baseline, r2) = (&self.baseline, self.r2);
                Ok(retain_dynamic(input, out, |p| {
                    reference::is_static(baseline, r2, p)
                }))
            }
        }
    }

    /// Like [`filter`](Self::filter), given the depth frame `input` was projected from: the
    /// pixel method reads depths from it (a little faster); the others ignore it.
    pub fn filter_frame(
        &self,
        depth: &[f32],
        input: &PointCloud,
        out: &mut PointCloud,
    ) -> Result<usize> {
        match self.method {
            StaticMethod::Pixel => self.pixel.filter_frame(depth, input, out),
            _ => self.filter(input, out),
        }
    }

    /// Counts the dynamic points of `input` without writing them.
    pub fn count_dynamic(&self, input: &PointCloud) -> Result<usize> {
        check_cloud(input)?;
        Ok(match self.method {
            StaticMethod::Voxel => self.voxel.count_dynamic(input),
            StaticMethod::KdTree => self.kdtree.count_dynamic(input),
            StaticMethod::Pixel => self.pixel.count_dynamic(input)?,
            StaticMethod::Reference => input
                .points
                .iter()
                .filter(|&&p| !reference::is_static(&self.baseline, self.r2, p))
                .count(),
        })
    }

    fn check_3d(&self, what: &str) -> Result<()> {
        if self.method.needs_depth_frames() {
            return Err(CoreError::StaticFilter(format!(
                "method 'pixel' compares depths per pixel of one fixed camera, so {what} cannot \
                 give it a baseline: call capture_baseline with the camera's depth frames and \
                 its DepthProjector, or pick voxel or kdtree"
            )));
        }
        Ok(())
    }

    /// Builds the selected method's index from the baseline held.
    fn rebuild(&mut self) -> Result<()> {
        let radius = self.config.radius;
        match self.method {
            StaticMethod::Voxel => {
                self.voxel
                    .build(&self.baseline, radius, self.config.max_dense_cells)
            }
            StaticMethod::KdTree => self.kdtree.build(&self.baseline, radius),
            StaticMethod::Pixel => {
                if !self.from_frames && !self.baseline.is_empty() {
                    return Err(CoreError::StaticFilter(
                        "method 'pixel' needs a baseline captured from depth frames \
                         (capture_baseline); this one came from points or clouds: capture \
                         it again from frames, or keep voxel or kdtree"
                            .into(),
                    ));
                }
                Ok(())
            }
            StaticMethod::Reference => Ok(()),
        }
    }

    /// Counts, per voting voxel, the clouds that occupy it.
    fn count_votes(&mut self, clouds: &[&PointCloud]) -> Result<()> {
        let side = self.config.vote_voxel_side();
        self.votes.clear();
        for (k, cloud) in clouds.iter().enumerate() {
            let k = k as u32;
            for &p in &cloud.points {
                if !p.iter().all(|c| c.is_finite()) {
                    continue;
                }
                let key = vote_key(p, side).map_err(|far| {
                    CoreError::StaticFilter(format!(
                        "baseline cloud {k}: point ({}, {}, {}) lies more than {far} m from \
                         the origin along an axis, too far for the voting grid; remove it or \
                         set a larger vote_voxel",
                        p[0], p[1], p[2]
                    ))
                })?;
                let entry = self.votes.entry(key).or_insert((u32::MAX, 0));
                if entry.0 != k {
                    *entry = (k, entry.1 + 1);
                }
            }
        }
        Ok(())
    }
}

/// The voting cell of a finite point, or the farthest reach of the grid where it lies outside.
fn vote_key(p: [f32; 3], side: f32) -> std::result::Result<u64, f64> {
    let mut key = 0u64;
    for &c in &p {
        let i = (c as f64 / side as f64).floor();
        if !(i >= -(VOTE_HALF_RANGE as f64) && i < VOTE_HALF_RANGE as f64) {
            return Err(VOTE_HALF_RANGE as f64 * side as f64);
        }
        key = (key << 21) | (i as i64 + VOTE_HALF_RANGE) as u64;
    }
    Ok(key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Pose;
    use crate::sensing::{CameraModel, DepthKind, FovAxis};
    use proptest::prelude::*;

    fn camera() -> DepthProjector {
        let cam = CameraModel::from_fov(48, 36, 1.1, FovAxis::Diagonal, DepthKind::Radial)
            .unwrap()
            .with_range(0.2, 8.0)
            .unwrap();
        DepthProjector::new(cam, Pose::identity())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]
        /// The own-pixel shortcut of frame baselines: points a hair inside or outside the
        /// radius of their own pixel's baseline point, under their own pixel, a wrong one or
        /// one outside the image, give exactly the brute force's set.
        #[test]
        fn own_pixel_shortcut_gives_the_oracle_set(
            depths in prop::collection::vec(prop::option::of(0.5f32..3.0), 48 * 36),
            moves in prop::collection::vec(
                (any::<prop::sample::Index>(), -1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0, 0usize..6, 0u32..4),
                1..300,
            ),
            radius in 0.005f32..0.1,
        ) {
            let projector = camera();
            let frame: Vec<f32> = depths.iter().map(|d| d.unwrap_or(f32::NAN)).collect();
            let config = StaticFilterConfig { radius, ..Default::default() };
            let mut filters = Vec::new();
            for method in [StaticMethod::Voxel, StaticMethod::KdTree] {
                let mut f = StaticFilter::new(method, config).unwrap();
                f.capture_baseline(&[&frame], &projector).unwrap();
                filters.push(f);
            }
            let baseline = filters[0].baseline_points().to_vec();
            prop_assume!(!baseline.is_empty());
            let mut base_cloud = PointCloud::default();
            projector.project(&frame, &mut base_cloud).unwrap();
            let factors = [0.5f32, 1.0 - 3e-7, 1.0, 1.0 + 3e-7, 1.001, 3.0];
            let mut input = PointCloud::default();
            for (index, x, y, z, f, pixel_kind) in moves {
                let i = index.index(base_cloud.len());
                let b = base_cloud.points[i];
                let n = (x * x + y * y + z * z).sqrt().max(1e-3);
                let s = radius * factors[f] / n;
                let p = [b[0] + x * s, b[1] + y * s, b[2] + z * s];
                let pixel = match pixel_kind {
                    0 | 1 => base_cloud.pixels[i],
                    2 => base_cloud.pixels[(i * 7 + 3) % base_cloud.len()],
                    _ => 48 * 36 + 5,
                };
                input.push(p, pixel);
            }
            let mut expected = PointCloud::default();
            reference::filter(&baseline, radius, &input, &mut expected).unwrap();
            for filter in &filters {
                let mut out = PointCloud::default();
                filter.filter(&input, &mut out).unwrap();
                prop_assert_eq!(&out, &expected, "{}", filter.method());
                prop_assert_eq!(filter.count_dynamic(&input).unwrap(), expected.len());
            }
        }
    }
}
