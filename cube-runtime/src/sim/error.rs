//! Why a simulator could not be made or a step not taken.

use std::fmt;

use crate::function::EvalError;
use crate::model::{ParamError, UnknownFunction};

use super::{LcpFailure, LCP_ATTEMPTS};

/// Everything that can go wrong in the simulator.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    Settings {
        name: &'static str,
        value: f64,
        allowed: &'static str,
    },
    Params(ParamError),
    UnknownFunction(UnknownFunction),
    /// A generated function does not have the inputs or outputs the simulator needs.
    ModelShape {
        function: &'static str,
        what: String,
    },
    TooManyContacts {
        n_contacts: usize,
        max: usize,
    },
    TooManyBrakes {
        n_brakes: usize,
        max: usize,
    },
    /// A brake input (its commanded capacity) is not in `[0, capacity]`.
    BrakeCapacity {
        input: &'static str,
        value: f64,
        capacity: f64,
        capacity_param: &'static str,
    },
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    Eval(EvalError),
    MassMatrixNotPositiveDefinite {
        time: f64,
    },
    Lcp {
        time: f64,
        failure: LcpFailure,
        pivots: usize,
        size: usize,
    },
    /// The step produced a non-finite value; nothing was committed.
    NonFiniteResult {
        time: f64,
        what: &'static str,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Settings { name, value, allowed } => {
                write!(f, "simulator setting {name} = {value} is outside {allowed}")
            }
            SimError::Params(e) => write!(f, "{e}"),
            SimError::UnknownFunction(e) => write!(f, "{e} (the simulator needs it)"),
            SimError::ModelShape { function, what } => write!(f, "{function}: {what}"),
            SimError::TooManyContacts { n_contacts, max } => {
                write!(f, "model has {n_contacts} contacts, the simulator supports at most {max}")
            }
            SimError::TooManyBrakes { n_brakes, max } => {
                write!(f, "model has {n_brakes} brakes, the simulator supports at most {max}")
            }
            SimError::BrakeCapacity { input, value, capacity, capacity_param } => write!(
                f,
                "brake capacity {input} = {} is outside [0, {}] (a brake input is the torque the brake may \
                 hold, at most the parameter {capacity_param})",
                crate::fmt_number(*value),
                crate::fmt_number(*capacity)
            ),
            SimError::Length { what, expected, got } => write!(f, "{what} has {got} entries, expected {expected}"),
            SimError::NonFinite { what, index, value } => write!(f, "{what}[{index}] = {value} is not finite"),
            SimError::Eval(e) => write!(f, "{e}"),
            SimError::MassMatrixNotPositiveDefinite { time } => {
                write!(f, "mass matrix is not positive definite at t = {time}")
            }
            SimError::Lcp { time, failure, pivots, size } => write!(
                f,
                "contact LCP (size {size}) at t = {time}: Lemke failed in all {LCP_ATTEMPTS} attempts (covering \
                 vector 1, perturbed covering vector, tight tolerances, regularized; {pivots} pivots in all), last: \
                 {failure}; state left unchanged"
            ),
            SimError::NonFiniteResult { time, what } => {
                write!(f, "step at t = {time} produced a non-finite {what}; state left unchanged")
            }
        }
    }
}

impl std::error::Error for SimError {}

impl From<EvalError> for SimError {
    fn from(e: EvalError) -> Self {
        SimError::Eval(e)
    }
}

impl From<ParamError> for SimError {
    fn from(e: ParamError) -> Self {
        SimError::Params(e)
    }
}

impl From<UnknownFunction> for SimError {
    fn from(e: UnknownFunction) -> Self {
        SimError::UnknownFunction(e)
    }
}
