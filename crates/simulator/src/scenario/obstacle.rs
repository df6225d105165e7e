//! Obstacles and how they move: straight segments between waypoints, at a speed or on a
//! timetable, once or looped.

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
        }
        Ok(())
    }
}
