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
pub fn find(model: &ModelInfo, name: &str) -> Result<&'static dyn Problem, LookupError> {
    Registry::current().problem(model, name)
}

pub use cube_runtime::control::task::{BalanceDefaults, Balancing, Family, LookupError, ReferenceFreeDefaults, TrackingDefaults};

/// The balance task of `model`, if its problem definitions have one (in
/// the current registry).
pub fn balancing(model: &ModelInfo) -> Result<&'static dyn Balancing, LookupError> {
    Registry::current().balancing(model)
}
