//! What a solve returns: the point, its multipliers, the status, the
//! evaluation counts and the linear solver's profile; and the warm start
//! made from it.

use inertia_ipopt_sys as ffi;

use super::status::{ApplicationStatus, IterationInfo};
#[allow(unused_imports)] // for the docs
use super::{IpoptSettings, IpoptSolver, NlpProblem};

/// A starting point, optionally with multipliers from an earlier solve.
///
/// With any multiplier present, the solve sets `warm_start_init_point = yes`
/// so that Ipopt uses them; missing ones are passed as zeros (bound
/// multipliers are then lifted to `warm_start_mult_bound_push`). The
/// `warm_start_*` settings control how far Ipopt moves the point inside its
/// bounds; see [`IpoptSettings::tight_warm_start`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    /// Primal starting point (length `n`).
    pub x: Vec<f64>,
    /// Constraint multipliers (length `m`), Ipopt's sign convention (as
    /// returned in [`SolveResult::mult_g`]).
    pub mult_g: Option<Vec<f64>>,
    /// Lower-bound multipliers (length `n`, non-negative).
    pub mult_x_l: Option<Vec<f64>>,
    /// Upper-bound multipliers (length `n`, non-negative).
    pub mult_x_u: Option<Vec<f64>>,
}

impl WarmStart {
    /// A primal-only start: replaces [`NlpProblem::initial_point`], and Ipopt
    /// initializes the multipliers itself.
    pub fn primal(x: Vec<f64>) -> Self {
        Self {
            x,
            ..Self::default()
        }
    }

    /// Whether any multipliers are given (and so `warm_start_init_point` is set).
    pub fn has_duals(&self) -> bool {
        self.mult_g.is_some() || self.mult_x_l.is_some() || self.mult_x_u.is_some()
    }
}

/// How often each callback ran during a solve (value evaluations only, not
/// sparsity-structure queries).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EvalCounts {
    /// [`NlpProblem::objective`] calls.
    pub objective: usize,
    /// [`NlpProblem::gradient`] calls.
    pub gradient: usize,
    /// [`NlpProblem::constraints`] calls.
    pub constraints: usize,
    /// [`NlpProblem::jacobian_values`] calls.
    pub jacobian: usize,
    /// [`NlpProblem::hessian_values`] calls.
    pub hessian: usize,
    /// Intermediate (per-iteration) callbacks.
    pub intermediate: usize,
}

/// What a solve that Ipopt ran to the end — successfully or not — produced.
#[derive(Clone, Debug, PartialEq)]
pub struct SolveResult {
    /// How the solve ended.
    pub status: ApplicationStatus,
    /// Number of the last iteration Ipopt reported (0 if none).
    pub iterations: usize,
    /// Objective at `x` (NaN unless `values_reported`).
    pub objective: f64,
    /// The last iterate, also when the solve failed; the starting point if
    /// Ipopt stopped before reporting one (see `point_reported`). Moved into
    /// the original variable bounds, as Ipopt's `honor_original_bounds`
    /// would: Ipopt relaxes every bound by `bound_relax_factor` (1e-8,
    /// relative) while it iterates.
    pub x: Vec<f64>,
    /// Ipopt's own last iterate, before that projection: the point at which
    /// Ipopt evaluated `g` and judged convergence. It may lie outside the
    /// original bounds by the relaxation. The two differ only where a
    /// variable ended on a bound, but a constraint that is sensitive to such
    /// a variable (a product of a large force and a sliding velocity, say)
    /// can be violated by up to 1e-8 times its sensitivity at `x` while it
    /// holds at this point.
    pub x_unprojected: Vec<f64>,
    /// Constraint values as Ipopt computed them for `x_unprojected` (NaN
    /// unless `values_reported`).
    pub g: Vec<f64>,
    /// Constraint multipliers at `x` (the starting ones unless `values_reported`).
    pub mult_g: Vec<f64>,
    /// Lower-bound multipliers at `x` (the starting ones unless `values_reported`).
    pub mult_x_l: Vec<f64>,
    /// Upper-bound multipliers at `x` (the starting ones unless `values_reported`).
    pub mult_x_u: Vec<f64>,
    /// Primal infeasibility of the last reported iteration (NaN if none).
    pub inf_pr: f64,
    /// Dual infeasibility of the last reported iteration (NaN if none).
    pub inf_du: f64,
    /// Everything Ipopt reported for the last iteration.
    pub last_iteration: Option<IterationInfo>,
    /// Whether Ipopt handed back a final point. When `false` (it stopped
    /// before or during initialization, e.g. an unavailable linear solver),
    /// `x` is the starting point.
    pub point_reported: bool,
    /// Whether `objective`, `g` and the multipliers are Ipopt's values at `x`.
    /// For some statuses (`Invalid_Number_Detected`, `Maximum_CpuTime_Exceeded`,
    /// exceptions, ...) Ipopt hands back only `x`, with placeholder zeros for
    /// the rest; those are replaced by NaN (`objective`, `g`) and the starting
    /// multipliers.
    pub values_reported: bool,
    /// Whether the cancellation token stopped the solve.
    pub cancelled: bool,
    /// First failure of a callback, as `"<method>: <message>"` (panics as
    /// `"<method>: panicked: <message>"`).
    pub eval_error: Option<String>,
    /// How many callback failures there were in total.
    pub eval_error_count: usize,
    /// Callback counts.
    pub counts: EvalCounts,
    /// Wall time from problem creation to the end of Ipopt's solve.
    pub solve_seconds: f64,
    /// Wall time spent inside our callbacks (problem evaluations and the
    /// intermediate callback), within `solve_seconds`.
    pub eval_seconds: f64,
    /// `solve_seconds - eval_seconds`: Ipopt's own time.
    pub ipopt_seconds: f64,
    /// Time spent waiting for other solves' use of MUMPS, the one library
    /// a solve takes a lock for (included in `solve_seconds`): solves on
    /// different threads otherwise run at the same time.
    pub lock_wait_seconds: f64,
    /// Where Ipopt's own time went: the KKT factorizations and back-solves.
    pub linear_solver: LinearSolverProfile,
}

/// The linear solver's share of a solve, counted and timed around the
/// factorization (the multifrontal LDL^T or MUMPS).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LinearSolverProfile {
    /// Numeric factorizations of the KKT matrix, inertia corrections
    /// included (so `factorizations / iterations` is at least 1).
    pub factorizations: usize,
    /// Their wall time, each with the solve that follows it.
    pub factorization_seconds: f64,
    /// Solves that reuse a factorization (iterative refinement, second-order
    /// corrections, the restoration phase's extra systems).
    pub backsolves: usize,
    pub backsolve_seconds: f64,
    /// Symbolic analysis and ordering (once per matrix structure).
    pub symbolic_seconds: f64,
    /// Rows of Ipopt's augmented KKT system, and of the system
    /// factorized after the inequalities are condensed (the largest over
    /// the stages a profile adds up).
    pub kkt_rows: usize,
    pub factored_rows: usize,
    /// Iterations whose unperturbed first factorization was skipped, since
    /// the last one's had failed (`perturbation_memory`).
    pub skipped_attempts: usize,
    /// Pivots the multifrontal factorization (`condensed_factorization`)
    /// passed on to a parent front, summed over its factorizations.
    pub delayed_pivots: usize,
    /// Condensed matrices it found singular to working precision (a
    /// rank-deficient J_c with delta_c = 0): Ipopt then regularizes them.
    pub singular: usize,
    /// Pivots it took at its relaxed threshold, 1/100 of the pivot
    /// threshold (a row delayed twice, or a root front that found no pivot
    /// at the threshold).
    pub relaxed_pivots: usize,
    /// Condensed matrices MUMPS refactorized in place of the multifrontal
    /// factorization, because it found no pivot stable enough, because it
    /// took a weak pivot (its last resort, far below the threshold), or
    /// because `IncreaseQuality` had exhausted it (from then on MUMPS
    /// factorizes the solve's matrices).
    pub fallback_unstable: usize,
    pub fallback_weak: usize,
    pub fallback_quality: usize,
    /// With the `multifrontal_shadow` option: matrices MUMPS factorized as
    /// well; of those the multifrontal factorization accepted, the ones
    /// whose inertia MUMPS counted otherwise (or found singular); of those
    /// it found singular, the ones MUMPS factorized anyway (MUMPS, as Ipopt
    /// sets it up, does not look for null pivots, and takes a pivot of
    /// round-off size with whatever sign it has).
    pub shadow_factorizations: usize,
    pub shadow_mismatches: usize,
    pub shadow_singular_disputed: usize,
    /// Time waiting for the lock around MUMPS.
    pub mumps_wait_seconds: f64,
    /// Right-hand sides solved over all calls: more than
    /// `factorizations + backsolves` when Ipopt hands over several at once
    /// (the low-rank update of its limited-memory Hessian).
    pub right_hand_sides: usize,
    /// With the option `linear_solve_check yes`: the solutions checked
    /// against the full KKT system Ipopt gave, and the worst normwise
    /// backward error ||K x - b|| / (||K|| ||x|| + ||b||) among them
    /// (infinity norms; infinite for a non-finite solution).
    pub checked_right_hand_sides: usize,
    pub worst_backward_error: f64,
}

impl LinearSolverProfile {
    pub(super) fn from_raw(raw: &ffi::ic_profile) -> Self {
        LinearSolverProfile {
            factorizations: usize::try_from(raw.factorizations).unwrap_or(0),
            factorization_seconds: raw.factorization_seconds,
            backsolves: usize::try_from(raw.backsolves).unwrap_or(0),
            backsolve_seconds: raw.backsolve_seconds,
            symbolic_seconds: raw.symbolic_seconds,
            kkt_rows: usize::try_from(raw.kkt_rows).unwrap_or(0),
            factored_rows: usize::try_from(raw.factored_rows).unwrap_or(0),
            skipped_attempts: usize::try_from(raw.skipped_attempts).unwrap_or(0),
            delayed_pivots: usize::try_from(raw.delayed_pivots).unwrap_or(0),
            singular: usize::try_from(raw.singular).unwrap_or(0),
            relaxed_pivots: usize::try_from(raw.relaxed_pivots).unwrap_or(0),
            fallback_unstable: usize::try_from(raw.fallback_unstable).unwrap_or(0),
            fallback_weak: usize::try_from(raw.fallback_weak).unwrap_or(0),
            fallback_quality: usize::try_from(raw.fallback_quality).unwrap_or(0),
            shadow_factorizations: usize::try_from(raw.shadow_factorizations).unwrap_or(0),
            shadow_mismatches: usize::try_from(raw.shadow_mismatches).unwrap_or(0),
            shadow_singular_disputed: usize::try_from(raw.shadow_singular_disputed).unwrap_or(0),
            mumps_wait_seconds: raw.mumps_wait_seconds,
            right_hand_sides: usize::try_from(raw.right_hand_sides).unwrap_or(0),
            checked_right_hand_sides: usize::try_from(raw.checked_right_hand_sides).unwrap_or(0),
            worst_backward_error: raw.worst_backward_error,
        }
    }

    /// This and `other` together (stages of one continuation).
    pub fn add(&mut self, other: &LinearSolverProfile) {
        self.factorizations += other.factorizations;
        self.factorization_seconds += other.factorization_seconds;
        self.backsolves += other.backsolves;
        self.backsolve_seconds += other.backsolve_seconds;
        self.symbolic_seconds += other.symbolic_seconds;
        self.kkt_rows = self.kkt_rows.max(other.kkt_rows);
        self.factored_rows = self.factored_rows.max(other.factored_rows);
        self.skipped_attempts += other.skipped_attempts;
        self.delayed_pivots += other.delayed_pivots;
        self.singular += other.singular;
        self.relaxed_pivots += other.relaxed_pivots;
        self.fallback_unstable += other.fallback_unstable;
        self.fallback_weak += other.fallback_weak;
        self.fallback_quality += other.fallback_quality;
        self.shadow_factorizations += other.shadow_factorizations;
        self.shadow_mismatches += other.shadow_mismatches;
        self.shadow_singular_disputed += other.shadow_singular_disputed;
        self.mumps_wait_seconds += other.mumps_wait_seconds;
        self.right_hand_sides += other.right_hand_sides;
        self.checked_right_hand_sides += other.checked_right_hand_sides;
        self.worst_backward_error = self.worst_backward_error.max(other.worst_backward_error);
    }

    /// Condensed matrices MUMPS refactorized in place of the multifrontal
    /// factorization, whatever the cause.
    pub fn fallbacks(&self) -> usize {
        self.fallback_unstable + self.fallback_weak + self.fallback_quality
    }

    /// All the linear solver's time.
    pub fn seconds(&self) -> f64 {
        self.factorization_seconds + self.backsolve_seconds + self.symbolic_seconds
    }
}

impl SolveResult {
    /// Shorthand for `self.status.is_success()`.
    pub fn is_success(&self) -> bool {
        self.status.is_success()
    }

    /// A warm start from this result: point and multipliers, or only the
    /// point when Ipopt reported no multipliers.
    pub fn warm_start(&self) -> WarmStart {
        if self.values_reported {
            WarmStart {
                x: self.x.clone(),
                mult_g: Some(self.mult_g.clone()),
                mult_x_l: Some(self.mult_x_l.clone()),
                mult_x_u: Some(self.mult_x_u.clone()),
            }
        } else {
            WarmStart::primal(self.x.clone())
        }
    }
}
