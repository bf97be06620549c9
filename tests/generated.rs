//! The committed generated code is current and matches its manifest.

use std::path::Path;

use inertia_cube::model;

#[test]
fn compiled_c_matches_manifest_for_every_model() {
    for m in inertia_cube::models::ALL {
        m.verify().unwrap_or_else(|e| panic!("{}: {e}", m.name));
    }
}

#[test]
fn generated_code_is_not_stale() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("modelgen");
    for m in inertia_cube::models::ALL {
        let current = cube_gen::source_hash(&root, m.name).unwrap();
        assert_eq!(current, m.source_hash, "{} changed since generated/{} was written: run modelgen/regenerate.sh --model {}", m.model_file, m.name, m.name);
    }
}

#[test]
fn editing_one_model_marks_only_that_model_stale() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("modelgen");
    let scratch = std::env::temp_dir().join(format!("ic-stale-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    for (rel, path) in cube_gen::source_files(&root, "cube2d").into_iter().chain(cube_gen::source_files(&root, "cube2d_offset")) {
        let to = scratch.join(&rel);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(path, to).unwrap();
    }
    let before = (cube_gen::source_hash(&scratch, "cube2d").unwrap(), cube_gen::source_hash(&scratch, "cube2d_offset").unwrap());
    let edited = scratch.join("models/cube2d_offset.py");
    let text = std::fs::read_to_string(&edited).unwrap() + "\n# an edit\n";
    std::fs::write(&edited, text).unwrap();
    assert_eq!(cube_gen::source_hash(&scratch, "cube2d").unwrap(), before.0, "cube2d does not depend on cube2d_offset.py");
    assert_ne!(cube_gen::source_hash(&scratch, "cube2d_offset").unwrap(), before.1);
    let lib = scratch.join("mechgen/mechanics.py");
    std::fs::write(&lib, std::fs::read_to_string(&lib).unwrap() + "\n").unwrap();
    assert_ne!(cube_gen::source_hash(&scratch, "cube2d").unwrap(), before.0, "the library is a source of every model");
    std::fs::remove_dir_all(&scratch).unwrap();
}

#[test]
fn two_evaluators_run_on_two_threads() {
    use inertia_cube::model::DefectSie;
    let run = |seed: f64| {
        let mut f = DefectSie::new();
        let mut out = [0.0; 8];
        let p = model::Params::default().to_array();
        let mut acc = 0.0;
        for k in 0..20_000 {
            let x = seed + k as f64 * 1e-4;
            let s = [x, 0.5, x, 0.0, 0.1, 0.0, x, 1.0];
            f.eval(&s, &[x], &[0.0, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.01], &s, &p, &mut out).unwrap();
            acc += out.iter().sum::<f64>();
        }
        acc
    };
    let solo = (run(0.1), run(0.2));
    let threads = std::thread::scope(|sc| {
        let a = sc.spawn(|| run(0.1));
        let b = sc.spawn(|| run(0.2));
        (a.join().unwrap(), b.join().unwrap())
    });
    assert_eq!(solo, threads);
}

#[test]
fn an_unbounded_parameter_takes_any_finite_value() {
    // cube2d_offset declares its wheel offset with lower=float("-inf").
    let mut p = inertia_cube::models::cube2d_offset::Params::default();
    for e in [-1e6, -0.3, 0.0, 1e6] {
        p.set("e", e).unwrap();
        p.validate().unwrap();
    }
    assert!(p.set("e", f64::NAN).is_err() && p.set("e", f64::NEG_INFINITY).is_err());
}
