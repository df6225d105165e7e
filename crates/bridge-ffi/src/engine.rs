//! The engine: host-driven perception and detection over one robot and its cameras.

use std::ffi::c_char;
use std::path::PathBuf;

use reflex_core::collision::{DetectionParams, DisabledPairs, NamedState, Verdict};
use reflex_core::filtering::{RobotFilterParams, StaticFilterConfig, StaticMethod};
use reflex_core::math::pose_from_row_major_4x4;
use reflex_core::pipeline::{Pipeline, PipelineConfig};
use reflex_core::robot::{LoadOptions, PackageRoots, RobotModel};
use reflex_core::sensing::{CameraModel, DepthKind, FovAxis, Intrinsics};
use reflex_core::{CoreError, Pose};

use crate::guard::{Poisonable, copy_str, guard, out_arg, slice_arg, str_arg, with_object};
use crate::status::{FfiError, reflex_status};

/// The static-environment filter method.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_static_method {
    /// Radius rule on a voxel grid (exact, O(N)). The default.
    Voxel = 0,
    /// Radius rule on a k-d tree (exact, O(N log M)).
    Kdtree = 1,
    /// Per-pixel depth against the baseline (fixed cameras, O(N)).
    Pixel = 2,
    /// The report's brute force, O(N x M): for comparisons only.
    Reference = 3,
}

/// Parameters of a new engine. Fill with `reflex_engine_config_default`, then set `urdf_path`.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_engine_config {
    /// Path of the robot's URDF file (UTF-8, NUL-terminated). Required.
    pub urdf_path: *const c_char,
    /// Folders searched for `package://NAME/...` mesh URIs, in order (UTF-8 strings); may be
    /// NULL when `package_root_count` is 0. ROS_PACKAGE_PATH and AMENT_PREFIX_PATH follow.
    pub package_roots: *const *const c_char,
    /// Number of entries in `package_roots`.
    pub package_root_count: usize,
    /// The robot's base in the world, 4x4 row-major; NULL for the identity.
    pub base_to_world: *const f64,
    /// Padding around the robot for the robot filter, metres (default 0.03).
    pub padding: f64,
    /// Below this distance an obstacle point is a near miss, metres (default 0.10).
    pub clearance: f64,
    /// A point within this distance of the static baseline is static, metres (default 0.02).
    pub static_radius: f64,
    /// The static filter, a `reflex_static_method` value (default voxel). An integer, so that
    /// a wrong value from a host is an error, not undefined behaviour.
    pub static_method: u32,
    /// Path of the robot's SRDF (UTF-8, NUL-terminated): its `disable_collisions` pairs are
    /// not checked for self-collision by `reflex_engine_plan`, and its named state (`home`,
    /// `ready`, `default` or its first `group_state`) is the engine's starting joint state.
    /// NULL (the default): the pairs are computed from the URDF at the first planning call,
    /// as MoveIt's setup assistant does (adjacent links, pairs touching at home, always or
    /// never over 10,000 samples), and the engine starts at home (zero clamped into the
    /// limits).
    pub srdf_path: *const c_char,
}

/// How a camera's field of view is measured.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_fov_axis {
    /// Across the image diagonal (the Kinect v2 convention of the report).
    Diagonal = 0,
    /// Across the image width.
    Horizontal = 1,
    /// Across the image height.
    Vertical = 2,
}

/// What a depth value measures.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_depth_kind {
    /// Distance along the pixel's ray from the optical centre.
    Radial = 0,
    /// Distance along the optical axis (Z), as RealSense and ROS depth images give.
    Planar = 1,
}

/// A depth camera. Camera frame: X down the image rows, Y to the image's left, Z forward.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_camera {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Field of view in degrees across `fov_axis`; 0 to use `fx, fy, cx, cy` instead.
    pub fov_deg: f64,
    /// The axis `fov_deg` spans, a `reflex_fov_axis` value.
    pub fov_axis: u32,
    /// Focal lengths and principal point, pixels (used when `fov_deg` is 0).
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// What depth values measure, a `reflex_depth_kind` value.
    pub depth_kind: u32,
    /// Valid depth range, metres; values outside give no point. `max_range` 0 means no limit.
    pub min_range: f64,
    pub max_range: f64,
    /// The camera's pose in the world, 4x4 row-major (`P_world = T * P_camera`).
    pub camera_to_world: [f64; 16],
}

/// Clear, near miss or collision.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum reflex_detection {
    /// No obstacle point closer than the clearance.
    Clear = 0,
    /// An obstacle point closer than the clearance.
    NearMiss = 1,
    /// An obstacle point inside a link.
    Collision = 2,
}

/// The result of one processed frame.
#[allow(non_camel_case_types)]
#[repr(C)]
#[derive(Debug, Clone, Copy)]
pub struct reflex_report {
    /// Clear, near miss or collision.
    pub state: reflex_detection,
    /// Smallest distance between the robot and an obstacle point, metres; INFINITY when no
    /// obstacle point is within 1 m of the robot.
    pub min_distance: f64,
    /// Index of the closest link (see `reflex_engine_link_name`), -1 when none.
    pub link_index: i32,
    /// Closest point on that link, world frame, metres (zeros when none).
    pub closest_on_link: [f64; 3],
    /// The obstacle point, world frame, metres (zeros when none).
    pub closest_obstacle: [f64; 3],
    /// Points back-projected from valid pixels.
    pub points_generated: usize,
    /// Points left after the robot filter.
    pub after_robot_filter: usize,
    /// Points left after the static filter.
    pub after_static_filter: usize,
    /// Points left after dropping noise clusters: the obstacle points.
    pub obstacle_points: usize,
    /// Number of obstacle clusters.
    pub clusters: usize,
    /// Processing time of the frame, seconds.
    pub seconds: f64,
}

pub struct Engine {
    pub(crate) pipeline: Pipeline,
    /// Created at the first planning call.
    pub(crate) planner: Option<reflex_core::planning::Planner>,
    /// The SRDF's pairs; `None` without an SRDF: computed with the planner.
    pub(crate) disabled_pairs: Option<DisabledPairs>,
    /// Reused between frames: processing a frame allocates nothing.
    report: reflex_core::pipeline::FrameReport,
}

/// An engine: one robot model and its cameras. Opaque; create with `reflex_engine_new`.
#[allow(non_camel_case_types)]
pub struct reflex_engine {
    object: Poisonable<Engine>,
}

pub(crate) fn engine_object(p: *mut reflex_engine) -> *mut Poisonable<Engine> {
    if p.is_null() {
        std::ptr::null_mut()
    } else {
        // SAFETY: only the address of a field is taken; the caller guarantees `p` is live.
        unsafe { &raw mut (*p).object }
    }
}

fn positive(name: &str, v: f64, allow_zero: bool) -> Result<f64, FfiError> {
    if v.is_finite() && (v > 0.0 || (allow_zero && v == 0.0)) {
        Ok(v)
    } else {
        Err(FfiError::new(
            reflex_status::InvalidArgument,
            format!(
                "{name} = {v}: must be a finite number {} 0",
                if allow_zero { ">=" } else { ">" }
            ),
        ))
    }
}

fn pose_arg(m: &[f64; 16], name: &str) -> Result<Pose, FfiError> {
    pose_from_row_major_4x4(m).ok_or_else(|| {
        FfiError::new(
            reflex_status::InvalidArgument,
            format!("{name} is not a rigid transform (orthonormal rotation with determinant 1, last row 0 0 0 1)"),
        )
    })
}

/// Fills `out` with the default parameters (NULL paths, so no SRDF, padding 0.03 m,
/// clearance 0.10 m, static radius 0.02 m, voxel method).
///
/// # Safety
/// `out` must be NULL or point to writable memory for a `reflex_engine_config`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_config_default(
    out: *mut reflex_engine_config,
) -> reflex_status {
    guard(|| {
        *out_arg(out, "out")? = reflex_engine_config {
            urdf_path: std::ptr::null(),
            package_roots: std::ptr::null(),
            package_root_count: 0,
            base_to_world: std::ptr::null(),
            padding: 0.03,
            clearance: 0.10,
            static_radius: 0.02,
            static_method: reflex_static_method::Voxel as u32,
            srdf_path: std::ptr::null(),
        };
        Ok(())
    })
}

/// Creates an engine: loads the URDF (and its meshes) and the SRDF if given, and checks every
/// parameter; a bad SRDF (missing, invalid XML, naming a link the URDF lacks) is
/// REFLEX_STATUS_MODEL with a message naming the file. On success
/// `*out` holds a new engine that the caller frees with `reflex_engine_free`; on failure
/// `*out` is set to NULL.
///
/// # Safety
/// `config` must be NULL or point to a valid `reflex_engine_config` whose pointers follow its
/// documentation; `out` must be NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_new(
    config: *const reflex_engine_config,
    out: *mut *mut reflex_engine,
) -> reflex_status {
    guard(|| {
        let out = out_arg(out, "out")?;
        *out = std::ptr::null_mut();
        if config.is_null() {
            return Err(FfiError::new(reflex_status::NullPointer, "config is NULL"));
        }
        // SAFETY: non-NULL, valid per the contract.
        let c = unsafe { &*config };
        // SAFETY: per the contract, a NUL-terminated string or NULL.
        let urdf = unsafe { str_arg(c.urdf_path, "config->urdf_path") }?;
        // SAFETY: per the contract, `package_root_count` string pointers or NULL.
        let roots = unsafe {
            slice_arg(
                c.package_roots,
                c.package_root_count,
                "config->package_roots",
            )
        }?;
        let mut package_roots = Vec::with_capacity(roots.len());
        for (i, &root) in roots.iter().enumerate() {
            // SAFETY: each entry is a NUL-terminated string per the contract.
            package_roots.push(PathBuf::from(unsafe {
                str_arg(root, &format!("config->package_roots[{i}]"))
            }?));
        }
        let base = if c.base_to_world.is_null() {
            Pose::identity()
        } else {
            // SAFETY: non-NULL, 16 doubles per the contract.
            let m: &[f64; 16] = unsafe { &*(c.base_to_world as *const [f64; 16]) };
            pose_arg(m, "config->base_to_world")?
        };
        let padding = positive("config->padding", c.padding, true)?;
        let clearance = positive("config->clearance", c.clearance, true)?;
        let radius = positive("config->static_radius", c.static_radius, false)?;
        let method = match c.static_method {
            0 => StaticMethod::Voxel,
            1 => StaticMethod::KdTree,
            2 => StaticMethod::Pixel,
            3 => StaticMethod::Reference,
            other => {
                return Err(FfiError::new(
                    reflex_status::InvalidArgument,
                    format!("config->static_method = {other} is not a reflex_static_method"),
                ));
            }
        };
        let options = LoadOptions {
            package_roots: PackageRoots::with_environment(package_roots),
            ..Default::default()
        };
        let model = RobotModel::from_urdf_file(std::path::Path::new(urdf), &options)?;
        let (disabled_pairs, start) = if c.srdf_path.is_null() {
            (None, None)
        } else {
            // SAFETY: non-NULL, a NUL-terminated string per the contract.
            let srdf = unsafe { str_arg(c.srdf_path, "config->srdf_path") }?;
            let model_error = |e: CoreError| {
                FfiError::new(reflex_status::Model, format!("config->srdf_path: {e}"))
            };
            let path = std::path::Path::new(srdf);
            let pairs = DisabledPairs::from_srdf_file(path, &model).map_err(model_error)?;
            // The SRDF's named state (home, ready, default or its first) is the start.
            let states = NamedState::from_srdf_file(path, &model).map_err(model_error)?;
            let start = match NamedState::start_state(&states) {
                Some(state) => Some(model.positions_from_named(&state.joints).map_err(|e| {
                    FfiError::new(
                        reflex_status::Model,
                        format!("config->srdf_path: group_state '{}': {e}", state.name),
                    )
                })?),
                None => None,
            };
            (Some(pairs), start)
        };
        let config = PipelineConfig {
            robot_filter: RobotFilterParams {
                padding,
                ..Default::default()
            },
            static_method: method,
            static_filter: StaticFilterConfig {
                radius: radius as f32,
                ..Default::default()
            },
            detection: DetectionParams {
                clearance,
                horizon: clearance.max(1.0),
            },
            ..Default::default()
        };
        let mut pipeline = Pipeline::new(model, base, config)?;
        if let Some(q) = &start {
            pipeline.set_joint_positions(q)?;
        }
        let engine = Box::new(reflex_engine {
            object: Poisonable {
                inner: Engine {
                    pipeline,
                    planner: None,
                    disabled_pairs,
                    report: Default::default(),
                },
                poisoned: false,
            },
        });
        *out = Box::into_raw(engine);
        Ok(())
    })
}

/// Frees an engine. NULL is accepted and ignored. The pointer is invalid afterwards.
///
/// # Safety
/// `engine` must be NULL or a pointer from `reflex_engine_new` not freed before.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_free(engine: *mut reflex_engine) {
    if !engine.is_null() {
        // A panic in a destructor must not unwind into C either.
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: from Box::into_raw in reflex_engine_new, freed once per the contract.
            drop(unsafe { Box::from_raw(engine) });
        }));
    }
}

/// Number of values in a joint vector (the robot's independent joints, URDF order).
///
/// # Safety
/// `engine` must be NULL or live; `out` must be NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_dof(
    engine: *mut reflex_engine,
    out: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            *out_arg(out, "out")? = e.pipeline.model().dof();
            Ok(())
        })
    }
}

/// Number of links (link indices run from 0 to this minus 1).
///
/// # Safety
/// `engine` must be NULL or live; `out` must be NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_link_count(
    engine: *mut reflex_engine,
    out: *mut usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            *out_arg(out, "out")? = e.pipeline.model().links().len();
            Ok(())
        })
    }
}

/// Copies the name of link `index` into `buf` (UTF-8, NUL-terminated). When `len` is too
/// small the name is truncated and REFLEX_STATUS_WRONG_LENGTH is returned.
///
/// # Safety
/// `engine` must be NULL or live; `buf` must be NULL or point to `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_link_name(
    engine: *mut reflex_engine,
    index: usize,
    buf: *mut c_char,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let links = e.pipeline.model().links();
            let link = links.get(index).ok_or_else(|| {
                FfiError::new(
                    reflex_status::OutOfRange,
                    format!("link index {index}: the robot has {} links", links.len()),
                )
            })?;
            if buf.is_null() {
                return Err(FfiError::new(reflex_status::NullPointer, "buf is NULL"));
            }
            let full = copy_str(&link.name, buf, len);
            if full + 1 > len {
                return Err(FfiError::new(
                    reflex_status::WrongLength,
                    format!(
                        "buffer of {len} bytes is too small for link name '{}' ({} bytes with NUL)",
                        link.name,
                        full + 1
                    ),
                ));
            }
            Ok(())
        })
    }
}

/// Adds a camera; `*out_id` receives its id (0, 1, ... in order of addition).
///
/// # Safety
/// `engine` must be NULL or live; `camera` NULL or valid; `out_id` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_add_camera(
    engine: *mut reflex_engine,
    camera: *const reflex_camera,
    out_id: *mut u32,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let out_id = out_arg(out_id, "out_id")?;
            if camera.is_null() {
                return Err(FfiError::new(reflex_status::NullPointer, "camera is NULL"));
            }
            let c = &*camera;
            let depth = match c.depth_kind {
                0 => DepthKind::Radial,
                1 => DepthKind::Planar,
                other => {
                    return Err(FfiError::new(
                        reflex_status::InvalidArgument,
                        format!("camera->depth_kind = {other} is not a reflex_depth_kind"),
                    ));
                }
            };
            let model = if c.fov_deg != 0.0 {
                let axis = match c.fov_axis {
                    0 => FovAxis::Diagonal,
                    1 => FovAxis::Horizontal,
                    2 => FovAxis::Vertical,
                    other => {
                        return Err(FfiError::new(
                            reflex_status::InvalidArgument,
                            format!("camera->fov_axis = {other} is not a reflex_fov_axis"),
                        ));
                    }
                };
                CameraModel::from_fov(c.width, c.height, c.fov_deg.to_radians(), axis, depth)
            } else {
                CameraModel::from_intrinsics(
                    c.width,
                    c.height,
                    Intrinsics {
                        fx: c.fx,
                        fy: c.fy,
                        cx: c.cx,
                        cy: c.cy,
                    },
                    depth,
                )
            }
            .map_err(camera_error)?;
            let max = if c.max_range == 0.0 {
                f64::INFINITY
            } else {
                c.max_range
            };
            let model = model.with_range(c.min_range, max).map_err(camera_error)?;
            let pose = pose_arg(&c.camera_to_world, "camera->camera_to_world")?;
            let id = e.pipeline.add_camera(model, pose)?;
            *out_id = u32::try_from(id)
                .map_err(|_| FfiError::new(reflex_status::Internal, "too many cameras"))?;
            Ok(())
        })
    }
}

fn camera_error(e: CoreError) -> FfiError {
    FfiError::new(reflex_status::InvalidArgument, e.to_string())
}

/// Sets the robot's joint state (`len` must equal `reflex_engine_dof`; radians or metres,
/// within the URDF limits). Later frames are filtered and checked at this state.
///
/// # Safety
/// `engine` must be NULL or live; `positions` NULL or `len` readable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_set_joint_positions(
    engine: *mut reflex_engine,
    positions: *const f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let q = slice_arg(positions, len, "positions")?;
            e.pipeline.set_joint_positions(q)?;
            Ok(())
        })
    }
}

/// Copies the robot's current joint state into `out` (`len` must equal `reflex_engine_dof`).
/// A new engine starts at home: zero clamped into each joint's limits (the Panda's fourth
/// joint, for one, cannot be at zero). Home is within the limits, not necessarily free of
/// self-collision (the Panda's fingers touch its link 5 there): plan from the robot's
/// measured joints.
///
/// # Safety
/// `engine` must be NULL or live; `out` NULL or `len` writable doubles.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_joint_positions(
    engine: *mut reflex_engine,
    out: *mut f64,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let q = e.pipeline.joint_positions();
            if out.is_null() {
                return Err(FfiError::new(reflex_status::NullPointer, "out is NULL"));
            }
            if len != q.len() {
                return Err(FfiError::new(
                    reflex_status::WrongLength,
                    format!("len is {len}, the robot has {} joints", q.len()),
                ));
            }
            // SAFETY: non-NULL, `len` writable doubles per the contract.
            std::slice::from_raw_parts_mut(out, len).copy_from_slice(q);
            Ok(())
        })
    }
}

fn camera_index(e: &Engine, camera: u32) -> Result<usize, FfiError> {
    let count = e.pipeline.camera_count();
    if camera as usize >= count {
        return Err(FfiError::new(
            reflex_status::UnknownCamera,
            format!("camera id {camera} does not exist ({count} camera(s) added)"),
        ));
    }
    Ok(camera as usize)
}

/// Captures the static baseline of a camera from one depth frame of the empty cell (metres,
/// row-major, `width * height` values), with the robot at its current joint state (its
/// pixels are masked out). Replaces any previous baseline. The frame is read in place.
///
/// # Safety
/// `engine` must be NULL or live; `depth` NULL or `len` readable floats.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_capture_baseline(
    engine: *mut reflex_engine,
    camera: u32,
    depth: *const f32,
    len: usize,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let camera = camera_index(e, camera)?;
            let depth = slice_arg(depth, len, "depth")?;
            e.pipeline.capture_baseline(camera, &[depth])?;
            Ok(())
        })
    }
}

/// Processes one depth frame of a camera: back-projection, robot filter, static filter,
/// noise clusters and detection. Fills `*out`. The frame is read in place and not kept.
///
/// # Safety
/// `engine` must be NULL or live; `depth` NULL or `len` readable floats; `out` NULL or
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_process_frame(
    engine: *mut reflex_engine,
    camera: u32,
    depth: *const f32,
    len: usize,
    out: *mut reflex_report,
) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |e| {
            let out = out_arg(out, "out")?;
            let camera = camera_index(e, camera)?;
            let depth = slice_arg(depth, len, "depth")?;
            e.pipeline
                .process_into(camera, depth, &mut e.report)
                .map_err(|err| match err {
                    CoreError::StaticFilter(m) if m.contains("no static baseline") => {
                        FfiError::new(reflex_status::NoBaseline, m)
                    }
                    other => other.into(),
                })?;
            let report = &e.report;
            let d = &report.detection;
            let closest = d.closest;
            *out = reflex_report {
                state: match d.verdict {
                    Verdict::Clear => reflex_detection::Clear,
                    Verdict::NearMiss => reflex_detection::NearMiss,
                    Verdict::Collision => reflex_detection::Collision,
                },
                min_distance: d.min_distance,
                link_index: closest.map(|c| c.link as i32).unwrap_or(-1),
                closest_on_link: closest
                    .map(|c| [c.on_link.x, c.on_link.y, c.on_link.z])
                    .unwrap_or([0.0; 3]),
                closest_obstacle: closest
                    .map(|c| [c.obstacle.x, c.obstacle.y, c.obstacle.z])
                    .unwrap_or([0.0; 3]),
                points_generated: report.points_generated,
                after_robot_filter: report.after_robot_filter,
                after_static_filter: report.after_static_filter,
                obstacle_points: report.obstacle_points,
                clusters: report.clusters,
                seconds: report.times.total(),
            };
            Ok(())
        })
    }
}

/// Deliberately panics inside the engine, so that the tests can check the handling of
/// REFLEX_STATUS_PANIC and REFLEX_STATUS_POISONED: the engine refuses every later call.
///
/// Test-only: compiled with the `testing` feature alone (`make -C bindings/c test` builds such a
/// library apart from the production one), left out of reflex.h by cbindgen.toml and declared in
/// `bindings/c/tests/test_hooks.h`.
///
/// # Safety
/// `engine` must be NULL or live.
#[cfg(feature = "testing")]
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_engine_debug_panic(engine: *mut reflex_engine) -> reflex_status {
    // SAFETY: forwarded contract.
    unsafe {
        with_object(engine_object(engine), "engine", |_| {
            panic!("reflex_engine_debug_panic was called")
        })
    }
}
