//! Panic catching and argument checks shared by every exported function.

use std::ffi::{CStr, c_char};
use std::panic::{AssertUnwindSafe, catch_unwind};

use crate::last_error;
use crate::status::{FfiError, reflex_status};

/// Runs `f`, turning its error or panic into a status and the thread's last-error text.
pub fn guard(f: impl FnOnce() -> Result<(), FfiError>) -> reflex_status {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => {
            last_error::clear();
            reflex_status::Ok
        }
        Ok(Err(e)) => {
            last_error::set(&e.message);
            e.status
        }
        Err(payload) => {
            last_error::set(&format!("panic inside Reflex: {}", panic_message(&payload)));
            reflex_status::Panic
        }
    }
}

/// The text of a panic payload.
pub fn panic_message(payload: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown payload".to_string()
    }
}

/// An object that poisons itself when a call into it panics.
pub struct Poisonable<T> {
    pub inner: T,
    pub poisoned: bool,
}

/// Runs `f` on the object behind `ptr`: NULL and poisoned objects are refused, and a panic
/// poisons the object.
///
/// # Safety
/// `ptr` must be NULL or a live pointer obtained from this library, not used concurrently.
pub unsafe fn with_object<T>(
    ptr: *mut Poisonable<T>,
    what: &str,
    f: impl FnOnce(&mut T) -> Result<(), FfiError>,
) -> reflex_status {
    if ptr.is_null() {
        last_error::set(&format!("{what} is NULL"));
        return reflex_status::NullPointer;
    }
    // SAFETY: checked non-NULL; the caller guarantees it is live and not shared.
    let object = unsafe { &mut *ptr };
    if object.poisoned {
        last_error::set(&format!(
            "this {what} panicked in an earlier call and refuses further calls; free it and create a new one"
        ));
        return reflex_status::Poisoned;
    }
    let status = guard(|| f(&mut object.inner));
    if status == reflex_status::Panic {
        object.poisoned = true;
    }
    status
}

/// A required C string argument as UTF-8.
///
/// # Safety
/// `ptr` must be NULL or a NUL-terminated string.
pub unsafe fn str_arg<'a>(ptr: *const c_char, name: &str) -> Result<&'a str, FfiError> {
    if ptr.is_null() {
        return Err(FfiError::new(
            reflex_status::NullPointer,
            format!("{name} is NULL"),
        ));
    }
    // SAFETY: non-NULL and NUL-terminated per the contract.
    unsafe { CStr::from_ptr(ptr) }.to_str().map_err(|e| {
        FfiError::new(
            reflex_status::InvalidUtf8,
            format!("{name} is not UTF-8: {e}"),
        )
    })
}

/// A required input slice; `len == 0` with a NULL pointer is the empty slice.
///
/// # Safety
/// `ptr` must be NULL or point to `len` readable, initialised values.
pub unsafe fn slice_arg<'a, T>(ptr: *const T, len: usize, name: &str) -> Result<&'a [T], FfiError> {
    if ptr.is_null() {
        if len == 0 {
            return Ok(&[]);
        }
        return Err(FfiError::new(
            reflex_status::NullPointer,
            format!("{name} is NULL"),
        ));
    }
    // SAFETY: non-NULL, `len` elements per the contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// A required output pointer.
pub fn out_arg<'a, T>(ptr: *mut T, name: &str) -> Result<&'a mut T, FfiError> {
    if ptr.is_null() {
        return Err(FfiError::new(
            reflex_status::NullPointer,
            format!("{name} is NULL"),
        ));
    }
    // SAFETY: non-NULL; the caller guarantees it points to writable memory for a T.
    Ok(unsafe { &mut *ptr })
}

/// Copies `text` into a caller buffer (NUL-terminated, truncated at a character boundary)
/// and returns its full length in bytes.
///
/// # Safety
/// `buf` must be NULL or point to `len` writable bytes.
pub unsafe fn copy_str(text: &str, buf: *mut c_char, len: usize) -> usize {
    if !buf.is_null() && len > 0 {
        let mut n = text.len().min(len - 1);
        while !text.is_char_boundary(n) {
            n -= 1;
        }
        // SAFETY: `len` writable bytes per the contract; n + 1 <= len.
        unsafe {
            std::ptr::copy_nonoverlapping(text.as_ptr().cast::<c_char>(), buf, n);
            *buf.add(n) = 0;
        }
    }
    text.len()
}
