//! C ABI of inertia-cube: the contact-implicit trajectory optimizer, the
//! balance MPC and the exact-contact simulator behind opaque handles.
//!
//! The header `include/inertia_cube.h` is generated from this file by
//! cbindgen (`tests/header.rs` checks that the committed one is fresh).
//!
//! Conventions of every function:
//!
//! - Functions return an `ic_status`; `IC_OK` is 0. On any other status a
//!   message naming the argument (and, for a value, its allowed range) is
//!   kept: `ic_last_error(handle)` returns the last one of that handle,
//!   `ic_last_error(NULL)` the last one of the calling thread (the only way
//!   to learn why a `*_new` returned NULL).
//! - Nothing panics or unwinds into the caller: every body runs inside
//!   `catch_unwind`, and a caught panic is reported as `IC_INTERNAL`, after
//!   which that handle refuses further calls (free it).
//! - Pointers: handles come from the matching `*_new` and go back to the
//!   matching `*_free` (NULL is a no-op). Arrays are `double`s, row-major;
//!   a fixed-size array (`state[8]`) must have that many entries. An output
//!   array given with a length may be NULL only with length 0 (then it is
//!   not written); a shorter length than needed is `IC_INVALID_ARGUMENT`.
//! - Threads: a handle must not be used by two threads at once; different
//!   handles are independent and may be used from different threads (the
//!   library has no global state but the per-thread error message; Ipopt
//!   solves of different handles run one at a time, because MUMPS is not
//!   thread-safe).
//!
//! Units and layouts are the model's (README, "The generated functions"):
//! state `(x, y, theta, alpha, xd, yd, thetad, alphad)`, contact forces
//! `(lt_A, ln_A, lt_B, ln_B, lt_C, ln_C, lt_D, ln_D)`, parameters by name
//! (`m_c, m_w, I_c, I_w, b_c, b_w, g, L, mu`).

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

use cube::control::runs::MpcConfig;
use cube::control::{BalanceMpc, Controller, Formulation};
use cube::model::{Params, MODEL_INFO};
use cube::runtime::sim::{SimSettings, Simulator};
use cube::trajopt::{self, output, ConfigError, Friction, RawConfig, Trajectory, TrajoptConfig, Transcription};
use serde::de::{DeserializeOwned, IntoDeserializer};

// ---------------------------------------------------------------------------
// Constants and plain types
// ---------------------------------------------------------------------------

/// Generalized coordinates `(x, y, theta, alpha)`.
pub const IC_NQ: usize = 4;
/// States: coordinates, then their rates.
pub const IC_NX: usize = 8;
/// Contact force components, `(lt, ln)` per corner A, B, C, D.
pub const IC_N_FORCES: usize = 8;
/// Physical parameters (`m_c, m_w, I_c, I_w, b_c, b_w, g, L, mu`).
pub const IC_N_PARAMS: usize = 9;

/// `ic_mpc_options.formulation`: states kept as QP variables (banded KKT, the default).
pub const IC_FORMULATION_SPARSE: i32 = 0;
/// `ic_mpc_options.formulation`: states eliminated (dense KKT).
pub const IC_FORMULATION_CONDENSED: i32 = 1;

const _: () = assert!(IC_NQ == cube::model::NQ && IC_NX == cube::model::NX);
const _: () = assert!(IC_N_FORCES == cube::model::N_FORCES && IC_N_PARAMS == cube::model::N_PARAMS);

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

/// Residuals recomputed from the model at a trajectory; a strict solve
/// succeeds when each is at most 1e-6 beyond what the preset allows.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ic_residuals {
    /// max |s_{n+1} - step(s_n, u_n, lam_n, h)|.
    pub defect: f64,
    /// max of phi * ln (and of the Coulomb products).
    pub complementarity: f64,
    /// max(|lt| - mu ln, 0) (and the Coulomb sign rows).
    pub friction: f64,
    /// max(-phi, 0) after the first knot.
    pub penetration: f64,
    /// Worst violation of a variable bound (limits, boundary conditions).
    pub bounds: f64,
    /// max |p_A(q_n) - p_A(q_0)|.
    pub pin: f64,
    /// max |v_N - v_0| (roll only).
    pub periodicity: f64,
}

/// The outcome of `ic_trajopt_solve`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ic_trajopt_summary {
    /// Every stage converged and the residuals are accepted.
    pub success: bool,
    /// Ipopt's ApplicationReturnStatus code of the last stage (0: solve succeeded).
    pub ipopt_status: i32,
    /// Ipopt iterations over all stages of the eps continuation.
    pub iterations: usize,
    /// Stages run (retries included).
    pub stages: usize,
    /// N: intervals of the transcription.
    pub knots: usize,
    /// Time step h [s] and duration N h [s].
    pub h: f64,
    pub duration: f64,
    /// The problem's objective at the solution (0 without objective).
    pub objective: f64,
    /// max |u| [N m].
    pub peak_torque: f64,
    /// Wall time of the whole solve [s].
    pub solve_seconds: f64,
    pub residuals: ic_residuals,
}

/// Settings of the balance MPC (`ic_mpc_default_options()` gives the defaults).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ic_mpc_options {
    /// Prediction horizon in control periods, [1, 500]. Default 30.
    pub horizon: usize,
    /// Control period [s], [0.001, 1]. Default 0.02.
    pub dt: f64,
    /// Torque limit [N m], [1e-6, 1e6]. Default 10.
    pub u_max: f64,
    /// Weights on the cube angle, cube rate and wheel rate, [0, 1e9]; on the torque, [1e-9, 1e9].
    pub q_angle: f64,
    pub q_rate: f64,
    pub q_wheel_rate: f64,
    pub r_torque: f64,
    /// The MPC keeps the pivot force inside friction_margin * mu, [0, 1]. Default 0.7.
    pub friction_margin: f64,
    /// IC_FORMULATION_SPARSE (default) or IC_FORMULATION_CONDENSED.
    pub formulation: i32,
}

/// A trajectory-optimization problem and its solver (opaque).
pub struct ic_trajopt {
    _private: [u8; 0],
}

/// A balance MPC for the cube on corner A (opaque).
pub struct ic_mpc {
    _private: [u8; 0],
}

/// The exact-contact simulator of the cube (opaque).
pub struct ic_sim {
    _private: [u8; 0],
}

// ---------------------------------------------------------------------------
// Errors and handles
// ---------------------------------------------------------------------------

struct Error {
    status: ic_status,
    message: String,
}

impl Error {
    fn new(status: ic_status, message: impl Into<String>) -> Self {
        Error { status, message: message.into() }
    }

    fn null(field: &str) -> Self {
        Error::new(IC_NULL_POINTER, format!("`{field}` is NULL"))
    }

    fn invalid(field: &str, message: impl std::fmt::Display) -> Self {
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

fn c_string(message: &str) -> CString {
    CString::new(message.replace('\0', "\\0")).unwrap_or_default()
}

fn set_thread_error(message: &str) {
    let _ = LAST_ERROR.try_with(|e| *e.borrow_mut() = c_string(message));
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".into()
    }
}

/// The start of every handle: `ic_last_error` reads it through any handle type.
#[repr(C)]
struct Header {
    magic: u64,
    poisoned: bool,
    error: CString,
}

#[repr(C)]
struct Handle<T> {
    header: Header,
    inner: T,
}

const MAGIC_TRAJOPT: u64 = 0x1c7a_0001_7a1e_c70f;
const MAGIC_MPC: u64 = 0x1c7a_0002_3bc0_0a11;
const MAGIC_SIM: u64 = 0x1c7a_0003_5113_0c0e;
const MAGIC_FREED: u64 = 0xdead_0000_f3ee_d000;

trait Opaque {
    type Inner;
    const MAGIC: u64;
    const NAME: &'static str;
}

impl Opaque for ic_trajopt {
    type Inner = TrajoptState;
    const MAGIC: u64 = MAGIC_TRAJOPT;
    const NAME: &'static str = "ic_trajopt";
}

impl Opaque for ic_mpc {
    type Inner = MpcState;
    const MAGIC: u64 = MAGIC_MPC;
    const NAME: &'static str = "ic_mpc";
}

impl Opaque for ic_sim {
    type Inner = SimState;
    const MAGIC: u64 = MAGIC_SIM;
    const NAME: &'static str = "ic_sim";
}

/// Run a constructor: a handle, or NULL with the thread's error set.
fn create<P: Opaque>(func: &str, f: impl FnOnce() -> Result<P::Inner, Error>) -> *mut P {
    let result = catch_unwind(AssertUnwindSafe(|| {
        f().map(|inner| {
            let handle = Handle { header: Header { magic: P::MAGIC, poisoned: false, error: CString::default() }, inner };
            Box::into_raw(Box::new(handle)) as *mut P
        })
    }));
    let message = match result {
        Ok(Ok(ptr)) => return ptr,
        Ok(Err(e)) => format!("{func}: {}", e.message),
        Err(p) => format!("{func}: internal error (caught panic: {})", panic_message(p.as_ref())),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| set_thread_error(&message)));
    std::ptr::null_mut()
}

/// The live handle behind `ptr` (checked: not NULL, right kind, not freed).
unsafe fn handle_mut<'a, P: Opaque>(ptr: *mut P, func: &str) -> Result<&'a mut Handle<P::Inner>, Error> {
    if ptr.is_null() {
        return Err(Error::null(P::NAME));
    }
    let h = unsafe { &mut *(ptr as *mut Handle<P::Inner>) };
    if h.header.magic != P::MAGIC {
        return Err(Error::invalid(P::NAME, format!("not a live {} handle (freed, or another kind)", P::NAME)));
    }
    if h.header.poisoned {
        return Err(Error::new(IC_INTERNAL, format!("the handle is unusable after an internal error; free it (called {func})")));
    }
    Ok(h)
}

/// Run a method: its value, or the status, with the error recorded on the
/// handle (when it is one) and on the thread.
unsafe fn run<P: Opaque, R>(ptr: *mut P, func: &str, f: impl FnOnce(&mut P::Inner) -> Result<R, Error>) -> Result<R, ic_status> {
    let result = catch_unwind(AssertUnwindSafe(|| {
        let h = unsafe { handle_mut::<P>(ptr, func) }?;
        f(&mut h.inner)
    }));
    let (status, message, poison) = match result {
        Ok(Ok(value)) => return Ok(value),
        Ok(Err(e)) => (e.status, format!("{func}: {}", e.message), false),
        Err(p) => (
            IC_INTERNAL,
            format!("{func}: internal error (caught panic: {}); the handle is unusable, free it", panic_message(p.as_ref())),
            true,
        ),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        set_thread_error(&message);
        if !ptr.is_null() {
            let h = unsafe { &mut *(ptr as *mut Handle<P::Inner>) };
            if h.header.magic == P::MAGIC {
                h.header.error = c_string(&message);
                h.header.poisoned |= poison;
            }
        }
    }));
    Err(status)
}

unsafe fn call<P: Opaque>(ptr: *mut P, func: &str, f: impl FnOnce(&mut P::Inner) -> Result<(), Error>) -> ic_status {
    match unsafe { run(ptr, func, f) } {
        Ok(()) => IC_OK,
        Err(status) => status,
    }
}

/// A function without a handle: errors go to the thread.
fn call_free(func: &str, f: impl FnOnce() -> Result<(), Error>) -> ic_status {
    let (status, message) = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => return IC_OK,
        Ok(Err(e)) => (e.status, format!("{func}: {}", e.message)),
        Err(p) => (IC_INTERNAL, format!("{func}: internal error (caught panic: {})", panic_message(p.as_ref()))),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| set_thread_error(&message)));
    status
}

unsafe fn free<P: Opaque>(ptr: *mut P, func: &str) {
    if ptr.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let h = unsafe { &mut *(ptr as *mut Handle<P::Inner>) };
        if h.header.magic != P::MAGIC {
            set_thread_error(&format!("{func}: not a live {} handle (freed twice, or another kind); nothing freed", P::NAME));
            return;
        }
        h.header.magic = MAGIC_FREED;
        drop(unsafe { Box::from_raw(ptr as *mut Handle<P::Inner>) });
    }));
}

// ---------------------------------------------------------------------------
// Argument helpers
// ---------------------------------------------------------------------------

unsafe fn str_arg<'a>(ptr: *const c_char, field: &str) -> Result<&'a str, Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    unsafe { CStr::from_ptr(ptr) }.to_str().map_err(|_| Error::invalid(field, "is not valid UTF-8"))
}

fn finite(field: &str, value: f64) -> Result<f64, Error> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::invalid(field, format!("{value} is not finite")))
    }
}

/// A fixed-size input array, copied and checked finite.
unsafe fn read_array<const N: usize>(ptr: *const f64, field: &str) -> Result<[f64; N], Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = unsafe { ptr.add(i).read_unaligned() };
        finite(&format!("{field}[{i}]"), *o)?;
    }
    Ok(out)
}

/// Write `values` to an optional fixed-size output (NULL: skipped).
unsafe fn write_optional(ptr: *mut f64, values: &[f64]) {
    if !ptr.is_null() {
        for (i, &v) in values.iter().enumerate() {
            unsafe { ptr.add(i).write_unaligned(v) };
        }
    }
}

/// An output array with its length: NULL only with length 0 (not written).
#[derive(Clone, Copy)]
struct OutArray {
    ptr: *mut f64,
    len: usize,
}

impl OutArray {
    unsafe fn new(ptr: *mut f64, len: usize, need: usize, field: &str, formula: &str, n: usize) -> Result<Self, Error> {
        if ptr.is_null() {
            if len != 0 {
                return Err(Error::new(IC_NULL_POINTER, format!("`{field}` is NULL but {field}_len = {len} (pass 0 to skip it)")));
            }
            return Ok(OutArray { ptr, len: 0 });
        }
        if len < need {
            return Err(Error::invalid(
                &format!("{field}_len"),
                format!("{len} is outside the allowed range [{need}, inf): {formula} entries for N = {n}"),
            ));
        }
        Ok(OutArray { ptr, len: need })
    }

    unsafe fn set(&self, i: usize, v: f64) {
        if i < self.len {
            unsafe { self.ptr.add(i).write_unaligned(v) };
        }
    }
}

/// Model parameters: the defaults with `n` overrides by name.
unsafe fn read_params(names: *const *const c_char, values: *const f64, n: usize) -> Result<Params, Error> {
    let mut p = Params::default();
    if n == 0 {
        return Ok(p);
    }
    if names.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`param_names` is NULL but n_params = {n}")));
    }
    if values.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`param_values` is NULL but n_params = {n}")));
    }
    if n > 1024 {
        return Err(Error::invalid("n_params", format!("{n} is outside the allowed range [0, 1024]")));
    }
    for i in 0..n {
        let name = unsafe { str_arg(names.add(i).read_unaligned(), &format!("param_names[{i}]")) }?;
        let value = unsafe { values.add(i).read_unaligned() };
        p.set(name, value).map_err(|e| Error::invalid(&format!("param_names[{i}]"), e))?;
    }
    Ok(p)
}

fn parse_enum<T: DeserializeOwned>(field: &str, value: &str, allowed: &str) -> Result<T, Error> {
    let de: serde::de::value::StrDeserializer<'_, serde::de::value::Error> = value.into_deserializer();
    T::deserialize(de).map_err(|_| Error::invalid(field, format!("{value:?} is not one of {allowed}")))
}

// ---------------------------------------------------------------------------
// Library
// ---------------------------------------------------------------------------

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
#[no_mangle]
pub unsafe extern "C" fn ic_last_error(handle: *const c_void) -> *const c_char {
    let result = catch_unwind(AssertUnwindSafe(|| {
        if handle.is_null() {
            return LAST_ERROR.try_with(|e| e.borrow().as_ptr()).unwrap_or(c"".as_ptr());
        }
        let header = unsafe { &*(handle as *const Header) };
        match header.magic {
            MAGIC_TRAJOPT | MAGIC_MPC | MAGIC_SIM => header.error.as_ptr(),
            _ => c"ic_last_error: not a live inertia_cube handle".as_ptr(),
        }
    }));
    result.unwrap_or(c"ic_last_error: internal error".as_ptr())
}

/// The state at rest with corner A at the origin and the cube at angle
/// `theta` (pi/4: upright on A), for a cube of side `side_length` (the
/// parameter L, default 1).
#[no_mangle]
pub unsafe extern "C" fn ic_state_on_corner_a(theta: f64, side_length: f64, state: *mut f64) -> ic_status {
    call_free("ic_state_on_corner_a", || {
        finite("theta", theta)?;
        let mut p = Params::default();
        p.set("L", side_length).map_err(|e| Error::invalid("side_length", e))?;
        if state.is_null() {
            return Err(Error::null("state"));
        }
        unsafe { write_optional(state, &cube::control::on_corner_a(&p, theta)) };
        Ok(())
    })
}

// ---------------------------------------------------------------------------
// Trajectory optimization
// ---------------------------------------------------------------------------

pub struct TrajoptState {
    raw: RawConfig,
    config: TrajoptConfig,
    guess: Option<Trajectory>,
    toml: CString,
}

impl TrajoptState {
    fn new(raw: RawConfig) -> Result<Self, Error> {
        let config = raw.clone().resolve()?;
        if config.ipopt != Default::default() {
            check_ipopt_settings(&config)?;
        }
        Ok(TrajoptState { raw, config, guess: None, toml: CString::default() })
    }

    /// Apply a change; on an invalid result nothing changes.
    fn update(&mut self, change: RawConfig) -> Result<(), Error> {
        let raw = self.raw.clone().merged_with(change);
        let config = raw.clone().resolve()?;
        // Ipopt judges its own settings (this takes the process's Ipopt lock,
        // so only when they changed).
        if config.ipopt != self.config.ipopt {
            check_ipopt_settings(&config)?;
        }
        self.raw = raw;
        self.config = config;
        Ok(())
    }

    fn initial_guess(&self) -> Result<Trajectory, Error> {
        let cfg = &self.config;
        let p = cfg.model_params()?;
        let mut guess = match (&self.guess, &cfg.guess) {
            (Some(g), _) => output::resample(g, cfg.knots),
            (None, Some(path)) => {
                let text =
                    std::fs::read_to_string(path).map_err(|e| Error::invalid("guess", format!("cannot read {}: {e}", path.display())))?;
                let g = output::parse_trajectory_csv(&text).map_err(|e| Error::invalid("guess", format!("{}: {e}", path.display())))?;
                output::resample(&g, cfg.knots)
            }
            (None, None) => trajopt::naive_guess(cfg, &p),
        };
        if let Some(seed) = cfg.perturbation_seed {
            guess = trajopt::perturb(&guess, seed, cfg.perturbation_scale);
        }
        if cfg.friction == Friction::Coulomb && guess.slacks.is_empty() {
            guess.slacks = vec![[0.0; cube::model::N_SLACKS]; cfg.knots];
        }
        if cfg.friction == Friction::Cone {
            guess.slacks.clear();
        }
        Ok(guess)
    }
}

/// The `[ipopt]` settings of a problem, judged by Ipopt before any solve
/// (an unknown option or a value out of range would otherwise stop the first
/// stage before it starts).
fn check_ipopt_settings(cfg: &TrajoptConfig) -> Result<(), Error> {
    cfg.ipopt.check_with_ipopt().map_err(|e| Error::invalid(&e.field, e.message))
}

unsafe fn trajopt_set(problem: *mut ic_trajopt, func: &str, change: impl FnOnce() -> Result<RawConfig, Error>) -> ic_status {
    unsafe { call(problem, func, |s| s.update(change()?)) }
}

/// A problem with the defaults of the CLI (`cube trajopt PROBLEM`):
/// `problem` is "swing-up" or "roll"; strict preset, N = 100, cone friction.
/// NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_new(problem: *const c_char) -> *mut ic_trajopt {
    create::<ic_trajopt>("ic_trajopt_new", || {
        let name = unsafe { str_arg(problem, "problem") }?;
        let kind = parse_enum("problem", name, "swing-up, roll")?;
        TrajoptState::new(RawConfig { problem: Some(kind), ..RawConfig::default() })
    })
}

/// A problem from the text of a TOML problem file (the fields of
/// `cube trajopt --config`, `problem` among them; unknown fields are
/// rejected). NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_from_toml(toml: *const c_char) -> *mut ic_trajopt {
    create::<ic_trajopt>("ic_trajopt_from_toml", || {
        let text = unsafe { str_arg(toml, "toml") }?;
        TrajoptState::new(RawConfig::from_toml(text)?)
    })
}

/// Frees a problem (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_free(problem: *mut ic_trajopt) {
    unsafe { free(problem, "ic_trajopt_free") }
}

/// Sets every field of a TOML fragment over the current settings (fields
/// it leaves out keep their values), e.g. "integrator = \"explicit-euler\""
/// or "[ipopt.options]\nmumps_pivot_order = 5". `[ipopt]` settings are
/// judged by Ipopt here, not at the solve. On any error nothing changes;
/// this is true of every setter.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_merge_toml(problem: *mut ic_trajopt, toml: *const c_char) -> ic_status {
    unsafe { trajopt_set(problem, "ic_trajopt_merge_toml", || RawConfig::from_toml(str_arg(toml, "toml")?).map_err(Error::from)) }
}

/// "swing-up" or "roll".
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_problem(problem: *mut ic_trajopt, kind: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_problem", || {
            let v = parse_enum("problem", str_arg(kind, "kind")?, "swing-up, roll")?;
            Ok(RawConfig { problem: Some(v), ..RawConfig::default() })
        })
    }
}

/// "strict" (exact contact) or "paper" (the paper's slack).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_preset(problem: *mut ic_trajopt, preset: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_preset", || {
            let v = parse_enum("preset", str_arg(preset, "preset")?, "strict, paper")?;
            Ok(RawConfig { preset: Some(v), ..RawConfig::default() })
        })
    }
}

/// N, the number of intervals, in [1, 100000].
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_knots(problem: *mut ic_trajopt, knots: usize) -> ic_status {
    unsafe { trajopt_set(problem, "ic_trajopt_set_knots", || Ok(RawConfig { knots: Some(knots), ..RawConfig::default() })) }
}

/// "cone" or "coulomb" (maximal dissipation).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_friction(problem: *mut ic_trajopt, friction: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_friction", || {
            let v = parse_enum("friction", str_arg(friction, "friction")?, "cone, coulomb")?;
            Ok(RawConfig { friction: Some(v), ..RawConfig::default() })
        })
    }
}

/// "none", "effort", "time" or "speed" (roll only).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_objective(problem: *mut ic_trajopt, objective: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_objective", || {
            let v = parse_enum("objective", str_arg(objective, "objective")?, "none, effort, time, speed")?;
            Ok(RawConfig { objective: Some(v), ..RawConfig::default() })
        })
    }
}

/// The torque limit |u| <= u_max [N m], in (0, inf).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_u_max(problem: *mut ic_trajopt, u_max: f64) -> ic_status {
    unsafe { trajopt_set(problem, "ic_trajopt_set_u_max", || Ok(RawConfig { u_max: Some(u_max), ..RawConfig::default() })) }
}

/// Bounds on the duration N h [s]: 0 < t_min <= t_max (set together, so no
/// order of two calls is needed).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_time_bounds(problem: *mut ic_trajopt, t_min: f64, t_max: f64) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_time_bounds", || {
            Ok(RawConfig { t_min: Some(t_min), t_max: Some(t_max), ..RawConfig::default() })
        })
    }
}

/// A model parameter by name (`m_c, m_w, I_c, I_w, b_c, b_w, g, L, mu`),
/// range-checked.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_param(problem: *mut ic_trajopt, name: *const c_char, value: f64) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_param", || {
            let name = str_arg(name, "name")?;
            Ok(RawConfig { params: BTreeMap::from([(name.to_string(), value)]), ..RawConfig::default() })
        })
    }
}

/// Ipopt's iteration limit per stage of the continuation, in [1, inf) (default 3000).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_max_iter(problem: *mut ic_trajopt, max_iter: usize) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_max_iter", || {
            let mut raw = RawConfig::default();
            raw.ipopt.max_iter = Some(u64::try_from(max_iter).unwrap_or(u64::MAX));
            Ok(raw)
        })
    }
}

/// The initial guess of the next solves (instead of the naive straight
/// line): the time step `h` > 0, `knots + 1` states (row-major, 8 each),
/// `knots` inputs and `knots` force rows (8 each); resampled when `knots`
/// differs from the problem's N. `knots == 0` clears it.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_guess(
    problem: *mut ic_trajopt,
    knots: usize,
    h: f64,
    states: *const f64,
    inputs: *const f64,
    forces: *const f64,
) -> ic_status {
    unsafe {
        call(problem, "ic_trajopt_set_guess", |s| {
            if knots == 0 {
                s.guess = None;
                return Ok(());
            }
            if knots > 100_000 {
                return Err(Error::invalid("knots", format!("{knots} is outside the allowed range [0, 100000]")));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(Error::invalid("h", format!("{h} is outside the allowed range (0, inf)")));
            }
            for (ptr, name) in [(states, "states"), (inputs, "inputs"), (forces, "forces")] {
                if ptr.is_null() {
                    return Err(Error::null(name));
                }
            }
            let mut traj = Trajectory { h, states: vec![], inputs: vec![], forces: vec![], slacks: vec![] };
            for k in 0..=knots {
                traj.states.push(read_array::<IC_NX>(states.add(k * IC_NX), &format!("states[{k}]"))?);
            }
            for k in 0..knots {
                traj.inputs.push(finite(&format!("inputs[{k}]"), inputs.add(k).read_unaligned())?);
                traj.forces.push(read_array::<IC_N_FORCES>(forces.add(k * IC_N_FORCES), &format!("forces[{k}]"))?);
            }
            s.guess = Some(traj);
            Ok(())
        })
    }
}

/// N of the current settings (0 for an invalid handle): the arrays of
/// `ic_trajopt_solve` need N + 1 times, (N + 1) * 8 states, N inputs and
/// N * 8 forces.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_knots(problem: *const ic_trajopt) -> usize {
    unsafe { run(problem as *mut ic_trajopt, "ic_trajopt_knots", |s| Ok(s.config.knots)) }.unwrap_or(0)
}

/// The fully resolved settings as a TOML problem file (what `cube trajopt`
/// writes as problem.toml); NULL on error. Valid until the next call of this
/// function on the handle or until it is freed.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_to_toml(problem: *mut ic_trajopt) -> *const c_char {
    unsafe {
        run(problem, "ic_trajopt_to_toml", |s| {
            s.toml = c_string(&s.config.to_toml());
            Ok(s.toml.as_ptr())
        })
    }
    .unwrap_or(std::ptr::null())
}

/// Solves the problem: the eps continuation from the guess, then the
/// residuals recomputed from the model. Fills, when given (an array may be
/// NULL with length 0): `times` (N + 1: t_k = k h), `states` ((N + 1) x 8,
/// row-major), `inputs` (N: u of the interval starting at each knot),
/// `forces` (N x 8), and `summary`. All lengths are checked before the
/// solve. IC_OK only when the solve succeeded (summary.success); on
/// IC_SOLVE_FAILED the arrays and the summary hold the last iterate and the
/// message says which stage failed and which residual is too large.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_solve(
    problem: *mut ic_trajopt,
    times: *mut f64,
    times_len: usize,
    states: *mut f64,
    states_len: usize,
    inputs: *mut f64,
    inputs_len: usize,
    forces: *mut f64,
    forces_len: usize,
    summary: *mut ic_trajopt_summary,
) -> ic_status {
    unsafe {
        call(problem, "ic_trajopt_solve", |s| {
            let n = s.config.knots;
            let times = OutArray::new(times, times_len, n + 1, "times", "N + 1", n)?;
            let states = OutArray::new(states, states_len, (n + 1) * IC_NX, "states", "(N + 1) * 8", n)?;
            let inputs = OutArray::new(inputs, inputs_len, n, "inputs", "N", n)?;
            let forces = OutArray::new(forces, forces_len, n * IC_N_FORCES, "forces", "N * 8", n)?;
            let guess = s.initial_guess()?;
            let cfg = s.config.clone();
            // The solve works on its own transcription: a panic in it leaves
            // the handle's settings intact, so it does not poison the handle.
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                let mut t = Transcription::build(&cfg).map_err(|e| Error::new(IC_INTERNAL, format!("building the NLP failed: {e}")))?;
                t.set_guess(&guess);
                Ok(trajopt::solve(&mut t, None, None))
            }))
            .unwrap_or_else(|p| {
                Err(Error::new(
                    IC_INTERNAL,
                    format!("internal error in the solve (caught panic: {}); the settings are unchanged", panic_message(p.as_ref())),
                ))
            })?;
            let traj = &outcome.trajectory;
            for k in 0..=n {
                times.set(k, k as f64 * traj.h);
                for (i, &v) in traj.states[k].iter().enumerate() {
                    states.set(k * IC_NX + i, v);
                }
            }
            for k in 0..n {
                inputs.set(k, traj.inputs[k]);
                for (i, &v) in traj.forces[k].iter().enumerate() {
                    forces.set(k * IC_N_FORCES + i, v);
                }
            }
            let r = &outcome.residuals;
            let residuals = ic_residuals {
                defect: r.defect,
                complementarity: r.complementarity,
                friction: r.friction,
                penetration: r.penetration,
                bounds: r.bounds,
                pin: r.pin,
                periodicity: r.periodicity,
            };
            if !summary.is_null() {
                summary.write_unaligned(ic_trajopt_summary {
                    success: outcome.success,
                    ipopt_status: outcome.status.code(),
                    iterations: outcome.iterations,
                    stages: outcome.stages.len(),
                    knots: n,
                    h: traj.h,
                    duration: traj.duration(),
                    objective: outcome.objective,
                    peak_torque: traj.inputs.iter().fold(0.0, |m: f64, u| m.max(u.abs())),
                    solve_seconds: outcome.solve_seconds,
                    residuals,
                });
            }
            if outcome.success {
                return Ok(());
            }
            let last = outcome.stages.last();
            let stage = match last {
                Some(st) => format!(
                    "the last stage (eps = {:.0e}{}) ended with {} after {} iterations",
                    st.eps,
                    if st.retry { ", a retry" } else { "" },
                    st.status,
                    st.iterations
                ),
                None => "no stage ran".into(),
            };
            let ran = outcome.stages.len();
            Err(Error::new(
                IC_SOLVE_FAILED,
                format!(
                    "the solve failed ({ran} stage solves for a continuation of {} relaxations): {stage}; residuals: defect {:.1e}, \
                     complementarity {:.1e}, friction {:.1e}, penetration {:.1e}, bounds {:.1e}, pin {:.1e}, \
                     periodicity {:.1e} (accepted: {:.0e} beyond the preset's); the arrays hold the last iterate",
                    cfg.eps_schedule().len(),
                    r.defect,
                    r.complementarity,
                    r.friction,
                    r.penetration,
                    r.bounds,
                    r.pin,
                    r.periodicity,
                    trajopt::ACCEPT_TOL
                ),
            ))
        })
    }
}

// ---------------------------------------------------------------------------
// Balance MPC
// ---------------------------------------------------------------------------

pub struct MpcState {
    mpc: BalanceMpc,
    dt: f64,
}

/// The defaults of `cube mpc balance`.
#[no_mangle]
pub extern "C" fn ic_mpc_default_options() -> ic_mpc_options {
    let c = MpcConfig::default();
    ic_mpc_options {
        horizon: c.horizon,
        dt: c.dt,
        u_max: c.u_max,
        q_angle: c.q_angle,
        q_rate: c.q_rate,
        q_wheel_rate: c.q_wheel_rate,
        r_torque: c.r_torque,
        friction_margin: c.friction_margin,
        formulation: match c.formulation {
            Formulation::Sparse => IC_FORMULATION_SPARSE,
            Formulation::Condensed => IC_FORMULATION_CONDENSED,
        },
    }
}

/// A balance MPC (linearized on corner A around the upright, Clarabel QP)
/// with `options` (NULL: the defaults) and the model parameters it
/// believes: `n_params` names and values (the defaults for the others).
/// NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_new(
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
) -> *mut ic_mpc {
    create::<ic_mpc>("ic_mpc_new", || {
        let o = if options.is_null() { ic_mpc_default_options() } else { unsafe { options.read_unaligned() } };
        let formulation = match o.formulation {
            IC_FORMULATION_SPARSE => Formulation::Sparse,
            IC_FORMULATION_CONDENSED => Formulation::Condensed,
            f => {
                return Err(Error::invalid("formulation", format!("{f} is not IC_FORMULATION_SPARSE (0) or IC_FORMULATION_CONDENSED (1)")))
            }
        };
        let cfg = MpcConfig {
            horizon: o.horizon,
            dt: o.dt,
            u_max: o.u_max,
            q_angle: o.q_angle,
            q_rate: o.q_rate,
            q_wheel_rate: o.q_wheel_rate,
            r_torque: o.r_torque,
            friction_margin: o.friction_margin,
            formulation,
            ..MpcConfig::default()
        };
        cfg.validate().map_err(|e| Error::new(IC_INVALID_ARGUMENT, e))?;
        let p = unsafe { read_params(param_names, param_values, n_params) }?;
        let mpc = BalanceMpc::new(&p, cfg.balance_settings())
            .map_err(|e| Error::new(IC_INVALID_ARGUMENT, format!("no balance MPC for these options and parameters: {e}")))?;
        Ok(MpcState { mpc, dt: o.dt })
    })
}

/// Frees an MPC (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_free(mpc: *mut ic_mpc) {
    unsafe { free(mpc, "ic_mpc_free") }
}

/// One control step: the torque for the measured `state[8]` (finite), to be
/// held for one control period (`ic_mpc_period`). `solve_seconds` may be
/// NULL. When the QP fails the saturated LQR of the same model gives the
/// torque (still IC_OK; `ic_mpc_fallbacks` counts these).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_step(mpc: *mut ic_mpc, state: *const f64, torque: *mut f64, solve_seconds: *mut f64) -> ic_status {
    unsafe {
        call(mpc, "ic_mpc_step", |s| {
            let x = read_array::<IC_NX>(state, "state")?;
            if torque.is_null() {
                return Err(Error::null("torque"));
            }
            let out = s.mpc.control(0.0, &x);
            torque.write_unaligned(out.u);
            write_optional(solve_seconds, &[out.solve_seconds]);
            Ok(())
        })
    }
}

/// The control period dt [s] (NaN for an invalid handle).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_period(mpc: *const ic_mpc) -> f64 {
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_period", |s| Ok(s.dt)) }.unwrap_or(f64::NAN)
}

/// Steps whose QP failed and whose torque came from the saturated LQR.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_fallbacks(mpc: *const ic_mpc) -> usize {
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_fallbacks", |s| Ok(s.mpc.fallbacks)) }.unwrap_or(0)
}

// ---------------------------------------------------------------------------
// Simulator
// ---------------------------------------------------------------------------

pub struct SimState {
    sim: Simulator,
}

/// The exact-contact simulator (semi-implicit Euler, Stewart-Trinkle LCP
/// per step) at step `dt` in [1e-6, 0.1] s, with `n_params` parameters by
/// name (the defaults for the others). The state starts at zero: call
/// `ic_sim_reset`. NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_new(dt: f64, param_names: *const *const c_char, param_values: *const f64, n_params: usize) -> *mut ic_sim {
    create::<ic_sim>("ic_sim_new", || {
        if !(dt.is_finite() && (1e-6..=0.1).contains(&dt)) {
            return Err(Error::invalid("dt", format!("{dt} is outside the allowed range [1e-6, 0.1]")));
        }
        let p = unsafe { read_params(param_names, param_values, n_params) }?;
        let sim = Simulator::new(&MODEL_INFO, &p.to_array(), SimSettings::default().dt(dt))
            .map_err(|e| Error::new(IC_INVALID_ARGUMENT, e.to_string()))?;
        Ok(SimState { sim })
    })
}

/// Frees a simulator (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_free(sim: *mut ic_sim) {
    unsafe { free(sim, "ic_sim_free") }
}

/// Sets the state (`state[8]`, finite) and the time to zero.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_reset(sim: *mut ic_sim, state: *const f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_reset", |s| {
            let x = read_array::<IC_NX>(state, "state")?;
            s.sim.reset(&x).map_err(|e| Error::invalid("state", e))
        })
    }
}

/// One step of dt under motor torque `u` (finite). Writes the new state to
/// `state[8]` and the step's mean contact forces to `forces[8]` (either may
/// be NULL). IC_SOLVE_FAILED when the contact LCP cannot be solved (the
/// state is then left unchanged).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_step(sim: *mut ic_sim, u: f64, state: *mut f64, forces: *mut f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_step", |s| {
            finite("u", u)?;
            let info = s.sim.step(&[u]).map_err(|e| Error::new(IC_SOLVE_FAILED, e.to_string()))?;
            write_optional(state, s.sim.state());
            write_optional(forces, info.contact_forces());
            Ok(())
        })
    }
}

/// The current state into `state[8]`.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_get_state(sim: *const ic_sim, state: *mut f64) -> ic_status {
    unsafe {
        call(sim as *mut ic_sim, "ic_sim_get_state", |s| {
            if state.is_null() {
                return Err(Error::null("state"));
            }
            write_optional(state, s.sim.state());
            Ok(())
        })
    }
}

/// Time since the last reset [s] (NaN for an invalid handle).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_time(sim: *const ic_sim) -> f64 {
    unsafe { run(sim as *mut ic_sim, "ic_sim_time", |s| Ok(s.sim.time())) }.unwrap_or(f64::NAN)
}

/// A push: adds M(q)^-1 impulse to the velocities, for a generalized
/// impulse `impulse[4]` on (x, y, theta, alpha) (finite).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_push(sim: *mut ic_sim, impulse: *const f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_push", |s| {
            let j = read_array::<IC_NQ>(impulse, "impulse")?;
            s.sim.apply_impulse(&j).map_err(|e| Error::new(IC_SOLVE_FAILED, e.to_string()))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_is_caught_reported_and_poisons_the_handle() {
        let sim = unsafe { ic_sim_new(1e-3, std::ptr::null(), std::ptr::null(), 0) };
        assert!(!sim.is_null());
        let status = unsafe { call(sim, "test_panic", |_| -> Result<(), Error> { panic!("deliberate") }) };
        assert_eq!(status, IC_INTERNAL);
        let msg = unsafe { CStr::from_ptr(ic_last_error(sim as *const c_void)) }.to_str().unwrap().to_string();
        assert!(msg.contains("deliberate") && msg.contains("unusable"), "{msg}");
        let x = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(unsafe { ic_sim_reset(sim, x.as_ptr()) }, IC_INTERNAL);
        unsafe { ic_sim_free(sim) };
        // A panicking constructor gives NULL and the thread's message.
        let p = create::<ic_sim>("test_new", || -> Result<SimState, Error> { panic!("in new") });
        assert!(p.is_null());
        let msg = unsafe { CStr::from_ptr(ic_last_error(std::ptr::null())) }.to_str().unwrap().to_string();
        assert!(msg.contains("in new"), "{msg}");
    }

    #[test]
    fn enum_names_are_the_toml_names() {
        assert_eq!(parse_enum::<trajopt::ProblemKind>("problem", "swing-up", "").ok(), Some(trajopt::ProblemKind::SwingUp));
        assert_eq!(parse_enum::<Friction>("friction", "coulomb", "").ok(), Some(Friction::Coulomb));
        let e = parse_enum::<Friction>("friction", "sticky", "cone, coulomb").err().unwrap();
        assert_eq!(e.message, "invalid `friction`: \"sticky\" is not one of cone, coulomb");
    }
}
