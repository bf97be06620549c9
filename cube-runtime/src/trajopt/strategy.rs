//! The solve strategy around the eps continuation ([`continuation::run`]):
//! the first relaxation on a coarse mesh, its refinement on N with its own
//! barrier oracle and iteration cap, and the fallbacks when nothing
//! converges. It reaches the problem through the [`Problem`] value the
//! transcription was built for, never by a name; its constants are the
//! settings' [`Strategy`](super::Strategy), each kept because the grid of
//! every model shows that it helps (README, "The solve strategy").

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use super::config::TrajoptConfig;
use super::continuation::{self, ProgressFn, SolveOutcome};
use super::{perturb, Problem, ProblemSpec, Transcription};
use crate::ipopt::config::DEFAULT_MAX_ITER;
use crate::ipopt::{ConfigValue, WarmStart};
use crate::params::ParamValues;
use crate::trajectory::Trajectory;

/// Solve the transcription from its guess, with the settings' strategy.
///
/// A freshly built transcription whose settings give `coarse_knots`
/// ([`Transcription::starts_coarse`]) first solves the first relaxation on
/// that coarse mesh, from its guess resampled. If a coarse stage converged,
/// the continuation on N starts from that solution interpolated, with the
/// strategy's refinement oracle and iteration cap; if no stage on N
/// converges from there (and `refinement_fallback`), or no coarse stage
/// converged, it starts from the guess on N. The outcome counts the coarse
/// stages' iterations and time, and lists them first (their `knots` says
/// which they are).
///
/// When no stage converges from the problem's own guess (no guess file) and
/// `shorter_guess_fallback`, the continuation runs once more from that guess
/// over a shorter duration, a quarter of the way from `t_min` to `t_guess`.
/// The stages of every run are reported.
///
/// A transcription built from a bare [`ProblemSpec`] (no [`Problem`]: the
/// contact-implicit MPC's horizon) has no coarse mesh or guess of its own
/// to go back to: it runs the continuation alone.
pub fn solve(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let strategy = t.config.strategy.clone();
    let (base, factor) = (strategy.mesh_base_knots as usize, strategy.mesh_factor as usize);
    let knots = t.config.knots;
    let fresh = t.starts_fresh() && t.problem.is_some();
    let refines = base > 0 && knots > base && fresh;
    if refines {
        if let Some(refined) = solve_by_mesh_refinement(t, base.max(knots / factor), true, cancel.clone(), progress.clone()) {
            return refined;
        }
    }
    let outcome = solve_on_this_mesh(t, cancel.clone(), progress.clone());
    let stopped = cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst));
    let coarser = knots / factor;
    if outcome.success || stopped || refines || !fresh || !strategy.mesh_fallback || coarser < super::config::MIN_COARSE_KNOTS {
        return outcome;
    }
    // Nothing converged on N: once more through a coarser mesh.
    match solve_by_mesh_refinement(t, coarser, false, cancel, progress) {
        Some(mut refined) => {
            refined.include_earlier(outcome);
            refined
        }
        None => outcome,
    }
}

/// Mesh refinement ([`Strategy::mesh_base_knots`](super::Strategy)): the
/// problem solved whole on `coarse_knots` intervals (by [`solve`], so
/// refined in turn), then its primal-dual solution interpolated to N
/// ([`Transcription::refine_from`]) and finished by the schedule's last
/// `mesh_stages` relaxations, warm-started. `None` when there is no problem
/// to build the coarse mesh from, or the coarse mesh found no solution; the
/// outcome on N otherwise, with the coarse solve's stages first. When the
/// stages on N fail and `then_this_mesh`, the solve on N alone follows (its
/// stages after those), as without refinement.
fn solve_by_mesh_refinement(
    t: &mut Transcription,
    coarse_knots: usize,
    then_this_mesh: bool,
    cancel: Option<Arc<AtomicBool>>,
    progress: Option<ProgressFn>,
) -> Option<SolveOutcome> {
    let strategy = &t.config.strategy;
    let (stages, strategy_multipliers) = (strategy.mesh_stages as usize, strategy.mesh_multipliers);
    let knots = t.config.knots;
    let problem = t.problem?;
    let mut cfg = t.config.clone();
    cfg.knots = coarse_knots;
    cfg.coarse_knots = super::config::default_coarse_knots(cfg.knots, cfg.objective, cfg.guess.is_some());
    let mut coarse = Transcription::for_problem(problem, &t.params, &cfg).ok()?;
    coarse.stage_faults = t.stage_faults.clone();
    let coarse_outcome = solve(&mut coarse, cancel.clone(), progress.clone());
    if cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst)) {
        // Stopped on the coarse mesh: its last iterate, on N, is the answer.
        t.set_guess(&coarse_outcome.trajectory.resample(knots));
        let mut stopped = continuation::stopped_before_start(t);
        stopped.include_earlier(coarse_outcome);
        return Some(stopped);
    }
    let point = coarse_outcome.point.as_ref().filter(|_| coarse_outcome.success)?;
    let own_guess = t.guess();
    let mut start = t.refine_from(&coarse, point);
    if !strategy_multipliers {
        start = WarmStart::primal(start.x);
    }
    let mut outcome = continuation::run_last(t, stages, start, cancel.clone(), progress.clone());
    let stopped = cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst));
    if !outcome.success && !stopped && then_this_mesh {
        t.set_guess(&own_guess);
        t.restore_coarse_start();
        let mut again = solve_on_this_mesh(t, cancel, progress);
        again.include_earlier(outcome);
        outcome = again;
    }
    outcome.include_earlier(coarse_outcome);
    Some(outcome)
}

/// The strategy on the transcription's own mesh: the coarse first
/// relaxation when its settings ask for one, the continuation on N, the
/// fallbacks.
fn solve_on_this_mesh(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    if !t.starts_coarse() {
        return solve_from_guess(t, cancel, progress);
    }
    let own_guess = t.guess();
    let coarse = coarse_solve(t, cancel.clone(), progress.clone());
    let refining = coarse.as_ref().is_some_and(|c| c.stages.iter().any(|s| s.converged));
    let mut outcome = if refining {
        let refined = solve_refinement(t, cancel.clone(), progress.clone());
        let stopped = cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst));
        if refined.stages.iter().any(|s| s.converged) || stopped || !t.config.strategy.refinement_fallback {
            refined
        } else {
            t.set_guess(&own_guess);
            let mut again = solve_from_guess(t, cancel, progress);
            again.include_earlier(refined);
            again
        }
    } else {
        solve_from_guess(t, cancel, progress)
    };
    if let Some(c) = coarse {
        outcome.include_earlier(c);
    }
    outcome
}

/// The continuation on N from the coarse solution (the transcription's
/// guess), with the strategy's barrier oracle and iteration cap (both only
/// when the problem's Ipopt settings do not choose the oracle).
fn solve_refinement(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let settings = t.config.ipopt.clone();
    let strategy = t.config.strategy.clone();
    if !settings.options.contains_key("mu_oracle") {
        t.config.ipopt.options.insert("mu_oracle".into(), ConfigValue::Text(strategy.refinement_mu_oracle.as_str().into()));
        if strategy.refinement_max_iter > 0 {
            let cap = settings.max_iter.unwrap_or(DEFAULT_MAX_ITER).min(strategy.refinement_max_iter);
            t.config.ipopt.max_iter = Some(cap);
        }
    }
    let outcome = continuation::run(t, cancel, progress);
    t.config.ipopt = settings;
    outcome
}

/// The first relaxation on the coarse mesh (None when it cannot be built);
/// its solution, interpolated, becomes the transcription's guess.
fn coarse_solve(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> Option<SolveOutcome> {
    let problem = t.problem?;
    let mut cfg = t.config.clone();
    cfg.knots = t.config.coarse_knots;
    cfg.coarse_knots = 0;
    cfg.eps = cfg.eps_start;
    cfg.eps_accept = cfg.eps_start;
    let spec = problem.spec(&t.params, &cfg).ok()?;
    let mut coarse = Transcription::build(&t.params, &cfg, spec, &t.guess().resample(cfg.knots)).ok()?;
    coarse.stage_faults = t.stage_faults.clone();
    let outcome = continuation::run(&mut coarse, cancel, progress);
    if outcome.stages.iter().any(|s| s.converged) {
        t.set_guess(&outcome.trajectory.resample(t.config.knots));
    }
    Some(outcome)
}

/// The continuation from the transcription's guess, and the fallback to a
/// shorter guess (see [`solve`]).
fn solve_from_guess(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    let first = continuation::run(t, cancel.clone(), progress.clone());
    let stopped = cancel.as_ref().is_some_and(|c| c.load(Ordering::SeqCst));
    if first.success || first.stages.iter().any(|s| s.converged) || stopped || t.config.guess.is_some() || !t.config.strategy.shorter_guess_fallback {
        return first;
    }
    let Some(problem) = t.problem else {
        return first;
    };
    let mut shorter = t.config.clone();
    shorter.t_guess = t.config.t_min + (t.config.t_guess - t.config.t_min) / 4.0;
    let Ok(guess) = configured_guess(problem, &t.params, &shorter, &t.spec) else {
        return first;
    };
    t.set_guess(&guess);
    let mut second = continuation::run(t, cancel, progress);
    second.include_earlier(first);
    second
}

/// The guess a run starts from: the settings' trajectory file (resampled to
/// N), else the problem's own guess; perturbed when the settings give a
/// seed.
pub fn configured_guess(problem: &dyn Problem, params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Result<Trajectory, String> {
    let mut guess = match &cfg.guess {
        Some(path) => {
            let text = crate::input::read_text(path, crate::input::MAX_TRAJECTORY_BYTES)?;
            let g = crate::trajectory::from_csv(params.model(), &text).map_err(|e| format!("{}: {e}", path.display()))?;
            g.resample(cfg.knots)
        }
        None => problem.guess(params, cfg, spec),
    };
    if let Some(seed) = cfg.perturbation_seed {
        guess = perturb(&guess, seed, cfg.perturbation_scale);
    }
    Ok(guess)
}
