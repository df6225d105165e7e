//! Scenario files: one RON file describes a cell (robot, static scene, cameras, obstacles and
//! their flows, the robot's task, safety parameters, simulation settings).
//!
//! Every struct denies unknown fields. Lengths are metres, times seconds, angles radians,
//! except where a field's name ends in `_deg` (degrees). Poses are one of
//! `XyzRpy(xyz: (x, y, z), rpy_deg: (roll, pitch, yaw))` (URDF roll-pitch-yaw, fixed axes),
//! `Matrix([16 numbers, row-major 4x4])` or `LookAt(eye: (..), target: (..), up: (..))` (for
//! cameras: Z towards the target, X down the image).
//!
//! Paths (URDF, package roots, meshes) resolve against the scenario file's folder, then each of
//! its parent folders (so `assets/robots/...` works from `scenarios/`), then the current
//! directory.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{AppError, Result};

fn default_one() -> f64 {
    1.0
}
fn default_true() -> bool {
    true
}
fn default_up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_scale() -> [f64; 3] {
    [1.0, 1.0, 1.0]
}

/// A pose in a scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PoseSpec {
    /// Translation and URDF roll-pitch-yaw in degrees.
    XyzRpy {
        xyz: [f64; 3],
        #[serde(default)]
        rpy_deg: [f64; 3],
    },
    /// A row-major 4x4 homogeneous matrix, 16 numbers (rotation part must be a rotation).
    Matrix(Vec<f64>),
    /// A camera-style look-at: Z from `eye` towards `target`, X down (opposite `up`).
    LookAt {
        eye: [f64; 3],
        target: [f64; 3],
        #[serde(default = "default_up")]
        up: [f64; 3],
    },
}

impl Default for PoseSpec {
    fn default() -> Self {
        PoseSpec::XyzRpy {
            xyz: [0.0; 3],
            rpy_deg: [0.0; 3],
        }
    }
}

/// A solid shape. Boxes are centred on their pose; cylinders run along their pose's Z axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// A box of full size `size` (metres).
    Box { size: [f64; 3] },
    /// A sphere.
    Sphere { radius: f64 },
    /// A cylinder of full `length` along Z.
    Cylinder { radius: f64, length: f64 },
    /// A mesh file (STL, OBJ, DAE), scaled per axis. In the static scene it is used as a
    /// triangle mesh, for obstacles and tools as its convex hull.
    Mesh {
        path: String,
        #[serde(default = "default_scale")]
        scale: [f64; 3],
    },
}

/// A tool attached to a robot link (rendered and measured as part of the robot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToolSpec {
    /// Name of the tool (its label is `tool/NAME`).
    pub name: String,
    /// The link it is fixed to (for example `tool0`).
    pub link: String,
    /// Its shape.
    pub shape: ShapeSpec,
    /// Its pose in the link frame.
    #[serde(default)]
    pub pose: PoseSpec,
}

/// The robot of the cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSpec {
    /// The URDF file.
    pub urdf: String,
    /// Folders searched for `package://` URIs.
    #[serde(default)]
    pub package_roots: Vec<String>,
    /// Pose of the robot's root link in the world.
    #[serde(default)]
    pub base: PoseSpec,
    /// Joint vector at time 0, degrees (revolute joints; prismatic ones take millimetres'
    /// worth of degrees, so use `start_joints` for them). Absent: all zero.
    #[serde(default)]
    pub start_joints_deg: Option<Vec<f64>>,
    /// Joint vector at time 0 in radians or metres (instead of `start_joints_deg`).
    #[serde(default)]
    pub start_joints: Option<Vec<f64>>,
    /// Use triangle meshes instead of convex hulls for mesh links.
    #[serde(default)]
    pub trimesh: bool,
    /// A tool fixed to a link.
    #[serde(default)]
    pub tool: Option<ToolSpec>,
}

/// A body of the static scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticSpec {
    /// Unique name (the label's name).
    pub name: String,
    /// Its shape.
    pub shape: ShapeSpec,
    /// Its pose in the world.
    #[serde(default)]
    pub pose: PoseSpec,
}

/// Which image extent a field of view spans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FovAxisSpec {
    /// The diagonal (the report's Kinect).
    #[default]
    Diagonal,
    /// The width.
    Horizontal,
    /// The height.
    Vertical,
}

/// Intrinsics of a camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CameraModelSpec {
    /// From a field of view: one focal length, principal point at the centre.
    Fov {
        width: u32,
        height: u32,
        fov_deg: f64,
        #[serde(default)]
        fov_axis: FovAxisSpec,
    },
    /// Explicit pinhole intrinsics in pixels.
    Intrinsics {
        width: u32,
        height: u32,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    },
}

/// What depth values measure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum DepthSpec {
    /// Distance along the pixel's ray.
    #[default]
    Radial,
    /// Distance along the optical axis.
    Planar,
}

/// The camera frame's axes in which `pose` is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum FrameSpec {
    /// X down the rows, Y left, Z forward (the report's frame; `LookAt` gives this one).
    #[default]
    Report,
    /// X right, Y down, Z forward (ROS optical frame).
    Optical,
}

fn kinect_sigma_a() -> f64 {
    reflex_core::sensing::KinectNoise::default().sigma_a
}
fn kinect_sigma_b() -> f64 {
    reflex_core::sensing::KinectNoise::default().sigma_b
}
fn kinect_min() -> f64 {
    reflex_core::sensing::KinectNoise::default().min_range
}
fn kinect_max() -> f64 {
    reflex_core::sensing::KinectNoise::default().max_range
}
fn kinect_jump() -> f64 {
    reflex_core::sensing::KinectNoise::default().edge_jump
}
fn kinect_dropout() -> f64 {
    reflex_core::sensing::KinectNoise::default().edge_dropout
}

/// The noise model of a camera.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NoiseSpec {
    /// Exact depth.
    #[default]
    None,
    /// Kinect v2-like: `KinectV2()` for the defaults (see `reflex_core::sensing::KinectNoise`),
    /// or any of the fields to change them.
    KinectV2 {
        #[serde(default = "kinect_sigma_a")]
        sigma_a: f64,
        #[serde(default = "kinect_sigma_b")]
        sigma_b: f64,
        #[serde(default = "kinect_min")]
        min_range: f64,
        #[serde(default = "kinect_max")]
        max_range: f64,
        #[serde(default = "kinect_jump")]
        edge_jump: f64,
        #[serde(default = "kinect_dropout")]
        edge_dropout: f64,
    },
}

/// A depth camera of the cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Unique name.
    pub name: String,
    /// Intrinsics.
    pub model: CameraModelSpec,
    /// Radial or planar depth.
    #[serde(default)]
    pub depth: DepthSpec,
    /// Valid depth range `(min, max)` of the camera model, metres (absent: unlimited; the
    /// noise model may add its own).
    #[serde(default)]
    pub range: Option<(f64, f64)>,
    /// Axes of the camera frame in which `pose` is given.
    #[serde(default)]
    pub frame: FrameSpec,
    /// Camera pose in the world.
    pub pose: PoseSpec,
    /// Frames per second.
    pub rate_hz: f64,
    /// Noise model.
    #[serde(default)]
    pub noise: NoiseSpec,
}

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

/// A named joint-space waypoint of the task.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointSpec {
    /// Name (approach, pick, lift, place, return, ...).
    pub name: String,
    /// Joint vector in degrees (revolute joints), in the order of the model's joint vector.
    #[serde(default)]
    pub joints_deg: Option<Vec<f64>>,
    /// Joint vector in radians or metres (instead of `joints_deg`).
    #[serde(default)]
    pub joints: Option<Vec<f64>>,
}

/// The robot's task: a cycle of joint-space waypoints, executed with synchronized trapezoidal
/// profiles within the URDF velocity limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Waypoints in order; after the last one the cycle goes back to the first.
    pub waypoints: Vec<WaypointSpec>,
    /// Fraction of each joint's URDF velocity limit used (0 to 1].
    #[serde(default = "default_one")]
    pub velocity_scale: f64,
    /// Joint acceleration limit, rad/s^2 (or m/s^2), the same for every joint.
    pub acceleration: f64,
    /// Pause at each waypoint, seconds.
    #[serde(default)]
    pub dwell: f64,
    /// Whether the cycle repeats (otherwise the robot stops at the last waypoint).
    #[serde(default = "default_true")]
    pub repeat: bool,
}

fn default_clearance() -> f64 {
    0.10
}
fn default_padding() -> f64 {
    0.02
}
fn default_filter_radius() -> f64 {
    0.03
}

fn default_hold() -> f64 {
    0.5
}
fn default_unknown_speed() -> f64 {
    1.6
}
fn default_slow_band() -> f64 {
    0.3
}
fn default_sensing() -> f64 {
    0.05
}
fn default_robot_uncertainty() -> f64 {
    0.01
}
fn default_latency() -> f64 {
    0.010
}

/// How the robot stops (its stopping-time and stopping-distance model).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoppingSpec {
    /// Joint deceleration the robot can give, rad/s^2 (absent: twice `task.acceleration`).
    #[serde(default)]
    pub max_deceleration: Option<f64>,
    /// Delay before braking begins, seconds.
    #[serde(default)]
    pub brake_delay: f64,
}

/// Safety parameters of the reactive controller (see `reflex_app::control`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetySpec {
    /// Distance below which an obstacle is a near miss, metres; kept on top of `S_p`.
    #[serde(default = "default_clearance")]
    pub clearance: f64,
    /// Padding of the robot's shapes in the robot filter, metres.
    #[serde(default = "default_padding")]
    pub robot_padding: f64,
    /// Radius of the static-environment filter, metres.
    #[serde(default = "default_filter_radius")]
    pub filter_radius: f64,
    /// The robot's stopping model.
    #[serde(default)]
    pub stopping: StoppingSpec,
    /// The path must be clear this long before the robot resumes, seconds.
    #[serde(default = "default_hold")]
    pub resume_hold: f64,
    /// Look-ahead horizon, seconds.
    #[serde(default = "default_hold")]
    pub lookahead: f64,
    /// Obstacle speed assumed until tracked, m/s (ISO/TS 15066 uses 1.6).
    #[serde(default = "default_unknown_speed")]
    pub unknown_speed: f64,
    /// Slow-down band above the protective distance, metres.
    #[serde(default = "default_slow_band")]
    pub slow_band: f64,
    /// `C`, intrusion distance, metres.
    #[serde(default)]
    pub intrusion: f64,
    /// `Z_d`, sensing uncertainty, metres.
    #[serde(default = "default_sensing")]
    pub sensing_uncertainty: f64,
    /// `Z_r`, robot position uncertainty, metres (the robot padding is added).
    #[serde(default = "default_robot_uncertainty")]
    pub robot_uncertainty: f64,
    /// Modelled processing latency per frame (part of the reaction time), seconds.
    #[serde(default = "default_latency")]
    pub processing_latency: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            clearance: default_clearance(),
            robot_padding: default_padding(),
            filter_radius: default_filter_radius(),
            stopping: StoppingSpec::default(),
            resume_hold: default_hold(),
            lookahead: default_hold(),
            unknown_speed: default_unknown_speed(),
            slow_band: default_slow_band(),
            intrusion: 0.0,
            sensing_uncertainty: default_sensing(),
            robot_uncertainty: default_robot_uncertainty(),
            processing_latency: default_latency(),
        }
    }
}

/// An injected input fault of a camera, active from `from` to `to` seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum FaultSpec {
    /// The camera delivers no frame.
    CameraDropout { camera: String, from: f64, to: f64 },
    /// The camera delivers its last frame again, with its old timestamp.
    FrozenFrames { camera: String, from: f64, to: f64 },
    /// The camera delivers garbage: most pixels invalid (NaN, 0, negative, infinite), the
    /// rest random depths (seeded).
    DepthGarbage { camera: String, from: f64, to: f64 },
}

impl FaultSpec {
    /// `(kind, camera, from, to)`.
    pub fn parts(&self) -> (&'static str, &str, f64, f64) {
        match self {
            FaultSpec::CameraDropout { camera, from, to } => ("camera_dropout", camera, *from, *to),
            FaultSpec::FrozenFrames { camera, from, to } => ("frozen_frames", camera, *from, *to),
            FaultSpec::DepthGarbage { camera, from, to } => ("depth_garbage", camera, *from, *to),
        }
    }
}

/// Clock and seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Length of one step, seconds.
    pub time_step: f64,
    /// Simulated time, seconds.
    pub duration: f64,
    /// Seed of every random number (camera noise).
    #[serde(default)]
    pub seed: u64,
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name of the scenario.
    pub name: String,
    /// One or two sentences on what it shows.
    #[serde(default)]
    pub description: String,
    /// The robot.
    pub robot: RobotSpec,
    /// Static bodies.
    #[serde(default)]
    pub scene: Vec<StaticSpec>,
    /// Depth cameras.
    #[serde(default)]
    pub cameras: Vec<CameraSpec>,
    /// Moving obstacles.
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The robot's task.
    pub task: TaskSpec,
    /// Safety parameters.
    #[serde(default)]
    pub safety: SafetySpec,
    /// Injected input faults (for testing the watchdog end to end).
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// Clock and seed.
    pub simulation: SimulationSpec,
}

/// A parsed scenario with where it came from (for resolving paths and for messages).
#[derive(Debug, Clone)]
pub struct LoadedScenario {
    /// The contents.
    pub scenario: Scenario,
    /// Name of the source in messages (the path, or `<string>`).
    pub origin: String,
    /// The folder paths resolve against (`None`: the current directory only).
    pub base_dir: Option<PathBuf>,
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<LoadedScenario> {
        let text = std::fs::read_to_string(path).map_err(|source| AppError::Io {
            action: "read scenario",
            path: path.to_path_buf(),
            source,
        })?;
        let origin = path.display().to_string();
        let scenario = Self::parse(&text, &origin)?;
        let base_dir = path
            .parent()
            .map(|p| {
                if p.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    p
                }
            })
            .map(Path::to_path_buf);
        Ok(LoadedScenario {
            scenario,
            origin,
            base_dir,
        })
    }

    /// Parses and checks scenario text; `origin` names it in messages.
    pub fn parse(text: &str, origin: &str) -> Result<Scenario> {
        // Optional fields take a bare value or `Some(value)`.
        let scenario: Scenario = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(text)
            .map_err(|e| syntax_error(text, origin, e))?;
        scenario.validate(origin)?;
        Ok(scenario)
    }

    /// Checks values that parse but cannot be used (non-finite numbers, non-positive sizes,
    /// duplicate names, empty flows, ...).
    pub fn validate(&self, origin: &str) -> Result<()> {
        let err = |path: String, message: String| AppError::Invalid {
            file: origin.to_string(),
            path,
            message,
        };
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
        let sim = &self.simulation;
        positive("simulation.time_step", sim.time_step)?;
        positive("simulation.duration", sim.duration)?;
        if sim.duration / sim.time_step > 10_000_000.0 {
            return Err(err(
                "simulation.duration".into(),
                format!(
                    "{} s at steps of {} s is over 10 million steps: shorten it or take longer steps",
                    sim.duration, sim.time_step
                ),
            ));
        }
        check_pose(&self.robot.base, "robot.base", origin)?;
        if self.robot.start_joints.is_some() && self.robot.start_joints_deg.is_some() {
            return Err(err(
                "robot".into(),
                "give start_joints or start_joints_deg, not both".into(),
            ));
        }
        for v in [&self.robot.start_joints, &self.robot.start_joints_deg]
            .into_iter()
            .flatten()
        {
            finite("robot.start_joints", v)?;
        }
        if let Some(tool) = &self.robot.tool {
            let at = format!("robot.tool '{}'", tool.name);
            check_shape(&tool.shape, &format!("{at}.shape"), origin)?;
            check_pose(&tool.pose, &format!("{at}.pose"), origin)?;
        }
        let mut names: Vec<(String, String)> = Vec::new();
        let mut unique = |name: &str, at: String| -> Result<()> {
            if name.is_empty() {
                return Err(err(at, "name must not be empty".into()));
            }
            if let Some((_, first)) = names.iter().find(|(n, _)| *n == name) {
                return Err(err(
                    at,
                    format!("name '{name}' is already used by {first}: names must be unique"),
                ));
            }
            names.push((name.to_string(), at));
            Ok(())
        };
        for (i, s) in self.scene.iter().enumerate() {
            let at = format!("scene[{i}] '{}'", s.name);
            unique(&s.name, at.clone())?;
            check_shape(&s.shape, &format!("{at}.shape"), origin)?;
            check_pose(&s.pose, &format!("{at}.pose"), origin)?;
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            let at = format!("obstacles[{i}] '{}'", o.name);
            unique(&o.name, at.clone())?;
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
        }
        for (i, c) in self.cameras.iter().enumerate() {
            let at = format!("cameras[{i}] '{}'", c.name);
            unique(&c.name, at.clone())?;
            positive(&format!("{at}.rate_hz"), c.rate_hz)?;
            check_pose(&c.pose, &format!("{at}.pose"), origin)?;
            if let Some((lo, hi)) = c.range
                && !(lo.is_finite() && lo >= 0.0 && hi > lo)
            {
                return Err(err(
                    format!("{at}.range"),
                    format!("must be (min, max) with 0 <= min < max, got ({lo}, {hi})"),
                ));
            }
        }
        let task = &self.task;
        if task.waypoints.is_empty() {
            return Err(err(
                "task.waypoints".into(),
                "needs at least one waypoint".into(),
            ));
        }
        if !(task.velocity_scale.is_finite()
            && task.velocity_scale > 0.0
            && task.velocity_scale <= 1.0)
        {
            return Err(err(
                "task.velocity_scale".into(),
                format!(
                    "is a fraction of the URDF velocity limits: give a number in (0, 1], got {}",
                    task.velocity_scale
                ),
            ));
        }
        positive("task.acceleration", task.acceleration)?;
        if !(task.dwell.is_finite() && task.dwell >= 0.0) {
            return Err(err(
                "task.dwell".into(),
                format!("must be >= 0 s, got {}", task.dwell),
            ));
        }
        for (i, w) in task.waypoints.iter().enumerate() {
            let at = format!("task.waypoints[{i}] '{}'", w.name);
            match (&w.joints, &w.joints_deg) {
                (Some(v), None) | (None, Some(v)) => finite(&at, v)?,
                _ => {
                    return Err(err(
                        at,
                        "give exactly one of joints (radians) or joints_deg (degrees)".into(),
                    ));
                }
            }
        }
        let s = &self.safety;
        for (name, v) in [
            ("safety.clearance", s.clearance),
            ("safety.robot_padding", s.robot_padding),
            ("safety.filter_radius", s.filter_radius),
            ("safety.stopping.brake_delay", s.stopping.brake_delay),
            ("safety.resume_hold", s.resume_hold),
            ("safety.unknown_speed", s.unknown_speed),
            ("safety.slow_band", s.slow_band),
            ("safety.intrusion", s.intrusion),
            ("safety.sensing_uncertainty", s.sensing_uncertainty),
            ("safety.robot_uncertainty", s.robot_uncertainty),
            ("safety.processing_latency", s.processing_latency),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(err(
                    name.into(),
                    format!("must be a finite number >= 0, got {v}"),
                ));
            }
        }
        positive("safety.lookahead", s.lookahead)?;
        if let Some(d) = s.stopping.max_deceleration {
            positive("safety.stopping.max_deceleration", d)?;
        }
        for (i, f) in self.faults.iter().enumerate() {
            let (kind, camera, from, to) = f.parts();
            let at = format!("faults[{i}] {kind}");
            if !self.cameras.iter().any(|c| c.name == camera) {
                return Err(err(
                    format!("{at}.camera"),
                    format!(
                        "no camera '{camera}'; the cameras are: {}",
                        self.cameras
                            .iter()
                            .map(|c| c.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            }
            if !(from.is_finite() && to.is_finite() && from >= 0.0 && to > from) {
                return Err(err(
                    at,
                    format!("needs 0 <= from < to (seconds), got from {from}, to {to}"),
                ));
            }
        }
        Ok(())
    }
}

fn check_shape(shape: &ShapeSpec, at: &str, origin: &str) -> Result<()> {
    let bad = |what: &str, v: f64| AppError::Invalid {
        file: origin.to_string(),
        path: at.to_string(),
        message: format!("{what} must be a positive number of metres, got {v}"),
    };
    let pos = |what: &str, v: f64| {
        if v.is_finite() && v > 0.0 {
            Ok(())
        } else {
            Err(bad(what, v))
        }
    };
    match shape {
        ShapeSpec::Box { size } => size.iter().try_for_each(|&v| pos("box size", v)),
        ShapeSpec::Sphere { radius } => pos("radius", *radius),
        ShapeSpec::Cylinder { radius, length } => {
            pos("radius", *radius)?;
            pos("length", *length)
        }
        ShapeSpec::Mesh { scale, .. } => scale.iter().try_for_each(|&v| pos("mesh scale", v)),
    }
}

fn check_pose(pose: &PoseSpec, at: &str, origin: &str) -> Result<()> {
    pose_from_spec(pose)
        .map(|_| ())
        .map_err(|message| AppError::Invalid {
            file: origin.to_string(),
            path: at.to_string(),
            message,
        })
}

/// The pose a [`PoseSpec`] describes, or why it describes none.
pub fn pose_from_spec(spec: &PoseSpec) -> std::result::Result<reflex_core::Pose, String> {
    use nalgebra::Vector3;
    use reflex_core::math::{look_at, pose_from_row_major_4x4, pose_from_xyz_rpy};
    let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
    match spec {
        PoseSpec::XyzRpy { xyz, rpy_deg } => {
            if !all_finite(xyz) || !all_finite(rpy_deg) {
                return Err("xyz and rpy_deg must be finite numbers".into());
            }
            Ok(pose_from_xyz_rpy(*xyz, rpy_deg.map(f64::to_radians)))
        }
        PoseSpec::Matrix(values) => {
            let m: &[f64; 16] = values.as_slice().try_into().map_err(|_| {
                format!(
                    "a 4x4 matrix takes 16 numbers (row-major), got {}",
                    values.len()
                )
            })?;
            pose_from_row_major_4x4(m).ok_or_else(|| {
                "the matrix is not a rigid transform: the upper 3x3 must be a rotation \
             (orthonormal, determinant +1) and the last row 0 0 0 1 (row-major order)"
                    .to_string()
            })
        }
        PoseSpec::LookAt { eye, target, up } => {
            if !all_finite(eye) || !all_finite(target) || !all_finite(up) {
                return Err("eye, target and up must be finite numbers".into());
            }
            look_at(
                Vector3::from(*eye),
                Vector3::from(*target),
                Vector3::from(*up),
            )
            .ok_or_else(|| {
                "eye and target must differ and up must not be parallel to the viewing direction"
                    .to_string()
            })
        }
    }
}

/// Resolves a path named in a scenario: the scenario's folder, then each parent folder, then the
/// current directory. Absolute paths are taken as they are.
pub fn resolve_path(
    given: &str,
    base_dir: Option<&Path>,
    origin: &str,
    field: &str,
) -> Result<PathBuf> {
    let p = Path::new(given);
    let mut searched = Vec::new();
    if p.is_absolute() {
        if p.exists() {
            return Ok(p.to_path_buf());
        }
        searched.push(p.to_path_buf());
    } else {
        if let Some(base) = base_dir {
            for dir in base.ancestors() {
                if dir.as_os_str().is_empty() {
                    continue;
                }
                let candidate = dir.join(p);
                if candidate.exists() {
                    return Ok(candidate);
                }
                searched.push(candidate);
            }
        }
        if p.exists() {
            return Ok(p.to_path_buf());
        }
        searched.push(p.to_path_buf());
    }
    Err(AppError::NotFound {
        file: origin.to_string(),
        field: field.to_string(),
        given: given.to_string(),
        searched,
    })
}

/// A ron error as an [`AppError::Syntax`]: position, the field, a message and a hint.
fn syntax_error(text: &str, origin: &str, e: ron::error::SpannedError) -> AppError {
    use ron::error::Error as E;
    let pos = e.span.start;
    let list = |names: &[&str]| {
        names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let in_outer = |outer: &Option<String>| match outer {
        Some(o) => format!(" of {o}"),
        None => String::new(),
    };
    let (field, message, hint) = match &e.code {
        E::NoSuchStructField {
            expected,
            found,
            outer,
        } => (
            Some(found.clone()),
            format!("unknown field `{found}`{}", in_outer(outer)),
            format!(
                "the fields here are {}; unknown fields are errors, not ignored",
                list(expected)
            ),
        ),
        E::MissingStructField { field, outer } => (
            Some(field.to_string()),
            format!("missing field `{field}`{}", in_outer(outer)),
            format!("add `{field}: ...` to this struct (see scenarios/bin_picking.ron)"),
        ),
        E::DuplicateStructField { field, outer } => (
            Some(field.to_string()),
            format!("field `{field}` given twice{}", in_outer(outer)),
            "give each field once".to_string(),
        ),
        E::NoSuchEnumVariant {
            expected,
            found,
            outer,
        } => (
            field_before(text, pos.line, pos.col),
            format!("unknown variant `{found}`{}", in_outer(outer)),
            format!("use one of {}", list(expected)),
        ),
        E::ExpectedOption => (
            field_before(text, pos.line, pos.col),
            "expected an optional value".to_string(),
            "write `Some(value)` or `None`".to_string(),
        ),
        E::ExpectedDifferentLength { expected, found } => (
            field_before(text, pos.line, pos.col),
            format!("expected {expected}, found {found} elements"),
            "give the number of values the field takes (xyz: (x, y, z), a 4x4 matrix: 16)"
                .to_string(),
        ),
        E::InvalidValueForType { expected, found } => (
            field_before(text, pos.line, pos.col),
            format!("expected {expected}, found {found}"),
            format!("give {expected} here"),
        ),
        code => (
            field_before(text, pos.line, pos.col),
            code.to_string(),
            "check the RON syntax here: structs are `(field: value, ...)`, lists `[a, b]`, \
             tuples `(x, y, z)`, strings in double quotes, enum variants like `Box(size: (1, 1, 1))`"
                .to_string(),
        ),
    };
    AppError::Syntax {
        file: origin.to_string(),
        line: pos.line,
        column: pos.col,
        field,
        message,
        hint,
    }
}

/// The name of the nearest `field:` before a position (1-based line and column), skipping
/// strings and comments: the field whose value ron was reading.
fn field_before(text: &str, line: usize, col: usize) -> Option<String> {
    let mut end = 0usize;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            end += l
                .char_indices()
                .nth(col.saturating_sub(1))
                .map(|(b, _)| b)
                .unwrap_or(l.len());
            break;
        }
        end += l.len();
    }
    let prefix = &text[..end.min(text.len())];
    let bytes = prefix.as_bytes();
    let mut last = None;
    let (mut i, mut in_string, mut in_comment) = (0, false, false);
    while i < bytes.len() {
        let c = bytes[i];
        if in_comment {
            in_comment = c != b'\n';
        } else if in_string {
            if c == b'\\' {
                i += 1;
            } else if c == b'"' {
                in_string = false;
            }
        } else if c == b'"' {
            in_string = true;
        } else if c == b'/' && bytes.get(i + 1) == Some(&b'/') {
            in_comment = true;
        } else if c == b':' {
            let mut j = i;
            while j > 0 && bytes[j - 1].is_ascii_whitespace() {
                j -= 1;
            }
            let stop = j;
            while j > 0 && (bytes[j - 1].is_ascii_alphanumeric() || bytes[j - 1] == b'_') {
                j -= 1;
            }
            if j < stop {
                last = Some(prefix[j..stop].to_string());
            }
        }
        i += 1;
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_before_skips_strings_and_comments() {
        let text = "(\n  name: \"a: b\", // c: d\n  speed: \"x\",\n)";
        assert_eq!(field_before(text, 3, 10).as_deref(), Some("speed"));
        assert_eq!(field_before(text, 2, 12).as_deref(), Some("name"));
    }
}
