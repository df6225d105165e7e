//! The reactive core: feed it joint states and depth frames (per camera, with timestamps),
//! tick it with where the robot will be ([`Motion`]), and act on its [`Decision`] (a speed
//! target and maybe a new path). [`crate::Controller`] wraps it with the task's trajectory
//! executor for hosts; use this type directly only to drive your own executor.
//!
//! Per frame: the watchdog judges the frame; a good one runs through the perception pipeline
//! (robot filter with the tool attached, static filter against the camera's baseline, noise
//! clusters), and its clusters update that camera's tracks. Per tick: faults, the fused
//! obstacles and their measured distances to the robot (links and tool), speed and separation
//! monitoring per obstacle, the look-ahead over the robot's preview, then one step of the
//! state machine ([`super::state::transition`]) and the command.

use nalgebra::{Point3, Vector3};
use reflex_core::Pose;
use reflex_core::collision::Cluster;
use reflex_core::pipeline::{FrameReport, Pipeline, PipelineConfig, StageTimes};
use reflex_core::robot::{CollisionShape, RobotModel};
use reflex_core::sensing::CameraModel;
use serde::Serialize;

use crate::control::lookahead::{self, InflatedBox, LookaheadParams, Prediction, RobotShapes};
use crate::control::replanner::{
    Replan, ReplanRequest, ReplanStats, Replanner, ResumeOriginalPath,
};
use crate::control::ssm::{self, Separation, SsmInputs, SsmParams, StoppingModel};
use crate::control::state::{Input, Reason, State, transition};
use crate::control::tracking::{Obstacle, Tracker, TrackingParams};
use crate::control::watchdog::{Fault, Watchdog, WatchdogParams};
use crate::error::{AppError, Result};

/// Every parameter of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactorConfig {
    /// Distance to keep between robot and obstacle, metres (added to `S_p`).
    pub clearance: f64,
    /// The perception pipeline.
    pub pipeline: PipelineConfig,
    /// Speed and separation monitoring.
    pub ssm: SsmParams,
    /// How the robot stops.
    pub stopping: StoppingModel,
    /// The look-ahead.
    pub lookahead: LookaheadParams,
    /// Tracking.
    pub tracking: TrackingParams,
    /// The watchdog.
    pub watchdog: WatchdogParams,
    /// The path must be clear this long before the robot resumes, seconds (default 0.5).
    /// Also the longest the robot waits, idle with every camera seen, for the obstacles in
    /// view to be tracked (their speed known) and its path to be clear before it starts.
    pub resume_hold: f64,
    /// How often the host ticks the controller, seconds.
    pub control_period: f64,
    /// Distances beyond this are not computed exactly, metres.
    pub distance_cap: f64,
    /// Idle with inputs not ready for this long is a fault, seconds.
    pub start_timeout: f64,
    /// Evasion: how far ahead a stopped robot looks for an obstacle that will reach it along
    /// its tracked velocity, seconds (default 1.5).
    pub evade_horizon: f64,
    /// Evasion: obstacles slower than this are not expected to reach a standing robot, m/s
    /// (default 0.1).
    pub evade_min_speed: f64,
    /// Evasion: an approaching obstacle that would come closer than this to a moving part of
    /// the standing robot is a threat, and a retreat keeps this far from its swept path,
    /// metres (default 0.05; below the clearance, since a retreat that cannot keep the full
    /// clearance from an obstacle driving past still beats a contact).
    pub evade_clearance: f64,
    /// A deliberately wrong setting, for tests of the safety audit only: a retreat ignores
    /// `S_p` (it stops only when it loses ground within the evasion clearance), as retreats
    /// did before the audit. Default false; never set it for a real cell.
    pub retreat_ignores_ssm: bool,
}

impl ReactorConfig {
    /// Defaults for a robot whose path's fastest joint moves at `reference_joint_speed` with
    /// the task acceleration `task_acceleration` (deceleration limit twice that).
    pub fn new(reference_joint_speed: f64, task_acceleration: f64, control_period: f64) -> Self {
        Self {
            clearance: 0.10,
            pipeline: PipelineConfig {
                static_method: reflex_core::filtering::StaticMethod::Pixel,
                ..PipelineConfig::default()
            },
            ssm: SsmParams::default(),
            stopping: StoppingModel {
                max_deceleration: 2.0 * task_acceleration,
                task_acceleration,
                reference_joint_speed,
                brake_delay: 0.0,
            },
            lookahead: LookaheadParams::default(),
            tracking: TrackingParams::default(),
            watchdog: WatchdogParams::default(),
            resume_hold: 0.5,
            control_period,
            distance_cap: 3.0,
            start_timeout: 2.0,
            evade_horizon: 1.5,
            evade_min_speed: 0.1,
            evade_clearance: 0.05,
            retreat_ignores_ssm: false,
        }
    }

    fn check(&self) -> Result<()> {
        let bad = |name: &str, v: f64, what: &str| {
            Err(AppError::Request(format!(
                "controller parameter {name} = {v}: {what}"
            )))
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !nonneg(self.clearance) {
            return bad("clearance", self.clearance, "must be >= 0 m");
        }
        if !pos(self.control_period) {
            return bad("control_period", self.control_period, "must be > 0 s");
        }
        if !(nonneg(self.evade_horizon)
            && nonneg(self.evade_min_speed)
            && nonneg(self.evade_clearance))
        {
            return bad(
                "evade_horizon",
                self.evade_horizon,
                "evade_horizon, evade_min_speed and evade_clearance must be >= 0",
            );
        }
        if !nonneg(self.resume_hold) {
            return bad("resume_hold", self.resume_hold, "must be >= 0 s");
        }
        if !(pos(self.lookahead.horizon) && pos(self.lookahead.step)) {
            return bad(
                "lookahead",
                self.lookahead.horizon,
                "horizon and step must be > 0 s",
            );
        }
        let s = &self.stopping;
        if !(pos(s.max_deceleration) && nonneg(s.task_acceleration) && nonneg(s.brake_delay)) {
            return bad(
                "stopping.max_deceleration",
                s.max_deceleration,
                "deceleration must be > 0, acceleration and brake delay >= 0",
            );
        }
        let p = &self.ssm;
        for (name, v) in [
            ("ssm.unknown_speed", p.unknown_speed),
            ("ssm.speed_margin", p.speed_margin),
            ("ssm.intrusion", p.intrusion),
            ("ssm.sensing_uncertainty", p.sensing_uncertainty),
            ("ssm.robot_uncertainty", p.robot_uncertainty),
            ("ssm.slow_band", p.slow_band),
            ("ssm.processing_latency", p.processing_latency),
            ("ssm.frame_latency", p.frame_latency),
            ("ssm.command_latency", p.command_latency),
        ] {
            if !nonneg(v) {
                return bad(name, v, "must be a finite number >= 0");
            }
        }
        if !(p.min_scale > 0.0 && p.min_scale <= 1.0) {
            return bad("ssm.min_scale", p.min_scale, "must be in (0, 1]");
        }
        Ok(())
    }
}

/// What the host should do now.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Target speed scale of the path, [0, 1]; the executor ramps to it within the stopping
    /// model's rate.
    pub speed_scale: f64,
    /// Whether this is a stop (the target is 0 because of a hazard or a fault).
    pub stop: bool,
    /// A new path to follow from here, from the planner.
    pub new_path: Option<NewPath>,
}

/// A path from the planner for the host to follow.
#[derive(Debug, Clone, PartialEq)]
pub struct NewPath {
    /// Joint configurations, the robot's joints at the request first.
    pub waypoints: Vec<Vec<f64>>,
    /// Whether it ends at the task's target and the task continues from there (a detour);
    /// false for a retreat, after which the robot holds and reports [`Motion::parked`].
    pub rejoin: bool,
}

/// Where the robot will be: what the host tells the controller at each tick.
#[derive(Debug, Clone, Copy)]
pub struct Motion<'a> {
    /// The executor's current speed scale.
    pub speed_scale: f64,
    /// The path ahead at full speed: `(seconds ahead, joints)`, the first at 0 (now).
    pub preview: &'a [(f64, Vec<f64>)],
    /// Whether the task has ended.
    pub task_done: bool,
    /// The task waypoint the robot heads for (the planner's goal), if any.
    pub goal: Option<&'a [f64]>,
    /// The task waypoint the robot came from (a retreat candidate), if any.
    pub previous: Option<&'a [f64]>,
    /// Whether the robot holds at the end of a retreat, off the task's path.
    pub parked: bool,
}

/// The controller's view after a tick.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ControlReport {
    /// Time of the tick.
    pub t: f64,
    /// State after the tick.
    pub state: Option<State>,
    /// Measured separation: the nearest obstacle point to the robot, metres.
    pub min_distance: Option<f64>,
    /// The robot body nearest to it.
    pub link: Option<String>,
    /// The obstacle point.
    pub point: Option<[f64; 3]>,
    /// `S_p` of the nearest obstacle at the highest speed scale the robot can reach by the next
    /// tick (the current one plus one control period of acceleration), with its terms.
    pub separation: Option<Separation>,
    /// The speed scale the slow-down band allows.
    pub band_scale: f64,
    /// The commanded speed scale.
    pub speed_scale: f64,
    /// Fused obstacles.
    pub obstacles: usize,
    /// The robot's fastest point speed at full scale over the preview, m/s.
    pub robot_speed_full: f64,
    /// The active input fault, if any.
    pub fault: Option<Reason>,
    /// Seconds the path has been clear (and the inputs good).
    pub clear_for: f64,
    /// Time ahead of a predicted collision.
    pub predicted_in: Option<f64>,
    /// The robot's fastest point speed at full scale now (the first preview step), m/s.
    pub robot_speed_now_full: f64,
    /// The speed at which the robot, at full scale, closes on the nearest obstacle point
    /// (the rate at which the measured separation falls along the first preview step), m/s;
    /// negative when it moves away.
    pub approach_speed_full: Option<f64>,
    /// Seconds since the oldest of the cameras' last good frames was captured (the age of
    /// the data the decision rests on); `None` before every camera has delivered one.
    pub frame_age: Option<f64>,
    /// When the nearest obstacle (by its track id) was first seen by the controller.
    pub visible_since: Option<f64>,
}

/// One state change, as the event log writes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StateChange {
    /// Time of the tick (written rounded to the nanosecond).
    #[serde(serialize_with = "crate::host::events::serialize_time")]
    pub t: f64,
    /// From.
    pub from: State,
    /// To.
    pub to: State,
    /// Why.
    pub reason: Reason,
    /// Measured separation (nearest obstacle point), metres.
    pub min_distance: Option<f64>,
    /// Robot body nearest to it.
    pub link: Option<String>,
    /// The obstacle point (world frame; for a predicted collision the predicted obstacle's).
    pub obstacle_point: Option<[f64; 3]>,
    /// The robot's speed scale at the time.
    pub speed_scale: f64,
    /// `S_p` and its terms for the nearest obstacle.
    pub separation: Option<Separation>,
    /// The camera of an input fault.
    pub camera: Option<String>,
}

#[derive(Debug, Clone, Default)]
struct CameraData {
    name: String,
    points: Vec<[f32; 3]>,
    /// Cluster index of each point (u32::MAX: none).
    cluster_of: Vec<u32>,
    clusters: Vec<Cluster>,
    distances: Vec<f64>,
    pixels: usize,
    /// Capture stamp of the last good frame.
    stamp: Option<f64>,
}

/// Wall-clock pipeline time (kept out of the deterministic log).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PipelineTiming {
    /// Frames processed.
    pub frames: u64,
    /// Sum of the stage times, seconds.
    pub total: StageTimes,
    /// Slowest frame, seconds.
    pub worst: f64,
}

/// Most frames `Waiting` lets pass between planner calls (a power of two; 8 frames is 0.27 s
/// at 30 Hz).
pub const MAX_RETRY_FRAMES: u64 = 8;

/// Joint states kept for delayed frames, at most.
const JOINT_HISTORY: usize = 256;
/// How far back joint states are kept for delayed frames, seconds.
const JOINT_HISTORY_SPAN: f64 = 1.0;

/// The reactive controller (see the module docs).
pub struct Reactor {
    config: ReactorConfig,
    pipeline: Pipeline,
    robot: RobotShapes,
    cameras: Vec<CameraData>,
    tracker: Tracker,
    watchdog: Watchdog,
    replanner: Box<dyn Replanner>,
    state: State,
    joints: Vec<f64>,
    joint_time: Option<f64>,
    /// Recent joint states (time, joints), oldest first: a frame is filtered with the robot
    /// where it was when the frame was captured, not where it is when the frame arrives.
    joint_history: std::collections::VecDeque<(f64, Vec<f64>)>,
    /// The joints of the frame being filtered (reused).
    frame_joints: Vec<f64>,
    last_tick: Option<f64>,
    clear_for: f64,
    target: f64,
    obstacles: Vec<Obstacle>,
    corners: Vec<Point3<f64>>,
    corners_prev: Vec<Point3<f64>>,
    report: ControlReport,
    transitions: Vec<StateChange>,
    timing: PipelineTiming,
    pending_path: Option<NewPath>,
    /// Seconds the robot's surroundings have been clear (for a planner that plans around).
    near_clear_for: f64,
    /// Frames since the last planner call.
    frames_since_plan: u64,
    /// Planner calls in a row that found no path (the `Waiting` back-off).
    no_path_streak: u32,
    /// The look-ahead's obstacles this tick: on their tracked course, and able to go in any
    /// direction (reused buffers).
    course_boxes: Vec<InflatedBox>,
    worst_boxes: Vec<InflatedBox>,
    /// Scratch of the retreat's per-step check: what each obstacle's distance must stay above.
    floors: Vec<f64>,
    /// `S_p` at rest of each obstacle this tick (reused buffer).
    rest_separation: Vec<f64>,
    /// An evasion is under way: `Some(measured distance when it began)`.
    evading: Option<f64>,
    /// The next Replanning asks for a retreat.
    evade_request: bool,
    /// `(obstacle id, first seen)` of the obstacles present (for the safety log).
    first_seen: Vec<(u64, f64)>,
    /// When the robot, idle, first had every camera seen.
    ready_since: Option<f64>,
}

impl std::fmt::Debug for Reactor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reactor")
            .field("state", &self.state)
            .field("cameras", &self.cameras.len())
            .finish_non_exhaustive()
    }
}

impl Reactor {
    /// A controller for `model` at `base`, with an optional tool `(link name, shape, name)`.
    pub fn new(
        model: RobotModel,
        base: Pose,
        tool: Option<(&str, CollisionShape, String)>,
        config: ReactorConfig,
    ) -> Result<Self> {
        config.check()?;
        let mut pipeline_config = config.pipeline;
        pipeline_config.detection.clearance = config.clearance;
        pipeline_config.detection.horizon = pipeline_config.detection.horizon.max(config.clearance);
        let mut pipeline = Pipeline::new(model.clone(), base, pipeline_config)?;
        let tool = match tool {
            Some((link, shape, name)) => {
                let li = model.link_index(link).ok_or_else(|| {
                    AppError::Request(format!("tool link '{link}': the robot has no such link"))
                })?;
                pipeline
                    .robot_filter_mut()
                    .attach(&model, li, shape.clone())?;
                Some((li, shape, name))
            }
            None => None,
        };
        let joints = model.home_positions();
        pipeline.set_joint_positions(&joints)?;
        let robot = RobotShapes::new(model, base, tool)?;
        Ok(Self {
            tracker: Tracker::new(config.tracking, 0),
            watchdog: Watchdog::new(config.watchdog),
            replanner: Box::new(ResumeOriginalPath),
            config,
            pipeline,
            robot,
            cameras: Vec::new(),
            state: State::Idle,
            joints,
            joint_time: None,
            joint_history: std::collections::VecDeque::new(),
            frame_joints: Vec::new(),
            last_tick: None,
            clear_for: 0.0,
            target: 0.0,
            obstacles: Vec::new(),
            corners: Vec::new(),
            corners_prev: Vec::new(),
            report: ControlReport::default(),
            transitions: Vec::new(),
            timing: PipelineTiming::default(),
            pending_path: None,
            near_clear_for: 0.0,
            frames_since_plan: 0,
            no_path_streak: 0,
            rest_separation: Vec::new(),
            course_boxes: Vec::new(),
            worst_boxes: Vec::new(),
            floors: Vec::new(),
            evading: None,
            evade_request: false,
            first_seen: Vec::new(),
            ready_since: None,
        })
    }

    /// Whether an obstacle, its box moved along its tracked velocity for up to the evasion
    /// horizon, comes within the evasion clearance of a moving part of the robot as placed now, and closer than it is
    /// now: stopping alone would not avoid it.
    /// Frames `Waiting` lets pass before it asks the planner again: 1 after the first
    /// failure, doubling with each failure in a row up to [`MAX_RETRY_FRAMES`], so a blocked
    /// robot does not search on every frame (the planner's time is the host's CPU), yet
    /// notices a freed path within a few frames.
    fn retry_frames(&self) -> u64 {
        1u64 << self
            .no_path_streak
            .saturating_sub(1)
            .min(MAX_RETRY_FRAMES.ilog2())
    }

    fn threat(&self) -> bool {
        let cfg = &self.config;
        if cfg.evade_horizon <= 0.0 {
            return false;
        }
        let step = 0.1f64;
        let n = (cfg.evade_horizon / step).ceil() as usize;
        for o in &self.obstacles {
            let Some(speed) = o.speed else { continue };
            if speed < cfg.evade_min_speed {
                continue;
            }
            let now = self.robot.box_distance_moving(&o.min, &o.max).0;
            for k in 1..=n {
                let dt = (k as f64 * step).min(cfg.evade_horizon);
                let shift = o.velocity * dt;
                let min = [o.min[0] + shift.x, o.min[1] + shift.y, o.min[2] + shift.z];
                let max = [o.max[0] + shift.x, o.max[1] + shift.y, o.max[2] + shift.z];
                let d = self.robot.box_distance_moving(&min, &max).0;
                if d < cfg.evade_clearance && d < now - 0.01 {
                    return true;
                }
            }
        }
        false
    }

    /// Whether an obstacle would overtake the retreat under way: at some configuration of
    /// `preview` (time ahead, joints) the robot comes closer to an obstacle's box, moved
    /// along its tracked velocity to that time, than the evasion clearance (or, from one
    /// already inside it, than its distance now). Obstacles of unknown speed count where they
    /// are. Leaves the robot's shapes at the current joints.
    fn retreat_overtaken(&mut self, preview: &[(f64, Vec<f64>)]) -> Result<bool> {
        let clearance = self.config.evade_clearance;
        self.robot.place(&self.joints)?;
        self.floors.clear();
        for o in &self.obstacles {
            let now = self.robot.box_distance_moving(&o.min, &o.max).0;
            self.floors.push(now.min(clearance) - 1e-3);
        }
        let mut overtaken = false;
        'preview: for (ahead, q) in preview {
            if *ahead <= 0.0 {
                continue;
            }
            self.robot.place(q)?;
            for (o, floor) in self.obstacles.iter().zip(&self.floors) {
                let v = if o.speed.is_some() {
                    o.velocity * *ahead
                } else {
                    Vector3::zeros()
                };
                let min = [o.min[0] + v.x, o.min[1] + v.y, o.min[2] + v.z];
                let max = [o.max[0] + v.x, o.max[1] + v.y, o.max[2] + v.z];
                if self.robot.box_distance_moving(&min, &max).0 < *floor {
                    overtaken = true;
                    break 'preview;
                }
            }
        }
        self.robot.place(&self.joints)?;
        Ok(overtaken)
    }

    /// The farthest distance from `eye` to the robot's geometry (links and tool, their boxes'
    /// corners) over the joint configurations `qs`, metres: the working range a camera at
    /// `eye` needs to see the robot's surroundings.
    pub fn farthest_robot_point(&mut self, eye: Point3<f64>, qs: &[Vec<f64>]) -> Result<f64> {
        let mut far = 0.0f64;
        for q in qs {
            self.robot.place(q)?;
            self.robot.corner_points(&mut self.corners);
            for c in &self.corners {
                far = far.max((c - eye).norm());
            }
        }
        self.robot.place(&self.joints)?;
        Ok(far)
    }

    /// Sets the robot filter's padding, metres (the host widens it by the cameras'
    /// calibration error); `Z_r`, which counts the padding, follows.
    pub fn set_robot_padding(&mut self, padding: f64) -> Result<()> {
        self.pipeline.robot_filter_mut().set_padding(padding)?;
        self.config.pipeline.robot_filter.padding = padding;
        let joints = self.joints.clone();
        self.pipeline.set_joint_positions(&joints)?;
        Ok(())
    }

    /// A camera's static filter configuration, as the host set its tolerances.
    pub fn static_config(
        &self,
        camera: usize,
    ) -> Result<reflex_core::filtering::StaticFilterConfig> {
        Ok(*self.pipeline.static_config(camera)?)
    }

    /// Sets a camera's static filter tolerances, pixel and 3D (the host widens them for a
    /// camera noisier than the default Kinect model).
    pub fn set_static_tolerance(
        &mut self,
        camera: usize,
        tolerance: reflex_core::filtering::DepthNoiseModel,
        radius: f32,
    ) -> Result<()> {
        self.pipeline
            .set_static_tolerance(camera, tolerance, radius)?;
        Ok(())
    }

    /// Sets `Z_d` (the host raises it to what the cameras' noise models give).
    pub fn set_sensing_uncertainty(&mut self, z_d: f64) {
        if z_d.is_finite() && z_d >= 0.0 {
            self.config.ssm.sensing_uncertainty = z_d;
        }
    }

    /// Replaces the planner (the default resumes the original path).
    pub fn set_replanner(&mut self, replanner: Box<dyn Replanner>) {
        self.replanner = replanner;
    }

    /// Wall-clock statistics of the replanner's planner calls, if it keeps them.
    pub fn replan_stats(&self) -> Option<ReplanStats> {
        self.replanner.stats()
    }

    /// The parameters.
    pub fn config(&self) -> &ReactorConfig {
        &self.config
    }

    /// The state now.
    pub fn state(&self) -> State {
        self.state
    }

    /// The report of the last tick.
    pub fn report(&self) -> &ControlReport {
        &self.report
    }

    /// Wall-clock pipeline time so far (not deterministic; never logged).
    pub fn timing(&self) -> PipelineTiming {
        self.timing
    }

    /// The fused obstacles of the last tick.
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Obstacle points of a camera's last good frame.
    pub fn obstacle_points(&self, camera: usize) -> &[[f32; 3]] {
        self.cameras
            .get(camera)
            .map_or(&[], |c| c.points.as_slice())
    }

    /// Takes the state changes since the last call.
    pub fn drain_transitions(&mut self) -> Vec<StateChange> {
        std::mem::take(&mut self.transitions)
    }

    /// Adds the camera `name` (as state changes name it) at `camera_to_world` delivering
    /// `rate_hz` frames per second.
    pub fn add_camera(
        &mut self,
        name: &str,
        model: CameraModel,
        camera_to_world: Pose,
        rate_hz: f64,
    ) -> Result<usize> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(AppError::Request(format!(
                "camera rate must be a positive number of Hz, got {rate_hz}"
            )));
        }
        let pixels = model.width() as usize * model.height() as usize;
        let id = self.pipeline.add_camera(model, camera_to_world)?;
        self.watchdog.add_camera(rate_hz, pixels);
        self.tracker.add_camera();
        self.cameras.push(CameraData {
            name: name.to_string(),
            pixels,
            ..Default::default()
        });
        Ok(id)
    }

    fn camera(&self, camera: usize) -> Result<&CameraData> {
        self.cameras.get(camera).ok_or_else(|| {
            AppError::Request(format!(
                "camera {camera}: the controller has {} camera(s)",
                self.cameras.len()
            ))
        })
    }

    /// Sets a camera's static baseline from frames of the cell without intruders, taken at
    /// joint state `joints`.
    pub fn set_baseline(&mut self, camera: usize, frames: &[&[f32]], joints: &[f64]) -> Result<()> {
        self.baseline_view(camera, frames, joints, false)
    }

    /// Adds a view to a camera's static baseline: frames of the cell without intruders taken
    /// at another joint state `joints`; it fills the pixels the robot hid (or stood beside)
    /// in the views before.
    pub fn add_baseline_view(
        &mut self,
        camera: usize,
        frames: &[&[f32]],
        joints: &[f64],
    ) -> Result<()> {
        self.baseline_view(camera, frames, joints, true)
    }

    /// Whether a camera has a static baseline.
    pub fn has_baseline(&self, camera: usize) -> Result<bool> {
        self.camera(camera)?;
        Ok(self.pipeline.baseline_views(camera)? > 0)
    }

    fn baseline_view(
        &mut self,
        camera: usize,
        frames: &[&[f32]],
        joints: &[f64],
        add: bool,
    ) -> Result<()> {
        let pixels = self.camera(camera)?.pixels;
        if let Some(f) = frames.iter().find(|f| f.len() != pixels) {
            return Err(AppError::WrongLength(format!(
                "baseline frame of camera {camera} has {} values, the camera has {pixels} pixels",
                f.len()
            )));
        }
        if add && !self.has_baseline(camera)? {
            return Err(AppError::Request(format!(
                "baseline view of camera {camera}: the camera has no baseline yet; set one \
                 first (set_baseline), then add views at other poses"
            )));
        }
        self.pipeline.set_joint_positions(joints)?;
        let captured = if add {
            self.pipeline.add_baseline_view(camera, frames)
        } else {
            self.pipeline.capture_baseline(camera, frames)
        };
        // The robot goes back to its joints whether or not the capture worked.
        self.pipeline.set_joint_positions(&self.joints)?;
        captured?;
        let valid = frames
            .iter()
            .map(|f| f.iter().filter(|d| d.is_finite() && **d > 0.0).count())
            .max()
            .unwrap_or(0);
        if add {
            self.watchdog.raise_baseline_valid(camera, valid);
        } else {
            self.watchdog.set_baseline_valid(camera, valid);
        }
        Ok(())
    }

    /// The robot's joint state at time `t` (checked: length, finite, limits).
    pub fn joint_state(&mut self, t: f64, q: &[f64]) -> Result<()> {
        if !t.is_finite() {
            return Err(AppError::Request(format!(
                "joint state time {t} is not finite"
            )));
        }
        self.pipeline.set_joint_positions(q)?;
        self.joints.clear();
        self.joints.extend_from_slice(q);
        self.joint_time = Some(t);
        self.watchdog.joints(t);
        // Keep a second of joint states (at least the newest) for delayed frames.
        let mut slot = match self.joint_history.len() {
            n if n >= JOINT_HISTORY => self.joint_history.pop_front().map(|(_, v)| v),
            _ => None,
        }
        .unwrap_or_default();
        slot.clear();
        slot.extend_from_slice(q);
        self.joint_history.push_back((t, slot));
        while self.joint_history.len() > 1
            && self
                .joint_history
                .front()
                .is_some_and(|(t0, _)| *t0 < t - JOINT_HISTORY_SPAN)
        {
            self.joint_history.pop_front();
        }
        Ok(())
    }

    /// A depth frame of `camera` (metres, row-major) with its timestamp `stamp`, arriving at
    /// `now`. `Ok(Err(reason))`: the watchdog rejected it (a fault until a good frame comes).
    pub fn frame(
        &mut self,
        camera: usize,
        now: f64,
        stamp: f64,
        depth: &[f32],
    ) -> Result<std::result::Result<FrameReport, Reason>> {
        self.camera(camera)?;
        if let Err(reason) = self.watchdog.frame(camera, now, stamp, depth) {
            self.tracker.clear_camera(camera);
            let c = &mut self.cameras[camera];
            c.points.clear();
            c.cluster_of.clear();
            c.clusters.clear();
            return Ok(Err(reason));
        }
        // The robot filter places the robot where it was at the frame's capture (joints
        // interpolated at the stamp), so a delayed frame's robot points are the robot's; then
        // back to the newest joints.
        let delayed = self.joints_at(stamp);
        if delayed {
            self.pipeline.set_joint_positions(&self.frame_joints)?;
        }
        let report = self.pipeline.process(camera, depth);
        if delayed {
            self.pipeline.set_joint_positions(&self.joints)?;
        }
        let report = report?;
        self.timing.frames += 1;
        let t = &mut self.timing.total;
        t.generate += report.times.generate;
        t.robot_filter += report.times.robot_filter;
        t.static_filter += report.times.static_filter;
        t.clusters += report.times.clusters;
        t.detect += report.times.detect;
        self.timing.worst = self.timing.worst.max(report.times.total());
        let c = &mut self.cameras[camera];
        c.points.clear();
        c.points
            .extend_from_slice(&self.pipeline.obstacle_points().points);
        c.clusters.clear();
        c.clusters
            .extend_from_slice(self.pipeline.obstacle_clusters());
        c.cluster_of.clear();
        for p in &c.points {
            let k = c.clusters.iter().position(|cl| {
                (0..3).all(|a| p[a] >= cl.min[a] - 1e-4 && p[a] <= cl.max[a] + 1e-4)
            });
            c.cluster_of.push(k.map_or(u32::MAX, |k| k as u32));
        }
        c.stamp = Some(stamp);
        self.tracker.update(camera, stamp, &c.clusters);
        self.frames_since_plan += 1;
        Ok(Ok(report))
    }

    /// Refuses `camera`'s latest frame after the fact, arriving at `now` (see
    /// [`Watchdog::reject`]): its obstacles are dropped and the camera is in fault until its
    /// next good frame.
    pub fn reject_frame(&mut self, camera: usize, now: f64, reason: Reason) -> Result<()> {
        self.camera(camera)?;
        self.watchdog.reject(camera, now, reason);
        self.tracker.clear_camera(camera);
        let c = &mut self.cameras[camera];
        c.points.clear();
        c.cluster_of.clear();
        c.clusters.clear();
        Ok(())
    }

    /// Into `frame_joints`: the joints at time `stamp`, interpolated between the joint
    /// states around it (the oldest kept before them); `false` when the newest joint state is
    /// not older than `stamp` (the newest joints are the frame's).
    fn joints_at(&mut self, stamp: f64) -> bool {
        let Some((newest, _)) = self.joint_history.back() else {
            return false;
        };
        if *newest <= stamp + 1e-9 {
            return false;
        }
        let k = self
            .joint_history
            .partition_point(|(t, _)| *t <= stamp + 1e-9);
        self.frame_joints.clear();
        if k == 0 {
            let (_, q) = &self.joint_history[0];
            self.frame_joints.extend_from_slice(q);
        } else {
            let (t0, q0) = &self.joint_history[k - 1];
            let (t1, q1) = &self.joint_history[k];
            let f = if t1 > t0 {
                ((stamp - t0) / (t1 - t0)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            self.frame_joints
                .extend(q0.iter().zip(q1).map(|(a, b)| a + (b - a) * f));
        }
        true
    }

    /// One control step at time `t`: judge inputs and obstacles, step the state machine, and
    /// return the command.
    pub fn tick(&mut self, t: f64, motion: Motion<'_>) -> Result<Decision> {
        if !t.is_finite() {
            return Err(AppError::Request(format!("tick time {t} is not finite")));
        }
        let cfg = self.config;
        let dt = self
            .last_tick
            .map_or(cfg.control_period, |l| (t - l).max(0.0));
        self.last_tick = Some(t);
        let scale_now = motion.speed_scale.clamp(0.0, 1.0);

        // 1. Inputs.
        let fault: Option<Fault> = self.watchdog.check(t);

        // 2. The robot's speed at full scale over the preview.
        let mut v_full: f64 = 0.0;
        let mut v_now_full: f64 = 0.0;
        let mut prev_t = None;
        for (k, (ahead, q)) in motion.preview.iter().enumerate() {
            self.robot.place(q)?;
            std::mem::swap(&mut self.corners, &mut self.corners_prev);
            self.robot.corner_points(&mut self.corners);
            if let Some(pt) = prev_t {
                let step: f64 = ahead - pt;
                if step > 1e-9 {
                    for (a, b) in self.corners.iter().zip(&self.corners_prev) {
                        let v = (a - b).norm() / step;
                        v_full = v_full.max(v);
                        if k == 1 {
                            v_now_full = v_now_full.max(v);
                        }
                    }
                }
            }
            prev_t = Some(*ahead);
        }

        // 3. Obstacles and their measured distances (robot at its joints now).
        self.tracker.obstacles(t, &mut self.obstacles);
        let obstacles = &self.obstacles;
        self.first_seen
            .retain(|(id, _)| obstacles.iter().any(|o| o.id == *id));
        for o in obstacles {
            if !self.first_seen.iter().any(|(id, _)| *id == o.id) {
                self.first_seen.push((o.id, t));
            }
        }
        self.robot.place(&self.joints)?;
        let cap = cfg.distance_cap;
        for c in &mut self.cameras {
            let _ = self.robot.closest(&c.points, cap, &mut c.distances);
        }
        let frame_period = self.watchdog.slowest_period();
        // `S_p` for the highest speed scale the robot can reach before the next tick (it may
        // be accelerating): what a stop decision has to cover, and what the safety log holds.
        let scale_reach = {
            let rate = cfg.stopping.scale_rate();
            if rate.is_finite() {
                (scale_now + rate * cfg.control_period).min(1.0)
            } else {
                1.0
            }
        };
        let ssm_in = |speed: Option<f64>, scale: f64| SsmInputs {
            obstacle_speed: speed,
            robot_speed_full: v_full,
            speed_scale: scale,
            frame_period,
            control_period: cfg.control_period,
            robot_padding: cfg.pipeline.robot_filter.padding,
        };
        let mut hazard: Option<Reason> = None;
        let mut path_clear = true;
        let mut near_clear = true;
        let mut band = 1.0f64;
        let mut nearest: Option<(f64, usize, Point3<f64>, Separation)> = None;
        let mut nearest_id: Option<u64> = None;
        self.course_boxes.clear();
        self.worst_boxes.clear();
        self.rest_separation.clear();
        for o in &self.obstacles {
            let mut best: Option<(f64, usize, Point3<f64>)> = None;
            for &(cam, cl) in &o.members {
                let c = &self.cameras[cam];
                for (k, p) in c.points.iter().enumerate() {
                    if c.cluster_of[k] as usize != cl {
                        continue;
                    }
                    let d = c.distances[k];
                    if best.is_none_or(|b| d < b.0) {
                        let body = self.robot.point_distance(*p, cap).1;
                        best = Some((d, body, Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)));
                    }
                }
            }
            let sep_now =
                ssm::protective_distance(&cfg.ssm, &cfg.stopping, &ssm_in(o.speed, scale_reach));
            let sep_full = ssm::protective_distance(&cfg.ssm, &cfg.stopping, &ssm_in(o.speed, 1.0));
            let sep_rest = ssm::protective_distance(&cfg.ssm, &cfg.stopping, &ssm_in(o.speed, 0.0));
            self.rest_separation.push(sep_rest.s_p);
            let worst = InflatedBox::unknown(o.min, o.max, sep_full.obstacle_speed);
            self.worst_boxes.push(worst);
            self.course_boxes.push(if sep_full.speed_known {
                let v = o.velocity;
                InflatedBox::tracked(o.min, o.max, [v.x, v.y, v.z], cfg.ssm.speed_margin)
            } else {
                worst
            });
            let Some((d, body, point)) = best else {
                continue;
            };
            if d < cfg.clearance {
                hazard = Some(Reason::NearMiss);
            } else if d < cfg.clearance + sep_now.s_p && hazard.is_none() {
                hazard = Some(Reason::ProtectiveDistance);
            }
            if d < cfg.clearance + sep_full.s_p {
                path_clear = false;
            }
            if d < cfg.clearance + sep_rest.s_p {
                near_clear = false;
            }
            band = band.min(ssm::band_scale(
                &cfg.ssm,
                cfg.clearance,
                d,
                sep_rest.s_p,
                sep_full.s_p,
            ));
            if nearest.is_none_or(|n| d < n.0) {
                nearest = Some((d, body, point, sep_now));
                nearest_id = Some(o.id);
            }
        }
        // 3b. For the safety log: how fast the robot closes on the nearest obstacle point
        // at full scale (along the first preview step).
        let approach_full = match (nearest, motion.preview) {
            (Some((_, _, p, _)), [(t0, q0), (t1, q1), ..]) if t1 - t0 > 1e-9 => {
                let pf = [p.x as f32, p.y as f32, p.z as f32];
                self.robot.place(q0)?;
                let d0 = self.robot.point_distance(pf, cap).0;
                self.robot.place(q1)?;
                let d1 = self.robot.point_distance(pf, cap).0;
                Some((d0 - d1) / (t1 - t0))
            }
            (Some(_), _) => Some(0.0),
            _ => None,
        };
        let visible_since = nearest_id.and_then(|id| {
            self.first_seen
                .iter()
                .find(|(i, _)| *i == id)
                .map(|(_, since)| *since)
        });
        let frame_age =
            if !self.cameras.is_empty() && self.cameras.iter().all(|c| c.stamp.is_some()) {
                self.cameras
                    .iter()
                    .filter_map(|c| c.stamp)
                    .map(|s| t - s)
                    .reduce(f64::max)
            } else {
                None
            };
        // 4. Look-ahead. A robot under way (executing or slowed) stops for the obstacles on
        // course to meet its path; one at rest, braking or ramping up from rest moves only if
        // no obstacle could reach its path in any direction (an obstacle that turns back
        // would otherwise meet a robot that has just started).
        let boxes = if matches!(self.state, State::Executing | State::Slowed) {
            &self.course_boxes
        } else {
            &self.worst_boxes
        };
        let prediction: Option<Prediction> =
            lookahead::check(&mut self.robot, motion.preview, boxes, cfg.clearance)?;
        if prediction.is_some() {
            path_clear = false;
            if hazard.is_none() {
                hazard = Some(Reason::CollisionPredicted);
            }
        }
        if band <= cfg.ssm.min_scale && hazard.is_none() {
            hazard = Some(Reason::ProtectiveDistance);
        }
        if fault.is_some() {
            path_clear = false;
            near_clear = false;
        }
        let halted = scale_now <= 1e-9;
        // 4b. Evasion: would an obstacle reach the standing robot?
        let threat = if halted && matches!(self.state, State::Stopped | State::Waiting) {
            self.robot.place(&self.joints)?;
            self.threat()
        } else {
            false
        };
        if threat {
            near_clear = false;
        }
        self.clear_for = if path_clear { self.clear_for + dt } else { 0.0 };
        self.near_clear_for = if near_clear {
            self.near_clear_for + dt
        } else {
            0.0
        };
        let plans_around = self.replanner.plans_around();
        let held = if plans_around && matches!(self.state, State::Stopped | State::Waiting) {
            self.near_clear_for + 1e-9 >= cfg.resume_hold
                && (self.state == State::Stopped || self.frames_since_plan >= self.retry_frames())
        } else {
            self.clear_for + 1e-9 >= cfg.resume_hold
        };
        // While a retreat is under way, stopping cannot help (the obstacle comes on): only a
        // retreat that loses ground stops the robot, or one that closes on the nearest
        // obstacle inside clearance + S_p (speed and separation monitoring holds during a
        // retreat too: inside S_p it may only move away).
        // Nor may a retreat go on that an obstacle would overtake (the test it was taken on,
        // over the look-ahead with what is tracked now: another obstacle may have come, or
        // this one turned).
        let overtaken = self.evading.is_some()
            && !hazard.is_some_and(Reason::is_fault)
            && !cfg.retreat_ignores_ssm
            && self.retreat_overtaken(motion.preview)?;
        if let (Some(start), Some(h)) = (self.evading, hazard)
            && !h.is_fault()
        {
            let losing = nearest.is_some_and(|n| n.0 < start.min(cfg.evade_clearance) - 0.02);
            let closing_inside = !cfg.retreat_ignores_ssm
                && nearest.is_some_and(|n| n.0 < cfg.clearance + n.3.s_p)
                && approach_full.is_some_and(|v| v > ssm::SPEED_EPSILON);
            if !(losing || closing_inside || overtaken) {
                hazard = None;
            }
        } else if overtaken {
            hazard = Some(Reason::CollisionPredicted);
        }
        // Nor does slowing a retreat down.
        if self.evading.is_some() {
            band = 1.0;
        }
        if motion.parked && self.state.moves() {
            hazard = Some(Reason::RetreatEnded);
        }

        // 5. The state machine: the highest-priority input that applies.
        let state = self.state;
        let mut step: Option<(Input, Reason)> = None;
        if let Some(f) = fault {
            let started_long_ago = self.joint_time.is_some_and(|_| t >= cfg.start_timeout);
            if state != State::Idle || self.watchdog.all_cameras_seen() || started_long_ago {
                step = Some((Input::Fault, f.reason));
            }
        } else if state == State::Fault {
            if held && halted {
                step = Some((Input::Recovered, Reason::InputsRecovered));
            }
        } else if let Some(h) = hazard.filter(|_| {
            transition(state, Input::Hazard).is_some()
                && !(plans_around && state == State::Replanning)
        }) {
            step = Some((Input::Hazard, h));
        } else if motion.task_done && transition(state, Input::TaskDone).is_some() {
            step = Some((Input::TaskDone, Reason::TaskComplete));
        } else if state == State::Stopping && halted {
            step = Some((Input::Halted, Reason::Halted));
        } else if threat && (state == State::Stopped || self.frames_since_plan > 0) {
            self.evade_request = true;
            step = Some((Input::Threatened, Reason::ObstacleApproaching));
        } else if matches!(state, State::Stopped | State::Waiting) && held {
            self.evade_request = false;
            step = Some((Input::HoldElapsed, Reason::PathClear));
        } else if state == State::Replanning {
            let request = ReplanRequest {
                t,
                joints: &self.joints,
                obstacles: &self.obstacles,
                points: self.cameras.iter().map(|c| c.points.as_slice()).collect(),
                cluster_of: self
                    .cameras
                    .iter()
                    .map(|c| c.cluster_of.as_slice())
                    .collect(),
                goal: motion.goal,
                previous: motion.previous,
                evade: self.evade_request,
                clearance: cfg.clearance,
                protective_at_rest: &self.rest_separation,
                evade_horizon: cfg.evade_horizon,
                evade_clearance: cfg.evade_clearance,
                follow_lag: {
                    let rate = cfg.stopping.scale_rate();
                    let ramp = if rate.is_finite() { 1.0 / rate } else { 0.0 };
                    0.5 * ramp + cfg.control_period
                },
                robot: &self.robot,
                original_clear: self.clear_for + 1e-9 >= cfg.resume_hold && !motion.parked,
                lookahead: &self.worst_boxes,
                lookahead_params: cfg.lookahead,
            };
            self.frames_since_plan = 0;
            let answer = self.replanner.replan(&request);
            let evade = self.evade_request;
            self.evade_request = false;
            self.no_path_streak = match answer {
                Replan::NoPath => self.no_path_streak.saturating_add(1),
                _ => 0,
            };
            step = Some(match answer {
                Replan::ResumeOriginal => (Input::PlanFound, Reason::PlanFound),
                Replan::NewPath(p) => {
                    self.pending_path = Some(NewPath {
                        waypoints: p,
                        rejoin: true,
                    });
                    (Input::PlanFound, Reason::PlanFound)
                }
                Replan::Retreat(p) => {
                    self.pending_path = Some(NewPath {
                        waypoints: p,
                        rejoin: false,
                    });
                    self.evading = Some(nearest.map_or(f64::INFINITY, |n| n.0));
                    (Input::PlanFound, Reason::PlanFound)
                }
                // Said so in the log: a threatened robot that found no retreat stays stopped.
                Replan::NoPath if evade => (Input::NoPath, Reason::NoRetreat),
                Replan::NoPath => (Input::NoPath, Reason::NoPath),
            });
            if !evade {
                self.evading = None;
            }
        } else if state == State::Resuming && scale_now + 1e-9 >= band.min(1.0) {
            step = Some(if band < 1.0 {
                (Input::Slow, Reason::SlowDown)
            } else {
                (Input::AtSpeed, Reason::AtSpeed)
            });
        } else if state == State::Executing && band < 1.0 {
            step = Some((Input::Slow, Reason::SlowDown));
        } else if state == State::Slowed && band >= 1.0 {
            step = Some((Input::Clear, Reason::SpeedRestored));
        } else if state == State::Idle && self.watchdog.all_cameras_seen() {
            // Start once every obstacle in view has a tracked speed and the path ahead is
            // clear: an obstacle of unknown speed counts as a fast one, and starting beside a
            // box that stands still would stop the robot again at once. A bounded wait: the
            // robot starts after the hold time whatever it sees (and stops if it must).
            let since = *self.ready_since.get_or_insert(t);
            let settled = path_clear && self.obstacles.iter().all(|o| o.speed.is_some());
            if settled || t - since + 1e-9 >= cfg.resume_hold {
                step = Some((Input::Start, Reason::Start));
            }
        }
        if let Some((input, reason)) = step
            && let Some(next) = transition(state, input)
        {
            self.transitions.push(StateChange {
                t,
                from: state,
                to: next,
                reason,
                min_distance: nearest.map(|n| n.0),
                link: nearest
                    .map(|n| self.robot.body_name(n.1).to_string())
                    .or_else(|| prediction.map(|p| self.robot.body_name(p.body).to_string())),
                obstacle_point: nearest
                    .map(|n| [n.2.x, n.2.y, n.2.z])
                    .or_else(|| prediction.map(|p| [p.point.x, p.point.y, p.point.z])),
                speed_scale: scale_now,
                separation: nearest.map(|n| n.3),
                camera: fault
                    .and_then(|f| f.camera)
                    .map(|k| self.cameras[k].name.clone()),
            });
            self.state = next;
            if matches!(next, State::Stopping | State::Stopped | State::Fault) {
                self.evading = None;
            }
            if next == State::Stopping {
                // A new stop: the next search starts without back-off.
                self.no_path_streak = 0;
                // A resume that had to stop again (its new path is not clear after all)
                // waits for the hold time again before the next plan, instead of resuming
                // and stopping on every tick.
                if state == State::Resuming && reason == Reason::CollisionPredicted {
                    self.near_clear_for = 0.0;
                }
            }
        }

        // 6. The command.
        self.target = match self.state {
            State::Executing => 1.0,
            State::Slowed | State::Resuming => band.clamp(cfg.ssm.min_scale, 1.0),
            _ => 0.0,
        };
        let stop = matches!(self.state, State::Stopping | State::Stopped | State::Fault)
            || (self.target == 0.0 && !matches!(self.state, State::Idle | State::Completed));
        self.report = ControlReport {
            t,
            state: Some(self.state),
            min_distance: nearest.map(|n| n.0),
            link: nearest.map(|n| self.robot.body_name(n.1).to_string()),
            point: nearest.map(|n| [n.2.x, n.2.y, n.2.z]),
            separation: nearest.map(|n| n.3),
            band_scale: band,
            speed_scale: self.target,
            obstacles: self.obstacles.len(),
            robot_speed_full: v_full,
            fault: fault.map(|f| f.reason),
            clear_for: self.clear_for,
            predicted_in: prediction.map(|p| p.time_ahead),
            robot_speed_now_full: v_now_full,
            approach_speed_full: approach_full,
            frame_age,
            visible_since,
        };
        Ok(Decision {
            speed_scale: self.target,
            stop,
            new_path: if self.state == State::Resuming {
                self.pending_path.take()
            } else {
                None
            },
        })
    }
}
