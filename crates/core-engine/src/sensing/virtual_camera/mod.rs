//! The virtual depth camera: ray-cast depth and label images of a [`RenderScene`].
//!
//! [`RayCastCamera`] casts one ray per pixel (the pixel's ray of a [`DepthProjector`], so that
//! the depth it writes back-projects exactly onto the surface it hit) against parry3d shapes.
//! The ray's direction is the projector's table entry: unit length for radial depth, `Z = 1`
//! for planar depth, so parry's time of impact *is* the depth value in the camera's own kind.
//!
//! **Invalid pixels are `0.0`** (nothing hit, beyond the camera's or the noise model's range,
//! dropped at an edge), which [`DepthProjector::project`] skips like NaN, and which the 16-bit
//! millimetre convention of ROS and RealSense shares. Valid depth is always finite and positive.
//!
//! **Labels** (`u16`, [`NO_LABEL`] = 0 = nothing): the label of the nearest body along the
//! pixel's ray, whether or not the depth value is valid (a dropped or out-of-range pixel
//! still says what it would have seen). They are ground truth for scoring filters.
//!
//! **Speed**: the static bodies are rendered once per camera and cached (again only when the
//! scene's [`RenderScene::static_revision`] changes). Each frame starts from that image and
//! re-casts only the pixels inside the projected bounding-sphere rectangle of each visible
//! moving body, against that body alone, keeping the nearer hit; a ray/sphere test precedes
//! every parry ray cast. Rows run in parallel on rayon's pool; the result does not depend on the
//! number of threads (noise is counter-based, see [`noise`]).
//!
//! [`DepthRenderer`] is the trait a GPU camera will implement too.

pub mod noise;
pub mod scene;

use nalgebra::{Point3, Vector3};
use parry3d::math::Pose as ParryPose;
use parry3d::math::Vec3;
use parry3d::query::Ray;
use rayon::prelude::*;

use crate::bounds::hull::clip_ray;
use crate::error::{CoreError, Result};
use crate::math::Pose;
use crate::math::parry_seam::{array_to_parry, to_parry_pose};

use super::camera::{CameraModel, FrameConvention};
use super::projector::DepthProjector;

pub use noise::{KinectNoise, NoiseModel};
pub use scene::{DynamicId, NO_LABEL, RenderScene, SceneBody};

/// One frame of a depth camera: depth values (metres, `0.0` = invalid) and labels, row-major,
/// pixel `(u, v)` at `v * width + u`.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthFrame {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Depth values in the camera's depth kind, metres; `0.0` where invalid.
    pub depth: Vec<f32>,
    /// Label of the nearest body along each pixel's ray; [`NO_LABEL`] where nothing is hit.
    pub labels: Vec<u16>,
}

impl DepthFrame {
    /// A frame of the camera's size, every pixel invalid and unlabelled.
    pub fn new(model: &CameraModel) -> Self {
        Self {
            width: model.width(),
            height: model.height(),
            depth: vec![0.0; model.pixel_count()],
            labels: vec![NO_LABEL; model.pixel_count()],
        }
    }

    /// Number of pixels with a valid depth value.
    pub fn valid_count(&self) -> usize {
        self.depth.iter().filter(|d| **d > 0.0).count()
    }

    /// A 64-bit digest of the depth bits and labels: equal frames, equal digests. One word per
    /// pixel (depth bits and label) goes into four interleaved lanes of xor, multiply, rotate
    /// (each step a bijection, so frames that differ in one pixel always differ), folded with
    /// SplitMix64; byte-wise FNV-1a cost 15 % of a 1280 x 720 frame.
    pub fn digest(&self) -> u64 {
        const K: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut lanes = [0xcbf2_9ce4_8422_2325u64, 1, 2, 3];
        let word = |d: &f32, l: &u16| ((d.to_bits() as u64) << 16) | *l as u64;
        let mix = |h: u64, w: u64| (h ^ w).wrapping_mul(K).rotate_left(23);
        let depth = self.depth.chunks_exact(4);
        let labels = self.labels.chunks_exact(4);
        let (depth_rest, labels_rest) = (depth.remainder(), labels.remainder());
        for (d, l) in depth.zip(labels) {
            for k in 0..4 {
                lanes[k] = mix(lanes[k], word(&d[k], &l[k]));
            }
        }
        for (d, l) in depth_rest.iter().zip(labels_rest) {
            lanes[0] = mix(lanes[0], word(d, l));
        }
        // Frames of other lengths (or a depth/label length mismatch) differ too.
        let mut h = noise::splitmix64(self.depth.len() as u64 ^ ((self.labels.len() as u64) << 32));
        for lane in lanes {
            h = noise::splitmix64(h ^ lane);
        }
        h
    }
}

/// What a rendered frame cost.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Whether the static image was (re-)rendered for this frame.
    pub static_rendered: bool,
    /// Pixel/body pairs examined for moving bodies (inside the projected rectangles).
    pub candidate_pixels: usize,
    /// parry ray casts made for moving bodies (after the bounding-sphere test).
    pub ray_casts: usize,
}

/// A depth camera that renders a [`RenderScene`]: the common surface of the CPU ray caster and
/// the GPU camera to come.
pub trait DepthRenderer {
    /// The camera model (size, intrinsics, depth kind, range).
    fn model(&self) -> &CameraModel;
    /// The camera's pose in the world (`P_world = T * P_camera`).
    fn camera_to_world(&self) -> &Pose;
    /// The noise model applied to each frame.
    fn noise(&self) -> &NoiseModel;
    /// Renders the scene into `out` (resized as needed). `frame_seed` drives the noise: the
    /// same scene, camera and seed give the same frame bit for bit.
    fn render(
        &mut self,
        scene: &RenderScene,
        frame_seed: u64,
        out: &mut DepthFrame,
    ) -> Result<RenderStats>;
}

/// A moving body prepared for one frame: parry pose, world bounding sphere, pixel rectangle.
#[derive(Clone, Copy)]
struct ActiveBody {
    index: usize,
    pose: ParryPose,
    center: [f32; 3],
    radius2: f32,
    /// Exact cast where parry's is iterative (cylinders) or inexact (hulls).
    cast: LocalCast,
    /// Inclusive pixel rectangle `(u0, u1, v0, v1)`.
    rect: (usize, usize, usize, usize),
}

/// A static body prepared for the static render: parry pose, world sphere centre, squared
/// radius, index, exact cast.
type StaticCast = (ParryPose, [f32; 3], f32, usize, LocalCast);

/// How a body's rays are cut: parry's cast, or an exact one of our own.
#[derive(Clone, Copy)]
enum LocalCast {
    Parry,
    Cylinder(LocalCylinder),
    /// Face planes placed relative to the camera, a range of the camera's plane buffer.
    Hull(usize, usize),
}

impl LocalCast {
    /// The exact cast of `body` from the camera at `origin`, placing hull planes into `planes`.
    fn new(body: &SceneBody, origin: [f32; 3], planes: &mut Vec<[f32; 4]>) -> Self {
        if let Some(c) = LocalCylinder::new(body, origin) {
            return LocalCast::Cylinder(c);
        }
        let Some(hull) = &body.hull else {
            return LocalCast::Parry;
        };
        let m = body.pose.rotation.to_rotation_matrix();
        let m = m.matrix();
        let rotation = [0, 1, 2].map(|i| [0, 1, 2].map(|k| m[(i, k)] as f32));
        let t = body.pose.translation.vector;
        let start = planes.len();
        hull.place_into(
            rotation,
            [t.x as f32, t.y as f32, t.z as f32],
            origin,
            planes,
        );
        LocalCast::Hull(start, planes.len())
    }

    /// The depth of the first hit before `max`, `None` for no hit.
    #[inline]
    fn cast(
        &self,
        body: &SceneBody,
        pose: &ParryPose,
        origin: Vec3,
        dir: [f32; 3],
        max: f32,
        planes: &[[f32; 4]],
    ) -> Option<f32> {
        match self {
            LocalCast::Cylinder(c) => c.cast(dir, max),
            LocalCast::Hull(a, b) => clip_ray(&planes[*a..*b], dir, max),
            LocalCast::Parry => {
                body.shape
                    .cast_ray(pose, &Ray::new(origin, array_to_parry(dir)), max, true)
            }
        }
    }
}

/// The CPU ray-casting depth camera (parry3d `RayCast`, rayon over rows).
#[derive(Debug, Clone)]
pub struct RayCastCamera {
    projector: DepthProjector,
    world_to_camera: Pose,
    noise: NoiseModel,
    static_depth: Vec<f32>,
    static_labels: Vec<u16>,
    static_revision: Option<u64>,
    clean: Vec<f32>,
    active: Vec<ActiveBodyDebug>,
    /// Hull planes of this frame's moving bodies, placed relative to the camera.
    planes: Vec<[f32; 4]>,
}

/// `ActiveBody` with a `Debug` that says nothing (parry poses print long).
#[derive(Clone, Copy)]
struct ActiveBodyDebug(ActiveBody);

impl std::fmt::Debug for ActiveBodyDebug {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ActiveBody({})", self.0.index)
    }
}

impl RayCastCamera {
    /// A camera at `camera_to_world` with a noise model (checked).
    pub fn new(model: CameraModel, camera_to_world: Pose, noise: NoiseModel) -> Result<Self> {
        noise.validate()?;
        let n = model.pixel_count();
        Ok(Self {
            projector: DepthProjector::new(model, camera_to_world),
            world_to_camera: camera_to_world.inverse(),
            noise,
            static_depth: vec![f32::INFINITY; n],
            static_labels: vec![NO_LABEL; n],
            static_revision: None,
            clean: vec![f32::INFINITY; n],
            active: Vec::new(),
            planes: Vec::new(),
        })
    }

    /// The projector whose rays this camera casts (use it to back-project the frames).
    pub fn projector(&self) -> &DepthProjector {
        &self.projector
    }

    /// The exact depth along every pixel's ray of the last frame, before noise and range
    /// (`+inf` where nothing is hit).
    pub fn exact_depth(&self) -> &[f32] {
        &self.clean
    }

    /// Renders the static bodies into the cache.
    fn render_static(&mut self, scene: &RenderScene) {
        let width = self.projector.model().width() as usize;
        let projector = &self.projector;
        let origin = array_to_parry(projector.origin());
        let o = projector.origin();
        let mut planes = Vec::new();
        let bodies: Vec<StaticCast> = scene
            .statics()
            .iter()
            .enumerate()
            .map(|(k, b)| {
                let c = b.world_center();
                let r = b.radius as f32;
                (
                    to_parry_pose(&b.pose),
                    [c.x as f32, c.y as f32, c.z as f32],
                    r * r,
                    k,
                    LocalCast::new(b, o, &mut planes),
                )
            })
            .collect();
        let statics = scene.statics();
        self.static_depth
            .par_chunks_mut(width)
            .zip(self.static_labels.par_chunks_mut(width))
            .enumerate()
            .for_each(|(v, (depth_row, label_row))| {
                for u in 0..width {
                    let i = v * width + u;
                    let dir = projector.world_ray(i);
                    let mut best = f32::INFINITY;
                    let mut label = NO_LABEL;
                    for (pose, center, radius2, k, cast) in &bodies {
                        if !sphere_may_hit(o, dir, *center, *radius2, best) {
                            continue;
                        }
                        let max = if best.is_finite() { best } else { f32::MAX };
                        let hit = cast.cast(&statics[*k], pose, origin, dir, max, &planes);
                        if let Some(t) = hit
                            && t < best
                        {
                            best = t;
                            label = statics[*k].label;
                        }
                    }
                    depth_row[u] = best;
                    label_row[u] = label;
                }
            });
        self.static_revision = Some(scene.static_revision());
    }

    /// The pixel rectangle in which a sphere (world centre, radius) can appear; `None` when it
    /// is outside the image or behind the camera.
    fn sphere_rect(
        &self,
        center: &Vector3<f64>,
        radius: f64,
    ) -> Option<(usize, usize, usize, usize)> {
        let model = self.projector.model();
        let (w, h) = (model.width() as usize, model.height() as usize);
        let p = self.world_to_camera * Point3::from(*center);
        if p.z < -radius {
            return None;
        }
        if p.z <= radius * 1.001 + 1e-6 {
            // The sphere reaches the camera's plane: any pixel may see it.
            return Some((0, w - 1, 0, h - 1));
        }
        let (right, down) = match model.frame() {
            FrameConvention::Report => (-p.y, p.x),
            FrameConvention::Optical => (p.x, p.y),
        };
        let k = model.intrinsics();
        let (u_lo, u_hi) = tangent_slopes(right, p.z, radius);
        let (v_lo, v_hi) = tangent_slopes(down, p.z, radius);
        let span = |lo: f64, hi: f64, f: f64, c: f64, n: usize| -> Option<(usize, usize)> {
            let a = c + f * lo - 1.0;
            let b = c + f * hi + 1.0;
            if b < 0.0 || a > (n - 1) as f64 || !a.is_finite() || !b.is_finite() {
                return None;
            }
            Some((a.max(0.0).floor() as usize, (b.ceil() as usize).min(n - 1)))
        };
        let (u0, u1) = span(u_lo, u_hi, k.fx, k.cx, w)?;
        let (v0, v1) = span(v_lo, v_hi, k.fy, k.cy, h)?;
        Some((u0, u1, v0, v1))
    }

    /// Prepares the visible moving bodies whose rectangles meet the image.
    fn prepare_dynamics(&mut self, scene: &RenderScene) {
        self.active.clear();
        self.planes.clear();
        for (index, body) in scene.dynamics().iter().enumerate() {
            if !body.visible {
                continue;
            }
            let c = body.world_center();
            let Some(rect) = self.sphere_rect(&c, body.radius) else {
                continue;
            };
            let r = body.radius as f32;
            let cast = LocalCast::new(body, self.projector.origin(), &mut self.planes);
            self.active.push(ActiveBodyDebug(ActiveBody {
                cast,
                index,
                pose: to_parry_pose(&body.pose),
                center: [c.x as f32, c.y as f32, c.z as f32],
                radius2: r * r,
                rect,
            }));
        }
    }
}

/// A parry cylinder (axis along its local Y) seen from the camera: rays are turned into its
/// frame once per frame for the origin and per pixel for the direction, then cut analytically
/// (solid: a camera inside gives 0).
#[derive(Clone, Copy)]
struct LocalCylinder {
    /// Rows of the inverse rotation.
    rt: [[f32; 3]; 3],
    /// The camera's optical centre in the cylinder's frame.
    origin: [f32; 3],
    half_height: f32,
    radius: f32,
}

impl LocalCylinder {
    fn new(body: &SceneBody, camera: [f32; 3]) -> Option<Self> {
        let c = body.shape.as_cylinder()?;
        let r = body.pose.rotation.to_rotation_matrix();
        let m = r.matrix();
        let rt = [0, 1, 2].map(|i| [0, 1, 2].map(|k| m[(k, i)] as f32));
        let t = body.pose.translation.vector;
        let rel = [
            camera[0] as f64 - t.x,
            camera[1] as f64 - t.y,
            camera[2] as f64 - t.z,
        ];
        let origin = [0, 1, 2].map(|i| (0..3).map(|k| m[(k, i)] * rel[k]).sum::<f64>() as f32);
        Some(Self {
            rt,
            origin,
            half_height: c.half_height,
            radius: c.radius,
        })
    }

    #[inline]
    fn cast(&self, dir: [f32; 3], max: f32) -> Option<f32> {
        let d = self
            .rt
            .map(|row| row[0] * dir[0] + row[1] * dir[1] + row[2] * dir[2]);
        let o = self.origin;
        let (h, r) = (self.half_height, self.radius);
        let c = o[0] * o[0] + o[2] * o[2] - r * r;
        if c <= 0.0 && o[1].abs() <= h {
            return Some(0.0);
        }
        let mut best = f32::INFINITY;
        let a = d[0] * d[0] + d[2] * d[2];
        if a > 1e-12 {
            let b = o[0] * d[0] + o[2] * d[2];
            let disc = b * b - a * c;
            if disc >= 0.0 {
                let t = (-b - disc.sqrt()) / a;
                if t >= 0.0 && (o[1] + t * d[1]).abs() <= h {
                    best = t;
                }
            }
        }
        if d[1].abs() > 1e-12 {
            for y in [-h, h] {
                let t = (y - o[1]) / d[1];
                if t >= 0.0 && t < best {
                    let x = o[0] + t * d[0];
                    let z = o[2] + t * d[2];
                    if x * x + z * z <= r * r {
                        best = t;
                    }
                }
            }
        }
        (best <= max).then_some(best)
    }
}

/// Extreme slopes `x / z` of the tangents from the origin to a circle at `(x, z)` of radius
/// `r` (requires `z > r`).
fn tangent_slopes(x: f64, z: f64, r: f64) -> (f64, f64) {
    let denom = z * z - r * r;
    let root = r * (x * x + denom).max(0.0).sqrt();
    ((x * z - root) / denom, (x * z + root) / denom)
}

/// Whether the ray `o + t d` (t >= 0) can meet the sphere before `best`.
#[inline]
fn sphere_may_hit(o: [f32; 3], d: [f32; 3], c: [f32; 3], radius2: f32, best: f32) -> bool {
    let oc = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
    let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
    let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - radius2;
    let h = b * b - dd * cc;
    if h < 0.0 {
        return false;
    }
    let s = h.sqrt();
    let t_far = (b + s) / dd;
    if t_far < 0.0 {
        return false;
    }
    let t_near = (b - s) / dd;
    t_near <= best * (1.0 + 1e-6)
}

impl DepthRenderer for RayCastCamera {
    fn model(&self) -> &CameraModel {
        self.projector.model()
    }

    fn camera_to_world(&self) -> &Pose {
        self.projector.camera_to_world()
    }

    fn noise(&self) -> &NoiseModel {
        &self.noise
    }

    fn render(
        &mut self,
        scene: &RenderScene,
        frame_seed: u64,
        out: &mut DepthFrame,
    ) -> Result<RenderStats> {
        let model = *self.projector.model();
        let width = model.width() as usize;
        let n = model.pixel_count();
        if scene.dynamics().iter().chain(scene.statics()).any(|b| {
            let t = b.pose.translation.vector;
            !(t.iter().all(|x| x.is_finite())
                && b.pose.rotation.coords.iter().all(|x| x.is_finite()))
        }) {
            return Err(CoreError::Parameter {
                name: "scene body pose",
                value: f64::NAN,
                message: "a body of the scene has a non-finite pose".into(),
            });
        }
        let mut stats = RenderStats::default();
        if self.static_revision != Some(scene.static_revision()) {
            self.render_static(scene);
            stats.static_rendered = true;
        }
        out.width = model.width();
        out.height = model.height();
        out.depth.resize(n, 0.0);
        out.labels.resize(n, NO_LABEL);
        self.clean.copy_from_slice(&self.static_depth);
        out.labels.copy_from_slice(&self.static_labels);

        // Moving bodies: only inside their projected rectangles, nearer hit wins.
        self.prepare_dynamics(scene);
        let projector = &self.projector;
        let active = &self.active;
        let planes = &self.planes;
        let dynamics = scene.dynamics();
        let o = projector.origin();
        let origin = array_to_parry(o);
        let (candidates, casts) = self
            .clean
            .par_chunks_mut(width)
            .zip(out.labels.par_chunks_mut(width))
            .enumerate()
            .map(|(v, (depth_row, label_row))| {
                let (mut candidates, mut casts) = (0usize, 0usize);
                for ActiveBodyDebug(body) in active {
                    let (u0, u1, v0, v1) = body.rect;
                    if v < v0 || v > v1 {
                        continue;
                    }
                    let shape = &dynamics[body.index];
                    candidates += u1 + 1 - u0;
                    for u in u0..=u1 {
                        let i = v * width + u;
                        let dir = projector.world_ray(i);
                        let best = depth_row[u];
                        if !sphere_may_hit(o, dir, body.center, body.radius2, best) {
                            continue;
                        }
                        casts += 1;
                        let max = if best.is_finite() { best } else { f32::MAX };
                        let hit = body.cast.cast(shape, &body.pose, origin, dir, max, planes);
                        if let Some(t) = hit
                            && t < best
                        {
                            depth_row[u] = t;
                            label_row[u] = shape.label;
                        }
                    }
                }
                (candidates, casts)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        stats.candidate_pixels = candidates;
        stats.ray_casts = casts;

        apply_noise(&self.noise, &model, &self.clean, frame_seed, &mut out.depth);
        Ok(stats)
    }
}

/// The camera's range and noise applied to exact depth: `clean` holds the exact depth along
/// each pixel's ray (`+inf` where nothing is hit), `depth` receives the camera's values (`0.0`
/// where invalid). Rows in parallel; each pixel's noise is a pure function of `frame_seed` and
/// the pixel, so every renderer that produces the same exact depth produces the same frame.
pub fn apply_noise(
    noise: &NoiseModel,
    model: &CameraModel,
    clean: &[f32],
    frame_seed: u64,
    depth: &mut [f32],
) {
    let (width, height) = (model.width() as usize, model.height() as usize);
    depth
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(v, row)| {
            for (u, value) in row.iter_mut().enumerate() {
                let i = v * width + u;
                let d = clean[i];
                *value = match noise {
                    NoiseModel::None => {
                        if model.is_valid_depth(d as f64) {
                            d
                        } else {
                            0.0
                        }
                    }
                    NoiseModel::KinectV2(k) => {
                        kinect_pixel(k, model, clean, width, height, u, v, frame_seed)
                    }
                };
            }
        });
}

/// One pixel through the Kinect-like noise model.
#[allow(clippy::too_many_arguments)]
#[inline]
fn kinect_pixel(
    k: &KinectNoise,
    model: &CameraModel,
    clean: &[f32],
    width: usize,
    height: usize,
    u: usize,
    v: usize,
    seed: u64,
) -> f32 {
    let i = v * width + u;
    let d = clean[i];
    if !(d.is_finite() && d > 0.0) {
        return 0.0;
    }
    if k.edge_dropout > 0.0 {
        let jump = k.edge_jump as f32;
        let is_edge = |j: usize| {
            let n = clean[j];
            !n.is_finite() || (n - d).abs() > jump
        };
        let edge = (u > 0 && is_edge(i - 1))
            || (u + 1 < width && is_edge(i + 1))
            || (v > 0 && is_edge(i - width))
            || (v + 1 < height && is_edge(i + width));
        if edge && noise::unit_open_closed(noise::pixel_random(seed, i, 2)) <= k.edge_dropout {
            return 0.0;
        }
    }
    let d64 = d as f64;
    let noisy = d64 + k.sigma(d64) * noise::pixel_normal(seed, i);
    if noisy < k.min_range || noisy > k.max_range || !model.is_valid_depth(noisy) {
        return 0.0;
    }
    noisy as f32
}

#[cfg(test)]
mod tests;
