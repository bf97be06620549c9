//! Run folders of trajectory optimization: `problem.toml`,
//! `trajectory.csv` and `summary.json`, written through [`RunFolder`]
//! (checked before the solve, moved into place atomically when complete).

use std::collections::BTreeMap;

use cube_runtime::run_folder::{Committed, RunFolder};
use cube_runtime::trajectory;
use serde::Serialize;

use super::{Residuals, SolveOutcome, StageReport, TrajoptConfig};

/// What `summary.json` holds.
#[derive(Serialize)]
pub struct Summary<'a> {
    pub model: &'a str,
    pub problem: &'a str,
    pub preset: String,
    pub success: bool,
    pub status: String,
    pub stopping_rule: &'a str,
    /// The relaxation the returned point was solved at.
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub eps: f64,
    /// The point is an earlier converged stage's (at eps <= eps_accept)
    /// because the stages after it failed.
    pub from_earlier_stage: bool,
    pub iterations: usize,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub solve_seconds: f64,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub ipopt_seconds: f64,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub eval_seconds: f64,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub objective: f64,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub effort: f64,
    pub knots: usize,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub h: f64,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub total_time: f64,
    /// The largest |u| of each input, by the model's input names.
    pub peak_inputs: BTreeMap<&'a str, f64>,
    pub residuals: &'a Residuals,
    /// What the KKT factorizations of all stages did.
    pub factorization: Factorization,
    pub stages: &'a [StageReport],
}

/// The linear solver's counts (its timings are in `cube bench trajopt`):
/// how often the multifrontal factorization passed a matrix to MUMPS, and
/// why (README, "The factorization").
#[derive(Serialize)]
pub struct Factorization {
    pub factorizations: usize,
    pub delayed_pivots: usize,
    pub singular: usize,
    pub relaxed_pivots: usize,
    pub fallback_unstable: usize,
    pub fallback_weak: usize,
    pub fallback_quality: usize,
    pub shadow_factorizations: usize,
    pub shadow_mismatches: usize,
    pub shadow_singular_disputed: usize,
    /// With `linear_solve_check=yes`: the solutions checked against the
    /// full KKT system, and their worst normwise backward error.
    pub checked_right_hand_sides: usize,
    #[serde(serialize_with = "cube_runtime::json::number")]
    pub worst_backward_error: f64,
}

impl From<&cube_runtime::ipopt::LinearSolverProfile> for Factorization {
    fn from(p: &cube_runtime::ipopt::LinearSolverProfile) -> Self {
        Factorization {
            factorizations: p.factorizations,
            delayed_pivots: p.delayed_pivots,
            singular: p.singular,
            relaxed_pivots: p.relaxed_pivots,
            fallback_unstable: p.fallback_unstable,
            fallback_weak: p.fallback_weak,
            fallback_quality: p.fallback_quality,
            shadow_factorizations: p.shadow_factorizations,
            shadow_mismatches: p.shadow_mismatches,
            shadow_singular_disputed: p.shadow_singular_disputed,
            checked_right_hand_sides: p.checked_right_hand_sides,
            worst_backward_error: p.worst_backward_error,
        }
    }
}

pub fn summary<'a>(cfg: &'a TrajoptConfig, model: &'static cube_runtime::ModelInfo, out: &'a SolveOutcome) -> Summary<'a> {
    let t = &out.trajectory;
    Summary {
        model: &cfg.model,
        problem: &cfg.problem,
        preset: cfg.preset.to_string(),
        success: out.success,
        status: out.status.to_string(),
        stopping_rule: out.stopping_rule,
        eps: out.eps,
        from_earlier_stage: out.from_earlier_stage,
        iterations: out.iterations,
        solve_seconds: out.solve_seconds,
        ipopt_seconds: out.ipopt_seconds,
        eval_seconds: out.eval_seconds,
        objective: out.objective,
        effort: t.effort(),
        knots: t.knots(),
        h: t.h,
        total_time: t.duration(),
        peak_inputs: model.input_names.iter().enumerate().map(|(i, n)| (*n, t.peak_input(i))).collect(),
        residuals: &out.residuals,
        factorization: Factorization::from(&out.linear_solver),
        stages: &out.stages,
    }
}

/// Write `problem.toml`, `trajectory.csv` and `summary.json` into the
/// prepared run folder (see [`RunFolder`] for what happens to an existing
/// run there).
pub fn write_run(folder: RunFolder, cfg: &TrajoptConfig, out: &SolveOutcome) -> Result<Committed, String> {
    let model = crate::models::by_name(&cfg.model)?;
    let json = serde_json::to_string_pretty(&summary(cfg, model, out)).map_err(|e| e.to_string())? + "\n";
    let (toml, csv) = (cfg.to_toml(), trajectory::to_csv(model, &out.trajectory));
    folder
        .commit("trajopt", out.success, &[("problem.toml", toml.as_bytes()), ("trajectory.csv", csv.as_bytes()), ("summary.json", json.as_bytes())])
        .map_err(|e| e.to_string())
}
