//! Obstacles and how they move: straight segments between waypoints, at a speed or on a
//! timetable, once or looped; or as free rigid bodies under gravity (rapier3d).

use reflex_app::Result;
use reflex_app::config::pose::check_shape;
use reflex_app::config::{ShapeSpec, Source};
use serde::{Deserialize, Serialize};

/// A timed point of an object flow.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedPoint {
    /// Seconds after the obstacle's start time.
    pub t: f64,
    /// Position of the obstacle's centre.
    pub xyz: [f64; 3],
}

/// How an obstacle moves: its centre follows straight segments between waypoints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FlowSpec {
    /// Waypoints visited at a constant speed (m/s); looped flows return to the first one.
    Speed {
        waypoints: Vec<[f64; 3]>,
        speed: f64,
    },
    /// Waypoints with times (increasing, the first at 0); looped flows start over after the
    /// last time (repeat the first point at the end for a closed loop).
    Timed { points: Vec<TimedPoint> },
    /// A free rigid body, simulated with rapier3d from its start time on: it appears with its
    /// centre at `xyz`, moving at `velocity` (m/s) and spinning at `angular_velocity_deg`
    /// (degrees per second, about the world's axes), then falls under gravity
    /// ([`GRAVITY`], Z up), lands, tips over, slides and bounces on the static scene, and is
    /// pushed by the robot, whose bodies are kinematic bodies of the same physics world.
    /// Contacts with the robot are scored from the physics step as well as from the
    /// distance. A part falling off a conveyor: `velocity` along the belt; a box knocked
    /// over: a spin about a horizontal axis; something thrown: a launch velocity. Not looped.
    Physics {
        xyz: [f64; 3],
        #[serde(default)]
        velocity: [f64; 3],
        #[serde(default)]
        angular_velocity_deg: [f64; 3],
        /// kg/m^3 (default 500: wood, a filled carton).
        #[serde(default = "default_density")]
        density: f64,
        /// Coulomb friction coefficient (default 0.5).
        #[serde(default = "default_friction")]
        friction: f64,
        /// Restitution, 0 (no bounce) to 1 (default 0.2).
        #[serde(default = "default_restitution")]
        restitution: f64,
    },
}

/// Gravity of the physics world, m/s^2 (the cells are Z up).
pub const GRAVITY: [f64; 3] = [0.0, 0.0, -9.81];

fn default_density() -> f64 {
    500.0
}
fn default_friction() -> f64 {
    0.5
}
fn default_restitution() -> f64 {
    0.2
}

impl FlowSpec {
    /// Where the obstacle's centre is when it appears.
    pub fn first_point(&self) -> Option<[f64; 3]> {
        match self {
            FlowSpec::Speed { waypoints, .. } => waypoints.first().copied(),
            FlowSpec::Timed { points } => points.first().map(|p| p.xyz),
            FlowSpec::Physics { xyz, .. } => Some(*xyz),
        }
    }

    /// Whether the obstacle is a rigid body of the physics world.
    pub fn is_physics(&self) -> bool {
        matches!(self, FlowSpec::Physics { .. })
    }
}

/// An obstacle (an AGV's box, a drone, ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Unique name.
    pub name: String,
    /// Its shape.
    pub shape: ShapeSpec,
    /// Fixed orientation (roll, pitch, yaw), degrees.
    #[serde(default)]
    pub rpy_deg: [f64; 3],
    /// When it appears (at the flow's first point), seconds. Before that it is absent.
    #[serde(default)]
    pub start_time: f64,
    /// How it moves. At the end of an unlooped flow it stays at the last point.
    pub flow: FlowSpec,
    /// Whether the flow repeats.
    #[serde(default)]
    pub looped: bool,
}

impl ObstacleSpec {
    /// Checks values that parse but cannot be used; `at` names the obstacle.
    pub fn validate(&self, at: &str, origin: &str) -> Result<()> {
        let source = Source::text(origin, None);
        let err = |path: String, message: String| source.invalid(path, message);
        let positive = |path: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(
                    path.into(),
                    format!("must be a positive number, got {v}"),
                ))
            }
        };
        let finite = |path: &str, values: &[f64]| -> Result<()> {
            match values.iter().find(|v| !v.is_finite()) {
                Some(v) => Err(err(path.into(), format!("{v} is not a finite number"))),
                None => Ok(()),
            }
        };
        let o = self;
        check_shape(&o.shape, &format!("{at}.shape"), origin)?;
        finite(&format!("{at}.rpy_deg"), &o.rpy_deg)?;
        if !(o.start_time.is_finite() && o.start_time >= 0.0) {
            return Err(err(
                format!("{at}.start_time"),
                format!("must be a time >= 0 s, got {}", o.start_time),
            ));
        }
        match &o.flow {
            FlowSpec::Speed { waypoints, speed } => {
                positive(&format!("{at}.flow.speed"), *speed)?;
                if waypoints.is_empty() {
                    return Err(err(
                        format!("{at}.flow.waypoints"),
                        "needs at least one point".into(),
                    ));
                }
                for w in waypoints {
                    finite(&format!("{at}.flow.waypoints"), w)?;
                }
            }
            FlowSpec::Timed { points } => {
                let Some(first) = points.first() else {
                    return Err(err(
                        format!("{at}.flow.points"),
                        "needs at least one point".into(),
                    ));
                };
                if first.t != 0.0 {
                    return Err(err(
                        format!("{at}.flow.points[0].t"),
                        format!(
                            "the first point's time must be 0 (times count from start_time), got {}",
                            first.t
                        ),
                    ));
                }
                for (k, p) in points.iter().enumerate() {
                    finite(&format!("{at}.flow.points[{k}]"), &p.xyz)?;
                    finite(&format!("{at}.flow.points[{k}].t"), &[p.t])?;
                    if k > 0 && p.t <= points[k - 1].t {
                        return Err(err(
                            format!("{at}.flow.points[{k}].t"),
                            format!("times must increase: {} after {}", p.t, points[k - 1].t),
                        ));
                    }
                }
            }
            FlowSpec::Physics {
                xyz,
                velocity,
                angular_velocity_deg,
                density,
                friction,
                restitution,
            } => {
                finite(&format!("{at}.flow.xyz"), xyz)?;
                finite(&format!("{at}.flow.velocity"), velocity)?;
                finite(
                    &format!("{at}.flow.angular_velocity_deg"),
                    angular_velocity_deg,
                )?;
                positive(&format!("{at}.flow.density"), *density)?;
                if !(friction.is_finite() && *friction >= 0.0) {
                    return Err(err(
                        format!("{at}.flow.friction"),
                        format!("must be a number >= 0, got {friction}"),
                    ));
                }
                if !(restitution.is_finite() && (0.0..=1.0).contains(restitution)) {
                    return Err(err(
                        format!("{at}.flow.restitution"),
                        format!("must be between 0 and 1, got {restitution}"),
                    ));
                }
                if o.looped {
                    return Err(err(
                        format!("{at}.looped"),
                        "a physics obstacle cannot loop: it moves as the physics takes it".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}
