//! Trajectory-optimization problem settings: presets, TOML, validation.
//!
//! A problem file or the CLI gives a [`RawConfig`] (every field optional);
//! [`RawConfig::resolve`] fills the rest from the preset and validates it,
//! giving a [`TrajoptConfig`], which is also what a run writes back out.

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::model::Params;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ProblemKind {
    /// From lying on face AB to balancing on corner A (paper III-A).
    SwingUp,
    /// A periodic 90-degree roll over corner A (paper III-B).
    Roll,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// Exact contact: no penetration, exact defects, eps <= 1e-6 at the end.
    Strict,
    /// The paper's slack: pen_max 0.1, defect_tol 0.01, eps 0.01.
    Paper,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Feasibility only.
    None,
    /// sum h u^2.
    Effort,
    /// N h.
    Time,
    /// maximize 1 / (N h) (roll only).
    Speed,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Friction {
    /// -mu ln <= lt <= mu ln (the paper's).
    Cone,
    /// Coulomb friction with maximal dissipation (Posa et al. 2014).
    Coulomb,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    SemiImplicitEuler,
    ExplicitEuler,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FeasibilityStop {
    /// Stop a problem without objective as soon as it is primal feasible.
    Primal,
    /// Add 1e-6 * effort as a regularizing objective and converge normally.
    Regularize,
}

pub use cube_runtime::ipopt::config::{ConfigValue, IpoptConfig, DEFAULT_MUMPS_PIVOT_ORDER};

/// A problem as a user writes it: anything left out comes from the preset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    pub problem: Option<ProblemKind>,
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
    pub guess: Option<PathBuf>,
    pub perturbation_seed: Option<u64>,
    pub perturbation_scale: Option<f64>,
    #[serde(default)]
    pub params: BTreeMap<String, f64>,
    #[serde(default)]
    pub ipopt: IpoptConfig,
}

/// A complete, validated problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajoptConfig {
    pub problem: ProblemKind,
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
    pub guess: Option<PathBuf>,
    /// Perturb the naive guess with this seed (none: the naive guess itself).
    pub perturbation_seed: Option<u64>,
    pub perturbation_scale: f64,
    pub params: BTreeMap<String, f64>,
    pub ipopt: IpoptConfig,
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

fn err(field: &str, message: impl Into<String>) -> ConfigError {
    ConfigError { field: field.to_string(), message: message.into() }
}

fn check_range(field: &str, value: f64, lo: f64, hi: f64, lo_inclusive: bool) -> Result<(), ConfigError> {
    let above = if lo_inclusive { value >= lo } else { value > lo };
    if value.is_finite() && above && value <= hi {
        Ok(())
    } else {
        let open = if lo_inclusive { '[' } else { '(' };
        let hi_s = if hi.is_finite() { format!("{hi}]") } else { "inf)".into() };
        Err(err(field, format!("{value} is outside the allowed range {open}{lo}, {hi_s}")))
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
        take!(problem, preset, knots, objective, friction, integrator, t_min, t_max, t_guess, u_max, f_max, pen_max, defect_tol,
              eps, eps_start, eps_factor, eps_accept, feasibility_stop, guess, perturbation_seed, perturbation_scale);
        self.params.extend(other.params);
        self.ipopt = self.ipopt.merged_with(other.ipopt);
        self
    }

    pub fn resolve(self) -> Result<TrajoptConfig, ConfigError> {
        let problem = self.problem.ok_or_else(|| err("problem", "missing (swing-up or roll)"))?;
        let preset = self.preset.unwrap_or(Preset::Strict);
        let (pen_max, defect_tol, eps, eps_start, eps_accept): (f64, f64, f64, f64, f64) = match preset {
            Preset::Paper => (0.1, 0.01, 0.01, 0.01, 0.01),
            Preset::Strict => (0.0, 0.0, 1e-7, 1e-2, 1e-6),
        };
        let objective_default = match (problem, preset) {
            (ProblemKind::Roll, _) => Objective::Effort,
            (ProblemKind::SwingUp, _) => Objective::None,
        };
        let knots = self.knots.unwrap_or(100);
        let t_min = self.t_min.unwrap_or(0.5);
        let t_max = self.t_max.unwrap_or(15.0);
        let default_guess: f64 = match problem {
            ProblemKind::SwingUp => 2.0,
            ProblemKind::Roll => 2.0,
        };
        // A relaxation the user chose is the one to be met, not the preset's.
        let eps_accept = self.eps_accept.or(self.eps).unwrap_or(eps_accept);
        let eps = self.eps.unwrap_or(eps);
        let c = TrajoptConfig {
            problem,
            preset,
            knots,
            objective: self.objective.unwrap_or(objective_default),
            friction: self.friction.unwrap_or(Friction::Cone),
            integrator: self.integrator.unwrap_or(Integrator::SemiImplicitEuler),
            t_min,
            t_max,
            t_guess: self.t_guess.unwrap_or(default_guess.max(t_min).min(t_max)),
            u_max: self.u_max.unwrap_or(1000.0),
            f_max: self.f_max.unwrap_or(100.0),
            pen_max: self.pen_max.unwrap_or(pen_max),
            defect_tol: self.defect_tol.unwrap_or(defect_tol),
            eps,
            eps_start: self.eps_start.unwrap_or(eps_start.max(eps)),
            eps_factor: self.eps_factor.unwrap_or(0.1),
            eps_accept,
            feasibility_stop: self.feasibility_stop.unwrap_or(FeasibilityStop::Primal),
            guess: self.guess,
            perturbation_seed: self.perturbation_seed,
            perturbation_scale: self.perturbation_scale.unwrap_or(1.0),
            params: self.params,
            ipopt: self.ipopt.with_defaults(),
        };
        c.validate()?;
        Ok(c)
    }
}

impl TrajoptConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.knots == 0 || self.knots > 100_000 {
            return Err(err("knots", format!("{} is outside the allowed range [1, 100000]", self.knots)));
        }
        check_range("t_min", self.t_min, 0.0, f64::INFINITY, false)?;
        check_range("t_max", self.t_max, 0.0, f64::INFINITY, false)?;
        if self.t_min > self.t_max {
            return Err(err("t_min", format!("t_min = {} is above t_max = {}", self.t_min, self.t_max)));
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
        check_range("perturbation_scale", self.perturbation_scale, 0.0, 100.0, true)?;
        if let Some(seed) = self.perturbation_seed {
            // TOML integers are 64-bit signed: a larger seed could not be written back.
            if seed > i64::MAX as u64 {
                return Err(err("perturbation_seed", format!("{seed} is outside the allowed range [0, {}]", i64::MAX)));
            }
        }
        if self.objective == Objective::Speed && self.problem != ProblemKind::Roll {
            return Err(err("objective", "speed is defined for the roll only"));
        }
        self.model_params().map(|_| ())?;
        self.ipopt.validate("ipopt").map_err(|e| err(&e.field, e.message))?;
        Ok(())
    }

    /// Model parameters: defaults with the overrides of `params`.
    pub fn model_params(&self) -> Result<Params, ConfigError> {
        let mut p = Params::default();
        for (name, &value) in &self.params {
            p.set(name, value).map_err(|e| err(&format!("params.{name}"), e.to_string()))?;
        }
        Ok(p)
    }

    /// The relaxations of the continuation, largest first, ending at `eps`.
    pub fn eps_schedule(&self) -> Vec<f64> {
        let mut out = vec![];
        let mut e = self.eps_start;
        while e > self.eps * (1.0 + 1e-9) && out.len() < 50 {
            out.push(e);
            e *= self.eps_factor;
        }
        out.push(self.eps);
        out
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a resolved config serializes")
    }
}
