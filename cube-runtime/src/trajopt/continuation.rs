//! The eps continuation of a [`Transcription`]: a sequence of Ipopt solves
//! at decreasing relaxations of the complementarity rows, warm-started from
//! one another, with a retry of a failed stage, inserted relaxations after
//! a failed retry, and the acceptance of an earlier converged stage
//! (`eps_accept`). Success is judged on residuals recomputed from the model.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use super::config::{FeasibilityStop, Objective};
use super::residuals::Residuals;
use super::{objective_value, Transcription};
use crate::ipopt::{ApplicationStatus, IpoptSolver, IterationInfo, LinearSolverProfile, OptionValue, StageKind, WarmStart};
use crate::trajectory::Trajectory;

/// One stage of the eps continuation.
#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    /// Intervals of the mesh the stage was solved on (fewer than the
    /// problem's for a coarse stage).
    pub knots: usize,
    #[serde(serialize_with = "crate::json::number")]
    pub eps: f64,
    pub status: String,
    pub iterations: usize,
    #[serde(serialize_with = "crate::json::number")]
    pub objective: f64,
    #[serde(serialize_with = "crate::json::number")]
    pub inf_pr: f64,
    #[serde(serialize_with = "crate::json::number")]
    pub seconds: f64,
    /// Stopped on primal feasibility (a problem without objective).
    pub stopped_on_feasibility: bool,
    /// A second attempt after a failure of this stage.
    pub retry: bool,
    /// A relaxation between the last converged one and one that failed,
    /// inserted by the continuation after that failure.
    pub inserted: bool,
    /// The stage ended on a point the continuation goes on from: Ipopt's
    /// success (acceptable level included) or the feasibility stop.
    pub converged: bool,
}

/// Progress of a running solve, for a display.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Intervals of the mesh being solved (fewer than the problem's on a
    /// coarse mesh).
    pub knots: usize,
    pub stage: usize,
    pub stages: usize,
    pub eps: f64,
    pub iteration: usize,
    pub objective: f64,
    /// Unscaled violation of the original constraints (what the
    /// feasibility stop judges).
    pub constraint_violation: f64,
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
    /// The KKT factorizations and back-solves of all stages.
    pub linear_solver: LinearSolverProfile,
    /// How a problem without objective was stopped.
    pub stopping_rule: &'static str,
    /// The returned stage's primal-dual point, Ipopt's (inside the bounds),
    /// for a refinement to start from; `None` when no stage converged.
    pub point: Option<WarmStart>,
}

pub const ACCEPT_TOL: f64 = 1e-6;

/// A stage about to be solved, as [`StageFaults`] sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct StageAttempt {
    pub knots: usize,
    pub eps: f64,
    /// The stage's place in this continuation (0: its first relaxation).
    pub stage: usize,
    pub retry: bool,
    pub inserted: bool,
    /// The attempt's iteration cap and Ipopt's barrier oracle (`None`:
    /// Ipopt's default).
    pub max_iter: usize,
    pub mu_oracle: Option<String>,
}

/// A deterministic failure for tests: given an attempt, the iteration at
/// which to stop it as failed (`None`: solve it normally). Which stage
/// Ipopt happens to fail on changes with the CPU and its BLAS kernels; a
/// test that needs the retry, an inserted relaxation or a fallback to run
/// makes the failure itself.
pub type StageFaults = Arc<dyn Fn(&StageAttempt) -> Option<usize> + Send + Sync>;

/// A progress display; called from inside Ipopt's intermediate callback.
pub type ProgressFn = Arc<dyn Fn(&Progress) + Send + Sync>;

/// A stage of the continuation that converged, kept to return to.
struct ConvergedStage {
    eps: f64,
    status: ApplicationStatus,
    warm: WarmStart,
    /// Ipopt's point before the projection into the bounds (see below).
    x_unprojected: Vec<f64>,
}

impl SolveOutcome {
    /// Count an earlier solve this one followed (a coarse mesh's, a first
    /// attempt's): its stages come first, its iterations and times add.
    pub fn include_earlier(&mut self, earlier: SolveOutcome) {
        let mut stages = earlier.stages;
        stages.append(&mut self.stages);
        self.stages = stages;
        self.iterations += earlier.iterations;
        self.solve_seconds += earlier.solve_seconds;
        self.ipopt_seconds += earlier.ipopt_seconds;
        self.eval_seconds += earlier.eval_seconds;
        self.linear_solver.add(&earlier.linear_solver);
    }
}

/// Run the eps continuation from the transcription's guess, on its own
/// mesh: the core of [`super::solve`], which adds the coarse mesh and the
/// fallbacks around it.
pub fn run(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let schedule = t.config.eps_schedule();
    run_schedule(t, &schedule, None, cancel, progress)
}

/// A solve stopped before it began on this mesh (its cancel token was set
/// during a coarser mesh's): the outcome at the transcription's guess.
pub fn stopped_before_start(t: &mut Transcription) -> SolveOutcome {
    let trajectory = t.trajectory(t.nlp.guess());
    let residuals = Residuals::compute(t, &trajectory).unwrap_or_else(|_| Residuals::not_computed());
    SolveOutcome {
        success: false,
        residuals,
        status: ApplicationStatus::UserRequestedStop,
        eps: f64::NAN,
        from_earlier_stage: false,
        objective: objective_value(&t.config, &trajectory),
        trajectory,
        stages: vec![],
        iterations: 0,
        solve_seconds: 0.0,
        ipopt_seconds: 0.0,
        eval_seconds: 0.0,
        linear_solver: LinearSolverProfile::default(),
        stopping_rule: "stopped",
        point: None,
    }
}

/// The last `stages` relaxations of the schedule (at least the final one),
/// warm-started from `start` (a coarser mesh's solution, interpolated:
/// [`Transcription::refine_from`]).
pub fn run_last(t: &mut Transcription, stages: usize, start: WarmStart, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let schedule = t.config.eps_schedule();
    let from = schedule.len().saturating_sub(stages.max(1));
    run_schedule(t, &schedule[from..], Some(start), cancel, progress)
}

fn run_schedule(
    t: &mut Transcription,
    schedule: &[f64],
    start: Option<WarmStart>,
    cancel: Option<Arc<AtomicBool>>,
    progress: Option<ProgressFn>,
) -> SolveOutcome {
    let cfg = t.config.clone();
    let feasibility = cfg.objective == Objective::None && cfg.feasibility_stop == FeasibilityStop::Primal;
    let viol_tol = cfg.ipopt.constraint_tolerance();
    let mut warm: Option<WarmStart> = start;
    let mut stages = vec![];
    let started = Instant::now();
    let (mut ipopt_s, mut eval_s, mut iters) = (0.0, 0.0, 0);
    let mut linear_solver = LinearSolverProfile::default();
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
            let fault = t.stage_faults.as_ref().and_then(|f| {
                f(&StageAttempt {
                    knots: cfg.knots,
                    eps,
                    stage,
                    retry,
                    inserted,
                    max_iter: settings.max_iter.unwrap_or(crate::ipopt::config::DEFAULT_MAX_ITER as usize),
                    mu_oracle: settings.options.iter().rev().find_map(|(n, v)| match v {
                        OptionValue::Str(s) if n == "mu_oracle" => Some(s.clone()),
                        _ => None,
                    }),
                })
            });
            let mut solver = IpoptSolver::new(settings);
            if let Some(c) = &cancel {
                solver.set_cancel_token(c.clone());
            }
            let stopped_flag = Arc::new(AtomicBool::new(false));
            let stopped_in_cb = stopped_flag.clone();
            let progress_cb = progress.clone();
            solver.set_intermediate_callback(Box::new(move |info: &IterationInfo| {
                if let Some(p) = &progress_cb {
                    p(&Progress { knots: cfg.knots, stage, stages: stages_n, eps, iteration: info.iter, objective: info.objective, constraint_violation: info.constr_viol });
                }
                // FORMULATION.md section 2: without an objective the multipliers
                // of degenerate complementarity rows may grow without bound, so
                // dual convergence is not required; primal feasibility is,
                // judged as Ipopt judges `constr_viol_tol`. Ipopt's inf_pr is
                // of its scaled internal formulation: where a bound (which
                // Ipopt relaxes by 1e-9) meets an equality that pins the same
                // value, it can stay at 2e-9 with the original constraints
                // met (the cube's swing-up: hundreds of iterations).
                if fault.is_some_and(|at| info.iter >= at) {
                    return false;
                }
                if feasibility && info.iter > 0 && info.constr_viol <= viol_tol {
                    stopped_in_cb.store(true, Ordering::Relaxed);
                    return false;
                }
                true
            }));
            let stage_start = Instant::now();
            let result = match solver.solve(&mut t.nlp, warm.as_ref()) {
                Ok(r) => r,
                Err(e) => {
                    stages.push(StageReport { knots: cfg.knots, eps, status: format!("error: {e}"), iterations: 0, objective: f64::NAN, inf_pr: f64::NAN, seconds: 0.0, stopped_on_feasibility: false, retry, inserted, converged: false });
                    break 'stages;
                }
            };
            drop(solver);
            let stopped = stopped_flag.load(Ordering::Relaxed);
            let ok = result.is_success() || (stopped && result.status == ApplicationStatus::UserRequestedStop);
            ipopt_s += result.ipopt_seconds;
            eval_s += result.eval_seconds;
            iters += result.iterations;
            linear_solver.add(&result.linear_solver);
            stages.push(StageReport {
                knots: cfg.knots,
                eps,
                status: result.status.to_string(),
                iterations: result.iterations,
                objective: result.objective,
                inf_pr: result.inf_pr,
                seconds: stage_start.elapsed().as_secs_f64(),
                stopped_on_feasibility: stopped,
                retry,
                inserted,
                converged: ok,
            });
            cancelled = result.cancelled;
            if ok {
                let w = result.warm_start();
                converged = Some(ConvergedStage { eps, status: result.status, warm: w.clone(), x_unprojected: result.x_unprojected.clone() });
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
            if retry || !cfg.strategy.retry {
                match &converged {
                    Some(c) if insertions < cfg.strategy.max_inserted_stages && c.eps > eps => {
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
        let residuals = Residuals::compute(t, &trajectory).unwrap_or_else(|_| Residuals::not_computed());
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
            linear_solver,
            stopping_rule: "not started",
            point: None,
        };
    };
    // Converged through the final relaxation: nothing left of the schedule.
    let finished = last_ok && pending.is_empty();
    let (status, eps, point, x_unprojected, from_earlier_stage) = match converged {
        Some(c) if !finished && !cancelled && c.eps <= cfg.eps_accept * (1.0 + 1e-9) => (c.status, c.eps, c.warm, c.x_unprojected, true),
        _ => (result.status, last_eps, result.warm_start(), result.x_unprojected.clone(), false),
    };
    let x = point.x.clone();
    let point = (from_earlier_stage || last_ok).then_some(point);
    let mut trajectory = t.trajectory(&x);
    let mut residuals = Residuals::compute(t, &trajectory).unwrap_or_else(|_| Residuals::not_computed());
    // The point inside the bounds is the answer when it passes. Moving a
    // variable that ended on a bound by Ipopt's relaxation (1e-8) can break a
    // sensitive row, e.g. a sliding velocity (q_next - q) / h times a large
    // friction force, while Ipopt's own point, at which it evaluated the
    // constraints, satisfies them (measured: the hopper's perturbed hops,
    // complementarity 3e-6 against 1e-7, with the leg on its travel bound).
    // Of the two points, the one whose worst residual exceeds the problem's
    // allowance by less answers, with its bound violation (at most 1e-8
    // relative) in the residuals.
    if x_unprojected != x {
        let own = t.trajectory(&x_unprojected);
        if let Ok(r) = Residuals::compute(t, &own) {
            if r.excess(&cfg, eps) < residuals.excess(&cfg, eps) {
                trajectory = own;
                residuals = r;
            }
        }
    }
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
        linear_solver,
        stopping_rule: if cfg.objective != Objective::None {
            "ipopt convergence"
        } else if feasibility {
            "primal feasibility (no objective)"
        } else {
            "ipopt convergence with 1e-6 effort regularization"
        },
        point,
    }
}

