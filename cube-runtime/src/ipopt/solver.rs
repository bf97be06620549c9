//! The solver object: validation, the locked Ipopt create/solve/free
//! sequence, and the result.

use std::cmp::Ordering;
use std::fmt;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr;
use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::sync::Arc;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use inertia_ipopt_sys as ffi;

use super::callbacks::{self, discard_payload, panic_message, Session};
use super::settings::{COption, CValue};
use super::status::{ApplicationStatus, IterationInfo};
use super::{BoundKind, IpoptError, IpoptSettings, NlpProblem};
pub use super::result::{EvalCounts, LinearSolverProfile, SolveResult, WarmStart};

/// How many threads of this process are inside Ipopt now. Solves on
/// different threads run at the same time: what Ipopt keeps process-wide
/// is made per thread or locked in the C++ layer (ipopt-sys/cpp/ic_ipopt.cpp:
/// the options registry is per thread, and the one lock is around MUMPS,
/// which the condensed multifrontal factorization calls only as a
/// fallback).
static IN_IPOPT: AtomicUsize = AtomicUsize::new(0);

/// Whether a thread of this process is inside Ipopt now. A cancellation
/// is seen at Ipopt's next iteration; a program that must stop sooner
/// (inside one long factorization, which cannot be interrupted) can poll
/// this after cancelling and give up on the solve when it stays true.
pub fn in_ipopt() -> bool {
    solves_in_ipopt() > 0
}

/// How many threads of this process are inside Ipopt now (solves run in
/// parallel: this is how a test sees them overlap).
pub fn solves_in_ipopt() -> usize {
    IN_IPOPT.load(std::sync::atomic::Ordering::SeqCst)
}

/// Forgets what the linear solver keeps about the last few KKT structures
/// this thread saw: the condensing's block classification and the multifrontal
/// factorization's ordering (per-thread caches: the stages of a
/// continuation, and an MPC's steps, share one structure). The next solve
/// of each structure then pays for its analysis again, as the first solve
/// of a process does: a benchmark that repeats a solve calls this before
/// each run so that every run costs what a user's single run costs.
pub fn forget_factorization_analyses() {
    // SAFETY: takes no arguments; the cache is guarded by its own mutex.
    unsafe { ffi::ic_ldl_forget_analyses() }
}

/// Marks the time inside Ipopt, also if it unwinds.
struct InIpopt;

impl InIpopt {
    fn enter() -> Self {
        IN_IPOPT.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        InIpopt
    }
}

impl Drop for InIpopt {
    fn drop(&mut self) {
        IN_IPOPT.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
    }
}

/// One thread for SCOTCH's orderings inside MUMPS.
///
/// MUMPS's automatic ordering picks SCOTCH for larger KKT systems (here from
/// about n = 10 000, e.g. roll with Coulomb friction at N = 100). SCOTCH 7
/// orders with several threads, and a different split of the work gave the
/// same matrix different orderings run to run, hence different round-off and,
/// on the degenerate complementarity problems, different iterates and even
/// different outcomes. (Its random generator is reset before each analysis,
/// under the lock around MUMPS, in ic_ipopt.cpp.) Set before the first
/// solve enters Ipopt, so that no thread reads the environment while it
/// changes; a value the user set is kept.
fn single_threaded_orderings() {
    static SET: OnceLock<()> = OnceLock::new();
    SET.get_or_init(|| {
        if std::env::var_os("SCOTCH_PTHREAD_NUMBER").is_none() {
            std::env::set_var("SCOTCH_PTHREAD_NUMBER", "1");
        }
    });
}

/// The per-iteration callback: return `false` to stop the solve
/// (status [`ApplicationStatus::UserRequestedStop`]).
pub type IntermediateCallback = Box<dyn FnMut(&IterationInfo) -> bool + Send>;

/// An Ipopt solver: settings, an optional per-iteration callback and a
/// cancellation token, reusable for any number of solves.
///
/// Solvers on different threads solve at the same time. Only MUMPS, which
/// is not thread-safe and which the default linear solver calls only as a
/// fallback, runs under a lock ([`SolveResult::lock_wait_seconds`] shows the
/// wait).
///
/// The cancellation token is checked at every iteration; once it is `true`
/// the running solve stops with [`ApplicationStatus::UserRequestedStop`] at
/// the next iteration boundary, and so does every later solve until someone
/// stores `false` again. A long evaluation is not interrupted.
pub struct IpoptSolver {
    settings: IpoptSettings,
    on_iteration: Option<IntermediateCallback>,
    cancel: Arc<AtomicBool>,
}

impl Default for IpoptSolver {
    fn default() -> Self {
        Self::new(IpoptSettings::default())
    }
}

impl fmt::Debug for IpoptSolver {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("IpoptSolver")
            .field("settings", &self.settings)
            .field("intermediate_callback", &self.on_iteration.is_some())
            .field("cancel", &self.cancel)
            .finish()
    }
}

impl IpoptSolver {
    /// A solver with `settings`, no intermediate callback and a fresh
    /// (unset) cancellation token.
    pub fn new(settings: IpoptSettings) -> Self {
        Self {
            settings,
            on_iteration: None,
            cancel: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The settings used by the next solve.
    pub fn settings(&self) -> &IpoptSettings {
        &self.settings
    }

    /// Change the settings for the next solve.
    pub fn settings_mut(&mut self) -> &mut IpoptSettings {
        &mut self.settings
    }

    /// Builder form of [`set_intermediate_callback`](Self::set_intermediate_callback).
    pub fn with_intermediate_callback(
        mut self,
        callback: impl FnMut(&IterationInfo) -> bool + Send + 'static,
    ) -> Self {
        self.set_intermediate_callback(callback);
        self
    }

    /// Call `callback` once per iteration; returning `false` stops the solve.
    /// A panic in it is contained and also stops the solve.
    pub fn set_intermediate_callback(
        &mut self,
        callback: impl FnMut(&IterationInfo) -> bool + Send + 'static,
    ) {
        self.on_iteration = Some(Box::new(callback));
    }

    /// Remove the intermediate callback.
    pub fn clear_intermediate_callback(&mut self) {
        self.on_iteration = None;
    }

    /// The cancellation token: store `true` (from any thread, e.g. a Ctrl-C
    /// handler) to stop the running and all later solves.
    pub fn cancel_token(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.cancel)
    }

    /// Builder form of [`set_cancel_token`](Self::set_cancel_token).
    pub fn with_cancel_token(mut self, token: Arc<AtomicBool>) -> Self {
        self.cancel = token;
        self
    }

    /// Use `token` instead of the solver's own, e.g. one token shared by
    /// several solvers.
    pub fn set_cancel_token(&mut self, token: Arc<AtomicBool>) {
        self.cancel = token;
    }

    /// Solve `problem`, starting from `warm` if given, else from
    /// [`NlpProblem::initial_point`].
    ///
    /// Returns `Err` only when the solve cannot start (see [`IpoptError`]);
    /// any outcome of Ipopt itself is an `Ok` whose `status` says how it ended.
    pub fn solve<P: NlpProblem + ?Sized>(
        &mut self,
        problem: &mut P,
        warm: Option<&WarmStart>,
    ) -> Result<SolveResult, IpoptError> {
        let setup = Setup::read(problem, warm)?;
        let options = self
            .settings
            .to_c_options(warm.is_some_and(WarmStart::has_duals))?;

        let mut session = Session {
            problem,
            n: setup.n,
            m: setup.m,
            nnz_jac: setup.nnz_jac,
            nnz_hess: setup.nnz_hess,
            x_l: setup.x_l,
            x_u: setup.x_u,
            g_l: setup.g_l,
            g_u: setup.g_u,
            x0: setup.x0,
            z_l0: setup.z_l0,
            z_u0: setup.z_u0,
            lambda0: setup.lambda0,
            jac_rows: setup.jac_rows,
            jac_cols: setup.jac_cols,
            hess_rows: setup.hess_rows,
            hess_cols: setup.hess_cols,
            on_iteration: self
                .on_iteration
                .as_deref_mut()
                .map(|f| f as callbacks::IterationFn<'_>),
            cancel: &self.cancel,
            counts: EvalCounts::default(),
            callback_time: Duration::ZERO,
            error: None,
            error_count: 0,
            poisoned: false,
            cancelled: false,
            last_iteration: None,
        };

        single_threaded_orderings();
        let solve_start = Instant::now();
        // A stop that came before the solve: Ipopt would see it only at
        // iteration 0, after its first factorization, which on a large
        // problem takes minutes.
        let raw = if self.cancel.load(std::sync::atomic::Ordering::SeqCst) {
            session.cancelled = true;
            Ok(RawOutcome {
                status: ApplicationStatus::UserRequestedStop,
                point: None,
                profile: LinearSolverProfile::default(),
            })
        } else {
            let inside = InIpopt::enter();
            let raw = run_ipopt(&mut session, &options);
            drop(inside);
            raw
        };
        let solve_time = solve_start.elapsed();
        let raw = raw?;

        let last = session.last_iteration;
        let eval_time = session.callback_time.min(solve_time);
        let point_reported = raw.point.is_some();
        let values_reported = point_reported && reports_values(raw.status);
        let (x, mult_x_l, mult_x_u, mult_g, g, objective) = match raw.point {
            Some(p) if values_reported => (p.x, p.mult_x_l, p.mult_x_u, p.mult_g, p.g, p.objective),
            point => (
                point.map_or(session.x0, |p| p.x),
                session.z_l0,
                session.z_u0,
                session.lambda0,
                vec![f64::NAN; session.m],
                f64::NAN,
            ),
        };
        let x_unprojected = x;
        let x = x_unprojected
            .iter()
            .zip(session.x_l.iter().zip(&session.x_u))
            .map(|(&v, (&lo, &hi))| v.min(hi).max(lo))
            .collect();
        Ok(SolveResult {
            status: raw.status,
            iterations: last.map_or(0, |i| i.iter),
            objective,
            x,
            x_unprojected,
            g,
            mult_g,
            mult_x_l,
            mult_x_u,
            inf_pr: last.map_or(f64::NAN, |i| i.inf_pr),
            inf_du: last.map_or(f64::NAN, |i| i.inf_du),
            last_iteration: last,
            point_reported,
            values_reported,
            cancelled: session.cancelled,
            eval_error: session.error,
            eval_error_count: session.error_count,
            counts: session.counts,
            solve_seconds: solve_time.as_secs_f64(),
            eval_seconds: eval_time.as_secs_f64(),
            ipopt_seconds: (solve_time - eval_time).as_secs_f64(),
            lock_wait_seconds: raw.profile.mumps_wait_seconds,
            linear_solver: raw.profile,
        })
    }
}

/// Everything read from the problem (and warm start) before Ipopt starts.
struct Setup {
    n: usize,
    m: usize,
    nnz_jac: usize,
    nnz_hess: usize,
    x_l: Vec<f64>,
    x_u: Vec<f64>,
    g_l: Vec<f64>,
    g_u: Vec<f64>,
    x0: Vec<f64>,
    z_l0: Vec<f64>,
    z_u0: Vec<f64>,
    lambda0: Vec<f64>,
    jac_rows: Vec<i32>,
    jac_cols: Vec<i32>,
    hess_rows: Vec<i32>,
    hess_cols: Vec<i32>,
}

/// Call a problem method during setup, turning a panic into an error.
fn guarded<T>(method: &'static str, f: impl FnOnce() -> T) -> Result<T, IpoptError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        let message = panic_message(&*payload);
        discard_payload(payload);
        IpoptError::ProblemPanicked { method, message }
    })
}

/// A count Ipopt will see as a 32-bit index.
fn ipopt_size(what: &'static str, value: usize, allow_zero: bool) -> Result<usize, IpoptError> {
    if (value == 0 && !allow_zero) || i32::try_from(value).is_err() {
        Err(IpoptError::InvalidDimension { what, value })
    } else {
        Ok(value)
    }
}

fn check_len(what: &'static str, v: &[f64], expected: usize) -> Result<(), IpoptError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(IpoptError::DimensionMismatch {
            what,
            expected,
            actual: v.len(),
        })
    }
}

fn check_bounds(kind: BoundKind, lower: &[f64], upper: &[f64]) -> Result<(), IpoptError> {
    for (index, (&lo, &hi)) in lower.iter().zip(upper).enumerate() {
        // NaN compares as unordered, so it fails too.
        let ordered = matches!(lo.partial_cmp(&hi), Some(Ordering::Less | Ordering::Equal));
        if !ordered {
            return Err(IpoptError::InvalidBounds {
                kind,
                index,
                lower: lo,
                upper: hi,
            });
        }
    }
    Ok(())
}

fn check_structure(
    matrix: &'static str,
    rows: &[i32],
    cols: &[i32],
    valid: impl Fn(usize, usize) -> bool,
) -> Result<(), IpoptError> {
    for (entry, (&row, &col)) in rows.iter().zip(cols).enumerate() {
        let ok = match (usize::try_from(row), usize::try_from(col)) {
            (Ok(r), Ok(c)) => valid(r, c),
            _ => false,
        };
        if !ok {
            return Err(IpoptError::InvalidStructure {
                matrix,
                entry,
                row,
                col,
            });
        }
    }
    Ok(())
}

impl Setup {
    fn read<P: NlpProblem + ?Sized>(
        problem: &P,
        warm: Option<&WarmStart>,
    ) -> Result<Self, IpoptError> {
        let n = guarded("num_variables", || problem.num_variables())?;
        let n = ipopt_size("num_variables", n, false)?;
        let m = guarded("num_constraints", || problem.num_constraints())?;
        let m = ipopt_size("num_constraints", m, true)?;
        let nnz_jac = guarded("jacobian_nnz", || problem.jacobian_nnz())?;
        let nnz_jac = ipopt_size("jacobian_nnz", nnz_jac, true)?;
        let nnz_hess = guarded("hessian_nnz", || problem.hessian_nnz())?;
        let nnz_hess = ipopt_size("hessian_nnz", nnz_hess, true)?;

        let mut x_l = vec![f64::NAN; n];
        let mut x_u = vec![f64::NAN; n];
        let mut g_l = vec![f64::NAN; m];
        let mut g_u = vec![f64::NAN; m];
        guarded("bounds", || {
            problem.bounds(&mut x_l, &mut x_u, &mut g_l, &mut g_u)
        })?;
        check_bounds(BoundKind::Variable, &x_l, &x_u)?;
        check_bounds(BoundKind::Constraint, &g_l, &g_u)?;

        let mut jac_rows = vec![-1; nnz_jac];
        let mut jac_cols = vec![-1; nnz_jac];
        guarded("jacobian_structure", || {
            problem.jacobian_structure(&mut jac_rows, &mut jac_cols)
        })?;
        check_structure("jacobian", &jac_rows, &jac_cols, |r, c| r < m && c < n)?;

        let mut hess_rows = vec![-1; nnz_hess];
        let mut hess_cols = vec![-1; nnz_hess];
        guarded("hessian_structure", || {
            problem.hessian_structure(&mut hess_rows, &mut hess_cols)
        })?;
        check_structure("hessian", &hess_rows, &hess_cols, |r, c| r < n && c <= r)?;

        let (x0, z_l0, z_u0, lambda0) = match warm {
            Some(w) => {
                check_len("warm_start.x", &w.x, n)?;
                let take = |what, v: &Option<Vec<f64>>, len| match v {
                    Some(v) => check_len(what, v, len).map(|()| v.clone()),
                    None => Ok(vec![0.0; len]),
                };
                let lambda0 = take("warm_start.mult_g", &w.mult_g, m)?;
                let z_l0 = take("warm_start.mult_x_l", &w.mult_x_l, n)?;
                let z_u0 = take("warm_start.mult_x_u", &w.mult_x_u, n)?;
                (w.x.clone(), z_l0, z_u0, lambda0)
            }
            None => {
                let mut x0 = vec![0.0; n];
                guarded("initial_point", || problem.initial_point(&mut x0))?;
                (x0, vec![0.0; n], vec![0.0; n], vec![0.0; m])
            }
        };

        Ok(Self {
            n,
            m,
            nnz_jac,
            nnz_hess,
            x_l,
            x_u,
            g_l,
            g_u,
            x0,
            z_l0,
            z_u0,
            lambda0,
            jac_rows,
            jac_cols,
            hess_rows,
            hess_cols,
        })
    }
}

/// Owns an Ipopt application so that it is freed on every path, including
/// early returns for rejected options.
struct ProblemHandle(*mut ffi::ic_problem);

impl Drop for ProblemHandle {
    fn drop(&mut self) {
        // SAFETY: the pointer came from ic_problem_new and is freed exactly
        // once, here.
        unsafe { ffi::ic_problem_free(self.0) };
    }
}

/// What came back from Ipopt.
struct RawOutcome {
    status: ApplicationStatus,
    /// `None` when Ipopt never called finalize_solution.
    point: Option<RawPoint>,
    profile: LinearSolverProfile,
}

struct RawPoint {
    objective: f64,
    x: Vec<f64>,
    g: Vec<f64>,
    mult_g: Vec<f64>,
    mult_x_l: Vec<f64>,
    mult_x_u: Vec<f64>,
}

/// Whether Ipopt's finalize_solution passes real objective, constraint and
/// multiplier values with this status, rather than zeros next to the current
/// `x` (IpoptApplication::call_optimize).
fn reports_values(status: ApplicationStatus) -> bool {
    use ApplicationStatus as S;
    matches!(
        status,
        S::SolveSucceeded
            | S::MaximumIterationsExceeded
            | S::SearchDirectionBecomesTooSmall
            | S::SolvedToAcceptableLevel
            | S::InfeasibleProblemDetected
            | S::UserRequestedStop
            | S::FeasiblePointFound
            | S::DivergingIterates
            | S::RestorationFailed
            | S::ErrorInStepComputation
    )
}

fn set_option(problem: *mut ffi::ic_problem, option: &COption) -> Result<(), IpoptError> {
    // SAFETY: `problem` is live; the strings are NUL-terminated CStrings that
    // outlive the call (Ipopt copies them).
    let accepted = unsafe {
        match &option.value {
            CValue::Str(value) => {
                ffi::ic_add_str_option(problem, option.c_name.as_ptr(), value.as_ptr()) != 0
            }
            // An integer is also a valid value of a real option
            // (`bound_relax_factor=0`): Ipopt's int setter refuses it there.
            CValue::Int(value) => {
                ffi::ic_add_int_option(problem, option.c_name.as_ptr(), *value) != 0
                    || ffi::ic_add_num_option(problem, option.c_name.as_ptr(), f64::from(*value)) != 0
            }
            CValue::Num(value) => {
                ffi::ic_add_num_option(problem, option.c_name.as_ptr(), *value) != 0
            }
        }
    };
    if accepted {
        Ok(())
    } else {
        Err(IpoptError::InvalidOption {
            name: option.name.clone(),
            value: option.shown.clone(),
            reason: "rejected by Ipopt (unknown option, wrong value type, or value out of range)",
        })
    }
}

/// Create, configure, run and free one Ipopt application.
fn run_ipopt<P: NlpProblem + ?Sized>(
    session: &mut Session<'_, P>,
    options: &[COption],
) -> Result<RawOutcome, IpoptError> {
    let (n, m) = (session.n, session.m);

    // SAFETY: no arguments; NULL only when out of memory.
    let raw = unsafe { ffi::ic_problem_new() };
    if raw.is_null() {
        return Err(IpoptError::CreateFailed("Ipopt could not create its application (out of memory?)".into()));
    }
    let handle = ProblemHandle(raw);
    for option in options {
        set_option(handle.0, option)?;
    }

    // The callbacks are monomorphized for `P`, matching the session passed
    // as user data below. The intermediate one is always installed: it also
    // carries cancellation and the final inf_pr/inf_du.
    let callbacks = ffi::ic_callbacks {
        sizes: Some(callbacks::sizes::<P>),
        init: Some(callbacks::init::<P>),
        bounds: Some(callbacks::bounds::<P>),
        eval_f: Some(callbacks::eval_f::<P>),
        eval_grad_f: Some(callbacks::eval_grad_f::<P>),
        eval_g: Some(callbacks::eval_g::<P>),
        eval_jac_g: Some(callbacks::eval_jac_g::<P>),
        eval_h: Some(callbacks::eval_h::<P>),
        intermediate: Some(callbacks::intermediate::<P>),
    };
    let mut x = vec![0.0; n];
    let mut mult_x_l = vec![0.0; n];
    let mut mult_x_u = vec![0.0; n];
    let mut g = vec![0.0; m];
    let mut mult_g = vec![0.0; m];
    let mut solution = ffi::ic_solution {
        x: x.as_mut_ptr(),
        z_l: mult_x_l.as_mut_ptr(),
        z_u: mult_x_u.as_mut_ptr(),
        g: g.as_mut_ptr(),
        lambda: mult_g.as_mut_ptr(),
        objective: f64::NAN,
        finalized: 0,
    };
    let mut profile = ffi::ic_profile::default();
    let user_data = ptr::from_mut(session).cast::<std::ffi::c_void>();
    // SAFETY: `handle.0` is live; the solution buffers hold n and m values
    // as Ipopt's sizes (checked by the sizes callback) say; `user_data` is
    // the live session the callbacks expect, not touched from here until
    // ic_solve returns.
    let code = unsafe { ffi::ic_solve(handle.0, &callbacks, user_data, &mut solution, &mut profile) };
    drop(handle);

    let point = (solution.finalized != 0).then(|| RawPoint {
        objective: solution.objective,
        x,
        g,
        mult_g,
        mult_x_l,
        mult_x_u,
    });
    Ok(RawOutcome { status: ApplicationStatus::from_code(code), point, profile: LinearSolverProfile::from_raw(&profile) })
}
