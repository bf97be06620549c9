//! Compiles the committed generated C of every model under `generated/` and
//! writes their typed bindings, plus a list of all of them
//! (`OUT_DIR/models.rs`, included by `src/models.rs`): `cube_gen::ModelBuild`,
//! the same call a crate of a user's own makes for its models.
//!
//! A model is a folder `generated/NAME/` holding `NAME.c`, `NAME.h` and
//! `manifest.json`, as `modelgen/regenerate.sh` writes it: adding one needs
//! no change here. Python is never needed: `generated/` is committed. When a
//! model's sources under `modelgen/` no longer hash to what its manifest
//! records, its generated code is stale and the build says so.

fn main() {
    cube_gen::ModelBuild::new("generated").modelgen_sources("modelgen").regenerate_hint("run `modelgen/regenerate.sh`").run_or_exit();
}
