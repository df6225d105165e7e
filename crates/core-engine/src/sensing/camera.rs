//! Pinhole camera models: intrinsics from a field of view or from `fx, fy, cx, cy`, radial or
//! planar depth, and exact (`f64`) back-projection and projection of single pixels.
//!
//! The camera frame is the report's: X down the image rows, Y towards the image's left, Z
//! forward (right-handed). [`FrameConvention::Optical`] selects the ROS/OpenCV optical frame
//! (X right, Y down, Z forward) instead, for hosts whose camera poses are given in it.

use nalgebra::{Point3, Vector3};

use crate::error::{CoreError, Result};

/// What a depth value measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DepthKind {
    /// Distance from the optical centre along the pixel's ray (the report's virtual Kinect).
    #[default]
    Radial,
    /// Distance along the optical axis, `Z` (RealSense, Kinect SDK, ROS depth images).
    Planar,
}

/// Which extent of the image a field of view spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FovAxis {
    /// The image diagonal (the report's convention).
    #[default]
    Diagonal,
    /// The image width.
    Horizontal,
    /// The image height.
    Vertical,
}

/// Axes of the camera frame in which points come out and camera poses are given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrameConvention {
    /// X down the image rows, Y towards the image's left, Z forward (the report's frame).
    #[default]
    Report,
    /// X right along the rows, Y down, Z forward (ROS `*_optical_frame`, OpenCV).
    Optical,
}

/// Pinhole intrinsics in pixels: focal lengths and principal point. Pixel `(u, v)` is column
/// `u`, row `v`; pixel centres lie at integer coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along the image rows (u), pixels.
    pub fx: f64,
    /// Focal length along the image columns (v), pixels.
    pub fy: f64,
    /// Principal point, column.
    pub cx: f64,
    /// Principal point, row.
    pub cy: f64,
}

/// A depth camera: image size, intrinsics, depth kind, valid range, frame convention.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    width: u32,
    height: u32,
    intrinsics: Intrinsics,
    depth_kind: DepthKind,
    min_range: f64,
    max_range: f64,
    frame: FrameConvention,
}

/// Kinect v2 depth camera as in the report: 512 x 424 pixels.
pub const KINECT_V2_WIDTH: u32 = 512;
/// Kinect v2 image height.
pub const KINECT_V2_HEIGHT: u32 = 424;
/// Kinect v2 field of view used by the report, degrees (diagonal).
pub const KINECT_V2_FOV_DEG: f64 = 70.0;

impl CameraModel {
    /// A camera from a field of view (radians) across `axis`: one focal length for both axes,
    /// principal point at the image centre `((w - 1) / 2, (h - 1) / 2)`.
    pub fn from_fov(
        width: u32,
        height: u32,
        fov: f64,
        axis: FovAxis,
        depth_kind: DepthKind,
    ) -> Result<Self> {
        check_size(width, height)?;
        if !(fov.is_finite() && fov > 0.0 && fov < std::f64::consts::PI) {
            return Err(CoreError::Camera(format!(
                "field of view must be between 0 and 180 degrees, got {} degrees",
                fov.to_degrees()
            )));
        }
        let (w, h) = (width as f64, height as f64);
        let extent = match axis {
            FovAxis::Diagonal => (w * w + h * h).sqrt(),
            FovAxis::Horizontal => w,
            FovAxis::Vertical => h,
        };
        let f = extent / (2.0 * (fov / 2.0).tan());
        Self::from_intrinsics(
            width,
            height,
            Intrinsics {
                fx: f,
                fy: f,
                cx: (w - 1.0) / 2.0,
                cy: (h - 1.0) / 2.0,
            },
            depth_kind,
        )
    }

    /// A camera from explicit intrinsics.
    pub fn from_intrinsics(
        width: u32,
        height: u32,
        intrinsics: Intrinsics,
        depth_kind: DepthKind,
    ) -> Result<Self> {
        check_size(width, height)?;
        let Intrinsics { fx, fy, cx, cy } = intrinsics;
        if !(fx.is_finite() && fx > 0.0 && fy.is_finite() && fy > 0.0) {
            return Err(CoreError::Camera(format!(
                "focal lengths must be positive pixels, got fx = {fx}, fy = {fy}"
            )));
        }
        if !(cx.is_finite() && cy.is_finite()) {
            return Err(CoreError::Camera(format!(
                "principal point must be finite, got cx = {cx}, cy = {cy}"
            )));
        }
        Ok(Self {
            width,
            height,
            intrinsics,
            depth_kind,
            min_range: 0.0,
            max_range: f64::INFINITY,
            frame: FrameConvention::Report,
        })
    }

    /// The report's virtual Kinect v2: 512 x 424, 70 degrees diagonal, radial depth, range
    /// 0.5 to 4.5 m.
    pub fn kinect_v2() -> Self {
        Self::from_fov(
            KINECT_V2_WIDTH,
            KINECT_V2_HEIGHT,
            KINECT_V2_FOV_DEG.to_radians(),
            FovAxis::Diagonal,
            DepthKind::Radial,
        )
        .expect("constant parameters are valid")
        .with_range(0.5, 4.5)
        .expect("constant range is valid")
    }

    /// The same camera with depth values outside `[min, max]` metres treated as invalid.
    pub fn with_range(mut self, min: f64, max: f64) -> Result<Self> {
        if !(min.is_finite() && min >= 0.0 && max > min) {
            return Err(CoreError::Camera(format!(
                "range must satisfy 0 <= min < max, got min = {min}, max = {max}"
            )));
        }
        self.min_range = min;
        self.max_range = max;
        Ok(self)
    }

    /// The same camera with its frame in another convention.
    pub fn with_frame(mut self, frame: FrameConvention) -> Self {
        self.frame = frame;
        self
    }

    /// Image width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Image height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Number of pixels, the length of a depth frame.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
    /// Focal lengths and principal point.
    pub fn intrinsics(&self) -> Intrinsics {
        self.intrinsics
    }
    /// What depth values measure.
    pub fn depth_kind(&self) -> DepthKind {
        self.depth_kind
    }
    /// Valid depth range `(min, max)`, metres, applied to depth values as given.
    pub fn range(&self) -> (f64, f64) {
        (self.min_range, self.max_range)
    }
    /// The camera frame's axes.
    pub fn frame(&self) -> FrameConvention {
        self.frame
    }

    /// Whether a depth value yields a point: finite, positive, within the range.
    #[inline]
    pub fn is_valid_depth(&self, depth: f64) -> bool {
        depth.is_finite() && depth > 0.0 && depth >= self.min_range && depth <= self.max_range
    }

    /// The point (camera frame) that `depth` measures along pixel `(u, v)`, with the formulas
    /// of the report: `t = sqrt(((u - cx) / fx)^2 + ((v - cy) / fy)^2 + 1)`, then for radial
    /// depth `X = (v - cy) d / (fy t)`, `Y = (cx - u) d / (fx t)`, `Z = d / t` (planar: `t = 1`).
    pub fn pixel_to_point(&self, u: f64, v: f64, depth: f64) -> Point3<f64> {
        let ray = self.pixel_ray(u, v);
        Point3::from(ray * depth)
    }

    /// The vector that, scaled by a depth value, gives the point of pixel `(u, v)` (camera
    /// frame). Its Z component is `1 / t` for radial depth and `1` for planar depth.
    pub fn pixel_ray(&self, u: f64, v: f64) -> Vector3<f64> {
        let Intrinsics { fx, fy, cx, cy } = self.intrinsics;
        let a = (u - cx) / fx; // to the right, along the rows
        let b = (v - cy) / fy; // down, along the columns
        let scale = match self.depth_kind {
            DepthKind::Radial => 1.0 / (a * a + b * b + 1.0).sqrt(),
            DepthKind::Planar => 1.0,
        };
        match self.frame {
            FrameConvention::Report => Vector3::new(b * scale, -a * scale, scale),
            FrameConvention::Optical => Vector3::new(a * scale, b * scale, scale),
        }
    }

    /// The pixel coordinates `(u, v)` and the depth value a point (camera frame) would be
    /// measured at; `None` behind the camera. The pixel may lie outside the image.
    pub fn point_to_pixel(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let Intrinsics { fx, fy, cx, cy } = self.intrinsics;
        if p.z.is_nan() || p.z <= 0.0 {
            return None;
        }
        let (right, down) = match self.frame {
            FrameConvention::Report => (-p.y, p.x),
            FrameConvention::Optical => (p.x, p.y),
        };
        let u = cx + fx * right / p.z;
        let v = cy + fy * down / p.z;
        let depth = match self.depth_kind {
            DepthKind::Radial => p.coords.norm(),
            DepthKind::Planar => p.z,
        };
        Some((u, v, depth))
    }
}

fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > 16384 || height > 16384 {
        return Err(CoreError::Camera(format!(
            "image size must be 1 to 16384 pixels each way, got {width} x {height}"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinect_v2_has_the_reports_numbers() {
        let cam = CameraModel::kinect_v2();
        assert_eq!(cam.pixel_count(), 217_088);
        let k = cam.intrinsics();
        // f = sqrt(512^2 + 424^2) / (2 tan(35 deg)) = 474.70 px.
        let expected =
            (512.0f64 * 512.0 + 424.0 * 424.0).sqrt() / (2.0 * 35.0f64.to_radians().tan());
        assert_eq!(k.fx, expected);
        assert_eq!(k.fy, expected);
        assert!((k.fx - 474.70).abs() < 0.005, "f = {}", k.fx);
        assert_eq!((k.cx, k.cy), (255.5, 211.5));
    }

    #[test]
    fn report_formulas_at_chosen_pixels() {
        let cam = CameraModel::kinect_v2();
        let f = cam.intrinsics().fx;
        for &(u, v, d) in &[
            (0.0, 0.0, 2.0),
            (511.0, 423.0, 1.25),
            (255.5, 211.5, 3.0),
            (100.0, 300.0, 0.8),
        ] {
            let (cx, cy) = (255.5, 211.5);
            let t = (((u - cx) / f).powi(2) + ((v - cy) / f).powi(2) + 1.0f64).sqrt();
            let p = cam.pixel_to_point(u, v, d);
            assert!((p.x - (v - cy) * d / (f * t)).abs() < 1e-12);
            assert!((p.y - (cx - u) * d / (f * t)).abs() < 1e-12);
            assert!((p.z - d / t).abs() < 1e-12);
            // Radial depth is the distance from the optical centre.
            assert!((p.coords.norm() - d).abs() < 1e-12);
        }
        // The principal point looks straight ahead.
        let centre = cam.pixel_to_point(255.5, 211.5, 2.0);
        assert_eq!((centre.x, centre.y, centre.z), (0.0, 0.0, 2.0));
        // Pixel (0, 0) is top-left: up (X < 0) and to the left (Y > 0).
        let corner = cam.pixel_to_point(0.0, 0.0, 2.0);
        assert!(corner.x < 0.0 && corner.y > 0.0);
    }

    #[test]
    fn horizontal_and_vertical_fov() {
        let h = CameraModel::from_fov(
            640,
            480,
            90f64.to_radians(),
            FovAxis::Horizontal,
            DepthKind::Planar,
        )
        .unwrap();
        assert!((h.intrinsics().fx - 320.0).abs() < 1e-9);
        let v = CameraModel::from_fov(
            640,
            480,
            90f64.to_radians(),
            FovAxis::Vertical,
            DepthKind::Planar,
        )
        .unwrap();
        assert!((v.intrinsics().fy - 240.0).abs() < 1e-9);
    }

    #[test]
    fn projection_round_trips_for_both_depth_kinds_and_frames() {
        for kind in [DepthKind::Radial, DepthKind::Planar] {
            for frame in [FrameConvention::Report, FrameConvention::Optical] {
                let cam = CameraModel::from_intrinsics(
                    1280,
                    720,
                    Intrinsics {
                        fx: 640.0,
                        fy: 630.0,
                        cx: 641.2,
                        cy: 359.7,
                    },
                    kind,
                )
                .unwrap()
                .with_frame(frame);
                for &(u, v, d) in &[(0.0, 0.0, 0.5), (1279.0, 719.0, 4.0), (333.3, 222.2, 2.2)] {
                    let p = cam.pixel_to_point(u, v, d);
                    let (u2, v2, d2) = cam.point_to_pixel(&p).unwrap();
                    assert!(
                        (u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9 && (d - d2).abs() < 1e-12
                    );
                }
                if kind == DepthKind::Planar {
                    assert!((cam.pixel_to_point(10.0, 20.0, 1.5).z - 1.5).abs() < 1e-12);
                }
            }
        }
        let cam = CameraModel::kinect_v2();
        assert!(cam.point_to_pixel(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn optical_frame_is_the_report_frame_turned_about_z() {
        let report = CameraModel::kinect_v2();
        let optical = report.with_frame(FrameConvention::Optical);
        let a = report.pixel_to_point(100.0, 50.0, 2.0);
        let b = optical.pixel_to_point(100.0, 50.0, 2.0);
        assert!(
            (b.x - -a.y).abs() < 1e-12 && (b.y - a.x).abs() < 1e-12 && (b.z - a.z).abs() < 1e-12
        );
    }

    #[test]
    fn bad_parameters_are_refused_with_their_values() {
        let e =
            CameraModel::from_fov(0, 424, 1.0, FovAxis::Diagonal, DepthKind::Radial).unwrap_err();
        assert!(e.to_string().contains("0 x 424"), "{e}");
        let e =
            CameraModel::from_fov(512, 424, 3.5, FovAxis::Diagonal, DepthKind::Radial).unwrap_err();
        assert!(e.to_string().contains("field of view"), "{e}");
        let e = CameraModel::from_intrinsics(
            8,
            8,
            Intrinsics {
                fx: f64::NAN,
                fy: 1.0,
                cx: 0.0,
                cy: 0.0,
            },
            DepthKind::Planar,
        )
        .unwrap_err();
        assert!(e.to_string().contains("fx = NaN"), "{e}");
        assert!(CameraModel::kinect_v2().with_range(2.0, 1.0).is_err());
    }

    #[test]
    fn invalid_depth_values() {
        let cam = CameraModel::kinect_v2();
        for d in [
            0.0,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.49,
            4.51,
        ] {
            assert!(!cam.is_valid_depth(d), "{d}");
        }
        for d in [0.5, 2.0, 4.5] {
            assert!(cam.is_valid_depth(d), "{d}");
        }
    }
}
