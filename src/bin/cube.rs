//! `cube`: the command-line front end of inertia-cube, for every generated
//! model (`--model NAME`, default `cube2d`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use inertia_cube::checks::check_all_derivatives;
use inertia_cube::control::runs::{self, ControllerKind, MpcConfig};
use inertia_cube::control::{Formulation, LoopResult, Metrics};
use inertia_cube::progress;
use inertia_cube::runtime::derivcheck::CheckSettings;
use inertia_cube::runtime::ipopt::forget_factorization_analyses;
use inertia_cube::runtime::ipopt::ConfigValue;
use inertia_cube::runtime::run_folder::{self, Committed, Replace, RunFolder};
use inertia_cube::runtime::trajectory;
use inertia_cube::runtime::ModelInfo;
use inertia_cube::trajopt::{self, output, FeasibilityStop, Friction, Integrator, Objective, Preset, RawConfig};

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
    /// shorter_guess_fallback=true|false.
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
    /// Where to write the per-solve CSV.
    #[arg(long, default_value = "out/trajopt-grid.csv")]
    out: PathBuf,
    /// Replace an existing file that this project did not write.
    #[arg(long)]
    overwrite: bool,
    /// Any Ipopt option for every solve, NAME=VALUE (repeatable).
    #[arg(long = "ipopt", value_parser = parse_ipopt_option)]
    ipopt_options: Vec<(String, ConfigValue)>,
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    continuation: ContinuationArgs,
    /// Comma-separated, e.g. `swing-up,roll` [default: every problem of the model].
    #[arg(long, value_delimiter = ',')]
    problems: Vec<String>,
    /// Comma-separated numbers of intervals, e.g. `50,100,200,400`.
    #[arg(long, value_delimiter = ',', default_values_t = [50usize, 100, 200, 400])]
    knots: Vec<usize>,
    /// Comma-separated, e.g. `cone,coulomb`.
    #[arg(long, value_delimiter = ',', default_values = ["cone"])]
    frictions: Vec<Friction>,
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

fn ipopt_config(options: Vec<(String, ConfigValue)>) -> Result<inertia_cube::runtime::ipopt::IpoptConfig, String> {
    let mut c = inertia_cube::runtime::ipopt::IpoptConfig::default();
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
        if inertia_cube::runtime::ipopt::in_ipopt() {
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
        ("trajectory.csv", inertia_cube::control::closed_loop::records_csv(model, &r.records)),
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

/// `--model` when given, else the config file's model, else the default.
fn mpc_config(model: Option<&str>, a: &MpcArgs) -> Result<MpcConfig, String> {
    let mut c: MpcConfig = match &a.config {
        Some(p) => {
            let text = cube_runtime::input::read_text(p, cube_runtime::input::MAX_CONFIG_BYTES)?;
            toml::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => MpcConfig::default(),
    };
    if let Some(m) = model {
        c.model = m.to_string();
    }
    macro_rules! set {
        ($($f:ident => $g:ident),*) => { $( if let Some(v) = a.$f { c.$g = v; } )* };
    }
    set!(controller => controller, offset => offset, duration => duration, horizon => horizon, dt => dt, sim_dt => sim_dt,
         u_max => u_max, friction_margin => friction_margin, formulation => formulation, torque_noise => torque_noise_std, seed => seed);
    c.params.extend(a.params.iter().cloned());
    c.plant_params.extend(a.plant_params.iter().cloned());
    if let Some(contact) = a.plant {
        c.plant.contact = contact;
    }
    if let Some(v) = a.contact_time_constant {
        c.plant.time_constant = v;
    }
    if let Some(v) = a.contact_damping_ratio {
        c.plant.damping_ratio = v;
    }
    c.validate()?;
    Ok(c)
}

fn run_mpc(given: Option<&str>, action: MpcAction) -> Result<bool, String> {
    let cancel = cancel_flag();
    let model = given.unwrap_or(inertia_cube::models::DEFAULT);
    match action {
        MpcAction::Balance(a) => {
            let cfg = mpc_config(given, &a)?;
            let setup = cfg.setup()?;
            let folder = prepare(&a.out, a.overwrite)?;
            let bar = progress::bar("simulated s", cfg.duration, a.quiet);
            let r = runs::balance_in(&cfg, &setup, &mut |d, t| progress::set(&bar, d, t), Some(&cancel))?;
            bar.finish_and_clear();
            if !a.quiet {
                print_metrics(&format!("balance {} offset {:+.3}", cfg.controller, cfg.offset), &r.metrics);
            }
            let c = write_loop(folder, setup.model, &cfg, &r, serde_json::json!({}), vec![])?;
            report_committed(&c, &a.out);
            if !a.quiet {
                println!("  wrote {}", c.path.display());
            }
            Ok(r.metrics.success)
        }
        MpcAction::SwingUp(a) => {
            let cfg = mpc_config(given, &a.common)?;
            let setup = cfg.setup()?;
            let folder = prepare(&a.common.out, a.common.overwrite)?;
            if a.reference.as_deref() == Some(std::path::Path::new("none")) {
                let handover = !a.no_handover;
                if a.table {
                    let bar = progress::bar("runs", 1.0, a.common.quiet);
                    let rows = runs::reference_free_table(&cfg, handover, &mut |d, t| progress::set(&bar, d as f64, t as f64))?;
                    bar.finish_and_clear();
                    println!("{}", cfg.plant.describe());
                    println!("| case | balanced | near the upright s | settle s | max abs u | slip of A m | fallbacks | swing-up solve / period median | p99 | max | wheel rate at 12 s | torque at 12 s |");
                    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
                    let mut csv = String::from("case,success,upright_time,settle_time,max_abs_u,contact_slip,fallbacks,swing_up_factor_median,swing_up_factor_p99,swing_up_factor_max,final_free_rate,final_input\n");
                    let opt = |v: Option<f64>| v.map_or("-".to_string(), |t| format!("{t:.2}"));
                    for r in &rows {
                        println!(
                            "| {} | {} | {} | {} | {:.2} | {:.1e} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} |",
                            r.case,
                            if r.success { "yes" } else { "no" },
                            opt(r.upright_time),
                            opt(r.settle_time),
                            r.max_abs_u,
                            r.contact_slip,
                            r.fallbacks,
                            r.swing_up_factor_median,
                            r.swing_up_factor_p99,
                            r.swing_up_factor_max,
                            r.final_free_rate,
                            r.final_input
                        );
                        csv += &format!(
                            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
                            r.case,
                            r.success,
                            r.upright_time.map_or(String::new(), |t| t.to_string()),
                            r.settle_time.map_or(String::new(), |t| t.to_string()),
                            r.max_abs_u,
                            r.contact_slip,
                            r.fallbacks,
                            r.swing_up_factor_median,
                            r.swing_up_factor_p99,
                            r.swing_up_factor_max,
                            r.final_free_rate,
                            r.final_input
                        );
                    }
                    println!("{}/{} balanced", rows.iter().filter(|r| r.success).count(), rows.len());
                    let c = folder.commit("reference-free-table", rows.iter().all(|r| r.success), &[("table.csv", csv.as_bytes())]).map_err(|e| e.to_string())?;
                    report_committed(&c, &a.common.out);
                    return Ok(rows.iter().all(|r| r.success));
                }
                let bar = progress::bar("simulated s", cfg.duration.max(12.0), a.common.quiet);
                let (r, report) = runs::reference_free_in(&cfg, &setup, &runs::Start::default(), handover, &mut |d, t| progress::set(&bar, d, t), Some(&cancel))?;
                bar.finish_and_clear();
                if !a.common.quiet {
                    print_metrics(&format!("mpc swing-up (no reference), {}", cfg.plant.describe()), &r.metrics);
                    println!(
                        "  first plan {:.2} s ({} iterations); near the upright at {:?} s, handover {:?} s; {} solves, {} fallbacks, {} iterations",
                        report.first_plan_seconds, report.first_plan_iterations, report.upright_time, report.handover_time, report.solves, report.fallbacks, report.iterations,
                    );
                    println!(
                        "  swing-up solves / period: median {:.2}, p99 {:.2}, max {:.2}; at 12 s the free rate {:.3}, the torque {:.3}",
                        report.swing_up.factor_median, report.swing_up.factor_p99, report.swing_up.factor_max, report.final_free_rate, report.final_input
                    );
                }
                let extra = serde_json::json!({ "reference_free": report });
                let c = write_loop(folder, setup.model, &cfg, &r, extra, vec![])?;
                report_committed(&c, &a.common.out);
                if !a.common.quiet {
                    println!("  wrote {}", c.path.display());
                }
                return Ok(r.metrics.success);
            }
            let reference = match &a.reference {
                Some(p) => {
                    let text = cube_runtime::input::read_text(p, cube_runtime::input::MAX_TRAJECTORY_BYTES)?;
                    trajectory::from_csv(setup.model, &text).map_err(|e| format!("{}: {e}", p.display()))?
                }
                None => {
                    if !a.common.quiet {
                        eprintln!("solving the reference ...");
                    }
                    runs::tracking_reference_in(&setup)?
                }
            };
            runs::check_reference_in(&setup, &reference).map_err(|e| format!("--reference: {e}"))?;
            let bar = progress::bar("simulated s", cfg.duration.max(12.0), a.common.quiet);
            let (r, handover) = runs::tracking_in(&cfg, &setup, &reference, &mut |d, t| progress::set(&bar, d, t), Some(&cancel))?;
            bar.finish_and_clear();
            if !a.common.quiet {
                print_metrics("mpc swing-up", &r.metrics);
                println!("  reference {:.2} s, handover to balance at {:?} s", reference.duration(), handover);
            }
            let c = write_loop(
                folder,
                setup.model,
                &cfg,
                &r,
                serde_json::json!({"handover_time": handover, "reference_duration": reference.duration()}),
                vec![("reference.csv", trajectory::to_csv(setup.model, &reference))],
            )?;
            report_committed(&c, &a.common.out);
            if !a.common.quiet {
                println!("  wrote {}", c.path.display());
            }
            Ok(r.metrics.success)
        }
        MpcAction::JumpUp(a) => {
            let mut args = a.common;
            args.u_max = args.u_max.or(Some(inertia_cube::problems::cube::JUMP_U_MAX));
            let cfg = mpc_config(Some(given.unwrap_or(inertia_cube::problems::default_model("jump-up"))), &args)?;
            let setup = cfg.setup()?;
            let folder = prepare(&args.out, args.overwrite)?;
            let plan = match &a.plan {
                Some(p) => {
                    let text = cube_runtime::input::read_text(p, cube_runtime::input::MAX_TRAJECTORY_BYTES)?;
                    trajectory::from_csv(setup.model, &text).map_err(|e| format!("{}: {e}", p.display()))?
                }
                None => {
                    if !args.quiet {
                        eprintln!("solving the jump-up plan ...");
                    }
                    runs::jump_plan(&cfg)?
                }
            };
            if !a.margins.is_empty() {
                let bar = progress::bar("runs", a.margins.len() as f64, args.quiet);
                let rows = runs::jump_margins(&cfg, &setup, &plan, &a.margins, &mut |d, t| progress::set(&bar, d as f64, t as f64))?;
                bar.finish_and_clear();
                let mut csv = String::from("scale,wheel_speed,success,settle_time,overshoot,contact_slip,contact_lift\n");
                println!("| wheel speed at the brake / plan's | rad/s | balanced | settle s | past the upright rad | slip of A m |");
                println!("|---|---|---|---|---|---|");
                for r in &rows {
                    let settle = r.settle_time.map_or("-".to_string(), |t| format!("{t:.2}"));
                    println!("| {:.2} | {:.2} | {} | {settle} | {:.3} | {:.1e} |", r.scale, r.wheel_speed, if r.success { "yes" } else { "no" }, r.overshoot, r.contact_slip);
                    csv += &format!("{},{},{},{},{},{},{}\n", r.scale, r.wheel_speed, r.success, r.settle_time.map_or(String::new(), |t| t.to_string()), r.overshoot, r.contact_slip, r.contact_lift);
                }
                let plan_csv = trajectory::to_csv(setup.model, &plan);
                let files = [("margins.csv", csv.as_bytes()), ("plan.csv", plan_csv.as_bytes())];
                let c = folder.commit("jump-margins", rows.iter().any(|r| r.success), &files).map_err(|e| e.to_string())?;
                report_committed(&c, &args.out);
                return Ok(rows.iter().any(|r| r.success));
            }
            let bar = progress::bar("simulated s", cfg.duration.max(12.0), args.quiet);
            let (r, handover) = runs::jump_up_in(&cfg, &setup, &plan, a.brake_speed_scale, &mut |d, t| progress::set(&bar, d, t), Some(&cancel))?;
            bar.finish_and_clear();
            let jump = inertia_cube::problems::cube::jump_metrics(&setup.params, &plan)?;
            if !args.quiet {
                print_metrics("mpc jump-up", &r.metrics);
                println!("  plan {:.2} s: {jump}; handover to balance at {:?} s", plan.duration(), handover);
            }
            let c = write_loop(
                folder,
                setup.model,
                &cfg,
                &r,
                serde_json::json!({"handover_time": handover, "plan_duration": plan.duration(), "plan": jump}),
                vec![("plan.csv", trajectory::to_csv(setup.model, &plan))],
            )?;
            report_committed(&c, &args.out);
            if !args.quiet {
                println!("  wrote {}", c.path.display());
            }
            Ok(r.metrics.success)
        }
        MpcAction::Sweep { out, overwrite, plant } => {
            use ControllerKind::*;
            run_folder::check_owned_file(&out, overwrite).map_err(|e| e.to_string())?;
            let controllers = [Mpc, Lqr, Pd];
            let bar = progress::counter("sweep cases", 1, false);
            let plant = cube_runtime::control::plants::PlantConfig { contact: plant, ..Default::default() };
            let rows = runs::sweep(model, &plant, &controllers, &mut |done, total| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            })?;
            bar.finish_and_clear();
            print!("{}", runs::sweep_table(&rows, &controllers));
            writing_results();
            run_folder::write_owned_file(&out, runs::sweep_csv(&rows).as_bytes(), overwrite).map_err(|e| e.to_string())?;
            eprintln!("wrote {}", out.display());
            Ok(true)
        }
        MpcAction::Soak { minutes, push_every } => {
            if !(minutes > 0.0 && minutes <= 600.0) {
                return Err(format!("invalid `minutes`: {} is outside the allowed range (0, 600]", inertia_cube::runtime::fmt_number(minutes)));
            }
            if !(push_every > 0.2 && push_every.is_finite()) {
                return Err(format!("invalid `push-every`: {} is outside the allowed range (0.2, inf) s", inertia_cube::runtime::fmt_number(push_every)));
            }
            let (r, memory, criteria) = runs::soak_with_criteria(model, 60.0 * minutes, push_every, 1)?;
            let m = &r.metrics;
            let worst = criteria.settle.iter().map(|c| (m.final_state[c.state] - c.target).abs() / c.tolerance).fold(0.0f64, f64::max);
            // Settled at the end within twice the balance criteria.
            let ok = m.fallbacks == 0 && m.error.is_none() && m.contact_slip <= criteria.max_slip && m.contact_lift <= criteria.max_lift && worst < 2.0;
            println!(
                "soak {minutes} min, push every {push_every} s: {} ({} control steps, {} failed QPs, slip {:.1e} m, lift {:.1e} m, final deviation {:.2} of the settle tolerance, solve median/p99/max {:.2}/{:.2}/{:.2} ms, resident memory {})",
                if ok { "ok" } else { "FAILED" },
                m.control_steps,
                m.fallbacks,
                m.contact_slip,
                m.contact_lift,
                worst,
                1e3 * m.solve_median,
                1e3 * m.solve_p99,
                1e3 * m.solve_max,
                memory.map_or("unknown".to_string(), |(a, b)| format!("{a} -> {b} KiB"))
            );
            Ok(ok)
        }
        MpcAction::Bench { levers: true, .. } => reference_free_levers(model),
        MpcAction::Bench { horizons, .. } => {
            println!("| formulation | horizon | success | steps | min ms | median ms | p99 ms | max ms |");
            println!("|---|---|---|---|---|---|---|---|");
            for formulation in [Formulation::Sparse, Formulation::Condensed] {
                for &h in &horizons {
                    let cfg = MpcConfig { model: model.to_string(), horizon: h, offset: 0.2, duration: 5.0, formulation, ..MpcConfig::default() };
                    let r = runs::balance(&cfg)?;
                    let m = &r.metrics;
                    println!(
                        "| {formulation:?} | {h} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |",
                        m.success,
                        m.control_steps,
                        1e3 * m.solve_min,
                        1e3 * m.solve_median,
                        1e3 * m.solve_p99,
                        1e3 * m.solve_max
                    );
                }
            }
            println!();
            println!("Same QPs (the states a 0.2 rad balance run met), Clarabel vs OSQP:");
            println!("| solver | horizon | solved | min ms | median ms | p99 ms | max ms | max abs(u0 - u0 Clarabel) |");
            println!("|---|---|---|---|---|---|---|---|");
            for &h in &horizons {
                for t in inertia_cube::control::qp_bench::compare(model, h, 0.2)? {
                    println!(
                        "| {} | {} | {}/{} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1e} |",
                        t.solver,
                        t.horizon,
                        t.solved,
                        t.total,
                        1e3 * t.min,
                        1e3 * t.median,
                        1e3 * t.p99,
                        1e3 * t.max,
                        t.max_input_difference
                    );
                }
            }
            let cfg = MpcConfig { model: model.to_string(), ..MpcConfig::default() };
            let setup = cfg.setup()?;
            if setup.task.reference_free().is_some() {
                println!();
                println!("The contact-implicit MPC's solve times, every case of `mpc swing-up --reference none --table` on each plant (the");
                println!("swing-up: the solves before the first time near the upright; the first plan is made before the loop starts):");
                println!("| plant | phase | runs balanced | solves | fallbacks | median ms | p99 ms | max ms | p99 / period | max / period |");
                println!("|---|---|---|---|---|---|---|---|---|---|");
                for plant in [inertia_cube::runtime::control::plants::PlantConfig::default(), inertia_cube::runtime::control::plants::PlantConfig::compliant()] {
                    let cfg = MpcConfig { plant: plant.clone(), ..cfg.clone() };
                    let rows = runs::reference_free_table(&cfg, true, &mut |_, _| {})?;
                    let reports: Vec<&runs::ReferenceFreeReport> = rows.iter().filter_map(|r| r.report.as_ref()).collect();
                    let balanced = rows.iter().filter(|r| r.success).count();
                    let period = reports.first().map_or(f64::NAN, |r| r.period);
                    let mut first: Vec<f64> = reports.iter().map(|r| r.first_plan_seconds).collect();
                    first.sort_by(f64::total_cmp);
                    for phase in ["swing-up", "balancing"] {
                        let all = runs::phase_seconds(&reports, phase == "swing-up");
                        let fallbacks: usize = reports.iter().map(|r| if phase == "swing-up" { r.swing_up.fallbacks } else { r.balancing.fallbacks }).sum();
                        let q = |f: f64| 1e3 * cube_runtime::control::closed_loop::quantile(&all, f);
                        println!(
                            "| {} | {phase} | {balanced}/{} | {} | {fallbacks} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} |",
                            plant.contact,
                            rows.len(),
                            all.len(),
                            q(0.5),
                            q(0.99),
                            q(1.0),
                            q(0.99) / (1e3 * period),
                            q(1.0) / (1e3 * period)
                        );
                    }
                    println!(
                        "| {} | first plan | | {} | | {:.1} | | {:.1} | | |",
                        plant.contact,
                        first.len(),
                        1e3 * cube_runtime::control::closed_loop::quantile(&first, 0.5),
                        1e3 * cube_runtime::control::closed_loop::quantile(&first, 1.0)
                    );
                }
            }
            Ok(true)
        }
    }
}

/// The contact-implicit MPC's levers, each against the default in one run:
/// the nominal reference-free swing-up on both plants.
fn reference_free_levers(model: &str) -> Result<bool, String> {
    use inertia_cube::runtime::control::plants::PlantConfig;
    let base = MpcConfig { model: model.to_string(), ..MpcConfig::default() };
    let setup = base.setup()?;
    let d = setup.task.reference_free().ok_or_else(|| format!("model {model} has no reference-free swing-up"))?;
    let default = d.solve.clone();
    let with = |f: &dyn Fn(&mut inertia_cube::runtime::control::contact_implicit::HorizonSolve)| {
        let mut s = default.clone();
        f(&mut s);
        s
    };
    let levers: Vec<(String, inertia_cube::runtime::control::contact_implicit::HorizonSolve)> = vec![
        ("default (25 x 40 ms, <= 20 iterations, stop at the period, first plan to convergence)".into(), default.clone()),
        ("<= 100 iterations per period".into(), with(&|s| s.max_iter = 100)),
        ("no first plan before the loop".into(), with(&|s| s.first_max_iter = 0)),
        ("20 x 50 ms".into(), with(&|s| (s.horizon, s.dt, s.time_limit) = (20, 0.05, 0.05))),
        ("30 x 30 ms".into(), with(&|s| (s.horizon, s.dt, s.time_limit) = (30, 0.03, 0.03))),
        ("15 x 40 ms (0.6 s)".into(), with(&|s| s.horizon = 15)),
        ("<= 10 iterations per period".into(), with(&|s| s.max_iter = 10)),
        ("<= 5 iterations per period".into(), with(&|s| s.max_iter = 5)),
    ];
    println!("| lever | plant | balanced | settle s | swing-up solves | fallbacks | iterations / solve | median ms | p99 ms | max ms | p99 / period | first plan ms |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, solve) in &levers {
        for plant in [PlantConfig::default(), PlantConfig::compliant()] {
            let cfg = MpcConfig { plant: plant.clone(), horizon_solve: Some(solve.clone()), ..base.clone() };
            let s = cfg.setup()?;
            let (r, rep) = runs::reference_free_in(&cfg, &s, &runs::Start::default(), true, &mut |_, _| {}, None)?;
            let times = runs::phase_seconds(&[&rep], true);
            let q = |f: f64| 1e3 * cube_runtime::control::closed_loop::quantile(&times, f);
            println!(
                "| {name} | {} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.0} |",
                plant.contact,
                r.metrics.success,
                r.metrics.settle_time.map_or("-".into(), |t| format!("{t:.2}")),
                rep.swing_up.solves,
                rep.swing_up.fallbacks,
                rep.swing_up_iterations as f64 / rep.swing_up.solves.max(1) as f64,
                q(0.5),
                q(0.99),
                q(1.0),
                q(0.99) / (1e3 * solve.dt),
                1e3 * rep.first_plan_seconds
            );
        }
    }
    Ok(true)
}

fn run_demo(model: &str, out: &Path, overwrite: bool) -> Result<bool, String> {
    let started = std::time::Instant::now();
    let cfg_mpc = MpcConfig { model: model.to_string(), ..MpcConfig::default() };
    let setup = cfg_mpc.setup()?;
    // Every output is checked before any work.
    let swing_folder = prepare(&out.join("trajopt-swing-up"), overwrite)?;
    let mpc_swing_folder = prepare(&out.join("mpc-swing-up"), overwrite)?;
    let balance_folder = prepare(&out.join("mpc-balance"), overwrite)?;
    // The jump-up needs a model with a brake: with the default model the
    // demo also jumps its braked twin.
    let jump_model = (model == inertia_cube::models::DEFAULT).then(|| inertia_cube::problems::default_model("jump-up"));
    let jump_folders = match jump_model {
        Some(_) => Some((prepare(&out.join("trajopt-jump-up"), overwrite)?, prepare(&out.join("mpc-jump-up"), overwrite)?)),
        None => None,
    };
    let steps = if jump_folders.is_some() { 5 } else { 3 };
    let mut rows: Vec<(String, bool, String)> = vec![];

    eprintln!("[1/{steps}] trajectory optimization: the tracking reference (strict swing-up, |u| <= 8, minimum effort) ...");
    let cfg = runs::reference_config(&setup)?;
    let mut t = trajopt::build(&cfg)?;
    let sol = trajopt::solve(&mut t, Some(cancel_flag()), None);
    writing_results();
    let dir = output::write_run(swing_folder, &cfg, &sol)?.path;
    rows.push((
        format!("trajopt {} (strict)", cfg.problem),
        sol.success,
        format!(
            "T = {:.2} s, peak |u| = {:.2}, {} iterations, {:.1} s, max defect {:.1e}",
            sol.trajectory.duration(),
            sol.trajectory.peak_inputs(),
            sol.iterations,
            sol.solve_seconds,
            sol.residuals.defect
        ),
    ));
    let mut dirs = vec![dir];
    if !sol.success {
        return Err(format!("the trajectory optimization failed ({}); the MPC runs need it", sol.status));
    }

    eprintln!("[2/{steps}] MPC swing-up on the simulator, tracking it ...");
    // The reference is the one just solved for this setup.
    let (r, handover) = runs::tracking_in(&cfg_mpc, &setup, &sol.trajectory, &mut |_, _| {}, Some(&cancel_flag()))?;
    let dir = write_loop(mpc_swing_folder, setup.model, &cfg_mpc, &r, serde_json::json!({"handover_time": handover}), vec![])?.path;
    let m = &r.metrics;
    rows.push((
        "MPC swing-up (simulator)".into(),
        m.success,
        format!(
            "settled at {:.2} s, max |u| = {:.2}, contact {} slip {:.1e} m, solve median {:.2} ms",
            m.settle_time.unwrap_or(f64::NAN),
            m.max_abs_u,
            m.contact,
            m.contact_slip,
            1e3 * m.solve_median
        ),
    ));
    dirs.push(dir);

    eprintln!("[3/{steps}] MPC balance from 0.3 rad ...");
    let cfg_b = MpcConfig { offset: 0.3, ..cfg_mpc.clone() };
    let r = runs::balance_in(&cfg_b, &setup, &mut |_, _| {}, Some(&cancel_flag()))?;
    let dir = write_loop(balance_folder, setup.model, &cfg_b, &r, serde_json::json!({}), vec![])?.path;
    let m = &r.metrics;
    rows.push((
        "MPC balance from 0.3 rad (simulator)".into(),
        m.success,
        format!(
            "settled at {:.2} s, max |u| = {:.2}, contact {} slip {:.1e} m, solve median {:.2} ms",
            m.settle_time.unwrap_or(f64::NAN),
            m.max_abs_u,
            m.contact,
            m.contact_slip,
            1e3 * m.solve_median
        ),
    ));
    dirs.push(dir);

    if let (Some(jump_model), Some((plan_folder, loop_folder))) = (jump_model, jump_folders) {
        eprintln!("[4/{steps}] trajectory optimization: the jump-up by braking ({jump_model}, strict, |u| <= {} N m) ...", inertia_cube::problems::cube::JUMP_U_MAX);
        let cfg_jump = MpcConfig { model: jump_model.to_string(), u_max: inertia_cube::problems::cube::JUMP_U_MAX, ..MpcConfig::default() };
        let jump_setup = cfg_jump.setup()?;
        let plan_cfg = runs::jump_plan_config(&cfg_jump)?;
        let mut t = trajopt::build(&plan_cfg)?;
        let sol = trajopt::solve(&mut t, Some(cancel_flag()), None);
        writing_results();
        dirs.push(output::write_run(plan_folder, &plan_cfg, &sol)?.path);
        let jump = inertia_cube::problems::cube::jump_metrics(&jump_setup.params, &sol.trajectory)?;
        rows.push((format!("trajopt jump-up (strict, {jump_model})"), sol.success, format!("T = {:.2} s, {jump}, {} iterations", sol.trajectory.duration(), sol.iterations)));
        if sol.success {
            eprintln!("[5/{steps}] MPC jump-up on the simulator: the plan fed forward, then balance ...");
            let (r, handover) = runs::jump_up_in(&cfg_jump, &jump_setup, &sol.trajectory, None, &mut |_, _| {}, Some(&cancel_flag()))?;
            let dir = write_loop(loop_folder, jump_setup.model, &cfg_jump, &r, serde_json::json!({"handover_time": handover, "plan": jump}), vec![])?.path;
            let m = &r.metrics;
            rows.push((
                "MPC jump-up (simulator)".into(),
                m.success,
                format!("settled at {:.2} s, max |u| = {:.2}, peak brake {:.1} N m, contact {} slip {:.1e} m", m.settle_time.unwrap_or(f64::NAN), m.max_abs_u, m.max_brake, m.contact, m.contact_slip),
            ));
            dirs.push(dir);
        }
    }

    let mut figures = vec![];
    for d in &dirs {
        figures.extend(inertia_cube::plot::plot_run(d, None, false)?);
        let html = d.join("animation.html");
        inertia_cube::animate::animate_run(d, &html, false)?;
        figures.push(html);
    }
    println!("| run | success | result |");
    println!("|---|---|---|");
    for (name, ok, what) in &rows {
        println!("| {name} | {ok} | {what} |");
    }
    println!();
    println!("figures and animations ({:.0} s in all):", started.elapsed().as_secs_f64());
    for f in figures {
        println!("  {}", f.display());
    }
    println!("open an animation.html in a browser (it needs no network)");
    Ok(rows.iter().all(|r| r.1))
}

fn run_grid(model: &str, a: GridArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::grid;
    run_folder::check_owned_file(&a.out, a.overwrite).map_err(|e| e.to_string())?;
    let base = a.continuation.base(ipopt_config(a.ipopt_options)?)?;
    let every_model = a.models.iter().any(|m| m == "all");
    let models: Vec<String> = if every_model {
        inertia_cube::models::ALL.iter().map(|m| m.name.to_string()).collect()
    } else if a.models.is_empty() {
        vec![model.to_string()]
    } else {
        a.models.clone()
    };
    let mut cases = vec![];
    for m in &models {
        let problems = if every_model && !a.problems.is_empty() {
            // Over every model, a problem list names those of each model that has them.
            let info = inertia_cube::models::by_name(m)?;
            a.problems.iter().filter(|p| inertia_cube::problems::find(info, p).is_ok()).cloned().collect()
        } else {
            problems_or_all(m, a.problems.clone())?
        };
        for p in problems {
            for &f in &a.frictions {
                for &n in &a.knots {
                    for k in 0..a.count {
                        cases.push(grid::Case { model: m.clone(), problem: p.clone(), preset: a.preset, knots: n, friction: f, seed: if k == 0 { None } else { Some(k) } });
                    }
                }
            }
        }
    }
    let bar = progress::counter("grid solves", cases.len(), false);
    let outcomes = grid::run_cases(&cases, &base, |case, r| {
        bar.suspend(|| match r {
            Ok(r) => eprintln!(
                "{} {} {} N={} guess {}: {} ({}, {} it, {:.2} s)",
                case.model,
                case.problem,
                case.friction,
                case.knots,
                case.seed.map_or("naive".into(), |s| format!("seed {s}")),
                if r.success { "ok" } else { "FAILED" },
                r.status,
                r.iterations,
                r.solve_seconds
            ),
            Err(e) => eprintln!("{} {} {} N={}: refused: {e}", case.model, case.problem, case.friction, case.knots),
        });
        bar.inc(1);
    });
    bar.finish_and_clear();
    let mut results = vec![];
    let mut refused: Vec<(String, String, String)> = vec![];
    for (case, r) in cases.iter().zip(outcomes) {
        match r {
            Ok(r) => results.push(r),
            // Only over several models is a refusal a row of the table; a
            // problem asked for by name must be solvable.
            Err(e) if models.len() > 1 => {
                if !refused.iter().any(|(m, p, _)| *m == case.model && *p == case.problem) {
                    refused.push((case.model.clone(), case.problem.clone(), e));
                }
            }
            Err(e) => return Err(e),
        }
    }
    print!("{}", grid::table(&results));
    for (m, p, e) in &refused {
        println!("refused: {m} {p}: {e}");
    }
    print!("{}", grid::summary(&results));
    writing_results();
    run_folder::write_owned_file(&a.out, grid::csv(&results).as_bytes(), a.overwrite).map_err(|e| e.to_string())?;
    eprintln!("wrote {}", a.out.display());
    let ran = !results.is_empty();
    Ok(ran && results.iter().all(|r| r.success))
}

/// The problems asked for, checked against the model, or all of its problems.
fn problems_or_all(model: &str, asked: Vec<String>) -> Result<Vec<String>, String> {
    let info = inertia_cube::models::by_name(model)?;
    if asked.is_empty() {
        return Ok(inertia_cube::problems::of(info).iter().map(|p| p.name().to_string()).collect());
    }
    for p in &asked {
        inertia_cube::problems::find(info, p)?;
    }
    Ok(asked)
}

fn run_bench(model: &str, a: BenchArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::{grid, reference};
    let base = a.continuation.base(ipopt_config(a.ipopt_options)?)?;
    let problems = problems_or_all(model, a.problems)?;
    // Where the time goes, per solve (all stages of the continuation): the
    // linear solver's calls are counted and timed around it (the analysis:
    // every stage's structure set-up, ordering included), Ipopt's own
    // overhead is the rest of its time, and the evaluations of the
    // generated functions with their assembly are timed in our callbacks.
    let mut header = String::from(
        "| problem | friction | N | success | solve s | iterations | coarse iterations | first stage on N | ms / iteration on N | KKT rows (factored) | factorizations / iteration | first attempts skipped | delayed pivots / factorization | ms / factorization | ms / back-solve | analysis ms | linear solver s | Ipopt overhead s | evaluation s |",
    );
    if a.reference {
        header += " reference success | reference s | reference iterations | reference ms / iteration | time ratio (ours/ref) | ms / iteration ratio | ms / iteration ratio, median runs | iteration ratio |";
    }
    println!("{header}");
    println!("{}", "|---".repeat(header.matches(" |").count()) + "|");
    let per = |total: f64, count: usize| if count > 0 { format!("{:.2}", 1e3 * total / count as f64) } else { "-".into() };
    let mut any_success = false;
    for p in &problems {
        for &friction in &a.frictions {
            for &n in &a.knots {
                // Ours and the reference alternate, so a drift of the
                // machine's speed reaches both sides alike.
                let mut ours = Vec::new();
                let mut theirs = Vec::new();
                for _ in 0..a.repeat {
                    // Each run pays for its factorization's analysis, as a
                    // user's single run (and each reference run) does.
                    forget_factorization_analyses();
                    ours.push(grid::run_case(model, p, Preset::Strict, n, friction, None, &base)?);
                    if a.reference {
                        theirs.push(reference::run_reference(&a.python, &reference::default_script(), p, n, friction.as_str()));
                    }
                }
                if let Some(other) = ours.iter().find(|r| r.iterations != ours[0].iterations) {
                    return Err(format!(
                        "{p} {friction} N = {n}: repeated solves took {} and {} iterations; the benchmark assumes a deterministic path",
                        ours[0].iterations, other.iterations
                    ));
                }
                let ours = by_time(ours, |r| r.solve_seconds);
                // Per iteration on N: the reference has no coarse mesh.
                let on_n = |r: &grid::CaseResult| (r.solve_seconds - r.coarse_seconds, r.iterations - r.coarse_iterations);
                let per_iteration_on_n = |r: &grid::CaseResult| {
                    let (seconds, iterations) = on_n(r);
                    seconds / iterations.max(1) as f64
                };
                let r = &ours[0];
                any_success |= r.success;
                let ls = &r.linear_solver;
                let (seconds_on_n, iterations_on_n) = on_n(r);
                let mut line = format!(
                    "| {p} | {friction} | {n} | {} | {:.2} | {} | {} | {} | {} | {} ({}) | {} | {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} |",
                    r.success,
                    r.solve_seconds,
                    r.iterations,
                    r.coarse_iterations,
                    r.first_stage_iterations,
                    per(seconds_on_n, iterations_on_n),
                    ls.kkt_rows,
                    ls.factored_rows,
                    if r.iterations > 0 { format!("{:.2}", ls.factorizations as f64 / r.iterations as f64) } else { "-".into() },
                    ls.skipped_attempts,
                    if ls.factorizations > 0 { format!("{:.1}", ls.delayed_pivots as f64 / ls.factorizations as f64) } else { "-".into() },
                    per(ls.factorization_seconds, ls.factorizations),
                    per(ls.backsolve_seconds, ls.backsolves),
                    1e3 * ls.symbolic_seconds,
                    ls.seconds(),
                    (r.ipopt_seconds - ls.seconds()).max(0.0),
                    r.eval_seconds,
                );
                if a.reference {
                    match theirs.into_iter().collect::<Result<Vec<_>, String>>() {
                        Ok(runs) => {
                            let runs = by_time(runs, |rr| rr.solve_seconds);
                            let per_iteration = |rr: &reference::ReferenceResult| rr.solve_seconds / rr.iterations.max(1) as f64;
                            let rr = &runs[0];
                            let theirs = per_iteration(rr);
                            line += &format!(
                                " {} | {:.2} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
                                rr.success,
                                rr.solve_seconds,
                                rr.iterations,
                                1e3 * theirs,
                                r.solve_seconds / rr.solve_seconds,
                                per_iteration_on_n(r) / theirs,
                                per_iteration_on_n(&ours[ours.len() / 2]) / per_iteration(&runs[runs.len() / 2]),
                                r.iterations as f64 / rr.iterations.max(1) as f64
                            )
                        }
                        Err(e) => line += &format!(" error: {e} | | | | | | | |"),
                    }
                }
                println!("{line}");
            }
        }
    }
    // A benchmark in which every solve failed measured nothing.
    Ok(any_success)
}

/// The runs, fastest first.
fn by_time<T>(mut runs: Vec<T>, seconds: impl Fn(&T) -> f64) -> Vec<T> {
    runs.sort_by(|x, y| seconds(x).total_cmp(&seconds(y)));
    runs
}

fn run_trajopt(model: Option<&str>, a: TrajoptArgs) -> Result<bool, String> {
    if a.verbose && a.quiet {
        return Err("--quiet and --verbose contradict each other; give one".into());
    }
    let mut raw = match &a.config {
        Some(path) => {
            let text = cube_runtime::input::read_text(path, cube_runtime::input::MAX_CONFIG_BYTES)?;
            RawConfig::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => RawConfig::default(),
    };
    let mut flags = RawConfig {
        model: model.map(str::to_string),
        problem: a.problem.clone(),
        preset: a.preset,
        knots: a.knots,
        objective: a.objective,
        friction: a.friction,
        integrator: a.integrator,
        t_min: a.t_min,
        t_max: a.t_max,
        t_guess: a.continuation.t_guess,
        u_max: a.u_max,
        f_max: a.f_max,
        pen_max: a.pen_max,
        defect_tol: a.defect_tol,
        eps: a.continuation.eps,
        eps_start: a.eps_start,
        eps_factor: a.continuation.eps_factor,
        eps_accept: a.eps_accept,
        feasibility_stop: a.continuation.feasibility_stop,
        coarse_knots: a.continuation.coarse_knots,
        guess: a.guess.clone(),
        perturbation_seed: a.seed,
        ..RawConfig::default()
    };
    flags.params = a.params.into_iter().collect();
    flags.ipopt.max_iter = a.max_iter;
    for (name, value) in a.ipopt_options {
        flags.ipopt.set_option(&name, value).map_err(|e| e.to_string())?;
    }
    if a.verbose {
        flags.ipopt.print_level = Some(5);
    }
    raw = raw.merged_with(flags);
    a.continuation.apply_strategy(&mut raw)?;
    let cfg = trajopt::resolve(raw)?;
    cfg.ipopt.check_with_ipopt().map_err(|e| e.to_string())?;
    let folder = prepare(&a.out, a.overwrite)?;
    let mut t = trajopt::build(&cfg)?;
    let spinner = progress::spinner(a.quiet || a.verbose);
    let shown = spinner.clone();
    let progress: trajopt::ProgressFn = Arc::new(move |pr: &trajopt::Progress| {
        shown.set_message(format!(
            "N = {}  stage {}/{} (eps {:.0e})  iteration {:4}  objective {:+.4e}  constraint violation {:.1e}",
            pr.knots,
            pr.stage + 1,
            pr.stages,
            pr.eps,
            pr.iteration,
            pr.objective,
            pr.constraint_violation
        ));
    });
    // Ctrl-C stops the solve through Ipopt's intermediate callback; the last
    // iterate is still written, marked as not converged.
    let cancel = cancel_flag();
    let outcome = trajopt::solve(&mut t, Some(cancel.clone()), Some(progress));
    spinner.finish_and_clear();
    if cancel.load(Ordering::Relaxed) {
        eprintln!("interrupted: writing the last iterate (not converged)");
    }
    writing_results();
    let committed = output::write_run(folder, &cfg, &outcome)?;
    report_committed(&committed, &a.out);
    // A solve Ipopt refused to start has no log line of its own; its reason
    // is the stage's status.
    if let Some(refusal) = outcome.stages.last().and_then(|s| s.status.strip_prefix("error: ")) {
        eprintln!("error: {refusal}");
    }
    let r = &outcome.residuals;
    if !a.quiet {
        println!(
            "{} {} {} N={} {}/{}: {} ({}), {} iterations, {:.2} s (ipopt {:.2} s, evaluation {:.2} s)",
            cfg.model,
            cfg.problem,
            cfg.preset,
            cfg.knots,
            cfg.friction,
            cfg.objective,
            if outcome.success { "success" } else { "FAILED" },
            outcome.status,
            outcome.iterations,
            outcome.solve_seconds,
            outcome.ipopt_seconds,
            outcome.eval_seconds
        );
        if outcome.from_earlier_stage {
            let failed = outcome.stages.last().map_or(f64::NAN, |s| s.eps);
            println!(
                "  the stages down to eps = {failed:.0e} failed; returned the converged eps = {:.0e} stage (eps_accept = {:.0e})",
                outcome.eps, cfg.eps_accept
            );
        }
        println!(
            "  T = {:.4} s, h = {:.5}, effort = {:.4}, peak |u| = {:.3}",
            outcome.trajectory.duration(),
            outcome.trajectory.h,
            outcome.trajectory.effort(),
            outcome.trajectory.peak_inputs()
        );
        println!(
            "  residuals: defect {:.1e}, complementarity {:.1e}, friction {:.1e}, penetration {:.1e}, bounds {:.1e}, pin {:.1e}, periodicity {:.1e}, brake {:.1e}",
            r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin, r.periodicity, r.brake
        );
        if cfg.problem == "jump-up" {
            let params = cfg.model_params(inertia_cube::models::by_name(&cfg.model)?).map_err(|e| e.to_string())?;
            if let Ok(jump) = inertia_cube::problems::cube::jump_metrics(&params, &outcome.trajectory) {
                println!("  jump: {jump}");
            }
        }
        println!("  wrote {}", committed.path.display());
    }
    Ok(outcome.success)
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
    let problems = inertia_cube::problems::of(model);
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

fn main() -> ExitCode {
    // Behave like a Unix tool when the reader of a pipe goes away (`cube ... | head`):
    // end quietly instead of panicking on a failed print.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let given = cli.model.clone();
    let model = given.clone().unwrap_or_else(|| inertia_cube::models::DEFAULT.to_string());
    let info = || inertia_cube::models::by_name(&model);
    let result = match cli.command {
        Command::Model { action: ModelAction::List } => {
            for m in inertia_cube::models::ALL {
                let problems: Vec<&str> = inertia_cube::problems::of(m).iter().map(|p| p.name()).collect();
                println!("{:14} {} (problems: {})", m.name, m.model_file, if problems.is_empty() { "none".into() } else { problems.join(", ") });
            }
            Ok(true)
        }
        Command::Model { action: ModelAction::Info } => info().map(|m| {
            model_info(m);
            true
        }),
        Command::Model { action: ModelAction::Check { points } } => info().and_then(|m| model_check(m, points)),
        Command::Animate { input, out, overwrite } => inertia_cube::animate::animate_run(&input, &out, overwrite).map(|()| {
            println!("wrote {}", out.display());
            true
        }),
        Command::Demo { out, overwrite } => run_demo(&model, &out, overwrite),
        Command::Mpc { action } => run_mpc(given.as_deref(), action),
        Command::TrajoptGrid(args) => run_grid(&model, args),
        Command::Plot { input, out, overwrite } => inertia_cube::plot::plot_run(&input, out.as_deref(), overwrite).map(|files| {
            print!("{}", inertia_cube::plot::describe(&files));
            true
        }),
        Command::TrajoptBench(args) => run_bench(&model, args),
        Command::Trajopt(args) => run_trajopt(given.as_deref(), args),
    };
    exit_code(result)
}
