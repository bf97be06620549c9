//! Compiles the generated model(s) under generated/ and writes their typed
//! bindings (OUT_DIR/models.rs). After editing models/tribot.py:
//!     mechgen generate models/tribot.py --out generated

fn main() {
    cube_gen::ModelBuild::new("generated")
        .runtime_path("::inertia_cube::runtime")
        .modelgen_sources(".")
        .regenerate_hint("run `mechgen generate models/tribot.py --out generated`")
        .run_or_exit();
}
