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

use cube_runtime::trajectory::Trajectory;
use cube_runtime::{ModelInfo, ParamValues};

pub use cube_runtime::trajopt::{
    config, naive_guess, objective_value, perturb, solve, ConfigError, FeasibilityStop, Friction, Integrator, Objective, Pin, Preset, Problem,
    ProblemDefaults, ProblemError, ProblemSpec, Progress, ProgressFn, RawConfig, Residuals, SolveOutcome, StageReport, Transcription,
    TrajoptConfig, ACCEPT_TOL, MAX_INSERTED_STAGES,
};

/// The model and problem a configuration names.
pub fn lookup(model: &str, problem: &str) -> Result<(&'static ModelInfo, &'static dyn Problem), String> {
    let model = crate::models::by_name(model)?;
    Ok((model, crate::problems::find(model, problem)?))
}

/// Complete and validate settings: the model (default `cube2d`) and the
/// problem are looked up by name, and the problem's defaults fill what the
/// settings leave out.
pub fn resolve(raw: RawConfig) -> Result<TrajoptConfig, String> {
    let problem = raw.problem.clone().ok_or("invalid `problem`: missing")?;
    let (model, p) = lookup(raw.model.as_deref().unwrap_or(crate::models::DEFAULT), &problem).map_err(|e| format!("invalid `problem`: {e}"))?;
    raw.resolve(model, &p.defaults()).map_err(|e| e.to_string())
}

/// The transcription of a resolved problem, started from the guess the
/// settings configure ([`initial_guess`]).
pub fn build(cfg: &TrajoptConfig) -> Result<Transcription, String> {
    let (model, problem) = lookup(&cfg.model, &cfg.problem)?;
    let params = cfg.model_params(model).map_err(|e| e.to_string())?;
    let spec = problem.spec(&params, cfg).map_err(|e| e.to_string())?;
    let guess = configured_guess(problem, &params, cfg, &spec)?;
    Transcription::build(&params, cfg, spec, &guess).map_err(|e| e.to_string())
}

/// The guess a run starts from: a trajectory file (resampled to N), else
/// the problem's own guess; perturbed when the settings give a seed.
pub fn initial_guess(t: &Transcription) -> Result<Trajectory, String> {
    let (_, problem) = lookup(&t.config.model, &t.config.problem)?;
    configured_guess(problem, &t.params, &t.config, &t.spec)
}

fn configured_guess(problem: &dyn Problem, params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Result<Trajectory, String> {
    let mut guess = match &cfg.guess {
        Some(path) => {
            let text = cube_runtime::input::read_text(path, cube_runtime::input::MAX_TRAJECTORY_BYTES)?;
            let g = cube_runtime::trajectory::from_csv(params.model(), &text).map_err(|e| format!("{}: {e}", path.display()))?;
            g.resample(cfg.knots)
        }
        None => problem.guess(params, cfg, spec),
    };
    if let Some(seed) = cfg.perturbation_seed {
        guess = perturb(&guess, seed, cfg.perturbation_scale);
    }
    Ok(guess)
}
