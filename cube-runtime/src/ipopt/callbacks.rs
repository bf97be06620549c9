//! The `extern "C"` side: the per-solve state Ipopt hands back to every
//! callback, and the callbacks themselves.
//!
//! Rules every callback follows:
//! * its body runs inside `catch_unwind`, because unwinding into Ipopt's C++
//!   frames is undefined behaviour;
//! * any failure returns 0, which Ipopt understands as "could not evaluate";
//! * sizes Ipopt passes are checked against the problem's before a slice is
//!   built from a raw pointer;
//! * nothing is allocated on the success path (only a failure formats its
//!   message), so evaluation cost is the problem's own.

use std::any::Any;
use std::fmt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::slice;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use inertia_ipopt_sys::{ic_bool as CBool, ic_index as CIndex, ic_number as CNumber, ic_user_data as CUserData};

use super::solver::EvalCounts;
use super::status::{AlgorithmMode, IterationInfo};
use super::{EvalError, NlpProblem};

const TRUE: CBool = 1;
const FALSE: CBool = 0;

/// The user closure called once per iteration.
pub(crate) type IterationFn<'a> = &'a mut (dyn FnMut(&IterationInfo) -> bool + Send);

/// Everything the callbacks of one solve need, prepared before Ipopt starts
/// so that callbacks only copy and evaluate.
pub(crate) struct Session<'a, P: ?Sized> {
    pub(crate) problem: &'a mut P,
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) nnz_jac: usize,
    pub(crate) nnz_hess: usize,
    pub(crate) x_l: Vec<f64>,
    pub(crate) x_u: Vec<f64>,
    pub(crate) g_l: Vec<f64>,
    pub(crate) g_u: Vec<f64>,
    /// Starting point and multipliers (zeros unless warm-started).
    pub(crate) x0: Vec<f64>,
    pub(crate) z_l0: Vec<f64>,
    pub(crate) z_u0: Vec<f64>,
    pub(crate) lambda0: Vec<f64>,
    pub(crate) jac_rows: Vec<i32>,
    pub(crate) jac_cols: Vec<i32>,
    pub(crate) hess_rows: Vec<i32>,
    pub(crate) hess_cols: Vec<i32>,
    pub(crate) on_iteration: Option<IterationFn<'a>>,
    pub(crate) cancel: &'a AtomicBool,

    pub(crate) counts: EvalCounts,
    pub(crate) callback_time: Duration,
    /// First failure, as "<callback>: <message>".
    pub(crate) error: Option<String>,
    pub(crate) error_count: usize,
    /// Set after a panic or an inconsistency: the problem may be in a broken
    /// state, so it is not called again and the solve is stopped.
    pub(crate) poisoned: bool,
    pub(crate) cancelled: bool,
    pub(crate) last_iteration: Option<IterationInfo>,
}

impl<P: ?Sized> Session<'_, P> {
    fn record(&mut self, callback: &str, detail: fmt::Arguments<'_>) {
        self.error_count = self.error_count.saturating_add(1);
        if self.error.is_none() {
            self.error = Some(format!("{callback}: {detail}"));
        }
    }

    fn check_n(&self, n: CIndex) -> Result<(), Failure> {
        if usize::try_from(n).ok() == Some(self.n) {
            Ok(())
        } else {
            Err(Failure::Internal(
                "Ipopt passed a variable count different from the problem's",
            ))
        }
    }

    fn check_m(&self, m: CIndex) -> Result<(), Failure> {
        if usize::try_from(m).ok() == Some(self.m) {
            Ok(())
        } else {
            Err(Failure::Internal(
                "Ipopt passed a constraint count different from the problem's",
            ))
        }
    }

    fn check_nnz(&self, nele: CIndex, expected: usize) -> Result<(), Failure> {
        if usize::try_from(nele).ok() == Some(expected) {
            Ok(())
        } else {
            Err(Failure::Internal(
                "Ipopt passed a nonzero count different from the problem's",
            ))
        }
    }
}

/// Why a callback body gave up.
enum Failure {
    /// The problem could not evaluate; Ipopt may recover.
    Eval(EvalError),
    /// Ipopt and the problem disagree; nothing sensible can follow.
    Internal(&'static str),
}

impl From<EvalError> for Failure {
    fn from(e: EvalError) -> Self {
        Failure::Eval(e)
    }
}

/// The text of a panic payload (`panic!` produces `&str` or `String`).
pub(crate) fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-string panic payload".to_owned()
    }
}

/// Drop a panic payload without letting a panicking `Drop` escape.
pub(crate) fn discard_payload(payload: Box<dyn Any + Send>) {
    // A payload whose destructor panics would otherwise unwind from here.
    if let Err(inner) = catch_unwind(AssertUnwindSafe(move || drop(payload))) {
        std::mem::forget(inner);
    }
}

/// Run one callback body against the session behind `user_data`: time it,
/// contain panics, and turn the outcome into Ipopt's boolean.
fn run<P, F>(user_data: CUserData, callback: &'static str, body: F) -> CBool
where
    P: NlpProblem + ?Sized,
    F: FnOnce(&mut Session<'_, P>) -> Result<bool, Failure>,
{
    if user_data.is_null() {
        return FALSE;
    }
    // SAFETY: `user_data` is the `Session<P>` that `solve` handed to
    // cnlp_init_solution / cnlp_solve; `solve` does not touch it while those
    // run, and Ipopt calls back only on the calling thread, one at a time.
    let session = unsafe { &mut *user_data.cast::<Session<'_, P>>() };
    if session.poisoned {
        return FALSE;
    }
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| body(&mut *session)));
    session.callback_time = session.callback_time.saturating_add(start.elapsed());
    match outcome {
        Ok(Ok(keep_going)) => CBool::from(keep_going),
        Ok(Err(Failure::Eval(e))) => {
            session.record(callback, format_args!("{}", e.message()));
            FALSE
        }
        Ok(Err(Failure::Internal(what))) => {
            session.poisoned = true;
            session.record(callback, format_args!("{what}"));
            FALSE
        }
        Err(payload) => {
            session.poisoned = true;
            let message = panic_message(&*payload);
            discard_payload(payload);
            session.record(callback, format_args!("panicked: {message}"));
            FALSE
        }
    }
}

/// A read-only view of `len` values at `ptr`.
///
/// # Safety
/// When `len > 0` and `ptr` is non-null, `ptr` must point to `len` readable
/// values that outlive `'b` (Ipopt's buffers live for the whole callback).
unsafe fn input<'b, T>(ptr: *const T, len: usize) -> Result<&'b [T], Failure> {
    if len == 0 {
        Ok(&[])
    } else if ptr.is_null() {
        Err(Failure::Internal("Ipopt passed a null input pointer"))
    } else {
        // SAFETY: non-null, and the caller vouches for `len` valid values.
        Ok(unsafe { slice::from_raw_parts(ptr, len) })
    }
}

/// A writable view of `len` values at `ptr`.
///
/// # Safety
/// As [`input`], for writable memory not aliased by any other view.
unsafe fn output<'b, T>(ptr: *mut T, len: usize) -> Result<&'b mut [T], Failure> {
    if len == 0 {
        Ok(&mut [])
    } else if ptr.is_null() {
        Err(Failure::Internal("Ipopt passed a null output pointer"))
    } else {
        // SAFETY: non-null, and the caller vouches for `len` valid values.
        Ok(unsafe { slice::from_raw_parts_mut(ptr, len) })
    }
}

/// Reports the sizes fixed before the solve; cannot fail for a live session.
pub(crate) unsafe extern "C" fn sizes<P: NlpProblem + ?Sized>(
    n: *mut CIndex,
    m: *mut CIndex,
    nnz_jac_g: *mut CIndex,
    nnz_h_lag: *mut CIndex,
    user_data: CUserData,
) -> CBool {
    // Deliberately no poison check: the sizes were fixed and checked before
    // the solve, and Ipopt cannot even report a failure without them.
    let outcome = catch_unwind(|| {
        if user_data.is_null()
            || n.is_null()
            || m.is_null()
            || nnz_jac_g.is_null()
            || nnz_h_lag.is_null()
        {
            return FALSE;
        }
        // SAFETY: see `run`; only read here.
        let session = unsafe { &*user_data.cast::<Session<'_, P>>() };
        // SAFETY: Ipopt passes pointers to its own integers. The sizes were
        // checked to fit `CIndex` before the solve started.
        unsafe {
            *n = session.n as CIndex;
            *m = session.m as CIndex;
            *nnz_jac_g = session.nnz_jac as CIndex;
            *nnz_h_lag = session.nnz_hess as CIndex;
        }
        TRUE
    });
    outcome.unwrap_or_else(|payload| {
        discard_payload(payload);
        FALSE
    })
}

/// Hands Ipopt the prepared starting point and, when asked, multipliers.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe extern "C" fn init<P: NlpProblem + ?Sized>(
    n: CIndex,
    init_x: CBool,
    x: *mut CNumber,
    init_z: CBool,
    z_l: *mut CNumber,
    z_u: *mut CNumber,
    m: CIndex,
    init_lambda: CBool,
    lambda: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "initial point", |s| {
        s.check_n(n)?;
        s.check_m(m)?;
        // SAFETY (all four): Ipopt's buffers hold `n` / `m` values, checked above.
        if init_x != 0 {
            unsafe { output(x, s.n) }?.copy_from_slice(&s.x0);
        }
        if init_z != 0 {
            unsafe { output(z_l, s.n) }?.copy_from_slice(&s.z_l0);
            unsafe { output(z_u, s.n) }?.copy_from_slice(&s.z_u0);
        }
        if init_lambda != 0 {
            unsafe { output(lambda, s.m) }?.copy_from_slice(&s.lambda0);
        }
        Ok(true)
    })
}

/// Hands Ipopt the bounds read (and validated) before the solve.
pub(crate) unsafe extern "C" fn bounds<P: NlpProblem + ?Sized>(
    n: CIndex,
    x_l: *mut CNumber,
    x_u: *mut CNumber,
    m: CIndex,
    g_l: *mut CNumber,
    g_u: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "bounds", |s| {
        s.check_n(n)?;
        s.check_m(m)?;
        // SAFETY (all four): Ipopt's buffers hold `n` / `m` values, checked above.
        unsafe { output(x_l, s.n) }?.copy_from_slice(&s.x_l);
        unsafe { output(x_u, s.n) }?.copy_from_slice(&s.x_u);
        unsafe { output(g_l, s.m) }?.copy_from_slice(&s.g_l);
        unsafe { output(g_u, s.m) }?.copy_from_slice(&s.g_u);
        Ok(true)
    })
}

pub(crate) unsafe extern "C" fn eval_f<P: NlpProblem + ?Sized>(
    n: CIndex,
    x: *const CNumber,
    new_x: CBool,
    obj_value: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "objective", |s| {
        s.check_n(n)?;
        // SAFETY: `x` holds `n` values (checked); `obj_value` is one number.
        let x = unsafe { input(x, s.n) }?;
        let out = unsafe { output(obj_value, 1) }?;
        s.counts.objective += 1;
        out[0] = s.problem.objective(x, new_x != 0)?;
        Ok(true)
    })
}

pub(crate) unsafe extern "C" fn eval_grad_f<P: NlpProblem + ?Sized>(
    n: CIndex,
    x: *const CNumber,
    new_x: CBool,
    grad_f: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "gradient", |s| {
        s.check_n(n)?;
        // SAFETY: both buffers hold `n` values (checked).
        let x = unsafe { input(x, s.n) }?;
        let grad = unsafe { output(grad_f, s.n) }?;
        s.counts.gradient += 1;
        s.problem.gradient(x, new_x != 0, grad)?;
        Ok(true)
    })
}

pub(crate) unsafe extern "C" fn eval_g<P: NlpProblem + ?Sized>(
    n: CIndex,
    x: *const CNumber,
    new_x: CBool,
    m: CIndex,
    g: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "constraints", |s| {
        s.check_n(n)?;
        s.check_m(m)?;
        // SAFETY: `x` holds `n` values and `g` holds `m` (checked).
        let x = unsafe { input(x, s.n) }?;
        let g = unsafe { output(g, s.m) }?;
        s.counts.constraints += 1;
        s.problem.constraints(x, new_x != 0, g)?;
        Ok(true)
    })
}

/// Structure requests (null `values`) are answered from the validated copy;
/// value requests go to the problem.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe extern "C" fn eval_jac_g<P: NlpProblem + ?Sized>(
    n: CIndex,
    x: *const CNumber,
    new_x: CBool,
    m: CIndex,
    nele_jac: CIndex,
    i_row: *mut CIndex,
    j_col: *mut CIndex,
    values: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "jacobian_values", |s| {
        s.check_n(n)?;
        s.check_m(m)?;
        s.check_nnz(nele_jac, s.nnz_jac)?;
        if values.is_null() {
            // SAFETY: both index buffers hold `nele_jac` entries (checked).
            unsafe { output(i_row, s.nnz_jac) }?.copy_from_slice(&s.jac_rows);
            unsafe { output(j_col, s.nnz_jac) }?.copy_from_slice(&s.jac_cols);
        } else {
            // SAFETY: `x` holds `n` values, `values` holds `nele_jac` (checked).
            let x = unsafe { input(x, s.n) }?;
            let values = unsafe { output(values, s.nnz_jac) }?;
            s.counts.jacobian += 1;
            s.problem.jacobian_values(x, new_x != 0, values)?;
        }
        Ok(true)
    })
}

/// As [`eval_jac_g`], for the lower triangle of the Lagrangian Hessian.
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe extern "C" fn eval_h<P: NlpProblem + ?Sized>(
    n: CIndex,
    x: *const CNumber,
    new_x: CBool,
    obj_factor: CNumber,
    m: CIndex,
    lambda: *const CNumber,
    new_lambda: CBool,
    nele_hess: CIndex,
    i_row: *mut CIndex,
    j_col: *mut CIndex,
    values: *mut CNumber,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "hessian_values", |s| {
        s.check_n(n)?;
        s.check_m(m)?;
        s.check_nnz(nele_hess, s.nnz_hess)?;
        if values.is_null() {
            // SAFETY: both index buffers hold `nele_hess` entries (checked).
            unsafe { output(i_row, s.nnz_hess) }?.copy_from_slice(&s.hess_rows);
            unsafe { output(j_col, s.nnz_hess) }?.copy_from_slice(&s.hess_cols);
        } else {
            // SAFETY: `x` holds `n` values, `lambda` `m`, `values` `nele_hess`.
            let x = unsafe { input(x, s.n) }?;
            let lambda = unsafe { input(lambda, s.m) }?;
            let values = unsafe { output(values, s.nnz_hess) }?;
            s.counts.hessian += 1;
            s.problem
                .hessian_values(x, new_x != 0, obj_factor, lambda, new_lambda != 0, values)?;
        }
        Ok(true)
    })
}

/// Records the iteration, runs the user closure, then honours the
/// cancellation token (so the closure still sees the iteration that stops).
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe extern "C" fn intermediate<P: NlpProblem + ?Sized>(
    alg_mod: CIndex,
    iter_count: CIndex,
    obj_value: CNumber,
    inf_pr: CNumber,
    constr_viol: CNumber,
    inf_du: CNumber,
    mu: CNumber,
    d_norm: CNumber,
    regularization_size: CNumber,
    alpha_du: CNumber,
    alpha_pr: CNumber,
    ls_trials: CIndex,
    user_data: CUserData,
) -> CBool {
    run::<P, _>(user_data, "intermediate callback", |s| {
        let info = IterationInfo {
            iter: usize::try_from(iter_count).unwrap_or(0),
            mode: AlgorithmMode::from_raw(alg_mod),
            objective: obj_value,
            inf_pr,
            constr_viol,
            inf_du,
            mu,
            d_norm,
            regularization: regularization_size,
            alpha_du,
            alpha_pr,
            ls_trials: usize::try_from(ls_trials).unwrap_or(0),
        };
        s.counts.intermediate += 1;
        s.last_iteration = Some(info);
        let mut keep_going = match s.on_iteration.as_mut() {
            Some(f) => f(&info),
            None => true,
        };
        if s.cancel.load(Ordering::Relaxed) {
            s.cancelled = true;
            keep_going = false;
        }
        Ok(keep_going)
    })
}
