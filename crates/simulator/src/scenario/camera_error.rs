//! What a simulated camera does that the controller is not told: a calibration error of its
//! pose, a transport delay between capture and delivery, and dropped frames. The randomizer
//! ([`crate::randomize`]) draws them; a scenario file may also write them by hand.
//!
//! ```ron
//! camera_errors: [
//!     (camera: "kinect", xyz: (0.004, -0.002, 0.001), rpy_deg: (0.1, -0.2, 0.05),
//!      latency: 0.02, frame_drop: 0.01),
//! ],
//! ```

use reflex_app::Result;
use reflex_app::config::Source;
use serde::{Deserialize, Serialize};

/// The longest transport delay a scenario may give a camera, seconds.
pub const MAX_LATENCY: f64 = 1.0;

/// Errors of one camera (see the module docs).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraErrorSpec {
    /// The camera's name.
    pub camera: String,
    /// Where the camera truly is, relative to its configured pose, in the camera's own frame:
    /// translation, metres. The simulated camera renders from the true pose; the controller
    /// projects the frames with the configured one (a calibration error).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// The rotation part of the calibration error, roll-pitch-yaw in degrees (camera frame).
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// Transport delay: a frame captured at `t` reaches the controller at the first step at or
    /// after `t + latency`, stamped `t`, seconds (at most [`MAX_LATENCY`]).
    #[serde(default)]
    pub latency: f64,
    /// Probability that a captured frame is lost on the way (seeded per camera and step), in
    /// [0, 1).
    #[serde(default)]
    pub frame_drop: f64,
}

impl CameraErrorSpec {
    /// Checks the values; `at` names the entry.
    pub fn validate(&self, at: &str, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        for (name, v) in [("xyz", &self.xyz), ("rpy_deg", &self.rpy_deg)] {
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(source.invalid(
                    format!("{at}.{name}"),
                    format!("{x} is not a finite number"),
                ));
            }
        }
        if !(self.latency.is_finite() && (0.0..=MAX_LATENCY).contains(&self.latency)) {
            return Err(source.invalid(
                format!("{at}.latency"),
                format!(
                    "must be between 0 and {MAX_LATENCY} s, got {}",
                    self.latency
                ),
            ));
        }
        if !(self.frame_drop.is_finite() && (0.0..1.0).contains(&self.frame_drop)) {
            return Err(source.invalid(
                format!("{at}.frame_drop"),
                format!("must be a probability in [0, 1), got {}", self.frame_drop),
            ));
        }
        Ok(())
    }

    /// Whether the camera is perfect (nothing to simulate).
    pub fn is_none(&self) -> bool {
        self.xyz == [0.0; 3]
            && self.rpy_deg == [0.0; 3]
            && self.latency == 0.0
            && self.frame_drop == 0.0
    }
}
