//! Compiles the committed generated C of every model under `generated/` and
//! writes their typed bindings, plus a registry of all of them
//! (`OUT_DIR/models.rs`, included by `src/models.rs`).
//!
//! A model is a folder `generated/NAME/` holding `NAME.c`, `NAME.h` and
//! `manifest.json`, as `modelgen/regenerate.sh` writes it: adding one needs
//! no change here. Python is never needed: `generated/` is committed. When a
//! model's sources under `modelgen/` no longer hash to what its manifest
//! records, its generated code is stale and the build says so.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const REGENERATE: &str = "modelgen/regenerate.sh";

/// A build error, said the way cargo shows it best: as a warning line
/// (visible in every build's output) and then the message, without a
/// panic's backtrace.
fn fail(message: &str) -> ! {
    for line in message.lines() {
        println!("cargo:warning={line}");
    }
    eprintln!("error: {message}");
    std::process::exit(1);
}

fn models(root: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(root)
        .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", root.display())))
        .flatten()
        .filter(|e| e.path().join("manifest.json").is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn main() {
    let root = Path::new("generated");
    // Directories are scanned recursively. Not the whole of modelgen/: it
    // holds the generator's virtual environment. A path that does not exist
    // would rerun this script on every build: a packaged crate has no
    // modelgen/.
    println!("cargo:rerun-if-changed=generated");
    if Path::new("modelgen").is_dir() {
        for watched in ["modelgen/mechgen", "modelgen/models", "modelgen/generate.py", "modelgen/requirements.txt"] {
            println!("cargo:rerun-if-changed={watched}");
        }
    }
    let names = models(root);
    if names.is_empty() {
        fail("no models under generated/ (each is a folder with NAME.c, NAME.h and manifest.json); run modelgen/regenerate.sh");
    }
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let mut registry = String::from("// The models under generated/, written by build.rs.\n\n");
    for model in &names {
        let dir = root.join(model);
        let c_source = dir.join(format!("{model}.c"));
        let header = dir.join(format!("{model}.h"));
        let manifest = dir.join("manifest.json");
        for file in [&c_source, &header, &manifest] {
            if !file.is_file() {
                fail(&format!("{}: missing; regenerate with `{REGENERATE}`", file.display()));
            }
        }
        let builder = cube_gen::Builder::new(&manifest);
        let loaded = builder.load_manifest().unwrap_or_else(|e| fail(&e));
        if loaded.model != *model {
            fail(&format!("{}: the manifest is of model {:?}, not {model:?}", manifest.display(), loaded.model));
        }
        // Always optimized: derivative checks and solver tests spend their
        // time in this code, even in debug builds.
        cc::Build::new()
            .file(&c_source)
            .include(&dir)
            .opt_level(2)
            .flag_if_supported("-fno-fast-math")
            .warnings(false)
            .compile(&format!("{model}_generated"));
        builder.out_dir(&out_dir).generate_from(&loaded).unwrap_or_else(|e| fail(&e));
        warn_if_stale(model, &loaded.source_hash);
        let _ = writeln!(registry, "#[allow(clippy::all)]\npub mod {model} {{\n    include!(concat!(env!(\"OUT_DIR\"), \"/{model}.rs\"));\n}}\n");
    }
    let infos: Vec<String> = names.iter().map(|m| format!("&{m}::MODEL_INFO")).collect();
    let _ = writeln!(
        registry,
        "/// Every generated model, by name order.\npub static ALL: [&::cube_runtime::ModelInfo; {}] = [{}];",
        names.len(),
        infos.join(", ")
    );
    cube_gen::write_if_changed(&out_dir.join("models.rs"), &registry).unwrap_or_else(|e| fail(&e));
}

fn warn_if_stale(model: &str, recorded: &str) {
    let sources = Path::new("modelgen");
    if !sources.is_dir() {
        return; // packaged without the generator: nothing to compare
    }
    match cube_gen::source_hash(sources, model) {
        Ok(current) if current != recorded => println!(
            "cargo:warning=generated code of {model} is stale: its sources under modelgen/ hash to {current}, \
             generated/{model} was made from {recorded}; run `{REGENERATE} --model {model}`"
        ),
        Ok(_) => {}
        Err(e) => println!("cargo:warning=cannot hash modelgen/ sources: {e}"),
    }
}
