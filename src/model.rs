//! The cube model: typed bindings to the committed generated C
//! (`generated/cube2d/`), written by `cube-gen` at build time.
//!
//! Every function takes the physical parameters as input `p`
//! ([`Params::to_array`]); changing a parameter needs no regeneration.

#![allow(clippy::all)]

include!(concat!(env!("OUT_DIR"), "/cube2d.rs"));
