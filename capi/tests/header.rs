//! The committed C header must be what cbindgen generates from src/lib.rs
//! now. Refresh it with
//!     INERTIA_CUBE_BLESS_HEADER=1 cargo test --release -p inertia-cube-capi --test header

use std::path::Path;

const BLESS: &str = "INERTIA_CUBE_BLESS_HEADER";
const REFRESH: &str = "INERTIA_CUBE_BLESS_HEADER=1 cargo test --release -p inertia-cube-capi --test header";

fn generate() -> String {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("capi/cbindgen.toml parses");
    let bindings =
        cbindgen::Builder::new().with_config(config).with_src(dir.join("src/lib.rs")).generate().expect("cbindgen generates the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).expect("the header is UTF-8")
}

#[test]
fn committed_header_is_fresh() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("include/inertia_cube.h");
    let fresh = generate();
    if std::env::var_os(BLESS).is_some_and(|v| v == "1") {
        std::fs::write(&path, &fresh).expect("write include/inertia_cube.h");
        eprintln!("wrote {}", path.display());
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != fresh {
        let first = committed.lines().zip(fresh.lines()).position(|(a, b)| a != b);
        let detail = match first {
            Some(i) => format!(
                "first difference at line {}:\n  committed: {}\n  generated: {}",
                i + 1,
                committed.lines().nth(i).unwrap_or(""),
                fresh.lines().nth(i).unwrap_or("")
            ),
            None => format!("committed has {} lines, generated {}", committed.lines().count(), fresh.lines().count()),
        };
        panic!("{} is stale ({detail}).\nRefresh it with:\n    {REFRESH}", path.display());
    }
}

#[test]
fn header_declares_the_api() {
    let h = generate();
    for name in [
        "IC_OK = 0",
        "IC_NULL_POINTER",
        "IC_INVALID_ARGUMENT",
        "IC_SOLVE_FAILED",
        "IC_INTERNAL",
        "typedef struct ic_trajopt ic_trajopt;",
        "typedef struct ic_mpc ic_mpc;",
        "typedef struct ic_sim ic_sim;",
        "ic_trajopt_solve(",
        "ic_mpc_step(",
        "ic_sim_step(",
        "const char *ic_last_error(const void *handle);",
        "#define IC_MPC_OPTIONS_SIZE 64",
        "ic_model_dims(",
        "ic_balance_start(",
    ] {
        assert!(h.contains(name), "the header lacks {name:?}");
    }
}

/// The committed header compiles on its own as C99 and, where a C++
/// compiler exists, as C++ (its `extern "C"` block).
#[test]
fn header_compiles_as_c_and_cpp() {
    use std::process::Command;
    let include = Path::new(env!("CARGO_MANIFEST_DIR")).join("include");
    let src = Path::new(env!("CARGO_TARGET_TMPDIR")).join("header_only.c");
    std::fs::write(&src, "#include \"inertia_cube.h\"\nint main(void) { return IC_OK + (int)IC_MPC_OPTIONS_SIZE - 64; }\n").unwrap();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fsyntax-only", "-I"])
        .arg(&include)
        .arg(&src)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cc}: {e}"));
    assert!(out.status.success(), "C99: {}", String::from_utf8_lossy(&out.stderr));
    let cxx = std::env::var("CXX").unwrap_or_else(|_| "c++".into());
    match Command::new(&cxx).args(["-x", "c++", "-std=c++11", "-Wall", "-Werror", "-fsyntax-only", "-I"]).arg(&include).arg(&src).output() {
        Ok(out) => assert!(out.status.success(), "C++: {}", String::from_utf8_lossy(&out.stderr)),
        Err(e) => println!("SKIP the C++ check: cannot run {cxx}: {e}"),
    }
}
