//! Every generated model: typed bindings per model (`models::cube2d`, ...)
//! and [`ALL`], written by `build.rs` from the folders under `generated/`.
//!
//! Every function takes the physical parameters as input `p`; changing a
//! parameter needs no regeneration.

include!(concat!(env!("OUT_DIR"), "/models.rs"));

/// The model every command and API call uses unless told otherwise.
pub const DEFAULT: &str = "cube2d";

/// A generated model by name.
pub fn by_name(name: &str) -> Result<&'static cube_runtime::ModelInfo, String> {
    ALL.iter().copied().find(|m| m.name == name).ok_or_else(|| {
        let known: Vec<&str> = ALL.iter().map(|m| m.name).collect();
        format!("unknown model {name:?}; the generated models are {}", known.join(", "))
    })
}
