//! What the randomizer knows of a cell, from the scenario and its robot alone (any URDF, any
//! cell): the robot's task envelope (the box holding every robot body over the lead-in and
//! one cycle of the task), its work space (the box the tool sweeps), the robot's bodies at
//! sampled joints (to keep obstacles from starting inside it) and the static scene (to stand
//! a box on).

use nalgebra::Vector3;
use parry3d::math::Pose as ParryPose;
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use reflex_app::config::{Robot, build_shape, pose_from_spec};
use reflex_core::math::parry_seam::{from_parry_vec, to_parry_pose, to_parry_vec};

use crate::error::Result;
use crate::scenario::LoadedScenario;

/// An axis-aligned box, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vector3<f64>,
    pub max: Vector3<f64>,
}

impl Aabb {
    fn empty() -> Self {
        Self {
            min: Vector3::repeat(f64::INFINITY),
            max: Vector3::repeat(f64::NEG_INFINITY),
        }
    }

    fn grow(&mut self, min: Vector3<f64>, max: Vector3<f64>) {
        self.min = self.min.inf(&min);
        self.max = self.max.sup(&max);
    }

    /// Whether it holds anything.
    pub fn is_empty(&self) -> bool {
        (0..3).any(|k| self.min[k] > self.max[k])
    }

    /// The centre.
    pub fn centre(&self) -> Vector3<f64> {
        (self.min + self.max) / 2.0
    }

    /// Half the extent per axis.
    pub fn half(&self) -> Vector3<f64> {
        (self.max - self.min) / 2.0
    }

    /// The box grown by `r` on every side.
    pub fn inflated(&self, r: f64) -> Self {
        Self {
            min: self.min - Vector3::repeat(r),
            max: self.max + Vector3::repeat(r),
        }
    }

    /// Whether `p` lies inside.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|k| self.min[k] <= p[k] && p[k] <= self.max[k])
    }

    /// From a point inside, the distance along unit `d` to the box's boundary.
    pub fn exit_distance(&self, from: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
        let mut t = f64::INFINITY;
        for k in 0..3 {
            if d[k] > 1e-12 {
                t = t.min((self.max[k] - from[k]) / d[k]);
            } else if d[k] < -1e-12 {
                t = t.min((self.min[k] - from[k]) / d[k]);
            }
        }
        t.max(0.0)
    }
}

/// The cell as the randomizer sees it (see the module docs).
pub struct CellGeometry {
    /// Every robot body over the lead-in and one task cycle.
    pub envelope: Aabb,
    /// The tool (or the last link with shapes) over the same time.
    pub work: Aabb,
    /// Robot bodies (shape, world pose) at each sampled joint vector.
    robot_samples: Vec<Vec<(SharedShape, ParryPose)>>,
    /// Static scene (shape, world pose).
    statics: Vec<(SharedShape, ParryPose)>,
}

impl std::fmt::Debug for CellGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CellGeometry")
            .field("envelope", &self.envelope)
            .field("work", &self.work)
            .field("samples", &self.robot_samples.len())
            .finish_non_exhaustive()
    }
}

/// Task time between two samples of the envelope, seconds.
const SAMPLE_PERIOD: f64 = 0.05;
/// Samples of the envelope, at most.
const MAX_SAMPLES: usize = 400;

impl CellGeometry {
    /// Measures a scenario's cell with its loaded robot.
    pub fn new(loaded: &LoadedScenario, robot: &Robot) -> Result<Self> {
        let scenario = &loaded.scenario;
        let source = &loaded.source;
        let model = &robot.model;
        let trajectory = scenario.task.trajectory(model, &robot.start, source)?;
        let mut bodies: Vec<(usize, reflex_core::Pose, SharedShape)> = Vec::new();
        for (li, link) in model.links().iter().enumerate() {
            for s in &link.shapes {
                bodies.push((li, s.pose, s.shape.clone()));
            }
        }
        let tool_body = match &robot.tool {
            Some(tool) => {
                bodies.push((tool.link_index, tool.shape.pose, tool.shape.shape.clone()));
                Some(bodies.len() - 1)
            }
            None => bodies.len().checked_sub(1),
        };
        let duration = trajectory.duration();
        let n = ((duration / SAMPLE_PERIOD).ceil() as usize).clamp(1, MAX_SAMPLES);
        let mut q = robot.start.clone();
        let mut poses = model.pose_buffer();
        let mut envelope = Aabb::empty();
        let mut work = Aabb::empty();
        let mut robot_samples = Vec::with_capacity(n + 1);
        for k in 0..=n {
            if k == 0 {
                q.copy_from_slice(&robot.start);
            } else {
                trajectory.sample(duration * k as f64 / n as f64, &mut q);
            }
            model.forward_kinematics_from(&robot.base, &q, &mut poses)?;
            let mut sample = Vec::with_capacity(bodies.len());
            for (i, (li, local, shape)) in bodies.iter().enumerate() {
                let pose = to_parry_pose(&(poses[*li] * local));
                let aabb = shape.compute_aabb(&pose);
                let (lo, hi) = (from_parry_vec(aabb.mins), from_parry_vec(aabb.maxs));
                envelope.grow(lo, hi);
                if Some(i) == tool_body {
                    work.grow(lo, hi);
                }
                sample.push((shape.clone(), pose));
            }
            robot_samples.push(sample);
        }
        if envelope.is_empty() {
            // A robot without shapes: its base is the cell's centre.
            let b = robot.base.translation.vector;
            envelope = Aabb { min: b, max: b };
        }
        if work.is_empty() {
            work = envelope;
        }
        let mut statics = Vec::new();
        for (i, s) in scenario.scene.iter().enumerate() {
            let at = format!("scene[{i}] '{}'", s.name);
            let pose =
                pose_from_spec(&s.pose).map_err(|m| source.invalid(format!("{at}.pose"), m))?;
            let shape = build_shape(&s.shape, pose, false, source, &at)?;
            statics.push((shape.shape.clone(), to_parry_pose(&shape.pose)));
        }
        Ok(Self {
            envelope,
            work,
            robot_samples,
            statics,
        })
    }

    /// The smallest distance between `shape` at `pose` and the robot at any sampled joint
    /// vector (start, lead-in, one cycle), metres (infinite for a robot without shapes).
    pub fn distance_to_robot(&self, shape: &SharedShape, pose: &reflex_core::Pose) -> f64 {
        let pose = to_parry_pose(pose);
        let mut best = f64::INFINITY;
        for sample in &self.robot_samples {
            for (s, p) in sample {
                if let Ok(d) = parry3d::query::distance(p, &**s, &pose, &**shape) {
                    best = best.min(d.distance as f64);
                    if best <= 0.0 {
                        return 0.0;
                    }
                }
            }
        }
        best
    }

    /// The height of the static surface under `(x, y)` below `z_from`: the first static body
    /// a ray straight down meets; `None` when nothing is under.
    pub fn surface_below(&self, x: f64, y: f64, z_from: f64) -> Option<f64> {
        let ray = Ray::new(
            to_parry_vec(&Vector3::new(x, y, z_from)),
            to_parry_vec(&Vector3::new(0.0, 0.0, -1.0)),
        );
        let mut best: Option<f64> = None;
        for (shape, pose) in &self.statics {
            if let Some(toi) = shape.cast_ray(pose, &ray, 100.0, true) {
                let z = z_from - toi as f64;
                best = Some(best.map_or(z, |b: f64| b.max(z)));
            }
        }
        best
    }
}
