//! The reactive controller for hosts that bring their own frames and their own robot:
//! create it from a configuration (RON text or file, the syntax of scenario files), give
//! each camera a baseline, then per control period push joints and frames, tick, follow the
//! setpoint and drain the events. Time comes only from the host.

use std::ffi::c_char;
use std::path::Path;

use reflex_app::config::Source;
use reflex_app::control::ssm::Separation;
use reflex_app::control::{Reason, State};
use reflex_app::{ControlEvent, Controller, ControllerOptions, ControllerSpec, FrameVerdict};

use crate::guard::{Poisonable, copy_str, guard, out_arg, slice_arg, str_arg, with_object};
use crate::session::app_error;
use crate::status::{FfiError, reflex_status};

/// The controller's state.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_state {
    /// Not started: inputs not ready yet.
    Idle = 0,
    /// Following the path at full speed.
    Executing = 1,
    /// Following the path at a reduced speed.
    Slowed = 2,
    /// Decelerating to a stop.
    Stopping = 3,
    /// Stopped, waiting for the path ahead to clear.
    Stopped = 4,
    /// Asking the planner for a way on.
    Replanning = 5,
    /// Blocked: no path yet; retried when clear.
    Waiting = 6,
    /// Accelerating back onto the path.
    Resuming = 7,
    /// The task is done.
    Completed = 8,
    /// An input went bad (camera stale, frames frozen or garbage, joints missing): protective
    /// stop until the inputs recover.
    Fault = 9,
    /// The scenario runs without a controller.
    Uncontrolled = 10,
}

impl From<State> for reflex_state {
    fn from(s: State) -> Self {
        match s {
            State::Idle => reflex_state::Idle,
            State::Executing => reflex_state::Executing,
            State::Slowed => reflex_state::Slowed,
            State::Stopping => reflex_state::Stopping,
            State::Stopped => reflex_state::Stopped,
            State::Replanning => reflex_state::Replanning,
            State::Waiting => reflex_state::Waiting,
            State::Resuming => reflex_state::Resuming,
            State::Completed => reflex_state::Completed,
            State::Fault => reflex_state::Fault,
        }
    }
}

/// The snake_case name of a state, as in the event log (static, never freed); "unknown" for
/// a value that is not a state.
#[unsafe(no_mangle)]
pub extern "C" fn reflex_state_name(state: u32) -> *const c_char {
    let name: &'static str = match state {
        0 => "idle\0",
        1 => "executing\0",
        2 => "slowed\0",
        3 => "stopping\0",
        4 => "stopped\0",
        5 => "replanning\0",
        6 => "waiting\0",
        7 => "resuming\0",
        8 => "completed\0",
        9 => "fault\0",
        10 => "uncontrolled\0",
        _ => "unknown\0",
    };
    name.as_ptr().cast()
}

/// Why the controller changed state (the event log's `reason`).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_reason {
    /// Inputs ready, task started.
    Start = 0,
    /// An obstacle is inside the slow-down band above the protective distance.
    SlowDown = 1,
    /// No obstacle inside the slow-down band any more.
    SpeedRestored = 2,
    /// An obstacle is inside the protective separation distance `S_p` (plus the clearance).
    ProtectiveDistance = 3,
    /// An obstacle is closer than the clearance.
    NearMiss = 4,
    /// The robot's motion over the look-ahead horizon meets an inflated obstacle.
    CollisionPredicted = 5,
    /// The robot came to rest.
    Halted = 6,
    /// The path ahead has been clear for the hold time.
    PathClear = 7,
    /// The planner's answer: resume (the original path, or a new one).
    PlanFound = 8,
    /// The planner found no path.
    NoPath = 9,
    /// Back at the target speed.
    AtSpeed = 10,
    /// The task ended.
    TaskComplete = 11,
    /// A camera delivered no frame for more than its allowed number of periods.
    CameraStale = 12,
    /// A frame's timestamp is older than the joint state by more than the tolerance.
    StaleFrame = 13,
    /// A frame's timestamp did not advance (a frozen driver).
    FrozenFrame = 14,
    /// A frame of the wrong size.
    FrameSize = 15,
    /// A frame with mostly invalid pixels.
    DepthInvalid = 16,
    /// Joint states stopped arriving.
    JointsStale = 17,
    /// Inputs are good again and the path is clear.
    InputsRecovered = 18,
    /// An obstacle keeps approaching the stopped robot: retreat.
    ObstacleApproaching = 19,
    /// A retreat ended away from the task's path: stop there and plan the way back.
    RetreatEnded = 20,
    /// An obstacle keeps approaching the standing robot and no retreat keeps away from its
    /// predicted motion: the robot stays stopped.
    NoRetreat = 21,
}

impl From<Reason> for reflex_reason {
    fn from(r: Reason) -> Self {
        use reflex_reason as R;
        match r {
            Reason::Start => R::Start,
            Reason::SlowDown => R::SlowDown,
            Reason::SpeedRestored => R::SpeedRestored,
            Reason::ProtectiveDistance => R::ProtectiveDistance,
            Reason::NearMiss => R::NearMiss,
            Reason::CollisionPredicted => R::CollisionPredicted,
            Reason::Halted => R::Halted,
            Reason::PathClear => R::PathClear,
            Reason::PlanFound => R::PlanFound,
            Reason::NoPath => R::NoPath,
            Reason::AtSpeed => R::AtSpeed,
            Reason::TaskComplete => R::TaskComplete,
            Reason::CameraStale => R::CameraStale,
            Reason::StaleFrame => R::StaleFrame,
            Reason::FrozenFrame => R::FrozenFrame,
            Reason::FrameSize => R::FrameSize,
            Reason::DepthInvalid => R::DepthInvalid,
            Reason::JointsStale => R::JointsStale,
            Reason::InputsRecovered => R::InputsRecovered,
            Reason::ObstacleApproaching => R::ObstacleApproaching,
            Reason::RetreatEnded => R::RetreatEnded,
            Reason::NoRetreat => R::NoRetreat,
        }
    }
}

/// The snake_case name of a reason, as in the event log (static, never freed); "unknown"
/// for a value that is not a reason.
#[unsafe(no_mangle)]
pub extern "C" fn reflex_reason_name(reason: u32) -> *const c_char {
    let name: &'static str = match reason {
        0 => "start\0",
        1 => "slow_down\0",
        2 => "speed_restored\0",
        3 => "protective_distance\0",
        4 => "near_miss\0",
        5 => "collision_predicted\0",
        6 => "halted\0",
        7 => "path_clear\0",
        8 => "plan_found\0",
        9 => "no_path\0",
        10 => "at_speed\0",
        11 => "task_complete\0",
        12 => "camera_stale\0",
        13 => "stale_frame\0",
        14 => "frozen_frame\0",
        15 => "frame_size\0",
        16 => "depth_invalid\0",
        17 => "joints_stale\0",
        18 => "inputs_recovered\0",
        19 => "obstacle_approaching\0",
        20 => "retreat_ended\0",
        21 => "no_retreat\0",
        _ => "unknown\0",
    };
    name.as_ptr().cast()
}

/// The protective separation distance `S_p` after ISO/TS 15066 and its terms, metres.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct reflex_separation {
    /// Whether an obstacle is tracked (all fields 0 otherwise).
    pub valid: bool,
    /// `S_p`, the sum.
    pub s_p: f64,
    /// `S_h`: the obstacle's travel during reaction and stopping.
    pub s_h: f64,
    /// `S_r`: the robot's travel during the reaction time.
    pub s_r: f64,
    /// `S_s`: the robot's stopping distance.
    pub s_s: f64,
    /// `C`: intrusion distance.
    pub c: f64,
    /// `Z_d`: sensing uncertainty.
    pub z_d: f64,
    /// `Z_r`: robot position uncertainty.
    pub z_r: f64,
    /// `v_h` used, m/s.
    pub obstacle_speed: f64,
    /// `v_r` used, m/s.
    pub robot_speed: f64,
}

fn separation(s: Option<Separation>) -> reflex_separation {
    match s {
        Some(s) => reflex_separation {
            valid: true,
            s_p: s.s_p,
            s_h: s.s_h,
            s_r: s.s_r,
            s_s: s.s_s,
            c: s.c,
            z_d: s.z_d,
            z_r: s.z_r,
            obstacle_speed: s.obstacle_speed,
            robot_speed: s.robot_speed,
        },
        None => reflex_separation::default(),
    }
}

/// What the host does for the next control period (see `reflex_controller_tick`).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_command {
    /// Time of the tick, seconds.
    pub t: f64,
    /// State after the tick.
    pub state: reflex_state,
    /// Why the controller is in this state (the reason of its last change).
    pub reason: reflex_reason,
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
    /// Whether the task has ended.
    pub task_done: bool,
    /// Measured separation: nearest obstacle point to the robot, metres; INFINITY when none.
    pub min_distance: f64,
    /// `S_p` of the nearest obstacle with its terms.
    pub separation: reflex_separation,
}

/// The kind of a controller event.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_event_kind {
    /// The state machine moved (`from`, `to`, `reason`).
    StateChanged = 0,
    /// The setpoint reached a task waypoint (`waypoint`, `count`).
    WaypointReached = 1,
    /// A new task was accepted, refused or started (a Rust host's `Controller::set_task`;
    /// the details are in `reflex_controller_event_json`).
    Task = 2,
}

/// One controller event; `reflex_controller_event_json` gives it as the event log's JSON line.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_event {
    /// What happened.
    pub kind: reflex_event_kind,
    /// When, seconds.
    pub t: f64,
    /// State changes: the state left.
    pub from: reflex_state,
    /// State changes: the state entered.
    pub to: reflex_state,
    /// State changes: why.
    pub reason: reflex_reason,
    /// State changes: measured separation, metres; INFINITY when none.
    pub min_distance: f64,
    /// State changes: the speed scale at the time.
    pub speed_scale: f64,
    /// Waypoint arrivals: the waypoint's index in the task (the state-change fields then hold
    /// the state at the arrival in `from` and `to` and no meaningful `reason`).
    pub waypoint: u32,
    /// Waypoint arrivals: arrivals so far, this one included.
    pub count: u64,
}

/// The controller and the JSON of the last event taken.
pub struct HostController {
    inner: Controller,
    last_event_json: String,
}

/// A reactive controller. Opaque; create with `reflex_controller_new` or
/// `reflex_controller_open`, free with `reflex_controller_free`.
#[allow(non_camel_case_types)]
pub struct reflex_controller {
    pub(crate) object: Poisonable<HostController>,
}

pub(crate) fn controller_object(p: *mut reflex_controller) -> *mut Poisonable<HostController> {
    if p.is_null() {
        std::ptr::null_mut()
    } else {
        // SAFETY: only the address of a field is taken; the caller guarantees `p` is live.
        unsafe { &raw mut (*p).object }
    }
}

pub(crate) fn new_controller(inner: Controller) -> *mut reflex_controller {
    Box::into_raw(Box::new(reflex_controller {
        object: Poisonable {
            inner: HostController {
                inner,
                last_event_json: String::new(),
            },
            poisoned: false,
        },
    }))
}

fn invalid(message: String) -> FfiError {
    FfiError::new(reflex_status::InvalidArgument, message)
}

/// Creates a controller from configuration text (RON, as `ControllerSpec` in the README:
/// robot, cameras, scene, task, safety, control_period, seed). Paths in it resolve against
/// `base_dir` (NULL: the current directory). On success `*out` holds a new controller; on
/// failure `*out` is NULL and the message gives the line, column and field.
///
/// # Safety
/// `config` must be NULL or a NUL-terminated string, `base_dir` NULL or one; `out` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_new(
    config: *const c_char,
    base_dir: *const c_char,
    out: *mut *mut reflex_controller,
) -> reflex_status {
    guard(|| {
        let out = out_arg(out, "out")?;
        *out = std::ptr::null_mut();
        // SAFETY: forwarded contract.
        let text = unsafe { str_arg(config, "config") }?;
        let base = if base_dir.is_null() {
            None
        } else {
            // SAFETY: forwarded contract.
            Some(Path::new(unsafe { str_arg(base_dir, "base_dir") }?))
        };
        let source = Source::text("<config>", base);
        let spec = ControllerSpec::parse(text, &source.origin).map_err(app_error)?;
        let controller =
            Controller::new(&spec, &source, ControllerOptions::default()).map_err(app_error)?;
        *out = new_controller(controller);
        Ok(())
    })
}

/// Creates a controller from a configuration file; paths in it resolve against its folder.
///
/// # Safety
/// `path` must be NULL or a NUL-terminated string; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_open(
    path: *const c_char,
    out: *mut *mut reflex_controller,
) -> reflex_status {
    guard(|| {
        let out = out_arg(out, "out")?;
        *out = std::ptr::null_mut();
        // SAFETY: forwarded contract.
        let path = unsafe { str_arg(path, "path") }?;
        let (spec, source) = ControllerSpec::load(Path::new(path)).map_err(app_error)?;
        let controller =
            Controller::new(&spec, &source, ControllerOptions::default()).map_err(app_error)?;
        *out = new_controller(controller);
        Ok(())
    })
}

/// Frees a controller. NULL is accepted and ignored.
///
/// # Safety
/// `controller` must be NULL or a controller from this library not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_free(controller: *mut reflex_controller) {
    if !controller.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: from Box::into_raw, freed once per the contract.
            drop(unsafe { Box::from_raw(controller) });
        }));
    }
}

/// The robot's joint count (the length of every joint vector).
///
/// # Safety
/// `controller` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_dof(
    controller: *mut reflex_controller,
    out: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            *out_arg(out, "out")? = c.inner.dof();
            Ok(())
        })
    }
}

/// Panics inside the controller on purpose, for the tests of `REFLEX_STATUS_PANIC` and
/// `REFLEX_STATUS_POISONED`. Only in a library built with the `testing` feature; declared in
/// `bindings/c/tests/test_hooks.h`.
///
/// # Safety
/// `controller` must be NULL or live.
#[cfg(feature = "testing")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_debug_panic(
    controller: *mut reflex_controller,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |_| {
            panic!("reflex_controller_debug_panic was called")
        })
    }
}

/// The controller's state now.
///
/// # Safety
/// `controller` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_state(
    controller: *mut reflex_controller,
    out: *mut reflex_state,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            *out_arg(out, "out")? = c.inner.state().into();
            Ok(())
        })
    }
}

/// The number of cameras (indices 0 to count - 1, in configuration order).
///
/// # Safety
/// `controller` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_camera_count(
    controller: *mut reflex_controller,
    out: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            *out_arg(out, "out")? = c.inner.cameras().len();
            Ok(())
        })
    }
}

/// The index of the camera called `name`; `REFLEX_STATUS_UNKNOWN_CAMERA` lists the names.
///
/// # Safety
/// `controller` must be NULL or live; `name` NULL or a NUL-terminated string; `out` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_camera_index(
    controller: *mut reflex_controller,
    name: *const c_char,
    out: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let out = out_arg(out, "out")?;
            let name = str_arg(name, "name")?;
            *out = c.inner.camera_index(name).map_err(app_error)?;
            Ok(())
        })
    }
}

/// A camera's image size: each frame has `width * height` depth values.
///
/// # Safety
/// `controller` must be NULL or live; `width` and `height` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_camera_size(
    controller: *mut reflex_controller,
    camera: usize,
    width: *mut u32,
    height: *mut u32,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let (w, h) = (out_arg(width, "width")?, out_arg(height, "height")?);
            let cams = c.inner.cameras();
            let cam = cams.get(camera).ok_or_else(|| {
                FfiError::new(
                    reflex_status::UnknownCamera,
                    format!(
                        "camera {camera}: the controller has {} camera(s)",
                        cams.len()
                    ),
                )
            })?;
            *w = cam.model.width();
            *h = cam.model.height();
            Ok(())
        })
    }
}

/// Sets a camera's static baseline from `frame_count` frames of the cell without intruders,
/// laid one after the other in `frames` (`frame_count * width * height` values), taken with
/// the robot at `joints` (`joint_count` values). `REFLEX_STATUS_WRONG_LENGTH` for frames of
/// another size than the camera's or joints of another count, `REFLEX_STATUS_INVALID_ARGUMENT`
/// for no frame, `values_per_frame` 0, or a `frame_count * values_per_frame` that overflows.
///
/// # Safety
/// `controller` must be NULL or live; `frames` NULL or `frame_count * values_per_frame`
/// readable floats; `joints` NULL or `joint_count` readable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_set_baseline(
    controller: *mut reflex_controller,
    camera: usize,
    frames: *const f32,
    frame_count: usize,
    values_per_frame: usize,
    joints: *const f64,
    joint_count: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        baseline_call(
            controller,
            camera,
            (frames, frame_count, values_per_frame),
            (joints, joint_count),
            false,
        )
    }
}

/// Adds a view to a camera's static baseline: `frame_count` frames of the cell without
/// intruders, as for [`reflex_controller_set_baseline`], taken with the robot at another pose
/// `joints`. A baseline taken at one pose leaves out the static surfaces next to the robot
/// there (the robot filter masks them with the robot), which are taken for an obstacle once
/// the robot moves away; views at poses along the task fill them. The statuses of
/// [`reflex_controller_set_baseline`], and `REFLEX_STATUS_INVALID_ARGUMENT` for a camera
/// with no baseline set yet; on an error the baseline is unchanged.
///
/// # Safety
/// As for [`reflex_controller_set_baseline`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_add_baseline_view(
    controller: *mut reflex_controller,
    camera: usize,
    frames: *const f32,
    frame_count: usize,
    values_per_frame: usize,
    joints: *const f64,
    joint_count: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        baseline_call(
            controller,
            camera,
            (frames, frame_count, values_per_frame),
            (joints, joint_count),
            true,
        )
    }
}

/// The checks and call of the two baseline functions.
///
/// # Safety
/// As for [`reflex_controller_set_baseline`].
unsafe fn baseline_call(
    controller: *mut reflex_controller,
    camera: usize,
    (frames, frame_count, values_per_frame): (*const f32, usize, usize),
    (joints, joint_count): (*const f64, usize),
    add: bool,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let total = frame_count.checked_mul(values_per_frame).ok_or_else(|| {
                invalid(format!(
                    "frame_count {frame_count} x values_per_frame {values_per_frame} overflows"
                ))
            })?;
            let frames = slice_arg(frames, total, "frames")?;
            let joints = slice_arg(joints, joint_count, "joints")?;
            if values_per_frame == 0 {
                return Err(invalid("values_per_frame is 0".into()));
            }
            let refs: Vec<&[f32]> = frames.chunks(values_per_frame).collect();
            if add {
                c.inner.add_baseline_view(camera, &refs, joints)
            } else {
                c.inner.set_baseline(camera, &refs, joints)
            }
            .map_err(app_error)
        })
    }
}

/// The robot's measured joints (`len` values) at host time `t` (seconds, never running
/// backwards). `REFLEX_STATUS_WRONG_LENGTH` for a length other than the joint count,
/// `REFLEX_STATUS_INVALID_ARGUMENT` for a NaN or infinite time or value,
/// `REFLEX_STATUS_OUT_OF_ORDER` for a time before the last joint state's.
///
/// # Safety
/// `controller` must be NULL or live; `q` NULL or `len` readable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_push_joints(
    controller: *mut reflex_controller,
    t: f64,
    q: *const f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let q = slice_arg(q, len, "q")?;
            c.inner.push_joints(t, q).map_err(app_error)
        })
    }
}

/// A depth frame of `camera` (metres, row-major, `width * height` values) captured at
/// `stamp` and arriving at host time `t`. `*accepted` (may be NULL) tells whether the
/// watchdog took it: a frozen, stale or garbage frame is refused without an error status and
/// faults the controller at the next tick. `REFLEX_STATUS_UNKNOWN_CAMERA` for a camera index
/// past the last, `REFLEX_STATUS_WRONG_LENGTH` for a frame of another size (refused, and the
/// camera is in fault, reason `frame_size`, until its next good frame: the robot stops and
/// says why), `REFLEX_STATUS_INVALID_ARGUMENT` for a NaN time or stamp,
/// `REFLEX_STATUS_OUT_OF_ORDER` for a stamp after the arrival, a stamp before the camera's last
/// one, or an arrival before the last tick. Any other refused frame changes nothing.
///
/// # Safety
/// `controller` must be NULL or live; `depth` NULL or `len` readable floats; `accepted` NULL
/// or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_push_frame(
    controller: *mut reflex_controller,
    camera: usize,
    t: f64,
    stamp: f64,
    depth: *const f32,
    len: usize,
    accepted: *mut bool,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let depth = slice_arg(depth, len, "depth")?;
            let verdict = c
                .inner
                .push_frame(camera, t, stamp, depth)
                .map_err(app_error)?;
            if !accepted.is_null() {
                *accepted = matches!(verdict, FrameVerdict::Processed(_));
            }
            Ok(())
        })
    }
}

/// One control step at host time `t` (after the last tick): fills `*out` and writes the joint
/// setpoint for `t + control_period` into `setpoint` (`setpoint_len` must be the joint
/// count; NULL with 0 skips it). `REFLEX_STATUS_OUT_OF_ORDER` for a `t` not after the last
/// tick, `REFLEX_STATUS_INVALID_ARGUMENT` for a NaN one.
///
/// # Safety
/// `controller` must be NULL or live; `out` NULL or writable; `setpoint` NULL or
/// `setpoint_len` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_tick(
    controller: *mut reflex_controller,
    t: f64,
    out: *mut reflex_command,
    setpoint: *mut f64,
    setpoint_len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let out = out_arg(out, "out")?;
            let dof = c.inner.dof();
            if !(setpoint.is_null() && setpoint_len == 0) {
                if setpoint.is_null() {
                    return Err(FfiError::new(
                        reflex_status::NullPointer,
                        "setpoint is NULL",
                    ));
                }
                if setpoint_len != dof {
                    return Err(FfiError::new(
                        reflex_status::WrongLength,
                        format!("setpoint_len is {setpoint_len}, the robot has {dof} joints"),
                    ));
                }
            }
            let cmd = c.inner.tick(t).map_err(app_error)?;
            *out = reflex_command {
                t: cmd.t,
                state: cmd.state.into(),
                reason: cmd.reason.into(),
                speed_scale: cmd.speed_scale,
                target_scale: cmd.target_scale,
                stop: cmd.stop,
                new_path: cmd.new_path,
                on_detour: cmd.on_detour,
                task_done: cmd.task_done,
                min_distance: cmd.min_distance.unwrap_or(f64::INFINITY),
                separation: separation(cmd.separation),
            };
            if !setpoint.is_null() {
                std::slice::from_raw_parts_mut(setpoint, dof).copy_from_slice(cmd.setpoint);
            }
            Ok(())
        })
    }
}

/// The current joint setpoint (`len` must be the joint count): at creation the task's start.
///
/// # Safety
/// `controller` must be NULL or live; `q` NULL or `len` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_setpoint(
    controller: *mut reflex_controller,
    q: *mut f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let sp = c.inner.setpoint();
            if q.is_null() {
                return Err(FfiError::new(reflex_status::NullPointer, "q is NULL"));
            }
            if len != sp.len() {
                return Err(FfiError::new(
                    reflex_status::WrongLength,
                    format!("len is {len}, the robot has {} joints", sp.len()),
                ));
            }
            std::slice::from_raw_parts_mut(q, len).copy_from_slice(sp);
            Ok(())
        })
    }
}

/// Takes the oldest pending event: `*available` is false when there is none (and `*out` is
/// left alone). After a taken event, `reflex_controller_event_json` gives its JSON line.
///
/// # Safety
/// `controller` must be NULL or live; `out` and `available` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_next_event(
    controller: *mut reflex_controller,
    out: *mut reflex_event,
    available: *mut bool,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(controller_object(controller), "controller", |c| {
            let out = out_arg(out, "out")?;
            let available = out_arg(available, "available")?;
            let Some(e) = c.inner.pop_event() else {
                *available = false;
                return Ok(());
            };
            *available = true;
            c.last_event_json = e.to_json_line();
            *out = match &e {
                ControlEvent::StateChanged(s) => reflex_event {
                    kind: reflex_event_kind::StateChanged,
                    t: s.t,
                    from: s.from.into(),
                    to: s.to.into(),
                    reason: s.reason.into(),
                    min_distance: s.min_distance.unwrap_or(f64::INFINITY),
                    speed_scale: s.speed_scale,
                    waypoint: 0,
                    count: 0,
                },
                ControlEvent::WaypointReached(w) => reflex_event {
                    kind: reflex_event_kind::WaypointReached,
                    t: w.t,
                    from: c.inner.state().into(),
                    to: c.inner.state().into(),
                    reason: reflex_reason::Start,
                    min_distance: f64::INFINITY,
                    speed_scale: 0.0,
                    waypoint: w.index as u32,
                    count: w.count,
                },
                ControlEvent::TaskAccepted(n)
                | ControlEvent::TaskRefused(n)
                | ControlEvent::TaskStarted(n) => reflex_event {
                    kind: reflex_event_kind::Task,
                    t: n.t,
                    from: c.inner.state().into(),
                    to: c.inner.state().into(),
                    reason: reflex_reason::Start,
                    min_distance: f64::INFINITY,
                    speed_scale: 0.0,
                    waypoint: 0,
                    count: 0,
                },
            };
            Ok(())
        })
    }
}

/// Copies the JSON line of the event last taken by `reflex_controller_next_event` (as in
/// `events.jsonl`, no newline) into `buf` (NUL-terminated, truncated to `len` bytes) and
/// returns its full length; 0 when no event was taken (or `controller` is NULL: no status
/// and no message then). Call with `buf` NULL to learn the size.
///
/// # Safety
/// `controller` must be NULL or live; `buf` NULL or `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_event_json(
    controller: *mut reflex_controller,
    buf: *mut c_char,
    len: usize,
) -> usize {
    if controller.is_null() {
        return 0;
    }
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: non-NULL and live per the contract; read only.
        let c = unsafe { &(*controller).object.inner };
        // SAFETY: forwarded contract.
        unsafe { copy_str(&c.last_event_json, buf, len) }
    }))
    .unwrap_or(0)
}
