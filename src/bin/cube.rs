//! `cube`: the command-line front end of inertia-cube.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use inertia_cube::checks::check_all_derivatives;
use inertia_cube::model::{self, MODEL_INFO};
use inertia_cube::runtime::derivcheck::CheckSettings;

#[derive(Parser)]
#[command(name = "cube", version, about = "Trajectory optimization and MPC for the reaction-wheel cube")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect and check the generated model.
    Model {
        #[command(subcommand)]
        action: ModelAction,
    },
}

#[derive(Subcommand)]
enum ModelAction {
    /// Print dimensions, parameters and generated functions.
    Info,
    /// Cross-check the compiled C against the manifest and every derivative
    /// against finite differences.
    Check {
        /// Points per contact case (4 cases: free, touching, penetrating, perturbed parameters).
        #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        points: u64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Model { action: ModelAction::Info } => {
            let m = &MODEL_INFO;
            println!("model {} (CasADi {}, sources {})", m.name, m.casadi_version, m.source_hash);
            println!("dimensions {:?}", m.dims);
            println!("states {:?}", m.state_names);
            println!("forces {:?}", m.force_names);
            println!("parameters:");
            for p in m.params {
                println!("  {:5} = {:<6} {} {}", p.name, p.default, p.allowed_range(), p.doc);
            }
            println!("functions:");
            for f in m.functions {
                let ins: Vec<String> = f.inputs.iter().map(|io| format!("{}[{}]", io.name, io.len())).collect();
                let out = &f.outputs[0];
                println!(
                    "  {:28} ({}) -> {} {}x{} nnz {}",
                    f.role,
                    ins.join(", "),
                    out.name,
                    out.sparsity.nrow,
                    out.sparsity.ncol,
                    out.sparsity.nnz()
                );
            }
            ExitCode::SUCCESS
        }
        Command::Model { action: ModelAction::Check { points } } => {
            if let Err(e) = model::verify() {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
            println!("compiled C matches the manifest ({} functions)", MODEL_INFO.functions.len());
            let settings = CheckSettings::default();
            match check_all_derivatives(points, &settings) {
                Ok(results) => {
                    for r in &results {
                        println!("{:34} {:5} points  max scaled error {:.1e}", r.function, r.points, r.max_scaled_error);
                    }
                    println!("all {} derivatives within {:e} of central differences", results.len(), settings.tol);
                    ExitCode::SUCCESS
                }
                Err((at, e)) => {
                    eprintln!("error: {at}: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
