//! A nonlinear contact-implicit MPC: at every control period, Ipopt solves a
//! short-horizon transcription of the full model (every contact's
//! complementarity, the friction cone, the input limits) from the measured
//! state, with a cost toward a target state, warm-started from the shifted
//! previous plan. Nothing is pinned: a contact may slide or lift if the
//! optimizer likes it. No offline trajectory is needed.
//!
//! The horizon's step is the control period, so shifting the previous plan
//! by one knot is the warm start. A solve that fails, or is stopped by its
//! wall-clock limit without a feasible point, falls back to the last
//! feasible plan (its next input), and is counted. Near the target the
//! controller hands over to `then` (e.g. the balance MPC) once the kept
//! coordinates and their rates are within tolerance, if one is given.

use std::time::Instant;

use super::{ControlOutput, Controller, NearTarget};
use crate::ipopt::{IpoptSettings, IpoptSolver, WarmStart};
use crate::params::ParamValues;
use crate::trajectory::Trajectory;
use crate::trajopt::{Friction, Objective, ProblemDefaults, ProblemSpec, RawConfig, TargetCost, Transcription};

/// The horizon of the contact-implicit MPC and how each of its solves is
/// made and accepted: what a model's problem definitions choose for it.
#[derive(Clone, Debug, PartialEq)]
pub struct HorizonSolve {
    /// Intervals of the horizon.
    pub horizon: usize,
    /// Control period = the horizon's step (s).
    pub dt: f64,
    /// The complementarity relaxation phi * ln <= eps of every solve.
    pub eps: f64,
    /// Iteration cap and wall-clock limit (s) of one solve (a late solve
    /// falls back).
    pub max_iter: usize,
    pub time_limit: f64,
    /// A solve stopped by its cap is still used if its constraint
    /// violation is below this.
    pub feasibility_tol: f64,
    /// Iteration cap of the first plan, made from the start state before
    /// the loop runs ([`ContactImplicitMpc::prepare`]): from rest the
    /// horizon problem needs a few hundred iterations, and a plan cut off
    /// early waits instead of tipping. 0: no first plan.
    pub first_max_iter: usize,
}

/// Settings of the contact-implicit MPC.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactImplicitSettings {
    pub solve: HorizonSolve,
    /// Per input `(lower, upper)` (a brake: `(0, 0)`).
    pub input_limits: Vec<(f64, f64)>,
    pub friction: Friction,
    /// Bound on every contact force component.
    pub f_max: f64,
    pub target: TargetCost,
    /// A contact the plans hold where it is measured (neither sliding nor
    /// lifting over the horizon); none: every contact is free.
    pub hold: Option<usize>,
}

/// One solve of the loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveRecord {
    /// The control time it was made at (s).
    pub t: f64,
    /// Its wall-clock time (s).
    pub seconds: f64,
    pub iterations: usize,
    /// It gave no feasible plan in time: the last plan's next input was applied.
    pub fallback: bool,
    /// It was stopped by its wall-clock limit.
    pub late: bool,
}

/// Statistics of the solves so far.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveStats {
    pub solves: usize,
    pub fallbacks: usize,
    pub iterations: usize,
    /// Every solve of the loop, in order.
    pub records: Vec<SolveRecord>,
    /// The first plan's, made before the loop ([`ContactImplicitMpc::prepare`]).
    pub first_plan_seconds: f64,
    pub first_plan_iterations: usize,
    /// The largest lift of the measured state onto the planner's contact
    /// (see `ContactImplicitMpc::control`), m.
    pub max_start_lift: f64,
}

impl SolveStats {
    /// The wall-clock times of the solves made before `t` (all: infinity).
    pub fn seconds_before(&self, t: f64) -> Vec<f64> {
        self.records.iter().filter(|r| r.t < t).map(|r| r.seconds).collect()
    }
}

pub struct ContactImplicitMpc {
    transcription: Transcription,
    projection: StartProjection,
    settings: ContactImplicitSettings,
    ipopt: IpoptSettings,
    /// The last feasible plan and the control step it was made at.
    plan: Option<(Trajectory, usize)>,
    step: usize,
    then: Option<(Box<dyn Controller + Send>, NearTarget)>,
    pub handover_time: Option<f64>,
    pub stats: SolveStats,
}

impl ContactImplicitMpc {
    /// The transcription of the model with `params`, its start fixed at
    /// `start` (replaced by the measured state at every step), the
    /// target's cost, nothing pinned.
    pub fn new(params: &ParamValues, settings: ContactImplicitSettings, start: &[f64]) -> Result<Self, String> {
        let model = params.model();
        let d = model.dims;
        if settings.solve.horizon < 2 || settings.solve.horizon > 500 {
            return Err(format!("invalid `horizon`: {} is outside the allowed range [2, 500]", settings.solve.horizon));
        }
        for (field, v, lo, hi) in [("dt", settings.solve.dt, 1e-4, 1.0), ("eps", settings.solve.eps, 1e-9, 1.0), ("time_limit", settings.solve.time_limit, 1e-3, 60.0)] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(format!("invalid `{field}`: {v} is outside the allowed range [{lo}, {hi}]"));
            }
        }
        if settings.input_limits.len() != d.nu || start.len() != d.nx {
            return Err(format!("the contact-implicit MPC needs {} input limits and a start of {} states", d.nu, d.nx));
        }
        let t = settings.solve.horizon as f64 * settings.solve.dt;
        let defaults = ProblemDefaults {
            objective: Objective::None,
            objectives: &[Objective::None],
            t_guess: Some(t),
            t_min: t,
            t_max: t,
            u_max: 1.0,
            knots: settings.solve.horizon,
            friction: settings.friction,
            f_max: settings.f_max,
        };
        let raw = RawConfig {
            model: Some(model.name.to_string()),
            problem: Some("contact-implicit-mpc".into()),
            eps: Some(settings.solve.eps),
            eps_start: Some(settings.solve.eps),
            eps_accept: Some(settings.solve.eps),
            // Each step solves its plan directly, with its target cost.
            coarse_knots: Some(0),
            params: params.to_map(),
            ..RawConfig::default()
        };
        let cfg = raw.resolve(model, &defaults).map_err(|e| e.to_string())?;
        let mut spec = ProblemSpec::free(model, 1.0);
        spec.input_bounds = settings.input_limits.clone();
        spec.start = start.iter().map(|&v| Some(v)).collect();
        spec.target = Some(settings.target.clone());
        spec.weight_on = None;
        if let Some(c) = settings.hold {
            spec.pins.push(crate::trajopt::Pin { contact: c, from: 0, to: settings.solve.horizon });
        }
        let guess = at_rest(params.model(), &settings, start);
        let transcription = Transcription::build(params, &cfg, spec, &guess).map_err(|e| e.to_string())?;
        let ipopt = cfg
            .ipopt
            .stage_settings(crate::ipopt::StageKind::Cold)
            .max_iter(settings.solve.max_iter)
            .mu_init(1e-2)
            .option("max_wall_time", settings.solve.time_limit);
        let projection = StartProjection::new(params)?;
        Ok(ContactImplicitMpc { transcription, projection, settings, ipopt, plan: None, step: 0, then: None, handover_time: None, stats: SolveStats::default() })
    }

    /// Make the first plan from `state` with the larger iteration cap
    /// [`HorizonSolve::first_max_iter`], before the loop starts: a robot at
    /// rest loses nothing while it plans, and the loop's solves then start
    /// from a converged plan. Returns whether a feasible plan was found (if
    /// not, the first step starts from rest as without this call).
    pub fn prepare(&mut self, state: &[f64]) -> bool {
        if self.settings.solve.first_max_iter == 0 {
            return false;
        }
        let start = Instant::now();
        let mut consistent = state.to_vec();
        self.projection.project(&mut consistent);
        self.fix_start(&consistent);
        let guess = self.shifted_guess(&consistent);
        self.transcription.set_guess(&guess);
        let warm = WarmStart::primal(self.transcription.nlp.guess().to_vec());
        let settings = self.ipopt.clone().max_iter(self.settings.solve.first_max_iter).option("max_wall_time", 60.0);
        let result = IpoptSolver::new(settings).solve(&mut self.transcription.nlp, Some(&warm));
        let ok = match result {
            Ok(r) => {
                self.stats.first_plan_iterations = r.iterations;
                let plan = self.transcription.trajectory(&r.x);
                let violation = self.transcription.constraint_violation(&plan).unwrap_or(f64::INFINITY);
                let ok = r.is_success() || violation <= self.settings.solve.feasibility_tol;
                if ok {
                    self.plan = Some((plan, self.step));
                }
                ok
            }
            Err(_) => false,
        };
        self.stats.first_plan_seconds = start.elapsed().as_secs_f64();
        ok
    }

    /// Fix the horizon's first state at `state`.
    fn fix_start(&mut self, state: &[f64]) {
        let s0 = self.transcription.layout.s[0];
        for (i, &v) in state.iter().enumerate() {
            self.transcription.nlp.set_variable_bounds(s0.index(i), v, v);
        }
    }

    /// Hand over to `then` near the target.
    pub fn then(mut self, then: Box<dyn Controller + Send>, near: NearTarget) -> Self {
        self.then = Some((then, near));
        self
    }

    /// The state the cost pulls toward.
    pub fn target(&self) -> &[f64] {
        &self.settings.target.state
    }

    /// The last feasible plan (the predicted horizon).
    pub fn plan(&self) -> Option<&Trajectory> {
        self.plan.as_ref().map(|(p, _)| p)
    }

    fn near_target(&self, state: &[f64]) -> bool {
        self.then.as_ref().is_some_and(|(_, near)| near.reached(state, &self.settings.target.state))
    }

    /// The warm start: the last plan shifted by the steps since it was made.
    fn shifted_guess(&self, state: &[f64]) -> Trajectory {
        match &self.plan {
            Some((p, made)) => {
                let shift = self.step - made;
                let n = p.knots();
                let at = |k: usize| (k + shift).min(n);
                let mut g = Trajectory {
                    h: p.h,
                    states: (0..=n).map(|k| p.states[at(k)].clone()).collect(),
                    inputs: (0..n).map(|k| p.inputs[at(k).min(n - 1)].clone()).collect(),
                    forces: (0..n).map(|k| p.forces[at(k).min(n - 1)].clone()).collect(),
                    slacks: p.slacks.iter().enumerate().map(|(k, _)| p.slacks[at(k).min(n - 1)].clone()).collect(),
                };
                g.states[0] = state.to_vec();
                g
            }
            None => at_rest(self.transcription.model(), &self.settings, state),
        }
    }
}

impl Controller for ContactImplicitMpc {
    fn name(&self) -> &str {
        "contact-implicit-mpc"
    }

    /// The horizon's step; after the handover, the controller's it handed over to.
    fn period(&self) -> f64 {
        match (&self.then, self.handover_time) {
            (Some((then, _)), Some(_)) => then.period(),
            _ => self.settings.solve.dt,
        }
    }

    fn control(&mut self, t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = Instant::now();
        if self.handover_time.is_none() && self.near_target(state) {
            self.handover_time = Some(t);
        }
        if self.handover_time.is_some() {
            let (then, _) = self.then.as_mut().expect("a handover needs a controller");
            let mut out = then.control(t, state, u);
            out.solve_seconds = start.elapsed().as_secs_f64();
            return out;
        }
        // The plan starts from the measured state moved onto the planner's
        // rigid contact (see StartProjection).
        let mut consistent = state.to_vec();
        let lift = self.projection.project(&mut consistent);
        self.stats.max_start_lift = self.stats.max_start_lift.max(lift);
        let state = &consistent[..];
        self.fix_start(state);
        let guess = self.shifted_guess(state);
        self.transcription.set_guess(&guess);
        let warm = WarmStart::primal(self.transcription.nlp.guess().to_vec());
        let mut solver = IpoptSolver::new(self.ipopt.clone());
        let result = solver.solve(&mut self.transcription.nlp, Some(&warm));
        self.stats.solves += 1;
        let iterations = result.as_ref().map_or(0, |r| r.iterations);
        let late = result.as_ref().is_ok_and(|r| matches!(r.status, crate::ipopt::ApplicationStatus::MaximumWallTimeExceeded | crate::ipopt::ApplicationStatus::MaximumCpuTimeExceeded));
        self.stats.iterations += iterations;
        let feasible = match &result {
            Ok(r) => {
                // Ipopt's own inf_pr is of its scaled problem: judge the
                // plan by its unscaled constraint violation.
                let plan = self.transcription.trajectory(&r.x);
                let violation = self.transcription.constraint_violation(&plan).unwrap_or(f64::INFINITY);
                r.is_success() || violation <= self.settings.solve.feasibility_tol
            }
            Err(_) => false,
        };
        let mut fallback = false;
        match result {
            Ok(r) if feasible => {
                let plan = self.transcription.trajectory(&r.x);
                u.copy_from_slice(&plan.inputs[0]);
                self.plan = Some((plan, self.step));
            }
            _ => {
                fallback = true;
                self.stats.fallbacks += 1;
                match &self.plan {
                    Some((p, made)) => u.copy_from_slice(&p.inputs[(self.step - made).min(p.knots() - 1)]),
                    None => u.fill(0.0),
                }
            }
        }
        self.step += 1;
        let seconds = start.elapsed().as_secs_f64();
        self.stats.records.push(SolveRecord { t, seconds, iterations, fallback, late });
        ControlOutput { solve_seconds: seconds, fallback, iterations, late }
    }
}

/// A plan at rest at `state` over the horizon, no input, no force: the
/// guess before any plan exists.
fn at_rest(model: &crate::model::ModelInfo, settings: &ContactImplicitSettings, state: &[f64]) -> Trajectory {
    let (d, n) = (model.dims, settings.solve.horizon);
    Trajectory {
        h: settings.solve.dt,
        states: vec![state.to_vec(); n + 1],
        inputs: vec![vec![0.0; d.nu]; n],
        forces: vec![vec![0.0; d.n_forces]; n],
        slacks: if settings.friction == Friction::Coulomb { vec![vec![0.0; d.n_slacks]; n] } else { vec![] },
    }
}

/// The measured state moved onto the planner's rigid contact. A plant with
/// compliant contact (a real one, or an engine such as MuJoCo) rests with
/// its contacts below the ground, by their load over their stiffness. The
/// plan cannot start there: it holds a contact where it is measured and
/// keeps every gap non-negative, so a held contact below the ground makes
/// the horizon problem infeasible by the penetration, and Ipopt returns a
/// point (within the feasibility tolerance) that never tips (measured on
/// the cube: 3.5e-7 m of penetration turns the first torque from -5.96 to
/// -0.71 N m). The coordinates are moved by the least M-weighted step that
/// closes the penetrating gaps, `dq = M^-1 Jn' (Jn M^-1 Jn')^-1 (-phi)`,
/// repeated for the gaps' curvature; velocities are kept. On a state that
/// penetrates nowhere (the exact-contact simulator's) it changes nothing.
struct StartProjection {
    params: Vec<f64>,
    nq: usize,
    nc: usize,
    gap: (crate::function::Evaluator, crate::sparsity::Sparsity),
    jac: (crate::function::Evaluator, crate::sparsity::Sparsity),
    mass: (crate::function::Evaluator, crate::sparsity::Sparsity),
}

impl StartProjection {
    fn new(params: &ParamValues) -> Result<Self, String> {
        let model = params.model();
        let ev = |role: &str| -> Result<_, String> {
            let spec = model.function(role).map_err(|e| e.to_string())?;
            Ok((crate::function::Evaluator::new(spec), spec.outputs[0].sparsity))
        };
        Ok(StartProjection { params: params.as_slice().to_vec(), nq: model.dims.nq, nc: model.dims.n_contacts, gap: ev("contact_gap")?, jac: ev("contact_jacobian")?, mass: ev("mass_matrix")? })
    }

    fn dense(ev: &mut (crate::function::Evaluator, crate::sparsity::Sparsity), inputs: &[&[f64]], out: &mut [f64]) -> bool {
        let mut nz = vec![0.0; ev.1.nnz()];
        ev.0.eval(inputs, &mut [&mut nz]).is_ok() && {
            ev.1.to_dense_column_major(&nz, out);
            out.iter().all(|x| x.is_finite())
        }
    }

    /// Move `state`'s coordinates out of the ground; returns how far the
    /// deepest contact was lifted (0 if none penetrated).
    fn project(&mut self, state: &mut [f64]) -> f64 {
        let (nq, nc) = (self.nq, self.nc);
        let mut phi = vec![0.0; nc];
        let mut j = vec![0.0; 2 * nc * nq];
        let mut m = vec![0.0; nq * nq];
        let mut deepest = 0.0f64;
        for round in 0..4 {
            let q = state[..nq].to_vec();
            if !Self::dense(&mut self.gap, &[&q, &self.params], &mut phi) {
                return deepest;
            }
            let pen: Vec<usize> = (0..nc).filter(|&c| phi[c] < 0.0).collect();
            if round == 0 {
                deepest = pen.iter().map(|&c| -phi[c]).fold(0.0, f64::max);
            }
            if pen.is_empty() || !Self::dense(&mut self.jac, &[&q, &self.params], &mut j) || !Self::dense(&mut self.mass, &[&q, &self.params], &mut m) {
                return deepest;
            }
            let mm = nalgebra::DMatrix::from_column_slice(nq, nq, &m);
            let Some(chol) = mm.cholesky() else { return deepest };
            let jn = nalgebra::DMatrix::from_fn(pen.len(), nq, |r, i| j[(2 * pen[r] + 1) + i * 2 * nc]);
            let minv_jnt = chol.solve(&jn.transpose());
            let g = &jn * &minv_jnt;
            let rhs = nalgebra::DVector::from_iterator(pen.len(), pen.iter().map(|&c| -phi[c]));
            // Contacts that rest on one face share a pose: their rows may be
            // dependent (a least-squares solve of the consistent system).
            let Ok(lambda) = g.svd(true, true).solve(&rhs, 1e-12) else { return deepest };
            let dq = minv_jnt * lambda;
            for i in 0..nq {
                state[i] += dq[i];
            }
        }
        deepest
    }
}
