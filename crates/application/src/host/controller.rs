//! [`Controller`]: the reactive loop a host drives, with time only from the host.
//!
//! A host (a simulator like Process Simulate, a robot controller, Reflex's own simulator)
//! builds it from a [`ControllerSpec`], gives each camera a static baseline, and then, every
//! control period:
//!
//! 1. [`Controller::push_joints`]: the robot's measured joints with their timestamp;
//! 2. [`Controller::push_frame`]: each depth frame that arrived, with its capture stamp;
//! 3. [`Controller::tick`]: the [`Command`]: state, speed scale, reason, measured separation
//!    and `S_p`, and the joint setpoint for one period later (along the task, or along a
//!    replanned detour or retreat);
//! 4. [`Controller::drain_events`]: state changes and waypoint arrivals.
//!
//! Nothing reads a clock: the same inputs give the same commands and events, bit for bit.
//! Timestamps must not run backwards (joint states, each camera's stamps, ticks); a frame's
//! stamp must not lie after its arrival. Such inputs, NaN, wrong lengths and unknown cameras
//! are errors that change nothing, except a depth frame of the wrong size: it is refused and
//! its camera is in fault (`frame_size`) until a good frame comes, so the robot stops and says
//! why.

use std::collections::VecDeque;

use reflex_core::Pose;
use reflex_core::pipeline::FrameReport;
use reflex_core::sensing::{CameraModel, SensingBudget, sensing_budget};

use reflex_core::robot::RobotModel;

use crate::config::{ControllerSpec, Robot, Source, StaticSpec, TaskSpec};
use crate::control::ssm::Separation;
use crate::control::{
    Motion, PlanningReplanner, Reactor, ReactorConfig, Reason, ReplanConfig, ReplanStats, State,
};
use crate::error::{AppError, Result};
use crate::host::events::{ControlEvent, ControlStats, TaskNote, WaypointArrival};
use crate::host::latency::LatencyStats;
use crate::host::safety::SafetySample;
use crate::trajectory::{Executor, Trajectory};

/// Overrides for quick runs (tests, previews): smaller images, slower cameras.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ControllerOptions {
    /// Image size instead of each camera's (intrinsics scale with it).
    pub camera_size: Option<(u32, u32)>,
    /// Upper bound on every camera's rate, Hz.
    pub max_camera_rate_hz: Option<f64>,
    /// A deliberately wrong setting, for tests of the safety audit only
    /// ([`ReactorConfig::retreat_ignores_ssm`]).
    pub retreat_ignores_ssm: bool,
    /// No wall-clock limit on replanning ([`ReplanConfig::wall_clock`] off): every replan
    /// ends on its iteration or check cap, so the commands never depend on the machine's
    /// speed. The simulator sets it; a host on a real robot keeps the net.
    pub deterministic_planning: bool,
    /// A period whose frame processing (pushes plus the tick) took longer than the budget's
    /// `T_proc` refuses its cameras' frames as `stale_frame` (see [`crate::host::latency`]).
    /// Off by default: it makes the commands depend on the machine's speed. A host on a real
    /// robot turns it on; the simulator never does.
    pub enforce_processing_bound: bool,
}

/// A camera of the controller.
#[derive(Debug, Clone)]
pub struct ControllerCamera {
    /// Its name in the configuration.
    pub name: String,
    /// Its model (after [`ControllerOptions::camera_size`]).
    pub model: CameraModel,
    /// Camera to world.
    pub pose: Pose,
    /// Frames per second it delivers (after [`ControllerOptions::max_camera_rate_hz`]).
    pub rate_hz: f64,
}

/// What the host should do for the next control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command<'a> {
    /// Time of the tick.
    pub t: f64,
    /// State after the tick.
    pub state: State,
    /// Why the controller is in this state (the reason of its last change).
    pub reason: Reason,
    /// Speed scale along the path at the setpoint, [0, 1].
    pub speed_scale: f64,
    /// The speed scale the controller steers towards.
    pub target_scale: f64,
    /// Whether the robot must stop (a hazard or a fault).
    pub stop: bool,
    /// Whether a replanned path (detour or retreat) began at this tick.
    pub new_path: bool,
    /// Whether the setpoint follows a replanned path rather than the task.
    pub on_detour: bool,
    /// Measured separation: nearest obstacle point to the robot, metres.
    pub min_distance: Option<f64>,
    /// `S_p` of the nearest obstacle, with every term.
    pub separation: Option<Separation>,
    /// Joint setpoint for `t + control_period`.
    pub setpoint: &'a [f64],
    /// Whether the task has ended.
    pub task_done: bool,
}

/// How a pushed frame was taken.
// Returned by value once per frame and never stored: boxing the report would allocate per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum FrameVerdict {
    /// It went through the pipeline.
    Processed(FrameReport),
    /// The watchdog refused it (the camera is in fault until a good frame comes).
    Rejected(Reason),
}

/// The reactive loop for a host (see the module docs).
pub struct Controller {
    reactor: Reactor,
    executor: Executor,
    cameras: Vec<ControllerCamera>,
    dof: usize,
    period: f64,
    setpoint: Vec<f64>,
    preview: Vec<(f64, Vec<f64>)>,
    preview_step: f64,
    horizon: f64,
    target: f64,
    last_reason: Reason,
    new_path: bool,
    arrivals: u64,
    /// The start is a waypoint: its arrival is reported at the first tick.
    start_arrival: Option<usize>,
    first_waypoint_arrivals: Vec<f64>,
    transitions: u64,
    replans: u64,
    min_measured: Option<f64>,
    events: VecDeque<ControlEvent>,
    joint_time: Option<f64>,
    last_tick: Option<f64>,
    stamps: Vec<Option<f64>>,
    /// The safety log's entry of the last tick.
    safety: Option<SafetySample>,
    /// `Z_d` per camera from its noise model (checked against the configured one).
    sensing: Vec<SensingBudget>,
    /// Wall-clock processing per period against `T_proc`.
    latency: LatencyStats,
    /// Wall-clock time of the frames pushed since the last tick, seconds.
    pending_processing: f64,
    /// Which cameras pushed a frame since the last tick.
    pending_cameras: Vec<bool>,
    enforce_processing_bound: bool,
    /// Frames that arrived older than `T_age` (host times: deterministic).
    late_frames: u64,
    /// The oldest frame at arrival so far, seconds.
    worst_frame_age: Option<f64>,
    /// The robot model and the specification the controller was built from (a new task is
    /// checked against them).
    model: RobotModel,
    spec: ControllerSpec,
    /// A new task accepted by [`Controller::set_task`], waiting for the robot to come to rest
    /// on the current one.
    pending_task: Option<TaskSpec>,
    /// Waypoint arrivals of the tasks before the current one.
    arrival_base: u64,
}

impl std::fmt::Debug for Controller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("state", &self.reactor.state())
            .field("cameras", &self.cameras.len())
            .finish_non_exhaustive()
    }
}

fn request(message: String) -> AppError {
    AppError::Request(message)
}

/// Configurations along a task, for the working range: 200 samples over its duration.
const RANGE_SAMPLES: usize = 200;

/// `Z_d` of each camera from its noise model at its working range: the farthest point of
/// the robot's geometry over the task from the camera, plus the clearance.
pub fn sensing_budgets(
    reactor: &mut Reactor,
    trajectory: &Trajectory,
    cameras: &[ControllerCamera],
    spec: &ControllerSpec,
) -> Result<Vec<SensingBudget>> {
    let mut q = trajectory.start().to_vec();
    let qs: Vec<Vec<f64>> = (0..=RANGE_SAMPLES)
        .map(|k| {
            trajectory.sample(
                trajectory.duration() * k as f64 / RANGE_SAMPLES as f64,
                &mut q,
            );
            q.clone()
        })
        .collect();
    let mut out = Vec::with_capacity(cameras.len());
    for (c, cs) in cameras.iter().zip(&spec.cameras) {
        let eye = nalgebra::Point3::from(c.pose.translation.vector);
        let range = reactor.farthest_robot_point(eye, &qs)? + spec.safety.clearance;
        let calibration = &spec.safety.calibration;
        out.push(
            sensing_budget(
                &c.model,
                &cs.noise_model(),
                range,
                spec.safety.depth_resolution,
            )
            .with_calibration(calibration.position, calibration.rotation_deg.to_radians()),
        );
    }
    Ok(out)
}

/// 3 sigma of a Kinect-like camera's depth noise at `range` beyond the default Kinect v2
/// model's (0 for a camera as quiet or quieter), metres.
fn extra_noise(noise: &reflex_core::sensing::NoiseModel, range: f64) -> f64 {
    let reflex_core::sensing::NoiseModel::KinectV2(k) = noise else {
        return 0.0;
    };
    let d = reflex_core::sensing::KinectNoise::default();
    let extra = (k.sigma_a - d.sigma_a).max(0.0) + (k.sigma_b - d.sigma_b).max(0.0) * range * range;
    reflex_core::sensing::uncertainty::NOISE_SIGMAS * extra
}

/// The `Z_d` the controller uses: the configured one, raised to the largest of the
/// cameras' budgets (see [`sensing_budgets`]) where it is below (a reduced resolution, a
/// camera farther away); said so in the log, with every term.
fn effective_sensing_uncertainty(
    budgets: &[SensingBudget],
    cameras: &[ControllerCamera],
    configured: f64,
    origin: &str,
) -> f64 {
    let mut z_d = configured;
    for (b, c) in budgets.iter().zip(cameras) {
        if b.z_d > z_d {
            tracing::warn!(
                "{origin}: safety.sensing_uncertainty Z_d = {configured} m is below what camera '{}' gives at its working range of {:.2} m: {:.4} m (3 sigma depth noise {:.4} + quantization {:.4} + pixel footprint {:.4} + calibration {:.4}); the controller uses {:.4} m",
                c.name,
                b.range,
                b.z_d,
                b.noise,
                b.quantization,
                b.footprint,
                b.calibration,
                b.z_d
            );
            z_d = b.z_d;
        }
    }
    z_d
}

impl Controller {
    /// Loads the robot of `spec` and builds the controller; paths resolve against `source`.
    pub fn new(spec: &ControllerSpec, source: &Source, options: ControllerOptions) -> Result<Self> {
        let robot = spec.robot.load(source)?;
        Self::with_robot(spec, source, robot, options)
    }

    /// Builds the controller around a robot already loaded from `spec.robot`.
    pub fn with_robot(
        spec: &ControllerSpec,
        source: &Source,
        robot: Robot,
        options: ControllerOptions,
    ) -> Result<Self> {
        spec.validate(&source.origin)?;
        if let Some((w, h)) = options.camera_size
            && (w == 0 || h == 0)
        {
            return Err(request(format!(
                "camera size must be at least 1 x 1, got {w} x {h}"
            )));
        }
        let Robot {
            model,
            base,
            tool,
            start,
            disabled_pairs,
            pair_source: _,
        } = robot;
        let task = &spec.task;
        let trajectory = spec.task.trajectory(&model, &start, source)?;
        let mut cfg = spec.safety.reactor_config(
            trajectory.peak_joint_speed(),
            task.acceleration,
            spec.control_period,
        );
        cfg.retreat_ignores_ssm = options.retreat_ignores_ssm;
        let tool_ref = tool
            .as_ref()
            .map(|t| (t.link.as_str(), t.shape.clone(), format!("tool/{}", t.name)));
        let mut reactor = Reactor::new(model.clone(), base, tool_ref, cfg)?;

        // The planner behind Replanning: the static scene, the tool, the task's limits.
        let statics = StaticSpec::scene_shapes(&spec.scene, source)?;
        let replan_config = ReplanConfig {
            wall_clock: !options.deterministic_planning,
            seed: spec.seed,
            velocity_scale: task.velocity_scale.clamp(1e-3, 1.0),
            acceleration: task.acceleration,
            disabled_pairs,
            ..Default::default()
        };
        let planner_tool = tool.as_ref().map(|t| (t.link_index, t.shape.clone()));
        reactor.set_replanner(Box::new(PlanningReplanner::new(
            &model,
            base,
            planner_tool,
            &statics,
            replan_config,
        )?));

        let mut cameras = Vec::new();
        for (i, c) in spec.cameras.iter().enumerate() {
            let at = format!("cameras[{i}] '{}'", c.name);
            let (model, pose, rate_hz) =
                c.resolve(options.camera_size, options.max_camera_rate_hz, &at, source)?;
            let id = reactor.add_camera(&c.name, model, pose, rate_hz)?;
            // The static filter's tolerances are set for the default Kinect noise: a noisier
            // camera gets them widened (the pixel one in proportion, the radius by the extra
            // 3 sigma at the farthest depth it reads), or its noise reads as obstacles.
            let noise = c.noise_model();
            if let reflex_core::sensing::NoiseModel::KinectV2(k) = noise {
                let tolerance = reflex_core::filtering::DepthNoiseModel::covering(&k);
                let far = model.range().1.min(k.max_range);
                let radius = spec.safety.filter_radius + extra_noise(&noise, far);
                if tolerance != reflex_core::filtering::DepthNoiseModel::KINECT_V2 {
                    reactor.set_static_tolerance(id, tolerance, radius as f32)?;
                }
            }
            cameras.push(ControllerCamera {
                name: c.name.clone(),
                model,
                pose,
                rate_hz,
            });
        }
        let sensing = sensing_budgets(&mut reactor, &trajectory, &cameras, spec)?;
        let z_d = effective_sensing_uncertainty(
            &sensing,
            &cameras,
            spec.safety.sensing_uncertainty,
            &source.origin,
        );
        reactor.set_sensing_uncertainty(z_d);
        // The robot's own points move by up to the calibration error at the camera's working
        // range, and by the depth noise beyond the default Kinect model's that the padding is
        // set for: the padding grows by the largest, or they would be seen as an obstacle.
        let widening = sensing
            .iter()
            .zip(&spec.cameras)
            .map(|(b, c)| b.calibration + extra_noise(&c.noise_model(), b.range))
            .fold(0.0, f64::max);
        if widening > 0.0 {
            reactor.set_robot_padding(spec.safety.robot_padding + widening)?;
        }
        let cfg = *reactor.config();
        let mut controller = Self::assemble(
            reactor,
            trajectory,
            cameras,
            cfg,
            &start,
            (model, spec.clone()),
        );
        controller.sensing = sensing;
        controller.enforce_processing_bound = options.enforce_processing_bound;
        Ok(controller)
    }

    fn assemble(
        reactor: Reactor,
        trajectory: Trajectory,
        cameras: Vec<ControllerCamera>,
        cfg: ReactorConfig,
        start: &[f64],
        (model, spec): (RobotModel, ControllerSpec),
    ) -> Self {
        let horizon = cfg.lookahead.horizon;
        let preview_step = cfg.lookahead.step;
        let steps = (horizon / preview_step).ceil() as usize;
        let preview = (0..=steps)
            .map(|k| ((k as f64 * preview_step).min(horizon), start.to_vec()))
            .collect();
        let mut executor = Executor::new(trajectory, cfg.stopping.scale_rate());
        let mut setpoint = start.to_vec();
        // The setpoint at rest: path time 0, exactly the start.
        let (arrivals, start_arrival) = executor.advance(0.0, 0.0, &mut setpoint);
        let stamps = vec![None; cameras.len()];
        let cameras_len = cameras.len();
        Self {
            reactor,
            executor,
            cameras,
            dof: start.len(),
            period: cfg.control_period,
            setpoint,
            preview,
            preview_step,
            horizon,
            target: 0.0,
            last_reason: Reason::Start,
            new_path: false,
            arrivals,
            start_arrival: if arrivals > 0 { start_arrival } else { None },
            first_waypoint_arrivals: Vec::new(),
            transitions: 0,
            replans: 0,
            min_measured: None,
            events: VecDeque::new(),
            joint_time: None,
            last_tick: None,
            stamps,
            safety: None,
            sensing: Vec::new(),
            latency: LatencyStats::new(cfg.ssm.processing_latency),
            pending_processing: 0.0,
            pending_cameras: vec![false; cameras_len],
            enforce_processing_bound: false,
            late_frames: 0,
            worst_frame_age: None,
            model,
            spec,
            pending_task: None,
            arrival_base: 0,
        }
    }

    /// Wall-clock processing time per period (frames and the tick that decides on them)
    /// against the budget's `T_proc` (see [`crate::host::latency`]); never in the event log.
    pub fn latency(&self) -> &LatencyStats {
        &self.latency
    }

    /// Frames that arrived older than the budget's `T_age` (`safety.frame_latency`), and the
    /// oldest frame's age at arrival, seconds (host times, so deterministic).
    pub fn frame_ages(&self) -> (u64, Option<f64>) {
        (self.late_frames, self.worst_frame_age)
    }

    /// `Z_d` of each camera from its noise model at its working range (camera order); the
    /// controller's `Z_d` is at least each of them (the configured one, raised if below).
    pub fn sensing_budgets(&self) -> &[SensingBudget] {
        &self.sensing
    }

    /// The joints of the robot (independent joints, URDF order).
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The cameras, in configuration order (their indices).
    pub fn cameras(&self) -> &[ControllerCamera] {
        &self.cameras
    }

    /// Index of the camera called `name`.
    pub fn camera_index(&self, name: &str) -> Result<usize> {
        self.cameras
            .iter()
            .position(|c| c.name == name)
            .ok_or_else(|| {
                AppError::UnknownCamera(format!(
                    "no camera '{name}'; the cameras are: {}",
                    self.camera_list()
                ))
            })
    }

    fn camera_list(&self) -> String {
        self.cameras
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn check_camera(&self, camera: usize) -> Result<&ControllerCamera> {
        self.cameras.get(camera).ok_or_else(|| {
            AppError::UnknownCamera(format!(
                "camera {camera}: the controller has {} camera(s) ({})",
                self.cameras.len(),
                self.camera_list()
            ))
        })
    }

    /// The control period, seconds.
    pub fn control_period(&self) -> f64 {
        self.period
    }

    /// The state now.
    pub fn state(&self) -> State {
        self.reactor.state()
    }

    /// The joint setpoint for the next period (at construction: the task's start).
    pub fn setpoint(&self) -> &[f64] {
        &self.setpoint
    }

    /// The task's trajectory executor (path time, speed scale, detours).
    pub fn executor(&self) -> &Executor {
        &self.executor
    }

    /// The reactive core (its report, obstacles, parameters).
    pub fn reactor(&self) -> &Reactor {
        &self.reactor
    }

    /// The preview of the last tick: `(seconds ahead, joints)` at full speed.
    pub fn preview(&self) -> &[(f64, Vec<f64>)] {
        &self.preview
    }

    /// Wall-clock statistics of the planner's calls (never in the event log).
    pub fn replan_stats(&self) -> Option<ReplanStats> {
        self.reactor.replan_stats()
    }

    /// Sets a camera's static baseline: frames of the cell without intruders (robot hidden or
    /// at `joints`, which the robot filter removes), each `width x height` values.
    pub fn set_baseline(&mut self, camera: usize, frames: &[&[f32]], joints: &[f64]) -> Result<()> {
        self.check_baseline(camera, frames, joints, "baseline")?;
        self.reactor.set_baseline(camera, frames, joints)
    }

    /// Adds a view to a camera's static baseline: frames of the cell without intruders, taken
    /// with the robot at `joints` (another pose than the views before). A baseline taken at
    /// one pose leaves out the static surfaces next to the robot there (the robot filter
    /// masks them with the robot); once the robot moves away they would be seen and taken
    /// for an obstacle. Views along the task ([`Controller::task_poses`]) fill them. Needs a
    /// baseline set first ([`Controller::set_baseline`]).
    pub fn add_baseline_view(
        &mut self,
        camera: usize,
        frames: &[&[f32]],
        joints: &[f64],
    ) -> Result<()> {
        self.check_baseline(camera, frames, joints, "baseline view")?;
        self.reactor.add_baseline_view(camera, frames, joints)
    }

    /// The checks of a baseline or a view (`what`): a known camera, at least one frame, the
    /// robot's joints.
    fn check_baseline(
        &self,
        camera: usize,
        frames: &[&[f32]],
        joints: &[f64],
        what: &str,
    ) -> Result<()> {
        self.check_camera(camera)?;
        if frames.is_empty() {
            return Err(request(format!(
                "{what} of camera {camera}: give at least one frame"
            )));
        }
        self.check_joints(joints, &format!("{what} joints"))
    }

    /// `count` joint configurations spread evenly over the current task's duration, its start
    /// and end included (one configuration, the start, for `count` below 2): the poses at which
    /// a host that runs the task once through the empty cell takes its baseline views.
    pub fn task_poses(&self, count: usize) -> Vec<Vec<f64>> {
        let trajectory = self.executor.trajectory();
        let mut q = trajectory.start().to_vec();
        if count < 2 {
            return vec![q];
        }
        (0..count)
            .map(|k| {
                let t = trajectory.duration() * k as f64 / (count - 1) as f64;
                trajectory.sample(t, &mut q);
                q.clone()
            })
            .collect()
    }

    fn check_joints(&self, q: &[f64], what: &str) -> Result<()> {
        if q.len() != self.dof {
            return Err(AppError::WrongLength(format!(
                "{what}: {} values given, the robot has {} joints",
                q.len(),
                self.dof
            )));
        }
        if let Some((i, v)) = q.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(request(format!(
                "{what}: joint {i} is {v}, not a finite number"
            )));
        }
        Ok(())
    }

    /// The robot's measured joints at host time `t`.
    pub fn push_joints(&mut self, t: f64, q: &[f64]) -> Result<()> {
        if !t.is_finite() {
            return Err(request(format!("joint state time {t} is not finite")));
        }
        if let Some(last) = self.joint_time
            && t < last
        {
            return Err(AppError::OutOfOrder(format!(
                "joint state time {t} is before the last one ({last}): timestamps must not run backwards"
            )));
        }
        self.check_joints(q, "joint state")?;
        self.reactor.joint_state(t, q)?;
        self.joint_time = Some(t);
        Ok(())
    }

    /// A depth frame of `camera` (metres, row-major, `width x height` values) captured at
    /// `stamp` and arriving at host time `t`. A frame the watchdog refuses (frozen, stale,
    /// garbage) is [`FrameVerdict::Rejected`]: not an error, a fault the next tick acts on.
    pub fn push_frame(
        &mut self,
        camera: usize,
        t: f64,
        stamp: f64,
        depth: &[f32],
    ) -> Result<FrameVerdict> {
        let c = self.check_camera(camera)?;
        let (width, height) = (c.model.width(), c.model.height());
        let pixels = width as usize * height as usize;
        if !(t.is_finite() && stamp.is_finite()) {
            return Err(request(format!(
                "frame of camera {camera}: arrival {t} and stamp {stamp} must be finite"
            )));
        }
        if stamp > t + 1e-9 {
            return Err(AppError::OutOfOrder(format!(
                "frame of camera {camera}: stamp {stamp} lies after its arrival {t}"
            )));
        }
        if let Some(last) = self.last_tick
            && t < last
        {
            return Err(AppError::OutOfOrder(format!(
                "frame of camera {camera}: arrival {t} is before the last tick ({last})"
            )));
        }
        if let Some(last) = self.stamps[camera]
            && stamp < last
        {
            return Err(AppError::OutOfOrder(format!(
                "frame of camera {camera}: stamp {stamp} is before the camera's last one ({last}): frames must come in order"
            )));
        }
        if depth.len() != pixels {
            // The host's error, refused before the pipeline sees it; the camera is in fault
            // (`frame_size`) until a good frame comes, so the stop says why.
            self.reactor.reject_frame(camera, t, Reason::FrameSize)?;
            return Err(AppError::WrongLength(format!(
                "frame of camera {camera} has {} values, the camera has {pixels} ({width} x {height})",
                depth.len(),
            )));
        }
        self.stamps[camera] = Some(stamp);
        let age = t - stamp;
        if age > self.reactor.config().ssm.frame_latency + 1e-9 {
            self.late_frames += 1;
        }
        self.worst_frame_age = Some(self.worst_frame_age.map_or(age, |w: f64| w.max(age)));
        let started = std::time::Instant::now();
        let verdict = self.reactor.frame(camera, t, stamp, depth)?;
        self.pending_processing += started.elapsed().as_secs_f64();
        self.pending_cameras[camera] = true;
        Ok(match verdict {
            Ok(report) => FrameVerdict::Processed(report),
            Err(reason) => FrameVerdict::Rejected(reason),
        })
    }

    /// A new task for the robot at host time `t` (not before the last tick), in the form a
    /// configuration's `task` takes. It is checked first: the task's own values
    /// ([`TaskSpec::validate`]), each waypoint's joint count and the URDF's joint limits, the
    /// durations against the velocity and acceleration limits, and the stopping model the
    /// safety settings were built for (the new task's fastest joint speed and its
    /// acceleration may not exceed the configured task's, or `S_p` would be too short). A
    /// task that fails is refused: an `AppError` says why, a `task_refused` event says so in
    /// the log, and nothing else changes (the current task goes on). An accepted task
    /// (`task_accepted`) replaces any task still waiting: the robot comes to rest along its
    /// current path within the stopping model (the speed target is 0 meanwhile, never a
    /// jump), and at rest the new task starts from the setpoint there (`task_started`), the
    /// state machine going on as it is (a stop, a fault, a hazard still hold). Refused while
    /// the task is `Completed` (the state machine's end).
    pub fn set_task(&mut self, t: f64, task: &TaskSpec, origin: &str) -> Result<()> {
        if !t.is_finite() {
            return Err(request(format!("task time {t} is not finite")));
        }
        if let Some(last) = self.last_tick
            && t < last
        {
            return Err(AppError::OutOfOrder(format!(
                "task time {t} is before the last tick ({last}): timestamps must not run backwards"
            )));
        }
        let names: Vec<String> = task.waypoints.iter().map(|w| w.name.clone()).collect();
        match self.check_task(task, origin) {
            Ok(_) => {
                self.pending_task = Some(task.clone());
                self.events.push_back(ControlEvent::TaskAccepted(TaskNote {
                    t,
                    waypoints: names,
                    reason: None,
                }));
                Ok(())
            }
            Err(e) => {
                self.events.push_back(ControlEvent::TaskRefused(TaskNote {
                    t,
                    waypoints: names,
                    reason: Some(e.to_string()),
                }));
                Err(e)
            }
        }
    }

    /// Whether a task accepted by [`Controller::set_task`] waits for the robot to come to rest.
    pub fn task_pending(&self) -> bool {
        self.pending_task.is_some()
    }

    /// The trajectory of `task` from the setpoint now, if the controller can run it.
    fn check_task(&self, task: &TaskSpec, origin: &str) -> Result<Trajectory> {
        task.validate(origin)?;
        let source = Source::text(origin, None);
        let trajectory = task.trajectory(&self.model, &self.setpoint, &source)?;
        let stopping = &self.reactor.config().stopping;
        let peak = trajectory.peak_joint_speed();
        if peak > stopping.reference_joint_speed * (1.0 + 1e-9) + 1e-12 {
            return Err(source.invalid(
                "task.velocity_scale",
                format!(
                    "the new task's fastest joint moves at {peak:.4} rad/s (from the setpoint now), above the {:.4} rad/s the stopping model and S_p were built for (the configured task's): lower velocity_scale or configure the controller for the faster task",
                    stopping.reference_joint_speed
                ),
            ));
        }
        if task.acceleration > stopping.task_acceleration * (1.0 + 1e-9) {
            return Err(source.invalid(
                "task.acceleration",
                format!(
                    "{} is above the configured task's {} that the stopping model and S_p were built for: give at most that",
                    task.acceleration, stopping.task_acceleration
                ),
            ));
        }
        if self.reactor.state() == State::Completed {
            return Err(request(
                "the task has completed and `completed` is the state machine's end: start a new controller for a new task".into(),
            ));
        }
        Ok(trajectory)
    }

    /// At rest with a task waiting: the new task starts from the setpoint (at path time 0).
    fn start_pending_task(&mut self, t: f64) -> Result<()> {
        let Some(task) = self.pending_task.take() else {
            return Ok(());
        };
        let names: Vec<String> = task.waypoints.iter().map(|w| w.name.clone()).collect();
        let origin = "new task";
        let trajectory = match self.check_task(&task, origin) {
            Ok(tr) => tr,
            Err(e) => {
                // From where the robot came to rest the task no longer fits: said so, and
                // the current task goes on.
                self.events.push_back(ControlEvent::TaskRefused(TaskNote {
                    t,
                    waypoints: names,
                    reason: Some(e.to_string()),
                }));
                return Ok(());
            }
        };
        // The cameras' working range over the new task: Z_d only ever rises.
        let budgets = sensing_budgets(&mut self.reactor, &trajectory, &self.cameras, &self.spec)?;
        let now = self.reactor.config().ssm.sensing_uncertainty;
        let z_d = effective_sensing_uncertainty(&budgets, &self.cameras, now, origin);
        if z_d > now {
            self.reactor.set_sensing_uncertainty(z_d);
        }
        self.sensing = budgets;
        self.arrival_base = self.arrivals;
        let mut executor = Executor::new(trajectory, self.reactor.config().stopping.scale_rate());
        let mut at_start = self.setpoint.clone();
        let (arrivals, start_arrival) = executor.advance(0.0, 0.0, &mut at_start);
        self.executor = executor;
        self.first_waypoint_arrivals.clear();
        self.start_arrival = if arrivals > 0 { start_arrival } else { None };
        if arrivals > 0 {
            self.arrivals = self.arrival_base + arrivals;
        }
        self.events.push_back(ControlEvent::TaskStarted(TaskNote {
            t,
            waypoints: names,
            reason: None,
        }));
        Ok(())
    }

    /// One control step at host time `t` (later than the last tick): judge inputs and
    /// obstacles, step the state machine, follow a new path if one was planned, and advance
    /// the setpoint by one control period.
    pub fn tick(&mut self, t: f64) -> Result<Command<'_>> {
        if !t.is_finite() {
            return Err(request(format!("tick time {t} is not finite")));
        }
        if let Some(last) = self.last_tick
            && t <= last
        {
            return Err(AppError::OutOfOrder(format!(
                "tick time {t} is not after the last tick ({last}): ticks must move forward"
            )));
        }
        if let Some(k) = self.start_arrival.take() {
            self.arrival(t, k, self.arrivals);
        }
        for k in 0..self.preview.len() {
            let ahead = (k as f64 * self.preview_step).min(self.horizon);
            let (slot_t, q) = &mut self.preview[k];
            *slot_t = ahead;
            self.executor.preview(ahead, q);
        }
        let started = std::time::Instant::now();
        let plans = self.reactor.state() == State::Replanning;
        let ex = &self.executor;
        let task_done = !ex.on_detour() && ex.trajectory().is_done(ex.path_time());
        let goal = ex.goal();
        let decision = self.reactor.tick(
            t,
            Motion {
                speed_scale: ex.speed_scale(),
                preview: &self.preview,
                task_done,
                goal: goal.map(|g| g.0),
                previous: goal.map(|g| g.1),
                parked: ex.is_parked(),
            },
        )?;
        self.last_tick = Some(t);
        self.measure_period(t, started.elapsed().as_secs_f64(), plans)?;
        // A new task waits for the robot to come to rest on the current one.
        self.target = if self.pending_task.is_some() {
            0.0
        } else {
            decision.speed_scale
        };
        self.new_path = false;
        if let Some(path) = &decision.new_path {
            self.new_path = self.executor.follow(&path.waypoints, path.rejoin);
        }
        for tr in self.reactor.drain_transitions() {
            self.transitions += 1;
            if tr.to == State::Replanning {
                self.replans += 1;
            }
            self.last_reason = tr.reason;
            self.events.push_back(ControlEvent::StateChanged(tr));
        }
        let report = self.reactor.report();
        if let Some(d) = report.min_distance {
            self.min_measured = Some(self.min_measured.map_or(d, |m: f64| m.min(d)));
        }

        // The setpoint one period on, at the commanded speed.
        let (arrivals, at) = self
            .executor
            .advance(self.period, self.target, &mut self.setpoint);
        let arrivals = self.arrival_base + arrivals;
        if arrivals > self.arrivals {
            self.arrivals = arrivals;
            if let Some(k) = at {
                self.arrival(t + self.period, k, arrivals);
            }
        }
        if self.pending_task.is_some() && self.executor.speed_scale() <= 0.0 && !self.new_path {
            self.start_pending_task(t)?;
        }
        let ex = &self.executor;
        let report = self.reactor.report();
        let scale = ex.speed_scale();
        self.safety = Some(SafetySample {
            t,
            state: self.reactor.state(),
            speed_scale: scale,
            target_scale: self.target,
            stopping: decision.stop && self.target <= 0.0 && scale > 0.0,
            robot_speed: report.robot_speed_now_full * scale,
            approach_speed: report.approach_speed_full.map(|v| v * scale),
            measured_separation: report.min_distance,
            separation: report.separation,
            clearance: self.reactor.config().clearance,
            visible_since: report.visible_since,
            frame_age: report.frame_age,
            true_separation: None,
        });
        Ok(Command {
            t,
            state: self.reactor.state(),
            reason: self.last_reason,
            speed_scale: ex.speed_scale(),
            target_scale: self.target,
            stop: decision.stop,
            new_path: self.new_path,
            on_detour: ex.on_detour(),
            min_distance: report.min_distance,
            separation: report.separation,
            setpoint: &self.setpoint,
            task_done: !ex.on_detour() && ex.trajectory().is_done(ex.path_time()),
        })
    }

    /// Measures the period's processing against `T_proc` and applies the rule for a period
    /// over it (see [`crate::host::latency`]).
    fn measure_period(&mut self, t: f64, tick_seconds: f64, planned: bool) -> Result<()> {
        if !self.pending_cameras.iter().any(|&c| c) {
            return Ok(());
        }
        if planned {
            self.latency.planning_tick();
        } else {
            let seconds = self.pending_processing + tick_seconds;
            if self.latency.record(self.pending_processing, tick_seconds) {
                let n = self.latency.over_budget();
                if n.is_power_of_two() {
                    tracing::warn!(
                        "frame processing took {:.2} ms at t = {t}, over the latency budget's T_proc = {:.2} ms ({n} period(s) so far); raise safety.processing_latency or give the controller a faster core",
                        seconds * 1e3,
                        self.latency.budget * 1e3
                    );
                }
                if self.enforce_processing_bound {
                    for k in 0..self.pending_cameras.len() {
                        if self.pending_cameras[k] {
                            self.reactor.reject_frame(k, t, Reason::StaleFrame)?;
                        }
                    }
                }
            }
        }
        self.pending_processing = 0.0;
        self.pending_cameras.iter_mut().for_each(|c| *c = false);
        Ok(())
    }

    fn arrival(&mut self, t: f64, waypoint: usize, count: u64) {
        if waypoint == 0 {
            self.first_waypoint_arrivals.push(t);
        }
        self.events
            .push_back(ControlEvent::WaypointReached(WaypointArrival {
                t,
                waypoint: self.executor.trajectory().waypoint_names()[waypoint].clone(),
                index: waypoint,
                count,
            }));
    }

    /// The safety log's entry of the last tick (`None` before the first): what speed and
    /// separation monitoring saw and decided. A host that keeps the entries has the log that
    /// [`crate::host::safety::audit`] checks.
    pub fn safety_sample(&self) -> Option<&SafetySample> {
        self.safety.as_ref()
    }

    /// Takes the events since the last call, oldest first.
    pub fn drain_events(&mut self) -> Vec<ControlEvent> {
        self.events.drain(..).collect()
    }

    /// Takes the oldest pending event, if any.
    pub fn pop_event(&mut self) -> Option<ControlEvent> {
        self.events.pop_front()
    }

    /// Counts so far.
    pub fn stats(&self) -> ControlStats {
        let traj = self.executor.trajectory();
        let a = &self.first_waypoint_arrivals;
        let cycle_time = (a.len() >= 2).then(|| a[1] - a[0]);
        let task_completed = if traj.is_repeating() {
            cycle_time.is_some()
        } else {
            traj.is_done(self.executor.path_time())
        };
        ControlStats {
            task_completed,
            cycle_time,
            unobstructed_cycle_time: traj.cycle_time(),
            transitions: self.transitions,
            replans: self.replans,
            min_measured_distance: self.min_measured,
            waypoints_reached: self.arrivals,
            final_state: self.reactor.state(),
        }
    }
}
