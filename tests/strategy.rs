//! The solve strategy's mechanisms, each made to run by a deterministic
//! failure ([`StageFaults`]) rather than by hoping that Ipopt fails a
//! particular stage: which stage fails, if any, changes with the CPU and its
//! BLAS kernels. Every test judges the answer on residuals recomputed from
//! the model, whichever path the solve then took.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use inertia_cube::trajopt::{self, Friction, Preset, RawConfig, Residuals, StageAttempt, StageReport, Strategy, TrajoptConfig};

fn config(problem: &str, knots: usize) -> TrajoptConfig {
    trajopt::resolve(RawConfig { problem: Some(problem.into()), preset: Some(Preset::Strict), knots: Some(knots), friction: Some(Friction::Cone), ..RawConfig::default() })
        .unwrap()
}

/// Solve `cfg` from its own guess (the coarse mesh where the settings have
/// one), failing the attempts `fail` picks at their first iteration.
fn solve_with_faults(cfg: &TrajoptConfig, fail: impl Fn(&StageAttempt) -> bool + Send + Sync + 'static) -> (trajopt::Transcription, trajopt::SolveOutcome) {
    let mut t = trajopt::build(cfg).unwrap();
    t.stage_faults = Some(Arc::new(move |a: &StageAttempt| fail(a).then_some(0)));
    let out = trajopt::solve(&mut t, None, None);
    (t, out)
}

fn assert_strict(t: &trajopt::Transcription, out: &trajopt::SolveOutcome) {
    assert!(out.success, "{} {:?}", out.status, out.stages);
    let r = Residuals::compute(t, &out.trajectory).unwrap();
    for (name, v) in [("defect", r.defect), ("complementarity", r.complementarity), ("friction", r.friction), ("penetration", r.penetration), ("bounds", r.bounds), ("pin", r.pin), ("periodicity", r.periodicity)] {
        assert!(v <= 1e-6, "{name} residual {v:e}: {:?}", out.stages);
    }
    let last = out.trajectory.states.last().unwrap();
    for (i, end) in t.spec.end.iter().enumerate() {
        if let Some(v) = end {
            assert!((last[i] - v).abs() < 1e-9, "state {i} ends at {} instead of {v}", last[i]);
        }
    }
}

/// The stage the fault stopped: failed at once, by the user's request.
fn is_injected(s: &StageReport) -> bool {
    !s.converged && s.iterations == 0 && s.status == "User_Requested_Stop"
}

/// The first attempt, then the retry, of the relaxation at `eps` (`nth`
/// time it is attempted), by a counter shared with the test.
fn nth_attempt_at(eps: f64, counter: Arc<AtomicUsize>, fail_first: usize) -> impl Fn(&StageAttempt) -> bool + Send + Sync {
    move |a| a.eps == eps && !a.inserted && counter.fetch_add(1, Ordering::SeqCst) < fail_first
}

#[test]
fn a_failed_stage_is_retried_from_its_last_iterate() {
    let cfg = config("roll", 30);
    let (t, out) = solve_with_faults(&cfg, nth_attempt_at(cfg.eps, Arc::new(AtomicUsize::new(0)), 1));
    assert_strict(&t, &out);
    let failed = out.stages.iter().position(is_injected).expect("the fault stopped a stage");
    let retry = &out.stages[failed + 1];
    assert!(retry.retry && retry.eps == cfg.eps && !retry.inserted, "{:?}", out.stages);
    assert_eq!(out.eps, cfg.eps);

    // Without the retry, the failure goes to an inserted relaxation at once.
    let mut no_retry = cfg.clone();
    no_retry.strategy.retry = false;
    let (t, out) = solve_with_faults(&no_retry, nth_attempt_at(cfg.eps, Arc::new(AtomicUsize::new(0)), 1));
    assert_strict(&t, &out);
    assert!(out.stages.iter().all(|s| !s.retry), "{:?}", out.stages);
    let failed = out.stages.iter().position(is_injected).unwrap();
    assert!(out.stages[failed + 1].inserted, "{:?}", out.stages);
}

#[test]
fn a_stage_that_fails_twice_is_approached_through_an_inserted_relaxation() {
    let cfg = config("roll", 30);
    let (t, out) = solve_with_faults(&cfg, nth_attempt_at(cfg.eps, Arc::new(AtomicUsize::new(0)), 2));
    assert_strict(&t, &out);
    let failed = out.stages.iter().position(is_injected).unwrap();
    assert!(out.stages[failed + 1].retry && is_injected(&out.stages[failed + 1]), "{:?}", out.stages);
    let before = out.stages[..failed].iter().rev().find(|s| s.converged).expect("a converged stage before");
    let inserted = &out.stages[failed + 2];
    assert!(inserted.inserted, "{:?}", out.stages);
    assert!((inserted.eps - (before.eps * cfg.eps).sqrt()).abs() < 1e-15 * before.eps);
    assert_eq!(out.eps, cfg.eps, "the final relaxation is reached after the inserted one");
}

#[test]
fn the_continuation_gives_up_after_its_inserted_relaxations_or_returns_an_acceptable_earlier_stage() {
    let cfg = config("roll", 30);
    let final_eps = cfg.eps;
    let never = move |a: &StageAttempt| a.eps == final_eps;
    for allowed in [Strategy::default().max_inserted_stages, 0] {
        let mut c = cfg.clone();
        c.strategy.max_inserted_stages = allowed;
        let (t, out) = solve_with_faults(&c, never);
        assert!(!out.success && !out.from_earlier_stage, "{:?}", out.stages);
        assert_eq!(out.stages.iter().filter(|s| s.inserted && !s.retry).count(), allowed, "{:?}", out.stages);
        // The failure is reported with its last iterate and its residuals.
        assert_eq!(Residuals::compute(&t, &out.trajectory).unwrap(), out.residuals);
    }
    // Allowing 1e-2 as the answer returns the last converged stage's point,
    // judged at its own relaxation.
    let mut c = cfg.clone();
    c.eps_accept = 1e-2;
    let (t, out) = solve_with_faults(&c, never);
    assert!(out.success && out.from_earlier_stage, "{:?}", out.stages);
    let last_converged = out.stages.iter().filter(|s| s.converged).last().unwrap();
    assert_eq!(out.eps, last_converged.eps);
    assert!(out.eps <= 1e-2 && out.eps > cfg.eps);
    let r = Residuals::compute(&t, &out.trajectory).unwrap();
    assert!(r.defect <= 1e-6 && r.penetration <= 1e-6 && r.bounds <= 1e-6 && r.pin <= 1e-6 && r.periodicity <= 1e-6, "{r:?}");
    assert!(r.complementarity <= out.eps + 1e-6, "{r:?}");
}

#[test]
fn the_refinement_of_a_coarse_solution_runs_with_the_strategy_oracle_and_cap() {
    let cfg = config("swing-up", 100);
    assert_eq!(cfg.coarse_knots, 25);
    let seen: Arc<Mutex<Vec<StageAttempt>>> = Arc::default();
    let log = seen.clone();
    let (t, out) = solve_with_faults(&cfg, move |a| {
        log.lock().unwrap().push(a.clone());
        false
    });
    assert_strict(&t, &out);
    let seen = seen.lock().unwrap();
    let strategy = Strategy::default();
    for a in seen.iter() {
        if a.knots == cfg.coarse_knots {
            assert_eq!((a.mu_oracle.as_deref(), a.max_iter), (None, 3000), "the coarse stage keeps Ipopt's defaults: {a:?}");
        } else {
            assert_eq!((a.mu_oracle.as_deref(), a.max_iter), (Some(strategy.refinement_mu_oracle.as_str()), strategy.refinement_max_iter as usize), "{a:?}");
        }
    }
    assert!(seen.iter().any(|a| a.knots == 100), "the refinement ran");
    // The settings the caller gave are not changed by the refinement.
    assert_eq!(t.config, cfg);
}

#[test]
fn a_refinement_stage_stopped_by_its_cap_goes_to_the_retry() {
    // The first stage on N stops (as a stage at its cap does); the retry,
    // monotone from its last iterate, goes on.
    let cfg = config("swing-up", 100);
    let (t, out) = solve_with_faults(&cfg, |a| a.knots == 100 && a.stage == 0 && !a.retry);
    assert_strict(&t, &out);
    let failed = out.stages.iter().position(is_injected).unwrap();
    assert!(out.stages[failed].knots == 100 && out.stages[failed + 1].retry, "{:?}", out.stages);
}

#[test]
fn a_refinement_that_converges_nowhere_falls_back_to_the_guess_on_n() {
    // Every attempt of the first continuation on N fails; the second one,
    // from the problem's own guess on N, is left alone.
    let cfg = config("swing-up", 100);
    let starts = Arc::new(AtomicUsize::new(0));
    let counted = starts.clone();
    let fail_first_run = move |a: &StageAttempt| {
        if a.knots != 100 {
            return false;
        }
        if a.stage == 0 && !a.retry && !a.inserted {
            counted.fetch_add(1, Ordering::SeqCst);
        }
        counted.load(Ordering::SeqCst) == 1
    };
    let (t, out) = solve_with_faults(&cfg, fail_first_run.clone());
    assert_strict(&t, &out);
    assert_eq!(starts.load(Ordering::SeqCst), 2, "the refinement, then the fallback: {:?}", out.stages);
    assert!(out.stages.iter().filter(|s| s.knots == 100).take(2).all(is_injected), "{:?}", out.stages);

    // Without that fallback, the mesh fallback (issue 36) solves through
    // N / 2 = 50 intervals and refines to 100.
    starts.store(0, Ordering::SeqCst);
    let mut c = cfg.clone();
    c.strategy.refinement_fallback = false;
    let (t, out) = solve_with_faults(&c, fail_first_run.clone());
    assert_strict(&t, &out);
    let refined = out.stages.iter().position(|s| s.knots == 50).expect("a solve on 50 intervals");
    assert!(out.stages[refined..].iter().any(|s| s.knots == 100 && s.converged), "{:?}", out.stages);

    // Without either, the failure is the answer.
    starts.store(0, Ordering::SeqCst);
    c.strategy.mesh_fallback = false;
    let (_, out) = solve_with_faults(&c, fail_first_run);
    assert!(!out.success, "{:?}", out.stages);
    assert_eq!(starts.load(Ordering::SeqCst), 1);
}

#[test]
fn a_guess_that_converges_nowhere_falls_back_to_a_shorter_one() {
    let cfg = config("roll", 30);
    let runs = Arc::new(AtomicUsize::new(0));
    let counted = runs.clone();
    let (t, out) = solve_with_faults(&cfg, move |a| {
        if a.stage == 0 && !a.retry && !a.inserted {
            counted.fetch_add(1, Ordering::SeqCst);
        }
        counted.load(Ordering::SeqCst) == 1
    });
    assert_strict(&t, &out);
    assert_eq!(runs.load(Ordering::SeqCst), 2, "{:?}", out.stages);
    // Nothing converged in the first run: its stages are reported first.
    assert!(out.stages.iter().take_while(|s| !s.converged).all(is_injected));
}
