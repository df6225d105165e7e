//! Randomized cells: a scenario perturbed deterministically from a seed, for sweeps of
//! thousands of runs (`reflex sweep`) and for reproducing any one of them (`reflex run
//! --perturb SEED`).
//!
//! From the seed, the [`Randomizer`] draws, within the ranges of a [`RandomizeConfig`]:
//!
//! - the scenario's own obstacles shifted, resized, sped up or slowed down (0.2 to 2 m/s by
//!   default) and started earlier or later;
//! - extra obstacles of four kinds: crossing the cell in a straight line from a random entry
//!   point and direction through the robot's work space; a part leaving the end of a
//!   conveyor beside it; a tall box knocked over towards it; a part thrown through it. The
//!   last three are rigid bodies of the physics world (rapier3d), with contacts from the
//!   physics step;
//! - per camera: a calibration error of its pose (the camera renders from the true pose,
//!   the controller projects with the configured one), its noise scaled, a transport delay
//!   and a frame-drop probability ([`crate::scenario::CameraErrorSpec`]).
//!
//! Nothing depends on the shipped cells: where things go is derived from the scenario and its
//! robot (the task envelope and work space of [`CellGeometry`]), so any URDF in any cell can
//! be swept. Every random obstacle starts outside the task envelope by
//! [`RandomizeConfig::entry_margin`]; a shifted scenario obstacle must keep clear of the robot
//! at every sampled joint vector of the task, or it keeps its place. The result passes
//! [`crate::Scenario::validate`]. The same scenario, ranges and seed give the same perturbed
//! scenario, bit for bit (one seeded stream per part of the draw, so widening one range does
//! not reshuffle the others).
//!
//! | module | owns |
//! | --- | --- |
//! | [`config`] | [`RandomizeConfig`]: the ranges, their defaults and their checks |
//! | [`cell`] | [`CellGeometry`]: task envelope, work space, robot samples, support surfaces |

pub mod cell;
pub mod config;

use nalgebra::{Translation3, Vector3};
use reflex_app::config::{NoiseSpec, Robot, ShapeSpec};
use reflex_core::Pose;
use reflex_core::planning::rng::Rng;
use reflex_core::sensing::virtual_camera::noise::derive_seed;

pub use cell::{Aabb, CellGeometry};
pub use config::{KindWeights, RandomizeConfig, Range, ScenarioObstacles};

use crate::error::Result;
use crate::scenario::{
    CameraErrorSpec, FlowSpec, GRAVITY, LoadedScenario, ObstacleSpec, TimedPoint,
};

/// Streams of the draw (one generator each).
const STREAM_SCENARIO_OBSTACLES: u64 = 1;
const STREAM_EXTRA_OBSTACLES: u64 = 2;
const STREAM_CAMERAS: u64 = 3;

/// Tries to place an obstacle clear of the robot before giving up on it.
const PLACEMENT_TRIES: usize = 8;
/// How close to the robot (at any sampled joint vector) an obstacle may start, metres.
const START_CLEARANCE: f64 = 0.02;

/// The kinds of random obstacles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Straight through the work space at a constant speed.
    Crossing,
    /// Off the end of a conveyor (physics).
    ConveyorDrop,
    /// A standing box knocked over (physics).
    KnockedOver,
    /// Thrown through the work space (physics).
    Thrown,
}

impl Kind {
    /// The name used in obstacle names.
    pub fn as_str(self) -> &'static str {
        match self {
            Kind::Crossing => "crossing",
            Kind::ConveyorDrop => "conveyor_drop",
            Kind::KnockedOver => "knocked_over",
            Kind::Thrown => "thrown",
        }
    }
}

/// A scenario ready to be perturbed (see the module docs).
#[derive(Debug)]
pub struct Randomizer {
    base: LoadedScenario,
    config: RandomizeConfig,
    cell: CellGeometry,
}

impl Randomizer {
    /// Measures the cell of `base` (with its loaded robot) for perturbing it within `config`
    /// (checked here too).
    pub fn new(base: LoadedScenario, robot: &Robot, config: RandomizeConfig) -> Result<Self> {
        config.validate("randomizer ranges")?;
        let cell = CellGeometry::new(&base, robot)?;
        Ok(Self { base, config, cell })
    }

    /// The cell as measured.
    pub fn cell(&self) -> &CellGeometry {
        &self.cell
    }

    /// The ranges.
    pub fn config(&self) -> &RandomizeConfig {
        &self.config
    }

    /// The scenario perturbed with `seed` (also its simulation seed), checked with
    /// [`crate::Scenario::validate`]; paths resolve as the base scenario's.
    pub fn perturb(&self, seed: u64) -> Result<LoadedScenario> {
        let mut s = self.base.scenario.clone();
        s.simulation.seed = seed;
        let duration = s.simulation.duration;
        let mut rng = Rng::new(derive_seed(seed, STREAM_SCENARIO_OBSTACLES, 0));
        s.obstacles = match self.config.scenario_obstacles {
            ScenarioObstacles::Keep => s.obstacles,
            ScenarioObstacles::Drop => Vec::new(),
            ScenarioObstacles::Perturb => s
                .obstacles
                .iter()
                .map(|o| self.perturb_obstacle(o, &mut rng))
                .collect::<Result<_>>()?,
        };
        let mut rng = Rng::new(derive_seed(seed, STREAM_EXTRA_OBSTACLES, 0));
        let (lo, hi) = self.config.extra_obstacles;
        let count = lo + rng.below((hi - lo + 1) as usize) as u32;
        let mut taken: Vec<String> = s
            .scene
            .iter()
            .map(|x| x.name.clone())
            .chain(s.cameras.iter().map(|c| c.name.clone()))
            .chain(s.obstacles.iter().map(|o| o.name.clone()))
            .collect();
        for k in 0..count {
            let kind = self.draw_kind(&mut rng);
            let mut name = format!("random_{k}_{}", kind.as_str());
            while taken.contains(&name) {
                name.push('_');
            }
            if let Some(o) = self.extra_obstacle(kind, name.clone(), duration, &mut rng)? {
                taken.push(name);
                s.obstacles.push(o);
            }
        }
        let mut rng = Rng::new(derive_seed(seed, STREAM_CAMERAS, 0));
        let c = &self.config;
        for camera in &mut s.cameras {
            let scale = rng.uniform(c.noise_scale.min(), c.noise_scale.max());
            if let NoiseSpec::KinectV2 {
                sigma_a, sigma_b, ..
            } = &mut camera.noise
            {
                *sigma_a *= scale;
                *sigma_b *= scale;
            }
            let mut sym = |a: f64| rng.uniform(-a, a);
            let xyz = [sym(c.camera_xyz), sym(c.camera_xyz), sym(c.camera_xyz)];
            let rpy_deg = [
                sym(c.camera_rpy_deg),
                sym(c.camera_rpy_deg),
                sym(c.camera_rpy_deg),
            ];
            let latency = rng.uniform(c.latency.min(), c.latency.max());
            let frame_drop = rng.uniform(c.frame_drop.min(), c.frame_drop.max());
            // A camera whose errors the scenario writes keeps them.
            if s.camera_errors.iter().all(|e| e.camera != camera.name) {
                s.camera_errors.push(CameraErrorSpec {
                    camera: camera.name.clone(),
                    xyz,
                    rpy_deg,
                    latency,
                    frame_drop,
                });
            }
        }
        if c.declare_calibration {
            // The bounds of every camera's error in the cell (drawn or the scenario's own):
            // the norm of the position error, the angle of the orientation error.
            let calibration = &mut s.safety.calibration;
            for e in &s.camera_errors {
                let [r, p, y] = e.rpy_deg.map(f64::to_radians);
                let angle = reflex_core::math::rotation_from_rpy(r, p, y).angle();
                calibration.position = calibration.position.max(Vector3::from(e.xyz).norm());
                calibration.rotation_deg = calibration.rotation_deg.max(angle.to_degrees());
            }
        }
        s.description = format!(
            "{} (perturbed with seed {seed})",
            self.base.scenario.description
        );
        let origin = format!("{} perturbed with seed {seed}", self.base.source.origin);
        s.validate(&origin)?;
        Ok(LoadedScenario {
            scenario: s,
            source: self.base.source.clone(),
        })
    }

    fn draw_kind(&self, rng: &mut Rng) -> Kind {
        let w = &self.config.kinds;
        let weights = [
            (Kind::Crossing, w.crossing),
            (Kind::ConveyorDrop, w.conveyor_drop),
            (Kind::KnockedOver, w.knocked_over),
            (Kind::Thrown, w.thrown),
        ];
        let total: f64 = weights.iter().map(|x| x.1).sum();
        let mut u = rng.next_f64() * total;
        for (kind, weight) in weights {
            if u < weight {
                return kind;
            }
            u -= weight;
        }
        weights
            .iter()
            .rev()
            .find(|x| x.1 > 0.0)
            .map_or(Kind::Crossing, |x| x.0)
    }

    /// A scenario obstacle shifted, resized, retimed; unchanged when no shift keeps it clear
    /// of the robot.
    fn perturb_obstacle(&self, o: &ObstacleSpec, rng: &mut Rng) -> Result<ObstacleSpec> {
        let c = &self.config;
        let present_from_start = o.start_time == 0.0;
        for _ in 0..PLACEMENT_TRIES {
            let mut p = o.clone();
            let scale = rng.uniform(c.size_scale.min(), c.size_scale.max());
            p.shape = scaled(&o.shape, scale);
            let mut offset = Vector3::new(
                rng.uniform(-c.path_offset[0], c.path_offset[0]),
                rng.uniform(-c.path_offset[1], c.path_offset[1]),
                rng.uniform(-c.path_offset[2], c.path_offset[2]),
            );
            if present_from_start {
                // Standing in the cell from the start: it stays on its height.
                offset.z = 0.0;
            } else {
                let jitter = rng.uniform(-c.start_jitter, c.start_jitter);
                p.start_time = (o.start_time + jitter).max(0.0);
            }
            let speed = rng.uniform(c.speed.min(), c.speed.max());
            p.flow = match &o.flow {
                FlowSpec::Speed { waypoints, .. } => FlowSpec::Speed {
                    waypoints: waypoints.iter().map(|w| shifted(*w, &offset)).collect(),
                    speed,
                },
                FlowSpec::Timed { points } => FlowSpec::Timed {
                    points: retimed(points, speed, &offset),
                },
                FlowSpec::Physics {
                    xyz,
                    velocity,
                    angular_velocity_deg,
                    density,
                    friction,
                    restitution,
                } => {
                    let v = Vector3::from(*velocity);
                    let v = if v.norm() > 1e-9 {
                        v * (speed / v.norm())
                    } else {
                        v
                    };
                    FlowSpec::Physics {
                        xyz: shifted(*xyz, &offset),
                        velocity: v.into(),
                        angular_velocity_deg: *angular_velocity_deg,
                        density: *density,
                        friction: *friction,
                        restitution: *restitution,
                    }
                }
            };
            if self.clear_of_robot(&p)? {
                return Ok(p);
            }
        }
        Ok(o.clone())
    }

    /// Whether an obstacle starts clear of the robot at every sampled joint vector.
    fn clear_of_robot(&self, o: &ObstacleSpec) -> Result<bool> {
        let Some(first) = o.flow.first_point() else {
            return Ok(true);
        };
        let rotation = reflex_core::math::rotation_from_rpy(
            o.rpy_deg[0].to_radians(),
            o.rpy_deg[1].to_radians(),
            o.rpy_deg[2].to_radians(),
        );
        let shape = reflex_app::config::build_shape(
            &o.shape,
            Pose::from_parts(Translation3::identity(), rotation),
            true,
            &self.base.source,
            &format!("obstacle '{}'", o.name),
        )?;
        let pose = Translation3::from(Vector3::from(first)) * shape.pose;
        Ok(self.cell.distance_to_robot(&shape.shape, &pose) > START_CLEARANCE)
    }

    /// A random obstacle of `kind`, or `None` when none of the tries keeps clear of the
    /// robot (or, for a box to knock over, nothing to stand it on).
    fn extra_obstacle(
        &self,
        kind: Kind,
        name: String,
        duration: f64,
        rng: &mut Rng,
    ) -> Result<Option<ObstacleSpec>> {
        for _ in 0..PLACEMENT_TRIES {
            let o = match kind {
                Kind::Crossing => Some(self.crossing(&name, duration, rng)),
                Kind::ConveyorDrop => Some(self.conveyor_drop(&name, duration, rng)),
                Kind::KnockedOver => self.knocked_over(&name, duration, rng),
                Kind::Thrown => Some(self.thrown(&name, duration, rng)),
            };
            if let Some(o) = o
                && self.clear_of_robot(&o)?
            {
                return Ok(Some(o));
            }
        }
        Ok(None)
    }

    fn start_time(&self, duration: f64, rng: &mut Rng) -> f64 {
        let r = self.config.start_time;
        // Leave the obstacle a second of the run at least.
        let hi = r.max().min((duration - 1.0).max(0.0));
        let lo = r.min().min(hi);
        rng.uniform(lo, hi)
    }

    /// A random box, sphere or cylinder of largest extent in `size`, and its bounding radius.
    fn shape(size: Range, rng: &mut Rng) -> (ShapeSpec, f64) {
        let s = rng.uniform(size.min(), size.max());
        match rng.below(3) {
            0 => {
                let b = [s, rng.uniform(0.5, 1.0) * s, rng.uniform(0.5, 1.0) * s];
                let r = Vector3::from(b).norm() / 2.0;
                (ShapeSpec::Box { size: b }, r)
            }
            1 => (ShapeSpec::Sphere { radius: s / 2.0 }, s / 2.0),
            _ => {
                let radius = rng.uniform(0.25, 0.5) * s;
                let length = s;
                let r = (radius * radius + length * length / 4.0).sqrt();
                (ShapeSpec::Cylinder { radius, length }, r)
            }
        }
    }

    /// A point of the work space (grown by 0.1 m), drawn uniformly.
    fn target(&self, rng: &mut Rng) -> Vector3<f64> {
        let w = self.cell.work.inflated(0.1);
        Vector3::new(
            rng.uniform(w.min.x, w.max.x),
            rng.uniform(w.min.y, w.max.y),
            rng.uniform(w.min.z, w.max.z),
        )
    }

    /// Where a body of bounding radius `r` coming along `-d` towards `target` is outside
    /// the envelope by the entry margin.
    fn entry(&self, target: &Vector3<f64>, d: &Vector3<f64>, r: f64) -> Vector3<f64> {
        let outer = self.cell.envelope.inflated(r + self.config.entry_margin);
        let back = -d;
        let l = if outer.contains(target) {
            outer.exit_distance(target, &back)
        } else {
            0.0
        };
        target + back * (l + 1e-3)
    }

    fn crossing(&self, name: &str, duration: f64, rng: &mut Rng) -> ObstacleSpec {
        let c = &self.config;
        let (shape, r) = Self::shape(c.size, rng);
        let target = self.target(rng);
        let azimuth = rng.uniform(0.0, std::f64::consts::TAU);
        let elevation = rng.uniform(-c.elevation_deg, c.elevation_deg).to_radians();
        let d = Vector3::new(
            elevation.cos() * azimuth.cos(),
            elevation.cos() * azimuth.sin(),
            elevation.sin(),
        );
        let entry = self.entry(&target, &d, r);
        let exit = target + (target - entry);
        ObstacleSpec {
            name: name.to_string(),
            shape,
            rpy_deg: [0.0, 0.0, azimuth.to_degrees()],
            start_time: self.start_time(duration, rng),
            flow: FlowSpec::Speed {
                waypoints: vec![entry.into(), exit.into()],
                speed: rng.uniform(c.speed.min(), c.speed.max()),
            },
            looped: false,
        }
    }

    /// A horizontal unit vector at a random azimuth and the point beside the work space,
    /// outside the envelope by the margin for radius `r`, from which it points inwards.
    fn beside(&self, r: f64, height: f64, rng: &mut Rng) -> (Vector3<f64>, Vector3<f64>) {
        let azimuth = rng.uniform(0.0, std::f64::consts::TAU);
        let inwards = -Vector3::new(azimuth.cos(), azimuth.sin(), 0.0);
        let outer = self.cell.envelope.inflated(r + self.config.entry_margin);
        let from = Vector3::new(outer.centre().x, outer.centre().y, height);
        let out = -inwards;
        let l = if outer.contains(&from) {
            outer.exit_distance(&from, &out)
        } else {
            0.0
        };
        (from + out * (l + 1e-3), inwards)
    }

    fn conveyor_drop(&self, name: &str, duration: f64, rng: &mut Rng) -> ObstacleSpec {
        let c = &self.config;
        let (shape, r) = Self::shape(c.part_size, rng);
        let work = &self.cell.work;
        let height = rng.uniform(work.min.z.max(work.centre().z), work.max.z + 0.3);
        let (at, inwards) = self.beside(r, height, rng);
        let v = inwards * rng.uniform(c.conveyor_speed.min(), c.conveyor_speed.max());
        ObstacleSpec {
            name: name.to_string(),
            shape,
            rpy_deg: [0.0, 0.0, 0.0],
            start_time: self.start_time(duration, rng),
            flow: physics(at, v, Vector3::zeros()),
            looped: false,
        }
    }

    fn knocked_over(&self, name: &str, duration: f64, rng: &mut Rng) -> Option<ObstacleSpec> {
        let c = &self.config;
        let h = rng.uniform(c.box_height.min(), c.box_height.max());
        let footprint = [rng.uniform(0.25, 0.5) * h, rng.uniform(0.25, 0.5) * h];
        let r = footprint[0].max(footprint[1]) * std::f64::consts::FRAC_1_SQRT_2;
        let top = self.cell.envelope.max.z + 1.0;
        let (at, inwards) = self.beside(r, top, rng);
        let floor = self.cell.surface_below(at.x, at.y, top)?;
        let centre = Vector3::new(at.x, at.y, floor + h / 2.0 + 1e-3);
        // Tipping towards the work space: turning about its lower edge on that side (a spin
        // about the horizontal axis across the way in; the centre moves at spin x (centre -
        // edge)).
        let axis = Vector3::z().cross(&inwards);
        let spin = rng.uniform(c.knock_spin_deg.min(), c.knock_spin_deg.max());
        // The box faces the way in (its X axis along it).
        let yaw = inwards.y.atan2(inwards.x);
        let half_depth = footprint[0] / 2.0;
        let edge = centre + inwards * half_depth - Vector3::z() * (h / 2.0);
        let v = (axis * spin.to_radians()).cross(&(centre - edge));
        Some(ObstacleSpec {
            name: name.to_string(),
            shape: ShapeSpec::Box {
                size: [footprint[0], footprint[1], h],
            },
            rpy_deg: [0.0, 0.0, yaw.to_degrees()],
            start_time: self.start_time(duration, rng),
            flow: physics(centre, v, axis * spin),
            looped: false,
        })
    }

    fn thrown(&self, name: &str, duration: f64, rng: &mut Rng) -> ObstacleSpec {
        let c = &self.config;
        let (shape, r) = Self::shape(c.part_size, rng);
        let target = self.target(rng);
        let work = &self.cell.work;
        let height = rng.uniform(work.centre().z, work.max.z + 0.5);
        let (from, _) = self.beside(r, height, rng);
        let speed = rng.uniform(c.throw_speed.min(), c.throw_speed.max());
        let delta = target - from;
        let flight = delta.norm() / speed;
        let g = Vector3::from(GRAVITY);
        let v = delta / flight - g * (flight / 2.0);
        let spin = Vector3::new(
            rng.uniform(-180.0, 180.0),
            rng.uniform(-180.0, 180.0),
            rng.uniform(-180.0, 180.0),
        );
        ObstacleSpec {
            name: name.to_string(),
            shape,
            rpy_deg: [0.0, 0.0, 0.0],
            start_time: self.start_time(duration, rng),
            flow: physics(from, v, spin),
            looped: false,
        }
    }
}

/// A scenario as scenario-file text (RON) that [`crate::Scenario::parse`] reads back to the
/// same scenario; its paths are the scenario's, so it belongs beside the original file.
pub fn to_ron(scenario: &crate::Scenario) -> std::result::Result<String, ron::Error> {
    let mut text = format!(
        "// {}\n",
        scenario.description.lines().next().unwrap_or_default()
    );
    text.push_str(&ron::ser::to_string_pretty(
        scenario,
        ron::ser::PrettyConfig::default(),
    )?);
    text.push('\n');
    Ok(text)
}

/// A physics flow with the default material.
fn physics(xyz: Vector3<f64>, v: Vector3<f64>, spin_deg: Vector3<f64>) -> FlowSpec {
    FlowSpec::Physics {
        xyz: xyz.into(),
        velocity: v.into(),
        angular_velocity_deg: spin_deg.into(),
        density: 500.0,
        friction: 0.5,
        restitution: 0.2,
    }
}

fn shifted(p: [f64; 3], offset: &Vector3<f64>) -> [f64; 3] {
    (Vector3::from(p) + offset).into()
}

/// A timed flow shifted by `offset`, its moving segments retimed so the fastest moves at
/// `speed` (standing segments keep their durations).
fn retimed(points: &[TimedPoint], speed: f64, offset: &Vector3<f64>) -> Vec<TimedPoint> {
    let fastest = points
        .windows(2)
        .map(|w| (Vector3::from(w[1].xyz) - Vector3::from(w[0].xyz)).norm() / (w[1].t - w[0].t))
        .fold(0.0, f64::max);
    let factor = if fastest > 1e-9 { fastest / speed } else { 1.0 };
    let mut out = Vec::with_capacity(points.len());
    let mut t = 0.0;
    for (k, p) in points.iter().enumerate() {
        if k > 0 {
            let prev = &points[k - 1];
            let moves = (Vector3::from(p.xyz) - Vector3::from(prev.xyz)).norm() > 1e-9;
            t += (p.t - prev.t) * if moves { factor } else { 1.0 };
        }
        out.push(TimedPoint {
            t,
            xyz: shifted(p.xyz, offset),
        });
    }
    out
}

/// A shape scaled by `k`.
fn scaled(shape: &ShapeSpec, k: f64) -> ShapeSpec {
    match shape {
        ShapeSpec::Box { size } => ShapeSpec::Box {
            size: size.map(|v| v * k),
        },
        ShapeSpec::Sphere { radius } => ShapeSpec::Sphere { radius: radius * k },
        ShapeSpec::Cylinder { radius, length } => ShapeSpec::Cylinder {
            radius: radius * k,
            length: length * k,
        },
        ShapeSpec::Mesh { path, scale } => ShapeSpec::Mesh {
            path: path.clone(),
            scale: scale.map(|v| v * k),
        },
    }
}
