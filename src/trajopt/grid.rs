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

/// Success count and medians per configuration, as a Markdown table.
pub fn table(results: &[CaseResult]) -> String {
    let mut keys: Vec<(&str, Friction, usize)> = results.iter().map(|r| (r.problem.as_str(), r.friction, r.knots)).collect();
    keys.dedup();
    let mut out = String::from("| problem | friction | N | success | median s | median iterations | median objective |\n|---|---|---|---|---|---|---|\n");
    for (p, f, n) in keys {
        let rs: Vec<&CaseResult> = results.iter().filter(|r| r.problem == p && r.friction == f && r.knots == n).collect();
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let ok = rs.iter().filter(|r| r.success).count();
        let _ = writeln!(
            out,
            "| {p} | {f} | {n} | {ok}/{} | {:.2} | {:.0} | {:.3} |",
            rs.len(),
            median(rs.iter().map(|r| r.solve_seconds).collect()),
            median(rs.iter().map(|r| r.iterations as f64).collect()),
            median(rs.iter().map(|r| r.objective).collect()),
        );
    }
    out
}

pub fn csv(results: &[CaseResult]) -> String {
    let mut out = String::from("model,problem,knots,friction,seed,success,status,iterations,coarse_iterations,retries,inserted,solve_seconds,eval_seconds,objective,duration,max_defect,max_complementarity\n");
    for r in results {
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{:.4},{:.4},{:.6},{:.4},{:.3e},{:.3e}",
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
            r.solve_seconds,
            r.eval_seconds,
            r.objective,
            r.duration,
            r.max_defect,
            r.max_complementarity
        );
    }
    out
}
