//! The sensing uncertainty `Z_d` of ISO/TS 15066 from a camera's noise model: how much
//! nearer to the robot an obstacle's surface can be than the nearest point the camera
//! gives of it, at a working range.
//!
//! | term | value | why |
//! | --- | --- | --- |
//! | noise | `k sigma(r)`, `k =` [`NOISE_SIGMAS`] (planar depth: times the corner ray's length per unit depth) | a depth value errs by more than 3 sigma with probability 0.27 % (Gaussian); along the ray this is a position error |
//! | quantization | half the depth resolution | a depth delivered in steps (`16UC1` millimetres: 1 mm) is rounded by up to half a step |
//! | footprint | `(r / f) sqrt(2) / 2` | pixels sample the surface `r / f` apart (focal length `f` in pixels): a surface point can lie half a pixel diagonal from every sample |
//!
//! `Z_d = noise + quantization + footprint`. The robot filter's padding hides obstacle points
//! that near the robot; it is counted in `Z_r`, not here.

use super::camera::CameraModel;
use super::virtual_camera::NoiseModel;

/// Standard deviations of depth noise counted in `Z_d`.
pub const NOISE_SIGMAS: f64 = 3.0;

/// `Z_d` and its terms for one camera at one range, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensingBudget {
    /// The working range it is computed at (clamped into the camera's valid range).
    pub range: f64,
    /// Depth noise's standard deviation at that range.
    pub sigma: f64,
    /// `NOISE_SIGMAS * sigma`.
    pub noise: f64,
    /// Half the depth resolution.
    pub quantization: f64,
    /// Half a pixel diagonal at that range.
    pub footprint: f64,
    /// How far the camera's extrinsic calibration error can move a point at that range
    /// (0 until [`SensingBudget::with_calibration`] gives the error's bounds).
    pub calibration: f64,
    /// The sum: the smallest `Z_d` this camera supports at that range.
    pub z_d: f64,
}

impl SensingBudget {
    /// The budget with a calibration error of at most `position` metres (the norm of the
    /// camera's position error) and `rotation` radians (the angle of its orientation error):
    /// a point `range` away moves by at most `position + range * rotation` (a chord is
    /// shorter than its arc).
    pub fn with_calibration(mut self, position: f64, rotation: f64) -> Self {
        self.z_d -= self.calibration;
        self.calibration = position.max(0.0) + self.range * rotation.max(0.0);
        self.z_d += self.calibration;
        self
    }
}

/// `Z_d` for a camera `model` with `noise` at working range `range` (metres from the camera),
/// with depth delivered in steps of `depth_resolution` metres (0: floating point).
pub fn sensing_budget(
    model: &CameraModel,
    noise: &NoiseModel,
    range: f64,
    depth_resolution: f64,
) -> SensingBudget {
    let (lo, hi) = match noise {
        NoiseModel::KinectV2(k) => {
            let (a, b) = model.range();
            (a.max(k.min_range), b.min(k.max_range))
        }
        NoiseModel::None => model.range(),
    };
    let range = if hi.is_finite() {
        range.clamp(lo, hi)
    } else {
        range.max(lo)
    };
    let sigma = match noise {
        NoiseModel::KinectV2(k) => k.sigma(range),
        NoiseModel::None => 0.0,
    };
    let k = model.intrinsics();
    let f = k.fx.min(k.fy);
    let footprint = range / f * std::f64::consts::FRAC_1_SQRT_2;
    let quantization = 0.5 * depth_resolution.max(0.0);
    // Noise acts on the depth value; with planar depth a pixel's point moves along its ray by
    // the depth error times the ray's length per unit Z, longest at the image corner.
    let stretch = model.pixel_to_point(0.0, 0.0, 1.0).coords.norm().max(1.0);
    let noise = NOISE_SIGMAS * sigma * stretch;
    SensingBudget {
        range,
        sigma,
        noise,
        quantization,
        footprint,
        calibration: 0.0,
        z_d: noise + quantization + footprint,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensing::KinectNoise;

    #[test]
    fn the_budget_adds_its_terms_by_hand() {
        // Kinect v2 default: f = 474.70 px; at 3 m sigma = 1.5 mm + 1 mm * 9 = 10.5 mm.
        let cam = CameraModel::kinect_v2();
        let b = sensing_budget(
            &cam,
            &NoiseModel::KinectV2(KinectNoise::default()),
            3.0,
            0.001,
        );
        assert!((b.sigma - 0.0105).abs() < 1e-12);
        assert!((b.noise - 0.0315).abs() < 1e-12);
        assert!((b.quantization - 0.0005).abs() < 1e-12);
        let f = cam.intrinsics().fx;
        assert!((f - 474.70).abs() < 0.01);
        assert!((b.footprint - 3.0 / f * 0.5f64.sqrt()).abs() < 1e-12);
        assert!((b.z_d - (b.noise + b.quantization + b.footprint)).abs() < 1e-15);
        // Beyond the noise model's 4.5 m nothing is seen: the range is clamped.
        let far = sensing_budget(
            &cam,
            &NoiseModel::KinectV2(KinectNoise::default()),
            9.0,
            0.0,
        );
        assert_eq!(far.range, 4.5);
        // A calibration error adds its displacement at the working range, once.
        let c = b
            .with_calibration(0.005, 0.01)
            .with_calibration(0.005, 0.01);
        assert!((c.calibration - (0.005 + 3.0 * 0.01)).abs() < 1e-15);
        assert!((c.z_d - (b.z_d + c.calibration)).abs() < 1e-15);
        // Exact depth leaves only the footprint.
        let exact = sensing_budget(&cam, &NoiseModel::None, 2.0, 0.0);
        assert_eq!(exact.z_d, exact.footprint);
    }
}
