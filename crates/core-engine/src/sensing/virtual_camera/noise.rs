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

/// A standard normal number for pixel `index`: Marsaglia and Tsang's ziggurat (256 layers) on
/// a SplitMix64 sequence seeded by the pixel's first stream. About 99 % of the numbers cost one
/// random word, one multiply and one compare; Box-Muller's logarithm and cosine per pixel made
/// noise the largest part of a 1280 x 720 frame.
#[inline]
pub fn pixel_normal(seed: u64, index: usize) -> f64 {
    let mut draws = Draws(pixel_random(seed, index, 0));
    let z = &*ZIGGURAT;
    loop {
        let bits = draws.next();
        let layer = (bits & 0xff) as usize;
        // The top 53 bits, independent of the layer's low 8: uniform in [-1, 1).
        let u = (bits >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0;
        let x = u * z.x[layer];
        if x.abs() < z.x[layer + 1] {
            return x;
        }
        if layer == 0 {
            return normal_tail(&mut draws, u < 0.0);
        }
        // The wedge between the layer's rectangle and the curve.
        let y = z.f[layer + 1] + (z.f[layer] - z.f[layer + 1]) * unit_open_closed(draws.next());
        if y < (-0.5 * x * x).exp() {
            return x;
        }
    }
}

/// A sample of the normal beyond the base layer's edge `R` (Marsaglia 1964), signed.
#[cold]
fn normal_tail(draws: &mut Draws, negative: bool) -> f64 {
    loop {
        let x = unit_open_closed(draws.next()).ln() / ZIGGURAT_R;
        let y = unit_open_closed(draws.next()).ln();
        if -2.0 * y >= x * x {
            return if negative {
                x - ZIGGURAT_R
            } else {
                ZIGGURAT_R - x
            };
        }
    }
}

/// A SplitMix64 sequence: a pure function of its seed, so a pixel's draws are too.
struct Draws(u64);

impl Draws {
    #[inline]
    fn next(&mut self) -> u64 {
        let value = splitmix64(self.0);
        self.0 = self.0.wrapping_add(GOLDEN);
        value
    }
}

/// The ziggurat's base edge and layer area for 256 layers under `exp(-x^2 / 2)`.
const ZIGGURAT_R: f64 = 3.654_152_885_361_009;
const ZIGGURAT_V: f64 = 0.004_928_673_233_99;

/// Layer edges `x[i]` (`x[0] = V / f(R)` is the base layer's virtual width, `x[1] = R`,
/// `x[256] = 0`) and the curve's height `f[i]` there.
struct Ziggurat {
    x: [f64; 257],
    f: [f64; 257],
}

static ZIGGURAT: std::sync::LazyLock<Ziggurat> = std::sync::LazyLock::new(Ziggurat::new);

impl Ziggurat {
    fn new() -> Self {
        let pdf = |x: f64| (-0.5 * x * x).exp();
        let mut x = [0.0; 257];
        x[0] = ZIGGURAT_V / pdf(ZIGGURAT_R);
        x[1] = ZIGGURAT_R;
        for i in 1..255 {
            // Each layer has area V: x[i+1] is where the curve is V / x[i] higher.
            x[i + 1] = (-2.0 * (ZIGGURAT_V / x[i] + pdf(x[i])).ln()).sqrt();
        }
        let mut f = [0.0; 257];
        for i in 0..257 {
            f[i] = pdf(x[i]);
        }
        Self { x, f }
    }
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

    /// The normal CDF by Simpson's rule on the density: an oracle independent of the sampler.
    fn normal_cdf(z: f64) -> f64 {
        let (a, n) = (-9.0, 20_000);
        let h = (z - a) / n as f64;
        let pdf = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let mut sum = pdf(a) + pdf(z);
        for k in 1..n {
            sum += pdf(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
        }
        sum * h / 3.0
    }

    #[test]
    fn normals_follow_the_normal_distribution_into_the_tails() {
        let n = 1_000_000;
        let edges = [
            -4.0, -3.654, -3.0, -2.0, -1.0, -0.5, 0.0, 0.5, 1.0, 2.0, 3.0, 3.654, 4.0,
        ];
        let mut below = [0usize; 13];
        for i in 0..n {
            let z = pixel_normal(7, i);
            assert!(z.is_finite());
            for (k, e) in edges.iter().enumerate() {
                below[k] += (z < *e) as usize;
            }
        }
        for (k, e) in edges.iter().enumerate() {
            let p = normal_cdf(*e);
            let observed = below[k] as f64 / n as f64;
            // Five binomial standard deviations, plus a floor for the far tails.
            let tolerance = 5.0 * (p * (1.0 - p) / n as f64).sqrt() + 2e-6;
            assert!(
                (observed - p).abs() < tolerance,
                "P(z < {e}): observed {observed}, expected {p}"
            );
        }
    }

    #[test]
    fn ziggurat_layers_have_equal_areas() {
        let z = &*ZIGGURAT;
        assert_eq!(z.x[1], ZIGGURAT_R);
        assert_eq!(z.x[256], 0.0);
        for i in 1..256 {
            assert!(z.x[i + 1] < z.x[i], "edges decrease at {i}");
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area - ZIGGURAT_V).abs() < 1e-9, "layer {i}: area {area}");
        }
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
