//! Compiles the committed generated C and writes its typed bindings.
//!
//! Python is never needed here: `generated/` is committed. When the model
//! sources under `modelgen/` no longer hash to what the manifest records,
//! the generated code is stale and the build says so.

use std::path::Path;

const MODELS: &[&str] = &["cube2d"];
const REGENERATE: &str = "modelgen/regenerate.sh";

fn main() {
    for model in MODELS {
        let dir = Path::new("generated").join(model);
        let c_source = dir.join(format!("{model}.c"));
        let header = dir.join(format!("{model}.h"));
        let manifest = dir.join("manifest.json");
        for file in [&c_source, &header, &manifest] {
            println!("cargo:rerun-if-changed={}", file.display());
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

        let builder = cube_gen::Builder::new(&manifest);
        let loaded = builder.load_manifest().unwrap_or_else(|e| panic!("{e}"));
        builder.generate().unwrap_or_else(|e| panic!("{e}"));
        warn_if_stale(&loaded.source_hash);
    }
}

fn warn_if_stale(recorded: &str) {
    let sources = Path::new("modelgen");
    if !sources.is_dir() {
        return; // packaged without the generator: nothing to compare
    }
    for (_, path) in cube_gen::source_files(sources) {
        println!("cargo:rerun-if-changed={}", path.display());
    }
    println!("cargo:rerun-if-changed=modelgen");
    match cube_gen::source_hash(sources) {
        Ok(current) if current != recorded => println!(
            "cargo:warning=generated code is stale: modelgen/ sources hash to {current}, \
             generated/ was made from {recorded}; run `{REGENERATE}`"
        ),
        Ok(_) => {}
        Err(e) => println!("cargo:warning=cannot hash modelgen/ sources: {e}"),
    }
}
