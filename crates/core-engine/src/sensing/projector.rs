//! Depth frames to world-frame point clouds, through a per-camera table of pixel rays.
//!
//! For a fixed camera every pixel's ray in the world is fixed, so [`DepthProjector`] computes
//! `R * ray(u, v)` once; a frame then costs one multiply-add per coordinate per pixel:
//! `P_world = origin + d * ray_world`. Output goes into a reused [`PointCloud`] (flat
//! `[f32; 3]` points plus the pixel index each came from): nothing is allocated per frame once
//! the cloud has grown to the image size.

use nalgebra::{Point3, Vector3};

use crate::error::{CoreError, Result};
use crate::math::Pose;

use super::camera::CameraModel;

/// A point cloud as flat arrays: `points[i]` (metres, world frame) came from pixel
/// `pixels[i]` (`v * width + u`). Points keep the image's row-major order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions.
    pub points: Vec<[f32; 3]>,
    /// Source pixel of each point (row-major index), same length as `points`.
    pub pixels: Vec<u32>,
}

impl PointCloud {
    /// An empty cloud with room for `capacity` points.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            points: Vec::with_capacity(capacity),
            pixels: Vec::with_capacity(capacity),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Removes every point, keeping the memory.
    pub fn clear(&mut self) {
        self.points.clear();
        self.pixels.clear();
    }

    /// Appends a point.
    #[inline]
    pub fn push(&mut self, point: [f32; 3], pixel: u32) {
        self.points.push(point);
        self.pixels.push(pixel);
    }

    /// Replaces the contents with the items whose flag is true, in order. This is the hot
    /// path of every filter: a branch-free compaction that writes every item and advances the
    /// write position only for kept ones (two `push`es per point cost several times more).
    /// No allocation once the capacity has grown to the largest input.
    pub fn assign_filtered<I>(&mut self, items: I)
    where
        I: ExactSizeIterator<Item = ([f32; 3], u32, bool)>,
    {
        let n = items.len();
        self.points.clear();
        self.pixels.clear();
        self.points.reserve(n);
        self.pixels.reserve(n);
        let points = &mut self.points.spare_capacity_mut()[..n];
        let pixels = &mut self.pixels.spare_capacity_mut()[..n];
        let mut kept = 0;
        // `take(n)`: an iterator that reports a wrong length cannot write out of bounds.
        for (point, pixel, keep) in items.take(n) {
            // At item i, kept <= i < n: always in bounds.
            points[kept].write(point);
            pixels[kept].write(pixel);
            kept += keep as usize;
        }
        // SAFETY: slots 0..kept of both buffers were written above, and kept <= n <= capacity.
        unsafe {
            self.points.set_len(kept);
            self.pixels.set_len(kept);
        }
    }

    /// Keeps the points of `input` for which `keep(point, pixel)` is true (order kept).
    /// Branch-free like [`assign_filtered`](Self::assign_filtered), over plain slices: the
    /// point is read in place and `keep` gets a reference, so no copy goes through the stack.
    pub fn assign_retained(
        &mut self,
        input: &PointCloud,
        mut keep: impl FnMut(&[f32; 3], u32) -> bool,
    ) {
        let n = input.points.len().min(input.pixels.len());
        let (src, src_pixels) = (&input.points[..n], &input.pixels[..n]);
        self.points.clear();
        self.pixels.clear();
        self.points.reserve(n);
        self.pixels.reserve(n);
        let points = self.points.as_mut_ptr();
        let pixels = self.pixels.as_mut_ptr();
        let mut kept = 0;
        for (point, &pixel) in src.iter().zip(src_pixels) {
            let k = keep(point, pixel);
            // SAFETY: at item i, kept <= i < n <= capacity of both buffers.
            unsafe {
                points.add(kept).write(*point);
                pixels.add(kept).write(pixel);
            }
            kept += k as usize;
        }
        // SAFETY: slots 0..kept of both buffers were written above, and kept <= n.
        unsafe {
            self.points.set_len(kept);
            self.pixels.set_len(kept);
        }
    }
}

/// How many pixels of a frame gave points, and why the others did not.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProjectionStats {
    /// Pixels in the frame.
    pub pixels: usize,
    /// Points written.
    pub valid: usize,
    /// Zero, negative, NaN or infinite values.
    pub invalid: usize,
    /// Finite positive values outside the camera's range.
    pub out_of_range: usize,
}

/// A camera at a pose in the world, with its ray table: turns depth frames into world points.
#[derive(Debug, Clone)]
pub struct DepthProjector {
    model: CameraModel,
    camera_to_world: Pose,
    origin: [f32; 3],
    rays: Vec<[f32; 3]>,
}

impl DepthProjector {
    /// Builds the ray table for a camera at `camera_to_world` (`P_world = T * P_camera`).
    pub fn new(model: CameraModel, camera_to_world: Pose) -> Self {
        let mut this = Self {
            model,
            camera_to_world,
            origin: [0.0; 3],
            rays: Vec::with_capacity(model.pixel_count()),
        };
        this.set_pose(camera_to_world);
        this
    }

    /// Moves the camera (recomputes the ray table, reusing its memory).
    pub fn set_pose(&mut self, camera_to_world: Pose) {
        self.camera_to_world = camera_to_world;
        let t = camera_to_world.translation.vector;
        self.origin = [t.x as f32, t.y as f32, t.z as f32];
        self.rays.clear();
        let rotation = camera_to_world.rotation;
        for v in 0..self.model.height() {
            for u in 0..self.model.width() {
                let r = rotation * self.model.pixel_ray(u as f64, v as f64);
                self.rays.push([r.x as f32, r.y as f32, r.z as f32]);
            }
        }
    }

    /// The camera model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// The camera's pose in the world.
    pub fn camera_to_world(&self) -> &Pose {
        &self.camera_to_world
    }

    /// The world-frame vector of pixel `index` (row-major): its point is `origin + d * ray`.
    pub fn world_ray(&self, index: usize) -> [f32; 3] {
        self.rays[index]
    }

    /// The camera's optical centre in the world.
    pub fn origin(&self) -> [f32; 3] {
        self.origin
    }

    fn check_len(&self, len: usize) -> Result<()> {
        if len != self.model.pixel_count() {
            return Err(CoreError::WrongLength {
                what: "depth frame (width x height pixels)",
                expected: self.model.pixel_count(),
                actual: len,
            });
        }
        Ok(())
    }

    /// Back-projects a frame of depth values in metres (row-major, `v * width + u`) into `out`
    /// (cleared first). Invalid values produce no point.
    pub fn project(&self, depth: &[f32], out: &mut PointCloud) -> Result<ProjectionStats> {
        self.check_len(depth.len())?;
        let (lo, hi) = self.valid_interval();
        let [ox, oy, oz] = self.origin;
        let n = depth.len().min(self.rays.len());
        let (depth, rays) = (&depth[..n], &self.rays[..n]);
        out.clear();
        out.points.reserve(n);
        out.pixels.reserve(n);
        let points = out.points.as_mut_ptr();
        let pixels = out.pixels.as_mut_ptr();
        let mut kept = 0;
        // One pixel: written always, kept (the write position advanced) only when valid.
        // One interval test rejects 0, negatives, NaN (comparisons are false), infinity and
        // the out-of-range values alike.
        let mut invalid = 0;
        let mut one = |kept: &mut usize, index: usize| {
            let (d, ray) = (depth[index], rays[index]);
            invalid += !(d > 0.0 && d.is_finite()) as usize;
            // SAFETY: kept <= index < n <= capacity of both buffers.
            unsafe {
                points
                    .add(*kept)
                    .write([ox + d * ray[0], oy + d * ray[1], oz + d * ray[2]]);
                pixels.add(*kept).write(index as u32);
            }
            *kept += (d >= lo && d <= hi) as usize;
        };
        // Runs of four valid pixels (most of a frame: valid and invalid pixels come in large
        // regions; none of them is invalid since `lo > 0` and `hi` is finite) as one block of
        // 12 multiply-adds that the compiler vectorizes: the same operations per coordinate
        // as one by one, so the same bits.
        let flat = rays.as_flattened();
        let o = [ox, oy, oz, ox, oy, oz, ox, oy, oz, ox, oy, oz];
        let blocks = n / 4;
        for block in 0..blocks {
            let i = block * 4;
            let d = [depth[i], depth[i + 1], depth[i + 2], depth[i + 3]];
            let valid = d.iter().fold(true, |all, &d| all & (d >= lo) & (d <= hi));
            if valid {
                let r = &flat[i * 3..i * 3 + 12];
                let mut v = [0f32; 12];
                for k in 0..12 {
                    v[k] = o[k] + d[k / 3] * r[k];
                }
                // SAFETY: kept <= i and i + 4 <= n <= capacity of both buffers.
                unsafe {
                    std::ptr::copy_nonoverlapping(v.as_ptr(), points.add(kept).cast::<f32>(), 12);
                    let px = i as u32;
                    pixels.add(kept).cast::<[u32; 4]>().write_unaligned([
                        px,
                        px + 1,
                        px + 2,
                        px + 3,
                    ]);
                }
                kept += 4;
            } else {
                for index in i..i + 4 {
                    one(&mut kept, index);
                }
            }
        }
        for index in blocks * 4..n {
            one(&mut kept, index);
        }
        // SAFETY: slots 0..kept of both buffers were written above, and kept <= n.
        unsafe {
            out.points.set_len(kept);
            out.pixels.set_len(kept);
        }
        Ok(ProjectionStats {
            pixels: n,
            valid: kept,
            invalid,
            out_of_range: n - kept - invalid,
        })
    }

    /// Back-projects only the listed pixels (row-major indices whose depths are valid, for
    /// example the dynamic pixels of an image-space filter) into `out`, in the given order.
    pub fn project_pixels(
        &self,
        depth: &[f32],
        pixels: &[u32],
        out: &mut PointCloud,
    ) -> Result<()> {
        self.check_len(depth.len())?;
        let [ox, oy, oz] = self.origin;
        let n = depth.len();
        out.assign_filtered(pixels.iter().map(|&pixel| {
            let i = pixel as usize;
            if i >= n {
                return ([f32::NAN; 3], pixel, false);
            }
            let (d, ray) = (depth[i], self.rays[i]);
            (
                [ox + d * ray[0], oy + d * ray[1], oz + d * ray[2]],
                pixel,
                true,
            )
        }));
        Ok(())
    }

    /// The depths that give a point: `[lo, hi]` with `lo > 0` and `hi` finite.
    pub fn valid_interval(&self) -> (f32, f32) {
        let (min, max) = self.model.range();
        (
            (min as f32).max(f32::MIN_POSITIVE),
            (max as f32).min(f32::MAX),
        )
    }

    /// Back-projects a 16-bit frame (ROS `16UC1`, RealSense): `metres = raw * scale`
    /// (`scale = 0.001` for millimetres). Raw 0 means no measurement.
    pub fn project_u16(
        &self,
        depth: &[u16],
        scale: f32,
        out: &mut PointCloud,
    ) -> Result<ProjectionStats> {
        self.check_len(depth.len())?;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(CoreError::Parameter {
                name: "depth scale",
                value: scale as f64,
                message: "must be a positive number of metres per unit (0.001 for millimetres)"
                    .into(),
            });
        }
        Ok(self.project_with(depth.iter().map(|&raw| raw as f32 * scale), out))
    }

    #[inline]
    fn project_with(
        &self,
        depth: impl ExactSizeIterator<Item = f32>,
        out: &mut PointCloud,
    ) -> ProjectionStats {
        let (min, max) = self.model.range();
        let (min, max) = (min as f32, max as f32);
        let [ox, oy, oz] = self.origin;
        let mut invalid = 0;
        let mut out_of_range = 0;
        out.assign_filtered(depth.zip(&self.rays).enumerate().map(|(index, (d, ray))| {
            // `d > 0.0` is false for NaN as well; infinity fails the range test.
            let measured = d > 0.0 && d.is_finite();
            let in_range = d >= min && d <= max;
            invalid += !measured as usize;
            out_of_range += (measured && !in_range) as usize;
            let point = [ox + d * ray[0], oy + d * ray[1], oz + d * ray[2]];
            (point, index as u32, measured && in_range)
        }));
        ProjectionStats {
            pixels: self.rays.len(),
            valid: out.len(),
            invalid,
            out_of_range,
        }
    }

    /// The exact (`f64`) world point of pixel `(u, v)` at `depth`, for checks and tools.
    pub fn pixel_to_world(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        self.camera_to_world * self.model.pixel_to_point(u, v, depth)
    }

    /// Where a world point appears: `(u, v, depth)`, or `None` behind the camera.
    pub fn world_to_pixel(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        self.model
            .point_to_pixel(&self.camera_to_world.inverse_transform_point(p))
    }

    /// The viewing direction (camera Z axis) in the world.
    pub fn forward(&self) -> Vector3<f64> {
        self.camera_to_world.rotation * Vector3::z()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{look_at, pose_from_xyz_rpy};
    use crate::sensing::{DepthKind, FovAxis, Intrinsics};

    fn camera_pose() -> Pose {
        look_at(
            Vector3::new(2.0, 0.5, 1.8),
            Vector3::new(0.0, 0.0, 0.4),
            Vector3::z(),
        )
        .unwrap()
    }

    #[test]
    fn table_projection_matches_the_exact_formula() {
        let cam = CameraModel::kinect_v2();
        let projector = DepthProjector::new(cam, camera_pose());
        let (w, h) = (cam.width() as usize, cam.height() as usize);
        let depth: Vec<f32> = (0..w * h)
            .map(|i| 0.6 + (i % 997) as f32 * 0.0035)
            .collect();
        let mut cloud = PointCloud::default();
        let stats = projector.project(&depth, &mut cloud).unwrap();
        assert_eq!(stats.valid, w * h);
        assert_eq!(cloud.len(), w * h);
        for i in (0..w * h).step_by(1013) {
            let (u, v) = ((i % w) as f64, (i / w) as f64);
            let exact = projector.pixel_to_world(u, v, depth[i] as f64);
            let p = cloud.points[i];
            let err = (Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64) - exact.coords).norm();
            assert!(err < 1e-5, "pixel {i}: error {err}");
            assert_eq!(cloud.pixels[i], i as u32);
        }
    }

    #[test]
    fn world_round_trip_for_both_depth_kinds() {
        for kind in [DepthKind::Radial, DepthKind::Planar] {
            let cam = CameraModel::from_fov(64, 48, 1.2, FovAxis::Horizontal, kind).unwrap();
            let projector =
                DepthProjector::new(cam, pose_from_xyz_rpy([0.3, -0.2, 2.0], [3.0, 0.1, -0.4]));
            for &(u, v, d) in &[
                (0.0, 0.0, 1.0),
                (63.0, 47.0, 3.5),
                (31.5, 23.5, 2.0),
                (12.0, 40.0, 0.7),
            ] {
                let p = projector.pixel_to_world(u, v, d);
                let (u2, v2, d2) = projector.world_to_pixel(&p).unwrap();
                assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9 && (d - d2).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn invalid_values_give_no_point_and_are_counted() {
        let cam = CameraModel::from_intrinsics(
            4,
            2,
            Intrinsics {
                fx: 2.0,
                fy: 2.0,
                cx: 1.5,
                cy: 0.5,
            },
            DepthKind::Planar,
        )
        .unwrap()
        .with_range(0.5, 4.0)
        .unwrap();
        let projector = DepthProjector::new(cam, Pose::identity());
        let depth = [0.0, -1.0, f32::NAN, f32::INFINITY, 1.0, 0.4, 4.5, 2.0];
        let mut cloud = PointCloud::default();
        let stats = projector.project(&depth, &mut cloud).unwrap();
        assert_eq!(cloud.pixels, vec![4, 7]);
        assert_eq!(
            stats,
            ProjectionStats {
                pixels: 8,
                valid: 2,
                invalid: 4,
                out_of_range: 2
            }
        );
        // Pixel 7 is (u = 3, v = 1): planar depth 2 -> Z = 2.
        assert!((cloud.points[1][2] - 2.0).abs() < 1e-6);
    }

    #[test]
    fn sixteen_bit_millimetres() {
        let cam = CameraModel::from_fov(3, 1, 1.0, FovAxis::Horizontal, DepthKind::Planar).unwrap();
        let projector = DepthProjector::new(cam, Pose::identity());
        let mut cloud = PointCloud::default();
        let stats = projector
            .project_u16(&[0, 1500, 65535], 0.001, &mut cloud)
            .unwrap();
        assert_eq!(stats.valid, 2);
        assert!((cloud.points[0][2] - 1.5).abs() < 1e-6);
        assert!((cloud.points[1][2] - 65.535).abs() < 1e-3);
        assert!(projector.project_u16(&[0, 0, 0], 0.0, &mut cloud).is_err());
    }

    #[test]
    fn wrong_length_is_an_error_and_leaves_the_cloud_alone() {
        let projector = DepthProjector::new(CameraModel::kinect_v2(), Pose::identity());
        let mut cloud = PointCloud::default();
        cloud.push([1.0, 2.0, 3.0], 0);
        let err = projector.project(&[1.0; 100], &mut cloud).unwrap_err();
        assert!(
            err.to_string().contains("expected 217088 values, got 100"),
            "{err}"
        );
        assert_eq!(cloud.len(), 1);
    }

    #[test]
    fn blocks_and_single_pixels_give_the_same_bits_and_counts() {
        // Valid and invalid runs of every length and phase against the blocks of four.
        let cam = CameraModel::from_fov(67, 41, 1.0, FovAxis::Horizontal, DepthKind::Radial)
            .unwrap()
            .with_range(0.5, 4.0)
            .unwrap();
        let projector = DepthProjector::new(cam, camera_pose());
        let kinds = [
            1.7f32,
            0.0,
            f32::NAN,
            4.5,
            0.3,
            f32::INFINITY,
            -1.0,
            3.999,
            0.5,
            4.0,
        ];
        let mut state = 12345u32;
        let depth: Vec<f32> = (0..cam.pixel_count())
            .map(|i| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                // Long valid stretches with short mixed ones.
                if (state >> 28) < 11 {
                    0.6 + (i % 113) as f32 * 0.03
                } else {
                    kinds[(state >> 8) as usize % kinds.len()]
                }
            })
            .collect();
        let mut cloud = PointCloud::default();
        let stats = projector.project(&depth, &mut cloud).unwrap();
        let (lo, hi) = projector.valid_interval();
        let o = projector.origin();
        let mut expected = PointCloud::default();
        let (mut invalid, mut out_of_range) = (0, 0);
        for (i, &d) in depth.iter().enumerate() {
            if !(d > 0.0 && d.is_finite()) {
                invalid += 1;
            } else if !(d >= lo && d <= hi) {
                out_of_range += 1;
            } else {
                let r = projector.world_ray(i);
                expected.push(
                    [o[0] + d * r[0], o[1] + d * r[1], o[2] + d * r[2]],
                    i as u32,
                );
            }
        }
        assert_eq!(cloud, expected);
        assert_eq!(
            stats,
            ProjectionStats {
                pixels: depth.len(),
                valid: expected.len(),
                invalid,
                out_of_range
            }
        );
        assert!(invalid > 20 && out_of_range > 20 && expected.len() > 200);
    }

    #[test]
    fn reusing_the_cloud_does_not_reallocate() {
        let cam = CameraModel::kinect_v2();
        let projector = DepthProjector::new(cam, camera_pose());
        let depth = vec![2.0f32; cam.pixel_count()];
        let mut cloud = PointCloud::with_capacity(cam.pixel_count());
        let before = cloud.points.as_ptr();
        projector.project(&depth, &mut cloud).unwrap();
        projector.project(&depth, &mut cloud).unwrap();
        assert_eq!(before, cloud.points.as_ptr());
    }
}
