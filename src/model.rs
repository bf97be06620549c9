//! The default model, the reaction-wheel cube `cube2d`: its typed bindings
//! (see [`crate::models`] for every model).

pub use crate::models::cube2d::*;
