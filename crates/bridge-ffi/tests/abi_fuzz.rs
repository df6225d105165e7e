//! Random sequences of C ABI calls with random arguments: the engine, its cameras, frames,
//! plans and paths, as a careless host would make them. Arguments are wrong in every way
//! a host can be wrong without lying about memory: NULL pointers, lengths that do not
//! match the robot or the camera, indices out of range, NaN, infinities, values beyond
//! the joint limits, garbage camera models and poses, zero and huge budgets. Every call
//! must return a status (a panic crossing the ABI aborts the process, which fails this
//! test); every failure must leave a message in `reflex_last_error`-readable state (checked
//! through the status being an error, not OK, where the arguments are known bad).
//!
//! `REFLEX_FUZZ_CALLS` sets the number of calls (default 20,000: the CI run); the note
//! reports the long runs. The sequence is seeded (`REFLEX_FUZZ_SEED`, default 1), so a
//! failure replays.

use std::ffi::CString;
use std::path::PathBuf;

use reflex::engine::{
    reflex_camera, reflex_engine, reflex_engine_add_camera, reflex_engine_capture_baseline,
    reflex_engine_config, reflex_engine_config_default, reflex_engine_dof, reflex_engine_free,
    reflex_engine_joint_positions, reflex_engine_link_count, reflex_engine_link_name,
    reflex_engine_new, reflex_engine_process_frame, reflex_engine_set_joint_positions,
    reflex_report,
};
use reflex::path::{
    reflex_engine_plan, reflex_engine_plan_checks, reflex_path, reflex_path_dof,
    reflex_path_duration, reflex_path_free, reflex_path_len, reflex_path_sample,
    reflex_path_waypoint,
};
use reflex::reflex_status;

/// The careless host's choices, from the planner's seeded generator (the same sequence for
/// a seed).
struct Rng(reflex_core::planning::Rng);

impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0.below(n.max(1) as usize) as u64
    }
    fn chance(&mut self, percent: u64) -> bool {
        self.below(100) < percent
    }
    fn unit(&mut self) -> f64 {
        self.0.next_f64()
    }
    /// A value a careless host might send: mostly plausible, sometimes absurd.
    fn value(&mut self, plausible: f64) -> f64 {
        match self.below(12) {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => 1e300,
            4 => -0.0,
            5 => f64::MIN_POSITIVE,
            _ => (self.unit() * 2.0 - 1.0) * plausible,
        }
    }
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A camera looking down at the cell (valid), or one wrong in some field.
fn camera(rng: &mut Rng, valid: bool) -> reflex_camera {
    let mut pose = [0.0f64; 16];
    // Looking down from 2 m: camera Z (forward) along world -Z.
    pose[0] = 1.0;
    pose[5] = -1.0;
    pose[10] = -1.0;
    pose[3] = 0.4;
    pose[11] = 2.0;
    pose[15] = 1.0;
    let mut c = reflex_camera {
        width: 16,
        height: 12,
        fov_deg: 60.0,
        fov_axis: 0,
        fx: 0.0,
        fy: 0.0,
        cx: 0.0,
        cy: 0.0,
        depth_kind: 0,
        min_range: 0.1,
        max_range: 5.0,
        camera_to_world: pose,
    };
    if valid {
        return c;
    }
    match rng.below(9) {
        0 => c.width = rng.below(3) as u32 * 100_000,
        1 => c.height = 0,
        2 => c.fov_deg = rng.value(400.0),
        3 => c.fov_axis = rng.below(10) as u32,
        4 => {
            c.fx = rng.value(500.0);
            c.fy = rng.value(500.0);
        }
        5 => c.depth_kind = rng.below(7) as u32,
        6 => (c.min_range, c.max_range) = (rng.value(5.0), rng.value(5.0)),
        7 => c.camera_to_world[rng.below(16) as usize] = rng.value(10.0),
        _ => c.camera_to_world = [0.0; 16],
    }
    c
}

/// A joint vector of `n` values, within the limits of the arm (about +-3) or not.
fn joints(rng: &mut Rng, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| {
            if rng.chance(85) {
                (rng.unit() * 2.0 - 1.0) * 1.5
            } else {
                rng.value(10.0)
            }
        })
        .collect()
}

/// The pointer of `v`, or NULL now and then.
fn ptr_or_null<T>(rng: &mut Rng, v: &[T]) -> *const T {
    if rng.chance(5) {
        std::ptr::null()
    } else {
        v.as_ptr()
    }
}

#[test]
fn random_call_sequences_never_crash_and_bad_arguments_are_errors() {
    let calls = env_or("REFLEX_FUZZ_CALLS", 20_000);
    let mut rng = Rng(reflex_core::planning::Rng::new(env_or(
        "REFLEX_FUZZ_SEED",
        1,
    )));
    let urdf = CString::new(
        repo()
            .join("assets/robots/reflex_arm6.urdf")
            .to_string_lossy()
            .as_bytes(),
    )
    .unwrap();
    let mut config: reflex_engine_config = unsafe { std::mem::zeroed() };
    // SAFETY: a writable config.
    assert_eq!(
        unsafe { reflex_engine_config_default(&mut config) },
        reflex_status::Ok
    );
    config.urdf_path = urdf.as_ptr();
    let mut engine: *mut reflex_engine = std::ptr::null_mut();
    // SAFETY: valid config and out pointer.
    assert_eq!(
        unsafe { reflex_engine_new(&config, &mut engine) },
        reflex_status::Ok
    );
    let mut cameras: Vec<(u32, usize)> = Vec::new();
    let mut path: *mut reflex_path = std::ptr::null_mut();
    let dof = 6usize;
    let (mut made, mut errors) = (0u64, 0u64);
    for call in 0..calls {
        made += 1;
        // Each arm of the match is one ABI call (a few make a second to set up the first).
        let status = match rng.below(100) {
            0..=7 => {
                let mut out = 0usize;
                let given = !rng.chance(10);
                let out_ptr: *mut usize = if given {
                    &mut out
                } else {
                    std::ptr::null_mut()
                };
                let e = if rng.chance(10) {
                    std::ptr::null_mut()
                } else {
                    engine
                };
                // SAFETY: NULL or live engine; NULL or writable out.
                let s = unsafe {
                    if rng.chance(50) {
                        reflex_engine_dof(e, out_ptr)
                    } else {
                        reflex_engine_link_count(e, out_ptr)
                    }
                };
                if s == reflex_status::Ok && given {
                    assert!(out == dof || out == 8, "dof {out} or 8 links");
                }
                s
            }
            8..=14 => {
                let len = rng.below(70) as usize;
                let mut buf = vec![0 as std::ffi::c_char; len.max(1)];
                let index = if rng.chance(80) {
                    rng.below(10) as usize
                } else {
                    usize::MAX - rng.below(3) as usize
                };
                let b = if rng.chance(10) {
                    std::ptr::null_mut()
                } else {
                    buf.as_mut_ptr()
                };
                // SAFETY: `b` is NULL or `len` writable chars.
                unsafe { reflex_engine_link_name(engine, index, b, len) }
            }
            15..=19 => {
                let valid = rng.chance(40) && cameras.len() < 4;
                let c = camera(&mut rng, valid);
                let mut id = u32::MAX;
                let cp: *const reflex_camera = if rng.chance(5) { std::ptr::null() } else { &c };
                // SAFETY: NULL or a readable camera; writable id.
                let s = unsafe { reflex_engine_add_camera(engine, cp, &mut id) };
                if s == reflex_status::Ok {
                    assert!(!cp.is_null());
                    cameras.push((id, (c.width * c.height) as usize));
                }
                s
            }
            20..=34 => {
                let n = if rng.chance(80) {
                    dof
                } else {
                    rng.below(10) as usize
                };
                let q = joints(&mut rng, n);
                let p = ptr_or_null(&mut rng, &q);
                // SAFETY: NULL or `n` readable doubles.
                let s = unsafe { reflex_engine_set_joint_positions(engine, p, n) };
                if n != dof || p.is_null() || q.iter().any(|v| !v.is_finite()) {
                    assert_ne!(s, reflex_status::Ok, "bad joints accepted: {q:?}");
                }
                s
            }
            35..=39 => {
                let n = if rng.chance(80) {
                    dof
                } else {
                    rng.below(10) as usize
                };
                let mut out = vec![0.0; n.max(1)];
                // SAFETY: `n` writable doubles.
                unsafe { reflex_engine_joint_positions(engine, out.as_mut_ptr(), n) }
            }
            40..=64 => {
                let (id, size) = if cameras.is_empty() || rng.chance(10) {
                    (rng.below(6) as u32, 192)
                } else {
                    cameras[rng.below(cameras.len() as u64) as usize]
                };
                let len = if rng.chance(85) {
                    size
                } else {
                    rng.below(400) as usize
                };
                let depth: Vec<f32> = (0..len)
                    .map(|_| match rng.below(20) {
                        0 => f32::NAN,
                        1 => f32::INFINITY,
                        2 => -1.0,
                        3 => 0.0,
                        _ => 1.0 + rng.unit() as f32,
                    })
                    .collect();
                let d = ptr_or_null(&mut rng, &depth);
                let mut report: reflex_report = unsafe { std::mem::zeroed() };
                // SAFETY: `len` readable floats or NULL; writable report.
                unsafe {
                    if rng.chance(20) {
                        reflex_engine_capture_baseline(engine, id, d, len)
                    } else {
                        let r: *mut reflex_report = if rng.chance(5) {
                            std::ptr::null_mut()
                        } else {
                            &mut report
                        };
                        reflex_engine_process_frame(engine, id, d, len, r)
                    }
                }
            }
            65..=69 => {
                let n = if rng.chance(85) {
                    dof
                } else {
                    rng.below(9) as usize
                };
                let (from, to) = (joints(&mut rng, n), joints(&mut rng, n));
                if !path.is_null() && rng.chance(50) {
                    // SAFETY: a path from the plan calls, freed once.
                    unsafe { reflex_path_free(path) };
                    path = std::ptr::null_mut();
                }
                let mut out: *mut reflex_path = std::ptr::null_mut();
                let out_ptr: *mut *mut reflex_path = if rng.chance(5) {
                    std::ptr::null_mut()
                } else {
                    &mut out
                };
                // SAFETY: NULL or `n` readable doubles each; NULL or writable out.
                let s = unsafe {
                    if rng.chance(70) {
                        reflex_engine_plan_checks(
                            engine,
                            ptr_or_null(&mut rng, &from),
                            ptr_or_null(&mut rng, &to),
                            n,
                            rng.below(3000),
                            out_ptr,
                        )
                    } else {
                        let budget = if rng.chance(70) {
                            0.002
                        } else {
                            rng.value(100.0)
                        };
                        reflex_engine_plan(
                            engine,
                            ptr_or_null(&mut rng, &from),
                            ptr_or_null(&mut rng, &to),
                            n,
                            budget,
                            out_ptr,
                        )
                    }
                };
                assert_eq!(s == reflex_status::Ok, !out.is_null(), "a path iff OK");
                if !out.is_null() {
                    if !path.is_null() {
                        // SAFETY: the previous path, freed once.
                        unsafe { reflex_path_free(path) };
                    }
                    path = out;
                }
                s
            }
            _ => {
                let p = if rng.chance(10) {
                    std::ptr::null()
                } else {
                    path.cast_const()
                };
                // SAFETY: NULL or the live path; buffers of the lengths given.
                unsafe {
                    match rng.below(5) {
                        0 => {
                            let len = reflex_path_len(p);
                            let d = reflex_path_dof(p);
                            if p.is_null() {
                                assert_eq!((len, d), (0, 0));
                            }
                            reflex_status::Ok
                        }
                        1 => {
                            let t = reflex_path_duration(p);
                            assert!(p.is_null() || t >= 0.0, "{t}");
                            reflex_status::Ok
                        }
                        2 | 3 => {
                            let n = if rng.chance(80) {
                                dof
                            } else {
                                rng.below(9) as usize
                            };
                            let mut out = vec![0.0; n.max(1)];
                            let index = rng.below(12) as usize;
                            reflex_path_waypoint(p, index, out.as_mut_ptr(), n)
                        }
                        _ => {
                            let n = if rng.chance(80) {
                                dof
                            } else {
                                rng.below(9) as usize
                            };
                            let mut out = vec![0.0; n.max(1)];
                            reflex_path_sample(p, rng.value(10.0), out.as_mut_ptr(), n)
                        }
                    }
                }
            }
        };
        if status != reflex_status::Ok {
            errors += 1;
        }
        if call % 5000 == 4999 && rng.chance(30) {
            // Start over now and then: a fresh engine, cameras added again.
            // SAFETY: live handles, freed once.
            unsafe {
                reflex_path_free(path);
                reflex_engine_free(engine);
            }
            path = std::ptr::null_mut();
            cameras.clear();
            engine = std::ptr::null_mut();
            // SAFETY: valid config and out pointer.
            assert_eq!(
                unsafe { reflex_engine_new(&config, &mut engine) },
                reflex_status::Ok
            );
        }
    }
    // SAFETY: live handles, freed once; NULL is accepted.
    unsafe {
        reflex_path_free(path);
        reflex_engine_free(engine);
        reflex_engine_free(std::ptr::null_mut());
    }
    eprintln!("{made} ABI calls, {errors} of them errors, no crash");
    assert!(
        errors > made / 20 && errors < made,
        "both outcomes occur: {errors} of {made}"
    );
}
