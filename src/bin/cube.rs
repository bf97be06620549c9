//! `cube`: the command-line front end of inertia-cube.

use std::collections::BTreeMap;
use std::process::ExitCode;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use inertia_cube::trajopt::{self, config::{ConfigValue, FeasibilityStop}, output, Friction, Integrator, Objective, Preset, ProblemKind, RawConfig};
use inertia_cube::checks::check_all_derivatives;
use inertia_cube::model::{self, MODEL_INFO};
use inertia_cube::runtime::derivcheck::CheckSettings;
use inertia_cube::runtime::run_folder::{self, Committed, Replace, RunFolder};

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
    /// Figures (PNG + SVG) of a run folder or trajectory.csv: torque, contact forces, states, MPC solve time.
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
enum MpcAction {
    /// Balance on corner A from theta = pi/4 + offset.
    Balance(MpcArgs),
    /// Swing up from lying flat, tracking a trajectory-optimization swing-up, then balance.
    SwingUp(SwingArgs),
    /// Robustness sweep: offsets, model mismatch, pushes, noise; MPC vs LQR vs PD.
    Sweep {
        #[arg(long, default_value = "out/mpc-sweep.csv")]
        out: PathBuf,
        /// Replace an existing file that this project did not write.
        #[arg(long)]
        overwrite: bool,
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
    /// Output folder: new, empty, or an earlier run folder.
    #[arg(long, default_value = "out/mpc")]
    out: PathBuf,
    /// Let an unsuccessful run replace a successful one in `--out`.
    #[arg(long)]
    overwrite: bool,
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

/// A closed-loop run folder: config, trajectory, summary (with `extra`
/// fields) and any `more_files`, committed into the prepared `folder`.
fn write_loop(
    folder: RunFolder,
    cfg_toml: &str,
    r: &inertia_cube::control::closed_loop::LoopResult,
    extra: serde_json::Value,
    more_files: Vec<(&str, String)>,
) -> Result<Committed, String> {
    use inertia_cube::control::closed_loop::records_csv;
    let mut summary = serde_json::to_value(&r.metrics).map_err(|e| e.to_string())?;
    if let (Some(obj), serde_json::Value::Object(more)) = (summary.as_object_mut(), extra) {
        obj.extend(more);
    }
    let json = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())? + "\n";
    let mut files = vec![("config.toml", cfg_toml.to_string()), ("trajectory.csv", records_csv(&r.records)), ("summary.json", json)];
    files.extend(more_files);
    let borrowed: Vec<(&str, &[u8])> = files.iter().map(|(n, t)| (*n, t.as_bytes())).collect();
    folder.commit("closed-loop", r.metrics.success, &borrowed).map_err(|e| e.to_string())
}

/// Say where a run went when it did not go where it was asked to.
fn report_committed(c: &Committed, asked: &std::path::Path) {
    if c.beside {
        eprintln!(
            "note: {} holds a successful run, which was kept; this unsuccessful run was written to {} (pass --overwrite to replace it)",
            asked.display(),
            c.path.display()
        );
    }
}

fn prepare(out: &std::path::Path, overwrite: bool) -> Result<RunFolder, String> {
    let replace = if overwrite { Replace::Always } else { Replace::UnlessItWouldReplaceASuccess };
    RunFolder::prepare(out, replace).map_err(|e| e.to_string())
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

fn run_demo(out: &std::path::Path, overwrite: bool) -> Result<bool, String> {
    use inertia_cube::control::runs;
    let started = std::time::Instant::now();
    // Every output is checked before any work.
    let swing_dir = out.join("trajopt-swing-up");
    let mpc_swing_dir = out.join("mpc-swing-up");
    let balance_dir = out.join("mpc-balance");
    let swing_folder = prepare(&swing_dir, overwrite)?;
    let mpc_swing_folder = prepare(&mpc_swing_dir, overwrite)?;
    let balance_folder = prepare(&balance_dir, overwrite)?;
    let p = inertia_cube::model::Params::default();
    let mut rows: Vec<(String, bool, String)> = vec![];

    eprintln!("[1/3] trajectory optimization: strict swing-up, |u| <= 8, minimum effort ...");
    let cfg = runs::swing_up_reference_config(&p)?;
    let mut t = trajopt::Transcription::build(&cfg).map_err(|e| e.to_string())?;
    let sol = trajopt::solve(&mut t, None, None);
    let dir = output::write_run(swing_folder, &cfg, &sol)?.path;
    rows.push((
        "trajopt swing-up (strict)".into(),
        sol.success,
        format!(
            "T = {:.2} s, peak |u| = {:.2}, {} iterations, {:.1} s, max defect {:.1e}",
            sol.trajectory.duration(),
            sol.trajectory.inputs.iter().fold(0.0f64, |m, u| m.max(u.abs())),
            sol.iterations,
            sol.solve_seconds,
            sol.residuals.defect
        ),
    ));
    let mut dirs = vec![dir];

    eprintln!("[2/3] MPC swing-up on the simulator, tracking it ...");
    let cfg_mpc = runs::MpcConfig::default();
    let (r, handover) = runs::swing_up(&cfg_mpc, &sol.trajectory)?;
    let dir = write_loop(mpc_swing_folder, &toml::to_string(&cfg_mpc).unwrap(), &r, serde_json::json!({"handover_time": handover}), vec![])?.path;
    let m = &r.metrics;
    rows.push(("MPC swing-up (simulator)".into(), m.success, format!(
        "settled at {:.2} s, max |u| = {:.2}, corner A slip {:.1e} m, solve median {:.2} ms",
        m.settle_time.unwrap_or(f64::NAN), m.max_abs_u, m.corner_slip, 1e3 * m.solve_median)));
    dirs.push(dir);

    eprintln!("[3/3] MPC balance from 0.3 rad ...");
    let cfg_b = runs::MpcConfig { offset: 0.3, ..runs::MpcConfig::default() };
    let r = runs::balance(&cfg_b)?;
    let dir = write_loop(balance_folder, &toml::to_string(&cfg_b).unwrap(), &r, serde_json::json!({}), vec![])?.path;
    let m = &r.metrics;
    rows.push(("MPC balance from 0.3 rad (simulator)".into(), m.success, format!(
        "settled at {:.2} s, max |u| = {:.2}, corner A slip {:.1e} m, solve median {:.2} ms",
        m.settle_time.unwrap_or(f64::NAN), m.max_abs_u, m.corner_slip, 1e3 * m.solve_median)));
    dirs.push(dir);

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

/// A progress bar on stderr when it is a terminal; nothing otherwise.
fn progress_bar(what: &'static str) -> impl FnMut(f64, f64) {
    use std::io::IsTerminal;
    let tty = std::io::stderr().is_terminal();
    move |done: f64, total: f64| {
        if tty {
            let frac = (done / total).clamp(0.0, 1.0);
            let width = 30;
            let filled = (frac * width as f64).round() as usize;
            eprint!("\r\x1b[2K{what} [{}{}] {done:.1}/{total:.1}", "#".repeat(filled), " ".repeat(width - filled));
            if done >= total {
                eprintln!();
            }
        }
    }
}

fn clear_progress() {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprint!("\r\x1b[2K");
    }
}

fn run_mpc(action: MpcAction) -> Result<bool, String> {
    use inertia_cube::control::runs;
    match action {
        MpcAction::Balance(a) => {
            let cfg = mpc_config(&a)?;
            let folder = prepare(&a.out, a.overwrite)?;
            let r = runs::balance_with_progress(&cfg, &mut progress_bar("simulated s"))?;
            clear_progress();
            print_metrics(&format!("balance {:?} offset {:+.3}", cfg.controller, cfg.offset), &r.metrics);
            let c = write_loop(folder, &toml::to_string(&cfg).unwrap(), &r, serde_json::json!({}), vec![])?;
            report_committed(&c, &a.out);
            println!("  wrote {}", c.path.display());
            Ok(r.metrics.success)
        }
        MpcAction::SwingUp(a) => {
            let cfg = mpc_config(&a.common)?;
            let folder = prepare(&a.common.out, a.common.overwrite)?;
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
            let (r, handover) = runs::swing_up_with_progress(&cfg, &reference, &mut progress_bar("simulated s"))?;
            clear_progress();
            print_metrics("mpc swing-up", &r.metrics);
            println!("  reference {:.2} s, handover to balance at {:?} s", reference.duration(), handover);
            let c = write_loop(
                folder,
                &toml::to_string(&cfg).unwrap(),
                &r,
                serde_json::json!({"handover_time": handover, "reference_duration": reference.duration()}),
                vec![("reference.csv", output::trajectory_csv(&reference))],
            )?;
            report_committed(&c, &a.common.out);
            println!("  wrote {}", c.path.display());
            Ok(r.metrics.success)
        }
        MpcAction::Sweep { out, overwrite } => {
            use runs::ControllerKind::*;
            run_folder::check_owned_file(&out, overwrite).map_err(|e| e.to_string())?;
            let controllers = [Mpc, Lqr, Pd];
            let mut bar = progress_bar("sweep cases");
            let rows = runs::sweep(&controllers, &mut |done, total| bar(done as f64, total as f64))?;
            clear_progress();
            print!("{}", runs::sweep_table(&rows, &controllers));
            run_folder::write_owned_file(&out, runs::sweep_csv(&rows).as_bytes(), overwrite).map_err(|e| e.to_string())?;
            eprintln!("wrote {}", out.display());
            Ok(true)
        }
        MpcAction::Soak { minutes, push_every } => {
            let minutes_ok = minutes > 0.0 && minutes <= 600.0;
            let push_ok = push_every > 0.2;
            if !minutes_ok || !push_ok {
                return Err(format!("invalid `minutes` {minutes} (allowed (0, 600]) or `push-every` {push_every} (allowed > 0.2 s)"));
            }
            let (r, memory) = runs::soak(60.0 * minutes, push_every, 1)?;
            let m = &r.metrics;
            let ok = m.fallbacks == 0 && m.error.is_none() && m.corner_slip <= 1e-2 && m.corner_lift <= 1e-3 && (m.final_theta - std::f64::consts::FRAC_PI_4).abs() < 0.02;
            println!(
                "soak {minutes} min, push every {push_every} s: {} ({} control steps, {} failed QPs, slip {:.1e} m, lift {:.1e} m, final |theta - pi/4| {:.1e}, solve median/p99/max {:.2}/{:.2}/{:.2} ms, resident memory {})",
                if ok { "ok" } else { "FAILED" }, m.control_steps, m.fallbacks, m.corner_slip, m.corner_lift,
                (m.final_theta - std::f64::consts::FRAC_PI_4).abs(), 1e3 * m.solve_median, 1e3 * m.solve_p99, 1e3 * m.solve_max,
                memory.map_or("unknown".to_string(), |(a, b)| format!("{a} -> {b} KiB"))
            );
            Ok(ok)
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
    /// Comma-separated, e.g. `swing-up,roll`.
    #[arg(long, value_delimiter = ',', default_values = ["swing-up", "roll"])]
    problems: Vec<ProblemKind>,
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
    /// Comma-separated, e.g. `swing-up,roll`.
    #[arg(long, value_delimiter = ',', default_values = ["swing-up", "roll"])]
    problems: Vec<ProblemKind>,
    /// Comma-separated numbers of intervals, e.g. `50,100,200,400`.
    #[arg(long, value_delimiter = ',', default_values_t = [50usize, 100, 200, 400])]
    knots: Vec<usize>,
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
}

fn run_grid(a: GridArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::grid;
    run_folder::check_owned_file(&a.out, a.overwrite).map_err(|e| e.to_string())?;
    let ipopt_options: BTreeMap<String, ConfigValue> = a.ipopt_options.into_iter().collect();
    let mut results = vec![];
    for &p in &a.problems {
        for &f in &a.frictions {
            for &n in &a.knots {
                for k in 0..a.count {
                    let seed = if k == 0 { None } else { Some(k) };
                    let r = grid::run_case(p, a.preset, n, f, seed, &ipopt_options)?;
                    eprintln!("{:?} {:?} N={} guess {}: {} ({}, {} it, {:.2} s)", p, f, n, seed.map_or("naive".into(), |s| format!("seed {s}")),
                        if r.success { "ok" } else { "FAILED" }, r.status, r.iterations, r.solve_seconds);
                    results.push(r);
                }
            }
        }
    }
    print!("{}", grid::table(&results));
    run_folder::write_owned_file(&a.out, grid::csv(&results).as_bytes(), a.overwrite).map_err(|e| e.to_string())?;
    eprintln!("wrote {}", a.out.display());
    Ok(results.iter().all(|r| r.success))
}

fn run_bench(a: BenchArgs) -> Result<bool, String> {
    use inertia_cube::trajopt::grid;
    use inertia_cube::trajopt::reference;
    let ipopt_options: BTreeMap<String, ConfigValue> = a.ipopt_options.iter().cloned().collect();
    if a.reference {
        println!("| problem | N | success | solve s | iterations | ms / iteration | evaluation share | reference success | reference s | reference iterations | time ratio (ours/ref) | iteration ratio |");
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    } else {
        println!("| problem | N | success | solve s | iterations | ms / iteration | evaluation share |");
        println!("|---|---|---|---|---|---|---|");
    }
    for &p in &a.problems {
        for &n in &a.knots {
            let r = grid::run_case(p, Preset::Strict, n, Friction::Cone, None, &ipopt_options)?;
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
    /// Largest relaxation accepted as the answer when later stages fail
    /// (strict: 1e-6; eps itself when --eps is given).
    #[arg(long)]
    eps_accept: Option<f64>,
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

fn parse_ipopt_option(s: &str) -> Result<(String, ConfigValue), String> {
    let (name, value) = s.split_once('=').ok_or_else(|| format!("expected NAME=VALUE, got {s:?}"))?;
    Ok((name.trim().to_string(), ConfigValue::parse(value)))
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
        eps_accept: a.eps_accept,
        feasibility_stop: a.feasibility_stop,
        guess: a.guess.clone(),
        perturbation_seed: a.seed,
        ..RawConfig::default()
    };
    flags.params = a.params.into_iter().collect();
    flags.ipopt.max_iter = a.max_iter;
    for (name, value) in a.ipopt_options {
        flags.ipopt.set_option(&name, value).map_err(|e| e.to_string())?;
    }
    if a.verbose && a.quiet {
        return Err("--quiet and --verbose contradict each other; give one".into());
    }
    if a.verbose {
        flags.ipopt.print_level = Some(5);
    }
    raw = raw.merged_with(flags);
    let cfg = raw.resolve().map_err(|e| e.to_string())?;
    cfg.ipopt.check_with_ipopt().map_err(|e| e.to_string())?;
    let folder = prepare(&a.out, a.overwrite)?;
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
    use std::io::IsTerminal;
    // One updating line, on a terminal only: piped output stays clean.
    let interactive = !quiet && !a.verbose && std::io::stderr().is_terminal();
    let progress: Option<trajopt::ProgressFn> = if interactive {
        let last = std::sync::Mutex::new(std::time::Instant::now() - std::time::Duration::from_secs(1));
        Some(std::sync::Arc::new(move |pr: &trajopt::Progress| {
            let mut last = last.lock().unwrap_or_else(|e| e.into_inner());
            if last.elapsed() >= std::time::Duration::from_millis(100) {
                *last = std::time::Instant::now();
                eprint!(
                    "\r\x1b[2Kstage {}/{} (eps {:.0e})  iteration {:4}  objective {:+.4e}  constraint violation {:.1e}",
                    pr.stage + 1, pr.stages, pr.eps, pr.iteration, pr.objective, pr.inf_pr
                );
            }
        }))
    } else {
        None
    };
    // Ctrl-C stops the solve through Ipopt's intermediate callback; the last
    // iterate is still written, marked as not converged.
    let cancel = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    {
        let cancel = cancel.clone();
        let _ = ctrlc::set_handler(move || {
            INTERRUPTED.store(true, std::sync::atomic::Ordering::Relaxed);
            cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        });
    }
    let outcome = trajopt::solve(&mut t, Some(cancel.clone()), progress);
    if interactive {
        eprintln!();
    }
    if cancel.load(std::sync::atomic::Ordering::Relaxed) {
        eprintln!("interrupted: writing the last iterate (not converged)");
    }
    let committed = output::write_run(folder, &cfg, &outcome)?;
    report_committed(&committed, &a.out);
    let dir = committed.path;
    // A solve Ipopt refused to start has no log line of its own; its reason
    // (e.g. an invalid --ipopt option) is the stage's status.
    if let Some(refusal) = outcome.stages.last().and_then(|s| s.status.strip_prefix("error: ")) {
        eprintln!("error: {refusal}");
    }
    let r = &outcome.residuals;
    if !quiet {
        println!(
            "{:?} {:?} N={} {:?}/{:?}: {} ({}), {} iterations, {:.2} s (ipopt {:.2} s, evaluation {:.2} s)",
            cfg.problem, cfg.preset, cfg.knots, cfg.friction, cfg.objective,
            if outcome.success { "success" } else { "FAILED" }, outcome.status, outcome.iterations,
            outcome.solve_seconds, outcome.ipopt_seconds, outcome.eval_seconds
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

/// Set by the Ctrl-C / SIGTERM handler.
static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// The exit codes (README, "Reliability"): 0 success; 1 an error (bad input,
/// a refused output folder, a failed build of the problem); 2 a usage error
/// (clap's own); 3 the work finished but did not succeed (e.g. a solve that
/// did not converge); 130 interrupted by Ctrl-C or SIGTERM.
fn exit_code(result: Result<bool, String>) -> ExitCode {
    if INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed) {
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
    match cli.command {
        Command::Animate { input, out, overwrite } => exit_code(inertia_cube::animate::animate_run(&input, &out, overwrite).map(|()| {
            println!("wrote {}", out.display());
            true
        })),
        Command::Demo { out, overwrite } => exit_code(run_demo(&out, overwrite)),
        Command::Mpc { action } => exit_code(run_mpc(action)),
        Command::TrajoptGrid(args) => exit_code(run_grid(args)),
        Command::Plot { input, out, overwrite } => exit_code(inertia_cube::plot::plot_run(&input, out.as_deref(), overwrite).map(|files| {
            print!("{}", inertia_cube::plot::describe(&files));
            true
        })),
        Command::TrajoptBench(args) => exit_code(run_bench(args)),
        Command::Trajopt(args) => exit_code(run_trajopt(args)),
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
