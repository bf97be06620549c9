//! A time-stepping simulator with exact contact complementarity.
//!
//! (Over 800 lines for a reason: about 140 are the method's documentation
//! below, and the rest is one `Simulator` whose step, from the mass matrix
//! through the LCP to the committed state, reads as one algorithm. Its
//! settings, errors, step report and LCP solver are modules of their own.)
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

mod error;
mod lemke;
mod settings;
mod step_info;
pub use error::SimError;
pub use lemke::{lcp_residual, LcpFailure, LcpStats, Lemke, RobustLcpStats, PIVOT_TOL, TIE_TOL};
pub use settings::SimSettings;
pub use step_info::StepInfo;

use crate::function::{EvalError, Evaluator, FunctionSpec};
use crate::model::ModelInfo;
use nalgebra::{Cholesky, DMatrix, DVectorViewMut, Dyn};
use crate::sparsity::Sparsity;

/// Contacts a model may have: [`StepInfo`] carries its forces inline.
pub const MAX_CONTACTS: usize = 32;

/// Brakes a model may have: [`StepInfo`] carries their torques inline.
pub const MAX_BRAKES: usize = 4;

/// Lemke attempts per LCP before a step fails (see the module docs).
pub const LCP_ATTEMPTS: usize = 4;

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
