//! Contact-implicit trajectory optimization of the cube (FORMULATION.md,
//! sections 2 and 3): the transcription's layout, the swing-up and roll
//! problems, the eps continuation, and residuals recomputed from the model.

pub mod config;
pub mod grid;
pub mod output;
pub mod reference;

use std::collections::VecDeque;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, SQRT_2};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use cube_runtime::ipopt::{ApplicationStatus, IpoptSolver, IterationInfo, NlpProblem, StageKind, WarmStart};
use cube_runtime::nlp::{Arg, BuildError, ConstraintRows, Nlp, NlpBuilder, VarBlock};
use cube_runtime::rng::SplitMix64;
use cube_runtime::Evaluator;
use serde::Serialize;

use crate::model::{self, Params, MODEL_INFO, NQ, NX, N_CONTACTS, N_FORCES, N_SLACKS};
pub use config::{ConfigError, Friction, Integrator, Objective, Preset, ProblemKind, RawConfig, TrajoptConfig};

/// Where every knot's and interval's variables sit in the decision vector.
#[derive(Clone, Debug)]
pub struct Layout {
    pub knots: usize,
    pub s: Vec<VarBlock>,
    pub u: Vec<VarBlock>,
    pub lam: Vec<VarBlock>,
    pub slack: Vec<VarBlock>,
    pub h: usize,
}

impl Layout {
    pub fn q(&self, n: usize) -> Vec<usize> {
        (self.s[n].start..self.s[n].start + NQ).collect()
    }
}

/// A trajectory in the model's units: knots 0..=N, intervals 0..N.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub h: f64,
    pub states: Vec<[f64; NX]>,
    pub inputs: Vec<f64>,
    pub forces: Vec<[f64; N_FORCES]>,
    /// Maximal-dissipation slacks (Coulomb friction only).
    pub slacks: Vec<[f64; N_SLACKS]>,
}

impl Trajectory {
    pub fn knots(&self) -> usize {
        self.inputs.len()
    }

    pub fn duration(&self) -> f64 {
        self.h * self.knots() as f64
    }

    fn from_x(layout: &Layout, x: &[f64]) -> Self {
        let n = layout.knots;
        Trajectory {
            h: x[layout.h],
            states: (0..=n).map(|k| x[layout.s[k].range()].try_into().unwrap()).collect(),
            inputs: (0..n).map(|k| x[layout.u[k].start]).collect(),
            forces: (0..n).map(|k| x[layout.lam[k].range()].try_into().unwrap()).collect(),
            slacks: layout.slack.iter().map(|b| x[b.range()].try_into().unwrap()).collect(),
        }
    }

    fn write_x(&self, layout: &Layout, x: &mut [f64]) {
        x[layout.h] = self.h;
        for (k, s) in self.states.iter().enumerate() {
            x[layout.s[k].range()].copy_from_slice(s);
        }
        for k in 0..layout.knots {
            x[layout.u[k].start] = self.inputs[k];
            x[layout.lam[k].range()].copy_from_slice(&self.forces[k]);
        }
        for (k, b) in layout.slack.iter().enumerate() {
            let slack = self.slacks.get(k).copied().unwrap_or([0.0; N_SLACKS]);
            x[b.range()].copy_from_slice(&slack);
        }
    }
}

/// Boundary conditions of the benchmark problems.
struct Boundary {
    start: [Option<f64>; NX],
    end: [Option<f64>; NX],
    periodic_velocity: bool,
    max_height: Option<f64>,
}

fn boundary(kind: ProblemKind, p: &Params) -> Boundary {
    let a = p.L / 2.0;
    match kind {
        ProblemKind::SwingUp => Boundary {
            start: [0.0, a, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0].map(Some),
            end: [Some(-a), Some(a * SQRT_2), Some(FRAC_PI_4), None, Some(0.0), Some(0.0), Some(0.0), Some(0.0)],
            periodic_velocity: false,
            max_height: Some(a * SQRT_2),
        },
        ProblemKind::Roll => Boundary {
            // The wheel angle is fixed at the start only to remove a
            // meaningless degree of freedom.
            start: [Some(0.0), Some(a), Some(0.0), Some(0.0), None, None, None, None],
            end: [Some(-2.0 * a), Some(a), Some(FRAC_PI_2), None, None, None, None, None],
            periodic_velocity: true,
            max_height: None,
        },
    }
}

/// The NLP of one problem, with the rows an eps continuation moves.
pub struct Transcription {
    pub config: TrajoptConfig,
    pub params: Params,
    pub layout: Layout,
    pub nlp: Nlp,
    /// Rows bounded above by eps (complementarity products).
    complementarity_rows: Vec<usize>,
}

impl Transcription {
    pub fn build(config: &TrajoptConfig) -> Result<Self, BuildError> {
        let params = config.model_params().expect("validated config");
        let p = params.to_array().to_vec();
        let n = config.knots;
        let mut b = NlpBuilder::new(&MODEL_INFO);
        let s: Vec<VarBlock> = (0..=n).map(|_| b.add_variables(NX)).collect();
        let mut u = vec![];
        let mut lam = vec![];
        let mut slack = vec![];
        for _ in 0..n {
            u.push(b.add_variables(model::NU));
            lam.push(b.add_variables(N_FORCES));
            if config.friction == Friction::Coulomb {
                slack.push(b.add_variables(N_SLACKS));
            }
        }
        let h = b.add_variables(1).start;
        let layout = Layout { knots: n, s, u, lam, slack, h };

        // Variable bounds.
        b.set_bounds(h, config.t_min / n as f64, config.t_max / n as f64);
        for k in 0..n {
            b.set_bounds(layout.u[k].start, -config.u_max, config.u_max);
            for c in 0..N_CONTACTS {
                b.set_bounds(layout.lam[k].index(2 * c), -config.f_max, config.f_max);
                b.set_bounds(layout.lam[k].index(2 * c + 1), 0.0, config.f_max);
            }
            for &i in layout.slack.get(k).map(|s| s.indices()).unwrap_or_default().iter() {
                b.set_bounds(i, 0.0, f64::INFINITY);
            }
        }
        let bc = boundary(config.problem, &params);
        for i in 0..NX {
            if let Some(v) = bc.start[i] {
                b.fix(layout.s[0].index(i), v);
            }
            if let Some(v) = bc.end[i] {
                b.fix(layout.s[n].index(i), v);
            }
        }
        if let Some(ymax) = bc.max_height {
            for k in 0..=n {
                let i = layout.s[k].index(1);
                let (lo, hi) = b.bounds(i);
                b.set_bounds(i, lo, hi.min(ymax));
            }
        }

        // Dynamics, contact and friction of every interval.
        let defect = match config.integrator {
            Integrator::SemiImplicitEuler => "defect_sie",
            Integrator::ExplicitEuler => "defect_ee",
        };
        let inf = f64::INFINITY;
        let eps = config.eps_schedule()[0];
        let mut complementarity_rows = vec![];
        let push_rows = |rows: &ConstraintRows, range: std::ops::Range<usize>, out: &mut Vec<usize>| {
            out.extend(range.filter_map(|k| rows.rows[k]));
        };
        for k in 0..n {
            let sv = Arg::from(layout.s[k]);
            let sn = Arg::from(layout.s[k + 1]);
            let dt = config.defect_tol;
            b.add_constraint(
                defect,
                vec![sv, layout.u[k].into(), layout.lam[k].into(), Arg::Vars(vec![h]), sn, Arg::Const(p.clone())],
                &[-dt; NX],
                &[dt; NX],
            )?;
            let mut lo = vec![-config.pen_max; N_CONTACTS];
            lo.extend([-inf; N_CONTACTS]);
            let mut hi = vec![inf; N_CONTACTS];
            hi.extend([eps; N_CONTACTS]);
            let rows = b.add_constraint(
                "contact_normal",
                vec![Arg::Vars(layout.q(k + 1)), layout.lam[k].into(), Arg::Const(p.clone())],
                &lo,
                &hi,
            )?;
            push_rows(&rows, N_CONTACTS..2 * N_CONTACTS, &mut complementarity_rows);
            match config.friction {
                Friction::Cone => {
                    b.add_constraint("friction_cone", vec![layout.lam[k].into(), Arg::Const(p.clone())], &[0.0; 2 * N_CONTACTS], &[inf; 2 * N_CONTACTS])?;
                }
                Friction::Coulomb => {
                    let nc = N_CONTACTS;
                    let mut lo = vec![0.0; 4 * nc];
                    lo.extend(vec![-inf; 3 * nc]);
                    let mut hi = vec![0.0; nc];
                    hi.extend(vec![inf; 3 * nc]);
                    hi.extend(vec![eps; 3 * nc]);
                    let rows = b.add_constraint(
                        "coulomb",
                        vec![
                            Arg::Vars(layout.q(k)),
                            Arg::Vars(layout.q(k + 1)),
                            layout.lam[k].into(),
                            layout.slack[k].into(),
                            Arg::Vars(vec![h]),
                            Arg::Const(p.clone()),
                        ],
                        &lo,
                        &hi,
                    )?;
                    push_rows(&rows, 4 * nc..7 * nc, &mut complementarity_rows);
                }
            }
        }
        // Corner A held where it starts (both coordinates).
        let mut lo = vec![-inf; 2 * N_CONTACTS];
        let mut hi = vec![inf; 2 * N_CONTACTS];
        lo[0] = 0.0;
        lo[1] = 0.0;
        hi[0] = 0.0;
        hi[1] = 0.0;
        for k in 1..=n {
            b.add_constraint("contact_pin", vec![Arg::Vars(layout.q(k)), Arg::Vars(layout.q(0)), Arg::Const(p.clone())], &lo, &hi)?;
        }
        if bc.periodic_velocity {
            for i in NQ..NX {
                b.add_linear_constraint(vec![(layout.s[n].index(i), 1.0), (layout.s[0].index(i), -1.0)], 0.0, 0.0)?;
            }
        }

        // Objective.
        let effort = |b: &mut NlpBuilder, weight: f64| -> Result<(), BuildError> {
            for k in 0..n {
                b.add_cost("effort", vec![layout.u[k].into(), Arg::Vars(vec![h])], weight)?;
            }
            Ok(())
        };
        match config.objective {
            Objective::None => {
                if config.feasibility_stop == config::FeasibilityStop::Regularize {
                    effort(&mut b, 1e-6)?;
                }
            }
            Objective::Effort => effort(&mut b, 1.0)?,
            Objective::Time => b.add_linear_cost(h, n as f64),
            Objective::Speed => b.add_cost("inverse_duration", vec![Arg::Vars(vec![h]), Arg::Const(vec![n as f64])], -1.0)?,
        }

        let nlp = b.build()?;
        let mut t = Transcription { config: config.clone(), params, layout, nlp, complementarity_rows };
        let guess = naive_guess(config, &t.params);
        t.set_guess(&guess);
        Ok(t)
    }

    pub fn set_guess(&mut self, traj: &Trajectory) {
        let mut x = self.nlp.guess().to_vec();
        traj.write_x(&self.layout, &mut x);
        // Fixed variables keep their fixed values.
        let (lo, hi) = self.nlp.variable_bounds();
        for i in 0..x.len() {
            if lo[i] == hi[i] {
                x[i] = lo[i];
            }
        }
        self.nlp.set_guess(&x);
    }

    fn set_eps(&mut self, eps: f64) {
        for &r in &self.complementarity_rows {
            self.nlp.set_constraint_bounds(r, f64::NEG_INFINITY, eps);
        }
    }

    pub fn trajectory(&self, x: &[f64]) -> Trajectory {
        Trajectory::from_x(&self.layout, x)
    }
}

/// The naive guess: a straight line in q from start to end over `t_guess`,
/// with the velocities of that line, no torque, and the weight on corner A.
pub fn naive_guess(config: &TrajoptConfig, p: &Params) -> Trajectory {
    let n = config.knots;
    let bc = boundary(config.problem, p);
    let h = config.t_guess / n as f64;
    let mut q0 = [0.0; NQ];
    let mut q1 = [0.0; NQ];
    for i in 0..NQ {
        q0[i] = bc.start[i].unwrap_or(0.0);
        q1[i] = bc.end[i].unwrap_or(q0[i]);
    }
    let rate: Vec<f64> = (0..NQ).map(|i| (q1[i] - q0[i]) / config.t_guess).collect();
    let weight = (p.m_c + p.m_w) * p.g;
    let states = (0..=n)
        .map(|k| {
            let f = k as f64 / n as f64;
            let mut s = [0.0; NX];
            for i in 0..NQ {
                s[i] = q0[i] + f * (q1[i] - q0[i]);
                s[NQ + i] = rate[i];
            }
            // Ends at rest where the problem asks for it.
            for i in NQ..NX {
                if k == 0 {
                    if let Some(v) = bc.start[i] {
                        s[i] = v;
                    }
                }
                if k == n {
                    if let Some(v) = bc.end[i] {
                        s[i] = v;
                    }
                }
            }
            s
        })
        .collect();
    let mut force = [0.0; N_FORCES];
    force[1] = weight;
    Trajectory { h, states, inputs: vec![0.0; n], forces: vec![force; n], slacks: if config.friction == Friction::Coulomb { vec![[0.0; N_SLACKS]; n] } else { vec![] } }
}

/// A seeded perturbation of a guess: noise on the interior states, the
/// torques and the forces, and on the time step.
pub fn perturb(traj: &Trajectory, seed: u64, scale: f64) -> Trajectory {
    let mut rng = SplitMix64::new(seed);
    let mut t = traj.clone();
    let n = t.knots();
    for k in 1..n {
        for i in 0..NQ {
            t.states[k][i] += scale * 0.05 * rng.normal();
            t.states[k][NQ + i] += scale * 0.2 * rng.normal();
        }
    }
    for k in 0..n {
        t.inputs[k] += scale * 0.5 * rng.normal();
        for f in t.forces[k].iter_mut() {
            *f = (*f + scale * 0.5 * rng.normal()).max(0.0);
        }
    }
    t.h *= 1.0 + scale * 0.1 * rng.uniform(-1.0, 1.0);
    t
}

/// Residuals recomputed from the model functions at a trajectory.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Residuals {
    /// max |s_{n+1} - step(s_n, u_n, lam_n, h)|.
    pub defect: f64,
    /// max of phi * ln and of the maximal-dissipation products.
    pub complementarity: f64,
    /// max(|lt| - mu ln, 0), and the Coulomb sign rows' violations.
    pub friction: f64,
    /// max(-phi, 0) at every knot after the first.
    pub penetration: f64,
    /// Worst violation of a variable bound (limits and boundary conditions).
    pub bounds: f64,
    /// max |p_A(q_n) - p_A(q_0)|.
    pub pin: f64,
    /// max |v_N - v_0| (roll only, else 0).
    pub periodicity: f64,
}

impl Residuals {
    pub fn compute(t: &Transcription, traj: &Trajectory) -> Residuals {
        let p = t.params.to_array();
        let cfg = &t.config;
        let mut r = Residuals::default();
        let step_spec = match cfg.integrator {
            Integrator::SemiImplicitEuler => &model::step_sie::SPEC,
            Integrator::ExplicitEuler => &model::step_ee::SPEC,
        };
        let mut step = Evaluator::new(step_spec);
        let mut gap = model::ContactGap::new();
        let mut points = model::ContactPoints::new();
        let n = traj.knots();
        let q = |k: usize| -> [f64; NQ] { traj.states[k][..NQ].try_into().unwrap() };
        // Corner positions once per knot: the pin and the sliding velocities use them.
        let pts: Vec<[f64; 2 * N_CONTACTS]> = (0..=n)
            .map(|k| {
                let mut out = [0.0; 2 * N_CONTACTS];
                points.eval(&q(k), &p, &mut out).unwrap();
                out
            })
            .collect();
        let p0 = pts[0];
        for k in 0..n {
            let mut next = [0.0; NX];
            step.eval(&[&traj.states[k], &[traj.inputs[k]], &traj.forces[k], &[traj.h], &p], &mut [&mut next]).unwrap();
            for i in 0..NX {
                r.defect = r.defect.max((next[i] - traj.states[k + 1][i]).abs());
            }
            let mut phi = [0.0; N_CONTACTS];
            gap.eval(&q(k + 1), &p, &mut phi).unwrap();
            let lam = &traj.forces[k];
            for c in 0..N_CONTACTS {
                let (lt, ln) = (lam[2 * c], lam[2 * c + 1]);
                r.penetration = r.penetration.max(-phi[c]);
                r.complementarity = r.complementarity.max(phi[c] * ln);
                r.friction = r.friction.max(lt.abs() - t.params.mu * ln);
            }
            if let Some(sl) = traj.slacks.get(k) {
                let (prev, next_pts) = (&pts[k], &pts[k + 1]);
                for c in 0..N_CONTACTS {
                    let (lp, lm, gamma) = (sl[c], sl[N_CONTACTS + c], sl[2 * N_CONTACTS + c]);
                    let psi = (next_pts[2 * c] - prev[2 * c]) / traj.h;
                    let (plus, minus, cone) = (gamma + psi, gamma - psi, t.params.mu * lam[2 * c + 1] - lp - lm);
                    r.friction = r.friction.max((lam[2 * c] - (lp - lm)).abs()).max(-plus).max(-minus).max(-cone);
                    r.complementarity = r.complementarity.max(lp * plus).max(lm * minus).max(gamma * cone);
                }
            }
            let pk = &pts[k + 1];
            r.pin = r.pin.max((pk[0] - p0[0]).abs()).max((pk[1] - p0[1]).abs());
        }
        let mut x = t.nlp.guess().to_vec();
        traj.write_x(&t.layout, &mut x);
        r.bounds = t.nlp.bound_violation(&x);
        if boundary(cfg.problem, &t.params).periodic_velocity {
            for i in NQ..NX {
                r.periodicity = r.periodicity.max((traj.states[n][i] - traj.states[0][i]).abs());
            }
        }
        r
    }

    /// The strict acceptance test of the issue: every residual <= `tol`
    /// beyond what the problem allows, for a point solved at relaxation `eps`.
    pub fn accept(&self, cfg: &TrajoptConfig, eps: f64, tol: f64) -> bool {
        self.defect <= cfg.defect_tol + tol
            && self.complementarity <= eps.max(0.0) + tol
            && self.friction <= tol
            && self.penetration <= cfg.pen_max + tol
            && self.bounds <= tol
            && self.pin <= tol
            && self.periodicity <= tol
    }
}

/// One stage of the eps continuation.
#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    pub eps: f64,
    pub status: String,
    pub iterations: usize,
    pub objective: f64,
    pub inf_pr: f64,
    pub seconds: f64,
    /// Stopped on primal feasibility (a problem without objective).
    pub stopped_on_feasibility: bool,
    /// A second attempt after a failure of this stage.
    pub retry: bool,
    /// A relaxation between the last converged one and one that failed,
    /// inserted by the continuation after that failure.
    pub inserted: bool,
}

/// Progress of a running solve, for a display.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub stage: usize,
    pub stages: usize,
    pub eps: f64,
    pub iteration: usize,
    pub objective: f64,
    pub inf_pr: f64,
}

/// The outcome of a whole continuation.
#[derive(Clone, Debug)]
pub struct SolveOutcome {
    pub trajectory: Trajectory,
    pub residuals: Residuals,
    /// Residuals within 1e-6 of what the problem allows.
    pub success: bool,
    /// Ipopt's status of the stage whose point is returned.
    pub status: ApplicationStatus,
    /// The relaxation the returned point was solved at: `eps`, or at most
    /// `eps_accept` when the stages after that one failed.
    pub eps: f64,
    /// The returned point is an earlier converged stage's, not the last one's.
    pub from_earlier_stage: bool,
    pub stages: Vec<StageReport>,
    pub iterations: usize,
    pub objective: f64,
    pub solve_seconds: f64,
    pub ipopt_seconds: f64,
    pub eval_seconds: f64,
    /// How a problem without objective was stopped.
    pub stopping_rule: &'static str,
}

pub const ACCEPT_TOL: f64 = 1e-6;

/// How many relaxations the continuation may insert after failed stages in
/// one solve: each failure can cost two full `max_iter` runs.
pub const MAX_INSERTED_STAGES: usize = 2;

/// A progress display; called from inside Ipopt's intermediate callback.
pub type ProgressFn = Arc<dyn Fn(&Progress) + Send + Sync>;

/// A stage of the continuation that converged, kept to return to.
struct ConvergedStage {
    eps: f64,
    status: ApplicationStatus,
    warm: WarmStart,
}

/// Run the eps continuation from the transcription's guess.
pub fn solve(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let cfg = t.config.clone();
    let schedule = cfg.eps_schedule();
    let feasibility = cfg.objective == Objective::None && cfg.feasibility_stop == config::FeasibilityStop::Primal;
    let viol_tol = cfg.ipopt.constraint_tolerance();
    let mut warm: Option<WarmStart> = None;
    let mut stages = vec![];
    let started = Instant::now();
    let (mut ipopt_s, mut eval_s, mut iters) = (0.0, 0.0, 0);
    let mut last = None;
    // A stage that still fails after its retry sends the continuation back
    // to the last converged stage, with a relaxation halfway (geometrically)
    // to the failed one inserted before it: measured on the grid, a factor-10
    // step in eps can be too long near eps = 1e-6 (roll Coulomb N=200).
    let mut pending: VecDeque<(f64, bool)> = schedule.iter().map(|&e| (e, false)).collect();
    // The last converged stage. Its eps is the smallest converged so far: the
    // schedule decreases and an inserted eps lies between its neighbours.
    let mut converged: Option<ConvergedStage> = None;
    let mut cancelled = false;
    let mut insertions = 0;
    let mut stage = 0;
    'stages: while let Some((eps, inserted)) = pending.pop_front() {
        t.set_eps(eps);
        let stages_n = stage + 1 + pending.len();
        // A stage that fails (typically Restoration_Failed on a degenerate
        // complementarity point) is retried once from its own last iterate,
        // primal only, with the monotone barrier strategy: measured on the
        // grid, this rescues most such failures.
        for attempt in 0..2 {
            let retry = attempt == 1;
            let stage_kind = if retry {
                StageKind::Retry
            } else if warm.is_some() {
                StageKind::Warm
            } else {
                StageKind::Cold
            };
            let settings = cfg.ipopt.stage_settings(stage_kind);
            let mut solver = IpoptSolver::new(settings);
            if let Some(c) = &cancel {
                solver.set_cancel_token(c.clone());
            }
            let stopped_flag = Arc::new(AtomicBool::new(false));
            let stopped_in_cb = stopped_flag.clone();
            let progress_cb = progress.clone();
            solver.set_intermediate_callback(Box::new(move |info: &IterationInfo| {
                if let Some(p) = &progress_cb {
                    p(&Progress { stage, stages: stages_n, eps, iteration: info.iter, objective: info.objective, inf_pr: info.inf_pr });
                }
                // FORMULATION.md section 2: without an objective the multipliers
                // of degenerate complementarity rows may grow without bound, so
                // dual convergence is not required; primal feasibility is.
                if feasibility && info.iter > 0 && info.inf_pr <= viol_tol {
                    stopped_in_cb.store(true, Ordering::Relaxed);
                    return false;
                }
                true
            }));
            let stage_start = Instant::now();
            let result = match solver.solve(&mut t.nlp, warm.as_ref()) {
                Ok(r) => r,
                Err(e) => {
                    stages.push(StageReport { eps, status: format!("error: {e}"), iterations: 0, objective: f64::NAN, inf_pr: f64::NAN, seconds: 0.0, stopped_on_feasibility: false, retry, inserted });
                    break 'stages;
                }
            };
            drop(solver);
            let stopped = stopped_flag.load(Ordering::Relaxed);
            ipopt_s += result.ipopt_seconds;
            eval_s += result.eval_seconds;
            iters += result.iterations;
            stages.push(StageReport {
                eps,
                status: result.status.to_string(),
                iterations: result.iterations,
                objective: result.objective,
                inf_pr: result.inf_pr,
                seconds: stage_start.elapsed().as_secs_f64(),
                stopped_on_feasibility: stopped,
                retry,
                inserted,
            });
            let ok = result.is_success() || (stopped && result.status == ApplicationStatus::UserRequestedStop);
            cancelled = result.cancelled;
            if ok {
                let w = result.warm_start();
                converged = Some(ConvergedStage { eps, status: result.status, warm: w.clone() });
                warm = Some(w);
            } else if !retry {
                warm = Some(WarmStart::primal(result.x.clone()));
            }
            last = Some((result, ok, eps));
            if cancelled {
                break 'stages;
            }
            if ok {
                stage += 1;
                continue 'stages;
            }
            if retry {
                match &converged {
                    Some(c) if insertions < MAX_INSERTED_STAGES && c.eps > eps => {
                        insertions += 1;
                        pending.push_front((eps, false));
                        pending.push_front(((c.eps * eps).sqrt(), true));
                        warm = Some(c.warm.clone());
                        stage += 1;
                        continue 'stages;
                    }
                    _ => break 'stages,
                }
            }
        }
    }
    let Some((result, last_ok, last_eps)) = last else {
        // Ipopt refused the set-up (e.g. an invalid option) before any
        // iterate: report it as a failed solve at the guess.
        let trajectory = t.trajectory(t.nlp.guess());
        let residuals = Residuals::compute(t, &trajectory);
        return SolveOutcome {
            success: false,
            residuals,
            status: ApplicationStatus::InvalidOption,
            eps: f64::NAN,
            from_earlier_stage: false,
            objective: objective_value(&cfg, &trajectory),
            trajectory,
            stages,
            iterations: 0,
            solve_seconds: started.elapsed().as_secs_f64(),
            ipopt_seconds: 0.0,
            eval_seconds: 0.0,
            stopping_rule: "not started",
        };
    };
    // Converged through the final relaxation: nothing left of the schedule.
    let finished = last_ok && pending.is_empty();
    let (status, eps, x, from_earlier_stage) = match converged {
        Some(c) if !finished && !cancelled && c.eps <= cfg.eps_accept * (1.0 + 1e-9) => (c.status, c.eps, c.warm.x, true),
        _ => (result.status, last_eps, result.x, false),
    };
    let trajectory = t.trajectory(&x);
    let residuals = Residuals::compute(t, &trajectory);
    SolveOutcome {
        success: (finished || from_earlier_stage) && residuals.accept(&cfg, eps, ACCEPT_TOL),
        residuals,
        status,
        eps,
        from_earlier_stage,
        objective: objective_value(&cfg, &trajectory),
        trajectory,
        stages,
        iterations: iters,
        solve_seconds: started.elapsed().as_secs_f64(),
        ipopt_seconds: ipopt_s,
        eval_seconds: eval_s,
        stopping_rule: if cfg.objective != Objective::None {
            "ipopt convergence"
        } else if feasibility {
            "primal feasibility (no objective)"
        } else {
            "ipopt convergence with 1e-6 effort regularization"
        },
    }
}

/// The problem's own objective at a trajectory (effort, time, speed; 0 for none).
pub fn objective_value(cfg: &TrajoptConfig, traj: &Trajectory) -> f64 {
    match cfg.objective {
        Objective::None => 0.0,
        Objective::Effort => traj.inputs.iter().map(|u| traj.h * u * u).sum(),
        Objective::Time => traj.duration(),
        Objective::Speed => 1.0 / traj.duration(),
    }
}

/// Sum h u^2 of a trajectory.
pub fn effort(traj: &Trajectory) -> f64 {
    traj.inputs.iter().map(|u| traj.h * u * u).sum()
}

/// Evaluate the NLP's constraint vector at a trajectory (for diagnostics).
pub fn constraint_violation(t: &mut Transcription, traj: &Trajectory) -> f64 {
    let mut x = t.nlp.guess().to_vec();
    traj.write_x(&t.layout, &mut x);
    let mut g = vec![0.0; t.nlp.num_constraints()];
    t.nlp.constraints(&x, true, &mut g).expect("finite constraints");
    t.nlp.constraint_violation(&g)
}
