//! The whole of a crate's `build.rs` for its generated models, as one call:
//! every folder `generated/NAME/` (`NAME.c`, `NAME.h`, `manifest.json`, as
//! `modelgen` writes them) is compiled with `cc`, gets its typed bindings,
//! and is listed in `OUT_DIR/models.rs`:
//!
//! ```no_run
//! // build.rs
//! fn main() {
//!     cube_gen::ModelBuild::new("generated").runtime_path("::inertia_cube::runtime").run_or_exit();
//! }
//! ```
//!
//! and in the crate: `pub mod models { include!(concat!(env!("OUT_DIR"), "/models.rs")); }`,
//! which gives a module per model (`models::NAME::MODEL_INFO`, typed
//! evaluators, `Params`) and `models::ALL`. Adding a model needs no change
//! to `build.rs`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::{source_hash, write_if_changed, Builder};

/// Configures the build of a folder of generated models.
#[derive(Clone, Debug)]
pub struct ModelBuild {
    root: PathBuf,
    runtime_path: String,
    modelgen: Option<PathBuf>,
    regenerate_hint: String,
}

impl ModelBuild {
    /// The models under `root` (relative to the crate's manifest directory).
    pub fn new(root: impl AsRef<Path>) -> Self {
        ModelBuild {
            root: root.as_ref().to_path_buf(),
            runtime_path: "::cube_runtime".into(),
            modelgen: None,
            regenerate_hint: "regenerate the model with modelgen".into(),
        }
    }

    /// How the crate names the runtime (default `::cube_runtime`; a crate
    /// that depends on `inertia-cube` only: `::inertia_cube::runtime`).
    pub fn runtime_path(mut self, path: &str) -> Self {
        self.runtime_path = path.into();
        self
    }

    /// The generator's sources (a `modelgen/` folder with `models/NAME.py`):
    /// a model whose sources no longer hash to its manifest's
    /// `source_hash` gets a build warning that its generated code is stale.
    pub fn modelgen_sources(mut self, dir: impl AsRef<Path>) -> Self {
        self.modelgen = Some(dir.as_ref().to_path_buf());
        self
    }

    /// The command the build's messages tell to run to regenerate.
    pub fn regenerate_hint(mut self, command: &str) -> Self {
        self.regenerate_hint = command.into();
        self
    }

    /// The models' names: the folders of `root` with a manifest, sorted.
    pub fn model_names(&self) -> Result<Vec<String>, String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.root)
            .map_err(|e| format!("cannot read {}: {e}", self.root.display()))?
            .flatten()
            .filter(|e| e.path().join("manifest.json").is_file())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        Ok(names)
    }

    /// Compile, bind and list every model; returns their names. Prints the
    /// `cargo:` lines a build script needs (rerun triggers, warnings).
    pub fn run(&self) -> Result<Vec<String>, String> {
        println!("cargo:rerun-if-changed={}", self.root.display());
        if let Some(dir) = &self.modelgen {
            if dir.is_dir() {
                // Not the whole folder: it may hold the generator's virtual environment.
                for watched in ["mechgen", "models", "generate.py", "requirements.txt"] {
                    if dir.join(watched).exists() {
                        println!("cargo:rerun-if-changed={}", dir.join(watched).display());
                    }
                }
            }
        }
        let names = self.model_names()?;
        if names.is_empty() {
            return Err(format!(
                "no models under {} (each is a folder with NAME.c, NAME.h and manifest.json); {}",
                self.root.display(),
                self.regenerate_hint
            ));
        }
        let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set (not in build.rs?)")?);
        let mut registry = format!("// The models under {}, written by cube_gen::ModelBuild.\n\n", self.root.display());
        for model in &names {
            let dir = self.root.join(model);
            let c_source = dir.join(format!("{model}.c"));
            let header = dir.join(format!("{model}.h"));
            let manifest = dir.join("manifest.json");
            for file in [&c_source, &header, &manifest] {
                if !file.is_file() {
                    return Err(format!("{}: missing; {}", file.display(), self.regenerate_hint));
                }
            }
            let builder = Builder::new(&manifest).runtime_path(&self.runtime_path);
            let loaded = builder.load_manifest()?;
            if loaded.model != *model {
                return Err(format!("{}: the manifest is of model {:?}, not {model:?}", manifest.display(), loaded.model));
            }
            // Always optimized: derivative checks and solver tests spend
            // their time in this code, even in debug builds. No fast math:
            // the same bits on every x86-64 machine.
            cc::Build::new()
                .file(&c_source)
                .include(&dir)
                .opt_level(2)
                .flag_if_supported("-fno-fast-math")
                .warnings(false)
                .cargo_warnings(false)
                .compile(&format!("{model}_generated"));
            builder.out_dir(&out_dir).generate_from(&loaded)?;
            if let Some(sources) = &self.modelgen {
                self.warn_if_stale(sources, model, &loaded.source_hash);
            }
            let _ = writeln!(registry, "#[allow(clippy::all)]\npub mod {model} {{\n    include!(concat!(env!(\"OUT_DIR\"), \"/{model}.rs\"));\n}}\n");
        }
        let infos: Vec<String> = names.iter().map(|m| format!("&{m}::MODEL_INFO")).collect();
        let _ = writeln!(
            registry,
            "/// Every generated model, by name order.\npub static ALL: [&{}::ModelInfo; {}] = [{}];",
            self.runtime_path,
            names.len(),
            infos.join(", ")
        );
        write_if_changed(&out_dir.join("models.rs"), &registry)?;
        Ok(names)
    }

    /// [`run`](Self::run), and on an error the build stops with it, said
    /// the way cargo shows it best: as warning lines and the message,
    /// without a panic's backtrace.
    pub fn run_or_exit(&self) -> Vec<String> {
        self.run().unwrap_or_else(|message| {
            for line in message.lines() {
                println!("cargo:warning={line}");
            }
            eprintln!("error: {message}");
            std::process::exit(1);
        })
    }

    fn warn_if_stale(&self, sources: &Path, model: &str, recorded: &str) {
        if !sources.is_dir() {
            return; // packaged without the generator: nothing to compare
        }
        match source_hash(sources, model) {
            Ok(current) if current != recorded => println!(
                "cargo:warning=generated code of {model} is stale: its sources under {} hash to {current}, \
                 {}/{model} was made from {recorded}; {}",
                sources.display(),
                self.root.display(),
                self.regenerate_hint
            ),
            Ok(_) => {}
            Err(e) => println!("cargo:warning=cannot hash {} sources: {e}", sources.display()),
        }
    }
}
