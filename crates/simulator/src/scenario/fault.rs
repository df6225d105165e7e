//! Injected input faults: a camera that delivers nothing, its last frame again, or garbage,
//! for a time window (to test the watchdog end to end).

use serde::{Deserialize, Serialize};

/// What goes wrong with a camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultKind {
    /// The camera delivers no frame.
    CameraDropout,
    /// The camera delivers its last frame again, with its old timestamp.
    FrozenFrames,
    /// The camera delivers garbage: most pixels invalid, the rest random depths (seeded).
    DepthGarbage,
}

impl FaultKind {
    /// The snake_case name (as in the event log).
    pub fn as_str(self) -> &'static str {
        match self {
            FaultKind::CameraDropout => "camera_dropout",
            FaultKind::FrozenFrames => "frozen_frames",
            FaultKind::DepthGarbage => "depth_garbage",
        }
    }
}

impl std::fmt::Display for FaultKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An injected input fault of a camera, active from `from` to `to` seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FaultSpec {
    /// The camera delivers no frame.
    CameraDropout { camera: String, from: f64, to: f64 },
    /// The camera delivers its last frame again, with its old timestamp.
    FrozenFrames { camera: String, from: f64, to: f64 },
    /// The camera delivers garbage: most pixels invalid (NaN, 0, negative, infinite), the
    /// rest random depths (seeded).
    DepthGarbage { camera: String, from: f64, to: f64 },
}

impl FaultSpec {
    /// `(kind, camera, from, to)`.
    pub fn parts(&self) -> (FaultKind, &str, f64, f64) {
        match self {
            FaultSpec::CameraDropout { camera, from, to } => {
                (FaultKind::CameraDropout, camera, *from, *to)
            }
            FaultSpec::FrozenFrames { camera, from, to } => {
                (FaultKind::FrozenFrames, camera, *from, *to)
            }
            FaultSpec::DepthGarbage { camera, from, to } => {
                (FaultKind::DepthGarbage, camera, *from, *to)
            }
        }
    }
}

/// Overwrites a depth image with seeded garbage: 80 % invalid (NaN, 0, -1, infinite), 20 %
/// random depths between 0.3 and 6 m.
pub fn garbage(depth: &mut [f32], seed: u64) {
    let mut x = seed | 1;
    for d in depth.iter_mut() {
        // xorshift64*
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        let r = x.wrapping_mul(0x2545_f491_4f6c_dd1d);
        let u = (r >> 11) as f64 / (1u64 << 53) as f64;
        *d = match (u * 10.0) as u32 {
            0 | 1 => f32::NAN,
            2 | 3 => 0.0,
            4 | 5 => -1.0,
            6 | 7 => f32::INFINITY,
            _ => (0.3 + 5.7 * ((u * 10.0).fract())) as f32,
        };
    }
}
