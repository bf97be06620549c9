//! The `cube` command over the built-in models plus the triangle `tribot`
//! (the default here): `cargo run --release -- trajopt flop --preset strict`,
//! `... trajopt swing-up`, `... mpc balance`, `plot`, `animate`: every
//! command, for a model the toolchain's repository does not know.

fn main() -> std::process::ExitCode {
    inertia_cube::cli::main(tribot::registry())
}
