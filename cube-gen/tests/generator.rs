//! Models written by the real generator (`modelgen`, with the pinned
//! CasADi) read back through cube-gen: unbounded parameters on both sides, a
//! parameter used only in a contact point, a model without damping, a
//! drawing. Runs when `modelgen/.venv` (made by `modelgen/regenerate.sh`, as
//! CI does before the tests) or `$MODELGEN_PYTHON` is there; says SKIP
//! otherwise.

use std::path::{Path, PathBuf};
use std::process::Command;

use cube_gen::{render, Manifest};

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MODELGEN_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("../modelgen/.venv/bin/python");
    venv.is_file().then_some(venv)
}

#[test]
fn manifests_of_sensible_declarations_round_trip() {
    let Some(python) = python() else {
        eprintln!("SKIP: no modelgen/.venv (run modelgen/regenerate.sh) and no $MODELGEN_PYTHON");
        return;
    };
    let out = std::env::temp_dir().join(format!("ic-generator-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../modelgen/tests/write_test_models.py");
    let status = Command::new(&python).arg(&script).arg(&out).status().expect("python runs");
    assert!(status.success(), "{} {} failed", python.display(), script.display());
    for (model, check) in [("unbounded", "offset"), ("contact_only", "r")] {
        let text = std::fs::read_to_string(out.join(model).join("manifest.json")).unwrap();
        let manifest = Manifest::from_json(&text).unwrap_or_else(|e| panic!("{model}: {e}"));
        assert!(manifest.params.iter().any(|p| p.name == check));
        let rendered = render(&manifest, "::cube_runtime").unwrap_or_else(|e| panic!("{model}: {e}"));
        assert!(rendered.contains(&format!("pub {check}: f64")));
        if model == "unbounded" {
            let offset = manifest.params.iter().find(|p| p.name == "offset").unwrap();
            assert_eq!((offset.lower, offset.upper), (None, None));
            assert!(rendered.contains("lower: f64::NEG_INFINITY"));
        } else {
            assert_eq!(manifest.drawing.len(), 1);
            assert!(rendered.contains("ShapeKind::Circle"));
        }
    }
    std::fs::remove_dir_all(&out).unwrap();
}
