//! Ipopt's return codes and per-iteration report, as Rust types.

use std::fmt;

use inertia_ipopt_sys::status as code;
use inertia_ipopt_sys as ffi;

/// How an Ipopt solve ended: one variant per Ipopt `ApplicationReturnStatus`.
///
/// `Display` prints Ipopt's own name (e.g. `Solve_Succeeded`), which is what
/// Ipopt's documentation and mailing lists use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ApplicationStatus {
    /// Converged to the requested tolerances.
    SolveSucceeded,
    /// Converged to the "acceptable" tolerances only.
    SolvedToAcceptableLevel,
    /// Converged to a point of local infeasibility.
    InfeasibleProblemDetected,
    /// The search direction became too small to make progress.
    SearchDirectionBecomesTooSmall,
    /// The iterates diverge; the problem may be unbounded.
    DivergingIterates,
    /// The intermediate callback (or the cancellation token) stopped the solve.
    UserRequestedStop,
    /// A feasible point was found for a square problem (no degrees of freedom).
    FeasiblePointFound,
    /// `max_iter` was reached.
    MaximumIterationsExceeded,
    /// The feasibility restoration phase failed.
    RestorationFailed,
    /// The step computation failed (e.g. regularization became too large).
    ErrorInStepComputation,
    /// `max_cpu_time` was reached.
    MaximumCpuTimeExceeded,
    /// `max_wall_time` was reached.
    MaximumWallTimeExceeded,
    /// More equality constraints than free variables.
    NotEnoughDegreesOfFreedom,
    /// Ipopt found the problem definition invalid.
    InvalidProblemDefinition,
    /// An option value was rejected when the solve started.
    InvalidOption,
    /// A NaN or infinity came out of an evaluation, or an evaluation failed
    /// where Ipopt cannot recover.
    InvalidNumberDetected,
    /// Ipopt raised an internal exception.
    UnrecoverableException,
    /// A non-Ipopt C++ exception was thrown.
    NonIpoptExceptionThrown,
    /// Ipopt ran out of memory.
    InsufficientMemory,
    /// Ipopt reported an internal error (also used for codes this layer does
    /// not know).
    InternalError,
}

impl ApplicationStatus {
    /// Every status, in the order of Ipopt's header.
    pub const ALL: [ApplicationStatus; 20] = [
        ApplicationStatus::SolveSucceeded,
        ApplicationStatus::SolvedToAcceptableLevel,
        ApplicationStatus::InfeasibleProblemDetected,
        ApplicationStatus::SearchDirectionBecomesTooSmall,
        ApplicationStatus::DivergingIterates,
        ApplicationStatus::UserRequestedStop,
        ApplicationStatus::FeasiblePointFound,
        ApplicationStatus::MaximumIterationsExceeded,
        ApplicationStatus::RestorationFailed,
        ApplicationStatus::ErrorInStepComputation,
        ApplicationStatus::MaximumCpuTimeExceeded,
        ApplicationStatus::MaximumWallTimeExceeded,
        ApplicationStatus::NotEnoughDegreesOfFreedom,
        ApplicationStatus::InvalidProblemDefinition,
        ApplicationStatus::InvalidOption,
        ApplicationStatus::InvalidNumberDetected,
        ApplicationStatus::UnrecoverableException,
        ApplicationStatus::NonIpoptExceptionThrown,
        ApplicationStatus::InsufficientMemory,
        ApplicationStatus::InternalError,
    ];

    /// The status for a raw `ApplicationReturnStatus` code; unknown codes
    /// become [`InternalError`](Self::InternalError).
    pub fn from_code(code: i32) -> Self {
        use ApplicationStatus as S;
        match code {
            code::SOLVE_SUCCEEDED => S::SolveSucceeded,
            code::SOLVED_TO_ACCEPTABLE_LEVEL => {
                S::SolvedToAcceptableLevel
            }
            code::INFEASIBLE_PROBLEM_DETECTED => {
                S::InfeasibleProblemDetected
            }
            code::SEARCH_DIRECTION_BECOMES_TOO_SMALL => {
                S::SearchDirectionBecomesTooSmall
            }
            code::DIVERGING_ITERATES => S::DivergingIterates,
            code::USER_REQUESTED_STOP => S::UserRequestedStop,
            code::FEASIBLE_POINT_FOUND => S::FeasiblePointFound,
            code::MAXIMUM_ITERATIONS_EXCEEDED => {
                S::MaximumIterationsExceeded
            }
            code::RESTORATION_FAILED => S::RestorationFailed,
            code::ERROR_IN_STEP_COMPUTATION => {
                S::ErrorInStepComputation
            }
            code::MAXIMUM_CPUTIME_EXCEEDED => {
                S::MaximumCpuTimeExceeded
            }
            code::MAXIMUM_WALLTIME_EXCEEDED => S::MaximumWallTimeExceeded,
            code::NOT_ENOUGH_DEGREES_OF_FREEDOM => {
                S::NotEnoughDegreesOfFreedom
            }
            code::INVALID_PROBLEM_DEFINITION => {
                S::InvalidProblemDefinition
            }
            code::INVALID_OPTION => S::InvalidOption,
            code::INVALID_NUMBER_DETECTED => {
                S::InvalidNumberDetected
            }
            code::UNRECOVERABLE_EXCEPTION => {
                S::UnrecoverableException
            }
            code::NONIPOPT_EXCEPTION_THROWN => {
                S::NonIpoptExceptionThrown
            }
            code::INSUFFICIENT_MEMORY => S::InsufficientMemory,
            _ => S::InternalError,
        }
    }

    /// The raw `ApplicationReturnStatus` code.
    pub fn code(self) -> i32 {
        use ApplicationStatus as S;
        match self {
            S::SolveSucceeded => code::SOLVE_SUCCEEDED,
            S::SolvedToAcceptableLevel => {
                code::SOLVED_TO_ACCEPTABLE_LEVEL
            }
            S::InfeasibleProblemDetected => {
                code::INFEASIBLE_PROBLEM_DETECTED
            }
            S::SearchDirectionBecomesTooSmall => {
                code::SEARCH_DIRECTION_BECOMES_TOO_SMALL
            }
            S::DivergingIterates => code::DIVERGING_ITERATES,
            S::UserRequestedStop => code::USER_REQUESTED_STOP,
            S::FeasiblePointFound => code::FEASIBLE_POINT_FOUND,
            S::MaximumIterationsExceeded => {
                code::MAXIMUM_ITERATIONS_EXCEEDED
            }
            S::RestorationFailed => code::RESTORATION_FAILED,
            S::ErrorInStepComputation => {
                code::ERROR_IN_STEP_COMPUTATION
            }
            S::MaximumCpuTimeExceeded => {
                code::MAXIMUM_CPUTIME_EXCEEDED
            }
            S::MaximumWallTimeExceeded => code::MAXIMUM_WALLTIME_EXCEEDED,
            S::NotEnoughDegreesOfFreedom => {
                code::NOT_ENOUGH_DEGREES_OF_FREEDOM
            }
            S::InvalidProblemDefinition => {
                code::INVALID_PROBLEM_DEFINITION
            }
            S::InvalidOption => code::INVALID_OPTION,
            S::InvalidNumberDetected => {
                code::INVALID_NUMBER_DETECTED
            }
            S::UnrecoverableException => {
                code::UNRECOVERABLE_EXCEPTION
            }
            S::NonIpoptExceptionThrown => {
                code::NONIPOPT_EXCEPTION_THROWN
            }
            S::InsufficientMemory => code::INSUFFICIENT_MEMORY,
            S::InternalError => code::INTERNAL_ERROR,
        }
    }

    /// Whether the returned point can be used as a solution:
    /// `Solve_Succeeded`, `Solved_To_Acceptable_Level` or `Feasible_Point_Found`.
    pub fn is_success(self) -> bool {
        matches!(
            self,
            ApplicationStatus::SolveSucceeded
                | ApplicationStatus::SolvedToAcceptableLevel
                | ApplicationStatus::FeasiblePointFound
        )
    }

    /// Ipopt's name of the status, e.g. `"Solve_Succeeded"`.
    pub fn name(self) -> &'static str {
        use ApplicationStatus as S;
        match self {
            S::SolveSucceeded => "Solve_Succeeded",
            S::SolvedToAcceptableLevel => "Solved_To_Acceptable_Level",
            S::InfeasibleProblemDetected => "Infeasible_Problem_Detected",
            S::SearchDirectionBecomesTooSmall => "Search_Direction_Becomes_Too_Small",
            S::DivergingIterates => "Diverging_Iterates",
            S::UserRequestedStop => "User_Requested_Stop",
            S::FeasiblePointFound => "Feasible_Point_Found",
            S::MaximumIterationsExceeded => "Maximum_Iterations_Exceeded",
            S::RestorationFailed => "Restoration_Failed",
            S::ErrorInStepComputation => "Error_In_Step_Computation",
            S::MaximumCpuTimeExceeded => "Maximum_CpuTime_Exceeded",
            S::MaximumWallTimeExceeded => "Maximum_WallTime_Exceeded",
            S::NotEnoughDegreesOfFreedom => "Not_Enough_Degrees_Of_Freedom",
            S::InvalidProblemDefinition => "Invalid_Problem_Definition",
            S::InvalidOption => "Invalid_Option",
            S::InvalidNumberDetected => "Invalid_Number_Detected",
            S::UnrecoverableException => "Unrecoverable_Exception",
            S::NonIpoptExceptionThrown => "NonIpopt_Exception_Thrown",
            S::InsufficientMemory => "Insufficient_Memory",
            S::InternalError => "Internal_Error",
        }
    }
}

impl fmt::Display for ApplicationStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Which phase of the algorithm an iteration belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AlgorithmMode {
    /// The regular interior-point iterations.
    Regular,
    /// The feasibility restoration phase (Ipopt's log marks these with `r`).
    Restoration,
}

impl AlgorithmMode {
    pub(crate) fn from_raw(mode: ffi::ic_index) -> Self {
        if mode == ffi::RESTORATION_PHASE_MODE {
            AlgorithmMode::Restoration
        } else {
            AlgorithmMode::Regular
        }
    }
}

/// What Ipopt reports once per iteration (the columns of its log).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IterationInfo {
    /// Iteration number; 0 is the starting point.
    pub iter: usize,
    /// Regular or restoration phase.
    pub mode: AlgorithmMode,
    /// Objective at the current iterate (unscaled).
    pub objective: f64,
    /// Primal infeasibility as Ipopt's log and callback give it: the
    /// max-norm violation of its internal formulation (scaled, slacks
    /// included).
    pub inf_pr: f64,
    /// Max-norm violation of the original constraints, unscaled: what
    /// Ipopt's own `constr_viol_tol` test judges. In the restoration phase,
    /// `inf_pr`.
    pub constr_viol: f64,
    /// Dual infeasibility (max-norm, scaled).
    pub inf_du: f64,
    /// Barrier parameter.
    pub mu: f64,
    /// Max-norm of the primal step.
    pub d_norm: f64,
    /// Hessian regularization used for the step (0 when none was needed).
    pub regularization: f64,
    /// Dual step size.
    pub alpha_du: f64,
    /// Primal step size.
    pub alpha_pr: f64,
    /// Number of backtracking line-search trials.
    pub ls_trials: usize,
}
