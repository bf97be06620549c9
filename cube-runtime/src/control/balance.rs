//! Balancing any model on one contact at rest: the linear MPC on the
//! pinned model (Clarabel) and its LQR, from a resting pose computed from
//! the model ([`crate::equilibrium::rest_on_contact`]).
//!
//! The model is linearized with the contact pinned ([`linearize_at_rest`]),
//! reduced to the pinned coordinates and discretized (zero-order hold).
//! The contact force is affine in the reduced state and the input, so the
//! friction cone (a margin times mu) and a minimum normal force are linear
//! constraints on every stage; the inputs are bounded; a DARE gives the
//! terminal cost. Clarabel is set up once; a step only updates the
//! right-hand side (sparse formulation) or the linear cost and the
//! right-hand side (condensed), without allocation. A failed or late solve
//! falls back to the saturated LQR of the same model and weights.

use std::fmt;

use nalgebra::DMatrix;

use super::lti::{dare, discretize_zoh};
use super::pinned::{linearize_at_rest, PinnedCoordinates, PinnedLinearization};
use super::{ControlOutput, Controller};
use crate::equilibrium::RestingPose;
use crate::model::ModelInfo;
use crate::mpc::{CondensedMpc, MpcCost, MpcSettings, SparseMpc, StageModel};
use crate::params::ParamValues;

/// How the balance QP is posed to Clarabel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// States kept as variables, dynamics as equality rows: banded KKT.
    Sparse,
    /// States eliminated: few variables, dense KKT.
    Condensed,
}

impl std::str::FromStr for Formulation {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "sparse" => Ok(Formulation::Sparse),
            "condensed" => Ok(Formulation::Condensed),
            _ => Err(format!("{s:?} is not one of sparse, condensed")),
        }
    }
}

/// Settings of the balance controllers.
#[derive(Clone, Debug, PartialEq)]
pub struct BalanceSettings {
    pub horizon: usize,
    /// Control period (s).
    pub dt: f64,
    /// Per input: `(lower, upper)`.
    pub input_limits: Vec<(f64, f64)>,
    /// Weight of each reduced state (by the reduced state's names, in
    /// physical units: rad, rad/s, m, m/s); the ones not given are 0.
    pub state_weights: Vec<(String, f64)>,
    /// Weight of each input's deviation from its resting value, by name.
    pub input_weights: Vec<(String, f64)>,
    /// The friction cone the MPC enforces is `friction_margin * mu`.
    pub friction_margin: f64,
    /// Least normal force the MPC keeps on the contact, as a fraction of
    /// the resting normal force.
    pub min_normal_fraction: f64,
    pub formulation: Formulation,
    /// Wall-clock limit of one QP solve, s; a late solve falls back to the
    /// saturated LQR. Embedders who need bit-reproducible inputs on a
    /// loaded machine can raise it.
    pub qp_time_limit: f64,
}

/// A setting out of its range, or a model that cannot be balanced this way.
#[derive(Clone, Debug, PartialEq)]
pub struct BalanceError(pub String);

impl fmt::Display for BalanceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for BalanceError {}

impl From<String> for BalanceError {
    fn from(s: String) -> Self {
        BalanceError(s)
    }
}

impl BalanceSettings {
    pub fn validate(&self, model: &ModelInfo, reduced_names: &[&str]) -> Result<(), BalanceError> {
        let bad = |field: &str, v: f64, range: &str| Err(BalanceError(format!("invalid `{field}`: {} is outside the allowed range {range}", crate::fmt_number(v))));
        if self.horizon == 0 || self.horizon > 500 {
            return Err(BalanceError(format!("invalid `horizon`: {} is outside the allowed range [1, 500]", self.horizon)));
        }
        if !(self.dt.is_finite() && self.dt > 0.0 && self.dt <= 1.0) {
            return bad("dt", self.dt, "(0, 1]");
        }
        if self.input_limits.len() != model.dims.nu || self.input_limits.iter().any(|&(lo, hi)| !(lo.is_finite() && hi.is_finite() && lo < hi)) {
            return Err(BalanceError(format!("invalid `input_limits`: one finite range lower < upper per input ({})", model.input_names.join(", "))));
        }
        for (name, w) in &self.state_weights {
            if !reduced_names.contains(&name.as_str()) {
                return Err(BalanceError(format!("invalid `state_weights.{name}`: not a state of the balance model (it has {})", reduced_names.join(", "))));
            }
            if !(w.is_finite() && *w >= 0.0 && *w <= 1e9) {
                return bad(&format!("state_weights.{name}"), *w, "[0, 1e9]");
            }
        }
        for (name, w) in &self.input_weights {
            if !model.input_names.contains(&name.as_str()) {
                return Err(BalanceError(format!("invalid `input_weights.{name}`: not an input (the model has {})", model.input_names.join(", "))));
            }
            if !(w.is_finite() && *w >= 1e-9 && *w <= 1e9) {
                return bad(&format!("input_weights.{name}"), *w, "[1e-9, 1e9]");
            }
        }
        if model.input_names.iter().any(|n| !self.input_weights.iter().any(|(w, _)| w == n)) {
            return Err(BalanceError(format!("invalid `input_weights`: give a positive weight for every input ({})", model.input_names.join(", "))));
        }
        if !(0.0..=1.0).contains(&self.friction_margin) {
            return bad("friction_margin", self.friction_margin, "[0, 1]");
        }
        if !(0.0..=1.0).contains(&self.min_normal_fraction) {
            return bad("min_normal_fraction", self.min_normal_fraction, "[0, 1]");
        }
        if !(self.qp_time_limit.is_finite() && self.qp_time_limit >= 1e-4 && self.qp_time_limit <= 10.0) {
            return bad("qp_time_limit", self.qp_time_limit, "[1e-4, 10]");
        }
        Ok(())
    }
}

/// The model pinned at its resting pose, reduced and discretized.
#[derive(Clone, Debug)]
pub struct BalanceModel {
    pub lin: PinnedLinearization,
    /// Names of the reduced state.
    pub names: Vec<&'static str>,
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Contact force `(lt, ln)` = `lin.rest.force + force_x x + force_u du`.
    pub force_x: DMatrix<f64>,
    pub force_u: DMatrix<f64>,
    /// The model's brake inputs: a linear controller leaves them released
    /// (exactly 0; their columns of `b` and `force_u` are zero).
    pub brakes: Vec<usize>,
}

impl BalanceModel {
    pub fn new(params: &ParamValues, coords: &PinnedCoordinates, rest: &RestingPose, dt: f64) -> Result<Self, String> {
        let lin = linearize_at_rest(params, coords, rest)?;
        let (a, b) = discretize_zoh(&lin.a, &lin.b, dt);
        let names = coords.reduced_names(params.model());
        let brakes = params.model().brakes.iter().map(|b| b.input).collect();
        Ok(BalanceModel { force_x: lin.force_x.clone(), force_u: lin.force_u.clone(), names, a, b, lin, brakes })
    }

    /// The reduced state of a full state (deviation from the resting pose). No allocation.
    pub fn reduce(&self, state: &[f64], out: &mut [f64]) {
        self.lin.coords.reduce(state, &self.lin.rest.q, out);
    }

    pub fn dim(&self) -> usize {
        self.names.len()
    }

    fn release_brakes(&self, u: &mut [f64]) {
        for &i in &self.brakes {
            u[i] = 0.0;
        }
    }
}

/// The rows `lt - mu ln`, `-lt - mu ln`, `-ln` of an MPC stage, for a force
/// affine in the reduced state and the input, `lambda = f0 + fx x + fu u`
/// (each bounded above by the stage's `g`). Written in place, so
/// time-varying stages need no allocation.
pub fn cone_rows(fx: &DMatrix<f64>, fu: &DMatrix<f64>, mu: f64, gx: &mut DMatrix<f64>, gu: &mut DMatrix<f64>) {
    for j in 0..fx.ncols() {
        gx[(0, j)] = fx[(0, j)] - mu * fx[(1, j)];
        gx[(1, j)] = -fx[(0, j)] - mu * fx[(1, j)];
        gx[(2, j)] = -fx[(1, j)];
    }
    for j in 0..fu.ncols() {
        gu[(0, j)] = fu[(0, j)] - mu * fu[(1, j)];
        gu[(1, j)] = -fu[(0, j)] - mu * fu[(1, j)];
        gu[(2, j)] = -fu[(1, j)];
    }
}

fn weights(model: &BalanceModel, settings: &BalanceSettings, input_names: &[&str]) -> (DMatrix<f64>, DMatrix<f64>) {
    let q = DMatrix::from_fn(model.dim(), model.dim(), |i, j| {
        if i == j {
            settings.state_weights.iter().find(|(n, _)| n == model.names[i]).map_or(0.0, |(_, w)| *w)
        } else {
            0.0
        }
    });
    let nu = input_names.len();
    let r = DMatrix::from_fn(nu, nu, |i, j| if i == j { settings.input_weights.iter().find(|(n, _)| n == input_names[i]).map_or(1.0, |(_, w)| *w) } else { 0.0 });
    (q, r)
}

enum BalanceQp {
    Sparse(SparseMpc),
    Condensed(CondensedMpc),
}

impl BalanceQp {
    /// Whether the QP was solved, Clarabel's iterations, and whether its
    /// time limit stopped it.
    fn solve(&mut self, x: &[f64]) -> (bool, usize, bool) {
        let step = match self {
            BalanceQp::Sparse(m) => m.step(x),
            BalanceQp::Condensed(m) => m.step(x),
        };
        step.map_or((false, 0, false), |s| (s.solved, s.iterations as usize, s.status == clarabel::solver::SolverStatus::MaxTime))
    }

    fn input(&self) -> &[f64] {
        match self {
            BalanceQp::Sparse(m) => m.input(),
            BalanceQp::Condensed(m) => m.input(),
        }
    }
}

/// `u = clamp(u0 - K x)` into `out`, no allocation.
fn saturated_lqr(k: &DMatrix<f64>, x: &[f64], u0: &[f64], limits: &[(f64, f64)], out: &mut [f64]) {
    for (i, o) in out.iter_mut().enumerate() {
        let du: f64 = (0..x.len()).map(|j| k[(i, j)] * x[j]).sum();
        *o = (u0[i] - du).clamp(limits[i].0, limits[i].1);
    }
}

/// Linear MPC around the resting pose.
pub struct BalanceMpc {
    model: BalanceModel,
    qp: BalanceQp,
    stage: StageModel,
    cost: MpcCost,
    lqr_gain: DMatrix<f64>,
    settings: BalanceSettings,
    x: Vec<f64>,
    pub fallbacks: usize,
}

impl BalanceMpc {
    pub fn new(params: &ParamValues, coords: &PinnedCoordinates, rest: &RestingPose, settings: BalanceSettings) -> Result<Self, BalanceError> {
        let model = params.model();
        let bm = BalanceModel::new(params, coords, rest, settings.dt)?;
        settings.validate(model, &bm.names)?;
        let (q, r) = weights(&bm, &settings, model.input_names);
        let (p_term, k) = dare(&bm.a, &bm.b, &q, &r).ok_or_else(|| BalanceError("the Riccati iteration did not converge (weights that leave an unstable mode free?)".into()))?;
        let mu = params.friction() * settings.friction_margin;
        let f0 = rest.force;
        let (n, nu) = (bm.dim(), model.dims.nu);
        let mut gx = DMatrix::zeros(3, n);
        let mut gu = DMatrix::zeros(3, nu);
        cone_rows(&bm.force_x, &bm.force_u, mu, &mut gx, &mut gu);
        let ln_min = settings.min_normal_fraction * f0[1];
        let g = vec![mu * f0[1] - f0[0], mu * f0[1] + f0[0], f0[1] - ln_min];
        let stage = StageModel { a: bm.a.clone(), b: bm.b.clone(), c: vec![0.0; n], gx, gu, g };
        let mpc_settings = MpcSettings { horizon: settings.horizon, time_limit: settings.qp_time_limit, ..MpcSettings::default() };
        let cost = MpcCost { q, r, p: p_term };
        // The QP's input is the deviation from the resting input.
        let lo: Vec<f64> = settings.input_limits.iter().zip(&rest.u).map(|((l, _), u0)| l - u0).collect();
        let hi: Vec<f64> = settings.input_limits.iter().zip(&rest.u).map(|((_, h), u0)| h - u0).collect();
        let e = |e: crate::mpc::MpcError| BalanceError(e.to_string());
        let qp = match settings.formulation {
            Formulation::Sparse => BalanceQp::Sparse(SparseMpc::new(stage.clone(), cost.clone(), lo, hi, &mpc_settings).map_err(e)?),
            Formulation::Condensed => BalanceQp::Condensed(CondensedMpc::new(vec![stage.clone(); settings.horizon], cost.clone(), lo, hi, &mpc_settings).map_err(e)?),
        };
        Ok(BalanceMpc { x: vec![0.0; n], model: bm, qp, stage, cost, lqr_gain: k, settings, fallbacks: 0 })
    }

    pub fn model(&self) -> &BalanceModel {
        &self.model
    }

    pub fn settings(&self) -> &BalanceSettings {
        &self.settings
    }

    /// The QP's stage model and cost (for other solvers, e.g. a benchmark).
    pub fn stage_and_cost(&self) -> (StageModel, MpcCost) {
        (self.stage.clone(), self.cost.clone())
    }

    /// The LQR gain of the same model and weights (`du = -K x`).
    pub fn lqr_gain(&self) -> &DMatrix<f64> {
        &self.lqr_gain
    }
}

impl Controller for BalanceMpc {
    fn name(&self) -> &str {
        "mpc"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, _t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = std::time::Instant::now();
        self.model.reduce(state, &mut self.x);
        let u0 = &self.model.lin.rest.u;
        let (solved, iterations, late) = self.qp.solve(&self.x);
        let fallback = if solved {
            for (o, (du, u0)) in u.iter_mut().zip(self.qp.input().iter().zip(u0)) {
                *o = u0 + du;
            }
            false
        } else {
            // Safe input: the saturated LQR of the same model.
            self.fallbacks += 1;
            saturated_lqr(&self.lqr_gain, &self.x, u0, &self.settings.input_limits, u);
            true
        };
        self.model.release_brakes(u);
        ControlOutput { solve_seconds: start.elapsed().as_secs_f64(), fallback, iterations, late }
    }
}

/// The LQR baseline: the MPC's model and weights, no constraints, saturated.
pub struct Lqr {
    model: BalanceModel,
    gain: DMatrix<f64>,
    settings: BalanceSettings,
    x: Vec<f64>,
}

impl Lqr {
    pub fn new(params: &ParamValues, coords: &PinnedCoordinates, rest: &RestingPose, settings: BalanceSettings) -> Result<Self, BalanceError> {
        let model = params.model();
        let bm = BalanceModel::new(params, coords, rest, settings.dt)?;
        settings.validate(model, &bm.names)?;
        let (q, r) = weights(&bm, &settings, model.input_names);
        let (_, gain) = dare(&bm.a, &bm.b, &q, &r).ok_or_else(|| BalanceError("the Riccati iteration did not converge".into()))?;
        Ok(Lqr { x: vec![0.0; bm.dim()], model: bm, gain, settings })
    }

    pub fn gain(&self) -> &DMatrix<f64> {
        &self.gain
    }
}

impl Controller for Lqr {
    fn name(&self) -> &str {
        "lqr"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, _t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = std::time::Instant::now();
        self.model.reduce(state, &mut self.x);
        saturated_lqr(&self.gain, &self.x, &self.model.lin.rest.u, &self.settings.input_limits, u);
        self.model.release_brakes(u);
        ControlOutput { solve_seconds: start.elapsed().as_secs_f64(), ..ControlOutput::default() }
    }
}
