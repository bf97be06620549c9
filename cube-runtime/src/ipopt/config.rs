//! Ipopt settings as a problem file states them, validated once, and the
//! one mapping from them to the [`IpoptSettings`] of every solve (the eps
//! continuation's stages, the C API, the benchmarks).

use std::collections::BTreeMap;
use std::fmt;

use serde::{Deserialize, Serialize};

use super::{ApplicationStatus, EvalError, IpoptError, IpoptSettings, IpoptSolver, MuStrategy, NlpProblem};

/// A pass-through option value as it is typed in TOML or on a command line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ConfigValue {
    Integer(i64),
    Float(f64),
    Text(String),
}

impl ConfigValue {
    /// `123` is an integer, `1e-8` or `1.5` a float, anything else text.
    pub fn parse(text: &str) -> Self {
        let t = text.trim();
        if let Ok(i) = t.parse::<i64>() {
            ConfigValue::Integer(i)
        } else if let Ok(f) = t.parse::<f64>() {
            ConfigValue::Float(f)
        } else {
            ConfigValue::Text(t.to_string())
        }
    }
}

impl fmt::Display for ConfigValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigValue::Integer(i) => write!(f, "{i}"),
            ConfigValue::Float(x) => write!(f, "{}", crate::fmt_number(*x)),
            ConfigValue::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// MUMPS's ordering unless the user picks one: SCOTCH (3). Measured with
/// Debian's MUMPS 5.5 (README, "Trajectory optimization"): below about
/// N = 200 the automatic choice is 1.4-2x slower per iteration, from there
/// on it picks SCOTCH itself (identical solves).
pub const DEFAULT_MUMPS_PIVOT_ORDER: i64 = 3;

/// Whether the inequality slacks and their multipliers are eliminated from
/// the KKT system before it is factorized (`inertia-ipopt-sys`'s own
/// option, not Ipopt's): about half the rows on a contact transcription and
/// 1.6-2.4x less time per factorization (README, "Trajectory optimization").
///
/// These four defaults are also `ic_ipopt.h`'s, which a solve without a
/// problem file (`IpoptSettings::default()`) gets; here they are written
/// into every problem file so that a run records what it used.
pub const DEFAULT_INEQUALITY_CONDENSING: &str = "yes";

/// Whether an iteration skips the unperturbed factorization that Ipopt
/// tries first when the last iteration's had the wrong inertia
/// (`inertia-ipopt-sys`'s own option): about 0.7 instead of 1 extra
/// factorization per iteration on the nonconvex transcriptions.
pub const DEFAULT_PERTURBATION_MEMORY: &str = "yes";

/// What factorizes the condensed KKT system (`inertia-ipopt-sys`'s own
/// option): `multifrontal`, the library's own LDL^T (1.8-2.6x less time per
/// factorization than MUMPS on these systems), or `mumps`.
pub const DEFAULT_CONDENSED_FACTORIZATION: &str = "multifrontal";

/// The multifrontal factorization's pivot threshold (its multipliers are
/// at most 1 / this): the threshold that Ipopt raises, as it does MUMPS's
/// `mumps_pivtol`, when a solve is not accurate enough.
pub const DEFAULT_MULTIFRONTAL_PIVTOL: f64 = 1e-6;

/// The Ipopt settings a problem may set (`[ipopt]` of a problem file).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IpoptConfig {
    pub tol: Option<f64>,
    pub constr_viol_tol: Option<f64>,
    pub max_iter: Option<u64>,
    pub print_level: Option<i64>,
    pub mu_strategy: Option<String>,
    pub linear_solver: Option<String>,
    /// Any other Ipopt option, passed through as it is typed (integer,
    /// float or string), e.g. `mumps_pivot_order = 5`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub options: BTreeMap<String, ConfigValue>,
}

/// An invalid Ipopt setting, with the field it was given as.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct IpoptConfigError {
    pub field: String,
    pub message: String,
}

impl fmt::Display for IpoptConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for IpoptConfigError {}

fn bad(field: &str, message: impl Into<String>) -> IpoptConfigError {
    IpoptConfigError { field: field.to_string(), message: message.into() }
}

/// Which solve of a continuation the settings are for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StageKind {
    /// From a guess without multipliers.
    Cold,
    /// From the previous stage's primal-dual point.
    Warm,
    /// A failed stage again from its own last iterate, monotone barrier.
    Retry,
}

/// The continuation's iteration limit unless the problem sets one.
pub const DEFAULT_MAX_ITER: u64 = 3000;

impl IpoptConfig {
    /// The problem-independent defaults every problem file shows:
    /// `mumps_pivot_order`, `inequality_condensing`, `perturbation_memory`,
    /// `condensed_factorization` and `multifrontal_pivtol` unless another
    /// linear solver is chosen.
    pub fn with_defaults(mut self) -> Self {
        let mumps = self.linear_solver.as_deref().is_none_or(|s| s == "mumps");
        if mumps {
            self.options.entry("mumps_pivot_order".into()).or_insert(ConfigValue::Integer(DEFAULT_MUMPS_PIVOT_ORDER));
            self.options
                .entry("inequality_condensing".into())
                .or_insert(ConfigValue::Text(DEFAULT_INEQUALITY_CONDENSING.into()));
            self.options
                .entry("perturbation_memory".into())
                .or_insert(ConfigValue::Text(DEFAULT_PERTURBATION_MEMORY.into()));
            self.options
                .entry("condensed_factorization".into())
                .or_insert(ConfigValue::Text(DEFAULT_CONDENSED_FACTORIZATION.into()));
            self.options
                .entry("multifrontal_pivtol".into())
                .or_insert(ConfigValue::Float(DEFAULT_MULTIFRONTAL_PIVTOL));
        }
        self
    }

    /// Fields set in `other` win.
    pub fn merged_with(mut self, other: IpoptConfig) -> IpoptConfig {
        macro_rules! take {
            ($($f:ident),*) => { $( if other.$f.is_some() { self.$f = other.$f; } )* };
        }
        take!(tol, constr_viol_tol, max_iter, print_level, mu_strategy, linear_solver);
        self.options.extend(other.options);
        self
    }

    /// One `NAME=VALUE` as a command line gives it: the typed settings by
    /// their fields, anything else as a pass-through option. A setting given
    /// twice is an error, so that no value silently wins over another.
    pub fn set_option(&mut self, name: &str, value: ConfigValue) -> Result<(), IpoptConfigError> {
        let field = format!("ipopt.{name}");
        let twice = || bad(&field, "is given twice; give it once");
        let float = |v: &ConfigValue| match v {
            ConfigValue::Float(x) => Ok(*x),
            ConfigValue::Integer(i) => Ok(*i as f64),
            ConfigValue::Text(t) => Err(bad(&field, format!("{t:?} is not a number"))),
        };
        let int = |v: &ConfigValue| match v {
            ConfigValue::Integer(i) => Ok(*i),
            other => Err(bad(&field, format!("{other} is not an integer"))),
        };
        let text = |v: &ConfigValue| match v {
            ConfigValue::Text(t) => Ok(t.clone()),
            other => Err(bad(&field, format!("{other} is not a name"))),
        };
        fn put<T>(slot: &mut Option<T>, value: T, twice: impl Fn() -> IpoptConfigError) -> Result<(), IpoptConfigError> {
            if slot.is_some() {
                return Err(twice());
            }
            *slot = Some(value);
            Ok(())
        }
        match name {
            "tol" => put(&mut self.tol, float(&value)?, twice),
            "constr_viol_tol" => put(&mut self.constr_viol_tol, float(&value)?, twice),
            "max_iter" => {
                let m = int(&value)?;
                let m = u64::try_from(m).map_err(|_| bad(&field, format!("{m} is outside the allowed range [1, {}]", i32::MAX)))?;
                put(&mut self.max_iter, m, twice)
            }
            "print_level" => put(&mut self.print_level, int(&value)?, twice),
            "mu_strategy" => put(&mut self.mu_strategy, text(&value)?, twice),
            "linear_solver" => put(&mut self.linear_solver, text(&value)?, twice),
            _ => {
                if self.options.insert(name.to_string(), value).is_some() {
                    return Err(twice());
                }
                Ok(())
            }
        }
    }

    /// Ranges that Ipopt itself does not check (NaN and infinite values pass
    /// its range tests and then hang the linear solver), and values that
    /// cannot reach Ipopt's 32-bit integers. `prefix` names the table, e.g.
    /// `"ipopt"`.
    pub fn validate(&self, prefix: &str) -> Result<(), IpoptConfigError> {
        let field = |name: &str| format!("{prefix}.{name}");
        for (name, value) in [("tol", self.tol), ("constr_viol_tol", self.constr_viol_tol)] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                    return Err(bad(&field(name), format!("{} is outside the allowed range (0, 1]", crate::fmt_number(v))));
                }
            }
        }
        if let Some(m) = self.max_iter {
            if m == 0 || m > i32::MAX as u64 {
                return Err(bad(&field("max_iter"), format!("{m} is outside the allowed range [1, {}]", i32::MAX)));
            }
        }
        if let Some(level) = self.print_level {
            if !(0..=12).contains(&level) {
                return Err(bad(&field("print_level"), format!("{level} is outside the allowed range [0, 12]")));
            }
        }
        if let Some(m) = &self.mu_strategy {
            if m != "adaptive" && m != "monotone" {
                return Err(bad(&field("mu_strategy"), format!("{m:?} is not one of \"adaptive\", \"monotone\"")));
            }
        }
        for (name, value) in &self.options {
            let f = field(&format!("options.{name}"));
            if ["tol", "constr_viol_tol", "max_iter", "print_level", "mu_strategy", "linear_solver"].contains(&name.as_str()) {
                return Err(bad(&f, format!("set `{}` instead, so that one value is used", field(name))));
            }
            match value {
                ConfigValue::Integer(i) if i32::try_from(*i).is_err() => {
                    return Err(bad(&f, format!("{i} is outside Ipopt's integer range [{}, {}]", i32::MIN, i32::MAX)))
                }
                ConfigValue::Float(x) if !x.is_finite() => return Err(bad(&f, format!("{x} is not a finite number"))),
                ConfigValue::Text(s) if s.contains('\0') => return Err(bad(&f, "contains a NUL byte")),
                _ => {}
            }
        }
        Ok(())
    }

    /// The settings of one continuation stage. Everything the problem sets
    /// is applied after the stage's own choices, so the problem wins.
    pub fn stage_settings(&self, stage: StageKind) -> IpoptSettings {
        let viol_tol = self.constraint_tolerance();
        let mut settings = IpoptSettings::default()
            .tol(self.tol.unwrap_or(1e-8))
            .constr_viol_tol(viol_tol)
            .acceptable_tol(1e-5)
            .acceptable_iter(15)
            .max_iter(self.max_iter.unwrap_or(DEFAULT_MAX_ITER) as usize)
            .print_level(self.print_level.unwrap_or(0) as i32)
            .option("acceptable_constr_viol_tol", viol_tol);
        settings = match (stage, self.mu_strategy.as_deref()) {
            (StageKind::Retry, _) | (_, Some("monotone")) => settings.mu_strategy(MuStrategy::Monotone),
            _ => settings.mu_strategy(MuStrategy::Adaptive),
        };
        if let Some(ls) = &self.linear_solver {
            settings = settings.linear_solver(ls.clone());
        }
        for (name, value) in &self.options {
            settings = match value {
                // The range was checked by `validate`.
                ConfigValue::Integer(i) => settings.option(name.clone(), i32::try_from(*i).unwrap_or(i32::MAX)),
                ConfigValue::Float(f) => settings.option(name.clone(), *f),
                ConfigValue::Text(s) => settings.option(name.clone(), s.clone()),
            };
        }
        match stage {
            StageKind::Retry => settings.mu_init(1e-2),
            StageKind::Warm => settings.tight_warm_start(1e-6).mu_init(1e-6),
            StageKind::Cold => settings,
        }
    }

    /// The primal feasibility a stage is stopped on (a problem without
    /// objective) and that its result is judged by.
    pub fn constraint_tolerance(&self) -> f64 {
        self.constr_viol_tol.unwrap_or(1e-9)
    }

    /// Let Ipopt judge every setting (unknown names, values outside
    /// Ipopt's ranges, a linear solver that is not installed) on a
    /// one-variable problem, in microseconds, before any real work.
    pub fn check_with_ipopt(&self) -> Result<(), IpoptConfigError> {
        let refused = |what: String| bad("ipopt", format!("Ipopt refused the settings: {what}"));
        if self.accepted_by_ipopt().map_err(refused)? {
            return Ok(());
        }
        // Name the setting: each one alone on the probe (microseconds each).
        for (name, shown, single) in self.one_by_one() {
            if !single.accepted_by_ipopt().unwrap_or(false) {
                let why = match name.as_str() {
                    "linear_solver" => "is not a linear solver this Ipopt has (it has mumps)",
                    "output_file" => "is a file Ipopt cannot create",
                    _ => "is refused by Ipopt: an option it does not know, or a value outside its range or of the wrong type",
                };
                return Err(bad(&format!("ipopt.{name}"), format!("{shown} {why} (print_level = 5 shows Ipopt's own message)")));
            }
        }
        Err(refused(
            "Invalid_Option before the first iteration, although each setting alone is accepted (run with print_level = 5 for Ipopt's own message)".into(),
        ))
    }

    fn accepted_by_ipopt(&self) -> Result<bool, String> {
        let settings = self.stage_settings(StageKind::Retry).option("print_level", 0).option("max_iter", 0);
        match IpoptSolver::new(settings).solve(&mut OptionProbe, None) {
            Ok(result) => Ok(result.status != ApplicationStatus::InvalidOption),
            Err(IpoptError::InvalidOption { .. }) => Ok(false),
            Err(e) => Err(e.to_string()),
        }
    }

    /// Every setting given, each as a configuration of its own.
    fn one_by_one(&self) -> Vec<(String, String, IpoptConfig)> {
        let mut out = vec![];
        macro_rules! each {
            ($($f:ident),*) => { $( if let Some(v) = &self.$f {
                out.push((stringify!($f).to_string(), format!("{v:?}"), IpoptConfig { $f: self.$f.clone(), ..IpoptConfig::default() }));
            } )* };
        }
        each!(tol, constr_viol_tol, max_iter, print_level, mu_strategy, linear_solver);
        for (name, value) in &self.options {
            let mut single = IpoptConfig::default();
            single.options.insert(name.clone(), value.clone());
            out.push((name.clone(), value.to_string(), single));
        }
        out
    }
}

/// One variable, no constraints: min (x - 1)^2.
struct OptionProbe;

impl NlpProblem for OptionProbe {
    fn num_variables(&self) -> usize {
        1
    }
    fn num_constraints(&self) -> usize {
        0
    }
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64], _: &mut [f64], _: &mut [f64]) {
        x_l[0] = f64::NEG_INFINITY;
        x_u[0] = f64::INFINITY;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x[0] = 0.0;
    }
    fn jacobian_nnz(&self) -> usize {
        0
    }
    fn jacobian_structure(&self, _: &mut [i32], _: &mut [i32]) {}
    fn hessian_nnz(&self) -> usize {
        1
    }
    fn hessian_structure(&self, rows: &mut [i32], cols: &mut [i32]) {
        rows[0] = 0;
        cols[0] = 0;
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Result<f64, EvalError> {
        Ok((x[0] - 1.0).powi(2))
    }
    fn gradient(&mut self, x: &[f64], _: bool, grad: &mut [f64]) -> Result<(), EvalError> {
        grad[0] = 2.0 * (x[0] - 1.0);
        Ok(())
    }
    fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
    fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Result<(), EvalError> {
        Ok(())
    }
    fn hessian_values(&mut self, _: &[f64], _: bool, obj_factor: f64, _: &[f64], _: bool, values: &mut [f64]) -> Result<(), EvalError> {
        values[0] = 2.0 * obj_factor;
        Ok(())
    }
}
