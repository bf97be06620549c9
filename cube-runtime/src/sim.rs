//! A time-stepping simulator with exact contact complementarity.
//!
//! The plant for closed-loop experiments: the controller chooses the inputs
//! `u`, never the contact forces. The simulator is model-agnostic; it needs
//! four generated functions of a planar point-contact model (five with
//! brakes), found by role:
//!
//! | role | inputs -> output |
//! |---|---|
//! | `mass_matrix` | `q, p -> M` (`nq x nq`, symmetric positive definite) |
//! | `tau` | `q, v, u, p -> tau` (generalized force without contact) |
//! | `contact_gap` | `q, p -> phi` (one gap per contact) |
//! | `contact_jacobian` | `q, p -> J` (`2 n_contacts x nq`, rows: tangential then normal of each contact) |
//! | `brake_jacobian` | `q, p -> Jb` (`n_brakes x nq`, the braked joints' rates are `Jb v`; only a model with brakes) |
//!
//! and the manifest's friction parameter (`friction_param`) and brakes
//! ([`ModelInfo::brakes`]).
//!
//! A brake input is not a torque: its value is the commanded capacity `c`,
//! `0 <= c <=` its capacity parameter, and the brake acts as Coulomb friction
//! on its joint (below). `tau` is evaluated with every brake input at zero,
//! since the generated `tau` would add the input as a generalized force.
//!
//! # Time stepping
//!
//! Semi-implicit (symplectic) Euler at the fixed step `dt`, with contact
//! impulses `P` (not forces):
//!
//! ```text
//! v+ = v + M(q)^-1 (dt tau(q, v, u0) + J(q)^T P + Jb(q)^T (b+ - b-)),      q+ = q + dt v+
//! ```
//!
//! (`u0`: `u` with the brake inputs at zero; `b+ - b-` the brake impulses.)
//!
//! `P` is found in every step from the Stewart-Trinkle linear complementarity
//! problem (Stewart & Trinkle 1996; Anitescu & Potra 1997). Per contact the
//! unknowns are the normal impulse `pn`, the impulses along the two friction
//! directions `beta+` (along +t) and `beta-` (along -t), and the sliding-speed
//! multiplier `gamma`, all `>= 0`, complementary to
//!
//! ```text
//! phi*/dt + Jn v+      >= 0     (linearized gap at the end of the step)
//! gamma + Jt v+        >= 0     (maximal dissipation: beta+ > 0 only when
//! gamma - Jt v+        >= 0      sliding along -t, beta- > 0 only along +t)
//! mu pn - beta+ - beta- >= 0    (Coulomb cone; gamma > 0 only when sliding)
//! ```
//!
//! with `phi* = phi` when `phi >= 0` and `phi* = r phi` when the contact
//! penetrates (`r` = [`SimSettings::penetration_recovery`]: the fraction of a
//! penetration undone per step, a Baumgarte-like stabilization that keeps a
//! deep initial overlap from launching the body).
//!
//! A brake with capacity `c > 0` is friction on its joint with a fixed
//! bound: the impulses `b+` (along +) and `b-` (along -) and the slip-rate
//! multiplier `gb`, all `>= 0`, complementary to
//!
//! ```text
//! gb + Jb v+           >= 0     (b+ > 0 only while turning along -,
//! gb - Jb v+           >= 0      b- > 0 only along +)
//! c dt - b+ - b-       >= 0     (capacity; gb > 0 only while slipping)
//! ```
//!
//! in the same LCP as the contacts, so a brake that holds its joint holds
//! it exactly (`Jb v+ = 0`, no chattering at rate 0), and the contacts react
//! to its torque in the same solve. A brake at `c = 0` adds no rows.
//! [`Simulator::brake_torques`] reports `(b+ - b-) / dt`.
//!
//! Eliminating `v+` gives an LCP `w = A z + b, z >= 0, w >= 0, z'w = 0` of
//! size `4 k + 3 m` for `k` contacts and `m` engaged brakes, solved by
//! Lemke's complementary pivoting ([`Lemke`]) with a lexicographic ratio test
//! (no cycling on degenerate problems) in a tableau allocated once. For this
//! LCP Lemke's method terminates with a solution in exact arithmetic (the
//! matrix is copositive and the problem feasible), so a failure is
//! numerical.
//!
//! Contacts whose gap, also predicted one step ahead from the contact-free
//! velocity, is above [`SimSettings::contact_margin`] are left out of the
//! LCP. After the solve every left-out contact is checked at `v+`; if one
//! would penetrate it is added and the LCP solved again, so the impulses
//! always solve the LCP of all contacts (a left-out contact has `pn = beta =
//! 0`, `gamma = |Jt v+|`); the engaged brakes are in every solve. The margin
//! only changes speed (and, where the impulses are not unique, which
//! solution Lemke picks: on the cube the trajectories with margin 1 cm, 0
//! and infinity agree to 1e-10).
//!
//! Energy: for a model with a constant mass matrix, a potential linear in
//! `q` and damping `tau_d = -B v`, one step changes `E = T + V` by exactly
//! `-dt v+' B v + P' J v+ + (b+ - b-)' Jb v+ - |v+ - v|^2_M / 2`.
//! Complementarity makes `P' J v+ = -sum pn phi*/dt - sum gamma (beta+ +
//! beta-) <= 0` while no contact penetrates, and, for every brake,
//! `(b+ - b-) Jb v+ = -gb (b+ + b-) <= 0`: brakes only dissipate. So the
//! simulator never adds energy (for `dt` small against the damping time
//! constants); only [`SimSettings::penetration_recovery`] does, when it
//! pushes a penetrating contact out.
//!
//! # Known artifacts
//!
//! - **Linearized gap.** Non-penetration is imposed on `phi(q) + dt Jn v+`,
//!   the gap linearized over one step. A corner of a rotating body moves on
//!   an arc, the step on its chord: a contact point pivoting at angular rate
//!   `w` is displaced by about `dt^2 w^2 r / 2` per step. For a point below
//!   the body's centre the gap is convex in the angle, so the linearization
//!   errs towards lift, not penetration; the lift is pulled back by the
//!   `phi/dt` term of the next step. Sticking is imposed on the velocity
//!   (`Jt v+ = 0`), so the tangential part of that displacement is not
//!   undone: a sticking pivot creeps. (Cube toppling from near upright at
//!   `dt = 1 ms`: corner drift 7e-6 m and lift 2e-7 m over 1 s of sticking.)
//! - **Impulses, not forces.** The LCP is posed on impulses over a step;
//!   [`Simulator::contact_forces`] reports `P / dt`, the mean force over the
//!   step. Impacts are perfectly inelastic in the normal direction and take
//!   one step; the reported force of an impact step is its impulse over `dt`.
//!   A body tumbling onto a face keeps its angular momentum about the
//!   impacting corner (it may rock on over that corner), as it should.
//!   Likewise a brake whose `c dt` exceeds the impulse that stops its joint
//!   stops it in one step, and [`Simulator::brake_torques`] reports that
//!   impulse over `dt`.
//! - **Non-unique impulses.** With several contacts on one face the split of
//!   the normal and friction impulses between them can be non-unique (the
//!   velocities are unique); Lemke returns one of the solutions.
//! - **Degenerate LCPs.** Several contacts with a rank-deficient Jacobian
//!   and the paired friction directions make the LCP highly degenerate, and
//!   Lemke's method in floating point can then fail: a secondary ray from
//!   round-off, the pivot limit, or a returned point whose residual is above
//!   [`SimSettings::lcp_tolerance`] (every returned point is checked against
//!   the original data, after its basic variables were recomputed from the
//!   final basis). A failed solve is retried along other pivot paths, up to
//!   [`LCP_ATTEMPTS`] in all: (1) covering vector `e = 1`; (2) a perturbed
//!   covering vector; (3) tighter pivot and tie tolerances; (4) `A + eps I`,
//!   `eps =` [`SimSettings::lcp_regularization`]` * max(1, max diag A)` (a
//!   slightly compliant contact; [`StepInfo::regularized`] says so).
//!   [`StepInfo::lcp_retries`] counts the failed attempts. If all fail,
//!   [`Simulator::step`] returns [`SimError::Lcp`] and the state is left as
//!   it was before the step. (On the cube, 8e6 random tumbling steps with
//!   every contact in every LCP needed a retry in about 1 step in 1e5, a
//!   regularization never, and never failed.)

//! # Guarantees
//!
//! Inputs, states, impulses and parameters are checked (length, finiteness,
//! parameter ranges); a non-finite result of a step is an error and is never
//! committed. Buffers are sized at construction: [`Simulator::step`]
//! allocates nothing.

use std::fmt;

use crate::function::{EvalError, Evaluator, FunctionSpec};
use crate::model::{ModelInfo, ParamError, UnknownFunction};
use nalgebra::{Cholesky, DMatrix, DVectorViewMut, Dyn};
use crate::sparsity::Sparsity;

/// Contacts a model may have: [`StepInfo`] carries its forces inline.
pub const MAX_CONTACTS: usize = 32;

/// Brakes a model may have: [`StepInfo`] carries their torques inline.
pub const MAX_BRAKES: usize = 4;

/// Lemke attempts per LCP before a step fails (see the module docs).
pub const LCP_ATTEMPTS: usize = 4;

/// Simulator settings (Clarabel style: `SimSettings::default().dt(5e-4)`).
#[derive(Clone, Debug, PartialEq)]
pub struct SimSettings {
    /// Time step (s). Default 1e-3.
    pub dt: f64,
    /// Contacts whose gap, now and predicted one step ahead without contact,
    /// is above this (m) are left out of the LCP (they are still checked
    /// after the solve). `f64::INFINITY` puts every contact in every LCP.
    /// Default 1e-2.
    pub contact_margin: f64,
    /// Fraction of a penetration removed per step, in (0, 1]. Default 0.2.
    pub penetration_recovery: f64,
    /// Pivot limit of one Lemke solve. Default 1000.
    pub max_pivots: usize,
    /// Accepted LCP residual `max(-w, -z, min(z, w))`, relative to
    /// `1 + max(-b)`. Default 1e-8 (the LCP rows are velocities [m/s, rad/s]
    /// and impulses).
    pub lcp_tolerance: f64,
    /// Diagonal added to the LCP matrix (relative to its largest diagonal)
    /// in the last of the [`LCP_ATTEMPTS`] Lemke attempts. Default 1e-10.
    pub lcp_regularization: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            dt: 1e-3,
            contact_margin: 1e-2,
            penetration_recovery: 0.2,
            max_pivots: 1000,
            lcp_tolerance: 1e-8,
            lcp_regularization: 1e-10,
        }
    }
}

impl SimSettings {
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    pub fn contact_margin(mut self, margin: f64) -> Self {
        self.contact_margin = margin;
        self
    }

    pub fn penetration_recovery(mut self, fraction: f64) -> Self {
        self.penetration_recovery = fraction;
        self
    }

    pub fn max_pivots(mut self, pivots: usize) -> Self {
        self.max_pivots = pivots;
        self
    }

    pub fn lcp_tolerance(mut self, tol: f64) -> Self {
        self.lcp_tolerance = tol;
        self
    }

    pub fn lcp_regularization(mut self, eps: f64) -> Self {
        self.lcp_regularization = eps;
        self
    }

    /// Every field in its allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |name: &'static str, value: f64, allowed: &'static str| {
            Err(SimError::Settings {
                name,
                value,
                allowed,
            })
        };
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad("dt", self.dt, "(0, inf)");
        }
        if self.contact_margin.is_nan() || self.contact_margin < 0.0 {
            return bad("contact_margin", self.contact_margin, "[0, inf]");
        }
        if !(self.penetration_recovery > 0.0 && self.penetration_recovery <= 1.0) {
            return bad("penetration_recovery", self.penetration_recovery, "(0, 1]");
        }
        if self.max_pivots == 0 {
            return bad("max_pivots", 0.0, "[1, inf)");
        }
        if !(self.lcp_tolerance.is_finite() && self.lcp_tolerance > 0.0) {
            return bad("lcp_tolerance", self.lcp_tolerance, "(0, inf)");
        }
        if !(self.lcp_regularization.is_finite() && self.lcp_regularization > 0.0) {
            return bad("lcp_regularization", self.lcp_regularization, "(0, inf)");
        }
        Ok(())
    }
}

/// Why Lemke's method stopped without a solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LcpFailure {
    /// No pivot row for the entering variable (secondary ray).
    Ray,
    /// The pivot limit was reached.
    PivotLimit { limit: usize },
    /// The returned point violates the LCP by more than the tolerance.
    Inaccurate { residual: f64 },
    /// The data or the tableau is not finite.
    NonFinite,
    /// The problem is larger than the solver was sized for, or inconsistent.
    Dimension { n: usize, capacity: usize },
}

impl fmt::Display for LcpFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LcpFailure::Ray => write!(f, "ray termination (no pivot row)"),
            LcpFailure::PivotLimit { limit } => write!(f, "pivot limit {limit} reached"),
            LcpFailure::Inaccurate { residual } => {
                write!(f, "returned point has residual {residual:.3e}")
            }
            LcpFailure::NonFinite => write!(f, "non-finite data or tableau"),
            LcpFailure::Dimension { n, capacity } => {
                write!(f, "LCP of size {n} for a solver of capacity {capacity}")
            }
        }
    }
}

/// Everything that can go wrong in the simulator.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    Settings {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    Params(ParamError),
    UnknownFunction(UnknownFunction),
    /// A generated function does not have the inputs or outputs the simulator needs.
    ModelShape {
        function: &'static str,
        what: String,
    },
    TooManyContacts {
        n_contacts: usize,
        max: usize,
    },
    TooManyBrakes {
        n_brakes: usize,
        max: usize,
    },
    /// A brake input (its commanded capacity) is not in `[0, capacity]`.
    BrakeCapacity {
        input: &'static str,
        value: f64,
        capacity: f64,
        capacity_param: &'static str,
    },
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    Eval(EvalError),
    MassMatrixNotPositiveDefinite {
        time: f64,
    },
    Lcp {
        time: f64,
        failure: LcpFailure,
        pivots: usize,
        size: usize,
    },
    /// The step produced a non-finite value; nothing was committed.
    NonFiniteResult {
        time: f64,
        what: &'static str,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Settings { name, value, allowed } => {
                write!(f, "simulator setting {name} = {value} is outside {allowed}")
            }
            SimError::Params(e) => write!(f, "{e}"),
            SimError::UnknownFunction(e) => write!(f, "{e} (the simulator needs it)"),
            SimError::ModelShape { function, what } => write!(f, "{function}: {what}"),
            SimError::TooManyContacts { n_contacts, max } => {
                write!(f, "model has {n_contacts} contacts, the simulator supports at most {max}")
            }
            SimError::TooManyBrakes { n_brakes, max } => {
                write!(f, "model has {n_brakes} brakes, the simulator supports at most {max}")
            }
            SimError::BrakeCapacity { input, value, capacity, capacity_param } => write!(
                f,
                "brake capacity {input} = {} is outside [0, {}] (a brake input is the torque the brake may \
                 hold, at most the parameter {capacity_param})",
                crate::fmt_number(*value),
                crate::fmt_number(*capacity)
            ),
            SimError::Length { what, expected, got } => write!(f, "{what} has {got} entries, expected {expected}"),
            SimError::NonFinite { what, index, value } => write!(f, "{what}[{index}] = {value} is not finite"),
            SimError::Eval(e) => write!(f, "{e}"),
            SimError::MassMatrixNotPositiveDefinite { time } => {
                write!(f, "mass matrix is not positive definite at t = {time}")
            }
            SimError::Lcp { time, failure, pivots, size } => write!(
                f,
                "contact LCP (size {size}) at t = {time}: Lemke failed in all {LCP_ATTEMPTS} attempts (covering \
                 vector 1, perturbed covering vector, tight tolerances, regularized; {pivots} pivots in all), last: \
                 {failure}; state left unchanged"
            ),
            SimError::NonFiniteResult { time, what } => {
                write!(f, "step at t = {time} produced a non-finite {what}; state left unchanged")
            }
        }
    }
}

impl std::error::Error for SimError {}

impl From<EvalError> for SimError {
    fn from(e: EvalError) -> Self {
        SimError::Eval(e)
    }
}

impl From<ParamError> for SimError {
    fn from(e: ParamError) -> Self {
        SimError::Params(e)
    }
}

impl From<UnknownFunction> for SimError {
    fn from(e: UnknownFunction) -> Self {
        SimError::UnknownFunction(e)
    }
}

fn check_slice(what: &'static str, x: &[f64], expected: usize) -> Result<(), SimError> {
    if x.len() != expected {
        return Err(SimError::Length {
            what,
            expected,
            got: x.len(),
        });
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(SimError::NonFinite {
            what,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------
// Lemke's algorithm
// ---------------------------------------------------------------------------

/// Default of [`Lemke::pivot_tol`].
pub const PIVOT_TOL: f64 = 1e-9;
/// Default of [`Lemke::tie_tol`].
pub const TIE_TOL: f64 = 1e-9;

/// Result of a successful [`Lemke::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LcpStats {
    pub pivots: usize,
    /// [`lcp_residual`] at the returned point.
    pub residual: f64,
}

/// Result of a successful [`Lemke::solve_robust`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustLcpStats {
    /// Pivots of all attempts.
    pub pivots: usize,
    pub residual: f64,
    /// Failed attempts before the successful one.
    pub retries: usize,
    /// The successful attempt was the regularized one.
    pub regularized: bool,
}

/// Lemke's complementary pivoting method for `w = A z + b, z >= 0, w >= 0,
/// z'w = 0`, with covering vector `e = 1` and a lexicographic ratio test.
///
/// The dense tableau `[I, -A, -e, b]` is allocated once for the largest size;
/// [`Lemke::solve`] does not allocate.
#[derive(Clone, Debug)]
pub struct Lemke {
    capacity: usize,
    tab: Vec<f64>,
    basis: Vec<usize>,
    cand: Vec<usize>,
    cover: Vec<f64>,
    lu: Vec<f64>,
    xr: Vec<f64>,
    zr: Vec<f64>,
    pivots: usize,
    /// Pivot candidates at most this times the column's largest entry are
    /// treated as zero.
    pub pivot_tol: f64,
    /// Ratios (and lexicographic keys) within this relative distance
    /// (`tie_tol * (1 + |min|)`) are ties.
    pub tie_tol: f64,
}

impl Lemke {
    /// A solver for LCPs of size up to `capacity`.
    pub fn new(capacity: usize) -> Self {
        Lemke {
            capacity,
            tab: vec![0.0; capacity * (2 * capacity + 2)],
            basis: vec![0; capacity],
            cand: Vec::with_capacity(capacity),
            cover: vec![1.0; capacity],
            lu: vec![0.0; capacity * capacity],
            xr: vec![0.0; capacity],
            zr: vec![0.0; capacity],
            pivots: 0,
            pivot_tol: PIVOT_TOL,
            tie_tol: TIE_TOL,
        }
    }

    /// Pivots of the last solve, successful or not.
    pub fn last_pivots(&self) -> usize {
        self.pivots
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Solve the LCP with `a` (`n x n`, row-major) and `b`; `z` receives the
    /// solution. `tol` bounds the residual ([`lcp_residual`]) relative to
    /// `1 + max(-b)`; a point above it is an error, never returned.
    pub fn solve(
        &mut self,
        a: &[f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len().min(self.capacity);
        self.cover[..n].fill(1.0);
        self.solve_covered(a, b, z, max_pivots, tol)
    }

    /// [`Lemke::solve`] with the covering vector `d > 0` (the column of the
    /// artificial variable `z0`): a different path to a solution, for a
    /// retry after a numerical failure. `d` is copied.
    pub fn solve_with_cover(
        &mut self,
        a: &[f64],
        b: &[f64],
        d: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len();
        if n > self.capacity || d.len() != n {
            return Err(LcpFailure::Dimension {
                n,
                capacity: self.capacity,
            });
        }
        if d.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
            return Err(LcpFailure::NonFinite);
        }
        self.cover[..n].copy_from_slice(d);
        self.solve_covered(a, b, z, max_pivots, tol)
    }

    fn solve_covered(
        &mut self,
        a: &[f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len();
        self.pivots = 0;
        if n > self.capacity || a.len() != n * n || z.len() != n {
            return Err(LcpFailure::Dimension {
                n,
                capacity: self.capacity,
            });
        }
        z.fill(0.0);
        if n == 0 {
            return Ok(LcpStats {
                pivots: 0,
                residual: 0.0,
            });
        }
        if a.iter().chain(b).any(|x| !x.is_finite()) {
            return Err(LcpFailure::NonFinite);
        }
        // z = 0 solves it when b >= 0. Otherwise the row of the largest
        // -b_i / d_i leaves first; among ties the largest index keeps the
        // tableau lexicographically positive.
        if b.iter().all(|&x| x >= 0.0) {
            return Ok(LcpStats {
                pivots: 0,
                residual: 0.0,
            });
        }
        let d = &self.cover[..n];
        let mut r = 0;
        for i in 1..n {
            if -b[i] / d[i] >= -b[r] / d[r] {
                r = i;
            }
        }
        let s = 2 * n + 2;
        let (z0, rhs) = (2 * n, 2 * n + 1);
        for (i, row) in self.tab[..n * s].chunks_exact_mut(s).enumerate() {
            row.fill(0.0);
            row[i] = 1.0;
            for (t, &aij) in row[n..2 * n].iter_mut().zip(&a[i * n..(i + 1) * n]) {
                *t = -aij;
            }
            row[z0] = -self.cover[i];
            row[rhs] = b[i];
            self.basis[i] = i;
        }
        self.pivot(n, r, z0);
        let mut leaving = self.basis[r];
        self.basis[r] = z0;
        let mut entering = leaving + n;
        self.pivots = 1;
        loop {
            if self.pivots >= max_pivots {
                return Err(LcpFailure::PivotLimit { limit: max_pivots });
            }
            let row = self.ratio_test(n, entering)?;
            self.pivot(n, row, entering);
            self.pivots += 1;
            leaving = self.basis[row];
            self.basis[row] = entering;
            if leaving == z0 {
                break;
            }
            entering = if leaving < n {
                leaving + n
            } else {
                leaving - n
            };
        }
        for i in 0..n {
            let var = self.basis[i];
            if (n..2 * n).contains(&var) {
                z[var - n] = self.tab[i * s + rhs].max(0.0);
            }
        }
        let mut residual = lcp_residual(a, b, z);
        if residual > 0.0 && self.refine(n, a, b) {
            let refined = lcp_residual(a, b, &self.zr[..n]);
            if refined < residual || residual.is_nan() {
                residual = refined;
                z.copy_from_slice(&self.zr[..n]);
            }
        }
        // Rows with a large positive b (contacts far away) only loosen a
        // scale based on |b|: measure against what z has to compensate.
        let scale = 1.0 + b.iter().fold(0.0f64, |m, &x| m.max(-x));
        if residual.is_nan() || residual > tol * scale {
            return Err(if residual.is_finite() {
                LcpFailure::Inaccurate { residual }
            } else {
                LcpFailure::NonFinite
            });
        }
        Ok(LcpStats {
            pivots: self.pivots,
            residual,
        })
    }

    /// The simulator's attempt chain ([`LCP_ATTEMPTS`] pivot paths, see the
    /// module docs): covering vector 1; a perturbed covering vector; tight
    /// tolerances; `a + eps max(1, max diag a) I` (which changes `a`). The
    /// error carries the last failure and the pivots of all attempts.
    pub fn solve_robust(
        &mut self,
        a: &mut [f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
        regularization: f64,
    ) -> Result<RobustLcpStats, (LcpFailure, usize)> {
        let n = b.len();
        if n > self.capacity {
            return Err((
                LcpFailure::Dimension {
                    n,
                    capacity: self.capacity,
                },
                0,
            ));
        }
        let mut stats = RobustLcpStats {
            pivots: 0,
            residual: 0.0,
            retries: 0,
            regularized: false,
        };
        let mut failure = LcpFailure::Ray;
        for attempt in 0..LCP_ATTEMPTS {
            let result = match attempt {
                0 => self.solve(a, b, z, max_pivots, tol),
                1 => {
                    for (i, d) in self.cover[..n].iter_mut().enumerate() {
                        *d = 1.0 + 0.5 * ((i as f64 + 1.0) * 0.618_033_988_749_894_9).fract();
                    }
                    self.solve_covered(a, b, z, max_pivots, tol)
                }
                2 => {
                    let saved = (self.pivot_tol, self.tie_tol);
                    (self.pivot_tol, self.tie_tol) = (1e-12, 1e-13);
                    let r = self.solve(a, b, z, max_pivots, tol);
                    (self.pivot_tol, self.tie_tol) = saved;
                    r
                }
                _ => {
                    stats.regularized = true;
                    let dmax = (0..n).fold(1.0f64, |m, i| m.max(a[i * n + i].abs()));
                    for i in 0..n {
                        a[i * n + i] += regularization * dmax;
                    }
                    self.solve(a, b, z, max_pivots, tol)
                }
            };
            stats.pivots += self.pivots;
            match result {
                Ok(s) => {
                    stats.residual = s.residual;
                    return Ok(stats);
                }
                Err(f) => {
                    failure = f;
                    stats.retries += 1;
                }
            }
        }
        Err((failure, stats.pivots))
    }

    /// Recompute the basic variables of the final basis from the original
    /// data (`B x_B = b`, Gaussian elimination with partial pivoting) into
    /// `zr`: this removes the round-off the tableau gathered along the path.
    /// False when the basis matrix is numerically singular.
    fn refine(&mut self, n: usize, a: &[f64], b: &[f64]) -> bool {
        let lu = &mut self.lu[..n * n];
        for (i, row) in lu.chunks_exact_mut(n).enumerate() {
            for (k, e) in row.iter_mut().enumerate() {
                let var = self.basis[k];
                *e = if var < n {
                    if var == i {
                        1.0
                    } else {
                        0.0
                    }
                } else if var < 2 * n {
                    -a[i * n + var - n]
                } else {
                    -self.cover[i]
                };
            }
        }
        let x = &mut self.xr[..n];
        x.copy_from_slice(b);
        let norm = lu.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            let p = (k..n)
                .max_by(|&i, &j| lu[i * n + k].abs().total_cmp(&lu[j * n + k].abs()))
                .unwrap_or(k);
            let pivot = lu[p * n + k].abs();
            if pivot.is_nan() || pivot <= 1e-13 * norm {
                return false;
            }
            if p != k {
                for j in 0..n {
                    lu.swap(k * n + j, p * n + j);
                }
                x.swap(k, p);
            }
            let piv = lu[k * n + k];
            for i in k + 1..n {
                let f = lu[i * n + k] / piv;
                if f != 0.0 {
                    for j in k..n {
                        lu[i * n + j] -= f * lu[k * n + j];
                    }
                    x[i] -= f * x[k];
                }
            }
        }
        for k in (0..n).rev() {
            let mut v = x[k];
            for j in k + 1..n {
                v -= lu[k * n + j] * x[j];
            }
            x[k] = v / lu[k * n + k];
        }
        let zr = &mut self.zr[..n];
        zr.fill(0.0);
        for (k, &xk) in x.iter().enumerate() {
            let var = self.basis[k];
            if (n..2 * n).contains(&var) {
                zr[var - n] = xk.max(0.0);
            }
        }
        zr.iter().all(|v| v.is_finite())
    }

    /// Row of the entering column `col` that leaves: minimum ratio, ties
    /// resolved in favour of `z0`, then lexicographically on `B^-1`, then
    /// by the largest pivot.
    fn ratio_test(&mut self, n: usize, col: usize) -> Result<usize, LcpFailure> {
        let s = 2 * n + 2;
        let (z0, rhs) = (2 * n, 2 * n + 1);
        let tab = &self.tab[..n * s];
        let colmax = tab
            .chunks_exact(s)
            .fold(0.0f64, |m, row| m.max(row[col].abs()));
        if !colmax.is_finite() {
            return Err(LcpFailure::NonFinite);
        }
        if colmax == 0.0 {
            return Err(LcpFailure::Ray);
        }
        let ptol = self.pivot_tol * colmax;
        let mut rmin = f64::INFINITY;
        for row in tab.chunks_exact(s) {
            if row[col] > ptol {
                rmin = rmin.min(row[rhs].max(0.0) / row[col]);
            }
        }
        if !rmin.is_finite() {
            return Err(LcpFailure::Ray);
        }
        let rtol = self.tie_tol * (1.0 + rmin);
        self.cand.clear();
        for (i, row) in tab.chunks_exact(s).enumerate() {
            if row[col] > ptol && row[rhs].max(0.0) / row[col] <= rmin + rtol {
                self.cand.push(i);
            }
        }
        if self.cand.len() > 1 {
            if let Some(&i) = self.cand.iter().find(|&&i| self.basis[i] == z0) {
                return Ok(i);
            }
            for j in 0..n {
                let key = |i: usize| tab[i * s + j] / tab[i * s + col];
                let best = self.cand.iter().fold(f64::INFINITY, |m, &i| m.min(key(i)));
                let ktol = self.tie_tol * (1.0 + best.abs());
                self.cand.retain(|&i| key(i) <= best + ktol);
                if self.cand.len() == 1 {
                    break;
                }
            }
        }
        let best = self
            .cand
            .iter()
            .copied()
            .max_by(|&i, &k| tab[i * s + col].total_cmp(&tab[k * s + col]))
            .ok_or(LcpFailure::Ray)?;
        Ok(best)
    }

    fn pivot(&mut self, n: usize, r: usize, c: usize) {
        let s = 2 * n + 2;
        let tab = &mut self.tab[..n * s];
        let (before, rest) = tab.split_at_mut(r * s);
        let (prow, after) = rest.split_at_mut(s);
        let inv = 1.0 / prow[c];
        prow.iter_mut().for_each(|x| *x *= inv);
        prow[c] = 1.0;
        for row in before.chunks_exact_mut(s).chain(after.chunks_exact_mut(s)) {
            let f = row[c];
            if f != 0.0 {
                row.iter_mut()
                    .zip(prow.iter())
                    .for_each(|(x, &p)| *x -= f * p);
                row[c] = 0.0;
            }
        }
    }
}

/// `max_i max(-w_i, -z_i, min(z_i, w_i))` with `w = A z + b`.
pub fn lcp_residual(a: &[f64], b: &[f64], z: &[f64]) -> f64 {
    let n = b.len();
    let mut res = 0.0f64;
    for i in 0..n {
        let w = b[i]
            + a[i * n..(i + 1) * n]
                .iter()
                .zip(z)
                .map(|(x, y)| x * y)
                .sum::<f64>();
        let r = (-w).max(-z[i]).max(z[i].min(w));
        if r.is_nan() {
            return f64::NAN;
        }
        res = res.max(r);
    }
    res
}

// ---------------------------------------------------------------------------
// Dense helpers
// ---------------------------------------------------------------------------

/// `x <- M^-1 x` with the factor of the current step.
fn mass_solve(chol: &Option<Cholesky<f64, Dyn>>, x: &mut [f64]) {
    let factor = chol.as_ref().expect("the mass matrix is factored before it is used");
    let n = x.len();
    factor.solve_mut(&mut DVectorViewMut::from_slice(x, n));
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

// ---------------------------------------------------------------------------
// Simulator
// ---------------------------------------------------------------------------

/// What happened in one step.
#[derive(Clone, Copy, Debug)]
pub struct StepInfo {
    /// Time at the end of the step.
    pub time: f64,
    /// Lemke pivots over all solves of the step.
    pub lcp_pivots: usize,
    /// Size of the last LCP (4 per contact in it, 3 per engaged brake).
    pub lcp_size: usize,
    /// LCP solves (more than one when a left-out contact had to be added).
    pub lcp_solves: usize,
    /// Failed Lemke attempts before the one that succeeded (see the module
    /// docs: perturbed covering vector, tight tolerances, regularization).
    pub lcp_retries: usize,
    /// The LCP was solved only after regularization.
    pub regularized: bool,
    /// Bit `i`: contact `i` took part in the LCP.
    pub active: u64,
    /// Bit `i`: contact `i` carries a positive normal impulse.
    pub loaded: u64,
    n_forces: usize,
    forces: [f64; 2 * MAX_CONTACTS],
    n_brakes: usize,
    brake_torques: [f64; MAX_BRAKES],
}

impl StepInfo {
    fn empty(n_contacts: usize, n_brakes: usize) -> Self {
        StepInfo {
            time: 0.0,
            lcp_pivots: 0,
            lcp_size: 0,
            lcp_solves: 0,
            lcp_retries: 0,
            regularized: false,
            active: 0,
            loaded: 0,
            n_forces: 2 * n_contacts,
            forces: [0.0; 2 * MAX_CONTACTS],
            n_brakes,
            brake_torques: [0.0; MAX_BRAKES],
        }
    }

    /// Mean brake torques over the step (impulse / dt) on the braked
    /// joints, in [`ModelInfo::brakes`] order; 0 for a brake at capacity 0.
    pub fn brake_torques(&self) -> &[f64] {
        &self.brake_torques[..self.n_brakes]
    }

    /// Mean contact forces over the step (impulse / dt), `(lt, ln)` per contact.
    pub fn contact_forces(&self) -> &[f64] {
        &self.forces[..self.n_forces]
    }

    pub fn is_active(&self, contact: usize) -> bool {
        contact < 64 && self.active & (1 << contact) != 0
    }

    pub fn is_loaded(&self, contact: usize) -> bool {
        contact < 64 && self.loaded & (1 << contact) != 0
    }

    pub fn n_active(&self) -> usize {
        self.active.count_ones() as usize
    }
}

/// Time-stepping simulator with Stewart-Trinkle contact (see the module docs).
///
/// ```ignore
/// use cube_runtime::sim::{SimSettings, Simulator};
/// let p = model.default_params();
/// let mut sim = Simulator::new(&MODEL_INFO, &p, SimSettings::default())?;
/// sim.reset(&[0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])?;
/// for _ in 0..1000 {
///     let info = sim.step(&[0.0])?;
///     let forces = info.contact_forces();   // (lt, ln) per contact
/// }
/// println!("t = {}, state = {:?}", sim.time(), sim.state());
/// ```
pub struct Simulator {
    model: &'static ModelInfo,
    settings: SimSettings,
    params: Vec<f64>,
    mu_index: usize,
    nq: usize,
    nu: usize,
    nc: usize,
    nb: usize,

    mass: Evaluator,
    tau: Evaluator,
    gap: Evaluator,
    jac: Evaluator,
    /// `brake_jacobian`, for a model with brakes.
    brake_jac: Option<(Evaluator, Sparsity)>,
    mass_sp: Sparsity,
    tau_sp: Sparsity,
    gap_sp: Sparsity,
    jac_sp: Sparsity,

    state: Vec<f64>,
    steps: u64,
    forces: Vec<f64>,
    brake_torques: Vec<f64>,

    // scratch, sized at construction
    m_nz: Vec<f64>,
    /// The Cholesky factor of `M(q)` at the current state (set by `factor_mass`).
    chol: Option<Cholesky<f64, Dyn>>,
    tau_nz: Vec<f64>,
    tau_v: Vec<f64>,
    phi_nz: Vec<f64>,
    phi: Vec<f64>,
    j_nz: Vec<f64>,
    /// Column-major `2 nc x nq`.
    j: Vec<f64>,
    /// Row-major copy: row `r` is `j_rows[r * nq..(r + 1) * nq]`.
    j_rows: Vec<f64>,
    /// `u` with the brake inputs at zero: the input of `tau`.
    u_tau: Vec<f64>,
    /// Commanded capacity of each brake in this step.
    brake_c: Vec<f64>,
    jb_nz: Vec<f64>,
    /// Column-major `nb x nq`.
    jb: Vec<f64>,
    /// Row-major copy, like `j_rows`.
    jb_rows: Vec<f64>,
    v_free: Vec<f64>,
    v_next: Vec<f64>,
    q_next: Vec<f64>,
    /// `M^-1 Jn_a'`, `M^-1 Jt_a'` for the active contacts, then `M^-1 Jb_j'`
    /// for the engaged brakes, `nq` each.
    x_cols: Vec<f64>,
    active: Vec<bool>,
    act: Vec<usize>,
    /// The engaged brakes (capacity > 0), indices into `model.brakes`.
    bact: Vec<usize>,
    lcp_a: Vec<f64>,
    lcp_b: Vec<f64>,
    lcp_z: Vec<f64>,
    impulse: Vec<f64>,
    lemke: Lemke,
}

pub(crate) fn check_function(
    model: &'static ModelInfo,
    role: &str,
    inputs: &[(&str, usize)],
    output: (usize, usize),
) -> Result<&'static FunctionSpec, SimError> {
    let spec = model.function(role)?;
    let shape = |what: String| SimError::ModelShape {
        function: spec.name,
        what,
    };
    if spec.inputs.len() != inputs.len() {
        return Err(shape(format!(
            "has {} inputs, expected {}",
            spec.inputs.len(),
            inputs.len()
        )));
    }
    for (io, &(name, len)) in spec.inputs.iter().zip(inputs) {
        if io.name != name || !io.sparsity.is_dense() || io.sparsity.numel() != len {
            return Err(shape(format!(
                "input {} ({}x{}, {} nonzeros) should be the dense {name} of length {len}",
                io.name,
                io.sparsity.nrow,
                io.sparsity.ncol,
                io.sparsity.nnz()
            )));
        }
    }
    let out = spec
        .outputs
        .first()
        .ok_or_else(|| shape("has no outputs".into()))?;
    if (out.sparsity.nrow, out.sparsity.ncol) != output {
        return Err(shape(format!(
            "output {} is {}x{}, expected {}x{}",
            out.name, out.sparsity.nrow, out.sparsity.ncol, output.0, output.1
        )));
    }
    Ok(spec)
}

/// Evaluate a function with one output into `out` (its nonzeros).
fn eval1(ev: &mut Evaluator, inputs: &[&[f64]], out: &mut [f64]) -> Result<(), EvalError> {
    ev.eval(inputs, &mut [out])
}

impl Simulator {
    /// A simulator of `model` with parameters `params` (validated). The
    /// state starts at zero: call [`Simulator::reset`].
    pub fn new(
        model: &'static ModelInfo,
        params: &[f64],
        settings: SimSettings,
    ) -> Result<Self, SimError> {
        settings.validate()?;
        model.validate_params(params)?;
        let mu_index = model.friction_param;
        let d = model.dims;
        let (nq, nu, nc, np) = (d.nq, d.nu, d.n_contacts, model.params.len());
        if nc > MAX_CONTACTS {
            return Err(SimError::TooManyContacts {
                n_contacts: nc,
                max: MAX_CONTACTS,
            });
        }
        if d.nx != 2 * nq || d.n_forces != 2 * nc {
            return Err(SimError::ModelShape {
                function: model.name,
                what: format!("dimensions {d:?}: need nx = 2 nq and n_forces = 2 n_contacts"),
            });
        }
        let mass = check_function(model, "mass_matrix", &[("q", nq), ("p", np)], (nq, nq))?;
        let tau = check_function(
            model,
            "tau",
            &[("q", nq), ("v", nq), ("u", nu), ("p", np)],
            (nq, 1),
        )?;
        let gap = check_function(model, "contact_gap", &[("q", nq), ("p", np)], (nc, 1))?;
        let jac = check_function(
            model,
            "contact_jacobian",
            &[("q", nq), ("p", np)],
            (2 * nc, nq),
        )?;
        let nb = model.brakes.len();
        if nb > MAX_BRAKES {
            return Err(SimError::TooManyBrakes {
                n_brakes: nb,
                max: MAX_BRAKES,
            });
        }
        for (j, b) in model.brakes.iter().enumerate() {
            let twice = model.brakes[..j].iter().any(|o| o.input == b.input);
            if b.input >= nu || b.capacity_param >= np || twice {
                return Err(SimError::ModelShape {
                    function: model.name,
                    what: format!(
                        "brake {j} (input {}, capacity parameter {}) needs a distinct input < {nu} and a parameter < {np}",
                        b.input, b.capacity_param
                    ),
                });
            }
        }
        let brake_jac = if nb > 0 {
            let spec = check_function(model, "brake_jacobian", &[("q", nq), ("p", np)], (nb, nq))?;
            Some((Evaluator::new(spec), spec.outputs[0].sparsity))
        } else {
            None
        };
        let jb_len = brake_jac.as_ref().map_or(0, |(_, sp)| sp.nnz());
        let n_max = 4 * nc + 3 * nb;
        Ok(Simulator {
            model,
            settings,
            params: params.to_vec(),
            mu_index,
            nq,
            nu,
            nc,
            nb,
            mass: Evaluator::new(mass),
            tau: Evaluator::new(tau),
            gap: Evaluator::new(gap),
            jac: Evaluator::new(jac),
            brake_jac,
            mass_sp: mass.outputs[0].sparsity,
            tau_sp: tau.outputs[0].sparsity,
            gap_sp: gap.outputs[0].sparsity,
            jac_sp: jac.outputs[0].sparsity,
            state: vec![0.0; 2 * nq],
            steps: 0,
            forces: vec![0.0; 2 * nc],
            brake_torques: vec![0.0; nb],
            m_nz: vec![0.0; mass.outputs[0].len()],
            chol: None,
            tau_nz: vec![0.0; tau.outputs[0].len()],
            tau_v: vec![0.0; nq],
            phi_nz: vec![0.0; gap.outputs[0].len()],
            phi: vec![0.0; nc],
            j_nz: vec![0.0; jac.outputs[0].len()],
            j: vec![0.0; 2 * nc * nq],
            j_rows: vec![0.0; 2 * nc * nq],
            u_tau: vec![0.0; nu],
            brake_c: vec![0.0; nb],
            jb_nz: vec![0.0; jb_len],
            jb: vec![0.0; nb * nq],
            jb_rows: vec![0.0; nb * nq],
            v_free: vec![0.0; nq],
            v_next: vec![0.0; nq],
            q_next: vec![0.0; nq],
            x_cols: vec![0.0; (2 * nc + nb) * nq],
            active: vec![false; nc],
            act: Vec::with_capacity(nc),
            bact: Vec::with_capacity(nb),
            lcp_a: vec![0.0; n_max * n_max],
            lcp_b: vec![0.0; n_max],
            lcp_z: vec![0.0; n_max],
            impulse: vec![0.0; nq],
            lemke: Lemke::new(n_max),
        })
    }

    pub fn model(&self) -> &'static ModelInfo {
        self.model
    }

    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    pub fn dt(&self) -> f64 {
        self.settings.dt
    }

    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// Replace the parameters (validated; the state is kept).
    pub fn set_params(&mut self, params: &[f64]) -> Result<(), SimError> {
        self.model.validate_params(params)?;
        self.params.copy_from_slice(params);
        Ok(())
    }

    /// Set the state `(q, v)` and the time to zero.
    pub fn reset(&mut self, state: &[f64]) -> Result<(), SimError> {
        check_slice("state", state, 2 * self.nq)?;
        self.state.copy_from_slice(state);
        self.steps = 0;
        self.forces.fill(0.0);
        self.brake_torques.fill(0.0);
        Ok(())
    }

    /// The state `(q, v)`.
    pub fn state(&self) -> &[f64] {
        &self.state
    }

    /// Steps taken since the last reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time since the last reset (`steps * dt`, no accumulated round-off).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.settings.dt
    }

    /// Mean contact forces of the last step (impulse / dt), `(lt, ln)` per contact.
    pub fn contact_forces(&self) -> &[f64] {
        &self.forces
    }

    /// Mean brake torques of the last step (impulse / dt) on the braked
    /// joints, in [`ModelInfo::brakes`] order; 0 for a brake at capacity 0.
    pub fn brake_torques(&self) -> &[f64] {
        &self.brake_torques
    }

    /// Add `M(q)^-1 impulse` to the velocities (an instantaneous push given
    /// as a generalized impulse, length `nq`). Contacts act from the next
    /// step on.
    pub fn apply_impulse(&mut self, generalized_impulse: &[f64]) -> Result<(), SimError> {
        check_slice("impulse", generalized_impulse, self.nq)?;
        self.factor_mass()?;
        let nq = self.nq;
        self.impulse.copy_from_slice(generalized_impulse);
        mass_solve(&self.chol, &mut self.impulse);
        for (k, &dv) in self.impulse.iter().enumerate() {
            self.v_next[k] = self.state[nq + k] + dv;
        }
        if self.v_next.iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult {
                time: self.time(),
                what: "velocity",
            });
        }
        self.state[nq..].copy_from_slice(&self.v_next);
        Ok(())
    }

    /// Evaluate and factor `M(q)` into `self.chol`.
    fn factor_mass(&mut self) -> Result<(), SimError> {
        let nq = self.nq;
        eval1(
            &mut self.mass,
            &[&self.state[..nq], &self.params],
            &mut self.m_nz,
        )?;
        // The factor's storage is reused from step to step: no allocation.
        let mut m = self.chol.take().map_or_else(|| DMatrix::zeros(nq, nq), |c| c.unpack_dirty());
        self.mass_sp.to_dense_column_major(&self.m_nz, m.as_mut_slice());
        let factor = Cholesky::new_unchecked(m);
        let l = factor.l_dirty();
        let definite = (0..nq).all(|i| l[(i, i)] > 0.0 && l[(i, i)].is_finite());
        self.chol = Some(factor);
        if !definite {
            return Err(SimError::MassMatrixNotPositiveDefinite { time: self.time() });
        }
        Ok(())
    }

    /// Check the brake inputs of `u` (the commanded capacities) and split
    /// `u` into `brake_c`, the engaged brakes `bact` and the motor inputs
    /// `u_tau` (brakes at zero).
    fn read_inputs(&mut self, u: &[f64]) -> Result<(), SimError> {
        if u.len() != self.nu {
            return Err(SimError::Length {
                what: "u",
                expected: self.nu,
                got: u.len(),
            });
        }
        // Before the finiteness check: a NaN brake input gets the error that
        // names the brake.
        self.bact.clear();
        for (j, b) in self.model.brakes.iter().enumerate() {
            let (c, capacity) = (u[b.input], self.params[b.capacity_param]);
            if !(c >= 0.0 && c <= capacity) {
                return Err(SimError::BrakeCapacity {
                    input: self.model.input_names.get(b.input).copied().unwrap_or("?"),
                    value: c,
                    capacity,
                    capacity_param: self.model.params[b.capacity_param].name,
                });
            }
            self.brake_c[j] = c;
            if c > 0.0 {
                self.bact.push(j);
            }
        }
        check_slice("u", u, self.nu)?;
        self.u_tau.copy_from_slice(u);
        for b in self.model.brakes {
            self.u_tau[b.input] = 0.0;
        }
        Ok(())
    }

    /// One step of `dt` with input `u` (a brake input is the brake's
    /// capacity in this step, see the module docs).
    pub fn step(&mut self, u: &[f64]) -> Result<StepInfo, SimError> {
        self.read_inputs(u)?;
        let (nq, nc, nb) = (self.nq, self.nc, self.nb);
        let dt = self.settings.dt;
        let time = self.time();

        // Model evaluation at (q, v).
        self.factor_mass()?;
        {
            let (q, v) = self.state.split_at(nq);
            eval1(&mut self.tau, &[q, v, &self.u_tau, &self.params], &mut self.tau_nz)?;
            eval1(&mut self.gap, &[q, &self.params], &mut self.phi_nz)?;
            eval1(&mut self.jac, &[q, &self.params], &mut self.j_nz)?;
        }
        self.tau_sp
            .to_dense_column_major(&self.tau_nz, &mut self.tau_v);
        self.gap_sp
            .to_dense_column_major(&self.phi_nz, &mut self.phi);
        self.jac_sp.to_dense_column_major(&self.j_nz, &mut self.j);
        if self
            .tau_v
            .iter()
            .chain(&self.phi)
            .chain(&self.j)
            .any(|x| !x.is_finite())
        {
            return Err(SimError::NonFiniteResult {
                time,
                what: "model evaluation (tau, gap or contact Jacobian)",
            });
        }
        let nr = 2 * nc;
        for r in 0..nr {
            for c in 0..nq {
                self.j_rows[r * nq + c] = self.j[r + c * nr];
            }
        }
        if !self.bact.is_empty() {
            if let Some((ev, sp)) = &mut self.brake_jac {
                eval1(ev, &[&self.state[..nq], &self.params], &mut self.jb_nz)?;
                sp.to_dense_column_major(&self.jb_nz, &mut self.jb);
            }
            if self.jb.iter().any(|x| !x.is_finite()) {
                return Err(SimError::NonFiniteResult {
                    time,
                    what: "model evaluation (brake Jacobian)",
                });
            }
            for r in 0..nb {
                for c in 0..nq {
                    self.jb_rows[r * nq + c] = self.jb[r + c * nb];
                }
            }
        }

        // Contact-free velocity.
        self.v_free.copy_from_slice(&self.tau_v);
        mass_solve(&self.chol, &mut self.v_free);
        for (vf, &v) in self.v_free.iter_mut().zip(&self.state[nq..]) {
            *vf = v + dt * *vf;
        }

        if self.v_free.iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult {
                time,
                what: "contact-free velocity",
            });
        }

        // Initial active set.
        let margin = self.settings.contact_margin;
        for c in 0..nc {
            let jn = &self.j_rows[(2 * c + 1) * nq..(2 * c + 2) * nq];
            let predicted = self.phi[c] + dt * dot(jn, &self.v_free);
            self.active[c] = self.phi[c].min(predicted) <= margin;
        }

        let mut info = StepInfo::empty(nc, nb);
        loop {
            info.lcp_size = self.solve_lcp(time, &mut info)?;
            info.lcp_solves += 1;
            // Left-out contacts must not penetrate at v+.
            let mut added = false;
            for c in 0..nc {
                if !self.active[c] {
                    let jn = &self.j_rows[(2 * c + 1) * nq..(2 * c + 2) * nq];
                    if self.phi[c] + dt * dot(jn, &self.v_next) < 0.0 {
                        self.active[c] = true;
                        added = true;
                    }
                }
            }
            if !added {
                break;
            }
        }

        for (qn, (&q, &v)) in self
            .q_next
            .iter_mut()
            .zip(self.state[..nq].iter().zip(&self.v_next))
        {
            *qn = q + dt * v;
        }
        if self
            .q_next
            .iter()
            .chain(&self.v_next)
            .any(|x| !x.is_finite())
        {
            return Err(SimError::NonFiniteResult {
                time,
                what: "state",
            });
        }
        if info.forces[..2 * nc].iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult {
                time,
                what: "contact force",
            });
        }
        if info.brake_torques().iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult {
                time,
                what: "brake torque",
            });
        }
        self.state[..nq].copy_from_slice(&self.q_next);
        self.state[nq..].copy_from_slice(&self.v_next);
        self.forces.copy_from_slice(&info.forces[..2 * nc]);
        self.brake_torques.copy_from_slice(info.brake_torques());
        self.steps += 1;
        info.time = self.time();
        Ok(info)
    }

    /// Build and solve the LCP of the active contacts and the engaged
    /// brakes; fills `v_next`, the forces and the brake torques in `info`.
    /// Returns the size of the LCP.
    fn solve_lcp(&mut self, time: f64, info: &mut StepInfo) -> Result<usize, SimError> {
        let (nq, nc) = (self.nq, self.nc);
        let dt = self.settings.dt;
        let mu = self.params[self.mu_index];
        self.act.clear();
        for c in 0..nc {
            if self.active[c] {
                self.act.push(c);
            }
        }
        let k = self.act.len();
        let m = self.bact.len();
        // Unknowns: pn, beta+, beta-, gamma (k each), then b+, b-, gb (m each).
        let n = 4 * k + 3 * m;
        let kb = 4 * k;
        info.active = self.act.iter().fold(0u64, |m, &c| m | (1 << c));
        info.loaded = 0;
        info.forces.fill(0.0);
        info.brake_torques.fill(0.0);
        self.v_next.copy_from_slice(&self.v_free);
        if n == 0 {
            return Ok(0);
        }

        // x_cols: M^-1 Jn_a' (a < k), M^-1 Jt_a' (k + a), M^-1 Jb_j' (2 k + j).
        for (a, &c) in self.act.iter().enumerate() {
            for (slot, row) in [(a, 2 * c + 1), (k + a, 2 * c)] {
                let x = &mut self.x_cols[slot * nq..(slot + 1) * nq];
                x.copy_from_slice(&self.j_rows[row * nq..(row + 1) * nq]);
                mass_solve(&self.chol, x);
            }
        }
        for (j, &bj) in self.bact.iter().enumerate() {
            let slot = 2 * k + j;
            let x = &mut self.x_cols[slot * nq..(slot + 1) * nq];
            x.copy_from_slice(&self.jb_rows[bj * nq..(bj + 1) * nq]);
            mass_solve(&self.chol, x);
        }
        let xb = |j: usize| (2 * k + j) * nq..(2 * k + j + 1) * nq;
        let jn = |c: usize| 2 * c + 1;
        let jt = |c: usize| 2 * c;
        let a_m = &mut self.lcp_a[..n * n];
        a_m.fill(0.0);
        for (a, &ca) in self.act.iter().enumerate() {
            let jn_a = &self.j_rows[jn(ca) * nq..(jn(ca) + 1) * nq];
            let jt_a = &self.j_rows[jt(ca) * nq..(jt(ca) + 1) * nq];
            for b in 0..k {
                let xn_b = &self.x_cols[b * nq..(b + 1) * nq];
                let xt_b = &self.x_cols[(k + b) * nq..(k + b + 1) * nq];
                let nn = dot(jn_a, xn_b);
                let nt = dot(jn_a, xt_b);
                let tn = dot(jt_a, xn_b);
                let tt = dot(jt_a, xt_b);
                // Row pn_a.
                a_m[a * n + b] = nn;
                a_m[a * n + k + b] = nt;
                a_m[a * n + 2 * k + b] = -nt;
                // Row beta+_a.
                a_m[(k + a) * n + b] = tn;
                a_m[(k + a) * n + k + b] = tt;
                a_m[(k + a) * n + 2 * k + b] = -tt;
                // Row beta-_a.
                a_m[(2 * k + a) * n + b] = -tn;
                a_m[(2 * k + a) * n + k + b] = -tt;
                a_m[(2 * k + a) * n + 2 * k + b] = tt;
            }
            for j in 0..m {
                let x_j = &self.x_cols[xb(j)];
                let n_b = dot(jn_a, x_j);
                let tb = dot(jt_a, x_j);
                a_m[a * n + kb + j] = n_b;
                a_m[a * n + kb + m + j] = -n_b;
                a_m[(k + a) * n + kb + j] = tb;
                a_m[(k + a) * n + kb + m + j] = -tb;
                a_m[(2 * k + a) * n + kb + j] = -tb;
                a_m[(2 * k + a) * n + kb + m + j] = tb;
            }
            a_m[(k + a) * n + 3 * k + a] = 1.0;
            a_m[(2 * k + a) * n + 3 * k + a] = 1.0;
            a_m[(3 * k + a) * n + a] = mu;
            a_m[(3 * k + a) * n + k + a] = -1.0;
            a_m[(3 * k + a) * n + 2 * k + a] = -1.0;

            let phi = self.phi[ca];
            let phi_eff = if phi >= 0.0 {
                phi
            } else {
                self.settings.penetration_recovery * phi
            };
            let vt = dot(jt_a, &self.v_free);
            self.lcp_b[a] = dot(jn_a, &self.v_free) + phi_eff / dt;
            self.lcp_b[k + a] = vt;
            self.lcp_b[2 * k + a] = -vt;
            self.lcp_b[3 * k + a] = 0.0;
        }
        for (j, &bj) in self.bact.iter().enumerate() {
            let jb_j = &self.jb_rows[bj * nq..(bj + 1) * nq];
            let (rp, rm, rg) = (kb + j, kb + m + j, kb + 2 * m + j);
            for b in 0..k {
                let bn = dot(jb_j, &self.x_cols[b * nq..(b + 1) * nq]);
                let bt = dot(jb_j, &self.x_cols[(k + b) * nq..(k + b + 1) * nq]);
                // Row b+_j, then b-_j.
                a_m[rp * n + b] = bn;
                a_m[rp * n + k + b] = bt;
                a_m[rp * n + 2 * k + b] = -bt;
                a_m[rm * n + b] = -bn;
                a_m[rm * n + k + b] = -bt;
                a_m[rm * n + 2 * k + b] = bt;
            }
            for i in 0..m {
                let bb = dot(jb_j, &self.x_cols[xb(i)]);
                a_m[rp * n + kb + i] = bb;
                a_m[rp * n + kb + m + i] = -bb;
                a_m[rm * n + kb + i] = -bb;
                a_m[rm * n + kb + m + i] = bb;
            }
            a_m[rp * n + rg] = 1.0;
            a_m[rm * n + rg] = 1.0;
            a_m[rg * n + rp] = -1.0;
            a_m[rg * n + rm] = -1.0;
            let vb = dot(jb_j, &self.v_free);
            self.lcp_b[rp] = vb;
            self.lcp_b[rm] = -vb;
            self.lcp_b[rg] = self.brake_c[bj] * dt;
        }

        let (max_pivots, tol, eps) = (
            self.settings.max_pivots,
            self.settings.lcp_tolerance,
            self.settings.lcp_regularization,
        );
        match self.lemke.solve_robust(
            &mut self.lcp_a[..n * n],
            &self.lcp_b[..n],
            &mut self.lcp_z[..n],
            max_pivots,
            tol,
            eps,
        ) {
            Ok(stats) => {
                info.lcp_pivots += stats.pivots;
                info.lcp_retries += stats.retries;
                info.regularized |= stats.regularized;
            }
            Err((failure, pivots)) => {
                return Err(SimError::Lcp {
                    time,
                    failure,
                    pivots: info.lcp_pivots + pivots,
                    size: n,
                });
            }
        }

        let z = &self.lcp_z[..n];
        for (a, &c) in self.act.iter().enumerate() {
            let pn = z[a];
            let lt = z[k + a] - z[2 * k + a];
            let xn = &self.x_cols[a * nq..(a + 1) * nq];
            let xt = &self.x_cols[(k + a) * nq..(k + a + 1) * nq];
            for ((v, &n_), &t_) in self.v_next.iter_mut().zip(xn).zip(xt) {
                *v += n_ * pn + t_ * lt;
            }
            info.forces[2 * c] = lt / dt;
            info.forces[2 * c + 1] = pn / dt;
            if pn > 0.0 {
                info.loaded |= 1 << c;
            }
        }
        for (j, &bj) in self.bact.iter().enumerate() {
            let lb = z[kb + j] - z[kb + m + j];
            for (v, &x) in self.v_next.iter_mut().zip(&self.x_cols[xb(j)]) {
                *v += x * lb;
            }
            info.brake_torques[bj] = lb / dt;
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn check_solution(a: &[f64], b: &[f64], z: &[f64]) -> f64 {
        lcp_residual(a, b, z)
    }

    #[test]
    fn lemke_solves_random_positive_definite_lcps() {
        let mut rng = SplitMix64::new(7);
        let mut lemke = Lemke::new(12);
        for trial in 0..200 {
            let n = 1 + trial % 12;
            // A = R R' + 0.1 I (a P-matrix: unique solution).
            let r: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| r[i * n + k] * r[j * n + k]).sum::<f64>()
                        + if i == j { 0.1 } else { 0.0 };
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut z = vec![0.0; n];
            let stats = lemke.solve(&a, &b, &mut z, 1000, 1e-9).unwrap();
            assert!(
                check_solution(&a, &b, &z) < 1e-12,
                "trial {trial}: residual {}",
                stats.residual
            );
        }
    }

    #[test]
    fn lemke_handles_degenerate_and_reports_rays() {
        let mut lemke = Lemke::new(4);
        // Degenerate: two identical rows, zero entries in b.
        let a = [1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let b = [-1.0, -1.0, 0.0];
        let mut z = [0.0; 3];
        lemke.solve(&a, &b, &mut z, 100, 1e-9).unwrap();
        assert!(lcp_residual(&a, &b, &z) < 1e-14);
        assert!((z[0] + z[1] - 1.0).abs() < 1e-14);
        // b >= 0: zero pivots.
        assert_eq!(
            lemke
                .solve(&a, &[1.0, 0.0, 2.0], &mut z, 100, 1e-9)
                .unwrap()
                .pivots,
            0
        );
        // Infeasible: w = -z - 1 >= 0 has no solution.
        assert_eq!(
            lemke.solve(&[-1.0], &[-1.0], &mut z[..1], 100, 1e-9),
            Err(LcpFailure::Ray)
        );
        // Too large.
        assert!(matches!(
            lemke.solve(&[0.0; 25], &[0.0; 5], &mut [0.0; 5], 100, 1e-9),
            Err(LcpFailure::Dimension { .. })
        ));
        assert_eq!(
            lemke.solve(&[f64::NAN], &[-1.0], &mut z[..1], 100, 1e-9),
            Err(LcpFailure::NonFinite)
        );
    }

    #[test]
    fn lemke_solves_a_stewart_trinkle_block() {
        // One contact, unit mass point, sliding at vt = 1 while pressed down:
        // pn = 1 (from vn = -1), friction saturates at mu pn against the slide.
        let mu = 0.3;
        // z = (pn, b+, b-, gamma); A = [[1,0,0,0],[0,1,-1,1],[0,-1,1,1],[mu,-1,-1,0]].
        let a = [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 1.0, 0.0, -1.0, 1.0, 1.0, mu, -1.0, -1.0, 0.0,
        ];
        let b = [-1.0, 1.0, -1.0, 0.0];
        let mut lemke = Lemke::new(4);
        let mut z = [0.0; 4];
        lemke.solve(&a, &b, &mut z, 100, 1e-12).unwrap();
        assert!((z[0] - 1.0).abs() < 1e-14);
        assert!(z[1].abs() < 1e-14 && (z[2] - mu).abs() < 1e-14);
        assert!(
            (z[3] - (1.0 - mu)).abs() < 1e-14,
            "gamma = remaining slide speed {}",
            z[3]
        );
        // Pressed harder: sticks (b- - b+ = 1 cancels vt, below mu pn = 1.5).
        let b = [-5.0, 1.0, -1.0, 0.0];
        lemke.solve(&a, &b, &mut z, 100, 1e-12).unwrap();
        assert!((z[2] - z[1] - 1.0).abs() < 1e-14 && z[3].abs() < 1e-14);
    }

    /// Recorded from a simulation: four contacts of one rigid planar body
    /// (rank-3 Jacobian), two touching, two 1 m away; sliding. With the
    /// tolerances 1e-11 / 1e-12 the tableau path ends on a ray.
    #[rustfmt::skip]
    const DEGENERATE_A: [f64; 256] = [
        1.4999975221540764, 1.4999999999938596, 0.5000024779959238, 0.5000000000061404,
        0.4999999999938595, -0.49999752200407616, -0.4999999999938595, 0.49999752200407616,
        -0.4999999999938595, 0.49999752200407616, 0.4999999999938595, -0.49999752200407616,
        0.0, 0.0, 0.0, 0.0,
        1.4999999999938596, 1.500002478145924, 0.5000000000061404, 0.4999975220040762,
        0.5000024779959238, -0.4999999999938595, -0.5000024779959238, 0.4999999999938595,
        -0.5000024779959238, 0.4999999999938595, 0.5000024779959238, -0.4999999999938595,
        0.0, 0.0, 0.0, 0.0,
        0.5000024779959238, 0.5000000000061404, 1.4999975221540764, 1.4999999999938596,
        -0.4999999999938595, 0.49999752200407616, 0.4999999999938595, -0.49999752200407616,
        0.4999999999938595, -0.49999752200407616, -0.4999999999938595, 0.49999752200407616,
        0.0, 0.0, 0.0, 0.0,
        0.5000000000061404, 0.4999975220040762, 1.4999999999938596, 1.500002478145924,
        -0.5000024779959238, 0.4999999999938595, 0.5000024779959238, -0.4999999999938595,
        0.5000024779959238, -0.4999999999938595, -0.5000024779959238, 0.4999999999938595,
        0.0, 0.0, 0.0, 0.0,
        0.4999999999938595, 0.5000024779959238, -0.4999999999938595, -0.5000024779959238,
        1.500002478145924, 0.5000000000061404, 0.4999975220040762, 1.4999999999938596,
        -1.5000024779959238, -0.5000000000061404, -0.4999975220040762, -1.4999999999938596,
        1.0, 0.0, 0.0, 0.0,
        -0.49999752200407616, -0.4999999999938595, 0.49999752200407616, 0.4999999999938595,
        0.5000000000061404, 1.4999975221540764, 1.4999999999938596, 0.5000024779959238,
        -0.5000000000061404, -1.4999975220040762, -1.4999999999938596, -0.5000024779959238,
        0.0, 1.0, 0.0, 0.0,
        -0.4999999999938595, -0.5000024779959238, 0.4999999999938595, 0.5000024779959238,
        0.4999975220040762, 1.4999999999938596, 1.500002478145924, 0.5000000000061404,
        -0.4999975220040762, -1.4999999999938596, -1.5000024779959238, -0.5000000000061404,
        0.0, 0.0, 1.0, 0.0,
        0.49999752200407616, 0.4999999999938595, -0.49999752200407616, -0.4999999999938595,
        1.4999999999938596, 0.5000024779959238, 0.5000000000061404, 1.4999975221540764,
        -1.4999999999938596, -0.5000024779959238, -0.5000000000061404, -1.4999975220040762,
        0.0, 0.0, 0.0, 1.0,
        -0.4999999999938595, -0.5000024779959238, 0.4999999999938595, 0.5000024779959238,
        -1.5000024779959238, -0.5000000000061404, -0.4999975220040762, -1.4999999999938596,
        1.500002478145924, 0.5000000000061404, 0.4999975220040762, 1.4999999999938596,
        1.0, 0.0, 0.0, 0.0,
        0.49999752200407616, 0.4999999999938595, -0.49999752200407616, -0.4999999999938595,
        -0.5000000000061404, -1.4999975220040762, -1.4999999999938596, -0.5000024779959238,
        0.5000000000061404, 1.4999975221540764, 1.4999999999938596, 0.5000024779959238,
        0.0, 1.0, 0.0, 0.0,
        0.4999999999938595, 0.5000024779959238, -0.4999999999938595, -0.5000024779959238,
        -0.4999975220040762, -1.4999999999938596, -1.5000024779959238, -0.5000000000061404,
        0.4999975220040762, 1.4999999999938596, 1.500002478145924, 0.5000000000061404,
        0.0, 0.0, 1.0, 0.0,
        -0.49999752200407616, -0.4999999999938595, 0.49999752200407616, 0.4999999999938595,
        -1.4999999999938596, -0.5000024779959238, -0.5000000000061404, -1.4999975220040762,
        1.4999999999938596, 0.5000024779959238, 0.5000000000061404, 1.4999975221540764,
        0.0, 0.0, 0.0, 1.0,
        0.1, 0.0, 0.0, 0.0,
        -1.0, 0.0, 0.0, 0.0,
        -1.0, 0.0, 0.0, 0.0,
        1.5000024779959237e-10, 0.0, 0.0, 0.0,
        0.0, 0.1, 0.0, 0.0,
        0.0, -1.0, 0.0, 0.0,
        0.0, -1.0, 0.0, 0.0,
        0.0, 1.5000024779959237e-10, 0.0, 0.0,
        0.0, 0.0, 0.1, 0.0,
        0.0, 0.0, -1.0, 0.0,
        0.0, 0.0, -1.0, 0.0,
        0.0, 0.0, 1.5000024779959237e-10, 0.0,
        0.0, 0.0, 0.0, 0.1,
        0.0, 0.0, 0.0, -1.0,
        0.0, 0.0, 0.0, -1.0,
        0.0, 0.0, 0.0, 1.5000024779959237e-10,
    ];
    const DEGENERATE_B: [f64; 16] = [
        -0.009845959200104783,
        999.9901540504976,
        999.9874795170023,
        -0.012520492695422209,
        0.12535147210201145,
        0.1201989426828499,
        0.12019892991490301,
        0.12535145933406455,
        -0.12535147210201145,
        -0.1201989426828499,
        -0.12019892991490301,
        -0.12535145933406455,
        0.0,
        0.0,
        0.0,
        0.0,
    ];

    #[test]
    fn lemke_solves_a_recorded_degenerate_lcp() {
        let mut lemke = Lemke::new(16);
        let mut a = DEGENERATE_A;
        let mut z = [0.0; 16];
        let stats = lemke
            .solve_robust(&mut a, &DEGENERATE_B, &mut z, 1000, 1e-8, 1e-10)
            .unwrap();
        assert!(stats.residual < 1e-12 && !stats.regularized, "{stats:?}");
        // The default path fails on it; another path succeeds.
        assert!(stats.retries >= 1, "{stats:?}");
        // Lemke in exact rational arithmetic (on the same data) gives these
        // normal impulses; the far contacts (rows 1, 2) carry nothing.
        let exact = [0.004813519364251433, 0.0, 0.0, 0.006369703268931771];
        for i in 0..4 {
            assert!(
                (z[i] - exact[i]).abs() < 1e-12,
                "pn[{i}]: {} vs {}",
                z[i],
                exact[i]
            );
        }
        assert!(z[1] == 0.0 && z[2] == 0.0);
    }

    #[test]
    fn covering_vectors_give_the_same_unique_solution() {
        let mut rng = SplitMix64::new(9);
        let mut lemke = Lemke::new(8);
        for trial in 0..100 {
            let n = 1 + trial % 8;
            let r: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| r[i * n + k] * r[j * n + k]).sum::<f64>()
                        + if i == j { 0.2 } else { 0.0 };
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let d: Vec<f64> = (0..n).map(|_| rng.uniform(0.5, 2.0)).collect();
            let (mut z1, mut z2) = (vec![0.0; n], vec![0.0; n]);
            lemke.solve(&a, &b, &mut z1, 1000, 1e-9).unwrap();
            lemke
                .solve_with_cover(&a, &b, &d, &mut z2, 1000, 1e-9)
                .unwrap();
            for i in 0..n {
                assert!((z1[i] - z2[i]).abs() < 1e-10, "trial {trial}");
            }
        }
        assert!(lemke
            .solve_with_cover(&[1.0], &[-1.0], &[0.0], &mut [0.0], 10, 1e-9)
            .is_err());
        assert!(matches!(
            lemke.solve(&[1.0, 0.0, 0.0, 1.0], &[-1.0, -1.0], &mut [0.0; 2], 1, 1e-9),
            Err(LcpFailure::PivotLimit { limit: 1 })
        ));
    }

    #[test]
    fn settings_are_validated() {
        assert!(SimSettings::default().validate().is_ok());
        assert!(SimSettings::default().dt(0.0).validate().is_err());
        assert!(SimSettings::default().dt(f64::NAN).validate().is_err());
        assert!(SimSettings::default()
            .penetration_recovery(1.5)
            .validate()
            .is_err());
        assert!(SimSettings::default()
            .contact_margin(f64::INFINITY)
            .validate()
            .is_ok());
        assert!(SimSettings::default().max_pivots(0).validate().is_err());
    }

}
