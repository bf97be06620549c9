//! `cube`: the command-line front end of inertia-cube.

use std::process::ExitCode;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use inertia_cube::trajopt::{self, config::FeasibilityStop, output, Friction, Integrator, Objective, Preset, ProblemKind, RawConfig};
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
    /// Contact-implicit trajectory optimization (swing-up, roll).
    Trajopt(TrajoptArgs),
    /// The convergence grid: naive guess + seeded perturbations per configuration.
    TrajoptGrid(GridArgs),
    /// Scaling benchmark: solve time, iterations, time per iteration, evaluation share vs N.
    TrajoptBench(BenchArgs),
    /// Closed-loop control on the exact-contact simulator.
    Mpc {
        #[command(subcommand)]
        action: MpcAction,
    },
}

#[derive(Subcommand)]
enum MpcAction {
    /// Balance on corner A from theta = pi/4 + offset.
    Balance(MpcArgs),
    /// Swing up from lying flat, tracking a trajectory-optimization swing-up, then balance.
    SwingUp(SwingArgs),
    /// Robustness sweep: offsets, model mismatch, pushes, noise; MPC vs LQR vs PD.
    Sweep {
        #[arg(long, default_value = "out/mpc-sweep.csv")]
        out: PathBuf,
    },
    /// Per-step controller time at several horizons.
    Bench {
        #[arg(long, value_delimiter = ',', default_values_t = [10usize, 30, 60])]
        horizons: Vec<usize>,
    },
}

#[derive(Args)]
struct MpcArgs {
    /// A TOML file with any of the fields below (and plant_params, model_params, pushes).
    #[arg(long)]
    config: Option<PathBuf>,
    #[arg(long)]
    controller: Option<inertia_cube::control::runs::ControllerKind>,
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
    torque_noise: Option<f64>,
    #[arg(long)]
    seed: Option<u64>,
    /// Plant parameter override NAME=VALUE (repeatable): model mismatch.
    #[arg(long = "plant-param", value_parser = parse_param)]
    plant_params: Vec<(String, f64)>,
    #[arg(long, default_value = "out/mpc")]
    out: PathBuf,
}

#[derive(Args)]
struct SwingArgs {
    #[command(flatten)]
    common: MpcArgs,
    /// A swing-up trajectory.csv to track (default: solve one, |u| <= 8).
    #[arg(long)]
    reference: Option<PathBuf>,
}

fn mpc_config(a: &MpcArgs) -> Result<inertia_cube::control::runs::MpcConfig, String> {
    use inertia_cube::control::runs::MpcConfig;
    let mut c: MpcConfig = match &a.config {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            toml::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => MpcConfig::default(),
    };
    macro_rules! set {
        ($($f:ident => $g:ident),*) => { $( if let Some(v) = a.$f { c.$g = v; } )* };
    }
    set!(controller => controller, offset => offset, duration => duration, horizon => horizon, dt => dt, sim_dt => sim_dt,
         u_max => u_max, friction_margin => friction_margin, torque_noise => torque_noise_std, seed => seed);
    c.plant_params.extend(a.plant_params.iter().cloned());
    c.validate()?;
    Ok(c)
}

fn write_loop(dir: &std::path::Path, cfg_toml: &str, r: &inertia_cube::control::closed_loop::LoopResult, extra: serde_json::Value) -> Result<(), String> {
    use inertia_cube::control::closed_loop::records_csv;
    let tmp = dir.with_extension("tmp");
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| e.to_string())?;
    std::fs::write(tmp.join("config.toml"), cfg_toml).map_err(|e| e.to_string())?;
    std::fs::write(tmp.join("trajectory.csv"), records_csv(&r.records)).map_err(|e| e.to_string())?;
    let mut summary = serde_json::to_value(&r.metrics).map_err(|e| e.to_string())?;
    if let (Some(obj), serde_json::Value::Object(more)) = (summary.as_object_mut(), extra) {
        obj.extend(more);
    }
    std::fs::write(tmp.join("summary.json"), serde_json::to_string_pretty(&summary).unwrap() + "\n").map_err(|e| e.to_string())?;
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| e.to_string())?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| e.to_string())?;
    Ok(())
}

fn print_metrics(what: &str, m: &inertia_cube::control::closed_loop::Metrics) {
    println!(
        "{what}: {} (settle {:?} s, max |u| {:.2}, corner A lift {:.1e} m, slip {:.1e} m, fallbacks {}, solve min/median/p99/max {:.2}/{:.2}/{:.2}/{:.2} ms){}",
        if m.success { "success" } else { "FAILED" },
        m.settle_time.map(|t| (t * 1000.0).round() / 1000.0),
        m.max_abs_u, m.corner_lift, m.corner_slip, m.fallbacks,
        1e3 * m.solve_min, 1e3 * m.solve_median, 1e3 * m.solve_p99, 1e3 * m.solve_max,
        m.error.as_ref().map_or(String::new(), |e| format!(" error: {e}"))
    );
}

fn run_mpc(action: MpcAction) -> Result<bool, String> {
    use inertia_cube::control::runs;
    match action {
        MpcAction::Balance(a) => {
            let cfg = mpc_config(&a)?;
            let r = runs::balance(&cfg)?;
            print_metrics(&format!("balance {:?} offset {:+.3}", cfg.controller, cfg.offset), &r.metrics);
            write_loop(&a.out, &toml::to_string(&cfg).unwrap(), &r, serde_json::json!({}))?;
            println!("  wrote {}", a.out.display());
            Ok(r.metrics.success)
        }
        MpcAction::SwingUp(a) => {
            let cfg = mpc_config(&a.common)?;
            let model_p = inertia_cube::model::Params::default();
            let reference = match &a.reference {
                Some(p) => {
                    let text = std::fs::read_to_string(p).map_err(|e| format!("cannot read {}: {e}", p.display()))?;
                    output::parse_trajectory_csv(&text).map_err(|e| format!("{}: {e}", p.display()))?
                }
                None => {
                    eprintln!("solving the swing-up reference (|u| <= 8) ...");
                    runs::swing_up_reference(&model_p)?
                }
            };
            let (r, handover) = runs::swing_up(&cfg, &reference)?;
            print_metrics("mpc swing-up", &r.metrics);
            println!("  reference {:.2} s, handover to balance at {:?} s", reference.duration(), handover);
            write_loop(&a.common.out, &toml::to_string(&cfg).unwrap(), &r, serde_json::json!({"handover_time": handover, "reference_duration": reference.duration()}))?;
            std::fs::write(a.common.out.join("reference.csv"), output::trajectory_csv(&reference)).map_err(|e| e.to_string())?;
            println!("  wrote {}", a.common.out.display());
            Ok(r.metrics.success)
        }
        MpcAction::Sweep { out } => {
            use runs::ControllerKind::*;
            let controllers = [Mpc, Lqr, Pd];
            let rows = runs::sweep(&controllers, &mut |done, total| eprint!("\rsweep {done}/{total}   "))?;
            eprintln!();
            print!("{}", runs::sweep_table(&rows, &controllers));
            if let Some(parent) = out.parent() {
                std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
            }
            std::fs::write(&out, runs::sweep_csv(&rows)).map_err(|e| e.to_string())?;
            eprintln!("wrote {}", out.display());
            Ok(true)
        }
        MpcAction::Bench { horizons } => {
            use inertia_cube::control::Formulation;
            println!("| formulation | horizon | success | steps | min ms | median ms | p99 ms | max ms |");
            println!("|---|---|---|---|---|---|---|---|");
            for formulation in [Formulation::Sparse, Formulation::Condensed] {
                for &h in &horizons {
                    let cfg = runs::MpcConfig { horizon: h, offset: 0.2, duration: 5.0, formulation, ..runs::MpcConfig::default() };
                    let r = runs::balance(&cfg)?;
                    let m = &r.metrics;
                    println!("| {formulation:?} | {h} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} |", m.success, m.control_steps, 1e3 * m.solve_min, 1e3 * m.solve_median, 1e3 * m.solve_p99, 1e3 * m.solve_max);
                }
            }
            println!();
            println!("Same QPs (the states a 0.2 rad balance run met), Clarabel vs OSQP:");
            println!("| solver | horizon | solved | min ms | median ms | p99 ms | max ms | max abs(u0 - u0 Clarabel) |");
            println!("|---|---|---|---|---|---|---|---|");
            for &h in &horizons {
                for t in inertia_cube::control::qp_bench::compare(h, 0.2)? {
                    println!("| {} | {} | {}/{} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1e} |", t.solver, t.horizon, t.solved, t.total, 1e3 * t.min, 1e3 * t.median, 1e3 * t.p99, 1e3 * t.max, t.max_input_difference);
                }
            }
            Ok(true)
        }
    }
}

#[derive(Args)]
struct GridArgs {
    #[arg(long, value_delimiter = ',', default_values = ["swing-up", "roll"])]
    problems: Vec<ProblemKind>,
    #[arg(long, value_delimiter = ',', default_values_t = [50usize, 100, 200])]
    knots: Vec<usize>,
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
}

#[derive(Args)]
struct BenchArgs {
    #[arg(long, value_delimiter = ',', default_values = ["swing-up", "roll"])]
    problems: Vec<ProblemKind>,
    #[arg(long, value_delimiter = ',', default_values_t = [50usize, 100, 200, 400])]
    knots: Vec<usize>,
    /// Also solve each problem with the CasADi-Python reference (bench/casadi_reference.py)
    /// and print the ratios.
    #[arg(long)]
    reference: bool,
    /// Python with casadi==3.8.2 (default: modelgen/.venv/bin/python, made by modelgen/regenerate.sh).
    #[arg(long, default_value = "modelgen/.venv/bin/python")]
    python: PathBuf,
}

fn run_grid(a: GridArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::grid;
    let mut results = vec![];
    for &p in &a.problems {
        for &f in &a.frictions {
            for &n in &a.knots {
                for k in 0..a.count {
                    let seed = if k == 0 { None } else { Some(k) };
                    let r = grid::run_case(p, a.preset, n, f, seed);
                    eprintln!("{:?} {:?} N={} guess {}: {} ({}, {} it, {:.2} s)", p, f, n, seed.map_or("naive".into(), |s| format!("seed {s}")),
                        if r.success { "ok" } else { "FAILED" }, r.status, r.iterations, r.solve_seconds);
                    results.push(r);
                }
            }
        }
    }
    print!("{}", grid::table(&results));
    if let Some(parent) = a.out.parent() {
        std::fs::create_dir_all(parent).map_err(|e| e.to_string())?;
    }
    std::fs::write(&a.out, grid::csv(&results)).map_err(|e| format!("cannot write {}: {e}", a.out.display()))?;
    eprintln!("wrote {}", a.out.display());
    Ok(results.iter().all(|r| r.success))
}

fn run_bench(a: BenchArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::grid;
    use inertia_cube::trajopt::reference;
    if a.reference {
        println!("| problem | N | success | solve s | iterations | ms / iteration | evaluation share | reference success | reference s | reference iterations | time ratio (ours/ref) | iteration ratio |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    } else {
        println!("| problem | N | success | solve s | iterations | ms / iteration | evaluation share |");
        println!("|---|---|---|---|---|---|---|");
    }
    for &p in &a.problems {
        for &n in &a.knots {
            let r = grid::run_case(p, Preset::Strict, n, Friction::Cone, None);
            let mut line = format!(
                "| {:?} | {} | {} | {:.2} | {} | {:.2} | {:.1} % |",
                p, n, r.success, r.solve_seconds, r.iterations,
                1e3 * r.solve_seconds / r.iterations.max(1) as f64,
                100.0 * r.eval_seconds / r.solve_seconds
            );
            if a.reference {
                match reference::run_reference(&a.python, &reference::default_script(), p, n) {
                    Ok(rr) => line += &format!(
                        " {} | {:.2} | {} | {:.2} | {:.2} |",
                        rr.success, rr.solve_seconds, rr.iterations,
                        r.solve_seconds / rr.solve_seconds, r.iterations as f64 / rr.iterations.max(1) as f64
                    ),
                    Err(e) => line += &format!(" error: {e} | | | | |"),
                }
            }
            println!("{line}");
        }
    }
    Ok(true)
}

#[derive(Args)]
struct TrajoptArgs {
    /// Which problem (overrides the file's `problem`).
    problem: Option<ProblemKind>,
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
    /// Initial guess of the total time N h.
    #[arg(long)]
    t_guess: Option<f64>,
    #[arg(long)]
    u_max: Option<f64>,
    #[arg(long)]
    f_max: Option<f64>,
    #[arg(long)]
    pen_max: Option<f64>,
    #[arg(long)]
    defect_tol: Option<f64>,
    /// Final complementarity relaxation.
    #[arg(long)]
    eps: Option<f64>,
    /// First relaxation of the continuation.
    #[arg(long)]
    eps_start: Option<f64>,
    #[arg(long)]
    eps_factor: Option<f64>,
    #[arg(long)]
    feasibility_stop: Option<FeasibilityStop>,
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
    max_iter: Option<usize>,
    /// Any Ipopt option, NAME=VALUE (repeatable; integers, floats, else strings).
    #[arg(long = "ipopt", value_parser = parse_ipopt_option)]
    ipopt_options: Vec<(String, toml::Value)>,
    /// Ipopt's own log (print_level 5).
    #[arg(long)]
    verbose: bool,
    /// Print nothing but errors.
    #[arg(long)]
    quiet: bool,
    /// Output folder.
    #[arg(long, default_value = "out/trajopt")]
    out: PathBuf,
}

fn parse_ipopt_option(s: &str) -> Result<(String, toml::Value), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got {s:?}"))?;
    let v = value.trim();
    let parsed = if let Ok(i) = v.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(f) = v.parse::<f64>() {
        toml::Value::Float(f)
    } else {
        toml::Value::String(v.to_string())
    };
    Ok((name.trim().to_string(), parsed))
}

fn parse_param(s: &str) -> Result<(String, f64), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got {s:?}"))?;
    let v: f64 = value.trim().parse().map_err(|_| format!("parameter {name}: {value:?} is not a number"))?;
    Ok((name.trim().to_string(), v))
}

fn run_trajopt(a: TrajoptArgs) -> Result<bool, String> {
    let mut raw = match &a.config {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            RawConfig::from_toml(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => RawConfig::default(),
    };
    let mut flags = RawConfig {
        problem: a.problem,
        preset: a.preset,
        knots: a.knots,
        objective: a.objective,
        friction: a.friction,
        integrator: a.integrator,
        t_min: a.t_min,
        t_max: a.t_max,
        t_guess: a.t_guess,
        u_max: a.u_max,
        f_max: a.f_max,
        pen_max: a.pen_max,
        defect_tol: a.defect_tol,
        eps: a.eps,
        eps_start: a.eps_start,
        eps_factor: a.eps_factor,
        feasibility_stop: a.feasibility_stop,
        guess: a.guess.clone(),
        perturbation_seed: a.seed,
        ..RawConfig::default()
    };
    flags.params = a.params.into_iter().collect();
    flags.ipopt.max_iter = a.max_iter;
    flags.ipopt.options = a.ipopt_options.into_iter().collect();
    if a.verbose {
        flags.ipopt.print_level = Some(5);
    }
    raw = raw.merged_with(flags);
    let cfg = raw.resolve().map_err(|e| e.to_string())?;
    let mut t = trajopt::Transcription::build(&cfg).map_err(|e| e.to_string())?;
    let p = cfg.model_params().map_err(|e| e.to_string())?;
    let mut guess = match &cfg.guess {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
            let g = output::parse_trajectory_csv(&text).map_err(|e| format!("{}: {e}", path.display()))?;
            output::resample(&g, cfg.knots)
        }
        None => trajopt::naive_guess(&cfg, &p),
    };
    if let Some(seed) = cfg.perturbation_seed {
        guess = trajopt::perturb(&guess, seed, cfg.perturbation_scale);
    }
    if cfg.friction == Friction::Coulomb && guess.slacks.is_empty() {
        guess.slacks = vec![[0.0; inertia_cube::model::N_SLACKS]; cfg.knots];
    }
    t.set_guess(&guess);
    let quiet = a.quiet;
    let progress: Option<trajopt::ProgressFn> = if quiet {
        None
    } else {
        Some(std::sync::Arc::new(|pr: &trajopt::Progress| {
            eprint!("\rstage {}/{} eps {:.0e}  iter {:4}  obj {:+.4e}  inf_pr {:.1e}   ", pr.stage + 1, pr.stages, pr.eps, pr.iteration, pr.objective, pr.inf_pr);
        }))
    };
    let outcome = trajopt::solve(&mut t, None, progress);
    if !quiet {
        eprintln!();
    }
    let dir = output::write_run(&a.out, &cfg, &outcome)?;
    let r = &outcome.residuals;
    if !quiet {
        println!(
            "{:?} {:?} N={} {:?}/{:?}: {} ({}), {} iterations, {:.2} s (ipopt {:.2} s, evaluation {:.2} s)",
            cfg.problem, cfg.preset, cfg.knots, cfg.friction, cfg.objective,
            if outcome.success { "success" } else { "FAILED" }, outcome.status, outcome.iterations,
            outcome.solve_seconds, outcome.ipopt_seconds, outcome.eval_seconds
        );
        println!(
            "  T = {:.4} s, h = {:.5}, effort = {:.4}, peak |u| = {:.3}",
            outcome.trajectory.duration(), outcome.trajectory.h, trajopt::effort(&outcome.trajectory),
            outcome.trajectory.inputs.iter().fold(0.0f64, |m, u| m.max(u.abs()))
        );
        println!(
            "  residuals: defect {:.1e}, complementarity {:.1e}, friction {:.1e}, penetration {:.1e}, bounds {:.1e}, pin {:.1e}, periodicity {:.1e}",
            r.defect, r.complementarity, r.friction, r.penetration, r.bounds, r.pin, r.periodicity
        );
        println!("  wrote {}", dir.display());
    }
    Ok(outcome.success)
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
        Command::Mpc { action } => match run_mpc(action) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(2),
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::TrajoptGrid(args) => match run_grid(args) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(2),
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::TrajoptBench(args) => match run_bench(args) {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Trajopt(args) => match run_trajopt(args) {
            Ok(true) => ExitCode::SUCCESS,
            Ok(false) => ExitCode::from(2),
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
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
