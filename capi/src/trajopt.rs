//! Trajectory optimization: `ic_trajopt` handles, their settings and the solve.

use std::collections::BTreeMap;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use cube::runtime::trajectory::Trajectory;
use cube::runtime::ModelInfo;
use cube::trajopt::{self, RawConfig, TrajoptConfig};

use crate::args::{parse_name, read_vec, str_arg, OutArray};
use crate::handle::{call, create, free, run, table, Handle, Opaque, MAGIC_TRAJOPT};
use crate::model::{dims_of, ic_dims, model_arg};
use crate::status::{c_string, panic_message, set_thread_error, Error};
use crate::ic_status::{self, *};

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

/// A trajectory-optimization problem and its solver (opaque).
pub struct ic_trajopt {
    _private: [u8; 0],
}

// SAFETY: MAGIC_TRAJOPT is used by this kind only (checked distinct in
// handle.rs).
unsafe impl Opaque for ic_trajopt {
    type Inner = TrajoptState;
    const MAGIC: u64 = MAGIC_TRAJOPT;
    const NAME: &'static str = "ic_trajopt";
}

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
        // SAFETY: a live slot of kind ic_trajopt holds a Handle<TrajoptState>
        // (`Opaque`'s contract), which `create` has just made and whose value
        // has not reached the caller yet, so no other thread can be using it;
        // the reference ends with the clone.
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
        // Ipopt judges its own settings (this builds an Ipopt application,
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

/// Apply the settings `change` makes (run inside the handle's call).
///
/// # Safety
///
/// As [`call`]: no other thread uses the handle `problem` names during the
/// call.
unsafe fn trajopt_set(problem: *mut ic_trajopt, func: &str, change: impl FnOnce() -> Result<RawConfig, Error>) -> ic_status {
    // SAFETY: this function's contract is `call`'s.
    unsafe { call(problem, func, |s| s.update(change()?)) }
}

/// A problem of the default model, `cube2d`, with the defaults of the CLI
/// (`cube trajopt PROBLEM`): `problem` is "swing-up" or "roll"; strict
/// preset, N = 100, cone friction. NULL on error (see `ic_last_error(NULL)`).
///
/// # Safety
///
/// `problem` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_new(problem: *const c_char) -> *mut ic_trajopt {
    // SAFETY: the same argument, and NULL for the model.
    unsafe { ic_trajopt_new_model(std::ptr::null(), problem) }
}

/// A problem of `model` (NULL: `cube2d`; `cube model list` names them) by
/// name (`cube --model MODEL model info` lists a model's problems). NULL on
/// error (see `ic_last_error(NULL)`).
///
/// # Safety
///
/// `model` and `problem` are NULL or NUL-terminated strings.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_new_model(model: *const c_char, problem: *const c_char) -> *mut ic_trajopt {
    registered(create::<ic_trajopt>("ic_trajopt_new", || {
        // SAFETY: `model` is NULL or NUL-terminated (this function's contract).
        let m = unsafe { model_arg(model) }?;
        // SAFETY: `problem` is NULL (refused) or NUL-terminated (this
        // function's contract); copied below.
        let name = unsafe { str_arg(problem, "problem") }?;
        TrajoptState::new(RawConfig { model: Some(m.name.to_string()), problem: Some(name.to_string()), ..RawConfig::default() })
    }))
}

/// The sizes of the problem's model into `dims`.
///
/// # Safety
///
/// No other thread uses `problem` during the call; `dims` is NULL or points
/// to a writable `ic_dims`.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_dims(problem: *const ic_trajopt, dims: *mut ic_dims) -> ic_status {
    // SAFETY: `call` only looks `problem` up in the handle table (a NULL, freed
    // or foreign value is refused unread); no other thread uses the handle
    // during the call (this function's contract).
    unsafe {
        call(problem as *mut ic_trajopt, "ic_trajopt_dims", |s| {
            if dims.is_null() {
                return Err(Error::null("dims"));
            }
            // SAFETY: non-null (checked above) and writable by this function's
            // contract; an unaligned write needs no alignment.
            dims.write_unaligned(dims_of(s.model));
            Ok(())
        })
    }
}

/// A problem from the text of a TOML problem file (the fields of
/// `cube trajopt --config`, `problem` among them; unknown fields are
/// rejected). NULL on error (see `ic_last_error(NULL)`).
///
/// # Safety
///
/// `toml` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_from_toml(toml: *const c_char) -> *mut ic_trajopt {
    registered(create::<ic_trajopt>("ic_trajopt_from_toml", || {
        // SAFETY: `toml` is NULL (refused) or NUL-terminated (this function's
        // contract); parsed before the call returns.
        let text = unsafe { str_arg(toml, "toml") }?;
        TrajoptState::new(RawConfig::from_toml(text)?)
    }))
}

/// Frees a problem (NULL: nothing).
///
/// # Safety
///
/// No other thread uses `problem` during the call (`ic_trajopt_cancel`
/// excepted, which does not touch the handle).
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_free(problem: *mut ic_trajopt) {
    let _ = catch_unwind(|| cancel_tokens().remove(&(problem as usize)));
    // SAFETY: `free` only looks `problem` up in the handle table; no other
    // thread uses the handle during the call (this function's contract).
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
///
/// # Safety
///
/// None beyond the C ABI: `problem` may be any value, and any thread may
/// call this at any time (it is compared with the live handles' values,
/// never read).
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
///
/// # Safety
///
/// No other thread uses `problem` during the call; `toml` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_merge_toml(problem: *mut ic_trajopt, toml: *const c_char) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `toml` is
    // NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe { trajopt_set(problem, "ic_trajopt_merge_toml", || RawConfig::from_toml(str_arg(toml, "toml")?).map_err(Error::from)) }
}

/// One of the model's problems by name ("swing-up" or "roll" for `cube2d`).
///
/// # Safety
///
/// No other thread uses `problem` during the call; `kind` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_problem(problem: *mut ic_trajopt, kind: *const c_char) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `kind` is
    // NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_problem", || {
            let v = str_arg(kind, "kind")?;
            Ok(RawConfig { problem: Some(v.to_string()), ..RawConfig::default() })
        })
    }
}

/// "strict" (exact contact) or "paper" (the paper's slack).
///
/// # Safety
///
/// No other thread uses `problem` during the call; `preset` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_preset(problem: *mut ic_trajopt, preset: *const c_char) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `preset` is
    // NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_preset", || {
            let v = parse_name("preset", str_arg(preset, "preset")?)?;
            Ok(RawConfig { preset: Some(v), ..RawConfig::default() })
        })
    }
}

/// N, the number of intervals, in [1, 100000].
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_knots(problem: *mut ic_trajopt, knots: usize) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe { trajopt_set(problem, "ic_trajopt_set_knots", || Ok(RawConfig { knots: Some(knots), ..RawConfig::default() })) }
}

/// "cone" or "coulomb" (maximal dissipation).
///
/// # Safety
///
/// No other thread uses `problem` during the call; `friction` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_friction(problem: *mut ic_trajopt, friction: *const c_char) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `friction`
    // is NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_friction", || {
            let v = parse_name("friction", str_arg(friction, "friction")?)?;
            Ok(RawConfig { friction: Some(v), ..RawConfig::default() })
        })
    }
}

/// "none", "effort", "time" or "speed" (where the problem defines it: the cube's roll).
///
/// # Safety
///
/// No other thread uses `problem` during the call; `objective` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_objective(problem: *mut ic_trajopt, objective: *const c_char) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `objective`
    // is NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_objective", || {
            let v = parse_name("objective", str_arg(objective, "objective")?)?;
            Ok(RawConfig { objective: Some(v), ..RawConfig::default() })
        })
    }
}

/// The input limit |u| <= u_max, in (0, inf).
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_u_max(problem: *mut ic_trajopt, u_max: f64) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe { trajopt_set(problem, "ic_trajopt_set_u_max", || Ok(RawConfig { u_max: Some(u_max), ..RawConfig::default() })) }
}

/// Bounds on the duration N h [s]: 0 < t_min <= t_max (set together, so no
/// order of two calls is needed).
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_time_bounds(problem: *mut ic_trajopt, t_min: f64, t_max: f64) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_time_bounds", || {
            Ok(RawConfig { t_min: Some(t_min), t_max: Some(t_max), ..RawConfig::default() })
        })
    }
}

/// A model parameter by name (for `cube2d`: `m_c, m_w, I_c, I_w, b_c, b_w,
/// g, L, mu`), range-checked.
///
/// # Safety
///
/// No other thread uses `problem` during the call; `name` is NULL or a
/// NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_param(problem: *mut ic_trajopt, name: *const c_char, value: f64) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); by this function's
    // contract no other thread uses the handle during the call, and `name` is
    // NULL (refused) or a NUL-terminated string, copied before the call
    // returns.
    unsafe {
        trajopt_set(problem, "ic_trajopt_set_param", || {
            let name = str_arg(name, "name")?;
            Ok(RawConfig { params: BTreeMap::from([(name.to_string(), value)]), ..RawConfig::default() })
        })
    }
}

/// Ipopt's iteration limit per stage of the continuation, in [1, 2147483647] (default 3000).
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_max_iter(problem: *mut ic_trajopt, max_iter: usize) -> ic_status {
    // SAFETY: `trajopt_set` only looks `problem` up in the handle table (a
    // NULL, freed or foreign value is refused unread); no other thread uses the
    // handle during the call (this function's contract).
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
///
/// # Safety
///
/// No other thread uses `problem` during the call; unless `knots` is 0,
/// `states`, `inputs` and `forces` are NULL or hold `(knots + 1) * nx`,
/// `knots * nu` and `knots * n_forces` doubles.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_set_guess(
    problem: *mut ic_trajopt,
    knots: usize,
    h: f64,
    states: *const f64,
    inputs: *const f64,
    forces: *const f64,
) -> ic_status {
    // SAFETY: `call` only looks `problem` up in the handle table (a NULL, freed
    // or foreign value is refused unread); no other thread uses the handle
    // during the call (this function's contract).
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
            // SAFETY: for the reads below, the three arrays are non-null
            // (checked above) and hold (knots + 1) * nx, knots * nu and knots *
            // n_forces doubles (this function's contract), so each row's offset
            // stays inside its array; knots <= MAX_KNOTS (checked above), so
            // the offsets do not overflow.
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
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_knots(problem: *const ic_trajopt) -> usize {
    // SAFETY: `run` only looks `problem` up in the handle table (a NULL, freed
    // or foreign value is refused unread); no other thread uses the handle
    // during the call (this function's contract).
    unsafe { run(problem as *mut ic_trajopt, "ic_trajopt_knots", |s| Ok(s.config.knots)) }.unwrap_or(0)
}

/// The fully resolved settings as a TOML problem file (what `cube trajopt`
/// writes as problem.toml); NULL on error. Valid until the next call of this
/// function on the handle or until it is freed.
///
/// # Safety
///
/// No other thread uses `problem` during the call.
#[no_mangle]
pub unsafe extern "C" fn ic_trajopt_to_toml(problem: *mut ic_trajopt) -> *const c_char {
    // SAFETY: `run` only looks `problem` up in the handle table (a NULL, freed
    // or foreign value is refused unread); no other thread uses the handle
    // during the call (this function's contract); the pointer returned is into
    // `s.toml`, which the handle keeps.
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
///
/// # Safety
///
/// No other thread uses `problem` during the call; each array is NULL or
/// has room for its length's doubles; `summary` is NULL or points to a
/// writable `ic_trajopt_summary`.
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
    // SAFETY: `call` only looks `problem` up in the handle table (a NULL, freed
    // or foreign value is refused unread); no other thread uses the handle
    // during the call (this function's contract).
    unsafe {
        call(problem, "ic_trajopt_solve", |s| {
            let n = s.config.knots;
            let d = s.model.dims;
            // SAFETY: each of the four arrays is NULL or writable for the
            // length passed with it until this call returns (this function's
            // contract); `OutArray` writes at most that many.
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
                // SAFETY: non-null (checked above) and writable by this
                // function's contract; an unaligned write needs no alignment.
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
