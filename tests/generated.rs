//! The committed generated code is current and matches its manifest.

use std::path::Path;

use inertia_cube::model;

#[test]
fn compiled_c_matches_manifest() {
    model::verify().unwrap();
}

#[test]
fn generated_code_is_not_stale() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("modelgen");
    let current = cube_gen::source_hash(&root).unwrap();
    assert_eq!(
        current,
        model::SOURCE_HASH,
        "modelgen/ changed since generated/ was written: run modelgen/regenerate.sh"
    );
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
