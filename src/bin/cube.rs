//! `cube`: the command line of inertia-cube over its built-in models
//! (`--model NAME`, default `cube2d`); see [`inertia_cube::cli`].

fn main() -> std::process::ExitCode {
    inertia_cube::cli::main(inertia_cube::registry::Registry::builtin())
}
