//! Builds and runs examples/c/swing_up_and_balance.c with the system C
//! compiler against the library this test was built with (dynamically with
//! an rpath, and statically), and examples/python/swing_up_and_balance.py
//! with python3 and ctypes when python3 is present.

use std::f64::consts::FRAC_PI_4;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Where `cargo test` put this crate's C libraries: next to the test binary
/// (`target/<profile>/deps`), or `target/<profile>` after a `cargo build`.
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("target/<profile>/deps").to_path_buf();
    let candidates = [deps.clone(), deps.parent().map(Path::to_path_buf).unwrap_or_else(|| deps.clone())];
    let has_both = |d: &Path| ["libinertia_cube_c.so", "libinertia_cube_c.a"].iter().all(|n| d.join(n).exists());
    candidates.iter().find(|d| has_both(d)).cloned().unwrap_or_else(|| {
        panic!(
            "libinertia_cube_c.so/.a not found in {} or {}: cargo test -p inertia-cube-capi builds them",
            candidates[0].display(),
            candidates[1].display()
        )
    })
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn compiler() -> String {
    std::env::var("CC").unwrap_or_else(|_| "cc".into())
}

fn show(out: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// The number after `key` on the first line of `text` that contains it.
fn value_after(text: &str, key: &str) -> f64 {
    let line = text.lines().find(|l| l.contains(key)).unwrap_or_else(|| panic!("no line with {key:?} in\n{text}"));
    let rest = &line[line.find(key).unwrap() + key.len()..];
    let token: String = rest.trim_start().chars().take_while(|c| !c.is_whitespace() && *c != ',' && *c != '(').collect();
    token.parse().unwrap_or_else(|_| panic!("cannot parse {token:?} after {key:?} in {line:?}"))
}

/// The results both examples print, checked.
fn check_results(out: &Output) {
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(out.status.success(), "the example failed:\n{}", show(out));
    assert!(text.contains("result: OK"), "{}", show(out));
    assert!(text.contains("swing-up: status 0, success 1, N = 50"), "{}", show(out));
    let theta = value_after(&text, "swing-up: final theta =");
    assert!((theta - FRAC_PI_4).abs() < 1e-6, "final theta {theta}");
    assert!(value_after(&text, "worst residual") <= 1e-6, "{text}");
    let error = value_after(&text, "balance: final |theta - upright| =");
    assert!(error < 0.01, "balance error {error}");
    // Fallbacks (a QP over its 50 ms wall-clock limit, e.g. on a loaded
    // machine) are allowed: the balance itself is the criterion.
    assert!(text.contains("250 MPC steps"), "{text}");
    // The swing-up from flat with no reference, balanced at the end.
    let error = value_after(&text, "swing-up without a reference: final |theta - upright| =");
    assert!(error < 0.01, "reference-free swing-up error {error}");
    // Its statistics, through ic_controller_stats: every step counted, the
    // balance MPC's 20 ms period after the handover.
    let stats = text.lines().find(|l| l.contains("swing-up without a reference: ") && l.contains(" steps, ")).unwrap_or_else(|| panic!("no statistics in\n{text}"));
    let steps: usize = stats.split("reference: ").nth(1).and_then(|r| r.split(' ').next()).and_then(|n| n.parse().ok()).unwrap_or(0);
    assert!(steps > 100, "{stats}");
    assert!(stats.contains("period now 20 ms"), "{stats}");
    println!("{text}");
}

fn build_and_run(static_link: bool) {
    let lib = lib_dir();
    let repo = repo();
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join(if static_link { "swing_up_and_balance_static" } else { "swing_up_and_balance" });
    let mut cc = Command::new(compiler());
    cc.args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"])
        .arg("-I")
        .arg(repo.join("capi/include"))
        .arg(repo.join("examples/c/swing_up_and_balance.c"))
        .arg("-o")
        .arg(&exe);
    if static_link {
        // The libraries `cargo rustc --print native-static-libs` names.
        cc.arg(lib.join("libinertia_cube_c.a"));
        cc.args(inertia_ipopt_sys::LINK_FLAGS.split_whitespace());
        cc.args(["-lgcc_s", "-lutil", "-lrt", "-lpthread", "-lm", "-ldl", "-lc"]);
    } else {
        cc.arg("-L").arg(&lib).arg("-linertia_cube_c").arg(format!("-Wl,-rpath,{}", lib.display())).arg("-lm");
    }
    let built = cc.output().unwrap_or_else(|e| panic!("cannot run the C compiler {:?}: {e}", compiler()));
    assert!(built.status.success(), "compiling the C example failed ({cc:?}):\n{}", show(&built));
    let out = Command::new(&exe).output().expect("run the C example");
    check_results(&out);
}

#[test]
fn c_example_builds_against_an_installed_prefix_through_pkg_config() {
    let prefix = Path::new(env!("CARGO_TARGET_TMPDIR")).join("installed-prefix");
    let _ = std::fs::remove_dir_all(&prefix);
    let installed = Command::new(env!("CARGO_BIN_EXE_inertia-cube-install")).arg("--prefix").arg(&prefix).output().unwrap();
    assert!(installed.status.success(), "{}", show(&installed));
    for file in ["lib/libinertia_cube_c.so", "lib/libinertia_cube_c.a", "include/inertia_cube.h", "lib/pkgconfig/inertia_cube.pc"] {
        assert!(prefix.join(file).is_file(), "{file} not installed");
    }
    let flags = Command::new("pkg-config")
        .args(["--cflags", "--libs", "inertia_cube"])
        .env("PKG_CONFIG_PATH", prefix.join("lib/pkgconfig"))
        .output()
        .expect("pkg-config (apt-get install pkg-config)");
    assert!(flags.status.success(), "{}", show(&flags));
    let flags = String::from_utf8(flags.stdout).unwrap();
    assert!(flags.contains(&format!("-I{}", prefix.join("include").display())), "{flags}");
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join("swing_up_and_balance_pkg_config");
    let mut cc = Command::new(compiler());
    cc.args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"])
        .arg(repo().join("examples/c/swing_up_and_balance.c"))
        .arg("-o")
        .arg(&exe)
        .args(flags.split_whitespace())
        .arg("-lm");
    let built = cc.output().unwrap();
    assert!(built.status.success(), "compiling against the installed prefix failed ({cc:?}):\n{}", show(&built));
    let out = Command::new(&exe).env("LD_LIBRARY_PATH", prefix.join("lib")).output().expect("run the C example");
    check_results(&out);
}

#[test]
fn c_example_dynamic() {
    build_and_run(false);
}

#[test]
fn c_example_static() {
    build_and_run(true);
}

#[test]
fn python_example() {
    let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
    if Command::new(&python).arg("--version").output().map_or(true, |o| !o.status.success()) {
        println!("SKIP python_example: {python} is not available");
        return;
    }
    let out = Command::new(&python)
        .arg(repo().join("examples/python/swing_up_and_balance.py"))
        .arg(lib_dir().join("libinertia_cube_c.so"))
        .output()
        .expect("run the Python example");
    check_results(&out);
}
