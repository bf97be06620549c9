//! What a trajectory-optimization problem says about itself: the small
//! trait a model's problem definitions implement, and the data it gives
//! the transcription.

use std::fmt;

use super::config::{ProblemDefaults, TrajoptConfig};
use super::guess::naive_guess;
use crate::model::ModelInfo;
use crate::params::ParamValues;
use crate::trajectory::Trajectory;

/// A contact held where it is at knot `from` for the knots `from..=to`
/// (both coordinates).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pin {
    pub contact: usize,
    pub from: usize,
    pub to: usize,
}

/// Bounds on one state at every knot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateBound {
    pub state: usize,
    pub lower: f64,
    pub upper: f64,
}

/// A cost toward a state at every knot after the first (a receding
/// horizon's): `sum_k sum_i w_i (s_k,i - target_i)^2` with the terminal
/// weights at the last knot, plus `input_weight` times the effort.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetCost {
    pub state: Vec<f64>,
    pub stage_weights: Vec<f64>,
    pub terminal_weights: Vec<f64>,
    pub input_weight: f64,
}

/// Boundary conditions, pins and bounds of one problem for one model.
#[derive(Clone, Debug, PartialEq)]
pub struct ProblemSpec {
    /// Per state: the value it is fixed to at knot 0, or free.
    pub start: Vec<Option<f64>>,
    /// Per state: the value it is fixed to at knot N, or free.
    pub end: Vec<Option<f64>>,
    /// Bounds at every knot (on top of the start and end values).
    pub state_bounds: Vec<StateBound>,
    /// Per input: `(lower, upper)` on every interval. A brake whose bounds
    /// are not both 0 brings the model's `brake_power` rows (<= 0) into
    /// the transcription.
    pub input_bounds: Vec<(f64, f64)>,
    pub pins: Vec<Pin>,
    /// States with `s_N = s_0` (e.g. the velocities of a periodic gait).
    pub periodic: Vec<usize>,
    /// The contact that carries the weight in the naive guess (none: no
    /// force in the guess).
    pub weight_on: Option<usize>,
    /// A cost toward a state, on top of the configured objective (none
    /// for the benchmark problems).
    pub target: Option<TargetCost>,
}

impl ProblemSpec {
    /// Free start and end, motors within `+-u_max`, brakes released
    /// (fixed at 0: a problem that brakes says so), nothing pinned.
    pub fn free(model: &ModelInfo, u_max: f64) -> Self {
        let nx = model.dims.nx;
        ProblemSpec {
            start: vec![None; nx],
            end: vec![None; nx],
            state_bounds: vec![],
            input_bounds: (0..model.dims.nu).map(|i| if model.is_brake(i) { (0.0, 0.0) } else { (-u_max, u_max) }).collect(),
            pins: vec![],
            periodic: vec![],
            weight_on: None,
            target: None,
        }
    }

    /// Everything indexes the model's states, inputs and contacts, and every
    /// value is a number.
    pub fn check(&self, model: &ModelInfo, knots: usize) -> Result<(), String> {
        let d = model.dims;
        if self.start.len() != d.nx || self.end.len() != d.nx || self.input_bounds.len() != d.nu {
            return Err(format!("start/end need {} states and input_bounds {} inputs", d.nx, d.nu));
        }
        let finite = |v: &Option<f64>| v.is_none_or(f64::is_finite);
        if !self.start.iter().chain(&self.end).all(finite) {
            return Err("a start or end value is not finite".into());
        }
        for b in &self.state_bounds {
            if b.state >= d.nx || b.lower.is_nan() || b.upper.is_nan() || b.lower > b.upper {
                return Err(format!("state bound {b:?} is not a range of a state"));
            }
        }
        for (i, &(lo, hi)) in self.input_bounds.iter().enumerate() {
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(format!("input {} has the bounds [{lo}, {hi}]", model.input_names[i]));
            }
        }
        for p in &self.pins {
            if p.contact >= d.n_contacts || p.from > p.to || p.to > knots {
                return Err(format!("pin {p:?} is not a contact held over knots within 0..={knots}"));
            }
        }
        if let Some(tc) = &self.target {
            let finite = |v: &[f64]| v.len() == d.nx && v.iter().all(|x| x.is_finite());
            if !finite(&tc.state) || !finite(&tc.stage_weights) || !finite(&tc.terminal_weights) || !tc.input_weight.is_finite() || tc.input_weight < 0.0 {
                return Err(format!("the target cost needs {} finite states and weights and a finite input weight >= 0", d.nx));
            }
        }
        if self.periodic.iter().any(|&i| i >= d.nx) || self.weight_on.is_some_and(|c| c >= d.n_contacts) {
            return Err("a periodic state or the weight's contact is out of range".into());
        }
        Ok(())
    }
}

/// Why a problem cannot be posed for a model (e.g. no resting pose exists
/// for the parameters, or the body's symmetry makes a periodic gait
/// ill-posed).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProblemError {
    pub problem: String,
    pub model: &'static str,
    pub message: String,
}

impl fmt::Display for ProblemError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "problem {} of model {}: {}", self.problem, self.model, self.message)
    }
}

impl std::error::Error for ProblemError {}

/// A trajectory-optimization problem of a model: what a model's problem
/// definitions implement. Everything about the model comes from its
/// generated functions and parameters (poses from [`crate::equilibrium`],
/// never literals).
pub trait Problem: Sync {
    /// The name a command line and a problem file use (`swing-up`).
    fn name(&self) -> &'static str;
    /// One line for `--help` and listings.
    fn about(&self) -> &'static str;
    /// What the problem's settings default to.
    fn defaults(&self) -> ProblemDefaults;
    /// Whether the problem can be posed on `model` at all (e.g. a jump by
    /// braking needs a brake); the error says what is missing.
    fn poses(&self, model: &ModelInfo) -> Result<(), String> {
        let _ = model;
        Ok(())
    }
    /// Boundary conditions, pins and bounds for these parameters and settings.
    fn spec(&self, params: &ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError>;
    /// The initial guess; by default the naive guess of FORMULATION.md
    /// (straight lines between the boundary values over `t_guess`).
    fn guess(&self, params: &ParamValues, cfg: &TrajoptConfig, spec: &ProblemSpec) -> Trajectory {
        naive_guess(params, cfg, spec)
    }
    /// What the problem reports of a solution beside the generic figures
    /// (the jump-up: its spin-up, brake and upright times), where it has
    /// such figures and they can be read off `trajectory`.
    fn report(&self, params: &ParamValues, trajectory: &Trajectory) -> Option<SolutionReport> {
        let _ = (params, trajectory);
        None
    }
}

/// A problem's own figures of a solution ([`Problem::report`]).
#[derive(Clone, Debug, PartialEq)]
pub struct SolutionReport {
    /// What the figures are of, one word (`jump`).
    pub label: &'static str,
    /// One line for the terminal.
    pub text: String,
    /// The same figures by name, for a run's summary.
    pub fields: serde_json::Value,
}
