//! The closed-loop tasks a model's problem definitions describe: what the
//! generic runs of [`super::runs`] need to know of a model, and nothing
//! else. A model family (the cube's polygons with a wheel, the hopper)
//! implements [`Balancing`] and lists its trajectory-optimization
//! problems in a [`Family`]; the balance, tracking and reference-free
//! runs are then the same code for every model.

use crate::control::closed_loop::Criteria;
use crate::control::contact_implicit::HorizonSolve;
use crate::control::pinned::PinnedCoordinates;
use crate::control::Pd;
use crate::equilibrium::RestingPose;
use crate::trajopt::Problem;
use crate::{ModelInfo, ParamValues};

/// What a balance controller's defaults are for a model.
#[derive(Clone, Debug, PartialEq)]
pub struct BalanceDefaults {
    /// Weights of the reduced state, by name (physical units).
    pub state_weights: Vec<(String, f64)>,
    pub input_weights: Vec<(String, f64)>,
    /// Per input `(lower, upper)`.
    pub input_limits: Vec<(f64, f64)>,
}

/// How a model tracks a trajectory-optimization reference to its balance.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingDefaults {
    /// The trajectory-optimization problem (of the model's family) whose
    /// solution is the reference.
    pub problem: &'static str,
    pub reference_u_max: f64,
    pub reference_t_min: f64,
    /// The reference's guess lasts the midpoint of its T bounds.
    pub reference_t_max: f64,
    pub reference_knots: usize,
    /// The reference is planned with this fraction of the friction coefficient.
    pub reference_friction_fraction: f64,
    /// Per reduced state (kept positions, then rates).
    pub state_weights: Vec<f64>,
    pub input_weights: Vec<f64>,
    pub terminal_factor: f64,
    pub friction_margin: f64,
    pub handover_tolerance: f64,
    /// Slack of the tracking MPC's cone rows and its least normal force,
    /// as fractions of the reference's normal force.
    pub cone_slack: f64,
    pub min_normal_fraction: f64,
}

/// Balancing a model at rest on one contact: the closed-loop task of a
/// model's problem definitions. Everything model-specific the controllers
/// and the closed loop need, and nothing else.
pub trait Balancing: Sync {
    /// The pinned contact and the coordinates of its motion.
    fn coordinates(&self, model: &ModelInfo) -> Result<PinnedCoordinates, String>;
    /// The resting pose the controllers hold (computed from the model).
    fn rest(&self, params: &ParamValues) -> Result<RestingPose, String>;
    /// The start of a balance run: at rest, `offset` away from the resting
    /// pose, the contact on the ground.
    fn start(&self, params: &ParamValues, rest: &RestingPose, offset: f64) -> Result<Vec<f64>, String>;
    /// When a run counts as balanced.
    fn criteria(&self, model: &ModelInfo, rest: &RestingPose, deadline: f64) -> Result<Criteria, String>;
    /// Weights and input limits of the balance controllers.
    fn defaults(&self, u_max: f64) -> BalanceDefaults;
    /// A PD baseline, where the model has one.
    fn pd(&self, model: &ModelInfo, rest: &RestingPose, u_max: f64, dt: f64) -> Option<Pd> {
        let _ = (model, rest, u_max, dt);
        None
    }
    /// The direction of the pushes of a robustness sweep (a generalized impulse of unit size).
    fn push_direction(&self, model: &ModelInfo) -> Vec<f64>;
    /// The parameters a robustness sweep mismatches.
    fn mismatch_params(&self) -> &'static [&'static str];
    /// Near the resting pose, where a swing-up or jump-up hands over to
    /// the balance MPC (and a run's "near the upright" time is taken):
    /// `(tolerance, rate_tolerance)` on the kept positions and their rates.
    fn near_rest(&self) -> (f64, f64);
    /// Tracking a reference to the balance, where the model has it.
    fn tracking(&self) -> Option<TrackingDefaults> {
        None
    }
    /// The swing-up by the contact-implicit MPC alone, where the model has it.
    fn reference_free(&self) -> Option<ReferenceFreeDefaults> {
        None
    }
}

/// How a model swings up with the contact-implicit MPC and no reference:
/// from the start of a trajectory-optimization problem toward its end
/// (the problem's fixed end values are the target; its pinned contact, if
/// any, is held in every plan).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceFreeDefaults {
    /// The trajectory-optimization problem (of the model's family).
    pub problem: &'static str,
    pub solve: HorizonSolve,
    /// Weights of the full state's entries by name (the rest 0).
    pub state_weights: Vec<(&'static str, f64)>,
    pub terminal_factor: f64,
    pub input_weight: f64,
    /// The plans use this fraction of the friction coefficient.
    pub friction_fraction: f64,
    /// Perturbed starts of the robustness table: (state name, added value).
    pub perturbed_starts: Vec<Vec<(&'static str, f64)>>,
    /// When the balance MPC takes over: `(tolerance, rate_tolerance)` on the
    /// kept positions and their rates.
    pub handover: (f64, f64),
    /// The balance MPC's weights after the handover (by reduced-state name;
    /// the rest are the balance task's).
    pub handover_state_weights: Vec<(&'static str, f64)>,
}

/// The problem definitions of a family of models: its trajectory-
/// optimization problems and its balance task. A model of the family
/// poses those of the problems that apply to it ([`Problem::poses`]).
#[derive(Clone, Copy)]
pub struct Family {
    pub problems: &'static [&'static dyn Problem],
    pub balance: Option<&'static dyn Balancing>,
}

impl std::fmt::Debug for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.problems.iter().map(|p| p.name()).collect();
        f.debug_struct("Family").field("problems", &names).field("balance", &self.balance.is_some()).finish()
    }
}

impl Family {
    /// The problems `model` can pose.
    pub fn problems_of(&self, model: &ModelInfo) -> Vec<&'static dyn Problem> {
        self.problems.iter().copied().filter(|p| p.poses(model).is_ok()).collect()
    }

    /// A problem of `model` by name; the error lists what the model has,
    /// or says why the family's problem of that name does not apply.
    pub fn problem(&self, model: &ModelInfo, name: &str) -> Result<&'static dyn Problem, LookupError> {
        if let Some(p) = self.problems.iter().copied().find(|p| p.name() == name) {
            p.poses(model).map_err(|reason| LookupError::NotPosed { problem: p.name(), model: model.name, reason })?;
            return Ok(p);
        }
        Err(LookupError::no_such_problem(model, name, &self.problems_of(model)))
    }

    /// The balance task, or an error naming the model.
    pub fn balancing(&self, model: &ModelInfo) -> Result<&'static dyn Balancing, LookupError> {
        self.balance.ok_or(LookupError::NoBalanceTask { model: model.name })
    }

    /// What the commands can do with `model` (`trajopt hop, mpc balance`
    /// for the hopper), for the message of one it cannot.
    pub fn offers(family: Option<&Family>, model: &ModelInfo) -> String {
        let problems = family.map_or(vec![], |f| f.problems_of(model));
        let mut out: Vec<String> = problems.iter().map(|p| format!("trajopt {}", p.name())).collect();
        if let Some(b) = family.and_then(|f| f.balance) {
            out.push("mpc balance".into());
            if b.tracking().is_some() {
                out.push("mpc swing-up".into());
            }
            if b.reference_free().is_some() {
                out.push("mpc swing-up --reference none".into());
            }
            if !model.brakes.is_empty() && problems.iter().any(|p| p.name() == "jump-up") {
                out.push("mpc jump-up".into());
            }
        }
        if out.is_empty() {
            "model check, the simulator, plot, animate".into()
        } else {
            out.join(", ")
        }
    }
}

/// What a look-up by name (of a model in a registry, of a problem or the
/// balance task in a model's problem definitions) did not find, with what
/// there is instead.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum LookupError {
    #[error("unknown model {name:?}; the registered models are {}", registered.join(", "))]
    UnknownModel { name: String, registered: Vec<&'static str> },
    #[error("model {model} has no trajectory-optimization problems")]
    NoProblems { model: &'static str },
    #[error("{name:?} is not a problem of model {model}; it has {}", has.join(", "))]
    NotAProblem { name: String, model: &'static str, has: Vec<&'static str> },
    /// The family has the problem, but this model cannot pose it (the
    /// problem's reason: a jump by braking needs a brake).
    #[error("{reason}")]
    NotPosed { problem: &'static str, model: &'static str, reason: String },
    #[error("model {model} has no balance task in its problem definitions")]
    NoBalanceTask { model: &'static str },
    /// `with_model_like(model, like)` with a `like` that has no problem
    /// definitions.
    #[error("model {like} has no problem definitions for {model} to share")]
    NothingToShare { like: String, model: &'static str },
}

impl LookupError {
    /// The error of a problem look-up that found nothing among `has`.
    pub fn no_such_problem(model: &ModelInfo, name: &str, has: &[&'static dyn Problem]) -> Self {
        if has.is_empty() {
            LookupError::NoProblems { model: model.name }
        } else {
            LookupError::NotAProblem { name: name.to_string(), model: model.name, has: has.iter().map(|p| p.name()).collect() }
        }
    }
}

/// For callers whose errors are messages (the CLI).
impl From<LookupError> for String {
    fn from(e: LookupError) -> Self {
        e.to_string()
    }
}
