//! The checker's parameters.

use crate::error::{CoreError, Result};
use crate::math::Pose;

/// Parameters of collision checking.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckerConfig {
    /// Largest motion of any point of the robot between two checks of an edge, metres
    /// (default 0.01).
    pub edge_resolution: f64,
    /// The same for the final exact validation, metres (default 0.005).
    pub validation_resolution: f64,
    /// Distance kept from static scene shapes, metres (default 0).
    pub scene_margin: f64,
    /// Cell size of the obstacle points grid, metres (default 0.03).
    pub grid_cell: f64,
    /// Pose of the robot's root link in the world (default identity).
    pub base: Pose,
}

impl Default for CheckerConfig {
    fn default() -> Self {
        Self {
            edge_resolution: 0.01,
            validation_resolution: 0.005,
            scene_margin: 0.0,
            grid_cell: 0.03,
            base: Pose::identity(),
        }
    }
}

impl CheckerConfig {
    /// Checks that every value is usable.
    pub fn validate(&self) -> Result<()> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(CoreError::Parameter {
                    name,
                    value,
                    message: "must be a finite length > 0 in metres".into(),
                })
            }
        };
        positive("edge_resolution", self.edge_resolution)?;
        positive("validation_resolution", self.validation_resolution)?;
        positive("grid_cell", self.grid_cell)?;
        if !(self.scene_margin.is_finite() && self.scene_margin >= 0.0) {
            return Err(CoreError::Parameter {
                name: "scene_margin",
                value: self.scene_margin,
                message: "must be a finite distance >= 0 in metres".into(),
            });
        }
        Ok(())
    }
}
