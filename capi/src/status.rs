//! Status codes, error messages (per handle and per thread) and the
//! library's own queries.

use std::cell::RefCell;
use std::ffi::{c_char, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use cube::trajopt::ConfigError;

use crate::handle::table;

/// What a call did.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ic_status {
    /// Success.
    IC_OK = 0,
    /// A required pointer (handle, input or output) was NULL.
    IC_NULL_POINTER = 1,
    /// An argument is invalid: wrong length, not finite, out of range,
    /// unknown name. The message names the argument and its allowed range.
    IC_INVALID_ARGUMENT = 2,
    /// A solve or a simulation step failed. `ic_trajopt_solve` still fills
    /// the caller's arrays with the last iterate.
    IC_SOLVE_FAILED = 3,
    /// An internal error (a caught Rust panic); the handle is unusable.
    IC_INTERNAL = 4,
}
use ic_status::*;

pub(crate) struct Error {
    pub(crate) status: ic_status,
    pub(crate) message: String,
}

impl Error {
    pub(crate) fn new(status: ic_status, message: impl Into<String>) -> Self {
        Error { status, message: message.into() }
    }

    pub(crate) fn null(field: &str) -> Self {
        Error::new(IC_NULL_POINTER, format!("`{field}` is NULL"))
    }

    pub(crate) fn invalid(field: &str, message: impl std::fmt::Display) -> Self {
        Error::new(IC_INVALID_ARGUMENT, format!("invalid `{field}`: {message}"))
    }
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::new(IC_INVALID_ARGUMENT, e.to_string())
    }
}

thread_local! {
    static LAST_ERROR: RefCell<CString> = RefCell::new(CString::default());
}

pub(crate) fn c_string(message: &str) -> CString {
    CString::new(message.replace('\0', "\\0")).unwrap_or_default()
}

pub(crate) fn set_thread_error(message: &str) {
    let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = c_string(message));
}

pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// The library's version, e.g. "0.1.0" (static storage).
#[no_mangle]
pub extern "C" fn ic_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr() as *const c_char
}

/// The message of the last failed call on `handle` (any `ic_trajopt*`,
/// `ic_mpc*` or `ic_sim*`), or, for `handle == NULL`, of the last failed
/// call on the calling thread (the only record of a failed `*_new`). Empty
/// if none failed. Never NULL; valid until the next failing call on that
/// handle (or thread) or until the handle is freed.
///
/// # Safety
///
/// `handle` may be any value (only a live handle's is read); no other
/// thread uses that handle during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_last_error(handle: *const c_void) -> *const c_char {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if handle.is_null() {
            return LAST_ERROR.try_with(|e| e.borrow().as_ptr()).unwrap_or(c"".as_ptr());
        }
        match table().find(handle as usize, None) {
            // SAFETY: `find` gives only a live slot's header, and the table's
            // lock, held through this match, keeps a free from taking it
            // meanwhile; no other thread is writing the message (this
            // function's contract). The message's buffer lives until the next
            // failure on the handle or its free, as documented.
            Some((_, header)) => unsafe { (*header).error.as_ptr() },
            None => c"ic_last_error: not a live inertia_cube handle".as_ptr(),
        }
    }));
    result.unwrap_or(c"ic_last_error: internal error".as_ptr())
}
