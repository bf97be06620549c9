//! MPC swing-up: track a trajectory-optimization swing-up (computed under
//! the MPC's torque limit) with a time-varying linear MPC re-linearized
//! along the reference, then hand over to the balance MPC.
//!
//! While corner A is pinned the cube has two degrees of freedom, its angle
//! and the wheel's; the wheel angle never enters the dynamics, so the
//! controller works on x = (theta, thetad, alphad). The pinned dynamics come
//! from the generated M, tau, contact Jacobian and contact-velocity
//! Jacobian (for the J-dot v term) through the pinned KKT system; their
//! linearization along the reference is by central differences of that
//! exact map (the NLP's derivatives are exact; this one only schedules gains).

use cube_runtime::dense::{discretize_zoh, Mat};
use cube_runtime::linearize::dense_output;
use cube_runtime::mpc::{MpcCost, MpcSettings, SparseMpc, StageModel};
use cube_runtime::Evaluator;

use super::{BalanceMpc, BalanceSettings, ControlOutput, Controller};
use crate::model::{self, Params, NX};
use crate::trajopt::Trajectory;

/// The pinned cube's dynamics on (theta, thetad, alphad).
pub struct PinnedDynamics {
    p: [f64; model::N_PARAMS],
    a: f64,
    mass: Evaluator,
    tau: Evaluator,
    jac: Evaluator,
    vel_jac: Evaluator,
}

/// Accelerations and the pivot force (lt, ln).
#[derive(Clone, Copy, Debug)]
pub struct PinnedAccel {
    pub thetadd: f64,
    pub alphadd: f64,
    pub lt: f64,
    pub ln: f64,
}

impl PinnedDynamics {
    pub fn new(p: &Params) -> Self {
        PinnedDynamics {
            p: p.to_array(),
            a: p.L / 2.0,
            mass: Evaluator::new(&model::mass_matrix::SPEC),
            tau: Evaluator::new(&model::tau::SPEC),
            jac: Evaluator::new(&model::contact_jacobian::SPEC),
            vel_jac: Evaluator::new(&model::contact_velocities_jac::SPEC),
        }
    }

    /// Full state with corner A at the origin.
    pub fn full_state(&self, x: &[f64; 3]) -> [f64; NX] {
        let (th, thd, ald) = (x[0], x[1], x[2]);
        let (s, c) = th.sin_cos();
        let a = self.a;
        [a * c - a * s, a * s + a * c, th, 0.0, (-a * s - a * c) * thd, (a * c - a * s) * thd, thd, ald]
    }

    fn dense(ev: &mut Evaluator, inputs: &[&[f64]]) -> Mat {
        dense_output(ev, inputs).expect("generated function")
    }

    pub fn accel(&mut self, x: &[f64; 3], u: f64) -> PinnedAccel {
        let s = self.full_state(x);
        let (q, v) = (&s[..4], &s[4..]);
        let p = &self.p[..];
        let m = Self::dense(&mut self.mass, &[q, p]);
        let tau = Self::dense(&mut self.tau, &[q, v, &[u], p]);
        let j = Self::dense(&mut self.jac, &[q, p]).block(0, 2, 0, 4);
        // d(J v)/dq . v is the J-dot v term of the pinned acceleration.
        let jv = Self::dense(&mut self.vel_jac, &[q, v, p]).block(0, 2, 0, 4);
        let jdot_v = jv.mul_vec(v);
        let mut kkt = Mat::zeros(6, 6);
        kkt.set_block(0, 0, &m);
        kkt.set_block(0, 4, &j.transpose().scale(-1.0));
        kkt.set_block(4, 0, &j);
        let mut rhs = Mat::zeros(6, 1);
        for i in 0..4 {
            rhs[(i, 0)] = tau[(i, 0)];
        }
        rhs[(4, 0)] = -jdot_v[0];
        rhs[(5, 0)] = -jdot_v[1];
        let sol = kkt.solve(&rhs).expect("pinned KKT");
        PinnedAccel { thetadd: sol[(2, 0)], alphadd: sol[(3, 0)], lt: sol[(4, 0)], ln: sol[(5, 0)] }
    }

    /// Continuous (A, B) and force maps (2x3, 2x1) at (x, u), by central differences.
    pub fn linearize(&mut self, x: &[f64; 3], u: f64) -> (Mat, Mat, Mat, Mat) {
        let f = |me: &mut Self, x: &[f64; 3], u: f64| {
            let r = me.accel(x, u);
            [x[1], r.thetadd, r.alphadd, r.lt, r.ln]
        };
        let mut a = Mat::zeros(3, 3);
        let mut fx = Mat::zeros(2, 3);
        for j in 0..3 {
            let h = 1e-6 * x[j].abs().max(1.0);
            let (mut xp, mut xm) = (*x, *x);
            xp[j] += h;
            xm[j] -= h;
            let (yp, ym) = (f(self, &xp, u), f(self, &xm, u));
            for i in 0..3 {
                a[(i, j)] = (yp[i] - ym[i]) / (2.0 * h);
            }
            for i in 0..2 {
                fx[(i, j)] = (yp[3 + i] - ym[3 + i]) / (2.0 * h);
            }
        }
        let h = 1e-6 * u.abs().max(1.0);
        let (yp, ym) = (f(self, x, u + h), f(self, x, u - h));
        let b = Mat::from_rows(&[&[(yp[0] - ym[0]) / (2.0 * h)], &[(yp[1] - ym[1]) / (2.0 * h)], &[(yp[2] - ym[2]) / (2.0 * h)]]);
        let fu = Mat::from_rows(&[&[(yp[3] - ym[3]) / (2.0 * h)], &[(yp[4] - ym[4]) / (2.0 * h)]]);
        (a, b, fx, fu)
    }
}

/// One point of the reference, on the reduced coordinates.
#[derive(Clone, Debug)]
struct RefPoint {
    x: [f64; 3],
    u: f64,
    force: [f64; 2],
    a: Mat,
    b: Mat,
    fx: Mat,
    fu: Mat,
}

#[derive(Clone, Debug)]
pub struct SwingUpSettings {
    pub horizon: usize,
    pub dt: f64,
    pub u_max: f64,
    pub q: [f64; 3],
    pub r: f64,
    pub friction_margin: f64,
    /// Hand over to the balance MPC when |theta - pi/4| is below this
    /// and the reference has ended.
    pub handover_angle: f64,
}

impl Default for SwingUpSettings {
    fn default() -> Self {
        SwingUpSettings { horizon: 30, dt: 0.02, u_max: 10.0, q: [200.0, 5.0, 0.01], r: 0.01, friction_margin: 0.8, handover_angle: 0.05 }
    }
}

/// Time-varying MPC along a swing-up reference, then the balance MPC.
pub struct SwingUpMpc {
    reference: Vec<RefPoint>,
    ref_dt: f64,
    mpc: SparseMpc,
    balance: BalanceMpc,
    settings: SwingUpSettings,
    mu: f64,
    stages: Vec<StageModel>,
    u_lo: Vec<f64>,
    u_hi: Vec<f64>,
    pub handover_time: Option<f64>,
    pub fallbacks: usize,
}

impl SwingUpMpc {
    /// `reference`: a swing-up trajectory (e.g. from `trajopt`) with corner A at the origin.
    pub fn new(p: &Params, reference: &Trajectory, settings: SwingUpSettings, balance: BalanceSettings) -> Result<Self, String> {
        let mut dynamics = PinnedDynamics::new(p);
        // Resample the reference at the control period.
        let total = reference.duration();
        let n = (total / settings.dt).floor() as usize;
        let mut points = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let t = k as f64 * settings.dt;
            let f = t / reference.h;
            let i = (f.floor() as usize).min(reference.knots() - 1);
            let w = (f - i as f64).clamp(0.0, 1.0);
            let s0 = &reference.states[i];
            let s1 = &reference.states[i + 1];
            let lerp = |j: usize| s0[j] + w * (s1[j] - s0[j]);
            let x = [lerp(2), lerp(6), lerp(7)];
            let u = reference.inputs[i];
            let (ac, bc, fx, fu) = dynamics.linearize(&x, u);
            let (a, b) = discretize_zoh(&ac, &bc, settings.dt);
            let acc = dynamics.accel(&x, u);
            points.push(RefPoint { x, u, force: [acc.lt, acc.ln], a, b, fx, fu });
        }
        let cost = MpcCost { q: Mat::diag(&settings.q), r: Mat::diag(&[settings.r]), p: Mat::diag(&settings.q).scale(10.0) };
        let mu = p.mu * settings.friction_margin;
        let qp_settings = MpcSettings { horizon: settings.horizon, time_limit: balance.qp_time_limit, ..MpcSettings::default() };
        let mut me = SwingUpMpc {
            reference: points,
            ref_dt: settings.dt,
            mpc: SparseMpc::new_time_varying(
                &vec![Self::dummy_stage(); settings.horizon],
                cost,
                &vec![-settings.u_max; settings.horizon],
                &vec![settings.u_max; settings.horizon],
                &qp_settings,
            )
            .map_err(|e| e.to_string())?,
            balance: BalanceMpc::new(p, balance)?,
            mu,
            stages: vec![Self::dummy_stage(); settings.horizon],
            u_lo: vec![-settings.u_max; settings.horizon],
            u_hi: vec![settings.u_max; settings.horizon],
            settings,
            handover_time: None,
            fallbacks: 0,
        };
        me.fill_stages(0);
        Ok(me)
    }

    fn dummy_stage() -> StageModel {
        StageModel { a: Mat::identity(3), b: Mat::zeros(3, 1), c: vec![0.0; 3], gx: Mat::zeros(3, 3), gu: Mat::zeros(3, 1), g: vec![1.0; 3] }
    }

    pub fn reference_duration(&self) -> f64 {
        (self.reference.len() - 1) as f64 * self.ref_dt
    }

    /// Stage models in deviation coordinates from reference index `k0` on.
    fn fill_stages(&mut self, k0: usize) {
        let last = self.reference.len() - 1;
        for (k, st) in self.stages.iter_mut().enumerate() {
            let r = &self.reference[(k0 + k).min(last)];
            let (fx, fu, f0) = (&r.fx, &r.fu, r.force);
            let mu = self.mu;
            // lambda = f0 + fx dx + fu du: |lt| <= mu ln, ln >= 0.2 f0n.
            super::cone_rows(fx, fu, mu, &mut st.gx, &mut st.gu);
            // A reference that itself sits on the cone's edge must stay feasible.
            let slack = 0.05 * f0[1].abs();
            st.g[0] = (mu * f0[1] - f0[0]).max(0.0) + slack;
            st.g[1] = (mu * f0[1] + f0[0]).max(0.0) + slack;
            st.g[2] = 0.8 * f0[1];
            // Copies into the preallocated stages: no allocation per step.
            st.a.data.copy_from_slice(&r.a.data);
            st.b.data.copy_from_slice(&r.b.data);
        }
    }
}

impl Controller for SwingUpMpc {
    fn name(&self) -> &str {
        "swing-up-mpc"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, t: f64, state: &[f64; NX]) -> ControlOutput {
        let start = std::time::Instant::now();
        let near = (state[2] - std::f64::consts::FRAC_PI_4).abs() < self.settings.handover_angle;
        if self.handover_time.is_none() && t >= self.reference_duration() - 1e-9 && near {
            self.handover_time = Some(t);
        }
        if self.handover_time.is_some() {
            let mut out = self.balance.control(t, state);
            out.solve_seconds = start.elapsed().as_secs_f64();
            self.fallbacks += out.fallback as usize;
            return out;
        }
        let k0 = ((t / self.ref_dt).round() as usize).min(self.reference.len() - 1);
        self.fill_stages(k0);
        // Input bounds in deviation: u_ref + du within the limit.
        let last = self.reference.len() - 1;
        let u_ref = self.reference[k0].u;
        let horizon = self.stages.len();
        for k in 0..horizon {
            let uk = self.reference[(k0 + k).min(last)].u;
            self.u_lo[k] = -self.settings.u_max - uk;
            self.u_hi[k] = self.settings.u_max - uk;
        }
        let r = &self.reference[k0];
        let dx = [state[2] - r.x[0], state[6] - r.x[1], state[7] - r.x[2]];
        let solved = self
            .mpc
            .update_stages(&self.stages, &self.u_lo, &self.u_hi)
            .ok()
            .and_then(|_| self.mpc.step(&dx).ok())
            .filter(|s| s.solved)
            .is_some();
        let (u, fallback) = if solved {
            (u_ref + self.mpc.input()[0], false)
        } else {
            self.fallbacks += 1;
            (u_ref, true)
        };
        ControlOutput { u: u.clamp(-self.settings.u_max, self.settings.u_max), solve_seconds: start.elapsed().as_secs_f64(), fallback }
    }
}
