//! Controllers for the cube on corner A, and the closed loop on the
//! simulator (FORMULATION.md sections 3 and 4).
//!
//! The controllers only choose the motor torque; the simulator decides the
//! contact forces. Controllers:
//! - [`BalanceMpc`]: linear MPC on the model pinned at corner A (reduced to
//!   the cube's rotation and the wheel rate), with the pivot's friction cone
//!   and unilateral normal force as constraints on the predicted contact
//!   force, torque limits, a DARE terminal cost and a wheel-speed weight;
//!   Clarabel, condensed, set up once.
//! - [`Lqr`]: the same model and weights without constraints, saturated.
//! - [`PdBaseline`]: the paper's PD + QP (Kp = 50, Kd = 10, |u| <= 10).

pub mod closed_loop;
pub mod qp_bench;
pub mod runs;
pub mod swingup;

use std::f64::consts::{FRAC_PI_4, SQRT_2};

use cube_runtime::dense::{dare, discretize_zoh, Mat};
use cube_runtime::linearize::{linearize_pinned, PinnedLinearization};
use cube_runtime::mpc::{CondensedMpc, MpcCost, MpcSettings, MpcStep, SparseMpc, StageModel};

use crate::model::{Params, MODEL_INFO, NX};

/// What a controller returns each control period.
#[derive(Clone, Copy, Debug, Default)]
pub struct ControlOutput {
    pub u: f64,
    /// Time spent computing `u`.
    pub solve_seconds: f64,
    /// The optimizer failed or ran out of time; a safe torque was applied.
    pub fallback: bool,
}

pub trait Controller {
    fn name(&self) -> &str;
    /// Control period (the torque is held in between).
    fn period(&self) -> f64;
    fn control(&mut self, t: f64, state: &[f64; NX]) -> ControlOutput;
}

/// The upright equilibrium with corner A at the origin.
pub fn upright_q(p: &Params) -> [f64; 4] {
    [0.0, p.L / 2.0 * SQRT_2, FRAC_PI_4, 0.0]
}

/// A state at rest with corner A at the origin and the cube at `theta`.
pub fn on_corner_a(p: &Params, theta: f64) -> [f64; NX] {
    let a = p.L / 2.0;
    let (s, c) = theta.sin_cos();
    // centre = A - R(theta) (-a, -a)
    [a * c - a * s, a * s + a * c, theta, 0.0, 0.0, 0.0, 0.0, 0.0]
}

/// Settings of the balance controllers.
#[derive(Clone, Debug)]
pub struct BalanceSettings {
    pub horizon: usize,
    pub dt: f64,
    pub u_max: f64,
    /// Weights on (cube angle, cube rate, wheel rate) and on the torque.
    pub q_angle: f64,
    pub q_rate: f64,
    pub q_wheel_rate: f64,
    pub r_torque: f64,
    /// The friction cone the MPC enforces is `friction_margin * mu`.
    pub friction_margin: f64,
    /// Least normal force the MPC keeps on the pivot, as a fraction of m g.
    pub min_normal_fraction: f64,
    pub formulation: Formulation,
    /// Wall-clock limit of one QP solve, s; a late solve falls back to the
    /// saturated LQR. Embedders who need bit-reproducible torques on a
    /// loaded machine can raise it.
    pub qp_time_limit: f64,
}

/// How the balance QP is posed to Clarabel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// States kept as variables, dynamics as equality rows: banded KKT.
    Sparse,
    /// States eliminated: few variables, dense KKT.
    Condensed,
}

impl Default for BalanceSettings {
    fn default() -> Self {
        BalanceSettings {
            horizon: 30,
            dt: 0.02,
            u_max: 10.0,
            q_angle: 100.0,
            q_rate: 1.0,
            q_wheel_rate: 1.0,
            r_torque: 0.01,
            friction_margin: 0.7,
            min_normal_fraction: 0.2,
            formulation: Formulation::Sparse,
            qp_time_limit: 0.05,
        }
    }
}

/// The model pinned at A around the upright, reduced to (angle, rate, wheel rate).
pub struct BalanceModel {
    pub lin: PinnedLinearization,
    /// Inverse of the angle rows of the basis: (dtheta, dalpha) -> z.
    angle_map: [[f64; 2]; 2],
    /// Which reduced coordinate moves the cube (the other moves the wheel).
    angle_index: usize,
    pub a: Mat,
    pub b: Mat,
    /// Contact force (lt, ln) = force0 + force_x x + force_u u on the reduced state.
    pub force_x: Mat,
    pub force_u: Mat,
}

impl BalanceModel {
    pub fn new(p: &Params, dt: f64) -> Result<Self, String> {
        let q0 = upright_q(p);
        let lin = linearize_pinned(&MODEL_INFO, &p.to_array(), &q0, &[0.0], 0)?;
        // Reduced coordinates: find the one that moves theta and the one
        // that moves only alpha; the wheel angle itself does not enter the
        // dynamics and is dropped.
        let z = &lin.basis;
        let (angle, wheel) = if z[(2, 0)].abs() > z[(2, 1)].abs() { (0, 1) } else { (1, 0) };
        let r = z.cols;
        let keep = [angle, r + angle, r + wheel];
        let pick = |m: &Mat, rows: &[usize], cols: &[usize]| {
            let mut out = Mat::zeros(rows.len(), cols.len());
            for (i, &ri) in rows.iter().enumerate() {
                for (j, &cj) in cols.iter().enumerate() {
                    out[(i, j)] = m[(ri, cj)];
                }
            }
            out
        };
        if lin.a.block(0, 2 * r, wheel, wheel + 1).max_abs() > 1e-9 {
            return Err("the wheel angle unexpectedly enters the pinned dynamics".into());
        }
        let ac = pick(&lin.a, &keep, &keep);
        let bc = pick(&lin.b, &keep, &[0]);
        let (a, b) = discretize_zoh(&ac, &bc, dt);
        let force_x = pick(&lin.force_x, &[0, 1], &keep);
        let force_u = lin.force_u.clone();
        let zz = Mat::from_rows(&[&[z[(2, 0)], z[(2, 1)]], &[z[(3, 0)], z[(3, 1)]]]);
        let inv = zz.inverse().ok_or("the angles do not parametrize the pinned motion")?;
        let angle_map = [[inv[(0, 0)], inv[(0, 1)]], [inv[(1, 0)], inv[(1, 1)]]];
        Ok(BalanceModel { lin, angle_map, angle_index: angle, a, b, force_x, force_u })
    }

    /// Reduced (angle, rate, wheel rate) of a full state.
    ///
    /// Taken from the cube's and the wheel's angles and rates only, so the
    /// controller does not care where on the ground corner A sits: a
    /// pinned motion is `dq = Z z`, so `(dtheta, dalpha) = Z[2..4, :] z`.
    pub fn reduce(&self, state: &[f64; NX]) -> [f64; 3] {
        let m = &self.angle_map;
        let apply = |a: f64, b: f64| [m[0][0] * a + m[0][1] * b, m[1][0] * a + m[1][1] * b];
        let zq = apply(state[2] - self.lin.q0[2], 0.0);
        let zv = apply(state[6], state[7]);
        let angle = self.angle_index;
        [zq[angle], zv[angle], zv[1 - angle]]
    }
}

/// The pivot-force rows of an MPC stage, with the force affine in the
/// reduced state and the input, `lambda = f0 + fx x + fu u`: rows
/// `lt - mu ln`, `-lt - mu ln`, `-ln` (each bounded above by the stage's g).
/// Written in place, so time-varying stages need no allocation.
pub(crate) fn cone_rows(fx: &Mat, fu: &Mat, mu: f64, gx: &mut Mat, gu: &mut Mat) {
    for j in 0..fx.cols {
        gx[(0, j)] = fx[(0, j)] - mu * fx[(1, j)];
        gx[(1, j)] = -fx[(0, j)] - mu * fx[(1, j)];
        gx[(2, j)] = -fx[(1, j)];
    }
    for j in 0..fu.cols {
        gu[(0, j)] = fu[(0, j)] - mu * fu[(1, j)];
        gu[(1, j)] = -fu[(0, j)] - mu * fu[(1, j)];
        gu[(2, j)] = -fu[(1, j)];
    }
}

fn weights(s: &BalanceSettings) -> (Mat, Mat) {
    (Mat::diag(&[s.q_angle, s.q_rate, s.q_wheel_rate]), Mat::diag(&[s.r_torque]))
}

/// Linear MPC around the upright on corner A.
enum BalanceQp {
    Sparse(SparseMpc),
    Condensed(CondensedMpc),
}

impl BalanceQp {
    fn step(&mut self, x: &[f64]) -> Option<MpcStep> {
        match self {
            BalanceQp::Sparse(m) => m.step(x).ok(),
            BalanceQp::Condensed(m) => m.step(x).ok(),
        }
    }

    fn input(&self) -> f64 {
        match self {
            BalanceQp::Sparse(m) => m.input()[0],
            BalanceQp::Condensed(m) => m.input()[0],
        }
    }
}

pub struct BalanceMpc {
    model: BalanceModel,
    mpc: BalanceQp,
    stage: StageModel,
    cost: MpcCost,
    lqr_gain: Mat,
    settings: BalanceSettings,
    pub fallbacks: usize,
}

impl BalanceMpc {
    pub fn new(p: &Params, settings: BalanceSettings) -> Result<Self, String> {
        let model = BalanceModel::new(p, settings.dt)?;
        let (q, r) = weights(&settings);
        let (p_term, k) = dare(&model.a, &model.b, &q, &r).ok_or("Riccati iteration did not converge")?;
        let mu = p.mu * settings.friction_margin;
        let (f0, fx, fu) = (model.lin.force0, &model.force_x, &model.force_u);
        let mut gx = Mat::zeros(3, 3);
        let mut gu = Mat::zeros(3, 1);
        cone_rows(fx, fu, mu, &mut gx, &mut gu);
        let ln_min = settings.min_normal_fraction * f0[1];
        let g = vec![mu * f0[1] - f0[0], mu * f0[1] + f0[0], f0[1] - ln_min];
        let stage = StageModel { a: model.a.clone(), b: model.b.clone(), c: vec![0.0; 3], gx, gu, g };
        let mpc_settings = MpcSettings { horizon: settings.horizon, time_limit: settings.qp_time_limit, ..MpcSettings::default() };
        let cost = MpcCost { q, r, p: p_term };
        let (stage_kept, cost_kept) = (stage.clone(), cost.clone());
        let (lo, hi) = (vec![-settings.u_max], vec![settings.u_max]);
        let mpc = match settings.formulation {
            Formulation::Sparse => BalanceQp::Sparse(SparseMpc::new(stage, cost, lo, hi, &mpc_settings).map_err(|e| e.to_string())?),
            Formulation::Condensed => {
                BalanceQp::Condensed(CondensedMpc::new(vec![stage; settings.horizon], cost, lo, hi, &mpc_settings).map_err(|e| e.to_string())?)
            }
        };
        Ok(BalanceMpc { model, mpc, stage: stage_kept, cost: cost_kept, lqr_gain: k, settings, fallbacks: 0 })
    }

    pub fn model(&self) -> &BalanceModel {
        &self.model
    }

    /// The QP's stage model and cost (for other solvers, e.g. a benchmark).
    pub fn stage_and_cost(&self) -> (StageModel, MpcCost) {
        (self.stage.clone(), self.cost.clone())
    }
}

impl Controller for BalanceMpc {
    fn name(&self) -> &str {
        "mpc"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, _t: f64, state: &[f64; NX]) -> ControlOutput {
        let start = std::time::Instant::now();
        let x = self.model.reduce(state);
        let step = self.mpc.step(&x);
        let (u, fallback) = match step {
            Some(s) if s.solved => (self.mpc.input(), false),
            _ => {
                // Safe torque: the saturated LQR of the same model.
                self.fallbacks += 1;
                (saturated_lqr(&self.lqr_gain, &x, self.settings.u_max), true)
            }
        };
        ControlOutput { u, solve_seconds: start.elapsed().as_secs_f64(), fallback }
    }
}

fn saturated_lqr(k: &Mat, x: &[f64; 3], u_max: f64) -> f64 {
    let u = -(k[(0, 0)] * x[0] + k[(0, 1)] * x[1] + k[(0, 2)] * x[2]);
    u.clamp(-u_max, u_max)
}

/// The LQR baseline: the MPC's model and weights, no constraints, saturated.
pub struct Lqr {
    model: BalanceModel,
    gain: Mat,
    settings: BalanceSettings,
}

impl Lqr {
    pub fn new(p: &Params, settings: BalanceSettings) -> Result<Self, String> {
        let model = BalanceModel::new(p, settings.dt)?;
        let (q, r) = weights(&settings);
        let (_, gain) = dare(&model.a, &model.b, &q, &r).ok_or("Riccati iteration did not converge")?;
        Ok(Lqr { model, gain, settings })
    }
}

impl Controller for Lqr {
    fn name(&self) -> &str {
        "lqr"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, _t: f64, state: &[f64; NX]) -> ControlOutput {
        let start = std::time::Instant::now();
        let x = self.model.reduce(state);
        let u = saturated_lqr(&self.gain, &x, self.settings.u_max);
        ControlOutput { u, solve_seconds: start.elapsed().as_secs_f64(), fallback: false }
    }
}

/// The paper's PD + QP controller: `u = Kp (theta - theta_d) + Kd thetad`,
/// then the QP `min (u - u_pd)^2 s.t. |u| <= u_max`, whose solution is the
/// clamp. The sign makes the wheel's reaction torque restoring.
pub struct PdBaseline {
    pub kp: f64,
    pub kd: f64,
    pub theta_desired: f64,
    pub u_max: f64,
    pub dt: f64,
}

impl Default for PdBaseline {
    fn default() -> Self {
        PdBaseline { kp: 50.0, kd: 10.0, theta_desired: FRAC_PI_4, u_max: 10.0, dt: 0.02 }
    }
}

impl Controller for PdBaseline {
    fn name(&self) -> &str {
        "pd"
    }

    fn period(&self) -> f64 {
        self.dt
    }

    fn control(&mut self, _t: f64, state: &[f64; NX]) -> ControlOutput {
        let start = std::time::Instant::now();
        let u = (self.kp * (state[2] - self.theta_desired) + self.kd * state[6]).clamp(-self.u_max, self.u_max);
        ControlOutput { u, solve_seconds: start.elapsed().as_secs_f64(), fallback: false }
    }
}
