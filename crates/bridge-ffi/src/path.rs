//! Planning through the C ABI: a collision-free, time-parameterised path for the engine's
//! robot around the obstacle points of its last processed frame.

use std::sync::Arc;
use std::time::Duration;

use reflex_core::CoreError;
use reflex_core::collision::{DisabledPairs, PairSampling};
use reflex_core::planning::{Budget, PlannedPath, Planner, PlannerConfig};

use crate::engine::{Engine, engine_object, reflex_engine};
use crate::guard::{guard, out_arg, slice_arg, with_object};
use crate::status::{FfiError, reflex_status};

/// A planned path: waypoints (joint vectors) and their time parameterisation. Opaque; free
/// with `reflex_path_free`.
#[allow(non_camel_case_types)]
pub struct reflex_path {
    path: PlannedPath,
    dof: usize,
}

fn planner(e: &mut Engine) -> Result<&mut Planner, FfiError> {
    if e.planner.is_none() {
        let model = Arc::new(e.pipeline.model().clone());
        // Computed once per engine, with its planner, when no SRDF was given.
        let disabled_pairs = match &e.disabled_pairs {
            Some(pairs) => pairs.clone(),
            None => DisabledPairs::compute(&model, &PairSampling::default())?.0,
        };
        let config = PlannerConfig {
            disabled_pairs,
            ..Default::default()
        };
        e.planner = Some(Planner::new(model, config)?);
    }
    Ok(e.planner.as_mut().expect("created above"))
}

/// Plans a collision-free path from joint vector `from` to `to` (`n` values each, equal to
/// `reflex_engine_dof`) around the obstacle points of the last processed frame, inflated by
/// the clearance, within `budget_s` seconds of wall-clock time. On success `*out` holds a new
/// path (free it with `reflex_path_free`); REFLEX_STATUS_PLANNING_FAILED when no path was
/// found in time or the start or goal is in collision; `*out` is NULL on any failure. A query
/// that runs out of time can end differently on a faster or slower machine; for answers that
/// are the same everywhere (tests, replays) use `reflex_engine_plan_checks`.
///
/// # Safety
/// `engine` must be NULL or live; `from` and `to` NULL or `n` readable doubles; `out` NULL
/// or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_plan(
    engine: *mut reflex_engine,
    from: *const f64,
    to: *const f64,
    n: usize,
    budget_s: f64,
    out: *mut *mut reflex_path,
) -> reflex_status {
    let budget = if budget_s.is_finite() && budget_s > 0.0 && budget_s <= 60.0 {
        Ok(Budget::Time(Duration::from_secs_f64(budget_s)))
    } else {
        Err(format!(
            "budget_s = {budget_s}: must be a number of seconds in (0, 60]"
        ))
    };
    // SAFETY: forwarded contract.
    unsafe { plan_with(engine, from, to, n, budget, out) }
}

/// As `reflex_engine_plan`, with a budget of `max_checks` configuration checks (planning and
/// exact validation together) instead of time: the same query gives the same path, or the
/// same failure, on every machine. `max_checks` must be in [1, 10^9].
///
/// # Safety
/// As `reflex_engine_plan`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_plan_checks(
    engine: *mut reflex_engine,
    from: *const f64,
    to: *const f64,
    n: usize,
    max_checks: u64,
    out: *mut *mut reflex_path,
) -> reflex_status {
    let budget = if (1..=1_000_000_000).contains(&max_checks) {
        Ok(Budget::Checks(max_checks))
    } else {
        Err(format!(
            "max_checks = {max_checks}: must be in [1, 1000000000]"
        ))
    };
    // SAFETY: forwarded contract.
    unsafe { plan_with(engine, from, to, n, budget, out) }
}

/// The body of both plan calls; `budget` is the checked budget or the message for a bad one.
///
/// # Safety
/// As `reflex_engine_plan`.
unsafe fn plan_with(
    engine: *mut reflex_engine,
    from: *const f64,
    to: *const f64,
    n: usize,
    budget: std::result::Result<Budget, String>,
    out: *mut *mut reflex_path,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let out = out_arg(out, "out")?;
            *out = std::ptr::null_mut();
            let from = slice_arg(from, n, "from")?;
            let to = slice_arg(to, n, "to")?;
            let budget = budget.map_err(|m| FfiError::new(reflex_status::InvalidArgument, m))?;
            // The planner works in the robot's base frame; the cameras see the world.
            let base_inv = e.pipeline.base().inverse();
            let points: Vec<[f32; 3]> = e
                .pipeline
                .obstacle_points()
                .points
                .iter()
                .map(|p| {
                    let q = base_inv * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    [q.x as f32, q.y as f32, q.z as f32]
                })
                .collect();
            let clearance = e.pipeline.config().detection.clearance as f32;
            let dof = e.pipeline.model().dof();
            let planner = planner(e)?;
            planner.set_obstacle_points(&points, clearance)?;
            let path = planner.plan(from, to, budget).map_err(|err| match err {
                CoreError::WrongLength { .. } | CoreError::JointValue { .. } => FfiError::from(err),
                other => FfiError::new(reflex_status::PlanningFailed, other.to_string()),
            })?;
            *out = Box::into_raw(Box::new(reflex_path { path, dof }));
            Ok(())
        })
    }
}

fn path_ref<'a>(path: *const reflex_path) -> Result<&'a reflex_path, FfiError> {
    if path.is_null() {
        return Err(FfiError::new(reflex_status::NullPointer, "path is NULL"));
    }
    // SAFETY: non-NULL; the caller guarantees a live path from reflex_engine_plan.
    Ok(unsafe { &*path })
}

/// Number of waypoints of a path (0 for NULL). Waypoints include the start and the goal.
///
/// # Safety
/// `path` must be NULL or a live path.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_len(path: *const reflex_path) -> usize {
    std::panic::catch_unwind(|| path_ref(path).map(|p| p.path.waypoints.len()).unwrap_or(0))
        .unwrap_or(0)
}

/// The joint count of every waypoint of a path (0 for NULL).
///
/// # Safety
/// `path` must be NULL or a live path.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_dof(path: *const reflex_path) -> usize {
    std::panic::catch_unwind(|| path_ref(path).map(|p| p.dof).unwrap_or(0)).unwrap_or(0)
}

/// Copies waypoint `index` (a joint vector of `n` = dof values) into `out`.
///
/// # Safety
/// `path` must be NULL or live; `out` NULL or `n` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_waypoint(
    path: *const reflex_path,
    index: usize,
    out: *mut f64,
    n: usize,
) -> reflex_status {
    guard(|| {
        let p = path_ref(path)?;
        let waypoint = p.path.waypoints.get(index).ok_or_else(|| {
            FfiError::new(
                reflex_status::OutOfRange,
                format!("waypoint {index}: the path has {}", p.path.waypoints.len()),
            )
        })?;
        write_joints(waypoint, p.dof, out, n)
    })
}

/// Duration of the time-parameterised path, seconds (0 for NULL).
///
/// # Safety
/// `path` must be NULL or a live path.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_duration(path: *const reflex_path) -> f64 {
    std::panic::catch_unwind(|| {
        path_ref(path)
            .map(|p| p.path.trajectory.duration())
            .unwrap_or(0.0)
    })
    .unwrap_or(0.0)
}

/// The joint vector at time `t` seconds along the path (clamped to its duration), within the
/// robot's velocity and acceleration limits.
///
/// # Safety
/// `path` must be NULL or live; `out` NULL or `n` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_sample(
    path: *const reflex_path,
    t: f64,
    out: *mut f64,
    n: usize,
) -> reflex_status {
    guard(|| {
        let p = path_ref(path)?;
        if !t.is_finite() {
            return Err(FfiError::new(
                reflex_status::InvalidArgument,
                format!("t = {t}: must be finite"),
            ));
        }
        let point = p
            .path
            .trajectory
            .sample(t)
            .ok_or_else(|| FfiError::new(reflex_status::Internal, "empty trajectory"))?;
        write_joints(&point.position, p.dof, out, n)
    })
}

fn write_joints(values: &[f64], dof: usize, out: *mut f64, n: usize) -> Result<(), FfiError> {
    if n != dof {
        return Err(FfiError::new(
            reflex_status::WrongLength,
            format!("joint vector: expected {dof} values, got {n}"),
        ));
    }
    if out.is_null() {
        return Err(FfiError::new(reflex_status::NullPointer, "out is NULL"));
    }
    // SAFETY: non-NULL, `n` writable doubles per the contract; `values` has `dof` = n entries.
    unsafe { std::ptr::copy_nonoverlapping(values.as_ptr(), out, n) };
    Ok(())
}

/// Frees a path. NULL is accepted and ignored.
///
/// # Safety
/// `path` must be NULL or a path from `reflex_engine_plan` not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_path_free(path: *mut reflex_path) {
    if !path.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: from Box::into_raw in reflex_engine_plan, freed once per the contract.
            drop(unsafe { Box::from_raw(path) });
        }));
    }
}
