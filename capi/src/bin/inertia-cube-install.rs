//! Installs the C library under a prefix, as `make install` would:
//!
//!     cargo run --release -p inertia-cube-capi --bin inertia-cube-install -- --prefix /usr/local
//!
//! puts `lib/libinertia_cube_c.so`, `lib/libinertia_cube_c.a`,
//! `include/inertia_cube.h` and `lib/pkgconfig/inertia_cube.pc` there, so
//! that `cc app.c $(pkg-config --cflags --libs inertia_cube)` builds a
//! program against it (`--static` adds what the static library needs).
use std::fs;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

const HEADER: &str = include_str!("../../include/inertia_cube.h");
/// What a program that links the static library needs after it, besides
/// what this crate's own dependencies link (the C runtime's libraries).
const SYSTEM_LIBS: &str = "-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc";

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("inertia-cube-install: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut prefix = None;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--prefix" => prefix = Some(PathBuf::from(args.next().ok_or("--prefix needs a folder")?)),
            "-h" | "--help" => {
                println!("usage: inertia-cube-install --prefix FOLDER");
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?} (usage: --prefix FOLDER)")),
        }
    }
    let prefix = prefix.ok_or("--prefix FOLDER is required")?;
    let prefix = if prefix.is_absolute() {
        prefix
    } else {
        std::env::current_dir().map_err(|e| e.to_string())?.join(prefix)
    };
    // cargo puts the libraries of this package beside its binaries (after
    // `cargo build`), or in `deps/` there (while `cargo test` builds).
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this program: {e}"))?;
    let here = exe.parent().ok_or("this program has no folder")?;
    let built = [here.to_path_buf(), here.join("deps")]
        .into_iter()
        .find(|dir| dir.join("libinertia_cube_c.so").exists() && dir.join("libinertia_cube_c.a").exists())
        .unwrap_or_else(|| here.to_path_buf());
    let lib = prefix.join("lib");
    let include = prefix.join("include");
    let pkgconfig = lib.join("pkgconfig");
    for dir in [&lib, &include, &pkgconfig] {
        fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    for name in ["libinertia_cube_c.so", "libinertia_cube_c.a"] {
        copy(&built.join(name), &lib.join(name))?;
    }
    write(&include.join("inertia_cube.h"), HEADER)?;
    let pc = format!(
        "prefix={prefix}\nlibdir=${{prefix}}/lib\nincludedir=${{prefix}}/include\n\n\
         Name: inertia_cube\n\
         Description: Contact-implicit trajectory optimization, MPC and the exact-contact simulator of generated contact models\n\
         Version: {version}\n\
         Cflags: -I${{includedir}}\n\
         Libs: -L${{libdir}} -linertia_cube_c\n\
         Libs.private: {private} {SYSTEM_LIBS}\n",
        prefix = prefix.display(),
        version = env!("CARGO_PKG_VERSION"),
        private = inertia_ipopt_sys::LINK_FLAGS,
    );
    write(&pkgconfig.join("inertia_cube.pc"), &pc)?;
    println!("installed the C library under {}", prefix.display());
    Ok(())
}

fn copy(from: &Path, to: &Path) -> Result<(), String> {
    fs::copy(from, to).map(|_| ()).map_err(|e| {
        format!("cannot copy {} to {}: {e} (build it first: cargo build --release -p inertia-cube-capi)", from.display(), to.display())
    })
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    fs::write(path, text).map_err(|e| format!("cannot write {}: {e}", path.display()))
}
