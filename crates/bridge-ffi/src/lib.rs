//! # reflex-ffi: the C ABI of Reflex
//!
//! The boundary that C, C++ and C# hosts link against: `libreflex.so` / `libreflex.a` and the
//! header `bindings/c/include/reflex.h`, generated from this crate by cbindgen and checked in
//! CI. It contains no algorithms: it checks arguments, converts types and calls `reflex-core`
//! and `reflex-app`.
//!
//! Rules every function follows:
//! - a `reflex_status` result (`REFLEX_STATUS_OK` = 0, values never reused) and a per-thread
//!   message in `reflex_last_error`;
//! - no panic crosses the boundary: each call is caught, returns `REFLEX_STATUS_PANIC`, and
//!   the object it happened in refuses later calls with `REFLEX_STATUS_POISONED`;
//! - NULL pointers, wrong lengths, non-UTF-8 strings, NaN parameters and unknown ids are
//!   statuses, never undefined behaviour;
//! - host buffers are read in place during the call and never kept;
//! - opaque handles: one thread at a time per object, distinct objects in parallel.

use std::ffi::c_char;

mod guard;
mod last_error;
mod status;

pub mod controller;
pub mod engine;
pub mod path;
pub mod session;
pub mod sim;

pub use status::reflex_status;

/// Version of the ABI described by reflex.h; bumped on any incompatible change.
pub const REFLEX_ABI_VERSION: u32 = 2;

/// The library's version, e.g. "0.1.0" (static, NUL-terminated, never freed).
#[unsafe(no_mangle)]
pub extern "C" fn reflex_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The ABI version (`REFLEX_ABI_VERSION` of the header the library was built with). A host
/// compares it with the header's value at start-up.
#[unsafe(no_mangle)]
pub extern "C" fn reflex_abi_version() -> u32 {
    REFLEX_ABI_VERSION
}

/// The C name of a status, e.g. "REFLEX_STATUS_OK" (static, never freed); "UNKNOWN" for a
/// value that is not a status.
#[unsafe(no_mangle)]
pub extern "C" fn reflex_status_name(status: u32) -> *const c_char {
    let name: &'static str = match status {
        0 => "REFLEX_STATUS_OK\0",
        1 => "REFLEX_STATUS_NULL_POINTER\0",
        2 => "REFLEX_STATUS_INVALID_ARGUMENT\0",
        3 => "REFLEX_STATUS_WRONG_LENGTH\0",
        4 => "REFLEX_STATUS_INVALID_UTF8\0",
        5 => "REFLEX_STATUS_IO\0",
        6 => "REFLEX_STATUS_MODEL\0",
        7 => "REFLEX_STATUS_UNKNOWN_CAMERA\0",
        8 => "REFLEX_STATUS_NO_BASELINE\0",
        9 => "REFLEX_STATUS_PLANNING_FAILED\0",
        10 => "REFLEX_STATUS_SCENARIO\0",
        11 => "REFLEX_STATUS_OUT_OF_RANGE\0",
        12 => "REFLEX_STATUS_PANIC\0",
        13 => "REFLEX_STATUS_POISONED\0",
        14 => "REFLEX_STATUS_INTERNAL\0",
        15 => "REFLEX_STATUS_OUT_OF_ORDER\0",
        _ => "UNKNOWN\0",
    };
    name.as_ptr().cast()
}

/// Copies the last error message of the calling thread into `buf` (UTF-8, NUL-terminated,
/// truncated to fit `len` bytes) and returns the message's full length in bytes, without the
/// NUL. With `buf` NULL or `len` 0 nothing is written: call once to learn the size. The
/// message is empty after a successful call.
///
/// # Safety
/// `buf` must be NULL or point to `len` writable bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn reflex_last_error(buf: *mut c_char, len: usize) -> usize {
    std::panic::catch_unwind(|| {
        // SAFETY: forwarded contract.
        unsafe { last_error::copy_to(buf.cast(), len) }
    })
    .unwrap_or(0)
}
