//! Trajectory optimization of the registered models' problems: the
//! generic transcription, continuation and residuals of
//! [`cube_runtime::trajopt`], with the model and the problem looked up by
//! name ([`crate::models`], [`crate::problems`]).
//!
//! ```
//! use inertia_cube::trajopt::{self, RawConfig};
//!
//! let raw = RawConfig { problem: Some("roll".into()), knots: Some(30), ..RawConfig::default() };
//! let mut t = trajopt::build(&trajopt::resolve(raw).unwrap()).unwrap();
//! let out = trajopt::solve(&mut t, None, None);
//! assert!(out.success, "residuals {:?}", out.residuals);
//! ```

pub mod grid;
pub mod output;
pub mod reference;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use cube_runtime::trajectory::Trajectory;
use cube_runtime::ModelInfo;

pub use cube_runtime::trajopt::{
    config, naive_guess, objective_value, perturb, ConfigError, FeasibilityStop, Friction, Integrator, MuOracle, Objective, Pin, Preset, Problem,
    ProblemDefaults, ProblemError, ProblemSpec, Progress, ProgressFn, RawConfig, Residuals, SolveOutcome, StageAttempt, StageFaults, StageReport,
    Strategy, Transcription, TrajoptConfig, ACCEPT_TOL,
};

/// The model and problem a configuration names.
pub fn lookup(model: &str, problem: &str) -> Result<(&'static ModelInfo, &'static dyn Problem), String> {
    let model = crate::models::by_name(model)?;
    Ok((model, crate::problems::find(model, problem)?))
}

/// Complete and validate settings: the model (default `cube2d`, or the
/// model the problem needs: [`crate::problems::default_model`]) and the
/// problem are looked up by name, and the problem's defaults fill what the
/// settings leave out.
pub fn resolve(raw: RawConfig) -> Result<TrajoptConfig, String> {
    let problem = raw.problem.clone().ok_or("invalid `problem`: missing")?;
    let (model, p) = lookup(raw.model.as_deref().unwrap_or(crate::problems::default_model(&problem)), &problem).map_err(|e| format!("invalid `problem`: {e}"))?;
    raw.resolve(model, &p.defaults()).map_err(|e| e.to_string())
}

/// The transcription of a resolved problem, started from the guess the
/// settings configure ([`initial_guess`]).
pub fn build(cfg: &TrajoptConfig) -> Result<Transcription, String> {
    let (model, problem) = lookup(&cfg.model, &cfg.problem)?;
    let params = cfg.model_params(model).map_err(|e| e.to_string())?;
    Transcription::for_problem(problem, &params, cfg)
}

/// The runtime's solve ([`cube_runtime::trajopt::solve`]: the coarse mesh,
/// the continuation and the fallbacks of the settings' [`Strategy`]); the
/// CLI, the C API and the grid all run this one.
pub fn solve(t: &mut Transcription, cancel: Option<Arc<AtomicBool>>, progress: Option<ProgressFn>) -> SolveOutcome {
    cube_runtime::trajopt::solve(t, cancel, progress)
}

/// The guess a run starts from: a trajectory file (resampled to N), else
/// the problem's own guess; perturbed when the settings give a seed.
pub fn initial_guess(t: &Transcription) -> Result<Trajectory, String> {
    let problem = match t.problem() {
        Some(p) => p,
        None => lookup(&t.config.model, &t.config.problem)?.1,
    };
    cube_runtime::trajopt::configured_guess(problem, &t.params, &t.config, &t.spec)
}
