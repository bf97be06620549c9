//! Model-agnostic runtime for CasADi-generated models.
//!
//! `cube-gen` turns a model's manifest into typed bindings whose
//! [`FunctionSpec`]s and [`ModelInfo`] this crate consumes: it evaluates the
//! generated functions with per-instance buffers, checks their derivatives,
//! and drives the solvers. It knows nothing about any particular model.

pub mod compliant;
pub mod control;
pub mod csv_table;
pub mod derivcheck;
pub mod equilibrium;
pub mod function;
pub mod input;
pub mod ipopt;
pub mod json;
pub mod model;
pub mod mpc;
pub mod nlp;
pub mod parallel;
pub mod params;
pub mod rng;
pub mod run_folder;
pub mod sim;
pub mod sparsity;
pub mod trajectory;
pub mod trajopt;

pub use function::{
    CEntryPoints, EvalError, Evaluator, FunctionKind, FunctionSpec, IoSpec, SpecMismatch, WorkSizes,
};
pub use model::{Brake, Dimensions, Model, ModelInfo, ParamError, ParamSpec, Shape, ShapeKind, UnknownFunction};
pub use params::ParamValues;
pub use sparsity::Sparsity;

/// A number as error messages show it: short, never hundreds of digits
/// (`1e308`, not the 309-digit expansion).
pub fn fmt_number(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-4..1e6).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}
