//! Trajectory-optimization settings: presets, TOML, validation.
//!
//! A problem file or a command line gives a [`RawConfig`] (every field
//! optional); [`RawConfig::resolve`] fills the rest from the preset and the
//! problem's own defaults and validates it, giving a [`TrajoptConfig`],
//! which is also what a run writes back out (`problem.toml`). Nothing here
//! knows a particular model or problem: the problem is a name that the
//! model's problem definitions resolve.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::fmt_number;
use crate::ipopt::IpoptConfig;
use crate::model::ModelInfo;
use crate::params::ParamValues;

/// An enum of settings with kebab-case names, parsed from and shown as them.
macro_rules! named_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $text:literal),* $(,)? }) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
        pub enum $name {
            $($(#[$vmeta])* #[serde(rename = $text)] $variant),*
        }

        impl $name {
            /// Every value, in the order the documentation lists them.
            pub const ALL: &'static [$name] = &[$($name::$variant),*];

            pub fn as_str(self) -> &'static str {
                match self {
                    $($name::$variant => $text),*
                }
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl FromStr for $name {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, String> {
                $name::ALL.iter().copied().find(|v| v.as_str() == s).ok_or_else(|| {
                    let names: Vec<&str> = $name::ALL.iter().map(|v| v.as_str()).collect();
                    format!("{s:?} is not one of {}", names.join(", "))
                })
            }
        }
    };
}

named_enum! {
    /// How strictly contact is imposed.
    pub enum Preset {
        /// Exact contact: no penetration, exact defects, eps <= 1e-6 at the end.
        Strict = "strict",
        /// The paper's slack: pen_max 0.1, defect_tol 0.01, eps 0.01.
        Paper = "paper",
    }
}

named_enum! {
    /// What the optimizer minimizes.
    pub enum Objective {
        /// Feasibility only.
        None = "none",
        /// sum h |u|^2.
        Effort = "effort",
        /// N h.
        Time = "time",
        /// maximize 1 / (N h) (where the problem allows it).
        Speed = "speed",
    }
}

named_enum! {
    /// The friction model of the contacts.
    pub enum Friction {
        /// -mu ln <= lt <= mu ln (the paper's).
        Cone = "cone",
        /// Coulomb friction with maximal dissipation (Posa et al. 2014).
        Coulomb = "coulomb",
    }
}

named_enum! {
    /// The integration rule of the dynamics defects.
    pub enum Integrator {
        SemiImplicitEuler = "semi-implicit-euler",
        ExplicitEuler = "explicit-euler",
    }
}

named_enum! {
    /// How a problem without objective is stopped (FORMULATION.md section 2).
    pub enum FeasibilityStop {
        /// Stop as soon as it is primal feasible.
        Primal = "primal",
        /// Add 1e-6 * effort as a regularizing objective and converge normally.
        Regularize = "regularize",
    }
}

/// What a problem chooses where its settings leave something out.
#[derive(Clone, Debug, PartialEq)]
pub struct ProblemDefaults {
    pub objective: Objective,
    /// The objectives the problem is defined for.
    pub objectives: &'static [Objective],
    /// Initial guess of the total time N h; `None`: the midpoint of the
    /// resolved bounds [t_min, t_max], as FORMULATION.md's naive guess.
    pub t_guess: Option<f64>,
    pub t_min: f64,
    pub t_max: f64,
    pub u_max: f64,
    pub knots: usize,
    pub friction: Friction,
    /// Bound on every contact force component.
    pub f_max: f64,
}

/// A problem as a user writes it: anything left out comes from the preset
/// and the problem's defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// The model (the application's default when absent).
    pub model: Option<String>,
    pub problem: Option<String>,
    pub preset: Option<Preset>,
    pub knots: Option<usize>,
    pub objective: Option<Objective>,
    pub friction: Option<Friction>,
    pub integrator: Option<Integrator>,
    pub t_min: Option<f64>,
    pub t_max: Option<f64>,
    pub t_guess: Option<f64>,
    pub u_max: Option<f64>,
    pub f_max: Option<f64>,
    pub pen_max: Option<f64>,
    pub defect_tol: Option<f64>,
    pub eps: Option<f64>,
    pub eps_start: Option<f64>,
    pub eps_factor: Option<f64>,
    pub eps_accept: Option<f64>,
    pub feasibility_stop: Option<FeasibilityStop>,
    pub coarse_knots: Option<usize>,
    pub guess: Option<PathBuf>,
    pub perturbation_seed: Option<u64>,
    pub perturbation_scale: Option<f64>,
    #[serde(default)]
    pub params: BTreeMap<String, f64>,
    #[serde(default)]
    pub ipopt: IpoptConfig,
    /// A problem file's `[strategy]`; fields it leaves out keep their defaults.
    pub strategy: Option<Strategy>,
}

/// The most stages a continuation may have: a factor close to 1 would
/// otherwise make thousands.
pub const MAX_STAGES: usize = 50;

/// A complete, validated problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajoptConfig {
    pub model: String,
    pub problem: String,
    pub preset: Preset,
    pub knots: usize,
    pub objective: Objective,
    pub friction: Friction,
    pub integrator: Integrator,
    pub t_min: f64,
    pub t_max: f64,
    /// Initial guess of the total time N h.
    pub t_guess: f64,
    pub u_max: f64,
    pub f_max: f64,
    pub pen_max: f64,
    pub defect_tol: f64,
    /// Final relaxation of the complementarity products.
    pub eps: f64,
    /// First relaxation of the continuation (equal to `eps`: no continuation).
    pub eps_start: f64,
    /// Ratio between consecutive relaxations.
    pub eps_factor: f64,
    /// The largest relaxation whose converged stage is an acceptable answer
    /// when the stages after it fail (strict: 1e-6, FORMULATION.md's "eps <=
    /// 1e-6 at the end"; the continuation goes on to `eps` for margin).
    pub eps_accept: f64,
    pub feasibility_stop: FeasibilityStop,
    /// Intervals of a coarse mesh the first relaxation is solved on before
    /// the continuation on `knots` starts from its solution, interpolated;
    /// 0: none. The default ([`default_coarse_knots`]) uses one for problems
    /// without objective.
    pub coarse_knots: usize,
    pub guess: Option<PathBuf>,
    /// Perturb the naive guess with this seed (none: the naive guess itself).
    pub perturbation_seed: Option<u64>,
    pub perturbation_scale: f64,
    pub params: BTreeMap<String, f64>,
    pub ipopt: IpoptConfig,
    #[serde(default)]
    pub strategy: Strategy,
}

named_enum! {
    /// Ipopt's barrier-parameter oracles of its adaptive strategy (`mu_oracle`).
    pub enum MuOracle {
        /// Ipopt's default: minimize a quality function of the step.
        QualityFunction = "quality-function",
        /// Mehrotra's probing heuristic (one back-solve more per iteration).
        Probing = "probing",
        /// LOQO's rule.
        Loqo = "loqo",
    }
}

/// How a solve goes about a problem beyond Ipopt's own options: the
/// continuation's retry and inserted relaxations, the refinement of a
/// coarse solution, and the fallbacks when no stage converges. Every
/// default was chosen on the convergence grid of every model
/// (`cube trajopt-grid --models all`, README "The solve strategy"), not on
/// a single case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Strategy {
    /// A stage that fails is solved once more from its last iterate, primal
    /// only, with the monotone barrier.
    pub retry: bool,
    /// Relaxations the continuation may insert, halfway (geometrically)
    /// between the last converged one and one that failed its retry; each
    /// failure can cost two full `max_iter` runs.
    pub max_inserted_stages: usize,
    /// Ipopt's barrier oracle on the stages on N that refine a coarse
    /// solution (the coarse stage keeps Ipopt's default), unless `[ipopt]`
    /// sets `mu_oracle` itself.
    pub refinement_mu_oracle: MuOracle,
    /// Iterations a refinement stage may take before it is handed to the
    /// retry (0: the problem's own `max_iter`).
    pub refinement_max_iter: u64,
    /// When no stage on N converges from the refined coarse solution, solve
    /// again from the problem's guess on N.
    pub refinement_fallback: bool,
    /// When no stage converges from the problem's own guess (no guess
    /// file), solve again from that guess over a shorter duration, a
    /// quarter of the way from `t_min` to `t_guess`.
    pub shorter_guess_fallback: bool,
    /// Mesh refinement: a problem with more intervals than this (0: never)
    /// is first solved whole on `max(mesh_base_knots, N / mesh_factor)`
    /// intervals (refined the same way in turn), and that solution, its
    /// multipliers too, interpolated to N and finished there, warm-started,
    /// by the schedule's last `mesh_stages` relaxations. Measured at N =
    /// 400 and 1600 on the swing-up, roll, hop and jump-up (README, "Mesh
    /// refinement"): the fine meshes' solves from 4-55x faster; 200 keeps
    /// the convergence grid (N <= 200) as it was.
    pub mesh_base_knots: u64,
    /// The ratio between one mesh and the next finer one.
    pub mesh_factor: u64,
    /// The relaxations solved on each finer mesh: the schedule's last
    /// `mesh_stages` (1: the final one alone).
    pub mesh_stages: u64,
    /// The finer mesh starts from the coarse multipliers too (else from its
    /// primal point alone, Ipopt estimating the multipliers).
    pub mesh_multipliers: bool,
    /// When nothing converges on N (a mesh the refinement did not start
    /// from a coarser one), solve once more through N / `mesh_factor`
    /// (at least 12 intervals), refined to N. It runs only after a
    /// failure, so it changes no solve that succeeds.
    pub mesh_fallback: bool,
}

impl Default for Strategy {
    fn default() -> Self {
        Strategy {
            retry: true,
            max_inserted_stages: 2,
            refinement_mu_oracle: MuOracle::Probing,
            refinement_max_iter: 500,
            refinement_fallback: true,
            shorter_guess_fallback: true,
            mesh_base_knots: 200,
            mesh_factor: 2,
            mesh_stages: 2,
            mesh_multipliers: true,
            mesh_fallback: true,
        }
    }
}

impl Strategy {
    /// Set one field by its name, from text (`retry=false`, a command line's
    /// `--strategy`).
    pub fn set(&mut self, name: &str, value: &str) -> Result<(), ConfigError> {
        let field = format!("strategy.{name}");
        let flag = |v: &str| v.parse::<bool>().map_err(|_| err(&field, format!("{v:?} is not true or false")));
        let count = |v: &str, hi: u64| match v.parse::<u64>() {
            Ok(n) if n <= hi => Ok(n),
            _ => Err(err(&field, format!("{v:?} is outside the allowed range [0, {hi}]"))),
        };
        match name {
            "retry" => self.retry = flag(value)?,
            "max_inserted_stages" => self.max_inserted_stages = count(value, MAX_STAGES as u64)? as usize,
            "refinement_mu_oracle" => self.refinement_mu_oracle = value.parse().map_err(|e: String| err(&field, e))?,
            "refinement_max_iter" => self.refinement_max_iter = count(value, 1_000_000)?,
            "refinement_fallback" => self.refinement_fallback = flag(value)?,
            "shorter_guess_fallback" => self.shorter_guess_fallback = flag(value)?,
            "mesh_base_knots" => self.mesh_base_knots = count(value, MAX_KNOTS as u64)?,
            "mesh_stages" => {
                self.mesh_stages = match value.parse::<u64>() {
                    Ok(s) if (1..=MAX_STAGES as u64).contains(&s) => s,
                    _ => return Err(err(&field, format!("{value:?} is outside the allowed range [1, {MAX_STAGES}]"))),
                }
            }
            "mesh_multipliers" => self.mesh_multipliers = flag(value)?,
            "mesh_fallback" => self.mesh_fallback = flag(value)?,
            "mesh_factor" => {
                self.mesh_factor = match value.parse::<u64>() {
                    Ok(f) if (2..=16).contains(&f) => f,
                    _ => return Err(err(&field, format!("{value:?} is outside the allowed range [2, 16]"))),
                }
            }
            _ => {
                return Err(err(
                    "strategy",
                    format!("unknown setting {name:?}; the strategy has retry, max_inserted_stages, refinement_mu_oracle, refinement_max_iter, refinement_fallback, shorter_guess_fallback, mesh_base_knots, mesh_factor, mesh_stages, mesh_multipliers, mesh_fallback"),
                ))
            }
        }
        Ok(())
    }

    fn validate(&self) -> Result<(), ConfigError> {
        if self.max_inserted_stages > MAX_STAGES {
            return Err(err("strategy.max_inserted_stages", format!("{} is outside the allowed range [0, {MAX_STAGES}]", self.max_inserted_stages)));
        }
        if self.refinement_max_iter > 1_000_000 {
            return Err(err("strategy.refinement_max_iter", format!("{} is outside the allowed range [0, 1000000]", self.refinement_max_iter)));
        }
        if self.mesh_base_knots > MAX_KNOTS as u64 {
            return Err(err("strategy.mesh_base_knots", format!("{} is outside the allowed range [0, {MAX_KNOTS}]", self.mesh_base_knots)));
        }
        if !(1..=MAX_STAGES as u64).contains(&self.mesh_stages) {
            return Err(err("strategy.mesh_stages", format!("{} is outside the allowed range [1, {MAX_STAGES}]", self.mesh_stages)));
        }
        if !(2..=16).contains(&self.mesh_factor) {
            return Err(err("strategy.mesh_factor", format!("{} is outside the allowed range [2, 16]", self.mesh_factor)));
        }
        Ok(())
    }
}

/// An invalid setting, named.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    pub field: String,
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

pub(crate) fn err(field: &str, message: impl Into<String>) -> ConfigError {
    ConfigError { field: field.to_string(), message: message.into() }
}

fn check_range(field: &str, value: f64, lo: f64, hi: f64, lo_inclusive: bool) -> Result<(), ConfigError> {
    let above = if lo_inclusive { value >= lo } else { value > lo };
    if value.is_finite() && above && value <= hi {
        Ok(())
    } else {
        let open = if lo_inclusive { '[' } else { '(' };
        let hi_s = if hi.is_finite() { format!("{}]", fmt_number(hi)) } else { "inf)".into() };
        Err(err(field, format!("{} is outside the allowed range {open}{}, {hi_s}", fmt_number(value), fmt_number(lo))))
    }
}

impl RawConfig {
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| err("problem file", e.to_string()))
    }

    /// Fields set in `other` win.
    pub fn merged_with(mut self, other: RawConfig) -> RawConfig {
        macro_rules! take {
            ($($f:ident),*) => { $( if other.$f.is_some() { self.$f = other.$f; } )* };
        }
        take!(model, problem, preset, knots, objective, friction, integrator, t_min, t_max, t_guess, u_max, f_max, pen_max, defect_tol,
              eps, eps_start, eps_factor, eps_accept, feasibility_stop, coarse_knots, guess, perturbation_seed, perturbation_scale);
        self.params.extend(other.params);
        self.ipopt = self.ipopt.merged_with(other.ipopt);
        if other.strategy.is_some() {
            self.strategy = other.strategy;
        }
        self
    }

    /// Complete the settings for `model` with the problem's `defaults` and
    /// validate them. The problem's name is taken as it is: the caller looks
    /// it up among the model's problems first.
    pub fn resolve(self, model: &'static ModelInfo, defaults: &ProblemDefaults) -> Result<TrajoptConfig, ConfigError> {
        let problem = self.problem.ok_or_else(|| err("problem", "missing"))?;
        if let Some(name) = &self.model {
            if name != model.name {
                return Err(err("model", format!("the settings are for model {name:?}, not {:?}", model.name)));
            }
        }
        let preset = self.preset.unwrap_or(Preset::Strict);
        let (pen_max, defect_tol, eps, eps_start, eps_accept): (f64, f64, f64, f64, f64) = match preset {
            Preset::Paper => (0.1, 0.01, 0.01, 0.01, 0.01),
            Preset::Strict => (0.0, 0.0, STRICT_EPS, 1e-2, 1e-6),
        };
        let t_min = self.t_min.unwrap_or(defaults.t_min);
        let t_max = self.t_max.unwrap_or(defaults.t_max);
        // A relaxation the user chose is the one to be met, not the preset's.
        let eps_accept = self.eps_accept.or(self.eps).unwrap_or(eps_accept);
        let eps = self.eps.unwrap_or(eps);
        let knots = self.knots.unwrap_or(defaults.knots);
        let objective = self.objective.unwrap_or(defaults.objective);
        let coarse_knots = self.coarse_knots.unwrap_or_else(|| default_coarse_knots(knots, objective, self.guess.is_some()));
        let c = TrajoptConfig {
            model: model.name.to_string(),
            problem,
            preset,
            knots,
            objective,
            friction: self.friction.unwrap_or(defaults.friction),
            integrator: self.integrator.unwrap_or(Integrator::SemiImplicitEuler),
            t_min,
            t_max,
            t_guess: self.t_guess.unwrap_or_else(|| defaults.t_guess.map_or(0.5 * (t_min + t_max), |g| g.max(t_min).min(t_max))),
            u_max: self.u_max.unwrap_or(defaults.u_max),
            f_max: self.f_max.unwrap_or(defaults.f_max),
            pen_max: self.pen_max.unwrap_or(pen_max),
            defect_tol: self.defect_tol.unwrap_or(defect_tol),
            eps,
            eps_start: self.eps_start.unwrap_or(eps_start.max(eps)),
            eps_factor: self.eps_factor.unwrap_or(0.01),
            eps_accept,
            feasibility_stop: self.feasibility_stop.unwrap_or(FeasibilityStop::Primal),
            coarse_knots,
            guess: self.guess,
            perturbation_seed: self.perturbation_seed,
            perturbation_scale: self.perturbation_scale.unwrap_or(1.0),
            params: self.params,
            ipopt: self.ipopt.with_defaults(),
            strategy: self.strategy.unwrap_or_default(),
        };
        c.validate(model, defaults)?;
        Ok(c)
    }
}

impl TrajoptConfig {
    pub fn validate(&self, model: &'static ModelInfo, defaults: &ProblemDefaults) -> Result<(), ConfigError> {
        if self.knots == 0 || self.knots > MAX_KNOTS {
            return Err(err("knots", format!("{} is outside the allowed range [1, {MAX_KNOTS}]", self.knots)));
        }
        if self.coarse_knots >= self.knots {
            return Err(err(
                "coarse_knots",
                format!("{} is outside the allowed range [0, {}] (below knots = {}; 0: no coarse mesh)", self.coarse_knots, self.knots - 1, self.knots),
            ));
        }
        check_range("t_min", self.t_min, 0.0, f64::INFINITY, false)?;
        check_range("t_max", self.t_max, 0.0, f64::INFINITY, false)?;
        if self.t_min > self.t_max {
            return Err(err("t_min", format!("t_min = {} is above t_max = {}", fmt_number(self.t_min), fmt_number(self.t_max))));
        }
        check_range("t_guess", self.t_guess, self.t_min, self.t_max, true)?;
        check_range("u_max", self.u_max, 0.0, f64::INFINITY, false)?;
        check_range("f_max", self.f_max, 0.0, f64::INFINITY, false)?;
        check_range("pen_max", self.pen_max, 0.0, f64::INFINITY, true)?;
        check_range("defect_tol", self.defect_tol, 0.0, f64::INFINITY, true)?;
        check_range("eps", self.eps, 0.0, f64::INFINITY, true)?;
        check_range("eps_start", self.eps_start, self.eps, f64::INFINITY, true)?;
        check_range("eps_factor", self.eps_factor, 0.0, 1.0, false)?;
        check_range("eps_accept", self.eps_accept, self.eps, f64::INFINITY, true)?;
        if self.eps_factor == 1.0 && self.eps_start > self.eps {
            return Err(err("eps_factor", "must be below 1 for a continuation from eps_start to eps"));
        }
        if self.eps_start > self.eps && self.eps > 0.0 {
            // More stages than MAX_STAGES would be cut off, silently jumping to eps.
            let stages = ((self.eps_start / self.eps).ln() / (1.0 / self.eps_factor).ln()).ceil() + 1.0;
            if stages > MAX_STAGES as f64 {
                return Err(err(
                    "eps_factor",
                    format!(
                        "{} would take {stages} stages from eps_start = {} to eps = {}, more than the {MAX_STAGES} a continuation may have; use a smaller factor",
                        fmt_number(self.eps_factor),
                        fmt_number(self.eps_start),
                        fmt_number(self.eps)
                    ),
                ));
            }
        } else if self.eps_start > self.eps && self.eps == 0.0 {
            return Err(err("eps", "0 cannot end a continuation of factors (give eps > 0, or eps_start = 0)"));
        }
        check_range("perturbation_scale", self.perturbation_scale, 0.0, 100.0, true)?;
        if let Some(seed) = self.perturbation_seed {
            // TOML integers are 64-bit signed: a larger seed could not be written back.
            if seed > i64::MAX as u64 {
                return Err(err("perturbation_seed", format!("{seed} is outside the allowed range [0, {}]", i64::MAX)));
            }
        }
        if !defaults.objectives.contains(&self.objective) {
            let allowed: Vec<&str> = defaults.objectives.iter().map(|o| o.as_str()).collect();
            return Err(err(
                "objective",
                format!("{} is not defined for problem {}; it has {}", self.objective, self.problem, allowed.join(", ")),
            ));
        }
        self.model_params(model)?;
        self.strategy.validate()?;
        self.ipopt.validate("ipopt").map_err(|e| err(&e.field, e.message))?;
        Ok(())
    }

    /// Model parameters: defaults with the overrides of `params`.
    pub fn model_params(&self, model: &'static ModelInfo) -> Result<ParamValues, ConfigError> {
        ParamValues::with_overrides(model, &self.params).map_err(|e| {
            let name = match &e {
                crate::model::ParamError::OutOfRange { name, .. } => name.to_string(),
                crate::model::ParamError::Unknown { name, .. } => name.clone(),
                crate::model::ParamError::Length { .. } => String::new(),
            };
            err(&format!("params.{name}"), e.to_string())
        })
    }

    /// The relaxations of the continuation, largest first, ending at `eps`.
    /// A step that would land within a factor 2 above `eps` goes to `eps`
    /// itself (1e-2, 1e-4, 9e-7, not 1e-2, 1e-4, 1e-6, 9e-7): a stage that
    /// only shaves a tenth off the relaxation costs as much as a full one
    /// on the Coulomb problems (measured: 118 iterations from 1e-6 to 5e-7).
    pub fn eps_schedule(&self) -> Vec<f64> {
        let mut out = vec![];
        let mut e = self.eps_start;
        while e > 2.0 * self.eps && out.len() < MAX_STAGES {
            out.push(e);
            e *= self.eps_factor;
        }
        out.push(self.eps);
        out
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a validated config serializes")
    }
}

/// The coarsest mesh the default mesh continuation uses: a quarter of N
/// below it, the problem is solved on N directly.
pub const MIN_COARSE_KNOTS: usize = 12;

/// The coarse mesh a problem is solved on first unless its settings say
/// otherwise: a quarter of the intervals for a problem without objective
/// started from its own guess, none otherwise. On the grid (swing-up, the
/// naive guess and 9 perturbations, N = 50/100/200) its first relaxation
/// solved on N/4 cut the median solve time from 0.31/0.42/1.66 s to
/// 0.20/0.37/0.80 (cone) and 0.24/0.69/3.04 to 0.18/0.22/0.73 (Coulomb),
/// before the refinement's oracle ([`Strategy::refinement_mu_oracle`])
/// cut it further. With an objective, the coarse optimum
/// leads the refinement astray: the roll's median iterations rose from
/// 304/281/344 to 670/405/517 (Coulomb). A guess file is already a motion:
/// it is refined directly.
pub fn default_coarse_knots(knots: usize, objective: Objective, has_guess_file: bool) -> usize {
    let coarse = knots / 4;
    if objective == Objective::None && !has_guess_file && coarse >= MIN_COARSE_KNOTS {
        coarse
    } else {
        0
    }
}

/// The strict preset's final relaxation: FORMULATION.md asks eps <= 1e-6
/// at the end and products <= 1e-6; Ipopt meets a row `p <= eps` to its
/// feasibility tolerance and relaxes bounds by 1e-8 (relative), so eps =
/// 1e-6 itself ends at products of 1.001e-6. A tenth below leaves room
/// without another stage (1e-7 cost the Coulomb roll 932 more iterations
/// at N = 50).
pub const STRICT_EPS: f64 = 9e-7;

/// The most intervals of a transcription.
pub const MAX_KNOTS: usize = 100_000;
