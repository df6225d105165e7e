//! The cell as the cameras and the ground truth see it: static bodies, the robot's bodies
//! placed at whatever joints it is given, obstacles moving along their flows, virtual
//! cameras with their noise and injected faults, and the true distances and contacts.
//!
//! A [`World`] does not move the robot: its owner does (the [`crate::Simulation`] from the
//! controller's setpoints, or a host through the C ABI's `reflex_sim_*`). One step is, in
//! this order: [`World::begin_step`] (time, obstacles), [`World::set_joints`] (the robot),
//! [`World::capture`] (cameras due, faults applied), the owner's control, then
//! [`World::end_step`] (ground truth). Every random number is seeded from the scenario's seed,
//! the camera and the step, so the same calls give the same frames and events, bit for bit.
//!
//! | module | owns |
//! | --- | --- |
//! | [`build`] | the world from a scenario: labels, scene, robot bodies, obstacles, cameras |
//! | [`cameras`] | capturing, baselines, fault delivery |
//! | [`ground_truth`] | parry3d distances between the robot and each obstacle, contacts |
//! | [`physics`] | obstacles with physics: a rapier3d world of the scene, the robot and them |

pub mod build;
pub mod cameras;
pub mod ground_truth;
pub mod physics;
pub mod renderer;

use parry3d::shape::SharedShape;
use reflex_app::config::PairSource;
use reflex_core::Pose;
use reflex_core::collision::DisabledPairs;
use reflex_core::robot::RobotModel;
use reflex_core::sensing::virtual_camera::DynamicId;
use reflex_core::sensing::{CameraModel, DepthFrame, DepthProjector, DepthRenderer, RenderScene};

use crate::error::{Result, SimError};
use crate::events::{CameraSummary, Event, LabelInfo, ObstacleSummary};
use crate::flow::Flow;
use crate::scenario::{FaultKind, Scenario};

pub use build::WorldOptions;
pub use cameras::{Delivery, DeliveryKind};
pub use renderer::{CameraRenderer, RendererFactory};

/// A robot body (a link's collision shape, or the tool) as the cameras see it.
pub(crate) struct RobotBody {
    pub link: usize,
    pub local: Pose,
    pub shape: SharedShape,
    pub label_name: String,
    pub scene_id: DynamicId,
}

/// How an obstacle moves.
pub(crate) enum Motion {
    /// Along its flow.
    Flow(Flow),
    /// As a rigid body of the physics world (its index there).
    Physics(usize),
}

/// An obstacle of the scenario.
pub(crate) struct Obstacle {
    pub name: String,
    pub shape: SharedShape,
    /// Shape offset (cylinders turn from parry's Y to Z) after the fixed orientation.
    pub local: Pose,
    pub start: f64,
    pub motion: Motion,
    pub scene_id: DynamicId,
    pub present: bool,
    pub pose: Pose,
    /// Its centre's velocity over the last step, m/s.
    pub velocity: nalgebra::Vector3<f64>,
    pub in_contact: bool,
    pub distance: Option<f64>,
    /// The robot body nearest to it (index into `World::robot_bodies`), with `distance`.
    pub nearest_body: Option<usize>,
    /// When a camera first captured a pixel of it, seconds.
    pub first_seen: Option<f64>,
    pub summary: ObstacleSummary,
}

/// A virtual camera of the scenario.
pub(crate) struct SimCamera {
    pub model: CameraModel,
    pub pose: Pose,
    pub renderer: Box<dyn DepthRenderer + Send>,
    pub projector: DepthProjector,
    pub rate: f64,
    pub next_index: u64,
    pub frame: DepthFrame,
    pub frame_time: Option<f64>,
    /// The last frame delivered with its stamp (what a frozen camera repeats).
    pub last_delivered: Option<(f64, Vec<f32>)>,
    /// Delay and losses between capture and delivery (a camera with errors only).
    pub transport: Option<cameras::Transport>,
    pub summary: CameraSummary,
}

/// An injected fault of the scenario.
#[derive(Debug, Clone)]
pub(crate) struct InjectedFault {
    pub kind: FaultKind,
    pub camera: usize,
    pub from: f64,
    pub to: f64,
    pub active: bool,
}

/// The simulated cell (see the module docs).
pub struct World {
    pub(crate) scenario: Scenario,
    pub(crate) origin: String,
    pub(crate) model: RobotModel,
    /// The robot's disabled self-collision pairs, for planners built on this world.
    pub(crate) disabled_pairs: DisabledPairs,
    pub(crate) pair_source: PairSource,
    pub(crate) base: Pose,
    pub(crate) start: Vec<f64>,
    pub(crate) q: Vec<f64>,
    pub(crate) link_poses: Vec<Pose>,
    pub(crate) robot_bodies: Vec<RobotBody>,
    pub(crate) robot_parry: Vec<parry3d::math::Pose>,
    pub(crate) obstacles: Vec<Obstacle>,
    pub(crate) first_obstacle_label: u16,
    pub(crate) scene: RenderScene,
    pub(crate) cameras: Vec<SimCamera>,
    pub(crate) labels: Vec<LabelInfo>,
    pub(crate) step: u64,
    pub(crate) total_steps: u64,
    pub(crate) dt: f64,
    pub(crate) seed: u64,
    pub(crate) capture: bool,
    pub(crate) contacts: u64,
    pub(crate) pending: Vec<Event>,
    pub(crate) faults: Vec<InjectedFault>,
    pub(crate) deliveries: Vec<Delivery>,
    /// The physics world, when an obstacle has physics.
    pub(crate) physics: Option<physics::Physics>,
    /// What draws the cameras' frames ([`CameraRenderer::describe`]).
    pub(crate) renderer: String,
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("World")
            .field("scenario", &self.scenario.name)
            .field("step", &self.step)
            .field("total_steps", &self.total_steps)
            .finish_non_exhaustive()
    }
}

impl World {
    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Where the scenario came from.
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Simulated time, seconds (`steps * time_step`, never accumulated).
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// The time step, seconds.
    pub fn time_step(&self) -> f64 {
        self.dt
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Steps of the whole run.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Whether the duration is reached.
    pub fn is_finished(&self) -> bool {
        self.step >= self.total_steps
    }

    /// Ground-truth contacts so far (beginnings of contact).
    pub fn contacts(&self) -> u64 {
        self.contacts
    }

    /// The seed of every random number.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The robot model.
    pub fn robot(&self) -> &RobotModel {
        &self.model
    }

    /// The robot's disabled self-collision pairs (its SRDF's, else computed at load).
    pub fn disabled_pairs(&self) -> &DisabledPairs {
        &self.disabled_pairs
    }

    /// Where [`World::disabled_pairs`] came from.
    pub fn pair_source(&self) -> &PairSource {
        &self.pair_source
    }

    /// Pose of the robot's root link in the world.
    pub fn robot_base(&self) -> &Pose {
        &self.base
    }

    /// The robot's joints at time 0.
    pub fn start_joints(&self) -> &[f64] {
        &self.start
    }

    /// The robot's joints as last set.
    pub fn joint_positions(&self) -> &[f64] {
        &self.q
    }

    /// World pose of every link at the joints last set.
    pub fn link_poses(&self) -> &[Pose] {
        &self.link_poses
    }

    /// The label of every body (static, robot, obstacle).
    pub fn labels(&self) -> &[LabelInfo] {
        &self.labels
    }

    /// The scene the cameras render.
    pub fn render_scene(&self) -> &RenderScene {
        &self.scene
    }

    /// Camera names in scenario order.
    pub fn camera_names(&self) -> Vec<&str> {
        self.cameras
            .iter()
            .map(|c| c.summary.name.as_str())
            .collect()
    }

    /// Index of the camera called `name`.
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.summary.name == name)
    }

    /// Number of cameras.
    pub fn camera_count(&self) -> usize {
        self.cameras.len()
    }

    /// A camera's model (after any size override).
    pub fn camera_model(&self, index: usize) -> Option<&CameraModel> {
        self.cameras.get(index).map(|c| &c.model)
    }

    /// A camera's pose (camera to world).
    pub fn camera_pose(&self, index: usize) -> Option<&Pose> {
        self.cameras.get(index).map(|c| &c.pose)
    }

    /// A camera's last rendered frame and its time.
    pub fn camera_frame(&self, index: usize) -> Option<(&DepthFrame, f64)> {
        let c = self.cameras.get(index)?;
        Some((&c.frame, c.frame_time?))
    }

    /// A camera's projector (depth to world points).
    pub fn camera_projector(&self, index: usize) -> Option<&DepthProjector> {
        self.cameras.get(index).map(|c| &c.projector)
    }

    /// Per obstacle: its name and true distance now (`None` while absent).
    pub fn obstacle_distances(&self) -> Vec<(&str, Option<f64>)> {
        self.obstacles
            .iter()
            .map(|o| (o.name.as_str(), if o.present { o.distance } else { None }))
            .collect()
    }

    /// Per obstacle: its name and world pose now (its shape's pose; `None` while absent).
    pub fn obstacle_poses(&self) -> Vec<(&str, Option<Pose>)> {
        self.obstacles
            .iter()
            .map(|o| (o.name.as_str(), o.present.then_some(o.pose)))
            .collect()
    }

    /// The smallest true distance between the robot and an obstacle present, metres.
    pub fn true_min_distance(&self) -> Option<f64> {
        self.obstacles
            .iter()
            .filter(|o| o.present)
            .filter_map(|o| o.distance)
            .reduce(f64::min)
    }

    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.pending)
    }

    /// Takes the oldest pending event, if any.
    pub fn pop_event(&mut self) -> Option<Event> {
        if self.pending.is_empty() {
            None
        } else {
            Some(self.pending.remove(0))
        }
    }

    /// Appends an event of the world's owner (the controller's) to the log, in order.
    pub fn push_event(&mut self, event: Event) {
        self.pending.push(event);
    }

    /// Starts the next step: time advances by one step and every obstacle moves along its
    /// flow (appearing at its start time). Returns the new time. Refused once finished.
    pub fn begin_step(&mut self) -> Result<f64> {
        if self.is_finished() {
            return Err(SimError::Request(format!(
                "the scenario has ended ({} steps, {} s): no step after the last",
                self.total_steps,
                self.time()
            )));
        }
        self.step += 1;
        let t = self.time();
        let dt = self.dt;
        // The bodies present before this step move through one physics step; bodies that
        // appear now are inserted after it, at their start.
        if let Some(physics) = &mut self.physics {
            physics.step();
        }
        for o in &mut self.obstacles {
            if t + 1e-9 < o.start {
                continue;
            }
            if !o.present {
                o.present = true;
                o.summary.appeared_at = Some(t);
                self.scene.set_visible(o.scene_id, true);
                self.pending.push(Event::ObstacleAppeared {
                    t,
                    obstacle: o.name.clone(),
                });
            }
            match &o.motion {
                Motion::Flow(flow) => {
                    let centre = flow.position(t - o.start);
                    o.velocity = (centre - flow.position(t - dt - o.start)) / dt;
                    o.pose = nalgebra::Translation3::from(centre) * o.local;
                }
                Motion::Physics(k) => {
                    let physics = self.physics.as_mut().expect("a physics world");
                    physics.spawn(*k);
                    let body = physics.body_pose(*k).expect("spawned");
                    o.velocity = physics.velocity(*k);
                    o.pose = body * physics.local(*k);
                }
            }
            self.scene.set_pose(o.scene_id, o.pose);
        }
        self.deliveries.clear();
        Ok(t)
    }

    /// Places the robot at joints `q` (checked: length, finite, limits).
    pub fn set_joints(&mut self, q: &[f64]) -> Result<()> {
        if q.len() != self.model.dof() {
            return Err(SimError::Request(format!(
                "{} joint values given, the robot '{}' has {}",
                q.len(),
                self.model.name(),
                self.model.dof()
            )));
        }
        self.model.check_positions(q)?;
        self.q.clear();
        self.q.extend_from_slice(q);
        self.model
            .forward_kinematics_from(&self.base, &self.q, &mut self.link_poses)?;
        self.robot_parry.clear();
        for b in &self.robot_bodies {
            let pose = self.link_poses[b.link] * b.local;
            self.scene.set_pose(b.scene_id, pose);
            self.robot_parry
                .push(reflex_core::math::parry_seam::to_parry_pose(&pose));
        }
        if let Some(physics) = &mut self.physics {
            physics.set_robot(&self.robot_parry);
        }
        Ok(())
    }
}
