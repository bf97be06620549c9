//! The convergence grid and the scaling benchmark: many solves from the
//! naive guess and seeded perturbations of it, judged on recomputed residuals.

use std::fmt::Write as _;

use serde::Serialize;

use super::{build, resolve, solve, Friction, Preset, RawConfig};

/// One solve of the grid.
#[derive(Clone, Debug, Serialize)]
pub struct CaseResult {
    pub model: String,
    pub problem: String,
    pub knots: usize,
    pub friction: Friction,
    /// `None`: the naive guess itself.
    pub seed: Option<u64>,
    pub success: bool,
    pub status: String,
    pub iterations: usize,
    /// Iterations on the coarse mesh (`coarse_knots`), before the stages on N.
    pub coarse_iterations: usize,
    /// The coarse mesh's share of `solve_seconds`.
    pub coarse_seconds: f64,
    /// Iterations of the first stage on N, from the guess or the coarse
    /// solution (where most of the work is).
    pub first_stage_iterations: usize,
    /// Stages that failed once and were retried.
    pub retries: usize,
    /// Relaxations inserted after a failed retry.
    pub inserted: usize,
    /// Continuations started on N after the first: a fallback (from the
    /// guess after a failed refinement, or from the shorter guess) ran.
    pub fallbacks: usize,
    /// Stages stopped by their iteration cap.
    pub capped: usize,
    pub solve_seconds: f64,
    /// Ipopt's time: `solve_seconds` without the evaluations.
    pub ipopt_seconds: f64,
    /// Evaluations of the generated functions and their assembly into
    /// Ipopt's arrays.
    pub eval_seconds: f64,
    /// MUMPS's share of `ipopt_seconds`: KKT factorizations, back-solves.
    #[serde(skip)]
    pub linear_solver: cube_runtime::ipopt::LinearSolverProfile,
    pub objective: f64,
    pub duration: f64,
    pub max_defect: f64,
    pub max_complementarity: f64,
}

/// One solve from the problem's guess (`seed` None) or a perturbation of
/// it, with `ipopt` as a problem file's `[ipopt]`.
/// One solve of `problem` from the naive guess (`seed` None) or a seeded
/// perturbation of it; `base` carries Ipopt settings and any other field
/// to measure a variant with.
pub fn run_case(model: &str, problem: &str, preset: Preset, knots: usize, friction: Friction, seed: Option<u64>, base: &RawConfig) -> Result<CaseResult, String> {
    let raw = RawConfig {
        model: Some(model.to_string()),
        problem: Some(problem.to_string()),
        preset: Some(preset),
        knots: Some(knots),
        friction: Some(friction),
        perturbation_seed: seed,
        perturbation_scale: Some(1.0),
        ..base.clone()
    };
    let cfg = resolve(raw)?;
    let mut t = build(&cfg)?;
    let out = solve(&mut t, None, None);
    Ok(CaseResult {
        model: model.to_string(),
        problem: problem.to_string(),
        knots,
        friction,
        seed,
        success: out.success,
        status: out.status.to_string(),
        iterations: out.iterations,
        coarse_iterations: out.stages.iter().filter(|s| s.knots != knots).map(|s| s.iterations).sum(),
        coarse_seconds: out.stages.iter().filter(|s| s.knots != knots).map(|s| s.seconds).sum(),
        first_stage_iterations: out.stages.iter().find(|s| s.knots == knots).map_or(0, |s| s.iterations),
        retries: out.stages.iter().filter(|s| s.retry).count(),
        inserted: out.stages.iter().filter(|s| s.inserted && !s.retry).count(),
        fallbacks: out.stages.iter().filter(|s| s.knots == knots && s.eps == cfg.eps_start && !s.retry && !s.inserted).count().saturating_sub(1),
        capped: out.stages.iter().filter(|s| s.status.starts_with("Maximum_Iterations")).count(),
        solve_seconds: out.solve_seconds,
        ipopt_seconds: out.ipopt_seconds,
        eval_seconds: out.eval_seconds,
        linear_solver: out.linear_solver,
        objective: out.objective,
        duration: out.trajectory.duration(),
        max_defect: out.residuals.defect,
        max_complementarity: out.residuals.complementarity,
    })
}

/// One configuration and guess of a grid.
#[derive(Clone, Debug)]
pub struct Case {
    pub model: String,
    pub problem: String,
    pub preset: Preset,
    pub knots: usize,
    pub friction: Friction,
    pub seed: Option<u64>,
}

/// Solve every case on `jobs` threads, calling `done` as each ends (in the
/// order they end); results in the order of `cases`. A solve is a function
/// of its case alone, whichever thread runs it and whatever runs beside it,
/// so the results are those of `jobs = 1` to the bit (the timings aside).
pub fn run_cases(
    cases: &[Case],
    base: &RawConfig,
    jobs: usize,
    mut done: impl FnMut(&Case, &Result<CaseResult, String>),
) -> Vec<Result<CaseResult, String>> {
    // The finest meshes first: the longest solves go out while every
    // thread is busy, and the short ones fill the gaps at the end.
    let mut order: Vec<usize> = (0..cases.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(cases[i].knots));
    let in_order: Vec<&Case> = order.iter().map(|&i| &cases[i]).collect();
    let ran = cube_runtime::parallel::map(
        &in_order,
        jobs,
        |c| run_case(&c.model, &c.problem, c.preset, c.knots, c.friction, c.seed, base),
        |k, r| done(in_order[k], r),
    );
    let mut results: Vec<Option<Result<CaseResult, String>>> = cases.iter().map(|_| None).collect();
    for (i, r) in order.into_iter().zip(ran) {
        results[i] = Some(r);
    }
    results.into_iter().map(|r| r.expect("every case ran")).collect()
}

/// The grid in one line per model, and over all: successes, median and
/// 90th-percentile iterations, total solve time, and how often the
/// strategy's mechanisms ran (retries, inserted relaxations, fallbacks,
/// capped stages).
pub fn summary(results: &[CaseResult]) -> String {
    let mut models: Vec<&str> = results.iter().map(|r| r.model.as_str()).collect();
    models.dedup();
    let mut out = String::from("\n| models | success | median iterations | p90 iterations | total solve s | retries | inserted | fallbacks | capped stages |\n|---|---|---|---|---|---|---|---|---|\n");
    let mut groups: Vec<(String, Vec<&CaseResult>)> = models.iter().map(|m| (m.to_string(), results.iter().filter(|r| r.model == *m).collect())).collect();
    if groups.len() > 1 {
        groups.push(("all".into(), results.iter().collect()));
    }
    for (name, rs) in groups {
        let mut it: Vec<f64> = rs.iter().map(|r| r.iterations as f64).collect();
        it.sort_by(f64::total_cmp);
        let q = |f: f64| it.get(((it.len().saturating_sub(1)) as f64 * f).round() as usize).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            out,
            "| {name} | {}/{} | {:.0} | {:.0} | {:.1} | {} | {} | {} | {} |",
            rs.iter().filter(|r| r.success).count(),
            rs.len(),
            q(0.5),
            q(0.9),
            rs.iter().map(|r| r.solve_seconds).sum::<f64>(),
            rs.iter().map(|r| r.retries).sum::<usize>(),
            rs.iter().map(|r| r.inserted).sum::<usize>(),
            rs.iter().map(|r| r.fallbacks).sum::<usize>(),
            rs.iter().map(|r| r.capped).sum::<usize>(),
        );
    }
    out
}

/// Success count and medians per configuration, as a Markdown table.
pub fn table(results: &[CaseResult]) -> String {
    let mut keys: Vec<(&str, &str, Friction, usize)> = results.iter().map(|r| (r.model.as_str(), r.problem.as_str(), r.friction, r.knots)).collect();
    keys.dedup();
    let mut out = String::from("| model | problem | friction | N | success | median s | median iterations | median objective |\n|---|---|---|---|---|---|---|---|\n");
    for (m, p, f, n) in keys {
        let rs: Vec<&CaseResult> = results.iter().filter(|r| r.model == m && r.problem == p && r.friction == f && r.knots == n).collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let ok = rs.iter().filter(|r| r.success).count();
        let _ = writeln!(
            out,
            "| {m} | {p} | {f} | {n} | {ok}/{} | {:.2} | {:.0} | {:.3} |",
            rs.len(),
            median(rs.iter().map(|r| r.solve_seconds).collect()),
            median(rs.iter().map(|r| r.iterations as f64).collect()),
            median(rs.iter().map(|r| r.objective).collect()),
        );
    }
    out
}

/// The outcomes, one row per solve: a function of the cases alone (the
/// same bytes from any number of jobs). The timings are [`timings_csv`]'s.
pub fn csv(results: &[CaseResult]) -> String {
    let mut out = String::from("model,problem,knots,friction,seed,success,status,iterations,coarse_iterations,retries,inserted,fallbacks,capped,objective,duration,max_defect,max_complementarity\n");
    for r in results {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{:.6},{:.4},{:.3e},{:.3e}",
            r.model,
            r.problem,
            r.knots,
            r.friction,
            r.seed.map_or("naive".to_string(), |s| s.to_string()),
            r.success,
            r.status,
            r.iterations,
            r.coarse_iterations,
            r.retries,
            r.inserted,
            r.fallbacks,
            r.capped,
            r.objective,
            r.duration,
            r.max_defect,
            r.max_complementarity
        );
    }
    out
}

/// The timings of the solves of [`csv`], row for row (they vary with the
/// machine and with what runs beside each solve).
pub fn timings_csv(results: &[CaseResult]) -> String {
    let mut out = String::from("model,problem,knots,friction,seed,solve_seconds,ipopt_seconds,eval_seconds\n");
    for r in results {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{:.4},{:.4},{:.4}",
            r.model,
            r.problem,
            r.knots,
            r.friction,
            r.seed.map_or("naive".to_string(), |s| s.to_string()),
            r.solve_seconds,
            r.ipopt_seconds,
            r.eval_seconds
        );
    }
    out
}
