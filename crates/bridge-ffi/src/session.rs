//! Simulation from a host: open a scenario file, step it, read where it stands. The same
//! simulator and controller as `reflex run`.

use std::ffi::c_char;

use ::reflex_sim::{SimError, SimOptions, Simulation};
use reflex_app::AppError;

use crate::controller::reflex_state;
use crate::guard::{Poisonable, guard, out_arg, str_arg, with_object};
use crate::status::{FfiError, reflex_status};

/// Where a session stands after a step.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_session_status {
    /// Simulated time, seconds.
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// The controller's state.
    pub state: reflex_state,
    /// Smallest distance between the robot and an obstacle as the cameras measured it,
    /// metres; INFINITY when no obstacle is seen.
    pub min_distance: f64,
    /// Smallest true distance between the robot and an obstacle (simulator ground truth,
    /// never seen by the controller), metres; INFINITY when no obstacle is present.
    pub true_min_distance: f64,
    /// Ground-truth contacts so far (steps in contact).
    pub contacts: u64,
    /// Whether the scenario has reached its end.
    pub done: bool,
}

/// A running scenario. Opaque; create with `reflex_session_open`.
#[allow(non_camel_case_types)]
pub struct reflex_session {
    object: Poisonable<Simulation>,
}

fn session_object(p: *mut reflex_session) -> *mut Poisonable<Simulation> {
    if p.is_null() {
        std::ptr::null_mut()
    } else {
        // SAFETY: only the address of a field is taken; the caller guarantees `p` is live.
        unsafe { &raw mut (*p).object }
    }
}

/// An application error as a status: engine errors keep theirs, files are IO, requests
/// invalid arguments, the rest a configuration or scenario error.
pub(crate) fn app_error(e: AppError) -> FfiError {
    match e {
        AppError::Core(core) => core.into(),
        AppError::Io { .. } | AppError::NotFound { .. } => {
            FfiError::new(reflex_status::Io, e.to_string())
        }
        AppError::Request(m) => FfiError::new(reflex_status::InvalidArgument, m),
        AppError::UnknownCamera(m) => FfiError::new(reflex_status::UnknownCamera, m),
        AppError::WrongLength(m) => FfiError::new(reflex_status::WrongLength, m),
        AppError::OutOfOrder(m) => FfiError::new(reflex_status::OutOfOrder, m),
        other => FfiError::new(reflex_status::Scenario, other.to_string()),
    }
}

/// A simulator error as a status.
pub(crate) fn sim_error(e: SimError) -> FfiError {
    match e {
        SimError::App(app) => app_error(app),
        SimError::Core(core) => core.into(),
        SimError::Request(m) => FfiError::new(reflex_status::InvalidArgument, m),
        SimError::GroundTruth(m) => FfiError::new(reflex_status::Internal, m),
    }
}

/// Opens a scenario file (RON, as in `scenarios/`) at time 0, with the reactive controller
/// driving the robot (as `reflex run`). On success `*out` holds a new
/// session to free with `reflex_session_free`; on failure `*out` is NULL and the message
/// gives the file, line, column and field.
///
/// # Safety
/// `scenario_path` must be NULL or a NUL-terminated string; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_session_open(
    scenario_path: *const c_char,
    out: *mut *mut reflex_session,
) -> reflex_status {
    guard(|| {
        let out = out_arg(out, "out")?;
        *out = std::ptr::null_mut();
        // SAFETY: forwarded contract.
        let path = unsafe { str_arg(scenario_path, "scenario_path") }?;
        // The host gets what `reflex run` does: the reactive controller in the loop.
        let options = SimOptions {
            react: true,
            ..Default::default()
        };
        let simulation =
            Simulation::open_with(std::path::Path::new(path), &options).map_err(sim_error)?;
        *out = Box::into_raw(Box::new(reflex_session {
            object: Poisonable {
                inner: simulation,
                poisoned: false,
            },
        }));
        Ok(())
    })
}

/// Advances the session by one time step (obstacles move, the robot moves, cameras capture
/// at their rates, the controller decides) and fills `*out`. Stepping a finished session is
/// allowed and changes nothing.
///
/// # Safety
/// `session` must be NULL or live; `out` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_session_step(
    session: *mut reflex_session,
    out: *mut reflex_session_status,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(session_object(session), "session", |sim| {
            let out = out_arg(out, "out")?;
            if !sim.is_finished() {
                sim.step().map_err(sim_error)?;
            }
            // The host reads the state; the event log stays with the simulation.
            let _ = sim.drain_events();
            *out = status_of(sim);
            Ok(())
        })
    }
}

fn status_of(sim: &Simulation) -> reflex_session_status {
    let (state, measured) = match sim.controller() {
        Some(c) => (
            c.state().into(),
            c.reactor().report().min_distance.unwrap_or(f64::INFINITY),
        ),
        None => (reflex_state::Uncontrolled, f64::INFINITY),
    };
    let true_min = sim
        .world()
        .obstacle_distances()
        .iter()
        .filter_map(|(_, d)| *d)
        .fold(f64::INFINITY, f64::min);
    reflex_session_status {
        time: sim.time(),
        step: sim.world().steps(),
        state,
        min_distance: measured,
        true_min_distance: true_min,
        contacts: sim.world().contacts(),
        done: sim.is_finished(),
    }
}

/// Frees a session. NULL is accepted and ignored.
///
/// # Safety
/// `session` must be NULL or a session from `reflex_session_open` not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_session_free(session: *mut reflex_session) {
    if !session.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: from Box::into_raw in reflex_session_open, freed once per the contract.
            drop(unsafe { Box::from_raw(session) });
        }));
    }
}
