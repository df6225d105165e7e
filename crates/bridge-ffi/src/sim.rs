//! Reflex's cell simulator as a frame source for hosts without cameras of their own: open a
//! scenario, and per step move its obstacles, place the robot where the host's robot is,
//! take the frames its virtual cameras deliver (with the scenario's injected faults), and
//! read the ground truth. The host moves the robot and runs the controller itself
//! (`reflex_controller_from_scenario` gives the one the scenario describes).
//!
//! A step, in this order (as `reflex run` does it): `reflex_sim_begin_step`,
//! `reflex_sim_set_joints`, `reflex_sim_capture` and `reflex_sim_delivered` per frame, the
//! host's controller, `reflex_sim_end_step`. Events (the scenario start, obstacles, frames,
//! faults, contacts, the end) come from `reflex_sim_next_event`; a host that writes the
//! simulator's events after capture and after the end of each step, and the controller's
//! after its tick, writes `reflex run`'s `events.jsonl`.

use std::ffi::c_char;
use std::path::Path;

use ::reflex_sim::{LoadedScenario, Scenario, SimOptions, World, scenario_controller};
use reflex_app::config::Robot;

use crate::controller::{new_controller, reflex_controller};
use crate::guard::{Poisonable, copy_str, guard, out_arg, slice_arg, str_arg, with_object};
use crate::session::{app_error, sim_error};
use crate::status::{FfiError, reflex_status};

/// Overrides of a scenario's settings (zero fields keep the scenario's).
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, Default)]
pub struct reflex_sim_options {
    /// Use `seed` instead of the scenario's.
    pub override_seed: bool,
    /// The seed when `override_seed`.
    pub seed: u64,
    /// Duration instead of the scenario's, seconds (0: the scenario's).
    pub duration: f64,
    /// Image width and height for every camera instead of their own (0: their own);
    /// intrinsics scale with it. Both or neither.
    pub camera_width: u32,
    /// See `camera_width`.
    pub camera_height: u32,
    /// Upper bound on every camera's rate, Hz (0: none).
    pub max_camera_rate_hz: f64,
}

/// What a simulation is: sizes and clock.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_sim_info {
    /// The robot's joint count.
    pub dof: usize,
    /// Cameras.
    pub camera_count: usize,
    /// Seconds per step.
    pub time_step: f64,
    /// Steps of the whole run.
    pub total_steps: u64,
    /// The seed of every random number.
    pub seed: u64,
}

/// The ground truth after a step.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_ground_truth {
    /// Simulated time, seconds.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Smallest true distance between the robot and an obstacle present, metres; INFINITY
    /// when none is present.
    pub min_distance: f64,
    /// Contacts so far (beginnings of contact).
    pub contacts: u64,
    /// Whether the run has reached its duration.
    pub done: bool,
}

/// The simulator and what a host needs around it.
pub struct SimHandle {
    world: World,
    loaded: LoadedScenario,
    robot: Robot,
    options: SimOptions,
    last_event_json: String,
}

/// A simulated cell. Opaque; create with `reflex_sim_open`, free with `reflex_sim_free`.
#[allow(non_camel_case_types)]
pub struct reflex_sim {
    object: Poisonable<SimHandle>,
}

fn sim_object(p: *mut reflex_sim) -> *mut Poisonable<SimHandle> {
    if p.is_null() {
        std::ptr::null_mut()
    } else {
        // SAFETY: only the address of a field is taken; the caller guarantees `p` is live.
        unsafe { &raw mut (*p).object }
    }
}

fn options_of(o: &reflex_sim_options) -> Result<SimOptions, FfiError> {
    let bad = |m: String| FfiError::new(reflex_status::InvalidArgument, m);
    if !(o.duration.is_finite() && o.duration >= 0.0) {
        return Err(bad(format!(
            "options.duration = {}: give seconds > 0, or 0 for the scenario's",
            o.duration
        )));
    }
    if !(o.max_camera_rate_hz.is_finite() && o.max_camera_rate_hz >= 0.0) {
        return Err(bad(format!(
            "options.max_camera_rate_hz = {}: give Hz > 0, or 0 for none",
            o.max_camera_rate_hz
        )));
    }
    let camera_size = match (o.camera_width, o.camera_height) {
        (0, 0) => None,
        (w, h) if w > 0 && h > 0 => Some((w, h)),
        (w, h) => {
            return Err(bad(format!(
                "options.camera_width x camera_height = {w} x {h}: give both or neither"
            )));
        }
    };
    Ok(SimOptions {
        seed: o.override_seed.then_some(o.seed),
        duration: (o.duration > 0.0).then_some(o.duration),
        capture: true,
        camera_size,
        max_camera_rate_hz: (o.max_camera_rate_hz > 0.0).then_some(o.max_camera_rate_hz),
        react: false,
        retreat_ignores_ssm: false,
        // The CPU ray caster: a host's frames are the same bit for bit on every machine.
        renderer: ::reflex_sim::CameraRenderer::RayCast,
    })
}

/// Opens a scenario file at time 0 with the robot at its start joints; `options` may be NULL
/// (the scenario's settings). On failure `*out` is NULL and the message gives the file,
/// line, column and field.
///
/// # Safety
/// `scenario_path` must be NULL or a NUL-terminated string; `options` NULL or valid; `out`
/// NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_open(
    scenario_path: *const c_char,
    options: *const reflex_sim_options,
    out: *mut *mut reflex_sim,
) -> reflex_status {
    guard(|| {
        let out = out_arg(out, "out")?;
        *out = std::ptr::null_mut();
        // SAFETY: forwarded contract.
        let path = unsafe { str_arg(scenario_path, "scenario_path") }?;
        let options = if options.is_null() {
            SimOptions::default()
        } else {
            // SAFETY: non-NULL and valid per the contract.
            options_of(unsafe { &*options })?
        };
        let loaded = Scenario::load(Path::new(path)).map_err(app_error)?;
        let robot = loaded
            .scenario
            .robot
            .load(&loaded.source)
            .map_err(app_error)?;
        let world = World::new(&loaded, &robot, &options.world()).map_err(sim_error)?;
        *out = Box::into_raw(Box::new(reflex_sim {
            object: Poisonable {
                inner: SimHandle {
                    world,
                    loaded,
                    robot,
                    options,
                    last_event_json: String::new(),
                },
                poisoned: false,
            },
        }));
        Ok(())
    })
}

/// Frees a simulation. NULL is accepted and ignored.
///
/// # Safety
/// `sim` must be NULL or a simulation from `reflex_sim_open` not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_free(sim: *mut reflex_sim) {
    if !sim.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: from Box::into_raw in reflex_sim_open, freed once per the contract.
            drop(unsafe { Box::from_raw(sim) });
        }));
    }
}

/// Panics inside the simulation on purpose, for the tests of `REFLEX_STATUS_PANIC` and
/// `REFLEX_STATUS_POISONED`. Only in a library built with the `testing` feature; declared in
/// `bindings/c/tests/test_hooks.h`.
///
/// # Safety
/// `sim` must be NULL or live.
#[cfg(feature = "testing")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_debug_panic(sim: *mut reflex_sim) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |_| {
            panic!("reflex_sim_debug_panic was called")
        })
    }
}

/// Sizes and clock of the simulation.
///
/// # Safety
/// `sim` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_get_info(
    sim: *mut reflex_sim,
    out: *mut reflex_sim_info,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let w = &s.world;
            *out_arg(out, "out")? = reflex_sim_info {
                dof: w.robot().dof(),
                camera_count: w.camera_count(),
                time_step: w.time_step(),
                total_steps: w.total_steps(),
                seed: w.seed(),
            };
            Ok(())
        })
    }
}

/// The robot's joints at time 0 (`len` must be the joint count).
///
/// # Safety
/// `sim` must be NULL or live; `q` NULL or `len` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_start_joints(
    sim: *mut reflex_sim,
    q: *mut f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let start = s.world.start_joints();
            copy_out(start, q, len, "q")
        })
    }
}

fn copy_out(values: &[f64], q: *mut f64, len: usize, name: &str) -> Result<(), FfiError> {
    if q.is_null() {
        return Err(FfiError::new(
            reflex_status::NullPointer,
            format!("{name} is NULL"),
        ));
    }
    if len != values.len() {
        return Err(FfiError::new(
            reflex_status::WrongLength,
            format!("{name}: len is {len}, {} values to write", values.len()),
        ));
    }
    // SAFETY: non-NULL, `len` writable per the caller's contract.
    unsafe { std::slice::from_raw_parts_mut(q, len) }.copy_from_slice(values);
    Ok(())
}

/// Copies a camera's name into `buf` (NUL-terminated, truncated to `len` bytes) and stores
/// its full length in `*name_len`.
///
/// # Safety
/// `sim` must be NULL or live; `buf` NULL or `len` writable bytes; `name_len` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_camera_name(
    sim: *mut reflex_sim,
    camera: usize,
    buf: *mut c_char,
    len: usize,
    name_len: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let name_len = out_arg(name_len, "name_len")?;
            let names = s.world.camera_names();
            let name = names
                .get(camera)
                .ok_or_else(|| unknown_camera(camera, names.len()))?;
            *name_len = copy_str(name, buf, len);
            Ok(())
        })
    }
}

fn unknown_camera(camera: usize, count: usize) -> FfiError {
    FfiError::new(
        reflex_status::UnknownCamera,
        format!("camera {camera}: the scenario has {count} camera(s)"),
    )
}

/// A camera's image size (after the options): each frame has `width * height` values.
///
/// # Safety
/// `sim` must be NULL or live; `width` and `height` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_camera_size(
    sim: *mut reflex_sim,
    camera: usize,
    width: *mut u32,
    height: *mut u32,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let (w, h) = (out_arg(width, "width")?, out_arg(height, "height")?);
            let model = s
                .world
                .camera_model(camera)
                .ok_or_else(|| unknown_camera(camera, s.world.camera_count()))?;
            *w = model.width();
            *h = model.height();
            Ok(())
        })
    }
}

/// Creates the controller the scenario describes (its robot, cameras at the options' size,
/// static scene, task and safety, ticked at the time step, seeded with the run's seed), with
/// each camera's baseline rendered from the empty cell: the controller `reflex run` uses.
///
/// # Safety
/// `sim` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_controller_from_scenario(
    sim: *mut reflex_sim,
    out: *mut *mut reflex_controller,
) -> reflex_status {
    if !out.is_null() {
        // SAFETY: non-NULL and writable per the contract; cleared even when `sim` is refused.
        unsafe { *out = std::ptr::null_mut() };
    }
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let out = out_arg(out, "out")?;
            let controller = scenario_controller(
                &s.loaded,
                s.robot.clone(),
                &mut s.world,
                s.options.controller(),
            )
            .map_err(sim_error)?;
            *out = new_controller(controller);
            Ok(())
        })
    }
}

/// Starts the next step: time advances by one step (`*t`, seconds) and the obstacles move.
/// `REFLEX_STATUS_OUT_OF_RANGE` after the last step.
///
/// # Safety
/// `sim` must be NULL or live; `t` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_begin_step(sim: *mut reflex_sim, t: *mut f64) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let t = out_arg(t, "t")?;
            if s.world.is_finished() {
                return Err(FfiError::new(
                    reflex_status::OutOfRange,
                    format!(
                        "the scenario has ended after {} steps: no step after the last",
                        s.world.total_steps()
                    ),
                ));
            }
            *t = s.world.begin_step().map_err(sim_error)?;
            Ok(())
        })
    }
}

/// Places the robot at the host's joints (`len` values, within the limits).
///
/// # Safety
/// `sim` must be NULL or live; `q` NULL or `len` readable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_set_joints(
    sim: *mut reflex_sim,
    q: *const f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let q = slice_arg(q, len, "q")?;
            let dof = s.world.robot().dof();
            if q.len() != dof {
                return Err(FfiError::new(
                    reflex_status::WrongLength,
                    format!("{} joint values given, the robot has {dof}", q.len()),
                ));
            }
            s.world.set_joints(q).map_err(sim_error)
        })
    }
}

/// Captures every camera due now, with the scenario's faults; `*count` frames are delivered,
/// read each with `reflex_sim_delivered`.
///
/// # Safety
/// `sim` must be NULL or live; `count` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_capture(
    sim: *mut reflex_sim,
    count: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let count = out_arg(count, "count")?;
            *count = s.world.capture().map_err(sim_error)?.len();
            Ok(())
        })
    }
}

/// The `index`-th frame delivered by the last capture: its camera, its stamp (a frozen
/// camera repeats an old one) and its depth values, copied into `depth` (`len` must be the
/// camera's `width * height`; NULL with 0 skips the copy, to learn the camera first).
/// `REFLEX_STATUS_OUT_OF_RANGE` for an index past the last capture's deliveries.
///
/// # Safety
/// `sim` must be NULL or live; `camera` and `stamp` NULL or writable; `depth` NULL or `len`
/// writable floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_delivered(
    sim: *mut reflex_sim,
    index: usize,
    camera: *mut usize,
    stamp: *mut f64,
    depth: *mut f32,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let (camera, stamp) = (out_arg(camera, "camera")?, out_arg(stamp, "stamp")?);
            let deliveries = s.world.deliveries();
            let d = deliveries.get(index).ok_or_else(|| {
                FfiError::new(
                    reflex_status::OutOfRange,
                    format!(
                        "delivery {index}: the last capture delivered {} frame(s)",
                        deliveries.len()
                    ),
                )
            })?;
            let (at, values) = s.world.delivered_frame(d.camera).ok_or_else(|| {
                FfiError::new(reflex_status::Internal, "a delivery without its frame")
            })?;
            if !(depth.is_null() && len == 0) {
                if depth.is_null() {
                    return Err(FfiError::new(reflex_status::NullPointer, "depth is NULL"));
                }
                if len != values.len() {
                    return Err(FfiError::new(
                        reflex_status::WrongLength,
                        format!("depth: len is {len}, the frame has {} values", values.len()),
                    ));
                }
                std::slice::from_raw_parts_mut(depth, len).copy_from_slice(values);
            }
            *camera = d.camera;
            *stamp = at;
            Ok(())
        })
    }
}

/// Ends the step: measures the ground truth (true distances, contacts) and fills `*out`.
///
/// # Safety
/// `sim` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_end_step(
    sim: *mut reflex_sim,
    out: *mut reflex_ground_truth,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let out = out_arg(out, "out")?;
            s.world.end_step().map_err(sim_error)?;
            let w = &s.world;
            *out = reflex_ground_truth {
                time: w.time(),
                step: w.steps(),
                min_distance: w.true_min_distance().unwrap_or(f64::INFINITY),
                contacts: w.contacts(),
                done: w.is_finished(),
            };
            Ok(())
        })
    }
}

/// Takes the oldest pending simulator event: `*available` is false when there is none.
/// `reflex_sim_event_json` then gives its JSON line (as in `events.jsonl`).
///
/// # Safety
/// `sim` must be NULL or live; `available` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_next_event(
    sim: *mut reflex_sim,
    available: *mut bool,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(sim_object(sim), "sim", |s| {
            let available = out_arg(available, "available")?;
            match s.world.pop_event() {
                Some(e) => {
                    s.last_event_json = e.to_json_line();
                    *available = true;
                }
                None => *available = false,
            }
            Ok(())
        })
    }
}

/// Copies the JSON line of the event last taken by `reflex_sim_next_event` into `buf`
/// (NUL-terminated, truncated to `len` bytes) and returns its full length; 0 before any (or
/// for a NULL `sim`: no status and no message then).
///
/// # Safety
/// `sim` must be NULL or live; `buf` NULL or `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_sim_event_json(
    sim: *mut reflex_sim,
    buf: *mut c_char,
    len: usize,
) -> usize {
    if sim.is_null() {
        return 0;
    }
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        // SAFETY: non-NULL and live per the contract; read only.
        let s = unsafe { &(*sim).object.inner };
        // SAFETY: forwarded contract.
        unsafe { copy_str(&s.last_event_json, buf, len) }
    }))
    .unwrap_or(0)
}
