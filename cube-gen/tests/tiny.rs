//! A tiny manifest renders to the expected bindings (a committed snapshot;
//! regenerate it with `CUBE_GEN_BLESS=1 cargo test -p cube-gen`), and bad
//! manifests are rejected with a message that names the problem.

use std::path::Path;

use cube_gen::{render, Manifest};

fn tiny() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny_manifest.json")).unwrap()
}

#[test]
fn tiny_manifest_renders_expected_bindings() {
    let manifest = Manifest::from_json(&tiny()).unwrap();
    let rendered = render(&manifest, "::cube_runtime").unwrap();
    let expected_path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tiny_expected.rs");
    if std::env::var_os("CUBE_GEN_BLESS").is_some() {
        std::fs::write(&expected_path, &rendered).unwrap();
    }
    let expected = std::fs::read_to_string(&expected_path).unwrap();
    assert_eq!(rendered, expected, "bindings changed; bless with CUBE_GEN_BLESS=1 if intended");
    // The parts a user relies on are there.
    for needle in [
        "pub struct Tiny;",
        "pub struct Params",
        "pub k: f64",
        "pub const NX: usize = 2;",
        "pub static SPEC: ::cube_runtime::FunctionSpec",
        "e: &mut [f64; 1],",
        "FunctionKind::Jacobian",
        "fn tiny_energy_jac_sparsity_out(",
        "impl ::cube_runtime::Model for Tiny",
    ] {
        assert!(rendered.contains(needle), "missing {needle:?}");
    }
}

#[test]
fn bad_manifests_are_rejected_by_name() {
    let cases = [
        (r#""format": 2"#, r#""format": 7"#, "format 7"),
        (r#""friction_param": "k""#, r#""friction_param": "mu""#, "friction_param"),
        // A schema break names the field, and the generator that wrote it.
        (r#""lower": null"#, r#""lower": "-inf""#, "field `params[1].lower`"),
        (r#""lower": null"#, r#""lower": "-inf""#, "a hand-written test manifest"),
        (r#""nq": 1"#, r#""nq": -1"#, "field `dimensions.nq`"),
        (r#""name": "k""#, r#""name": "type""#, "\"type\""),
        (r#""casadi_int": "long long int""#, r#""casadi_int": "int""#, "casadi_int"),
        (r#""of": "tiny_energy""#, r#""of": "tiny_nothing""#, "tiny_nothing"),
        (r#""wrt": ["q"]"#, r#""wrt": ["x"]"#, "wrt x"),
        (r#""name": "tiny_energy", "role""#, r#""name": "tiny-energy", "role""#, "tiny-energy"),
        // A default on an exclusive lower bound, as mechgen and the runtime rule.
        (r#""default": 2.5, "doc": "stiffness", "lower": 0.0"#, r#""default": 0.0, "doc": "stiffness", "lower": 0.0"#, "not inside (0, inf]"),
    ];
    for (from, to, needle) in cases {
        let text = tiny().replacen(from, to, 1);
        assert_ne!(text, tiny(), "{from} not found");
        let err = Manifest::from_json(&text).unwrap_err();
        assert!(err.contains(needle), "{err:?} should mention {needle:?}");
    }
    assert!(Manifest::from_json("{").unwrap_err().contains("malformed manifest"));
    // What Python's json writes for an infinite bound is not JSON: said so, with who writes manifests.
    let err = Manifest::from_json(&tiny().replacen(r#""lower": null"#, r#""lower": -Infinity"#, 1)).unwrap_err();
    assert!(err.contains("not valid JSON") && err.contains("modelgen/generate.py"), "{err}");
}

#[test]
fn an_unbounded_parameter_accepts_any_value() {
    let manifest = Manifest::from_json(&tiny()).unwrap();
    assert_eq!(manifest.params[1].lower, None);
    let rendered = render(&manifest, "::cube_runtime").unwrap();
    assert!(rendered.contains("lower: f64::NEG_INFINITY"), "the bound is rendered as -inf");
}

#[test]
fn camel_case_names() {
    let manifest = Manifest::from_json(&tiny()).unwrap();
    let rendered = render(&manifest, "::cube_runtime").unwrap();
    assert!(rendered.contains("pub struct EnergyJac("));
    assert!(rendered.contains("pub use energy_jac::EnergyJac;"));
}
