//! Every model generated in this repository: typed bindings per model
//! (`models::cube2d`, ...) and [`ALL`], written by `build.rs` from the
//! folders under `generated/`. Which models a program knows is its
//! [`crate::registry::Registry`]'s ([`by_name`] asks the current one).
//!
//! Every function takes the physical parameters as input `p`; changing a
//! parameter needs no regeneration.

include!(concat!(env!("OUT_DIR"), "/models.rs"));

/// The model every command and API call uses unless told otherwise.
pub const DEFAULT: &str = "cube2d";

/// A model of the current registry by name.
pub fn by_name(name: &str) -> Result<&'static cube_runtime::ModelInfo, cube_runtime::control::task::LookupError> {
    crate::registry::Registry::current().model(name)
}

/// The current registry's default model.
pub fn default_name() -> &'static str {
    crate::registry::Registry::current().default_model()
}
