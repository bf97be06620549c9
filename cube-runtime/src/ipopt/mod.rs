//! A thin safe layer over Ipopt 3.14 with MUMPS, through the small C
//! interface of `inertia-ipopt-sys`.
//!
//! The pieces follow the usual solver-crate shape:
//!
//! * [`NlpProblem`]: the problem, as callbacks that fill caller-owned buffers;
//! * [`IpoptSettings`]: options, with `Default` and builder methods;
//! * [`IpoptSolver`]: settings plus an optional per-iteration callback and a
//!   cancellation token; [`IpoptSolver::solve`] runs one solve;
//! * [`SolveResult`]: status, last iterate, multipliers, timing and counts.
//!
//! Nothing here knows about any particular model.
//!
//! # Failure model
//!
//! Problems we can see before Ipopt starts (dimensions that do not fit Ipopt's
//! 32-bit indices, crossed bounds, out-of-range sparsity entries, rejected
//! options, a panicking setup method) are returned as [`IpoptError`]. Once
//! Ipopt runs, whatever it reports — including failures — is an
//! `Ok(`[`SolveResult`]`)` carrying the [`ApplicationStatus`].
//!
//! An evaluation that returns `Err` is reported to Ipopt as "cannot evaluate
//! here", which Ipopt may recover from (it shortens the step). A callback that
//! panics is caught before it reaches the C++ frames; the problem is then
//! treated as poisoned: every later callback fails without calling it again
//! and the next iteration callback stops the solve. The first message is kept
//! in [`SolveResult::eval_error`].
//!
//! # Concurrency
//!
//! Solves on different threads run in parallel. Ipopt 3.14 keeps no
//! process-wide state of its own; its option registry, which this crate
//! builds once to save each solve the cost, is built once per thread (its
//! reference counts are not atomic). MUMPS is not thread-safe and runs
//! under one lock (with the reset of SCOTCH's random generator that keeps
//! its orderings reproducible); the default linear solver, the condensed
//! multifrontal LDL^T, calls it only as a fallback. A solve is a function
//! of its inputs: on one thread or several, the results are the same to
//! the bit.
//!
//! # Example
//!
//! ```
//! use cube_runtime::ipopt::{EvalError, IpoptSettings, IpoptSolver, NlpProblem};
//!
//! /// min (x - 2)^2 subject to x <= 1.
//! struct Shifted;
//!
//! impl NlpProblem for Shifted {
//!     fn num_variables(&self) -> usize { 1 }
//!     fn num_constraints(&self) -> usize { 0 }
//!     fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], _: &mut [f64], _: &mut [f64]) {
//!         x_l[0] = f64::NEG_INFINITY;
//!         x_u[0] = 1.0;
//!     }
//!     fn initial_point(&self, x: &mut [f64]) { x[0] = 0.0; }
//!     fn jacobian_nnz(&self) -> usize { 0 }
//!     fn jacobian_structure(&self, _: &mut [i32], _: &mut [i32]) {}
//!     fn hessian_nnz(&self) -> usize { 1 }
//!     fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
//!         rows[0] = 0;
//!         cols[0] = 0;
//!     }
//!     fn objective(&mut self, x: &[f64], _: bool) -> Result<f64, EvalError> {
//!         Ok((x[0] - 2.0).powi(2))
//!     }
//!     fn gradient(&mut self, x: &[f64], _: bool, grad: &mut [f64]) -> Result<(), EvalError> {
//!         grad[0] = 2.0 * (x[0] - 2.0);
//!         Ok(())
//!     }
//!     fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Result<(), EvalError> {
//!         Ok(())
//!     }
//!     fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Result<(), EvalError> {
//!         Ok(())
//!     }
//!     fn hessian_values(
//!         &mut self, _: &[f64], _: bool, obj_factor: f64, _: &[f64], _: bool, values: &mut [f64],
//!     ) -> Result<(), EvalError> {
//!         values[0] = 2.0 * obj_factor;
//!         Ok(())
//!     }
//! }
//!
//! let mut solver = IpoptSolver::new(IpoptSettings::default().tol(1e-10));
//! let result = solver.solve(&mut Shifted, None).expect("valid problem");
//! assert!(result.status.is_success());
//! assert!((result.x[0] - 1.0).abs() < 1e-6);
//! ```

mod callbacks;
pub mod config;
mod result;
mod settings;
mod solver;
mod status;

use std::fmt;

pub use config::{ConfigValue, IpoptConfig, IpoptConfigError, StageKind};
pub use settings::{IpoptSettings, MuStrategy, OptionValue};
pub use solver::{forget_factorization_analyses, in_ipopt, solves_in_ipopt, EvalCounts, IntermediateCallback, IpoptSolver, LinearSolverProfile, SolveResult, WarmStart};
pub use status::{AlgorithmMode, ApplicationStatus, IterationInfo};

/// Why a problem callback could not produce a value at the requested point.
///
/// Returning it tells Ipopt the point cannot be evaluated; Ipopt may recover
/// by shortening the step, so this is the right answer for domain errors
/// (e.g. a square root of a negative number in a trial point).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EvalError {
    message: String,
}

impl EvalError {
    /// An error carrying `message`, which ends up in [`SolveResult::eval_error`].
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            message: message.into(),
        }
    }

    /// The message given at construction.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for EvalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for EvalError {}

impl From<String> for EvalError {
    fn from(message: String) -> Self {
        Self { message }
    }
}

impl From<&str> for EvalError {
    fn from(message: &str) -> Self {
        Self::new(message)
    }
}

/// The problem Ipopt solves: min f(x) s.t. g_l <= g(x) <= g_u, x_l <= x <= x_u.
///
/// Dimensions, bounds, the starting point and both sparsity structures are read
/// once per solve, before Ipopt starts; the evaluation methods are then called
/// by Ipopt with buffers of exactly the reported sizes.
///
/// Bounds at or beyond ±1e19 (including `f64::INFINITY`) mean "unbounded", as in
/// Ipopt. An equality constraint has `g_l[i] == g_u[i]`.
///
/// Every evaluation gets `new_x`: `false` promises that `x` is the same point
/// as in the previous call of any evaluation method, so cached intermediate
/// results may be reused.
pub trait NlpProblem {
    /// Number of variables `n` (at least 1).
    fn num_variables(&self) -> usize;

    /// Number of constraints `m` (may be 0).
    fn num_constraints(&self) -> usize;

    /// Fill variable bounds (`x_l`, `x_u`, length `n`) and constraint bounds
    /// (`g_l`, `g_u`, length `m`). The buffers start as NaN so that an entry
    /// left unset is reported as invalid rather than silently meaning 0.
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], g_l: &mut [f64], g_u: &mut [f64]);

    /// Fill the starting point (length `n`). Not called when a
    /// [`WarmStart`] is given.
    fn initial_point(&self, x: &mut [f64]);

    /// Number of entries of the constraint Jacobian triplets.
    fn jacobian_nnz(&self) -> usize;

    /// Fill the 0-based (row, column) triplets of the constraint Jacobian
    /// (length [`jacobian_nnz`](Self::jacobian_nnz)). Duplicates are allowed:
    /// Ipopt sums their values.
    fn jacobian_structure(&self, rows: &mut [i32], cols: &mut [i32]);

    /// Number of entries of the Lagrangian Hessian triplets.
    fn hessian_nnz(&self) -> usize;

    /// Fill the 0-based triplets of the lower triangle (`row >= col`) of the
    /// Lagrangian Hessian (length [`hessian_nnz`](Self::hessian_nnz)).
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]);

    /// The objective f(x).
    fn objective(&mut self, x: &[f64], new_x: bool) -> Result<f64, EvalError>;

    /// The objective gradient ∇f(x) (length `n`).
    fn gradient(&mut self, x: &[f64], new_x: bool, grad: &mut [f64]) -> Result<(), EvalError>;

    /// The constraint values g(x) (length `m`).
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Result<(), EvalError>;

    /// The Jacobian values, in the order of
    /// [`jacobian_structure`](Self::jacobian_structure).
    fn jacobian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        values: &mut [f64],
    ) -> Result<(), EvalError>;

    /// The values of `obj_factor * ∇²f(x) + Σ lambda[i] ∇²g_i(x)`, in the order
    /// of [`hessian_structure`](Self::hessian_structure). `new_lambda` is
    /// `false` when `lambda` is the same as in the previous call.
    fn hessian_values(
        &mut self,
        x: &[f64],
        new_x: bool,
        obj_factor: f64,
        lambda: &[f64],
        new_lambda: bool,
        values: &mut [f64],
    ) -> Result<(), EvalError>;
}

/// Which kind of bound an [`IpoptError::InvalidBounds`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BoundKind {
    /// A variable bound `x_l[i] <= x_u[i]`.
    Variable,
    /// A constraint bound `g_l[i] <= g_u[i]`.
    Constraint,
}

impl fmt::Display for BoundKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            BoundKind::Variable => "variable",
            BoundKind::Constraint => "constraint",
        })
    }
}

/// Why a solve could not be started.
///
/// Failures of the optimization itself are not errors: they are reported
/// through [`SolveResult::status`].
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum IpoptError {
    /// A size is unusable: zero variables, or a count that does not fit
    /// Ipopt's 32-bit indices.
    InvalidDimension {
        /// Which size, e.g. `"num_variables"`.
        what: &'static str,
        /// The reported value.
        value: usize,
    },
    /// A vector has the wrong length (e.g. a warm-start vector).
    DimensionMismatch {
        /// Which vector, e.g. `"warm_start.mult_g"`.
        what: &'static str,
        /// The length the problem dimensions require.
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// `lower > upper`, or a bound is NaN (e.g. left unset).
    InvalidBounds {
        /// Variable or constraint bound.
        kind: BoundKind,
        /// Index of the offending entry.
        index: usize,
        /// The lower bound given.
        lower: f64,
        /// The upper bound given.
        upper: f64,
    },
    /// A sparsity triplet is out of range (or above the diagonal, for the Hessian).
    InvalidStructure {
        /// `"jacobian"` or `"hessian"`.
        matrix: &'static str,
        /// Index of the offending triplet.
        entry: usize,
        /// Its row.
        row: i32,
        /// Its column.
        col: i32,
    },
    /// A problem method called while setting the solve up panicked.
    ProblemPanicked {
        /// The [`NlpProblem`] method, e.g. `"bounds"`.
        method: &'static str,
        /// The panic message.
        message: String,
    },
    /// Ipopt rejected an option (unknown name, wrong type, value out of
    /// range), or it cannot be passed to C.
    ///
    /// Ipopt also prints its own explanation of the rejection to stdout:
    /// options are set before the print level takes effect.
    InvalidOption {
        /// The option name.
        name: String,
        /// The value, as text.
        value: String,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// Ipopt could not create or initialize the problem.
    CreateFailed(String),
}

impl fmt::Display for IpoptError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IpoptError::InvalidDimension { what, value } => {
                write!(f, "invalid problem dimension: {what} = {value}")
            }
            IpoptError::DimensionMismatch {
                what,
                expected,
                actual,
            } => write!(f, "{what} has length {actual}, expected {expected}"),
            IpoptError::InvalidBounds {
                kind,
                index,
                lower,
                upper,
            } => write!(
                f,
                "invalid {kind} bounds at index {index}: lower {lower} > upper {upper} (or NaN)"
            ),
            IpoptError::InvalidStructure {
                matrix,
                entry,
                row,
                col,
            } => write!(
                f,
                "invalid {matrix} structure entry {entry}: (row {row}, col {col})"
            ),
            IpoptError::ProblemPanicked { method, message } => {
                write!(f, "problem method `{method}` panicked: {message}")
            }
            IpoptError::InvalidOption {
                name,
                value,
                reason,
            } => write!(f, "Ipopt option `{name}` = `{value}`: {reason}"),
            IpoptError::CreateFailed(message) => {
                write!(f, "could not create the Ipopt problem: {message}")
            }
        }
    }
}

impl std::error::Error for IpoptError {}
