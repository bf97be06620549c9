//! The problems each model offers, by model name: the one place a new
//! model's problem definitions are registered (README, "Add your own
//! model").

pub mod cube;
pub mod hopper;

use cube_runtime::trajopt::Problem;
use cube_runtime::ModelInfo;

/// The problem definitions of a family of models: the models by name,
/// their trajectory-optimization problems and their balance task.
struct Family {
    models: &'static [&'static str],
    problems: &'static [&'static dyn Problem],
    balance: &'static dyn Balancing,
}

/// The one place a model's problem definitions are registered.
static FAMILIES: &[Family] = &[
    Family { models: &["cube2d", "cube2d_offset", "cube2d_rect", "cube2d_brake"], problems: cube::PROBLEMS, balance: &cube::BALANCE },
    Family { models: &["hopper2d"], problems: hopper::PROBLEMS, balance: &hopper::BALANCE },
];

/// Problems that need what the default model lacks, and the model they
/// are solved on when none is named (the jump-up needs a brake).
static DEFAULT_MODELS: &[(&str, &str)] = &[("jump-up", "cube2d_brake")];

/// The model `problem` is solved on when the settings name none.
pub fn default_model(problem: &str) -> &'static str {
    DEFAULT_MODELS.iter().find(|(p, _)| *p == problem).map_or(crate::models::DEFAULT, |(_, m)| m)
}

fn family(model: &ModelInfo) -> Option<&'static Family> {
    FAMILIES.iter().find(|f| f.models.contains(&model.name))
}

/// The trajectory-optimization problems of `model`: its family's that
/// it can pose (none for a model without problem definitions: its
/// functions, checks and simulator still work).
pub fn of(model: &ModelInfo) -> Vec<&'static dyn Problem> {
    family(model).map_or(vec![], |f| f.problems.iter().copied().filter(|p| p.poses(model).is_ok()).collect())
}

/// A problem of `model` by name; the error lists what the model has, or
/// says why its family's problem of that name does not apply to it.
pub fn find(model: &ModelInfo, name: &str) -> Result<&'static dyn Problem, String> {
    if let Some(p) = family(model).and_then(|f| f.problems.iter().copied().find(|p| p.name() == name)) {
        p.poses(model)?;
        return Ok(p);
    }
    let names: Vec<&str> = of(model).iter().map(|p| p.name()).collect();
    if names.is_empty() {
        Err(format!("model {} has no trajectory-optimization problems", model.name))
    } else {
        Err(format!("{name:?} is not a problem of model {}; it has {}", model.name, names.join(", ")))
    }
}

use cube_runtime::control::closed_loop::Criteria;
use cube_runtime::control::contact_implicit::HorizonSolve;
use cube_runtime::control::pinned::PinnedCoordinates;
use cube_runtime::control::Pd;
use cube_runtime::equilibrium::RestingPose;
use cube_runtime::ParamValues;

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
    /// The trajectory-optimization problem whose solution is the reference.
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

/// The balance task of `model`, if its problem definitions have one.
pub fn balancing(model: &ModelInfo) -> Result<&'static dyn Balancing, String> {
    family(model).map(|f| f.balance).ok_or_else(|| format!("model {} has no balance task in its problem definitions", model.name))
}
