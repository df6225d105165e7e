//! The cell simulator: a fixed-step clock over a [`Scenario`].
//!
//! Each [`Simulation::step`] does, in this order: advance time by one step (`t = k * dt`,
//! never accumulated), move every obstacle along its flow, move the robot along its task
//! trajectory, capture every camera whose next frame is due (each at its own rate), then
//! measure the ground truth. The order and every random number (camera noise, seeded per
//! camera and frame from the scenario's seed) are fixed, so a scenario and seed always give the
//! same event log and summary, bit for bit.
//!
//! **Ground truth** uses parry3d distance queries (`parry3d::query::distance`) between every
//! robot shape (links and tool, at the current joints) and each obstacle present: the true
//! minimum distance per obstacle and contacts (distance 0: touching or penetrating). It is
//! recorded, never fed to a controller: it scores one.

use std::path::Path;

use nalgebra::Translation3;
use parry3d::shape::SharedShape;
use reflex_core::Pose;
use reflex_core::collision::SceneShape;
use reflex_core::math::parry_seam::to_parry_pose;
use reflex_core::robot::{CollisionShape, LoadOptions, MeshMode, PackageRoots, RobotModel};
use reflex_core::sensing::virtual_camera::DynamicId;
use reflex_core::sensing::virtual_camera::noise::derive_seed;
use reflex_core::sensing::{
    CameraModel, DepthFrame, DepthKind, DepthProjector, DepthRenderer, FovAxis, FrameConvention,
    Intrinsics, KinectNoise, NoiseModel, RayCastCamera, RenderScene,
};

use crate::control::{
    Controller, ControllerConfig, Motion, PlanningReplanner, Reason, ReplanConfig, State,
};
use crate::error::{AppError, Result};
use crate::events::{
    CameraSummary, ControlSummary, Event, LabelInfo, LabelKind, ObstacleSummary, StopRecord,
    Summary,
};
use crate::flow::Flow;
use crate::scenario::{
    CameraModelSpec, CameraSpec, DepthSpec, FlowSpec, FovAxisSpec, FrameSpec, LoadedScenario,
    NoiseSpec, Scenario, ShapeSpec, pose_from_spec, resolve_path,
};
use crate::trajectory::{Executor, Trajectory};

/// Overrides of a scenario's settings for one run.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOptions {
    /// Seed instead of the scenario's.
    pub seed: Option<u64>,
    /// Duration instead of the scenario's, seconds.
    pub duration: Option<f64>,
    /// Whether cameras capture at their rates (off: only [`Simulation::capture_now`]).
    pub capture: bool,
    /// Image size instead of each camera's (intrinsics scale with it), for quick runs.
    pub camera_size: Option<(u32, u32)>,
    /// Upper bound on every camera's rate, Hz, for quick runs.
    pub max_camera_rate_hz: Option<f64>,
    /// Run the reactive controller: each captured frame goes through the perception pipeline
    /// into a [`Controller`], and the robot follows its speed commands (off: the robot runs
    /// its task blindly, as before). Needs `capture`.
    pub react: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            seed: None,
            duration: None,
            capture: true,
            camera_size: None,
            max_camera_rate_hz: None,
            react: false,
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Time after the step, seconds.
    pub t: f64,
    /// Indices of the cameras that captured a frame in this step.
    pub captured: Vec<usize>,
}

struct RobotBody {
    link: usize,
    local: Pose,
    shape: SharedShape,
    label_name: String,
    scene_id: DynamicId,
}

struct Obstacle {
    name: String,
    shape: SharedShape,
    /// Shape offset (cylinders turn from parry's Y to Z) after the fixed orientation.
    local: Pose,
    start: f64,
    flow: Flow,
    scene_id: DynamicId,
    present: bool,
    pose: Pose,
    in_contact: bool,
    distance: Option<f64>,
    summary: ObstacleSummary,
}

struct SimCamera {
    model: CameraModel,
    pose: Pose,
    renderer: Box<dyn DepthRenderer + Send>,
    projector: DepthProjector,
    rate: f64,
    next_index: u64,
    frame: DepthFrame,
    frame_time: Option<f64>,
    summary: CameraSummary,
}

/// A running scenario: step it, read its frames and ground truth, drain its events.
pub struct Simulation {
    scenario: Scenario,
    origin: String,
    model: RobotModel,
    base: Pose,
    q: Vec<f64>,
    link_poses: Vec<Pose>,
    robot_bodies: Vec<RobotBody>,
    robot_parry: Vec<parry3d::math::Pose>,
    trajectory: Trajectory,
    arrivals: u64,
    obstacles: Vec<Obstacle>,
    first_obstacle_label: u16,
    scene: RenderScene,
    cameras: Vec<SimCamera>,
    labels: Vec<LabelInfo>,
    step: u64,
    total_steps: u64,
    dt: f64,
    seed: u64,
    capture: bool,
    contacts: u64,
    pending: Vec<Event>,
    faults: Vec<InjectedFault>,
    control: Option<Box<ControlLoop>>,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("scenario", &self.scenario.name)
            .field("step", &self.step)
            .field("total_steps", &self.total_steps)
            .finish_non_exhaustive()
    }
}

impl Simulation {
    /// Loads a scenario file and sets the simulation up at time 0 with the file's settings.
    pub fn open(path: &Path) -> Result<Self> {
        Self::open_with(path, &SimOptions::default())
    }

    /// Loads a scenario file with overrides.
    pub fn open_with(path: &Path, options: &SimOptions) -> Result<Self> {
        Self::from_scenario(Scenario::load(path)?, options)
    }

    /// Sets a loaded scenario up at time 0.
    pub fn from_scenario(loaded: LoadedScenario, options: &SimOptions) -> Result<Self> {
        let LoadedScenario {
            scenario,
            origin,
            base_dir,
        } = loaded;
        let base_dir = base_dir.as_deref();
        let invalid = |path: String, message: String| AppError::Invalid {
            file: origin.clone(),
            path,
            message,
        };
        if let Some(d) = options.duration
            && !(d.is_finite() && d > 0.0)
        {
            return Err(AppError::Request(format!(
                "duration must be a positive number of seconds, got {d}"
            )));
        }
        if let Some((w, h)) = options.camera_size
            && (w == 0 || h == 0)
        {
            return Err(AppError::Request(format!(
                "camera size must be at least 1 x 1, got {w} x {h}"
            )));
        }

        // Robot.
        let spec = &scenario.robot;
        let urdf = resolve_path(&spec.urdf, base_dir, &origin, "robot.urdf")?;
        let mut roots = Vec::new();
        for (i, r) in spec.package_roots.iter().enumerate() {
            roots.push(resolve_path(
                r,
                base_dir,
                &origin,
                &format!("robot.package_roots[{i}]"),
            )?);
        }
        let load = LoadOptions {
            package_roots: PackageRoots::new(roots),
            mesh_mode: if spec.trimesh {
                MeshMode::TriMesh
            } else {
                MeshMode::ConvexHull
            },
        };
        let model = RobotModel::from_urdf_file(&urdf, &load)?;
        let base = pose_from_spec(&spec.base).map_err(|m| invalid("robot.base".into(), m))?;
        let joint_vector = |rad: &Option<Vec<f64>>, deg: &Option<Vec<f64>>, at: &str| {
            let q = match (rad, deg) {
                (Some(q), _) => q.clone(),
                (None, Some(d)) => d.iter().map(|x| x.to_radians()).collect(),
                (None, None) => model.zero_positions(),
            };
            if q.len() != model.dof() {
                let names: Vec<&str> = model
                    .independent_joints()
                    .map(|j| j.name.as_str())
                    .collect();
                return Err(invalid(
                    at.to_string(),
                    format!(
                        "{} values given, the robot '{}' has {} joints: {}",
                        q.len(),
                        model.name(),
                        model.dof(),
                        names.join(", ")
                    ),
                ));
            }
            model
                .check_positions(&q)
                .map_err(|e| invalid(at.to_string(), e.to_string()))?;
            Ok(q)
        };
        let q = joint_vector(
            &spec.start_joints,
            &spec.start_joints_deg,
            "robot.start_joints",
        )?;

        // Task.
        let task = &scenario.task;
        let mut waypoints = Vec::new();
        for (i, w) in task.waypoints.iter().enumerate() {
            let at = format!("task.waypoints[{i}] '{}'", w.name);
            waypoints.push((w.name.clone(), joint_vector(&w.joints, &w.joints_deg, &at)?));
        }
        let mut velocity = Vec::new();
        for j in model.independent_joints() {
            let v = j.limits.velocity;
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(
                    "task".into(),
                    format!(
                        "joint '{}' has no velocity limit in the URDF ({v}); the task needs one",
                        j.name
                    ),
                ));
            }
            velocity.push(v * task.velocity_scale);
        }
        let trajectory = Trajectory::new(
            &q,
            &waypoints,
            &velocity,
            task.acceleration,
            task.dwell,
            task.repeat,
        );

        // Labels: static bodies, robot links (and tool), obstacles, in file order.
        let mut labels = Vec::new();
        let next_label = |name: String, kind: LabelKind, labels: &mut Vec<LabelInfo>| {
            let id = labels.len() + 1;
            if id > u16::MAX as usize {
                return Err(invalid(
                    "scene".into(),
                    "more than 65535 bodies: labels are 16-bit".into(),
                ));
            }
            labels.push(LabelInfo {
                id: id as u16,
                name,
                kind,
            });
            Ok(id as u16)
        };
        let mut scene = RenderScene::new();
        for (i, s) in scenario.scene.iter().enumerate() {
            let at = format!("scene[{i}] '{}'", s.name);
            let pose = pose_from_spec(&s.pose).map_err(|m| invalid(format!("{at}.pose"), m))?;
            let shape = build_shape(&s.shape, pose, false, base_dir, &origin, &at)?;
            let label = next_label(s.name.clone(), LabelKind::Static, &mut labels)?;
            scene.add_static(label, shape.shape, shape.pose)?;
        }
        let mut link_poses = model.pose_buffer();
        model.forward_kinematics_from(&base, &q, &mut link_poses)?;
        let mut robot_bodies = Vec::new();
        for (li, link) in model.links().iter().enumerate() {
            if link.shapes.is_empty() {
                continue;
            }
            let name = format!("robot/{}", link.name);
            let label = next_label(name.clone(), LabelKind::Robot, &mut labels)?;
            for s in &link.shapes {
                let scene_id =
                    scene.add_dynamic(label, s.shape.clone(), link_poses[li] * s.pose)?;
                robot_bodies.push(RobotBody {
                    link: li,
                    local: s.pose,
                    shape: s.shape.clone(),
                    label_name: name.clone(),
                    scene_id,
                });
            }
        }
        let mut tool_for_controller = None;
        if let Some(tool) = &spec.tool {
            let at = format!("robot.tool '{}'", tool.name);
            let li = model.link_index(&tool.link).ok_or_else(|| {
                invalid(
                    format!("{at}.link"),
                    format!(
                        "the robot has no link '{}'; its links are: {}",
                        tool.link,
                        model
                            .links()
                            .iter()
                            .map(|l| l.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            let pose = pose_from_spec(&tool.pose).map_err(|m| invalid(format!("{at}.pose"), m))?;
            let shape = build_shape(&tool.shape, pose, true, base_dir, &origin, &at)?;
            let name = format!("tool/{}", tool.name);
            tool_for_controller = Some((tool.link.clone(), shape.clone(), name.clone()));
            let label = next_label(name.clone(), LabelKind::Robot, &mut labels)?;
            let scene_id =
                scene.add_dynamic(label, shape.shape.clone(), link_poses[li] * shape.pose)?;
            robot_bodies.push(RobotBody {
                link: li,
                local: shape.pose,
                shape: shape.shape,
                label_name: name,
                scene_id,
            });
        }
        let first_obstacle_label = labels.len() as u16 + 1;
        let mut obstacles = Vec::new();
        for (i, o) in scenario.obstacles.iter().enumerate() {
            let at = format!("obstacles[{i}] '{}'", o.name);
            let rotation = reflex_core::math::rotation_from_rpy(
                o.rpy_deg[0].to_radians(),
                o.rpy_deg[1].to_radians(),
                o.rpy_deg[2].to_radians(),
            );
            let shape = build_shape(
                &o.shape,
                Pose::from_parts(Translation3::identity(), rotation),
                true,
                base_dir,
                &origin,
                &at,
            )?;
            let label = next_label(o.name.clone(), LabelKind::Obstacle, &mut labels)?;
            let scene_id = scene.add_dynamic(label, shape.shape.clone(), Pose::identity())?;
            scene.set_visible(scene_id, false);
            let flow = match &o.flow {
                FlowSpec::Speed { waypoints, speed } => {
                    Flow::with_speed(waypoints, *speed, o.looped)
                }
                FlowSpec::Timed { points } => Flow::with_times(
                    &points.iter().map(|p| (p.t, p.xyz)).collect::<Vec<_>>(),
                    o.looped,
                ),
            };
            obstacles.push(Obstacle {
                name: o.name.clone(),
                shape: shape.shape,
                local: shape.pose,
                start: o.start_time,
                flow,
                scene_id,
                present: false,
                pose: Pose::identity(),
                in_contact: false,
                distance: None,
                summary: ObstacleSummary {
                    name: o.name.clone(),
                    appeared_at: None,
                    min_distance: None,
                    min_distance_time: None,
                    min_distance_link: None,
                    contacts: 0,
                    contact_steps: 0,
                    first_contact: None,
                    first_contact_link: None,
                },
            });
        }

        // Cameras.
        let mut cameras = Vec::new();
        for (i, c) in scenario.cameras.iter().enumerate() {
            let at = format!("cameras[{i}] '{}'", c.name);
            let model = camera_model(c, options.camera_size)
                .map_err(|e| invalid(format!("{at}.model"), e.to_string()))?;
            let pose = pose_from_spec(&c.pose).map_err(|m| invalid(format!("{at}.pose"), m))?;
            let noise = match c.noise {
                NoiseSpec::None => NoiseModel::None,
                NoiseSpec::KinectV2 {
                    sigma_a,
                    sigma_b,
                    min_range,
                    max_range,
                    edge_jump,
                    edge_dropout,
                } => NoiseModel::KinectV2(KinectNoise {
                    sigma_a,
                    sigma_b,
                    min_range,
                    max_range,
                    edge_jump,
                    edge_dropout,
                }),
            };
            let model_for_controller = model;
            let renderer = RayCastCamera::new(model, pose, noise)
                .map_err(|e| invalid(format!("{at}.noise"), e.to_string()))?;
            let rate = match options.max_camera_rate_hz {
                Some(max) if max > 0.0 => c.rate_hz.min(max),
                _ => c.rate_hz,
            };
            cameras.push(SimCamera {
                model: model_for_controller,
                pose,
                projector: renderer.projector().clone(),
                renderer: Box::new(renderer),
                rate,
                next_index: 0,
                frame: DepthFrame::new(&model),
                frame_time: None,
                summary: CameraSummary {
                    name: c.name.clone(),
                    width: model.width(),
                    height: model.height(),
                    rate_hz: rate,
                    frames: 0,
                    frames_with_obstacle: 0,
                },
            });
        }

        let dt = scenario.simulation.time_step;
        let duration = options.duration.unwrap_or(scenario.simulation.duration);
        let total_steps = ((duration / dt) - 1e-9).ceil().max(1.0) as u64;
        let seed = options.seed.unwrap_or(scenario.simulation.seed);
        let started = Event::Started {
            t: 0.0,
            scenario: scenario.name.clone(),
            seed,
            time_step: dt,
            duration: total_steps as f64 * dt,
            cameras: scenario.cameras.iter().map(|c| c.name.clone()).collect(),
            obstacles: scenario.obstacles.iter().map(|o| o.name.clone()).collect(),
        };
        let robot_parry = Vec::with_capacity(robot_bodies.len());
        let mut faults = Vec::new();
        for f in &scenario.faults {
            let (kind, camera, from, to) = f.parts();
            let camera = scenario
                .cameras
                .iter()
                .position(|c| c.name == camera)
                .ok_or_else(|| invalid("faults".into(), format!("no camera '{camera}'")))?;
            faults.push(InjectedFault {
                kind,
                camera,
                from,
                to,
                active: false,
            });
        }
        if options.react && !options.capture {
            return Err(AppError::Request(
                "the reactive controller needs the cameras: do not turn capture off with react"
                    .into(),
            ));
        }
        let control = if options.react {
            Some(Box::new(ControlLoop::new(
                &scenario,
                &model,
                base,
                &q,
                tool_for_controller,
                &trajectory,
                &mut scene,
                &robot_bodies,
                &obstacles,
                &mut cameras,
                seed,
                dt,
            )?))
        } else {
            None
        };
        Ok(Self {
            scenario,
            origin,
            model,
            base,
            q,
            link_poses,
            robot_bodies,
            robot_parry,
            trajectory,
            arrivals: 0,
            obstacles,
            first_obstacle_label,
            scene,
            cameras,
            labels,
            step: 0,
            total_steps,
            dt,
            seed,
            capture: options.capture,
            contacts: 0,
            pending: vec![started],
            faults,
            control,
        })
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Where the scenario came from (for messages).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Simulated time, seconds.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt
    }

    /// Steps made so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// Steps of the whole run.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }

    /// Ground-truth contact steps so far (what [`Simulation::summary`] reports, without
    /// building the summary).
    pub fn contacts(&self) -> u64 {
        self.contacts
    }

    /// Whether the run has reached its duration.
    pub fn is_finished(&self) -> bool {
        self.step >= self.total_steps
    }

    /// The seed in use.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The robot model.
    pub fn robot(&self) -> &RobotModel {
        &self.model
    }

    /// The robot's base pose in the world.
    pub fn robot_base(&self) -> &Pose {
        &self.base
    }

    /// The robot's joint vector now.
    pub fn joint_positions(&self) -> &[f64] {
        &self.q
    }

    /// The robot's link poses now (tree order, world frame).
    pub fn link_poses(&self) -> &[Pose] {
        &self.link_poses
    }

    /// The label table of the label images.
    pub fn labels(&self) -> &[LabelInfo] {
        &self.labels
    }

    /// The scene the cameras render.
    pub fn render_scene(&self) -> &RenderScene {
        &self.scene
    }

    /// Camera names, in scenario order (their indices).
    pub fn camera_names(&self) -> Vec<&str> {
        self.cameras
            .iter()
            .map(|c| c.summary.name.as_str())
            .collect()
    }

    /// Index of a camera by name.
    pub fn camera_index(&self, name: &str) -> Option<usize> {
        self.cameras.iter().position(|c| c.summary.name == name)
    }

    /// The latest frame of camera `index` and when it was captured.
    pub fn camera_frame(&self, index: usize) -> Option<(&DepthFrame, f64)> {
        let c = self.cameras.get(index)?;
        Some((&c.frame, c.frame_time?))
    }

    /// The projector (model, pose, ray table) of camera `index`, to back-project its frames.
    pub fn camera_projector(&self, index: usize) -> Option<&DepthProjector> {
        self.cameras.get(index).map(|c| &c.projector)
    }

    /// True distance from the robot to each obstacle at the last step (`None`: absent).
    pub fn obstacle_distances(&self) -> Vec<(&str, Option<f64>)> {
        self.obstacles
            .iter()
            .map(|o| (o.name.as_str(), o.distance))
            .collect()
    }

    /// Takes the events logged since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.pending)
    }

    /// Renders camera `index` now, outside its schedule (its noise seed depends on the step),
    /// and returns the frame. Logged like any frame.
    pub fn capture_now(&mut self, index: usize) -> Result<&DepthFrame> {
        if index >= self.cameras.len() {
            return Err(AppError::Request(format!(
                "camera index {index}: the scenario has {} cameras",
                self.cameras.len()
            )));
        }
        self.capture_camera(index, self.time())?;
        Ok(&self.cameras[index].frame)
    }

    /// Advances one step (no-op once finished).
    pub fn step(&mut self) -> Result<StepReport> {
        if self.is_finished() {
            return Ok(StepReport {
                t: self.time(),
                captured: Vec::new(),
            });
        }
        self.step += 1;
        let t = self.time();

        // 1. Obstacles along their flows.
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
            let centre = o.flow.position(t - o.start);
            o.pose = Translation3::from(centre) * o.local;
            self.scene.set_pose(o.scene_id, o.pose);
        }

        // 2. The robot along its trajectory (with the controller: at its commanded speed).
        let (arrivals, at) = match &mut self.control {
            Some(c) => {
                let r = c.executor.advance(self.dt, c.target, &mut self.q);
                if r.0 > self.arrivals && r.1 == Some(0) {
                    c.first_waypoint_arrivals.push(t);
                }
                r
            }
            None => self.trajectory.sample(t, &mut self.q),
        };
        if arrivals > self.arrivals {
            self.arrivals = arrivals;
            if let Some(k) = at {
                self.pending.push(Event::WaypointReached {
                    t,
                    waypoint: self.trajectory.waypoint_names()[k].clone(),
                    count: arrivals,
                });
            }
        }
        self.model
            .forward_kinematics_from(&self.base, &self.q, &mut self.link_poses)?;
        self.robot_parry.clear();
        for b in &self.robot_bodies {
            let pose = self.link_poses[b.link] * b.local;
            self.scene.set_pose(b.scene_id, pose);
            self.robot_parry.push(to_parry_pose(&pose));
        }

        // 3. Cameras, each at its own rate, with injected faults.
        for f in &mut self.faults {
            let active = t + 1e-9 >= f.from && t + 1e-9 < f.to;
            if active != f.active {
                f.active = active;
                self.pending.push(Event::FaultInjected {
                    t,
                    camera: self.cameras[f.camera].summary.name.clone(),
                    fault: f.kind.to_string(),
                    active,
                });
            }
        }
        let mut captured = Vec::new();
        let mut delivered: Vec<(usize, Delivery)> = Vec::new();
        if self.capture {
            for i in 0..self.cameras.len() {
                let c = &self.cameras[i];
                if t + 1e-9 >= c.next_index as f64 / c.rate {
                    self.cameras[i].next_index = ((t + 1e-9) * c.rate).floor() as u64 + 1;
                    let fault = self
                        .faults
                        .iter()
                        .find(|f| f.active && f.camera == i)
                        .map(|f| f.kind);
                    match fault {
                        Some("camera_dropout") => {}
                        Some("frozen_frames") => delivered.push((i, Delivery::Frozen)),
                        Some(_) => {
                            self.capture_camera(i, t)?;
                            let seed = derive_seed(self.seed ^ 0x6a09_e667, i as u64, self.step);
                            garbage(&mut self.cameras[i].frame.depth, seed);
                            captured.push(i);
                            delivered.push((i, Delivery::Fresh));
                        }
                        None => {
                            self.capture_camera(i, t)?;
                            captured.push(i);
                            delivered.push((i, Delivery::Fresh));
                        }
                    }
                }
            }
        }

        // 4. The controller: joint state, frames, one tick.
        if self.control.is_some() {
            self.control_step(t, &delivered)?;
        }

        // 5. Ground truth.
        self.ground_truth(t)?;
        if self.control.is_some() {
            self.score(t);
        }

        if self.is_finished() {
            self.pending.push(Event::Finished {
                t,
                steps: self.step,
                contacts: self.contacts,
            });
        }
        Ok(StepReport { t, captured })
    }

    /// Steps until the duration is reached and returns the summary.
    pub fn run_to_end(&mut self) -> Result<Summary> {
        while !self.is_finished() {
            self.step()?;
        }
        Ok(self.summary())
    }

    /// The summary so far.
    pub fn summary(&self) -> Summary {
        Summary {
            scenario: self.scenario.name.clone(),
            seed: self.seed,
            time_step: self.dt,
            steps: self.step,
            simulated_time: self.time(),
            waypoints_reached: self.arrivals,
            cameras: self.cameras.iter().map(|c| c.summary.clone()).collect(),
            obstacles: self.obstacles.iter().map(|o| o.summary.clone()).collect(),
            contacts: self.contacts,
            labels: self.labels.clone(),
            control: self.control.as_ref().map(|c| c.summary(self.time())),
        }
    }

    fn capture_camera(&mut self, i: usize, t: f64) -> Result<()> {
        let first_obstacle = self.first_obstacle_label;
        let c = &mut self.cameras[i];
        let index = c.summary.frames;
        let frame_seed = derive_seed(self.seed, i as u64, self.step);
        c.renderer.render(&self.scene, frame_seed, &mut c.frame)?;
        c.frame_time = Some(t);
        c.summary.frames += 1;
        let obstacle_pixels = c
            .frame
            .labels
            .iter()
            .filter(|&&l| l >= first_obstacle)
            .count();
        if obstacle_pixels > 0 {
            c.summary.frames_with_obstacle += 1;
        }
        self.pending.push(Event::Frame {
            t,
            camera: c.summary.name.clone(),
            index,
            valid_pixels: c.frame.valid_count(),
            obstacle_pixels,
            digest: format!("{:016x}", c.frame.digest()),
        });
        Ok(())
    }

    fn ground_truth(&mut self, t: f64) -> Result<()> {
        for o in &mut self.obstacles {
            if !o.present {
                continue;
            }
            let obstacle_pose = to_parry_pose(&o.pose);
            let mut best = (f64::INFINITY, 0usize);
            for (k, (b, pose)) in self.robot_bodies.iter().zip(&self.robot_parry).enumerate() {
                let d = parry3d::query::distance(pose, &*b.shape, &obstacle_pose, &*o.shape)
                    .map_err(|_| {
                        AppError::GroundTruth(format!(
                            "parry cannot measure the distance between '{}' and obstacle '{}' \
                             (two triangle meshes?); give the obstacle a primitive or convex shape",
                            b.label_name, o.name
                        ))
                    })?
                    .distance as f64;
                if d < best.0 {
                    best = (d, k);
                }
            }
            if !best.0.is_finite() {
                continue; // a robot without shapes
            }
            let (d, k) = best;
            let link = &self.robot_bodies[k].label_name;
            o.distance = Some(d);
            if o.summary.min_distance.is_none_or(|m| d < m) {
                o.summary.min_distance = Some(d);
                o.summary.min_distance_time = Some(t);
                o.summary.min_distance_link = Some(link.clone());
            }
            let contact = d <= 0.0;
            if contact {
                o.summary.contact_steps += 1;
            }
            if contact && !o.in_contact {
                o.summary.contacts += 1;
                self.contacts += 1;
                if o.summary.first_contact.is_none() {
                    o.summary.first_contact = Some(t);
                    o.summary.first_contact_link = Some(link.clone());
                }
                self.pending.push(Event::ContactBegan {
                    t,
                    obstacle: o.name.clone(),
                    link: link.clone(),
                });
            } else if !contact && o.in_contact {
                self.pending.push(Event::ContactEnded {
                    t,
                    obstacle: o.name.clone(),
                    distance: d,
                });
            }
            o.in_contact = contact;
        }
        Ok(())
    }
}

/// A camera model from its spec, resized to `size` if given (intrinsics scale with it).
fn camera_model(c: &CameraSpec, size: Option<(u32, u32)>) -> reflex_core::Result<CameraModel> {
    let kind = match c.depth {
        DepthSpec::Radial => DepthKind::Radial,
        DepthSpec::Planar => DepthKind::Planar,
    };
    let model = match &c.model {
        CameraModelSpec::Fov {
            width,
            height,
            fov_deg,
            fov_axis,
        } => {
            let (w, h) = size.unwrap_or((*width, *height));
            let axis = match fov_axis {
                FovAxisSpec::Diagonal => FovAxis::Diagonal,
                FovAxisSpec::Horizontal => FovAxis::Horizontal,
                FovAxisSpec::Vertical => FovAxis::Vertical,
            };
            CameraModel::from_fov(w, h, fov_deg.to_radians(), axis, kind)?
        }
        CameraModelSpec::Intrinsics {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
        } => {
            let (w, h) = size.unwrap_or((*width, *height));
            let (sx, sy) = (w as f64 / *width as f64, h as f64 / *height as f64);
            CameraModel::from_intrinsics(
                w,
                h,
                Intrinsics {
                    fx: fx * sx,
                    fy: fy * sy,
                    cx: (cx + 0.5) * sx - 0.5,
                    cy: (cy + 0.5) * sy - 0.5,
                },
                kind,
            )?
        }
    };
    let model = match c.range {
        Some((lo, hi)) => model.with_range(lo, hi)?,
        None => model,
    };
    Ok(model.with_frame(match c.frame {
        FrameSpec::Report => FrameConvention::Report,
        FrameSpec::Optical => FrameConvention::Optical,
    }))
}

/// A collision shape from a spec at `pose`. Meshes become convex hulls where `convex`, triangle
/// meshes otherwise.
/// The smallest true distance between the robot along `preview` (seconds ahead of `t`,
/// joints) and every obstacle where its flow puts it at that time, metres; `None` without
/// obstacles in the cell.
fn preview_true_distance(
    model: &RobotModel,
    base: &Pose,
    bodies: &[RobotBody],
    obstacles: &[Obstacle],
    t: f64,
    preview: &[(f64, Vec<f64>)],
) -> Result<Option<f64>> {
    let mut poses = vec![Pose::identity(); model.links().len()];
    let mut best: Option<f64> = None;
    for (ahead, q) in preview {
        model.forward_kinematics_from(base, q, &mut poses)?;
        for o in obstacles.iter().filter(|o| o.present) {
            let at = t + ahead;
            let pose =
                to_parry_pose(&(Translation3::from(o.flow.position(at - o.start)) * o.local));
            for b in bodies {
                let body = to_parry_pose(&(poses[b.link] * b.local));
                // A pair parry cannot measure was refused by the ground truth already.
                if let Ok(d) = parry3d::query::distance(&body, &*b.shape, &pose, &*o.shape) {
                    let d = d.distance as f64;
                    best = Some(best.map_or(d, |m| m.min(d)));
                }
            }
        }
    }
    Ok(best)
}

fn build_shape(
    spec: &ShapeSpec,
    pose: Pose,
    convex: bool,
    base_dir: Option<&Path>,
    origin: &str,
    at: &str,
) -> Result<CollisionShape> {
    Ok(match spec {
        ShapeSpec::Box { size } => CollisionShape::cuboid(pose, *size),
        ShapeSpec::Sphere { radius } => CollisionShape::sphere(pose, *radius),
        ShapeSpec::Cylinder { radius, length } => CollisionShape::cylinder(pose, *radius, *length),
        ShapeSpec::Mesh { path, scale } => {
            let file = resolve_path(path, base_dir, origin, &format!("{at}.shape.path"))?;
            let mesh = reflex_core::robot::mesh::load_mesh(&file, *scale, at)?;
            let source = file.display().to_string();
            let shape = if convex {
                CollisionShape::convex_hull(pose, &mesh.vertices, source)
            } else {
                CollisionShape::trimesh(pose, mesh.vertices, mesh.triangles, source)
            };
            shape.ok_or_else(|| AppError::Invalid {
                file: origin.to_string(),
                path: format!("{at}.shape"),
                message: format!(
                    "mesh {} encloses no volume (or has no triangles)",
                    file.display()
                ),
            })?
        }
    })
}

/// An injected fault of the scenario.
#[derive(Debug, Clone)]
struct InjectedFault {
    kind: &'static str,
    camera: usize,
    from: f64,
    to: f64,
    active: bool,
}

/// How a camera's frame reaches the controller this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Delivery {
    /// The frame just rendered (possibly garbage).
    Fresh,
    /// The last delivered frame again, with its old timestamp.
    Frozen,
}

/// Overwrites a depth image with seeded garbage: 80 % invalid (NaN, 0, -1, infinite), 20 %
/// random depths between 0.3 and 6 m.
fn garbage(depth: &mut [f32], seed: u64) {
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

/// One row of the run's timeline (for plots; not part of the summary).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimelineRow {
    /// Time, seconds.
    pub t: f64,
    /// True separation (nearest obstacle present), metres.
    pub true_distance: Option<f64>,
    /// Measured separation, metres.
    pub measured_distance: Option<f64>,
    /// The robot's speed scale.
    pub speed_scale: f64,
    /// `clearance + S_p` of the nearest tracked obstacle, metres.
    pub threshold: Option<f64>,
    /// The controller's state.
    pub state: State,
}

/// The controller inside the simulation and its scoring against the ground truth.
struct ControlLoop {
    controller: Controller,
    executor: Executor,
    target: f64,
    horizon: f64,
    preview_step: f64,
    preview: Vec<(f64, Vec<f64>)>,
    /// Last frame delivered per camera, with its timestamp (for frozen frames).
    last_delivered: Vec<Option<(f64, Vec<f32>)>>,
    timeline: Vec<TimelineRow>,
    stops: Vec<StopRecord>,
    /// The stop being scored (until the robot moves again).
    open_stop: Option<usize>,
    /// True entry into clearance + S_p while moving, not yet followed by a stop.
    entry: Option<f64>,
    latencies: Vec<f64>,
    missed: u64,
    transitions: u64,
    replans: u64,
    min_measured: Option<f64>,
    first_waypoint_arrivals: Vec<f64>,
    camera_names: Vec<String>,
    clearance: f64,
}

impl ControlLoop {
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &Scenario,
        model: &RobotModel,
        base: Pose,
        q: &[f64],
        tool: Option<(String, CollisionShape, String)>,
        trajectory: &Trajectory,
        scene: &mut RenderScene,
        robot_bodies: &[RobotBody],
        obstacles: &[Obstacle],
        cameras: &mut [SimCamera],
        seed: u64,
        dt: f64,
    ) -> Result<Self> {
        let safety = &scenario.safety;
        let task = &scenario.task;
        let mut cfg = ControllerConfig::new(trajectory.peak_joint_speed(), task.acceleration, dt);
        cfg.clearance = safety.clearance;
        cfg.pipeline.robot_filter.padding = safety.robot_padding;
        cfg.pipeline.static_filter.radius = safety.filter_radius as f32;
        cfg.stopping.max_deceleration = safety
            .stopping
            .max_deceleration
            .unwrap_or(2.0 * task.acceleration);
        cfg.stopping.brake_delay = safety.stopping.brake_delay;
        cfg.resume_hold = safety.resume_hold;
        cfg.lookahead.horizon = safety.lookahead;
        cfg.ssm.unknown_speed = safety.unknown_speed;
        cfg.ssm.slow_band = safety.slow_band;
        cfg.ssm.intrusion = safety.intrusion;
        cfg.ssm.sensing_uncertainty = safety.sensing_uncertainty;
        cfg.ssm.robot_uncertainty = safety.robot_uncertainty;
        cfg.ssm.processing_latency = safety.processing_latency;
        let tool_ref = tool
            .as_ref()
            .map(|(l, s, n)| (l.as_str(), s.clone(), n.clone()));
        let mut controller = Controller::new(model.clone(), base, tool_ref, cfg)?;
        // The planner behind Replanning: the static scene, the tool, the task's limits.
        let statics: Vec<SceneShape> = scene
            .statics()
            .iter()
            .filter(|b| b.visible)
            .map(|b| SceneShape {
                name: "static".into(),
                pose: b.pose,
                shape: b.shape.clone(),
            })
            .collect();
        let planner_tool = tool
            .as_ref()
            .and_then(|(l, s, _)| model.link_index(l).map(|li| (li, s.clone())));
        let replan_config = ReplanConfig {
            seed,
            velocity_scale: task.velocity_scale.clamp(1e-3, 1.0),
            acceleration: task.acceleration,
            ..Default::default()
        };
        controller.set_replanner(Box::new(PlanningReplanner::new(
            model,
            base,
            planner_tool,
            &statics,
            replan_config,
        )?));

        // Baselines: the empty cell, rendered with the robot and every obstacle hidden, three
        // noisy frames per camera (seeds apart from every frame's).
        for b in robot_bodies {
            scene.set_visible(b.scene_id, false);
        }
        for o in obstacles {
            scene.set_visible(o.scene_id, false);
        }
        for (i, c) in cameras.iter_mut().enumerate() {
            controller.add_camera(c.model, c.pose, c.rate)?;
            let mut frames = Vec::new();
            for k in 0..3u64 {
                let mut frame = DepthFrame::new(&c.model);
                c.renderer.render(
                    scene,
                    derive_seed(seed ^ 0xba5e_11e5, i as u64, k),
                    &mut frame,
                )?;
                frames.push(frame.depth);
            }
            let refs: Vec<&[f32]> = frames.iter().map(Vec::as_slice).collect();
            controller.set_baseline(i, &refs, q)?;
        }
        for b in robot_bodies {
            scene.set_visible(b.scene_id, true);
        }
        // Obstacles stay hidden until they appear (the simulator shows them then).
        let rate = cfg.stopping.scale_rate();
        let horizon = cfg.lookahead.horizon;
        let preview_step = cfg.lookahead.step;
        let steps = (horizon / preview_step).ceil() as usize;
        let preview = (0..=steps)
            .map(|k| ((k as f64 * preview_step).min(horizon), q.to_vec()))
            .collect();
        Ok(Self {
            controller,
            executor: Executor::new(trajectory.clone(), rate),
            target: 0.0,
            horizon,
            preview_step,
            preview,
            last_delivered: vec![None; cameras.len()],
            timeline: Vec::new(),
            stops: Vec::new(),
            open_stop: None,
            entry: None,
            latencies: Vec::new(),
            missed: 0,
            transitions: 0,
            replans: 0,
            min_measured: None,
            first_waypoint_arrivals: Vec::new(),
            camera_names: scenario.cameras.iter().map(|c| c.name.clone()).collect(),
            clearance: safety.clearance,
        })
    }

    fn summary(&self, now: f64) -> ControlSummary {
        let traj = self.executor.trajectory();
        let a = &self.first_waypoint_arrivals;
        let cycle_time = (a.len() >= 2).then(|| a[1] - a[0]);
        let task_completed = if traj.is_repeating() {
            cycle_time.is_some()
        } else {
            traj.is_done(self.executor.path_time())
        };
        let _ = now;
        let obstacle_stops: Vec<&StopRecord> =
            self.stops.iter().filter(|s| !s.reason.is_fault()).collect();
        ControlSummary {
            task_completed,
            cycle_time,
            unobstructed_cycle_time: traj.cycle_time(),
            stops: obstacle_stops.len() as u64,
            false_stops: obstacle_stops.iter().filter(|s| s.false_stop).count() as u64,
            fault_stops: self.stops.iter().filter(|s| s.reason.is_fault()).count() as u64,
            stop_records: self.stops.clone(),
            min_measured_distance: self.min_measured,
            detection_latencies: self.latencies.clone(),
            missed_entries: self.missed,
            transitions: self.transitions,
            replans: self.replans,
            final_state: self.controller.state(),
            modelled_latency: self.controller.config().ssm.processing_latency,
        }
    }
}

impl Simulation {
    /// The reactive controller, when the run has one.
    pub fn controller(&self) -> Option<&Controller> {
        self.control.as_ref().map(|c| &c.controller)
    }

    /// The controller's timeline so far (empty without a controller).
    pub fn timeline(&self) -> &[TimelineRow] {
        self.control.as_ref().map_or(&[], |c| c.timeline.as_slice())
    }

    /// The robot's speed scale (1 without a controller).
    pub fn speed_scale(&self) -> f64 {
        self.control
            .as_ref()
            .map_or(1.0, |c| c.executor.speed_scale())
    }

    fn control_step(&mut self, t: f64, delivered: &[(usize, Delivery)]) -> Result<()> {
        let c = self.control.as_mut().expect("checked by the caller");
        c.controller.joint_state(t, &self.q)?;
        for &(i, how) in delivered {
            match how {
                Delivery::Fresh => {
                    let depth = &self.cameras[i].frame.depth;
                    let _verdict = c.controller.frame(i, t, t, depth)?;
                    match &mut c.last_delivered[i] {
                        Some((stamp, buf)) => {
                            *stamp = t;
                            buf.clear();
                            buf.extend_from_slice(depth);
                        }
                        slot => *slot = Some((t, depth.clone())),
                    }
                }
                Delivery::Frozen => {
                    if let Some((stamp, buf)) = &c.last_delivered[i] {
                        let _verdict = c.controller.frame(i, t, *stamp, buf)?;
                    }
                }
            }
        }
        let steps = c.preview.len();
        for k in 0..steps {
            let ahead = (k as f64 * c.preview_step).min(c.horizon);
            let (slot_t, q) = &mut c.preview[k];
            *slot_t = ahead;
            c.executor.preview(ahead, q);
        }
        let task_done =
            !c.executor.on_detour() && c.executor.trajectory().is_done(c.executor.path_time());
        let goal = c.executor.goal();
        let command = c.controller.tick(
            t,
            Motion {
                speed_scale: c.executor.speed_scale(),
                preview: &c.preview,
                task_done,
                goal: goal.map(|g| g.0),
                previous: goal.map(|g| g.1),
                parked: c.executor.is_parked(),
            },
        )?;
        c.target = command.speed_scale;
        if let Some(path) = &command.new_path {
            c.executor.follow(&path.waypoints, path.rejoin);
        }
        for tr in c.controller.drain_transitions() {
            c.transitions += 1;
            if tr.to == State::Replanning {
                c.replans += 1;
            }
            let camera = tr.camera.map(|k| c.camera_names[k].clone());
            if tr.to == State::Stopping || (tr.to == State::Fault && tr.from.moves()) {
                let predicted_true_distance = if tr.reason == Reason::CollisionPredicted {
                    preview_true_distance(
                        &self.model,
                        &self.base,
                        &self.robot_bodies,
                        &self.obstacles,
                        t,
                        &c.preview,
                    )?
                } else {
                    None
                };
                c.stops.push(StopRecord {
                    t,
                    reason: tr.reason,
                    measured_distance: tr.min_distance,
                    true_distance: None,
                    min_true_distance: None,
                    separation: tr.separation,
                    predicted_true_distance,
                    false_stop: false,
                });
                c.open_stop = Some(c.stops.len() - 1);
                if !tr.reason.is_fault()
                    && let Some(e) = c.entry.take()
                {
                    c.latencies.push(t - e);
                }
            }
            if tr.to.moves() {
                c.open_stop = None;
            }
            self.pending.push(Event::StateChanged {
                t,
                from: tr.from,
                to: tr.to,
                reason: tr.reason,
                min_distance: tr.min_distance,
                link: tr.link,
                obstacle_point: tr.point,
                speed_scale: tr.speed_scale,
                separation: tr.separation,
                camera,
            });
        }
        if let Some(d) = c.controller.report().min_distance {
            c.min_measured = Some(c.min_measured.map_or(d, |m: f64| m.min(d)));
        }
        Ok(())
    }

    /// Scores the controller's step against the ground truth.
    fn score(&mut self, t: f64) {
        let dt = self.dt;
        let c = self.control.as_mut().expect("checked by the caller");
        let report = c.controller.report().clone();
        let cfg = *c.controller.config();
        let mut true_min: Option<f64> = None;
        let mut inside = false;
        for o in &self.obstacles {
            let (true, Some(d)) = (o.present, o.distance) else {
                continue;
            };
            true_min = Some(true_min.map_or(d, |m: f64| m.min(d)));
            let speed =
                (o.flow.position(t - o.start) - o.flow.position(t - dt - o.start)).norm() / dt;
            let sep = crate::control::ssm::protective_distance(
                &cfg.ssm,
                &cfg.stopping,
                &crate::control::ssm::SsmInputs {
                    obstacle_speed: Some(speed),
                    robot_speed_full: report.robot_speed_full,
                    speed_scale: c.executor.speed_scale(),
                    frame_period: 1.0
                        / self
                            .cameras
                            .iter()
                            .map(|k| k.rate)
                            .fold(f64::INFINITY, f64::min),
                    control_period: cfg.control_period,
                    robot_padding: cfg.pipeline.robot_filter.padding,
                },
            );
            if d < c.clearance + sep.s_p {
                inside = true;
            }
        }
        let state = c.controller.state();
        if inside && state.moves() && c.entry.is_none() && c.executor.speed_scale() > 0.0 {
            c.entry = Some(t);
        }
        if !inside && c.entry.take().is_some() {
            c.missed += 1;
        }
        if let Some(k) = c.open_stop {
            let s = &mut c.stops[k];
            if s.true_distance.is_none() {
                s.true_distance = true_min;
            }
            if let Some(d) = true_min {
                s.min_true_distance = Some(s.min_true_distance.map_or(d, |m| m.min(d)));
            }
            let threshold = c.clearance + s.separation.map_or(0.0, |x| x.s_p);
            let path_was_clear = s.predicted_true_distance.is_none_or(|d| d > threshold);
            s.false_stop = !s.reason.is_fault()
                && s.min_true_distance.is_none_or(|m| m > threshold)
                && path_was_clear;
        }
        c.timeline.push(TimelineRow {
            t,
            true_distance: true_min,
            measured_distance: report.min_distance,
            speed_scale: c.executor.speed_scale(),
            threshold: report.separation.map(|s| s.s_p + c.clearance),
            state,
        });
    }
}
