//! The problem definitions of the built-in model families (the cube's,
//! the hopper's) and the traits a model's problem definitions implement;
//! which model has which family is the [`crate::registry::Registry`]'s.

pub mod cube;
pub mod hopper;

use cube_runtime::trajopt::Problem;
use cube_runtime::ModelInfo;

use crate::registry::Registry;

/// The model `problem` is solved on when the settings name none (in the
/// current registry).
pub fn default_model(problem: &str) -> &'static str {
    Registry::current().default_model_for(problem)
}

/// The trajectory-optimization problems of `model` that it can pose (in
/// the current registry; none for a model without problem definitions:
/// its functions, checks and simulator still work).
pub fn of(model: &ModelInfo) -> Vec<&'static dyn Problem> {
    Registry::current().problems(model)
}

/// A problem of `model` by name (in the current registry); the error lists
/// what the model has, or says why its family's problem of that name does
/// not apply to it.
pub fn find(model: &ModelInfo, name: &str) -> Result<&'static dyn Problem, String> {
    Registry::current().problem(model, name)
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

/// The balance task of `model`, if its problem definitions have one (in
/// the current registry).
pub fn balancing(model: &ModelInfo) -> Result<&'static dyn Balancing, String> {
    Registry::current().balancing(model)
}
