//! Compiles the C interface (cpp/ic_ipopt.cpp), its multifrontal LDL^T
//! (cpp/ic_ldl.cpp) and Ipopt's MUMPS interface
//! against the Ipopt 3.14 that `ipopt-src` builds, and links Debian's
//! sequential MUMPS (`libmumps-seq-dev`) and SuiteSparse's AMD
//! (`libsuitesparse-dev`), which orders the multifrontal factorization.
//!
//! Everything a dependent crate needs to link is printed here, so a crate
//! that depends on inertia-cube builds with a plain `cargo build`: no
//! environment variable, no `.cargo/config.toml`.

use std::env;
use std::path::{Path, PathBuf};

/// Where Debian puts MUMPS's headers: `dmumps_c.h` beside the MPI ones,
/// and the sequential library's stand-in `mpi.h` under `mumps_seq/`.
const MUMPS_INCLUDE_DIRS: &[&str] = &["/usr/include/mumps_seq", "/usr/include"];

/// Where distributions put SuiteSparse's `amd.h` (Debian, Fedora and
/// Homebrew under `suitesparse/`, some builds from source at the top).
const AMD_INCLUDE_DIRS: &[&str] = &["/usr/include/suitesparse", "/usr/local/include/suitesparse", "/usr/include"];

fn main() {
    println!("cargo:rerun-if-changed=cpp/ic_ipopt.cpp");
    println!("cargo:rerun-if-changed=cpp/ic_ipopt.h");
    println!("cargo:rerun-if-changed=cpp/ic_ldl.cpp");
    println!("cargo:rerun-if-changed=cpp/ic_blas.cpp");
    println!("cargo:rerun-if-changed=cpp/ic_ldl.hpp");
    println!("cargo:rerun-if-changed=cpp/ic_structure_cache.hpp");
    println!("cargo:rerun-if-env-changed=INERTIA_MUMPS_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=INERTIA_MUMPS_LIB_DIR");
    println!("cargo:rerun-if-env-changed=INERTIA_AMD_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=INERTIA_AMD_LIB_DIR");

    // ipopt-src (links = "Ipopt") passes on the folders of Ipopt's sources.
    let ipopt_dirs: Vec<PathBuf> = env::var_os("DEP_IPOPT_INCLUDE")
        .map(|dirs| env::split_paths(&dirs).collect())
        .unwrap_or_default();
    let linear_solvers = ipopt_dirs
        .iter()
        .find(|dir| dir.ends_with("Algorithm/LinearSolvers"))
        .unwrap_or_else(|| panic!("ipopt-src did not pass on Ipopt's Algorithm/LinearSolvers folder (DEP_IPOPT_INCLUDE)"));
    let mumps_interface = linear_solvers.join("IpMumpsSolverInterface.cpp");
    // ipopt-src compiles Ipopt's LAPACK wrappers empty unless it also
    // builds MUMPS; they are compiled again here, with LAPACK.
    let lapack_wrappers = ipopt_dirs
        .iter()
        .find(|dir| dir.ends_with("LinAlg"))
        .map(|dir| dir.join("IpLapack.cpp"))
        .unwrap_or_else(|| panic!("ipopt-src did not pass on Ipopt's LinAlg folder (DEP_IPOPT_INCLUDE)"));

    let mumps_include: Vec<PathBuf> = match env::var_os("INERTIA_MUMPS_INCLUDE_DIR") {
        Some(dir) => vec![PathBuf::from(dir)],
        None => MUMPS_INCLUDE_DIRS.iter().map(PathBuf::from).collect(),
    };
    if !mumps_include.iter().any(|dir| dir.join("dmumps_c.h").exists()) {
        panic!(
            "MUMPS's header dmumps_c.h is not in {:?}: install Debian's libmumps-seq-dev \
             (apt-get install libmumps-seq-dev), or set INERTIA_MUMPS_INCLUDE_DIR",
            mumps_include
        );
    }

    let amd_include: Vec<PathBuf> = match env::var_os("INERTIA_AMD_INCLUDE_DIR") {
        Some(dir) => vec![PathBuf::from(dir)],
        None => AMD_INCLUDE_DIRS.iter().map(PathBuf::from).collect(),
    };
    let amd_dir = amd_include.iter().find(|dir| dir.join("amd.h").exists()).unwrap_or_else(|| {
        panic!(
            "SuiteSparse's header amd.h is not in {:?}: install Debian's libsuitesparse-dev \
             (apt-get install libsuitesparse-dev), or set INERTIA_AMD_INCLUDE_DIR",
            amd_include
        )
    });

    let out_dir = PathBuf::from(env::var("OUT_DIR").unwrap());
    // Ipopt's headers include "config.h" when HAVE_CONFIG_H is set, as
    // ipopt-src builds them; an empty one suffices, the macros come below.
    std::fs::write(out_dir.join("config.h"), "").unwrap();

    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++11")
        .warnings(false)
        .define("HAVE_CONFIG_H", None)
        .define("IPOPTLIB_BUILD", None)
        .define("IPOPT_HAS_MUMPS", None)
        .define("IPOPT_HAS_LAPACK", None)
        .define("IPOPT_C_FINITE", Some("std::isfinite"))
        .define("IPOPT_LAPACK_FUNC(name,NAME)", Some("name ## _"))
        .define("IPOPT_LAPACK_FUNC_(name,NAME)", Some("name ## _"))
        .include(&out_dir)
        .include("cpp")
        .includes(&ipopt_dirs)
        // The compiler searches /usr/include anyway; naming it would
        // reorder the system headers.
        .includes(mumps_include.iter().filter(|dir| !dir.ends_with("usr/include")))
        .includes(Some(amd_dir).filter(|dir| !dir.ends_with("usr/include")))
        .file("cpp/ic_ipopt.cpp")
        .file("cpp/ic_ldl.cpp")
        .file("cpp/ic_blas.cpp")
        .file(&mumps_interface)
        .file(&lapack_wrappers);
    build.compile("inertia_ipopt");

    if let Some(dir) = env::var_os("INERTIA_MUMPS_LIB_DIR") {
        println!("cargo:rustc-link-search=native={}", Path::new(&dir).display());
    }
    if let Some(dir) = env::var_os("INERTIA_AMD_LIB_DIR") {
        println!("cargo:rustc-link-search=native={}", Path::new(&dir).display());
    }
    // MUMPS's shared libraries carry their own METIS and SCOTCH; Debian
    // ships LAPACK's and BLAS's unversioned names only in the -dev packages.
    let mut libs: Vec<Lib> = ["dmumps_seq", "mumps_common_seq", "pord_seq", "mpiseq_seq", "amd"]
        .iter()
        .map(|name| Lib::Named(name.to_string()))
        .collect();
    libs.extend(["lapack", "blas"].iter().map(|name| shared_library(name)));
    libs.push(Lib::Named("stdc++".into()));
    for lib in &libs {
        match lib {
            Lib::Named(name) => println!("cargo:rustc-link-lib=dylib={name}"),
            Lib::File(file) => println!("cargo:rustc-link-lib=dylib:+verbatim={file}"),
        }
    }
    // The same as linker flags, for C programs that link the static C API.
    let flags: Vec<String> = libs
        .iter()
        .map(|lib| match lib {
            Lib::Named(name) => format!("-l{name}"),
            Lib::File(file) => format!("-l:{file}"),
        })
        .collect();
    std::fs::write(out_dir.join("link_flags.txt"), flags.join(" ")).unwrap();
    println!("cargo:include={}", Path::new(env!("CARGO_MANIFEST_DIR")).join("cpp").display());
}

enum Lib {
    /// `-lNAME`
    Named(String),
    /// `-l:FILE`
    File(String),
}

/// `lib` by its unversioned name when a linker would find it, otherwise the
/// runtime package's `lib<name>.so.3` (Debian's liblapack3 and libblas3,
/// which MUMPS depends on).
fn shared_library(lib: &str) -> Lib {
    let dirs = ["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/local/lib"];
    let unversioned = format!("lib{lib}.so");
    if dirs.iter().any(|dir| Path::new(dir).join(&unversioned).exists()) {
        Lib::Named(lib.to_string())
    } else {
        Lib::File(format!("{unversioned}.3"))
    }
}
