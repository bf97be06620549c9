//! Tracking a pinned reference trajectory (e.g. a trajectory-optimization
//! swing-up) with a time-varying linear MPC, then handing over to a
//! balance controller.
//!
//! Along the reference the contact stays pinned, so the model moves on its
//! independent coordinates ([`PinnedCoordinates`]). At every control period
//! of the reference the pinned dynamics ([`PinnedDynamics`], with the
//! `J-dot v` term) are linearized by central differences of that exact map
//! (the map itself comes from the generated functions; the differences only
//! schedule gains) and discretized; the MPC works on deviations from the
//! reference, with the contact's friction cone and a minimum normal force
//! on every stage.

use nalgebra::DMatrix;

use super::balance::cone_rows;
use super::lti::discretize_zoh;
use super::pinned::{PinnedCoordinates, PinnedDynamics};
use super::{ControlOutput, Controller};
use crate::mpc::{MpcCost, MpcSettings, SparseMpc, StageModel};
use crate::params::ParamValues;
use crate::trajectory::Trajectory;

/// Settings of a tracking MPC.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingSettings {
    pub horizon: usize,
    pub dt: f64,
    /// Per input: `(lower, upper)`.
    pub input_limits: Vec<(f64, f64)>,
    /// Weight per reduced state (kept positions, then rates), in physical units.
    pub state_weights: Vec<f64>,
    pub input_weights: Vec<f64>,
    /// The terminal weight is this times the state weight.
    pub terminal_factor: f64,
    pub friction_margin: f64,
    /// Hand over once the reference has ended and every kept position is
    /// within this of the balance controller's resting pose.
    pub handover_tolerance: f64,
    pub qp_time_limit: f64,
    /// Slack of each cone row, as a fraction of the reference's normal force:
    /// a reference that itself sits on the cone's edge must stay feasible.
    pub cone_slack: f64,
    /// Least normal force, as a fraction of the reference's.
    pub min_normal_fraction: f64,
}

/// One point of the reference, on the reduced state.
#[derive(Clone, Debug)]
struct RefPoint {
    x: Vec<f64>,
    u: Vec<f64>,
    force: [f64; 2],
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    fx: DMatrix<f64>,
    fu: DMatrix<f64>,
}

/// The reduced state's time derivative and the contact force at `(x, u)`.
fn reduced_rhs(dynamics: &mut PinnedDynamics, q_guess: &[f64], x: &[f64], u: &[f64], cyclic_values: &[f64]) -> Result<(Vec<f64>, [f64; 2]), String> {
    let coords = dynamics.coords().clone();
    let kept = coords.kept();
    let r = coords.independent.len();
    let nk = kept.len();
    // Independent positions: the kept ones from x, the cyclic ones as given.
    let mut cyc = cyclic_values.iter();
    let z: Vec<f64> = coords
        .independent
        .iter()
        .map(|i| match kept.iter().position(|k| k == i) {
            Some(j) => x[j],
            None => *cyc.next().expect("one value per cyclic coordinate"),
        })
        .collect();
    let zd = &x[nk..nk + r];
    let state = dynamics.full_state(q_guess, &z, zd)?;
    let acc = dynamics.accel(&state, u)?;
    let mut dx = Vec::with_capacity(nk + r);
    for k in &kept {
        dx.push(zd[coords.independent.iter().position(|i| i == k).expect("kept is independent")]);
    }
    dx.extend(acc.zdd);
    Ok((dx, acc.force))
}

/// Time-varying MPC along a pinned reference, then another controller.
pub struct TrackingMpc {
    /// One point per control period, `settings.dt` apart.
    reference: Vec<RefPoint>,
    /// Resting positions of the controller handed over to.
    target_q: Vec<f64>,
    mpc: SparseMpc,
    then: Box<dyn Controller + Send>,
    settings: TrackingSettings,
    mu: f64,
    stages: Vec<StageModel>,
    u_lo: Vec<f64>,
    u_hi: Vec<f64>,
    dx: Vec<f64>,
    /// Where the reduced state's entries are in the full state.
    state_idx: Vec<usize>,
    kept: Vec<usize>,
    pub handover_time: Option<f64>,
    pub fallbacks: usize,
    /// The model's brake inputs, left released (0).
    brakes: Vec<usize>,
}

impl TrackingMpc {
    /// `reference`: a trajectory with `coords.contact` held throughout;
    /// `then`: the controller after the handover, at rest at `target_q`.
    pub fn new(
        params: &ParamValues,
        coords: &PinnedCoordinates,
        reference: &Trajectory,
        settings: TrackingSettings,
        then: Box<dyn Controller + Send>,
        target_q: Vec<f64>,
    ) -> Result<Self, String> {
        let model = params.model();
        reference.check(model)?;
        let (nq, nu) = (model.dims.nq, model.dims.nu);
        let n_red = coords.reduced_len();
        if settings.state_weights.len() != n_red || settings.input_weights.len() != nu || settings.input_limits.len() != nu {
            return Err(format!("tracking settings need {n_red} state weights, {nu} input weights and limits"));
        }
        let c = coords.contact;
        let mut points = model.evaluator("contact_points").map_err(|e| e.to_string())?;
        let mut pts = vec![0.0; 2 * model.dims.n_contacts];
        points.eval(&[&reference.states[0][..nq], params.as_slice()], &mut [&mut pts]).map_err(|e| e.to_string())?;
        let mut dynamics = PinnedDynamics::new(params, coords, [pts[2 * c], pts[2 * c + 1]])?;
        let state_idx = coords.reduced_state_indices(nq);
        let cyclic = coords.cyclic.clone();
        // Resample the reference at the control period.
        let total = reference.duration();
        let n = (total / settings.dt).floor() as usize;
        let mut ref_points = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let t = k as f64 * settings.dt;
            let f = t / reference.h;
            let i = (f.floor() as usize).min(reference.knots() - 1);
            let w = (f - i as f64).clamp(0.0, 1.0);
            let (s0, s1) = (&reference.states[i], &reference.states[i + 1]);
            let s: Vec<f64> = s0.iter().zip(s1).map(|(a, b)| a + w * (b - a)).collect();
            let x: Vec<f64> = state_idx.iter().map(|&j| s[j]).collect();
            let u = reference.inputs[i].clone();
            let cyc: Vec<f64> = cyclic.iter().map(|&j| s[j]).collect();
            let q_guess = &s[..nq];
            let f = |dynamics: &mut PinnedDynamics, x: &[f64], u: &[f64]| reduced_rhs(dynamics, q_guess, x, u, &cyc);
            let (_, force) = f(&mut dynamics, &x, &u)?;
            let mut a = DMatrix::zeros(n_red, n_red);
            let mut fx = DMatrix::zeros(2, n_red);
            for j in 0..n_red {
                let h = 1e-6 * x[j].abs().max(1.0);
                let (mut xp, mut xm) = (x.clone(), x.clone());
                xp[j] += h;
                xm[j] -= h;
                let ((yp, fp), (ym, fm)) = (f(&mut dynamics, &xp, &u)?, f(&mut dynamics, &xm, &u)?);
                for i in 0..n_red {
                    a[(i, j)] = (yp[i] - ym[i]) / (2.0 * h);
                }
                for i in 0..2 {
                    fx[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
                }
            }
            let mut b = DMatrix::zeros(n_red, nu);
            let mut fu = DMatrix::zeros(2, nu);
            // Brakes stay released (see pinned::linearize_at_rest): zero columns.
            for j in (0..nu).filter(|&j| !model.is_brake(j)) {
                let h = 1e-6 * u[j].abs().max(1.0);
                let (mut up, mut um) = (u.clone(), u.clone());
                up[j] += h;
                um[j] -= h;
                let ((yp, fp), (ym, fm)) = (f(&mut dynamics, &x, &up)?, f(&mut dynamics, &x, &um)?);
                for i in 0..n_red {
                    b[(i, j)] = (yp[i] - ym[i]) / (2.0 * h);
                }
                for i in 0..2 {
                    fu[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
                }
            }
            let (a, b) = discretize_zoh(&a, &b, settings.dt);
            ref_points.push(RefPoint { x, u, force, a, b, fx, fu });
        }
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&settings.state_weights));
        let cost = MpcCost { p: &q * settings.terminal_factor, q, r: DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&settings.input_weights)) };
        let h = settings.horizon;
        let dummy = StageModel { a: DMatrix::identity(n_red, n_red), b: DMatrix::zeros(n_red, nu), c: vec![0.0; n_red], gx: DMatrix::zeros(3, n_red), gu: DMatrix::zeros(3, nu), g: vec![1.0; 3] };
        let lo: Vec<f64> = (0..h).flat_map(|_| settings.input_limits.iter().map(|l| l.0)).collect();
        let hi: Vec<f64> = (0..h).flat_map(|_| settings.input_limits.iter().map(|l| l.1)).collect();
        let qp_settings = MpcSettings { horizon: h, time_limit: settings.qp_time_limit, ..MpcSettings::default() };
        let mpc = SparseMpc::new_time_varying(&vec![dummy.clone(); h], cost, &lo, &hi, &qp_settings).map_err(|e| e.to_string())?;
        let mut me = TrackingMpc {
            reference: ref_points,
            target_q,
            mpc,
            then,
            mu: params.friction() * settings.friction_margin,
            stages: vec![dummy; h],
            u_lo: lo,
            u_hi: hi,
            dx: vec![0.0; n_red],
            state_idx: state_idx.clone(),
            kept: coords.kept(),
            settings,
            handover_time: None,
            fallbacks: 0,
            brakes: model.brakes.iter().map(|b| b.input).collect(),
        };
        me.fill_stages(0);
        Ok(me)
    }

    pub fn reference_duration(&self) -> f64 {
        (self.reference.len() - 1) as f64 * self.settings.dt
    }

    /// Stage models in deviation coordinates from reference index `k0` on.
    fn fill_stages(&mut self, k0: usize) {
        let last = self.reference.len() - 1;
        for (k, st) in self.stages.iter_mut().enumerate() {
            let r = &self.reference[(k0 + k).min(last)];
            let f0 = r.force;
            cone_rows(&r.fx, &r.fu, self.mu, &mut st.gx, &mut st.gu);
            let slack = self.settings.cone_slack * f0[1].abs();
            st.g[0] = (self.mu * f0[1] - f0[0]).max(0.0) + slack;
            st.g[1] = (self.mu * f0[1] + f0[0]).max(0.0) + slack;
            st.g[2] = self.settings.min_normal_fraction * f0[1];
            // Copies into the preallocated stages: no allocation per step.
            st.a.copy_from(&r.a);
            st.b.copy_from(&r.b);
        }
    }

    fn near_target(&self, state: &[f64]) -> bool {
        self.kept.iter().all(|&i| (state[i] - self.target_q[i]).abs() < self.settings.handover_tolerance)
    }
}

impl Controller for TrackingMpc {
    fn name(&self) -> &str {
        "tracking-mpc"
    }

    fn period(&self) -> f64 {
        self.settings.dt
    }

    fn control(&mut self, t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = std::time::Instant::now();
        if self.handover_time.is_none() && t >= self.reference_duration() - 1e-9 && self.near_target(state) {
            self.handover_time = Some(t);
        }
        if self.handover_time.is_some() {
            let mut out = self.then.control(t, state, u);
            out.solve_seconds = start.elapsed().as_secs_f64();
            self.fallbacks += out.fallback as usize;
            return out;
        }
        let last = self.reference.len() - 1;
        let k0 = ((t / self.settings.dt).round() as usize).min(last);
        self.fill_stages(k0);
        // Input bounds in deviation: u_ref + du within the limits.
        let nu = u.len();
        for k in 0..self.stages.len() {
            let uk = &self.reference[(k0 + k).min(last)].u;
            for j in 0..nu {
                self.u_lo[k * nu + j] = self.settings.input_limits[j].0 - uk[j];
                self.u_hi[k * nu + j] = self.settings.input_limits[j].1 - uk[j];
            }
        }
        let r = &self.reference[k0];
        for (k, &i) in self.state_idx.iter().enumerate() {
            self.dx[k] = state[i] - r.x[k];
        }
        let step = self.mpc.update_stages(&self.stages, &self.u_lo, &self.u_hi).ok().and_then(|_| self.mpc.step(&self.dx).ok());
        let solved = step.as_ref().is_some_and(|s| s.solved);
        let iterations = step.as_ref().map_or(0, |s| s.iterations as usize);
        let late = step.is_some_and(|s| s.status == clarabel::solver::SolverStatus::MaxTime);
        let r = &self.reference[k0];
        for j in 0..nu {
            let du = if solved { self.mpc.input()[j] } else { 0.0 };
            u[j] = (r.u[j] + du).clamp(self.settings.input_limits[j].0, self.settings.input_limits[j].1);
        }
        // Brakes stay released: the linearization has no column for them.
        for &j in &self.brakes {
            u[j] = 0.0;
        }
        if !solved {
            self.fallbacks += 1;
        }
        ControlOutput { solve_seconds: start.elapsed().as_secs_f64(), fallback: !solved, iterations, late }
    }
}
