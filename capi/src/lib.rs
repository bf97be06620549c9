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
//! Every handle belongs to one generated model (`cube2d` unless a
//! `*_new_model` names another); its lengths (`ic_model_dims`) and its
//! layouts are the model's manifest's (README, "The generated functions"):
//! for `cube2d` the state `(x, y, theta, alpha, xd, yd, thetad, alphad)`,
//! one input `u`, contact forces `(lt_A, ln_A, lt_B, ln_B, lt_C, ln_C, lt_D,
//! ln_D)`, parameters by name (`m_c, m_w, I_c, I_w, b_c, b_w, g, L, mu`).

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::ffi::{c_char, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use cube::control::runs::{MpcConfig, Resolve};
use cube::control::{BalanceMpc, Controller, Formulation};
use cube::runtime::sim::{SimSettings, Simulator};
use cube::runtime::trajectory::Trajectory;
use cube::runtime::{ModelInfo, ParamValues};
use cube::trajopt::{self, ConfigError, RawConfig, TrajoptConfig};

// ---------------------------------------------------------------------------
// Constants and plain types
// ---------------------------------------------------------------------------

/// `ic_mpc_options.formulation`: states kept as QP variables (banded KKT, the default).
pub const IC_FORMULATION_SPARSE: i32 = 0;
/// `ic_mpc_options.formulation`: states eliminated (dense KKT).
pub const IC_FORMULATION_CONDENSED: i32 = 1;

/// `ic_controller_new`'s kinds: the balance MPC on the model's balance
/// contact (Clarabel).
pub const IC_CONTROLLER_BALANCE_MPC: i32 = 0;
/// The LQR of the balance MPC's model and weights, saturated at u_max.
pub const IC_CONTROLLER_LQR: i32 = 1;
/// The paper's PD + QP baseline (the model's, where it has one).
pub const IC_CONTROLLER_PD: i32 = 2;
/// The time-varying MPC along a reference passed in, then the balance MPC.
pub const IC_CONTROLLER_TRACKING_MPC: i32 = 3;
/// The contact-implicit MPC (Ipopt on the full model every period) from
/// the ground, no reference: the swing-up and the balance.
pub const IC_CONTROLLER_CONTACT_IMPLICIT_MPC: i32 = 4;

/// `ic_mpc_options.size` of this version of the header (`sizeof(ic_mpc_options)`).
pub const IC_MPC_OPTIONS_SIZE: usize = 64;
const _: () = assert!(IC_MPC_OPTIONS_SIZE == std::mem::size_of::<ic_mpc_options>());

/// The sizes of a model: every array of the API has a length made of these.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ic_dims {
    /// Generalized coordinates.
    pub nq: usize,
    /// States: the coordinates, then their rates (2 nq).
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Contact points.
    pub n_contacts: usize,
    /// Contact force components, `(lt, ln)` per contact (2 n_contacts).
    pub n_forces: usize,
    /// Physical parameters.
    pub n_params: usize,
}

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
    /// max |u| over every input.
    pub peak_input: f64,
    /// Wall time of the whole solve [s].
    pub solve_seconds: f64,
    pub residuals: ic_residuals,
}

/// Settings of the balance MPC (`ic_mpc_default_options()` gives the
/// defaults). Versioned: `size` is the caller's `sizeof(ic_mpc_options)`,
/// so a library with more fields still reads an older caller's struct.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ic_mpc_options {
    /// `sizeof(ic_mpc_options)` (IC_MPC_OPTIONS_SIZE); set by `ic_mpc_default_options`.
    pub size: usize,
    /// Prediction horizon in control periods, [1, 500]. Default 30.
    pub horizon: usize,
    /// Control period [s], [0.001, 1]. Default 0.02.
    pub dt: f64,
    /// Input limit |u| <= u_max, [1e-6, 1e6]. Default 10.
    pub u_max: f64,
    /// The MPC keeps the contact force inside friction_margin * mu, [0, 1]. Default 0.7.
    pub friction_margin: f64,
    /// Least normal force on the contact, as a fraction of its resting value, [0, 1]. Default 0.2.
    pub min_normal_fraction: f64,
    /// Wall-clock limit of one QP solve [s], [1e-4, 10]; a late solve falls back to the LQR. Default 0.05.
    pub qp_time_limit: f64,
    /// IC_FORMULATION_SPARSE (default) or IC_FORMULATION_CONDENSED.
    pub formulation: i32,
}

/// A trajectory-optimization problem and its solver (opaque).
pub struct ic_trajopt {
    _private: [u8; 0],
}

/// A balance MPC on the model's balance contact (opaque).
pub struct ic_mpc {
    _private: [u8; 0],
}

/// The exact-contact simulator of a model (opaque).
pub struct ic_sim {
    _private: [u8; 0],
}

/// Any controller of a model, one kind of `IC_CONTROLLER_*` (opaque).
pub struct ic_controller {
    _private: [u8; 0],
}

/// What a controller's steps have cost so far (`ic_controller_stats`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ic_controller_statistics {
    /// Control steps (`ic_controller_step` calls that returned IC_OK).
    pub steps: usize,
    /// Steps whose optimizer failed or ran out of time, so a safe input was
    /// applied (the balance MPC's LQR, the contact-implicit MPC's last
    /// feasible plan).
    pub fallbacks: usize,
    /// Steps whose optimizer was stopped by its wall-clock limit (its point
    /// used if feasible, else a fallback): the machine was too slow or too
    /// busy for the period.
    pub late: usize,
    /// The optimizer's iterations in all steps and in the last one (0 for
    /// a law without one: the LQR, the PD).
    pub iterations: usize,
    pub last_iterations: usize,
    /// Wall-clock time of the last step and the longest [s].
    pub last_solve_seconds: f64,
    pub max_solve_seconds: f64,
    /// The controller's period now [s] (a contact-implicit MPC that handed
    /// over to the balance MPC runs at the balance MPC's).
    pub period: f64,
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
const MAGIC_CONTROLLER: u64 = 0x1c7a_0004_c0e7_2011;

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

impl Opaque for ic_controller {
    type Inner = ControllerState;
    const MAGIC: u64 = MAGIC_CONTROLLER;
    const NAME: &'static str = "ic_controller";
}

/// Every live handle. The pointer a C caller holds is not an address but
/// a slot number and the slot's generation, so a stale pointer (freed,
/// then its memory reused by a new handle) is refused instead of reaching
/// the new handle: a second `free` of an old handle cannot release a new
/// one. Looking a handle up takes this lock once per call, without
/// allocating.
struct Table {
    slots: Vec<Slot>,
    vacant: Vec<usize>,
}

struct Slot {
    generation: u64,
    magic: u64,
    /// The boxed `Handle<T>` (its `Header` first), or null when vacant.
    header: *mut Header,
    drop_box: unsafe fn(*mut Header),
}

// SAFETY: the table only stores the pointers; every access to a handle
// follows the C API's rule that one handle is used by one thread at a time.
unsafe impl Send for Table {}

static TABLE: Mutex<Table> = Mutex::new(Table { slots: Vec::new(), vacant: Vec::new() });

/// Slot numbers take the low 24 bits of a handle's value (plus one, so no
/// handle is NULL), the generation the bits above.
const SLOT_BITS: u32 = 24;

fn table() -> std::sync::MutexGuard<'static, Table> {
    TABLE.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

unsafe fn drop_handle<T>(header: *mut Header) {
    drop(unsafe { Box::from_raw(header as *mut Handle<T>) });
}

impl Table {
    fn insert<T>(&mut self, magic: u64, handle: Box<Handle<T>>) -> Option<usize> {
        let header = Box::into_raw(handle) as *mut Header;
        let slot = match self.vacant.pop() {
            Some(i) => i,
            None if self.slots.len() < (1 << SLOT_BITS) - 1 => {
                self.slots.push(Slot { generation: 0, magic: 0, header: std::ptr::null_mut(), drop_box: drop_handle::<T> });
                self.slots.len() - 1
            }
            None => {
                // SAFETY: just made from a Box<Handle<T>>.
                unsafe { drop_handle::<T>(header) };
                return None;
            }
        };
        let s = &mut self.slots[slot];
        s.generation = s.generation.wrapping_add(1) & (u64::MAX >> SLOT_BITS);
        s.magic = magic;
        s.header = header;
        s.drop_box = drop_handle::<T>;
        Some(((s.generation as usize) << SLOT_BITS) | (slot + 1))
    }

    /// The handle behind `value` if it is live (and of kind `magic`, when given).
    fn find(&self, value: usize, magic: Option<u64>) -> Option<(usize, *mut Header)> {
        let slot = (value & ((1 << SLOT_BITS) - 1)).checked_sub(1)?;
        let generation = (value >> SLOT_BITS) as u64;
        let s = self.slots.get(slot)?;
        (!s.header.is_null() && s.generation == generation && magic.is_none_or(|m| m == s.magic)).then_some((slot, s.header))
    }

    fn remove(&mut self, slot: usize) -> (*mut Header, unsafe fn(*mut Header)) {
        let s = &mut self.slots[slot];
        let taken = (std::mem::replace(&mut s.header, std::ptr::null_mut()), s.drop_box);
        s.magic = 0;
        self.vacant.push(slot);
        taken
    }
}

/// Run a constructor: a handle, or NULL with the thread's error set.
fn create<P: Opaque>(func: &str, f: impl FnOnce() -> Result<P::Inner, Error>) -> *mut P {
    let result = catch_unwind(AssertUnwindSafe(|| {
        f().and_then(|inner| {
            let handle = Handle { header: Header { magic: P::MAGIC, poisoned: false, error: CString::default() }, inner };
            let value = table().insert(P::MAGIC, Box::new(handle)).ok_or_else(|| Error::new(IC_INTERNAL, "too many live handles"))?;
            Ok(value as *mut P)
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
    let Some((_, header)) = table().find(ptr as usize, Some(P::MAGIC)) else {
        return Err(Error::invalid(P::NAME, format!("not a live {} handle (freed, or another kind)", P::NAME)));
    };
    // SAFETY: a live slot of kind P holds a Box<Handle<P::Inner>>; the C
    // API's rule (one thread per handle at a time) makes this the only
    // reference.
    let h = unsafe { &mut *(header as *mut Handle<P::Inner>) };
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
        if let Some((_, header)) = table().find(ptr as usize, Some(P::MAGIC)) {
            // SAFETY: as in `handle_mut`; the method's own borrow has ended.
            let h = unsafe { &mut *header };
            h.error = c_string(&message);
            h.poisoned |= poison;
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
        let taken = {
            let mut t = table();
            t.find(ptr as usize, Some(P::MAGIC)).map(|(slot, _)| t.remove(slot))
        };
        match taken {
            // SAFETY: the slot held this box and no longer does.
            Some((header, drop_box)) => unsafe { drop_box(header) },
            None => set_thread_error(&format!("{func}: not a live {} handle (freed twice, or another kind); nothing freed", P::NAME)),
        }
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

/// An input array of `n` values, copied and checked finite.
unsafe fn read_vec(ptr: *const f64, n: usize, field: &str) -> Result<Vec<f64>, Error> {
    let mut out = vec![0.0; n];
    unsafe { read_into(ptr, &mut out, field) }?;
    Ok(out)
}

/// [`read_vec`] into a buffer the handle keeps: the step functions
/// allocate nothing (the field is named only on an error).
unsafe fn read_into(ptr: *const f64, out: &mut [f64], field: &str) -> Result<(), Error> {
    if ptr.is_null() {
        return Err(Error::null(field));
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = unsafe { ptr.add(i).read_unaligned() };
        if !o.is_finite() {
            return Err(Error::invalid(&format!("{field}[{i}]"), format!("{o} is not finite")));
        }
    }
    Ok(())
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

/// A model by name (NULL: the default model, `cube2d`).
unsafe fn model_arg(name: *const c_char) -> Result<&'static ModelInfo, Error> {
    if name.is_null() {
        return cube::models::by_name(cube::models::default_name()).map_err(|e| Error::invalid("model", e));
    }
    let name = unsafe { str_arg(name, "model") }?;
    cube::models::by_name(name).map_err(|e| Error::invalid("model", e))
}

fn dims_of(model: &ModelInfo) -> ic_dims {
    let d = model.dims;
    ic_dims { nq: d.nq, nx: d.nx, nu: d.nu, n_contacts: d.n_contacts, n_forces: d.n_forces, n_params: model.params.len() }
}

/// `n` names and values (arrays that may be NULL only when `n` is 0).
unsafe fn read_named(names: *const *const c_char, values: *const f64, n: usize, what: &str) -> Result<Vec<(String, f64)>, Error> {
    if n == 0 {
        return Ok(vec![]);
    }
    if names.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`{what}_names` is NULL but n_{what}s = {n}")));
    }
    if values.is_null() {
        return Err(Error::new(IC_NULL_POINTER, format!("`{what}_values` is NULL but n_{what}s = {n}")));
    }
    if n > 1024 {
        return Err(Error::invalid(&format!("n_{what}s"), format!("{n} is outside the allowed range [0, 1024]")));
    }
    let mut out = vec![];
    for i in 0..n {
        let name = unsafe { str_arg(names.add(i).read_unaligned(), &format!("{what}_names[{i}]")) }?;
        let value = finite(&format!("{what}_values[{i}]"), unsafe { values.add(i).read_unaligned() })?;
        out.push((name.to_string(), value));
    }
    Ok(out)
}

/// Model parameters: the defaults with `n` overrides by name.
unsafe fn read_params(model: &'static ModelInfo, names: *const *const c_char, values: *const f64, n: usize) -> Result<ParamValues, Error> {
    let mut p = ParamValues::defaults(model);
    for (i, (name, value)) in unsafe { read_named(names, values, n, "param") }?.into_iter().enumerate() {
        p.set(&name, value).map_err(|e| Error::invalid(&format!("param_names[{i}]"), e))?;
    }
    Ok(p)
}

/// One of `allowed` names, as its type parses it.
fn parse_name<T: std::str::FromStr<Err = String>>(field: &str, value: &str) -> Result<T, Error> {
    value.parse::<T>().map_err(|e| Error::invalid(field, e))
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
        match table().find(handle as usize, None) {
            // SAFETY: a live handle's header; its message stays until the
            // next failure on the handle or its free.
            Some((_, header)) => unsafe { (*header).error.as_ptr() },
            None => c"ic_last_error: not a live inertia_cube handle".as_ptr(),
        }
    }));
    result.unwrap_or(c"ic_last_error: internal error".as_ptr())
}

/// The sizes of `model` (NULL: `cube2d`) into `dims`.
#[no_mangle]
pub unsafe extern "C" fn ic_model_dims(model: *const c_char, dims: *mut ic_dims) -> ic_status {
    call_free("ic_model_dims", || {
        let m = unsafe { model_arg(model) }?;
        if dims.is_null() {
            return Err(Error::null("dims"));
        }
        unsafe { dims.write_unaligned(dims_of(m)) };
        Ok(())
    })
}

/// The start of a balance run (`cube mpc balance --offset`): the model at
/// rest on its balance contact, `offset` away from the resting pose (for
/// `cube2d`: the cube's angle theta* + offset, corner A at the origin), with
/// `n_params` parameters by name. Writes `nx` values into `state`.
#[no_mangle]
pub unsafe extern "C" fn ic_balance_start(
    model: *const c_char,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    offset: f64,
    state: *mut f64,
) -> ic_status {
    call_free("ic_balance_start", || {
        let m = unsafe { model_arg(model) }?;
        finite("offset", offset)?;
        let p = unsafe { read_params(m, param_names, param_values, n_params) }?;
        if state.is_null() {
            return Err(Error::null("state"));
        }
        let task = cube::problems::balancing(m).map_err(|e| Error::invalid("model", e))?;
        let rest = task.rest(&p).map_err(|e| Error::invalid("param_values", e))?;
        let s = task.start(&p, &rest, offset).map_err(|e| Error::invalid("offset", e))?;
        unsafe { write_optional(state, &s) };
        Ok(())
    })
}

// ---------------------------------------------------------------------------
// Trajectory optimization
// ---------------------------------------------------------------------------

pub struct TrajoptState {
    raw: RawConfig,
    config: TrajoptConfig,
    model: &'static ModelInfo,
    guess: Option<Trajectory>,
    toml: CString,
    /// Set by `ic_trajopt_cancel`, also registered in [`CANCEL_TOKENS`].
    cancel: Arc<AtomicBool>,
}

/// The cancel token of every live `ic_trajopt`, by address: a cancel from
/// another thread must not touch the handle, which the solving thread
/// holds exclusively.
static CANCEL_TOKENS: Mutex<BTreeMap<usize, Arc<AtomicBool>>> = Mutex::new(BTreeMap::new());

fn cancel_tokens() -> std::sync::MutexGuard<'static, BTreeMap<usize, Arc<AtomicBool>>> {
    CANCEL_TOKENS.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Register a new handle's token (the handle is not shared yet).
fn registered(ptr: *mut ic_trajopt) -> *mut ic_trajopt {
    if let Some((_, header)) = table().find(ptr as usize, Some(MAGIC_TRAJOPT)) {
        // SAFETY: `ptr` was just returned by `create`: a live, unshared handle.
        let token = unsafe { &(*(header as *mut Handle<TrajoptState>)).inner.cancel }.clone();
        cancel_tokens().insert(ptr as usize, token);
    }
    ptr
}

fn resolve(raw: RawConfig) -> Result<(TrajoptConfig, &'static ModelInfo), Error> {
    let config = trajopt::resolve(raw).map_err(|e| Error::new(IC_INVALID_ARGUMENT, e))?;
    let model = cube::models::by_name(&config.model).map_err(|e| Error::invalid("model", e))?;
    Ok((config, model))
}

impl TrajoptState {
    fn new(raw: RawConfig) -> Result<Self, Error> {
        let (config, model) = resolve(raw.clone())?;
        if config.ipopt != Default::default() {
            check_ipopt_settings(&config)?;
        }
        Ok(TrajoptState { raw, config, model, guess: None, toml: CString::default(), cancel: Arc::new(AtomicBool::new(false)) })
    }

    /// Apply a change; on an invalid result nothing changes.
    fn update(&mut self, change: RawConfig) -> Result<(), Error> {
        let raw = self.raw.clone().merged_with(change);
        let (config, model) = resolve(raw.clone())?;
        // Ipopt judges its own settings (this takes the process's Ipopt lock,
        // so only when they changed).
        if config.ipopt != self.config.ipopt {
            check_ipopt_settings(&config)?;
        }
        if !std::ptr::eq(model, self.model) {
            self.guess = None;
        }
        self.raw = raw;
        self.config = config;
        self.model = model;
        Ok(())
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

/// A problem of the default model, `cube2d`, with the defaults of the CLI
/// (`cube trajopt PROBLEM`): `problem` is "swing-up" or "roll"; strict
/// preset, N = 100, cone friction. NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_new(problem: *const c_char) -> *mut ic_trajopt {
    unsafe { ic_trajopt_new_model(std::ptr::null(), problem) }
}

/// A problem of `model` (NULL: `cube2d`; `cube model list` names them) by
/// name (`cube --model MODEL model info` lists a model's problems). NULL on
/// error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_new_model(model: *const c_char, problem: *const c_char) -> *mut ic_trajopt {
    registered(create::<ic_trajopt>("ic_trajopt_new", || {
        let m = unsafe { model_arg(model) }?;
        let name = unsafe { str_arg(problem, "problem") }?;
        TrajoptState::new(RawConfig { model: Some(m.name.to_string()), problem: Some(name.to_string()), ..RawConfig::default() })
    }))
}

/// The sizes of the problem's model into `dims`.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_dims(problem: *const ic_trajopt, dims: *mut ic_dims) -> ic_status {
    unsafe {
        call(problem as *mut ic_trajopt, "ic_trajopt_dims", |s| {
            if dims.is_null() {
                return Err(Error::null("dims"));
            }
            dims.write_unaligned(dims_of(s.model));
            Ok(())
        })
    }
}

/// A problem from the text of a TOML problem file (the fields of
/// `cube trajopt --config`, `problem` among them; unknown fields are
/// rejected). NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_from_toml(toml: *const c_char) -> *mut ic_trajopt {
    registered(create::<ic_trajopt>("ic_trajopt_from_toml", || {
        let text = unsafe { str_arg(toml, "toml") }?;
        TrajoptState::new(RawConfig::from_toml(text)?)
    }))
}

/// Frees a problem (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_free(problem: *mut ic_trajopt) {
    let _ = catch_unwind(|| cancel_tokens().remove(&(problem as usize)));
    unsafe { free(problem, "ic_trajopt_free") }
}

/// Stops the solve running on `problem` (from any thread, while
/// `ic_trajopt_solve` runs on another), or, when none runs, the next one.
/// Ipopt sees the stop at its next iteration (milliseconds at the sizes the
/// benchmarks use; one factorization of a very large problem is not
/// interrupted); the solve then returns IC_SOLVE_FAILED with the last
/// iterate and `ipopt_status` 5 (User_Requested_Stop). The handle itself is
/// not touched, so this is safe during a solve; IC_INVALID_ARGUMENT if
/// `problem` is not a live `ic_trajopt`.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_cancel(problem: *const ic_trajopt) -> ic_status {
    let found = catch_unwind(|| cancel_tokens().get(&(problem as usize)).map(|t| t.store(true, Ordering::SeqCst)).is_some());
    match found {
        Ok(true) => IC_OK,
        Ok(false) => {
            set_thread_error("ic_trajopt_cancel: invalid `ic_trajopt`: not a live ic_trajopt handle");
            IC_INVALID_ARGUMENT
        }
        Err(_) => IC_INTERNAL,
    }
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

/// One of the model's problems by name ("swing-up" or "roll" for `cube2d`).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_problem(problem: *mut ic_trajopt, kind: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_problem", || {
            let v = str_arg(kind, "kind")?;
            Ok(RawConfig { problem: Some(v.to_string()), ..RawConfig::default() })
        })
    }
}

/// "strict" (exact contact) or "paper" (the paper's slack).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_preset(problem: *mut ic_trajopt, preset: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_preset", || {
            let v = parse_name("preset", str_arg(preset, "preset")?)?;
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
            let v = parse_name("friction", str_arg(friction, "friction")?)?;
            Ok(RawConfig { friction: Some(v), ..RawConfig::default() })
        })
    }
}

/// "none", "effort", "time" or "speed" (where the problem defines it: the cube's roll).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_objective(problem: *mut ic_trajopt, objective: *const c_char) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_objective", || {
            let v = parse_name("objective", str_arg(objective, "objective")?)?;
            Ok(RawConfig { objective: Some(v), ..RawConfig::default() })
        })
    }
}

/// The input limit |u| <= u_max, in (0, inf).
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

/// A model parameter by name (for `cube2d`: `m_c, m_w, I_c, I_w, b_c, b_w,
/// g, L, mu`), range-checked.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_param(problem: *mut ic_trajopt, name: *const c_char, value: f64) -> ic_status {
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_param", || {
            let name = str_arg(name, "name")?;
            Ok(RawConfig { params: BTreeMap::from([(name.to_string(), value)]), ..RawConfig::default() })
        })
    }
}

/// Ipopt's iteration limit per stage of the continuation, in [1, 2147483647] (default 3000).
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

/// The initial guess of the next solves (instead of the problem's own):
/// the time step `h` > 0, `knots + 1` states (row-major, nx each), `knots`
/// inputs (nu each) and `knots` force rows (n_forces each); resampled when
/// `knots` differs from the problem's N. `knots == 0` clears it.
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
            if knots > trajopt::config::MAX_KNOTS {
                return Err(Error::invalid("knots", format!("{knots} is outside the allowed range [0, {}]", trajopt::config::MAX_KNOTS)));
            }
            if !(h.is_finite() && h > 0.0) {
                return Err(Error::invalid("h", format!("{h} is outside the allowed range (0, inf)")));
            }
            for (ptr, name) in [(states, "states"), (inputs, "inputs"), (forces, "forces")] {
                if ptr.is_null() {
                    return Err(Error::null(name));
                }
            }
            let d = s.model.dims;
            let mut traj = Trajectory { h, states: vec![], inputs: vec![], forces: vec![], slacks: vec![] };
            for k in 0..=knots {
                traj.states.push(read_vec(states.add(k * d.nx), d.nx, &format!("states[{k}]"))?);
            }
            for k in 0..knots {
                traj.inputs.push(read_vec(inputs.add(k * d.nu), d.nu, &format!("inputs[{k}]"))?);
                traj.forces.push(read_vec(forces.add(k * d.n_forces), d.n_forces, &format!("forces[{k}]"))?);
            }
            s.guess = Some(traj);
            Ok(())
        })
    }
}

/// N of the current settings (0 for an invalid handle): the arrays of
/// `ic_trajopt_solve` need N + 1 times, (N + 1) * nx states, N * nu inputs
/// and N * n_forces forces (`ic_trajopt_dims`).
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
/// NULL with length 0): `times` (N + 1: t_k = k h), `states` ((N + 1) x nx,
/// row-major), `inputs` (N x nu: u of the interval starting at each knot),
/// `forces` (N x n_forces), and `summary`. All lengths are checked before
/// the solve. IC_OK only when the solve succeeded (summary.success); on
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
            let d = s.model.dims;
            let times = OutArray::new(times, times_len, n + 1, "times", "N + 1", n)?;
            let states = OutArray::new(states, states_len, (n + 1) * d.nx, "states", &format!("(N + 1) * {}", d.nx), n)?;
            let inputs = OutArray::new(inputs, inputs_len, n * d.nu, "inputs", &format!("N * {}", d.nu), n)?;
            let forces = OutArray::new(forces, forces_len, n * d.n_forces, "forces", &format!("N * {}", d.n_forces), n)?;
            let cfg = s.config.clone();
            let guess = s.guess.clone();
            let cancel = s.cancel.clone();
            // The solve works on its own transcription: a panic in it leaves
            // the handle's settings intact, so it does not poison the handle.
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                let mut t = trajopt::build(&cfg).map_err(|e| Error::new(IC_INVALID_ARGUMENT, format!("the problem cannot be built: {e}")))?;
                if let Some(g) = guess {
                    t.set_guess(&g.resample(cfg.knots));
                }
                let outcome = trajopt::solve(&mut t, Some(cancel.clone()), None);
                // A cancel stops this solve only.
                cancel.store(false, Ordering::SeqCst);
                Ok(outcome)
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
                    states.set(k * d.nx + i, v);
                }
            }
            for k in 0..n {
                for (i, &v) in traj.inputs[k].iter().enumerate() {
                    inputs.set(k * d.nu + i, v);
                }
                for (i, &v) in traj.forces[k].iter().enumerate() {
                    forces.set(k * d.n_forces + i, v);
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
                    peak_input: traj.peak_inputs(),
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
    wrap: WrapCheck,
    /// The step's state and inputs, kept so that a step allocates nothing.
    x: Vec<f64>,
    u: Vec<f64>,
}

/// The defaults of `cube mpc balance`.
#[no_mangle]
pub extern "C" fn ic_mpc_default_options() -> ic_mpc_options {
    let c = MpcConfig::default();
    ic_mpc_options {
        size: IC_MPC_OPTIONS_SIZE,
        horizon: c.horizon,
        dt: c.dt,
        u_max: c.u_max,
        friction_margin: c.friction_margin,
        min_normal_fraction: c.min_normal_fraction,
        qp_time_limit: c.qp_time_limit,
        formulation: match c.formulation {
            Formulation::Sparse => IC_FORMULATION_SPARSE,
            Formulation::Condensed => IC_FORMULATION_CONDENSED,
        },
    }
}

/// The caller's options: the defaults, overwritten by as many fields as
/// the caller's `size` says its struct has.
unsafe fn read_options(options: *const ic_mpc_options) -> Result<ic_mpc_options, Error> {
    let mut o = ic_mpc_default_options();
    if options.is_null() {
        return Ok(o);
    }
    let size = unsafe { std::ptr::addr_of!((*options).size).read_unaligned() };
    if size < std::mem::size_of::<usize>() || size > IC_MPC_OPTIONS_SIZE {
        return Err(Error::invalid(
            "options.size",
            format!("{size} is outside the allowed range [{}, {IC_MPC_OPTIONS_SIZE}]: set it to sizeof(ic_mpc_options), or start from ic_mpc_default_options()", std::mem::size_of::<usize>()),
        ));
    }
    // SAFETY: the caller's struct has `size` valid bytes, a prefix of ours.
    unsafe { std::ptr::copy_nonoverlapping(options as *const u8, std::ptr::addr_of_mut!(o) as *mut u8, size) };
    o.size = IC_MPC_OPTIONS_SIZE;
    Ok(o)
}

/// A balance MPC of the default model `cube2d` on corner A: see
/// `ic_mpc_new_model`.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_new(
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
) -> *mut ic_mpc {
    unsafe { ic_mpc_new_model(std::ptr::null(), options, param_names, param_values, n_params, std::ptr::null(), std::ptr::null(), 0) }
}

/// A balance MPC of `model` (NULL: `cube2d`), linearized at its resting pose
/// on its balance contact (computed from the model and the parameters),
/// with `options` (NULL: the defaults), the model parameters it believes
/// (`n_params` names and values; the defaults for the others) and weights
/// (`n_weights` names of reduced states or inputs, e.g. for `cube2d`
/// "theta", "thetad", "alphad" [rad, rad/s] and "u"; the model's defaults
/// for the others). NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ic_mpc_new_model(
    model: *const c_char,
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
) -> *mut ic_mpc {
    create::<ic_mpc>("ic_mpc_new", || {
        let m = unsafe { model_arg(model) }?;
        let o = unsafe { read_options(options) }?;
        let cfg = unsafe { mpc_config(m, &o, param_names, param_values, n_params, weight_names, weight_values, n_weights) }?;
        let setup = cfg.setup().map_err(|e| Error::new(IC_INVALID_ARGUMENT, e))?;
        let mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(&setup))
            .map_err(|e| Error::new(IC_INVALID_ARGUMENT, format!("no balance MPC for these options and parameters: {e}")))?;
        let wrap = WrapCheck::new(&setup);
        Ok(MpcState { mpc, dt: o.dt, x: vec![0.0; m.dims.nx], u: vec![0.0; m.dims.nu], wrap })
    })
}

/// The configuration an MPC handle is made from: options, parameters and
/// weights by name, as `ic_mpc_new_model` reads them.
unsafe fn mpc_config(
    model: &'static ModelInfo,
    o: &ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
) -> Result<MpcConfig, Error> {
    let formulation = match o.formulation {
        IC_FORMULATION_SPARSE => Formulation::Sparse,
        IC_FORMULATION_CONDENSED => Formulation::Condensed,
        f => return Err(Error::invalid("formulation", format!("{f} is not IC_FORMULATION_SPARSE (0) or IC_FORMULATION_CONDENSED (1)"))),
    };
    let p = unsafe { read_params(model, param_names, param_values, n_params) }?;
    let mut cfg = MpcConfig {
        model: model.name.to_string(),
        horizon: o.horizon,
        dt: o.dt,
        u_max: o.u_max,
        friction_margin: o.friction_margin,
        min_normal_fraction: o.min_normal_fraction,
        qp_time_limit: o.qp_time_limit,
        formulation,
        params: p.to_map(),
        ..MpcConfig::default()
    };
    for (name, value) in unsafe { read_named(weight_names, weight_values, n_weights, "weight") }? {
        if model.input_names.contains(&name.as_str()) {
            cfg.input_weights.insert(name, value);
        } else {
            cfg.state_weights.insert(name, value);
        }
    }
    cfg.validate().map_err(|e| Error::new(IC_INVALID_ARGUMENT, e))?;
    Ok(cfg)
}

/// Angles are not wrapped by the controllers: a kept coordinate more than
/// pi from its resting value is refused, naming it.
#[derive(Clone, Debug)]
struct WrapCheck {
    kept: Vec<(usize, f64, &'static str)>,
}

impl WrapCheck {
    fn new(setup: &cube::control::runs::Setup) -> Self {
        let names = setup.model.coordinate_names;
        WrapCheck { kept: setup.coords.kept().into_iter().map(|i| (i, setup.rest.q[i], names[i])).collect() }
    }

    fn check(&self, state: &[f64]) -> Result<(), Error> {
        for &(i, rest, name) in &self.kept {
            if (state[i] - rest).abs() > std::f64::consts::PI {
                return Err(Error::invalid(
                    &format!("state[{i}]"),
                    format!("{name} = {} is more than pi from the resting {rest}: wrap the angle into (rest - pi, rest + pi]", state[i]),
                ));
            }
        }
        Ok(())
    }
}

pub struct ControllerState {
    controller: Box<dyn Controller + Send>,
    wrap: WrapCheck,
    x: Vec<f64>,
    u: Vec<f64>,
    stats: ic_controller_statistics,
}

/// A controller of `model` (NULL: `cube2d`) of kind `kind`
/// (`IC_CONTROLLER_*`), with `options` (NULL: the defaults; `horizon`,
/// `dt`, the friction and QP fields are those of the balance MPC, which the
/// LQR shares and the tracking and contact-implicit MPCs hand over to or
/// are compared with; `u_max` bounds every kind), the model parameters it
/// believes and weights by name as for `ic_mpc_new_model`.
///
/// `reference_*` are used by IC_CONTROLLER_TRACKING_MPC only (NULL and 0
/// for the others): a swing-up trajectory in the layout `ic_trajopt_solve`
/// writes, `reference_knots` = N intervals of `reference_h` seconds,
/// states `(N + 1) * nx`, inputs `N * nu`, forces `N * n_forces`; it must
/// start where the model's swing-up starts and end at its upright.
///
/// IC_CONTROLLER_CONTACT_IMPLICIT_MPC builds its transcription here and
/// makes its first plan, to convergence, from the model's swing-up start
/// (lying on face AB at rest for the cube: a fraction of a second, before
/// any step), then solves from the measured state at every step, each
/// solve stopped at its period; its period is 40 ms until, near the
/// upright, it hands over to the balance MPC, whose period
/// (`ic_controller_period`, asked after every step) it then has. Its
/// settings are the model's (README, "MPC swing-up without a reference").
///
/// NULL on error (see `ic_last_error(NULL)`).
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ic_controller_new(
    model: *const c_char,
    kind: i32,
    options: *const ic_mpc_options,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
    weight_names: *const *const c_char,
    weight_values: *const f64,
    n_weights: usize,
    reference_knots: usize,
    reference_h: f64,
    reference_states: *const f64,
    reference_inputs: *const f64,
    reference_forces: *const f64,
) -> *mut ic_controller {
    create::<ic_controller>("ic_controller_new", || {
        let m = unsafe { model_arg(model) }?;
        let o = unsafe { read_options(options) }?;
        let mut cfg = unsafe { mpc_config(m, &o, param_names, param_values, n_params, weight_names, weight_values, n_weights) }?;
        let bad = |e: String| Error::new(IC_INVALID_ARGUMENT, e);
        let controller: Box<dyn Controller + Send> = match kind {
            IC_CONTROLLER_BALANCE_MPC | IC_CONTROLLER_LQR | IC_CONTROLLER_PD => {
                cfg.controller = match kind {
                    IC_CONTROLLER_BALANCE_MPC => cube::control::runs::ControllerKind::Mpc,
                    IC_CONTROLLER_LQR => cube::control::runs::ControllerKind::Lqr,
                    _ => cube::control::runs::ControllerKind::Pd,
                };
                let setup = cfg.setup().map_err(bad)?;
                cfg.controller(&setup).map_err(bad)?
            }
            IC_CONTROLLER_TRACKING_MPC => {
                let d = m.dims;
                let n = reference_knots;
                if n == 0 || n > 100_000 {
                    return Err(Error::invalid("reference_knots", format!("{n} is outside the allowed range [1, 100000]")));
                }
                if !(reference_h.is_finite() && reference_h > 0.0) {
                    return Err(Error::invalid("reference_h", format!("{reference_h} must be positive and finite")));
                }
                let states = unsafe { read_vec(reference_states, (n + 1) * d.nx, "reference_states") }?;
                let inputs = unsafe { read_vec(reference_inputs, n * d.nu, "reference_inputs") }?;
                let forces = unsafe { read_vec(reference_forces, n * d.n_forces, "reference_forces") }?;
                let reference = Trajectory {
                    h: reference_h,
                    states: states.chunks(d.nx).map(<[f64]>::to_vec).collect(),
                    inputs: inputs.chunks(d.nu).map(<[f64]>::to_vec).collect(),
                    forces: forces.chunks(d.n_forces).map(<[f64]>::to_vec).collect(),
                    slacks: vec![],
                };
                let setup = cfg.setup().map_err(bad)?;
                cube::control::runs::check_reference_in(&setup, &reference).map_err(|e| Error::invalid("reference", e))?;
                Box::new(cube::control::runs::tracking_controller(&cfg, &setup, &reference).map_err(bad)?)
            }
            IC_CONTROLLER_CONTACT_IMPLICIT_MPC => {
                let setup = cfg.setup().map_err(bad)?;
                let (_, start, _) = cube::control::runs::reference_free_settings(&cfg, &setup).map_err(bad)?;
                Box::new(cube::control::runs::reference_free_controller(&cfg, &setup, &start, true).map_err(bad)?)
            }
            k => return Err(Error::invalid("kind", format!("{k} is not an IC_CONTROLLER_* kind (0 to 4)"))),
        };
        let setup = cfg.setup().map_err(bad)?;
        Ok(ControllerState { controller, wrap: WrapCheck::new(&setup), x: vec![0.0; m.dims.nx], u: vec![0.0; m.dims.nu], stats: ic_controller_statistics::default() })
    })
}

/// Frees a controller (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_controller_free(controller: *mut ic_controller) {
    unsafe { free(controller, "ic_controller_free") }
}

/// One control step at time `t` [s] since the start of the run (the
/// tracking MPC reads its reference at `t`; the others ignore it): the
/// inputs (`nu` values into `u`, held for `ic_controller_period`) for the
/// measured full state (`nx` values, finite; the balance controllers read
/// the pinned coordinates only, for `cube2d` theta, thetad and alphad, not
/// x and y; the tracking and contact-implicit MPCs read all of it). Angles
/// are not wrapped: a balance coordinate more than pi from its resting
/// value (theta near pi/4 + 2 pi) is IC_INVALID_ARGUMENT. `solve_seconds`
/// may be NULL. A failed or late solve falls back (the balance MPC to its
/// LQR, the contact-implicit MPC to its last feasible plan) and is still
/// IC_OK.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_step(controller: *mut ic_controller, t: f64, state: *const f64, u: *mut f64, solve_seconds: *mut f64) -> ic_status {
    unsafe {
        call(controller, "ic_controller_step", |s| {
            finite("t", t)?;
            read_into(state, &mut s.x, "state")?;
            if u.is_null() {
                return Err(Error::null("u"));
            }
            s.wrap.check(&s.x)?;
            let info = s.controller.control(t, &s.x, &mut s.u);
            let st = &mut s.stats;
            st.steps += 1;
            st.fallbacks += info.fallback as usize;
            st.late += info.late as usize;
            st.iterations += info.iterations;
            st.last_iterations = info.iterations;
            st.last_solve_seconds = info.solve_seconds;
            st.max_solve_seconds = st.max_solve_seconds.max(info.solve_seconds);
            write_optional(u, &s.u);
            write_optional(solve_seconds, &[info.solve_seconds]);
            Ok(())
        })
    }
}

/// The controller's period [s] (NaN for an invalid handle). It may change
/// after a step: a contact-implicit MPC that hands over to the balance MPC
/// near the upright then runs at the balance MPC's period, so a loop asks
/// again after every step.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_period(controller: *const ic_controller) -> f64 {
    unsafe { run(controller as *mut ic_controller, "ic_controller_period", |s| Ok(s.controller.period())) }.unwrap_or(f64::NAN)
}

/// The controller's statistics so far into `stats` (see
/// `ic_controller_statistics`): steps, fallbacks, the optimizer's
/// iterations and solve times, the current period.
#[no_mangle]
pub unsafe extern "C" fn ic_controller_stats(controller: *const ic_controller, stats: *mut ic_controller_statistics) -> ic_status {
    unsafe {
        call(controller as *mut ic_controller, "ic_controller_stats", |s| {
            if stats.is_null() {
                return Err(Error::null("stats"));
            }
            let mut out = s.stats;
            out.period = s.controller.period();
            // SAFETY: `stats` is non-null and, by the contract, points to one writable ic_controller_stats.
            std::ptr::write(stats, out);
            Ok(())
        })
    }
}

/// Frees an MPC (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_free(mpc: *mut ic_mpc) {
    unsafe { free(mpc, "ic_mpc_free") }
}

/// One control step: the inputs (`nu` values into `u`) for the measured
/// full state `state` (`nx` values, finite), to be held for one control
/// period (`ic_mpc_period`). The controller reads the pinned coordinates
/// only (for `cube2d`: theta, thetad, alphad; not x, y). `solve_seconds`
/// may be NULL. When the QP fails the saturated LQR of the same model gives
/// the inputs (still IC_OK; `ic_mpc_fallbacks` counts these).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_step(mpc: *mut ic_mpc, state: *const f64, u: *mut f64, solve_seconds: *mut f64) -> ic_status {
    unsafe {
        call(mpc, "ic_mpc_step", |s| {
            read_into(state, &mut s.x, "state")?;
            if u.is_null() {
                return Err(Error::null("u"));
            }
            s.wrap.check(&s.x)?;
            let info = s.mpc.control(0.0, &s.x, &mut s.u);
            write_optional(u, &s.u);
            write_optional(solve_seconds, &[info.solve_seconds]);
            Ok(())
        })
    }
}

/// The control period dt [s] (NaN for an invalid handle).
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_period(mpc: *const ic_mpc) -> f64 {
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_period", |s| Ok(s.dt)) }.unwrap_or(f64::NAN)
}

/// Steps whose QP failed and whose inputs came from the saturated LQR.
#[no_mangle]
pub unsafe extern "C" fn ic_mpc_fallbacks(mpc: *const ic_mpc) -> usize {
    unsafe { run(mpc as *mut ic_mpc, "ic_mpc_fallbacks", |s| Ok(s.mpc.fallbacks)) }.unwrap_or(0)
}

// ---------------------------------------------------------------------------
// Simulator
// ---------------------------------------------------------------------------

pub struct SimState {
    sim: Simulator,
    model: &'static ModelInfo,
    /// The step's inputs, kept so that a step allocates nothing.
    u: Vec<f64>,
}

/// The exact-contact simulator of the default model `cube2d`: see `ic_sim_new_model`.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_new(dt: f64, param_names: *const *const c_char, param_values: *const f64, n_params: usize) -> *mut ic_sim {
    unsafe { ic_sim_new_model(std::ptr::null(), dt, param_names, param_values, n_params) }
}

/// The exact-contact simulator (semi-implicit Euler, Stewart-Trinkle LCP
/// per step) of `model` (NULL: `cube2d`) at step `dt` in [1e-6, 0.1] s,
/// with `n_params` parameters by name (the defaults for the others). The
/// state starts at zero: call `ic_sim_reset`. NULL on error (see
/// `ic_last_error(NULL)`).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_new_model(
    model: *const c_char,
    dt: f64,
    param_names: *const *const c_char,
    param_values: *const f64,
    n_params: usize,
) -> *mut ic_sim {
    create::<ic_sim>("ic_sim_new", || {
        let m = unsafe { model_arg(model) }?;
        if !(dt.is_finite() && (1e-6..=0.1).contains(&dt)) {
            return Err(Error::invalid("dt", format!("{dt} is outside the allowed range [1e-6, 0.1]")));
        }
        let p = unsafe { read_params(m, param_names, param_values, n_params) }?;
        let sim = Simulator::new(m, p.as_slice(), SimSettings::default().dt(dt)).map_err(|e| Error::new(IC_INVALID_ARGUMENT, e.to_string()))?;
        Ok(SimState { sim, model: m, u: vec![0.0; m.dims.nu] })
    })
}

/// Frees a simulator (NULL: nothing).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_free(sim: *mut ic_sim) {
    unsafe { free(sim, "ic_sim_free") }
}

/// Sets the state (`nx` values, finite) and the time to zero.
#[no_mangle]
pub unsafe extern "C" fn ic_sim_reset(sim: *mut ic_sim, state: *const f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_reset", |s| {
            let x = read_vec(state, s.model.dims.nx, "state")?;
            s.sim.reset(&x).map_err(|e| Error::invalid("state", e))
        })
    }
}

/// One step of dt under the inputs `u` (`nu` values, finite). A brake
/// input (a model with brakes, e.g. `cube2d_brake`'s `u_b`) is the brake's
/// capacity, in [0, its capacity parameter]; outside it IC_INVALID_ARGUMENT.
/// Writes the new state (`nx` values) to `state` and the step's mean
/// contact forces (`n_forces` values) to `forces` (either may be NULL).
/// IC_SOLVE_FAILED when the contact LCP cannot be solved (the state is then
/// left unchanged).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_step(sim: *mut ic_sim, u: *const f64, state: *mut f64, forces: *mut f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_step", |s| {
            read_into(u, &mut s.u, "u")?;
            let info = s.sim.step(&s.u).map_err(|e| {
                let code = if matches!(e, cube::runtime::sim::SimError::BrakeCapacity { .. }) { IC_INVALID_ARGUMENT } else { IC_SOLVE_FAILED };
                Error::new(code, e.to_string())
            })?;
            write_optional(state, s.sim.state());
            write_optional(forces, info.contact_forces());
            Ok(())
        })
    }
}

/// The current state into `state` (`nx` values).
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
/// impulse `impulse` of `nq` values (finite; for `cube2d` on (x, y, theta,
/// alpha)).
#[no_mangle]
pub unsafe extern "C" fn ic_sim_push(sim: *mut ic_sim, impulse: *const f64) -> ic_status {
    unsafe {
        call(sim, "ic_sim_push", |s| {
            let j = read_vec(impulse, s.model.dims.nq, "impulse")?;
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
        assert_eq!(parse_name::<trajopt::Friction>("friction", "coulomb").ok(), Some(trajopt::Friction::Coulomb));
        let e = parse_name::<trajopt::Friction>("friction", "sticky").err().unwrap();
        assert_eq!(e.message, "invalid `friction`: \"sticky\" is not one of cone, coulomb");
    }
}
