//! The virtual camera's noise model and its counter-based random numbers.
//!
//! Random numbers come from SplitMix64 used as a counter-based generator: the value for
//! (frame seed, pixel, stream) is a pure function of those three numbers, so a frame is the
//! same bit for bit whatever the number of threads or the order in which rows are rendered.

use crate::error::{CoreError, Result};

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

/// SplitMix64's output function (Steele, Lea and Flood 2014): a bijective 64-bit mix.
#[inline]
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed derived from a base seed and two counters (for example camera index and frame index),
/// well mixed so that neighbouring counters give unrelated streams.
pub fn derive_seed(base: u64, a: u64, b: u64) -> u64 {
    splitmix64(splitmix64(splitmix64(base) ^ a.wrapping_mul(GOLDEN)) ^ b)
}

/// The `stream`-th 64-bit random value of pixel `index` in the frame seeded with `seed`.
#[inline]
pub fn pixel_random(seed: u64, index: usize, stream: u64) -> u64 {
    splitmix64(
        seed ^ (index as u64)
            .wrapping_mul(4)
            .wrapping_add(stream)
            .wrapping_mul(GOLDEN),
    )
}

/// A uniform number in `(0, 1]` from 64 random bits (the top 53).
#[inline]
pub fn unit_open_closed(bits: u64) -> f64 {
    ((bits >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number for pixel `index` (Box-Muller, cosine branch).
#[inline]
pub fn pixel_normal(seed: u64, index: usize) -> f64 {
    let u1 = unit_open_closed(pixel_random(seed, index, 0));
    let u2 = unit_open_closed(pixel_random(seed, index, 1));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// How the virtual camera disturbs exact depth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum NoiseModel {
    /// Exact depth (only the camera model's own range applies): for tests and references.
    #[default]
    None,
    /// A Kinect v2-like sensor: valid range, range-dependent Gaussian noise, edge dropouts.
    KinectV2(KinectNoise),
}

/// Parameters of the Kinect v2-like noise. The defaults are plausible for a time-of-flight
/// camera of that class, not a calibration of one device:
///
/// - valid range `0.5` to `4.5` m (depth outside it is invalid);
/// - Gaussian depth noise with standard deviation `sigma(d) = sigma_a + sigma_b * d^2`,
///   `sigma_a = 1.5 mm`, `sigma_b = 1.0 mm/m^2` (2.5 mm at 1 m, 17.5 mm at 4 m), applied to the
///   depth value as the camera reports it (radial or planar);
/// - dropouts at depth edges: a pixel whose exact depth differs by more than `edge_jump`
///   (`0.05` m) from one of its four neighbours, or whose neighbour sees nothing, is invalid
///   with probability `edge_dropout` (`0.5`), as time-of-flight cameras lose mixed pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectNoise {
    /// Constant part of the noise's standard deviation, metres.
    pub sigma_a: f64,
    /// Quadratic part of the noise's standard deviation, metres per square metre.
    pub sigma_b: f64,
    /// Nearest valid depth, metres.
    pub min_range: f64,
    /// Farthest valid depth, metres.
    pub max_range: f64,
    /// Depth difference to a neighbour that makes a pixel an edge pixel, metres.
    pub edge_jump: f64,
    /// Probability that an edge pixel is dropped (`0` to `1`).
    pub edge_dropout: f64,
}

impl Default for KinectNoise {
    fn default() -> Self {
        Self {
            sigma_a: 0.0015,
            sigma_b: 0.0010,
            min_range: 0.5,
            max_range: 4.5,
            edge_jump: 0.05,
            edge_dropout: 0.5,
        }
    }
}

impl KinectNoise {
    /// Standard deviation of the depth noise at depth `d`: `sigma_a + sigma_b * d^2`.
    #[inline]
    pub fn sigma(&self, d: f64) -> f64 {
        self.sigma_a + self.sigma_b * d * d
    }

    /// Checks every parameter (finite, non-negative, range ordered, probability in `[0, 1]`).
    pub fn validate(&self) -> Result<()> {
        let non_negative = [
            ("noise sigma_a", self.sigma_a),
            ("noise sigma_b", self.sigma_b),
            ("noise min_range", self.min_range),
            ("noise edge_jump", self.edge_jump),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(CoreError::Parameter {
                    name,
                    value,
                    message: "must be a finite number >= 0".into(),
                });
            }
        }
        if !(self.max_range.is_finite() && self.max_range > self.min_range) {
            return Err(CoreError::Parameter {
                name: "noise max_range",
                value: self.max_range,
                message: format!("must be finite and above min_range = {}", self.min_range),
            });
        }
        if !(0.0..=1.0).contains(&self.edge_dropout) {
            return Err(CoreError::Parameter {
                name: "noise edge_dropout",
                value: self.edge_dropout,
                message: "is a probability: give a number from 0 to 1".into(),
            });
        }
        Ok(())
    }
}

impl NoiseModel {
    /// Checks the parameters of the model.
    pub fn validate(&self) -> Result<()> {
        match self {
            NoiseModel::None => Ok(()),
            NoiseModel::KinectV2(k) => k.validate(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_zero_mean_and_unit_deviation() {
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for i in 0..n {
            let z = pixel_normal(42, i);
            sum += z;
            sum2 += z * z;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "mean {mean}");
        assert!((var.sqrt() - 1.0).abs() < 0.01, "std {}", var.sqrt());
    }

    #[test]
    fn streams_are_pure_functions_and_differ() {
        assert_eq!(pixel_random(7, 100, 0), pixel_random(7, 100, 0));
        assert_ne!(pixel_random(7, 100, 0), pixel_random(7, 100, 1));
        assert_ne!(pixel_random(7, 100, 0), pixel_random(8, 100, 0));
        assert_ne!(derive_seed(1, 0, 1), derive_seed(1, 1, 0));
        let u = unit_open_closed(0);
        assert!(u > 0.0 && unit_open_closed(u64::MAX) <= 1.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let bad = KinectNoise {
            edge_dropout: 1.5,
            ..Default::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("edge_dropout"), "{e}");
        let bad = KinectNoise {
            max_range: 0.1,
            ..Default::default()
        };
        assert!(bad.validate().is_err());
        assert!(KinectNoise::default().validate().is_ok());
    }
}
