//! The `cube` command as a library function over a [`Registry`]: the
//! `cube` binary is [`main`] over [`Registry::builtin`], and a crate of a
//! user's own gets every command for its models with the same few lines
//! over its registry:
//!
//! ```no_run
//! fn main() -> std::process::ExitCode {
//!     let registry = inertia_cube::registry::Registry::builtin();
//!     // .with_model_like(&my_models::hexbot::MODEL_INFO, "cube2d").unwrap()
//!     inertia_cube::cli::main(registry)
//! }
//! ```
//!
//! This file holds the arguments, the dispatch and what the commands
//! share; each command family is a module of its own.

mod demo;
mod mpc;
mod new;
mod trajopt_commands;

use demo::run_demo;
use new::run_new;
use mpc::run_mpc;
use trajopt_commands::{run_bench, run_grid, run_trajopt};

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};

use crate::registry::Registry;
use crate::checks::check_all_derivatives;
use crate::control::runs::{self, ControllerKind, MpcConfig, Resolve};
use crate::control::{Formulation, LoopResult, Metrics};
use crate::progress;
use crate::runtime::derivcheck::CheckSettings;
use crate::runtime::ipopt::forget_factorization_analyses;
use crate::runtime::ipopt::ConfigValue;
use crate::runtime::run_folder::{self, Committed, Replace, RunFolder};
use crate::runtime::trajectory;
use crate::runtime::ModelInfo;
use crate::trajopt::{self, output, FeasibilityStop, Friction, Integrator, Objective, Preset, RawConfig};

#[derive(Parser)]
#[command(name = "cube", version, about = "Contact-implicit trajectory optimization and MPC of generated contact models")]
struct Cli {
    /// The generated model (see `cube model list`) [default: cube2d, or the
    /// `model` of a --config file]
    #[arg(long, global = true)]
    model: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect and check the generated models.
    Model {
        #[command(subcommand)]
        action: ModelAction,
    },
    /// Contact-implicit trajectory optimization of one of the model's problems.
    Trajopt(TrajoptArgs),
    /// The convergence grid: the naive guess + seeded perturbations per configuration.
    TrajoptGrid(GridArgs),
    /// Scaling benchmark: solve time, iterations, time per iteration, evaluation share vs N.
    TrajoptBench(BenchArgs),
    /// Figures (PNG + SVG) of a run folder or trajectory.csv: inputs, contact forces, states, MPC solve time.
    Plot {
        /// A run folder (with trajectory.csv) or a trajectory CSV file.
        input: PathBuf,
        /// Output folder (default: the run folder).
        #[arg(short = 'o', long = "out")]
        out: Option<PathBuf>,
        /// Replace existing figure files that this project did not write.
        #[arg(long)]
        overwrite: bool,
    },
    /// A self-contained HTML animation (canvas, play/pause, time slider, speed) of a run folder or trajectory.csv.
    Animate {
        /// A run folder (with trajectory.csv) or a trajectory CSV file.
        input: PathBuf,
        /// Output HTML file.
        #[arg(short = 'o', long = "out")]
        out: PathBuf,
        /// Replace an existing file that this project did not write.
        #[arg(long)]
        overwrite: bool,
    },
    /// The one-command demo: trajectory-optimization swing-up, MPC swing-up and balance on the
    /// simulator, with figures and animations in out/demo/.
    Demo {
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
        /// Let an unsuccessful run replace a successful one.
        #[arg(long)]
        overwrite: bool,
    },
    /// Closed-loop control on the exact-contact simulator.
    Mpc {
        #[command(subcommand)]
        action: MpcAction,
    },
    /// A crate of your own for a model of your own (like `cargo new`): `cube new PATH --model FILE.py
    /// [--like MODEL]` writes the model file, its generated code, a one-call build.rs and a main.rs that
    /// is this command over the built-in models plus yours. Here `--model` is the model file NAME.py (a
    /// `build()` returning a MechanicalSystem named NAME).
    New {
        /// The new crate's folder (new or empty).
        path: PathBuf,
        /// Give the model the problem definitions of this registered model (e.g. cube2d: any
        /// polygon with a wheel whose contacts are named A, B, ...).
        #[arg(long)]
        like: Option<String>,
    },
}

#[derive(Subcommand)]
enum ModelAction {
    /// The generated models.
    List,
    /// Print dimensions, parameters, problems and generated functions.
    Info,
    /// Cross-check the compiled C against the manifest and every derivative
    /// against finite differences.
    Check {
        /// Points per contact case (4 cases: free, touching, penetrating, perturbed parameters).
        #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        points: u64,
    },
}

#[derive(Subcommand)]
enum MpcAction {
    /// Balance at rest on the model's contact from an offset.
    Balance(MpcArgs),
    /// Track a trajectory-optimization reference (the cube: swing up from lying flat), then balance.
    SwingUp(SwingArgs),
    /// Jump up by braking the wheel (model cube2d_brake, motor |u| <= 4 N m,
    /// below the tipping torque): the jump-up plan fed forward, then balance.
    JumpUp(JumpArgs),
    /// Robustness sweep: offsets, model mismatch, pushes, noise; MPC vs LQR vs PD.
    Sweep {
        #[arg(long, default_value = "out/mpc-sweep.csv")]
        out: PathBuf,
        /// Replace an existing file that this project did not write.
        #[arg(long)]
        overwrite: bool,
        /// The plant's contact: `exact` (the LCP simulator) or `compliant`.
        #[arg(long, default_value = "exact")]
        plant: cube_runtime::control::plants::ContactModel,
        /// Closed loops run at once, on as many threads (the rows are the
        /// same for any number) [default: the available cores].
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
        jobs: Option<u64>,
    },
    /// Soak: a long balance with pushes every few seconds; reports QP failures and memory.
    Soak {
        /// Simulated minutes.
        #[arg(long, default_value_t = 10.0)]
        minutes: f64,
        #[arg(long, default_value_t = 3.0)]
        push_every: f64,
    },
    /// Per-step controller time at several horizons.
    Bench {
        #[arg(long, value_delimiter = ',', default_values_t = [10usize, 30, 60])]
        horizons: Vec<usize>,
        /// Instead: the contact-implicit MPC's real-time levers (horizon
        /// against period, iteration cap per period, the first plan), each
        /// on the nominal swing-up on both plants, in one run.
        #[arg(long)]
        levers: bool,
    },
}

#[derive(Args)]
struct MpcArgs {
    /// A TOML file with any of the fields of a run's config.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    controller: Option<ControllerKind>,
    #[arg(long, allow_hyphen_values = true)]
    offset: Option<f64>,
    #[arg(long)]
    duration: Option<f64>,
    #[arg(long)]
    horizon: Option<usize>,
    /// Control period, s.
    #[arg(long)]
    dt: Option<f64>,
    #[arg(long)]
    sim_dt: Option<f64>,
    #[arg(long)]
    u_max: Option<f64>,
    #[arg(long)]
    friction_margin: Option<f64>,
    #[arg(long)]
    formulation: Option<Formulation>,
    #[arg(long)]
    torque_noise: Option<f64>,
    #[arg(long)]
    seed: Option<u64>,
    /// Parameter of the controller's model (and of the plant, unless
    /// --plant-param sets it), NAME=VALUE (repeatable).
    #[arg(long = "param", value_parser = parse_param)]
    params: Vec<(String, f64)>,
    /// Plant parameter override NAME=VALUE (repeatable): model mismatch.
    #[arg(long = "plant-param", value_parser = parse_param)]
    plant_params: Vec<(String, f64)>,
    /// The plant's contact: `exact` (complementarity, the LCP simulator) or
    /// `compliant` (spring-damper contacts, regularized Coulomb friction).
    #[arg(long)]
    plant: Option<cube_runtime::control::plants::ContactModel>,
    /// The compliant contact's time constant, s (default 0.002).
    #[arg(long)]
    contact_time_constant: Option<f64>,
    /// The compliant contact's damping ratio (default 1: critically damped).
    #[arg(long)]
    contact_damping_ratio: Option<f64>,
    /// Output folder: new, empty, or an earlier run folder.
    #[arg(long, default_value = "out/mpc")]
    out: PathBuf,
    /// Let an unsuccessful run replace a successful one in `--out`.
    #[arg(long)]
    overwrite: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
}

#[derive(Args)]
struct SwingArgs {
    #[command(flatten)]
    common: MpcArgs,
    /// A trajectory.csv to track (default: solve the model's reference), or
    /// `none`: the contact-implicit MPC from the ground, no reference.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// With `--reference none`: the contact-implicit MPC balances too,
    /// instead of handing over to the balance MPC near the upright (which
    /// brings the wheel to rest).
    #[arg(long)]
    no_handover: bool,
    /// With `--reference none`: the robustness table (perturbed starts,
    /// +-20 % mass and friction in the plant) instead of one run.
    #[arg(long)]
    table: bool,
    /// With `--table`: closed loops run at once, on as many threads; the
    /// real-time factors are measured with the others running, so
    /// `--jobs 1` gives a core to each [default: the available cores].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    jobs: Option<u64>,
}

#[derive(Args)]
struct JumpArgs {
    #[command(flatten)]
    common: MpcArgs,
    /// A jump-up trajectory.csv to play (default: solve the strict jump-up
    /// with the run's model, parameters and motor limit).
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Brake first when the wheel turns this many times as fast as the plan
    /// has it at its first brake (default: brake on the plan's clock).
    #[arg(long)]
    brake_speed_scale: Option<f64>,
    /// Instead of one run: the margin, one run per scale of the wheel speed
    /// at the brake (comma-separated, e.g. 0.8,0.9,1,1.1), as a table and
    /// margins.csv in --out.
    #[arg(long, value_delimiter = ',')]
    margins: Vec<f64>,
}

#[derive(Args)]
struct TrajoptArgs {
    /// Which problem of the model (overrides the file's `problem`; `cube model info` lists them).
    problem: Option<String>,
    /// A TOML problem file; flags override its fields.
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    preset: Option<Preset>,
    /// Number of intervals N.
    #[arg(long)]
    knots: Option<usize>,
    #[arg(long)]
    objective: Option<Objective>,
    #[arg(long)]
    friction: Option<Friction>,
    #[arg(long)]
    integrator: Option<Integrator>,
    #[arg(long)]
    t_min: Option<f64>,
    #[arg(long)]
    t_max: Option<f64>,
    #[command(flatten)]
    continuation: ContinuationArgs,
    #[arg(long)]
    u_max: Option<f64>,
    #[arg(long)]
    f_max: Option<f64>,
    #[arg(long)]
    pen_max: Option<f64>,
    #[arg(long)]
    defect_tol: Option<f64>,
    /// First relaxation of the continuation.
    #[arg(long)]
    eps_start: Option<f64>,
    /// Largest relaxation accepted as the answer when later stages fail
    /// (strict: 1e-6; eps itself when --eps is given).
    #[arg(long)]
    eps_accept: Option<f64>,
    /// A previous trajectory.csv as initial guess (resampled to N).
    #[arg(long)]
    guess: Option<PathBuf>,
    /// Perturb the naive guess with this seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Model parameter override, NAME=VALUE (repeatable), e.g. --param mu=0.2.
    #[arg(long = "param", value_parser = parse_param)]
    params: Vec<(String, f64)>,
    #[arg(long)]
    max_iter: Option<u64>,
    /// Any Ipopt option, NAME=VALUE (repeatable; integers, floats, else strings).
    #[arg(long = "ipopt", value_parser = parse_ipopt_option)]
    ipopt_options: Vec<(String, ConfigValue)>,
    /// Ipopt's own log (print_level 5).
    #[arg(long)]
    verbose: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
    /// Output folder: new, empty, or an earlier run folder.
    #[arg(long, default_value = "out/trajopt")]
    out: PathBuf,
    /// Let an unsuccessful run replace a successful one in `--out`.
    #[arg(long)]
    overwrite: bool,
}

/// The continuation's knobs, for measuring a variant on the grid or the
/// benchmark (the same flags as `cube trajopt`).
#[derive(Args, Clone, Default)]
struct ContinuationArgs {
    /// Final complementarity relaxation (strict default 9e-7).
    #[arg(long)]
    eps: Option<f64>,
    /// Factor between stages (default 0.01: 1e-2, 1e-4, 9e-7).
    #[arg(long)]
    eps_factor: Option<f64>,
    /// Initial guess of the total time N h (default: the midpoint of its bounds).
    #[arg(long)]
    t_guess: Option<f64>,
    #[arg(long)]
    feasibility_stop: Option<FeasibilityStop>,
    /// Solve the first relaxation on this many intervals first, then refine
    /// (0: no coarse mesh; default: N/4 for a problem without objective).
    #[arg(long)]
    coarse_knots: Option<usize>,
    /// A setting of the solve strategy, NAME=VALUE (repeatable): retry=true|false,
    /// max_inserted_stages=N, refinement_mu_oracle=probing|quality-function|loqo,
    /// refinement_max_iter=N (0: none), refinement_fallback=true|false,
    /// shorter_guess_fallback=true|false, mesh_base_knots=N (0: no mesh
    /// refinement), mesh_factor=2..16, mesh_stages=N, mesh_multipliers=true|false,
    /// mesh_fallback=true|false.
    #[arg(long = "strategy", value_parser = parse_strategy_setting)]
    strategy: Vec<(String, String)>,
}

impl ContinuationArgs {
    fn base(&self, ipopt: cube_runtime::ipopt::IpoptConfig) -> Result<RawConfig, String> {
        let mut raw = RawConfig {
            eps: self.eps,
            eps_factor: self.eps_factor,
            t_guess: self.t_guess,
            feasibility_stop: self.feasibility_stop,
            coarse_knots: self.coarse_knots,
            ipopt,
            ..RawConfig::default()
        };
        self.apply_strategy(&mut raw)?;
        Ok(raw)
    }

    /// The `--strategy` settings over what `raw` (a problem file) has.
    fn apply_strategy(&self, raw: &mut RawConfig) -> Result<(), String> {
        if self.strategy.is_empty() {
            return Ok(());
        }
        let strategy = raw.strategy.get_or_insert_with(Default::default);
        for (name, value) in &self.strategy {
            strategy.set(name, value).map_err(|e| e.to_string())?;
        }
        Ok(())
    }
}

fn parse_strategy_setting(s: &str) -> Result<(String, String), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("{s:?} is not NAME=VALUE"))?;
    cube_runtime::trajopt::Strategy::default().set(name.trim(), value.trim()).map_err(|e| e.to_string())?;
    Ok((name.trim().to_string(), value.trim().to_string()))
}

#[derive(Args)]
struct GridArgs {
    #[command(flatten)]
    continuation: ContinuationArgs,
    /// Comma-separated models, or `all` (every registered model; a problem
    /// a model refuses, e.g. a roll whose faces differ, is listed as refused)
    /// [default: the --model].
    #[arg(long, value_delimiter = ',')]
    models: Vec<String>,
    /// Comma-separated, e.g. `swing-up,roll` [default: every problem of the model].
    #[arg(long, value_delimiter = ',')]
    problems: Vec<String>,
    /// Comma-separated numbers of intervals, e.g. `50,100,200`.
    #[arg(long, value_delimiter = ',', default_values_t = [50usize, 100, 200])]
    knots: Vec<usize>,
    /// Comma-separated, e.g. `cone,coulomb`.
    #[arg(long, value_delimiter = ',', default_values = ["cone", "coulomb"])]
    frictions: Vec<Friction>,
    /// Guesses per configuration: the naive one and (count - 1) perturbations.
    #[arg(long, default_value_t = 10)]
    count: u64,
    #[arg(long, default_value = "strict")]
    preset: Preset,
    /// Where to write the per-solve CSV of outcomes (the same bytes for
    /// any --jobs); their timings go beside it, to `<stem>.timings.csv`.
    #[arg(long, default_value = "out/trajopt-grid.csv")]
    out: PathBuf,
    /// Replace an existing file that this project did not write.
    #[arg(long)]
    overwrite: bool,
    /// Any Ipopt option for every solve, NAME=VALUE (repeatable).
    #[arg(long = "ipopt", value_parser = parse_ipopt_option)]
    ipopt_options: Vec<(String, ConfigValue)>,
    /// Solves run at once, on as many threads [default: the available cores].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1024))]
    jobs: Option<u64>,
}



#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    continuation: ContinuationArgs,
    /// Comma-separated, e.g. `swing-up,roll` [default: every problem of the model].
    #[arg(long, value_delimiter = ',')]
    problems: Vec<String>,
    /// Comma-separated numbers of intervals [default: 50,100,200,400; with
    /// --scaling 100,400,800,1600].
    #[arg(long, value_delimiter = ',')]
    knots: Vec<usize>,
    /// Comma-separated, e.g. `cone,coulomb` [default: cone; with --scaling
    /// cone,coulomb].
    #[arg(long, value_delimiter = ',')]
    frictions: Vec<Friction>,
    /// The scaling table instead of the profile: iterations (all, and on
    /// N), solve time, time per iteration on N, peak memory and objective
    /// against N, one solve per case (the paths are deterministic).
    #[arg(long)]
    scaling: bool,
    /// Also solve each problem with the CasADi-Python reference (bench/casadi_reference.py)
    /// and print the ratios.
    #[arg(long)]
    reference: bool,
    /// Python with casadi==3.8.2 (default: modelgen/.venv/bin/python, made by modelgen/regenerate.sh).
    #[arg(long, default_value = "modelgen/.venv/bin/python")]
    python: PathBuf,
    /// Any Ipopt option for our solves, NAME=VALUE (repeatable); the reference keeps its own.
    #[arg(long = "ipopt", value_parser = parse_ipopt_option)]
    ipopt_options: Vec<(String, ConfigValue)>,
    /// Solves per configuration, ours and the reference's alternating; the
    /// table shows each side's fastest run, and the ratio of time per
    /// iteration of the median runs beside (the paths are deterministic, so
    /// only the machine's speed differs between runs, and it only slows).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    repeat: u32,
}

fn parse_ipopt_option(s: &str) -> Result<(String, ConfigValue), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got {s:?}"))?;
    Ok((name.trim().to_string(), ConfigValue::parse(value)))
}

fn parse_param(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got {s:?}"))?;
    let v: f64 = value.trim().parse().map_err(|_| format!("parameter {name}: {value:?} is not a number"))?;
    Ok((name.trim().to_string(), v))
}

fn ipopt_config(options: Vec<(String, ConfigValue)>) -> Result<crate::runtime::ipopt::IpoptConfig, String> {
    let mut c = crate::runtime::ipopt::IpoptConfig::default();
    for (name, value) in options {
        c.set_option(&name, value).map_err(|e| e.to_string())?;
    }
    Ok(c)
}

/// Set by the Ctrl-C / SIGTERM handler.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The cancel flag every long computation watches; Ctrl-C and SIGTERM set it.
fn cancel_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        let _ = ctrlc::set_handler(move || {
            if INTERRUPTED.swap(true, Ordering::Relaxed) {
                // A second Ctrl-C: the user does not want to wait.
                eprintln!("interrupted again: exiting now; --out keeps what it held");
                std::process::exit(130);
            }
            f.store(true, Ordering::Relaxed);
            std::thread::spawn(abandon_a_computation_that_ignores_the_stop);
        });
        flag
    })
    .clone()
}

/// How long a stopped computation may take to reach its writing.
const STOP_GRACE: std::time::Duration = std::time::Duration::from_millis(1000);

/// Set when a command starts writing its results: from then on an
/// interrupt lets it finish.
static WRITING: AtomicBool = AtomicBool::new(false);

fn writing_results() {
    WRITING.store(true, Ordering::SeqCst);
}

/// Ipopt sees a stop at its next iteration, closed loops at their next
/// step, and the command then writes what it has. Inside one long
/// factorization (MUMPS's analysis of a KKT matrix with millions of rows
/// takes minutes), or while a large problem is being set up, nothing comes
/// back soon: after [`STOP_GRACE`] the process exits without writing. Run
/// folders are only ever replaced by an atomic exchange, so `--out` keeps
/// what it held, and the next run with it removes the staging folder.
fn abandon_a_computation_that_ignores_the_stop() {
    let start = std::time::Instant::now();
    while start.elapsed() < STOP_GRACE {
        if WRITING.load(Ordering::SeqCst) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    if !WRITING.load(Ordering::SeqCst) {
        if crate::runtime::ipopt::in_ipopt() {
            eprintln!("interrupted inside Ipopt's linear algebra, which does not stop mid-factorization: exiting without writing this run; --out keeps what it held");
        } else {
            eprintln!("interrupted before there was anything to write: exiting; --out keeps what it held");
        }
        std::process::exit(130);
    }
}

fn prepare(out: &Path, overwrite: bool) -> Result<RunFolder, String> {
    let replace = if overwrite { Replace::Always } else { Replace::UnlessItWouldReplaceASuccess };
    RunFolder::prepare(out, replace).map_err(|e| e.to_string())
}

/// Say where a run went when it did not go where it was asked to.
fn report_committed(c: &Committed, asked: &Path) {
    if c.beside {
        eprintln!(
            "note: {} holds a successful run, which was kept; this unsuccessful run was written to {} (pass --overwrite to replace it)",
            asked.display(),
            c.path.display()
        );
    }
}

/// A closed-loop run folder: config, trajectory, summary (with `extra`
/// fields) and any `more_files`, committed into the prepared `folder`.
fn write_loop(
    folder: RunFolder,
    model: &'static ModelInfo,
    cfg: &MpcConfig,
    r: &LoopResult,
    extra: serde_json::Value,
    more_files: Vec<(&str, String)>,
) -> Result<Committed, String> {
    let mut summary = serde_json::to_value(&r.metrics).map_err(|e| e.to_string())?;
    if let Some(obj) = summary.as_object_mut() {
        obj.insert("model".into(), model.name.into());
        if let serde_json::Value::Object(more) = extra {
            obj.extend(more);
        }
    }
    writing_results();
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    let cfg_toml = toml::to_string(cfg).map_err(|e| e.to_string())?;
    let mut files = vec![
        ("config.toml", cfg_toml),
        ("trajectory.csv", crate::control::closed_loop::records_csv(model, &r.records)),
        ("summary.json", json),
    ];
    files.extend(more_files);
    let borrowed: Vec<(&str, &[u8])> = files.iter().map(|(n, t)| (*n, t.as_bytes())).collect();
    folder.commit("closed-loop", r.metrics.success, &borrowed).map_err(|e| e.to_string())
}

fn print_metrics(what: &str, m: &Metrics) {
    println!(
        "{what}: {} (settle {:?} s, max |u| {:.2}, contact {} lift {:.1e} m, slip {:.1e} m, fallbacks {}, solve min/median/p99/max {:.2}/{:.2}/{:.2}/{:.2} ms){}",
        if m.success { "success" } else { "FAILED" },
        m.settle_time.map(|t| (t * 1000.0).round() / 1000.0),
        m.max_abs_u,
        m.contact,
        m.contact_lift,
        m.contact_slip,
        m.fallbacks,
        1e3 * m.solve_min,
        1e3 * m.solve_median,
        1e3 * m.solve_p99,
        1e3 * m.solve_max,
        m.error.as_ref().map_or(String::new(), |e| format!(" error: {e}"))
    );
}

fn model_info(model: &'static ModelInfo) {
    println!("model {} ({}; CasADi {}, sources {})", model.name, model.model_file, model.casadi_version, model.source_hash);
    println!("dimensions {:?}", model.dims);
    println!("states {:?}", model.state_names);
    println!("inputs {:?}", model.input_names);
    println!("forces {:?}", model.force_names);
    println!("parameters:");
    for p in model.params {
        println!("  {:5} = {:<6} {} {}", p.name, p.default, p.allowed_range(), p.doc);
    }
    let problems = crate::problems::of(model);
    println!("trajectory-optimization problems:");
    for p in &problems {
        println!("  {:10} {}", p.name(), p.about());
    }
    if problems.is_empty() {
        println!("  (none defined)");
    }
    println!("functions:");
    for f in model.functions {
        let ins: Vec<String> = f.inputs.iter().map(|io| format!("{}[{}]", io.name, io.len())).collect();
        let out = &f.outputs[0];
        println!("  {:28} ({}) -> {} {}x{} nnz {}", f.role, ins.join(", "), out.name, out.sparsity.nrow, out.sparsity.ncol, out.sparsity.nnz());
    }
}

fn model_check(model: &'static ModelInfo, points: u64) -> Result<bool, String> {
    model.verify().map_err(|e| e.to_string())?;
    println!("{}: compiled C matches the manifest ({} functions)", model.name, model.functions.len());
    let settings = CheckSettings::default();
    let results = check_all_derivatives(model, points, &settings).map_err(|(at, e)| format!("{at}: {e}"))?;
    for r in &results {
        println!("{:34} {:5} points  max scaled error {:.1e}", r.function, r.points, r.max_scaled_error);
    }
    println!("all {} derivatives of {} within {:e} of central differences", results.len(), model.name, settings.tol);
    Ok(true)
}

/// The exit codes (README, "Reliability"): 0 success; 1 an error (bad input,
/// a refused output folder, a failed build of the problem); 2 a usage error
/// (clap's own); 3 the work finished but did not succeed (e.g. a solve that
/// did not converge); 130 interrupted by Ctrl-C or SIGTERM.
fn exit_code(result: Result<bool, String>) -> ExitCode {
    if INTERRUPTED.load(Ordering::Relaxed) {
        if let Err(e) = &result {
            eprintln!("error: {e}");
        }
        return ExitCode::from(130);
    }
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(3),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Run the `cube` command line (`std::env::args`) over `registry`, which
/// becomes the process's current registry: every model, problem and
/// closed-loop task the commands name is looked up there.
pub fn main(registry: Registry) -> ExitCode {
    main_from(std::env::args_os(), registry)
}

/// [`main`] with the arguments given (the first is the program's name).
pub fn main_from<I, T>(args: I, registry: Registry) -> ExitCode
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    // Behave like a Unix tool when the reader of a pipe goes away (`cube ... | head`):
    // end quietly instead of panicking on a failed print.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    registry.install();
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            // clap's own rendering and exit code (2 for a usage error, 0 for --help).
            let _ = e.print();
            return ExitCode::from(e.exit_code().clamp(0, 255) as u8);
        }
    };
    let given = cli.model.clone();
    let model = given.clone().unwrap_or_else(|| crate::models::default_name().to_string());
    let info = || crate::models::by_name(&model).map_err(String::from);
    let result = match cli.command {
        Command::Model { action: ModelAction::List } => {
            for m in Registry::current().models() {
                let problems: Vec<&str> = crate::problems::of(m).iter().map(|p| p.name()).collect();
                println!("{:14} {} (problems: {})", m.name, m.model_file, if problems.is_empty() { "none".into() } else { problems.join(", ") });
            }
            Ok(true)
        }
        Command::Model { action: ModelAction::Info } => info().map(|m| {
            model_info(m);
            true
        }),
        Command::Model { action: ModelAction::Check { points } } => info().and_then(|m| model_check(m, points)),
        Command::Animate { input, out, overwrite } => crate::animate::animate_run(&input, &out, overwrite).map(|()| {
            println!("wrote {}", out.display());
            true
        }),
        Command::Demo { out, overwrite } => run_demo(&model, &out, overwrite),
        Command::Mpc { action } => run_mpc(given.as_deref(), action),
        Command::TrajoptGrid(args) => run_grid(&model, args),
        Command::Plot { input, out, overwrite } => crate::plot::plot_run(&input, out.as_deref(), overwrite).map(|files| {
            print!("{}", crate::plot::describe(&files));
            true
        }),
        Command::TrajoptBench(args) => run_bench(&model, args),
        Command::Trajopt(args) => run_trajopt(given.as_deref(), args),
        Command::New { path, like } => match &given {
            Some(file) => run_new(&path, Path::new(file), like.as_deref()),
            None => Err("`cube new PATH` needs `--model FILE.py`, the model file".into()),
        },
    };
    exit_code(result)
}
