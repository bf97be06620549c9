//! Ipopt options: typed common ones plus a pass-through for the rest.

use std::ffi::CString;
use std::fmt;

use super::IpoptError;

/// A value for an Ipopt option. Ipopt options are typed: passing an integer
/// for a numeric option (e.g. `tol`) is rejected, so use `1.0`, not `1`.
#[derive(Clone, Debug, PartialEq)]
pub enum OptionValue {
    /// A string option (e.g. `mu_strategy`).
    Str(String),
    /// An integer option (e.g. `max_iter`).
    Int(i32),
    /// A numeric option (e.g. `tol`).
    Num(f64),
}

impl From<&str> for OptionValue {
    fn from(value: &str) -> Self {
        OptionValue::Str(value.to_owned())
    }
}

impl From<String> for OptionValue {
    fn from(value: String) -> Self {
        OptionValue::Str(value)
    }
}

impl From<i32> for OptionValue {
    fn from(value: i32) -> Self {
        OptionValue::Int(value)
    }
}

impl From<f64> for OptionValue {
    fn from(value: f64) -> Self {
        OptionValue::Num(value)
    }
}

impl fmt::Display for OptionValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OptionValue::Str(s) => f.write_str(s),
            OptionValue::Int(i) => write!(f, "{i}"),
            OptionValue::Num(x) => write!(f, "{x:e}"),
        }
    }
}

/// Ipopt's barrier-parameter update strategy (`mu_strategy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum MuStrategy {
    /// Fiacco–McCormick monotone decrease (Ipopt's default).
    #[default]
    Monotone,
    /// Adaptive update; often fewer iterations on well-scaled problems.
    Adaptive,
}

impl MuStrategy {
    /// The option value Ipopt expects.
    pub fn as_str(self) -> &'static str {
        match self {
            MuStrategy::Monotone => "monotone",
            MuStrategy::Adaptive => "adaptive",
        }
    }
}

/// Options for a solve.
///
/// Fields left `None` keep Ipopt's own default, so this struct never silently
/// changes Ipopt's behaviour across Ipopt versions. Two options are always
/// set: `sb = yes` (no copyright banner on stdout) and `option_file_name = ""`
/// (Ipopt would otherwise read `./ipopt.opt` from whatever the current
/// directory is); both can be overridden with [`option`](Self::option).
///
/// ```
/// use cube_runtime::ipopt::{IpoptSettings, MuStrategy};
///
/// let settings = IpoptSettings::default()
///     .tol(1e-9)
///     .max_iter(200)
///     .mu_strategy(MuStrategy::Adaptive)
///     .option("bound_push", 1e-6);
/// assert_eq!(settings.max_iter, Some(200));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IpoptSettings {
    /// `tol`: relative convergence tolerance (Ipopt default 1e-8).
    pub tol: Option<f64>,
    /// `max_iter`: iteration limit (Ipopt default 3000).
    pub max_iter: Option<usize>,
    /// `acceptable_tol`: tolerance of the "acceptable" stop (default 1e-6).
    pub acceptable_tol: Option<f64>,
    /// `acceptable_iter`: consecutive acceptable iterations before stopping
    /// there (default 15; 0 disables the acceptable stop).
    pub acceptable_iter: Option<usize>,
    /// `constr_viol_tol`: absolute constraint violation tolerance (default 1e-4).
    pub constr_viol_tol: Option<f64>,
    /// `mu_strategy` (default monotone).
    pub mu_strategy: Option<MuStrategy>,
    /// `mu_init`: initial barrier parameter (default 0.1).
    pub mu_init: Option<f64>,
    /// `print_level`: 0 to 12. The default here is 0 (silent), not Ipopt's 5,
    /// because an embedded solver should not write to stdout.
    pub print_level: i32,
    /// `max_cpu_time` in seconds (default 1e6). The wall-clock limit is
    /// `max_wall_time`, through [`IpoptSettings::option`].
    pub max_cpu_time: Option<f64>,
    /// `linear_solver`: `"mumps"`, the only one this build has and its
    /// default (`None`). Others are refused as an invalid option.
    pub linear_solver: Option<String>,
    /// `warm_start_bound_push` (default 1e-3): how far a warm-started `x` is
    /// pushed inside its bounds. Small values keep the warm point.
    pub warm_start_bound_push: Option<f64>,
    /// `warm_start_bound_frac` (default 1e-3).
    pub warm_start_bound_frac: Option<f64>,
    /// `warm_start_slack_bound_push` (default 1e-3).
    pub warm_start_slack_bound_push: Option<f64>,
    /// `warm_start_slack_bound_frac` (default 1e-3).
    pub warm_start_slack_bound_frac: Option<f64>,
    /// `warm_start_mult_bound_push` (default 1e-3): lower limit for warm
    /// bound multipliers.
    pub warm_start_mult_bound_push: Option<f64>,
    /// `warm_start_mult_init_max` (default 1e6): warm constraint multipliers
    /// larger than this are discarded.
    pub warm_start_mult_init_max: Option<f64>,
    /// Any other Ipopt options, applied after everything above (so they win),
    /// in order.
    pub options: Vec<(String, OptionValue)>,
}

impl IpoptSettings {
    /// Set `tol`.
    pub fn tol(mut self, tol: f64) -> Self {
        self.tol = Some(tol);
        self
    }

    /// Set `max_iter`.
    pub fn max_iter(mut self, max_iter: usize) -> Self {
        self.max_iter = Some(max_iter);
        self
    }

    /// Set `acceptable_tol`.
    pub fn acceptable_tol(mut self, tol: f64) -> Self {
        self.acceptable_tol = Some(tol);
        self
    }

    /// Set `acceptable_iter`.
    pub fn acceptable_iter(mut self, iters: usize) -> Self {
        self.acceptable_iter = Some(iters);
        self
    }

    /// Set `constr_viol_tol`.
    pub fn constr_viol_tol(mut self, tol: f64) -> Self {
        self.constr_viol_tol = Some(tol);
        self
    }

    /// Set `mu_strategy`.
    pub fn mu_strategy(mut self, strategy: MuStrategy) -> Self {
        self.mu_strategy = Some(strategy);
        self
    }

    /// Set `mu_init`.
    pub fn mu_init(mut self, mu: f64) -> Self {
        self.mu_init = Some(mu);
        self
    }

    /// Set `print_level` (0..=12; 5 is Ipopt's usual iteration log).
    pub fn print_level(mut self, level: i32) -> Self {
        self.print_level = level;
        self
    }

    /// Set `max_cpu_time` (seconds).
    pub fn max_cpu_time(mut self, seconds: f64) -> Self {
        self.max_cpu_time = Some(seconds);
        self
    }

    /// Set `linear_solver`.
    pub fn linear_solver(mut self, solver: impl Into<String>) -> Self {
        self.linear_solver = Some(solver.into());
        self
    }

    /// Set `warm_start_bound_push`.
    pub fn warm_start_bound_push(mut self, push: f64) -> Self {
        self.warm_start_bound_push = Some(push);
        self
    }

    /// Set `warm_start_bound_frac`.
    pub fn warm_start_bound_frac(mut self, frac: f64) -> Self {
        self.warm_start_bound_frac = Some(frac);
        self
    }

    /// Set `warm_start_slack_bound_push`.
    pub fn warm_start_slack_bound_push(mut self, push: f64) -> Self {
        self.warm_start_slack_bound_push = Some(push);
        self
    }

    /// Set `warm_start_slack_bound_frac`.
    pub fn warm_start_slack_bound_frac(mut self, frac: f64) -> Self {
        self.warm_start_slack_bound_frac = Some(frac);
        self
    }

    /// Set `warm_start_mult_bound_push`.
    pub fn warm_start_mult_bound_push(mut self, push: f64) -> Self {
        self.warm_start_mult_bound_push = Some(push);
        self
    }

    /// Set `warm_start_mult_init_max`.
    pub fn warm_start_mult_init_max(mut self, max: f64) -> Self {
        self.warm_start_mult_init_max = Some(max);
        self
    }

    /// Set all five warm-start push/frac options to `push`. A re-solve from a
    /// converged point wants a small value: with Ipopt's 1e-3 defaults the
    /// warm point is moved far enough inside its bounds to cost iterations.
    pub fn tight_warm_start(self, push: f64) -> Self {
        self.warm_start_bound_push(push)
            .warm_start_bound_frac(push)
            .warm_start_slack_bound_push(push)
            .warm_start_slack_bound_frac(push)
            .warm_start_mult_bound_push(push)
    }

    /// Pass any Ipopt option through. The value's type must match the
    /// option's (`1e-6` for numeric options, `5` for integer ones, `"yes"` for
    /// string ones); a mismatch or an unknown name makes
    /// [`IpoptSolver::solve`](super::IpoptSolver::solve) return
    /// [`IpoptError::InvalidOption`].
    pub fn option(mut self, name: impl Into<String>, value: impl Into<OptionValue>) -> Self {
        self.options.push((name.into(), value.into()));
        self
    }

    /// Every option to hand to Ipopt, in order, converted for C.
    /// `warm_start_init_point` is added when the solve has warm duals.
    pub(crate) fn to_c_options(&self, warm_duals: bool) -> Result<Vec<COption>, IpoptError> {
        let mut list: Vec<(String, OptionValue)> = vec![
            ("print_level".into(), OptionValue::Int(self.print_level)),
            ("sb".into(), "yes".into()),
            ("option_file_name".into(), "".into()),
        ];
        let mut num = |name: &str, value: Option<f64>| {
            if let Some(v) = value {
                list.push((name.into(), OptionValue::Num(v)));
            }
        };
        num("tol", self.tol);
        num("acceptable_tol", self.acceptable_tol);
        num("constr_viol_tol", self.constr_viol_tol);
        num("mu_init", self.mu_init);
        num("max_cpu_time", self.max_cpu_time);
        num("warm_start_bound_push", self.warm_start_bound_push);
        num("warm_start_bound_frac", self.warm_start_bound_frac);
        num(
            "warm_start_slack_bound_push",
            self.warm_start_slack_bound_push,
        );
        num(
            "warm_start_slack_bound_frac",
            self.warm_start_slack_bound_frac,
        );
        num(
            "warm_start_mult_bound_push",
            self.warm_start_mult_bound_push,
        );
        num("warm_start_mult_init_max", self.warm_start_mult_init_max);
        for (name, value) in [
            ("max_iter", self.max_iter),
            ("acceptable_iter", self.acceptable_iter),
        ] {
            if let Some(v) = value {
                let v = i32::try_from(v).map_err(|_| IpoptError::InvalidOption {
                    name: name.into(),
                    value: v.to_string(),
                    reason: "does not fit Ipopt's 32-bit integer",
                })?;
                list.push((name.into(), OptionValue::Int(v)));
            }
        }
        if let Some(strategy) = self.mu_strategy {
            list.push(("mu_strategy".into(), strategy.as_str().into()));
        }
        if let Some(solver) = &self.linear_solver {
            list.push(("linear_solver".into(), solver.as_str().into()));
        }
        if warm_duals {
            list.push(("warm_start_init_point".into(), "yes".into()));
        }
        // The solver projects the final point into the original bounds
        // itself (`SolveResult::x`) and keeps Ipopt's own point beside it
        // (`SolveResult::x_unprojected`): the constraint values Ipopt
        // certified belong to the latter. A user's setting still wins.
        list.push(("honor_original_bounds".into(), "no".into()));
        list.extend(self.options.iter().cloned());

        list.into_iter()
            .map(|(name, value)| COption::new(name, value))
            .collect()
    }
}

/// One option ready for the `cnlp_add_*_option` calls.
pub(crate) struct COption {
    /// The name as given, for error messages.
    pub(crate) name: String,
    /// The value as text, for error messages.
    pub(crate) shown: String,
    pub(crate) c_name: CString,
    pub(crate) value: CValue,
}

/// An option value in the form the C calls take.
pub(crate) enum CValue {
    Str(CString),
    Int(i32),
    Num(f64),
}

impl COption {
    fn new(name: String, value: OptionValue) -> Result<Self, IpoptError> {
        let shown = value.to_string();
        let nul_error = || IpoptError::InvalidOption {
            name: name.clone(),
            value: shown.clone(),
            reason: "contains a NUL byte",
        };
        let c_name = CString::new(name.as_str()).map_err(|_| nul_error())?;
        let value = match value {
            OptionValue::Str(s) => CValue::Str(CString::new(s).map_err(|_| nul_error())?),
            OptionValue::Int(i) => CValue::Int(i),
            OptionValue::Num(x) => CValue::Num(x),
        };
        Ok(Self {
            name,
            shown,
            c_name,
            value,
        })
    }
}
