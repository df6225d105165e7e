//! The last error message of each thread.

use std::cell::RefCell;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

/// Records the message of a failed call on this thread.
pub fn set(message: &str) {
    LAST_ERROR.with(|e| {
        let mut e = e.borrow_mut();
        e.clear();
        e.push_str(message);
    });
}

/// Clears the message (a call succeeded).
pub fn clear() {
    LAST_ERROR.with(|e| e.borrow_mut().clear());
}

/// Copies the message into `buf` (NUL-terminated, truncated at a UTF-8 character boundary to
/// fit `len` bytes) and returns its full length in bytes, without the NUL.
///
/// # Safety
/// `buf` must be NULL or point to `len` writable bytes.
pub unsafe fn copy_to(buf: *mut u8, len: usize) -> usize {
    LAST_ERROR.with(|e| {
        let e = e.borrow();
        if !buf.is_null() && len > 0 {
            let mut n = e.len().min(len - 1);
            while !e.is_char_boundary(n) {
                n -= 1;
            }
            // SAFETY: the caller guarantees `len` writable bytes; we write n + 1 <= len.
            unsafe {
                std::ptr::copy_nonoverlapping(e.as_ptr(), buf, n);
                *buf.add(n) = 0;
            }
        }
        e.len()
    })
}
