//! `cube new PATH --model FILE.py [--like MODEL]`: a crate of one's own for
//! a model of one's own, as `cargo new` writes one: the model file, its
//! generated code, a one-call build.rs, a main.rs that is the `cube`
//! command over the built-in models plus this one, and a README.

use super::*;

/// What `cube new` writes, relative to the new crate.
pub(super) fn run_new(path: &Path, model_file: &Path, like: Option<&str>) -> Result<bool, String> {
    let stem = model_file.file_stem().and_then(|s| s.to_str()).ok_or_else(|| format!("invalid `--model`: {} is not a file NAME.py", model_file.display()))?;
    if model_file.extension().and_then(|e| e.to_str()) != Some("py") {
        return Err(format!("invalid `--model`: {} is not a Python file NAME.py", model_file.display()));
    }
    if !stem.chars().next().is_some_and(|c| c.is_ascii_lowercase()) || !stem.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') {
        return Err(format!("invalid `--model`: the model's name {stem:?} (its file's) must be lower-case letters, digits and _, starting with a letter"));
    }
    let source = std::fs::read_to_string(model_file).map_err(|e| format!("{}: {e}", model_file.display()))?;
    if let Some(like) = like {
        let registry = Registry::current();
        let model = registry.model(like).map_err(|e| format!("invalid `--like`: {e}"))?;
        if registry.family(model).is_none() {
            return Err(format!("invalid `--like`: model {like} has no problem definitions to share"));
        }
    }
    if path.exists() && std::fs::read_dir(path).map_or(true, |mut d| d.next().is_some()) {
        return Err(format!("{}: exists and is not empty; `cube new` writes a new crate", path.display()));
    }
    let checkout = Path::new(env!("CARGO_MANIFEST_DIR"));
    let crate_name = stem.replace('_', "-");
    let files: Vec<(PathBuf, String)> = vec![
        (PathBuf::from("Cargo.toml"), cargo_toml(&crate_name, checkout)),
        (PathBuf::from("build.rs"), build_rs(stem)),
        (PathBuf::from("src/main.rs"), main_rs(stem, like)),
        (PathBuf::from(format!("models/{stem}.py")), source),
        (PathBuf::from("README.md"), readme(stem, like, checkout)),
        (PathBuf::from(".gitignore"), "/target\n/out\n".into()),
    ];
    for (rel, text) in &files {
        let file = path.join(rel);
        if let Some(dir) = file.parent() {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        std::fs::write(&file, text).map_err(|e| format!("{}: {e}", file.display()))?;
    }
    // The model's C and manifest, from the checkout's pinned CasADi.
    let generator = checkout.join("modelgen/mechgen.sh");
    let status = std::process::Command::new(&generator)
        .arg("generate")
        .arg(path.join(format!("models/{stem}.py")))
        .arg("--out")
        .arg(path.join("generated"))
        .status()
        .map_err(|e| format!("cannot run {}: {e}", generator.display()))?;
    if !status.success() {
        return Err(format!("{} failed for models/{stem}.py (the crate is written; fix the model and run it again)", generator.display()));
    }
    println!("wrote the crate {} for model {stem}{}", path.display(), like.map_or(String::new(), |l| format!(" (with {l}'s problems)")));
    println!("  cd {} && cargo run --release -- model info", path.display());
    Ok(true)
}

fn cargo_toml(name: &str, checkout: &Path) -> String {
    format!(
        "[package]\nname = \"{name}\"\nversion = \"0.1.0\"\nedition = \"2021\"\npublish = false\n\n\
         [dependencies]\ninertia-cube = {{ path = \"{root}\" }}\n\n\
         [build-dependencies]\ncube-gen = {{ path = \"{root}/cube-gen\" }}\n\n\
         # A crate of its own, not a member of another workspace.\n[workspace]\n",
        root = checkout.display()
    )
}

fn build_rs(stem: &str) -> String {
    format!(
        "//! Compiles the generated models under generated/ and writes their typed\n\
         //! bindings (OUT_DIR/models.rs). After editing models/{stem}.py, regenerate:\n\
         //!     mechgen generate models/{stem}.py --out generated\n\n\
         fn main() {{\n    cube_gen::ModelBuild::new(\"generated\")\n        .runtime_path(\"::inertia_cube::runtime\")\n        .modelgen_sources(\".\")\n        \
         .regenerate_hint(\"run `mechgen generate models/{stem}.py --out generated`\")\n        .run_or_exit();\n}}\n"
    )
}

fn main_rs(stem: &str, like: Option<&str>) -> String {
    let registry = match like {
        Some(like) => format!(
            "/// The built-in models, and {stem} with the problem definitions of {like}.\n\
             fn registry() -> Registry {{\n    Registry::builtin()\n        .with_model_like(&models::{stem}::MODEL_INFO, \"{like}\")\n        \
             .expect(\"{like} has problem definitions\")\n        .with_default_model(\"{stem}\")\n}}\n"
        ),
        None => format!(
            "/// The built-in models, and {stem}: its functions, derivative checks\n\
             /// and simulator work as they are; its problems are yours to write.\n\
             fn registry() -> Registry {{\n    Registry::builtin().with_model(&models::{stem}::MODEL_INFO, None).with_default_model(\"{stem}\")\n}}\n\n\
             // A problem of your own, then `with_model(&models::{stem}::MODEL_INFO, Some(Family {{ problems: &[&MyProblem], balance: None }}))`:\n\
             //\n\
             // use inertia_cube::runtime::trajopt::{{Friction, Objective, Problem, ProblemDefaults, ProblemError, ProblemSpec, TrajoptConfig}};\n\
             // struct MyProblem;\n\
             // impl Problem for MyProblem {{\n\
             //     fn name(&self) -> &'static str {{ \"my-problem\" }}\n\
             //     fn about(&self) -> &'static str {{ \"what it asks\" }}\n\
             //     fn defaults(&self) -> ProblemDefaults {{\n\
             //         ProblemDefaults {{ objective: Objective::Effort, objectives: &[Objective::Effort], t_guess: None, t_min: 0.5, t_max: 10.0,\n\
             //                           u_max: 20.0, knots: 60, friction: Friction::Cone, f_max: 100.0 }}\n\
             //     }}\n\
             //     fn spec(&self, params: &inertia_cube::runtime::ParamValues, cfg: &TrajoptConfig) -> Result<ProblemSpec, ProblemError> {{\n\
             //         let mut spec = ProblemSpec::free(params.model(), cfg.u_max);\n\
             //         // spec.start[i] = Some(..); spec.end[i] = Some(..); spec.pins.push(..); ...\n\
             //         Ok(spec)\n\
             //     }}\n\
             // }}\n"
        ),
    };
    format!(
        "//! The `cube` command over the built-in models and {stem} (the default\n\
         //! here): `cargo run --release -- model info`, `trajopt`, `mpc`, `plot`,\n\
         //! `animate`.\n\n\
         use inertia_cube::registry::Registry;\n\n\
         pub mod models {{\n    include!(concat!(env!(\"OUT_DIR\"), \"/models.rs\"));\n}}\n\n\
         {registry}\n\
         fn main() -> std::process::ExitCode {{\n    inertia_cube::cli::main(registry())\n}}\n"
    )
}

fn readme(stem: &str, like: Option<&str>, checkout: &Path) -> String {
    let run = match like {
        Some(_) => "cargo run --release -- trajopt swing-up --preset strict --out out/swing-up   # the solve\n    cargo run --release -- mpc balance --offset 0.1 --out out/balance             # a closed loop",
        None => "cargo run --release -- model check                 # its derivatives against finite differences",
    };
    format!(
        "# {stem}\n\nA model of one's own (`models/{stem}.py`) with the inertia-cube toolchain{}.\n\n\
         Three commands:\n\n    \
         {root}/modelgen/mechgen.sh generate models/{stem}.py --out generated   # regenerate after editing the model\n    \
         {run}\n    \
         cargo test --release\n\n\
         (`pip install {root}/modelgen` gives the same generator as a `mechgen` command.) `generated/` holds the\n\
         model's C and manifest: commit it, and building needs no Python.\n",
        like.map_or(String::new(), |l| format!(", with the problem definitions of {l}")),
        root = checkout.display()
    )
}
