//! inertia-cube: contact-implicit trajectory optimization and model
//! predictive control for the reaction-wheel cube, on a CasADi-generated
//! model with exact sparse derivatives.

pub mod checks;
pub mod model;

pub use cube_runtime as runtime;
pub mod trajopt;
pub mod control;
pub mod animate;
pub mod plot;
