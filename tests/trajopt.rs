//! Trajectory optimization: a representative subset of the convergence grid
//! (the full grid is `cube trajopt-grid`), judged on residuals recomputed
//! from the model, plus configuration errors and trajectory files.

use inertia_cube::runtime::ipopt::{ConfigValue, NlpProblem};
use inertia_cube::runtime::trajectory;
use inertia_cube::trajopt::{self, Friction, Objective, Preset, RawConfig, Residuals, TrajoptConfig};

fn config(problem: &str, preset: Preset, knots: usize, friction: Friction) -> TrajoptConfig {
    trajopt::resolve(RawConfig { problem: Some(problem.into()), preset: Some(preset), knots: Some(knots), friction: Some(friction), ..RawConfig::default() })
        .unwrap()
}

fn solve(cfg: &TrajoptConfig, seed: Option<u64>) -> (trajopt::Transcription, trajopt::SolveOutcome) {
    let mut t = trajopt::build(cfg).unwrap();
    let mut guess = trajopt::initial_guess(&t).unwrap();
    if let Some(s) = seed {
        guess = trajopt::perturb(&guess, s, 1.0);
    }
    t.set_guess(&guess);
    let out = trajopt::solve(&mut t, None, None);
    (t, out)
}

fn model() -> &'static inertia_cube::runtime::ModelInfo {
    inertia_cube::models::by_name("cube2d").unwrap()
}

/// `cfg`'s problem's end value of state `i` (the model's upright, the next face).
fn end_value(t: &trajopt::Transcription, i: usize) -> f64 {
    t.spec.end[i].unwrap()
}

fn assert_strict_solution(t: &trajopt::Transcription, out: &trajopt::SolveOutcome) {
    // Recompute independently of the solver's own bookkeeping.
    let r = Residuals::compute(t, &out.trajectory).unwrap();
    assert_eq!(r, out.residuals);
    assert!(r.defect <= 1e-6, "defect {r:?}");
    assert!(r.complementarity <= 1e-6, "complementarity {r:?}");
    assert!(r.penetration <= 1e-6, "penetration {r:?}");
    assert!(r.friction <= 1e-6, "friction {r:?}");
    assert!(r.bounds <= 1e-6 && r.pin <= 1e-6 && r.periodicity <= 1e-6, "{r:?}");
    assert!(out.success, "status {} stages {:?}", out.status, out.stages);
    let (t_min, t_max) = (t.config.t_min, t.config.t_max);
    let dur = out.trajectory.duration();
    assert!(dur >= t_min - 1e-9 && dur <= t_max + 1e-9);
    assert!(out.trajectory.inputs.iter().flatten().all(|u| u.abs() <= t.config.u_max + 1e-9));
}

#[test]
fn swing_up_strict_cone_converges_from_naive_and_perturbed_guesses() {
    let cfg = config("swing-up", Preset::Strict, 50, Friction::Cone);
    for seed in [None, Some(1)] {
        let (t, out) = solve(&cfg, seed);
        assert_strict_solution(&t, &out);
        let last = out.trajectory.states.last().unwrap();
        assert!((last[2] - end_value(&t, 2)).abs() < 1e-9, "ends at the model's upright");
        assert!((end_value(&t, 2) - std::f64::consts::FRAC_PI_4).abs() < 1e-12, "which for the default cube is pi/4");
        assert_eq!(out.stopping_rule, "primal feasibility (no objective)");
        // The default linear algebra: the multifrontal LDL^T gets the
        // condensed system, n_x + m_c of Ipopt's n_x + 2 m_d + m_c rows (free
        // variables, equality and inequality rows of the NLP), and the
        // unperturbed attempts bound to fail are skipped.
        let (n, m) = (t.nlp.num_variables(), t.nlp.num_constraints());
        let (mut x_l, mut x_u, mut g_l, mut g_u) = (vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]);
        t.nlp.bounds(&mut x_l, &mut x_u, &mut g_l, &mut g_u);
        let n_x = x_l.iter().zip(&x_u).filter(|(l, u)| l != u).count();
        let m_c = g_l.iter().zip(&g_u).filter(|(l, u)| l == u).count();
        let m_d = m - m_c;
        let ls = &out.linear_solver;
        assert!(m_d > 0);
        assert_eq!((ls.kkt_rows, ls.factored_rows), (n_x + 2 * m_d + m_c, n_x + m_c), "{ls:?}");
        assert!(ls.skipped_attempts > 0 && ls.factorizations < 2 * out.iterations, "{ls:?}");
    }
}

/// MUMPS in place of the default multifrontal factorization of the
/// condensed system (`condensed_factorization mumps`) reaches a strict
/// swing-up too, judged on the recomputed residuals, and factorizes the
/// same rows.
/// The default for a problem without objective: the first relaxation on a
/// quarter of the intervals, then the continuation on N from its solution.
/// The answer is judged on N's residuals, recomputed.
#[test]
fn swing_up_starts_on_a_coarse_mesh_by_default() {
    for seed in [None, Some(3)] {
        let mut cfg = config("swing-up", Preset::Strict, 100, Friction::Cone);
        cfg.perturbation_seed = seed;
        assert_eq!(cfg.coarse_knots, 25);
        let mut t = trajopt::build(&cfg).unwrap();
        assert!(t.starts_coarse());
        let out = trajopt::solve(&mut t, None, None);
        assert_strict_solution(&t, &out);
        assert_eq!(out.trajectory.knots(), 100);
        let coarse: Vec<_> = out.stages.iter().take_while(|s| s.knots == 25).collect();
        assert_eq!(coarse.len(), 1, "one coarse stage, the first relaxation: {:?}", out.stages);
        assert!(coarse[0].converged && coarse[0].eps == cfg.eps_start);
        assert!(out.stages[1..].iter().all(|s| s.knots == 100));
        assert_eq!(out.iterations, out.stages.iter().map(|s| s.iterations).sum::<usize>());
        // The refinement's barrier oracle is the solve's, not the settings'.
        assert_eq!(t.config, cfg);
    }
    // Deterministic, alone and on two threads at once (the refinement's
    // oracle is set on each transcription's own settings).
    let cfg = config("swing-up", Preset::Strict, 100, Friction::Coulomb);
    let run = |cfg: TrajoptConfig| {
        let mut t = trajopt::build(&cfg).unwrap();
        let out = trajopt::solve(&mut t, None, None);
        assert!(out.success, "{:?}", out.stages);
        (out.iterations, out.trajectory.states.concat().iter().map(|v| v.to_bits()).collect::<Vec<_>>())
    };
    let solo = run(cfg.clone());
    assert_eq!(run(cfg.clone()), solo);
    let threads: Vec<_> = (0..2).map(|_| { let c = cfg.clone(); std::thread::spawn(move || run(c)) }).collect();
    for th in threads {
        assert_eq!(th.join().unwrap(), solo);
    }
    // Off where asked, with an objective, with a guess file, below 12 coarse intervals.
    let off = |raw: RawConfig| trajopt::resolve(RawConfig { problem: Some("swing-up".into()), ..raw }).unwrap().coarse_knots;
    assert_eq!(off(RawConfig { coarse_knots: Some(0), ..RawConfig::default() }), 0);
    assert_eq!(off(RawConfig { objective: Some(trajopt::Objective::Effort), ..RawConfig::default() }), 0);
    assert_eq!(off(RawConfig { guess: Some("previous.csv".into()), ..RawConfig::default() }), 0);
    assert_eq!(off(RawConfig { knots: Some(47), ..RawConfig::default() }), 0);
    assert_eq!(off(RawConfig { knots: Some(48), ..RawConfig::default() }), 12);
    assert_eq!(config("roll", Preset::Strict, 100, Friction::Cone).coarse_knots, 0);
    // A transcription given a guess of its own solves on N directly.
    let mut t = trajopt::build(&config("swing-up", Preset::Strict, 50, Friction::Cone)).unwrap();
    let guess = t.guess();
    t.set_guess(&guess);
    assert!(!t.starts_coarse());
}

#[test]
fn swing_up_strict_converges_with_mumps_for_the_condensed_system() {
    let mut cfg = config("swing-up", Preset::Strict, 50, Friction::Cone);
    cfg.ipopt.options.insert("condensed_factorization".into(), ConfigValue::Text("mumps".into()));
    let (t, out) = solve(&cfg, None);
    assert_strict_solution(&t, &out);
    let ls = &out.linear_solver;
    assert!(ls.factored_rows < ls.kkt_rows && ls.factorizations > 0, "{ls:?}");
}

/// Shadow mode (issue 32): MUMPS factorizes every condensed KKT matrix of
/// a real solve beside the multifrontal factorization, and their verdicts
/// (the inertia, or singular) agree on all of them. The CI subset of the
/// check: the swing-up and the roll at N = 50 (`--ipopt
/// multifrontal_shadow=yes` runs it on any problem).
#[test]
fn the_multifrontal_inertia_agrees_with_mumps_on_real_solves() {
    for (problem, friction) in [("swing-up", Friction::Cone), ("roll", Friction::Cone), ("roll", Friction::Coulomb)] {
        let mut cfg = config(problem, Preset::Strict, 50, friction);
        cfg.ipopt.options.insert("multifrontal_shadow".into(), ConfigValue::Text("yes".into()));
        let (t, out) = solve(&cfg, None);
        assert_strict_solution(&t, &out);
        let ls = &out.linear_solver;
        assert!(ls.shadow_factorizations > 0, "{problem}: {ls:?}");
        assert_eq!(ls.shadow_mismatches, 0, "{problem} {friction}: {ls:?}");
    }
}

#[test]
fn roll_strict_effort_converges_and_is_periodic() {
    let cfg = config("roll", Preset::Strict, 50, Friction::Cone);
    assert_eq!(cfg.objective, Objective::Effort);
    let (t, out) = solve(&cfg, None);
    assert_strict_solution(&t, &out);
    let traj = &out.trajectory;
    assert!((traj.states[traj.knots()][2] - end_value(&t, 2)).abs() < 1e-9);
    assert!((end_value(&t, 2) - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "the default cube's next face is a quarter turn on");
    assert!((out.objective - traj.effort()).abs() < 1e-9);
}

#[test]
fn paper_preset_converges_within_its_slack() {
    let cfg = config("swing-up", Preset::Paper, 50, Friction::Cone);
    let (_, out) = solve(&cfg, None);
    assert!(out.success, "{:?}", out.stages);
    assert!(out.residuals.defect <= 0.01 + 1e-6 && out.residuals.penetration <= 0.1 + 1e-6);
}

#[test]
fn invalid_settings_name_the_field() {
    let base = || RawConfig { problem: Some("swing-up".into()), ..RawConfig::default() };
    let cases: Vec<(RawConfig, &str)> = vec![
        (RawConfig { knots: Some(0), ..base() }, "knots"),
        (RawConfig { t_min: Some(5.0), t_max: Some(1.0), ..base() }, "t_min"),
        (RawConfig { u_max: Some(f64::NAN), ..base() }, "u_max"),
        (RawConfig { params: [("m_c".to_string(), -1.0)].into(), ..base() }, "params.m_c"),
        (RawConfig { params: [("mu".to_string(), -0.1)].into(), ..base() }, "params.mu"),
        (RawConfig { objective: Some(Objective::Speed), ..base() }, "objective"),
        (RawConfig { problem: None, ..base() }, "problem"),
        (RawConfig { eps_accept: Some(1e-8), ..base() }, "eps_accept"),
        (RawConfig { knots: Some(50), coarse_knots: Some(50), ..base() }, "coarse_knots"),
    ];
    for (raw, field) in cases {
        let e = trajopt::resolve(raw).unwrap_err();
        assert!(e.contains(&format!("invalid `{field}`")), "{field}: {e}");
    }
    let mut raw = base();
    raw.ipopt.mu_strategy = Some("fast".into());
    assert!(trajopt::resolve(raw).unwrap_err().contains("invalid `ipopt.mu_strategy`"));
    let mut raw = base();
    raw.ipopt.options.insert("max_soc".into(), ConfigValue::Integer(1 << 40));
    assert!(trajopt::resolve(raw).unwrap_err().contains("invalid `ipopt.options.max_soc`"));
    // Findings 6 and 13 of the adversarial pass: a NaN tolerance through the
    // pass-through options, and a factor that would need more stages than a
    // continuation has, are refused, not run.
    let mut raw = base();
    raw.ipopt.set_option("tol", ConfigValue::Float(f64::NAN)).unwrap();
    assert!(trajopt::resolve(raw).unwrap_err().contains("invalid `ipopt.tol`"));
    let mut raw = base();
    raw.ipopt.options.insert("bound_push".into(), ConfigValue::Float(f64::INFINITY));
    assert!(trajopt::resolve(raw).unwrap_err().contains("invalid `ipopt.options.bound_push`"));
    let e = trajopt::resolve(RawConfig { eps_factor: Some(0.99), ..base() }).unwrap_err();
    assert!(e.contains("invalid `eps_factor`") && e.contains("stages"), "{e}");
    let mut raw = base();
    raw.ipopt.max_iter = Some(5);
    assert!(raw.ipopt.set_option("max_iter", ConfigValue::Integer(7)).unwrap_err().to_string().contains("given twice"));
    // Finding 10: a seed that TOML cannot write back is refused at once.
    let e = trajopt::resolve(RawConfig { perturbation_seed: Some(u64::MAX), ..base() }).unwrap_err();
    assert!(e.contains("invalid `perturbation_seed`"), "{e}");
    // Finding 19: huge and tiny numbers are shown short.
    let e = trajopt::resolve(RawConfig { u_max: Some(-1e308), ..base() }).unwrap_err();
    assert!(e.contains("-1e308") && e.len() < 200, "{e}");
    // FORMULATION.md's strict bound, unless the user names a relaxation.
    assert_eq!(trajopt::resolve(base()).unwrap().eps_accept, 1e-6);
    assert_eq!(trajopt::resolve(RawConfig { eps: Some(1e-8), ..base() }).unwrap().eps_accept, 1e-8);
    let e = RawConfig::from_toml("problem = \"swing-up\"\nknots = \"many\"").unwrap_err();
    assert!(e.to_string().contains("knots"), "{e}");
    let e = RawConfig::from_toml("problem = \"swing-up\"\nknotz = 3").unwrap_err();
    assert!(e.to_string().contains("knotz"), "{e}");
}

#[test]
fn toml_round_trips_and_flags_override() {
    let raw = RawConfig::from_toml("problem = \"roll\"\nknots = 40\nfriction = \"coulomb\"\n[params]\nmu = 0.2\n[ipopt]\nmax_iter = 500\n").unwrap();
    let cfg = trajopt::resolve(raw.clone().merged_with(RawConfig { knots: Some(60), ..RawConfig::default() })).unwrap();
    assert_eq!((cfg.knots, cfg.friction, cfg.ipopt.max_iter), (60, Friction::Coulomb, Some(500)));
    assert_eq!(cfg.model_params(model()).unwrap().get("mu").unwrap(), 0.2);
    assert_eq!(cfg.model, "cube2d", "the default model, written back");
    let back: TrajoptConfig = toml::from_str(&cfg.to_toml()).unwrap();
    assert_eq!(back, cfg);
    // MUMPS orders with SCOTCH unless the user chooses (or picks another solver).
    assert_eq!(cfg.ipopt.options["mumps_pivot_order"], ConfigValue::Integer(3));
    assert_eq!(cfg.ipopt.options["inequality_condensing"], ConfigValue::Text("yes".into()));
    assert_eq!(cfg.ipopt.options["perturbation_memory"], ConfigValue::Text("yes".into()));
    assert_eq!(cfg.ipopt.options["condensed_factorization"], ConfigValue::Text("multifrontal".into()));
    assert_eq!(cfg.ipopt.options["multifrontal_pivtol"], ConfigValue::Float(1e-6));
    let mut raw = RawConfig { problem: Some("roll".into()), ..RawConfig::default() };
    raw.ipopt.options.insert("mumps_pivot_order".into(), ConfigValue::Integer(5));
    assert_eq!(trajopt::resolve(raw.clone()).unwrap().ipopt.options["mumps_pivot_order"], ConfigValue::Integer(5));
    raw.ipopt.options.clear();
    raw.ipopt.linear_solver = Some("ma57".into());
    let other = trajopt::resolve(raw).unwrap();
    assert!(!other.ipopt.options.contains_key("mumps_pivot_order"));
    assert!(!other.ipopt.options.contains_key("inequality_condensing"));
    assert!(!other.ipopt.options.contains_key("perturbation_memory"));
}

#[test]
fn trajectory_csv_round_trips_and_rejects_bad_lines() {
    let cfg = config("roll", Preset::Strict, 10, Friction::Coulomb);
    let t = trajopt::build(&cfg).unwrap();
    let traj = trajopt::initial_guess(&t).unwrap();
    let csv = trajectory::to_csv(model(), &traj);
    assert!(csv.starts_with("t,x,y,theta,alpha,xd,yd,thetad,alphad,u,lt_A,ln_A,lt_B,ln_B,lt_C,ln_C,lt_D,ln_D,lp_A"));
    let back = trajectory::from_csv(model(), &csv).unwrap();
    assert_eq!(back.states, traj.states);
    assert_eq!(back.forces, traj.forces);
    assert_eq!(back.slacks, traj.slacks);
    assert!((back.h - traj.h).abs() < 1e-15);
    let bad = csv.replacen("0.00000000000000000e0", "abc", 1);
    let e = trajectory::from_csv(model(), &bad).unwrap_err();
    assert_eq!(e.line, Some(2), "{e}");
    assert!(e.to_string().starts_with("line 2"), "{e}");
    let short: String = csv.lines().take(3).map(|l| l.to_string() + "\n").collect::<String>() + "1,2\n";
    assert_eq!(trajectory::from_csv(model(), &short).unwrap_err().line, Some(4));
    // Finding 11: part of the slack header is an error naming what is missing, not a panic.
    let header = csv.lines().next().unwrap();
    let partial_header = header.split(',').take_while(|c| *c != "lm_A").collect::<Vec<_>>().join(",");
    let partial: String = std::iter::once(partial_header.clone())
        .chain(csv.lines().skip(1).map(|l| l.split(',').take(partial_header.split(',').count()).collect::<Vec<_>>().join(",")))
        .map(|l| l + "\n")
        .collect();
    let e = trajectory::from_csv(model(), &partial).unwrap_err().to_string();
    assert!(e.contains("slack") && e.contains("lm_A"), "{e}");
    // Finding 14: a middle time stamp off the uniform grid is refused.
    let lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut skewed = lines.clone();
    let mut cells: Vec<String> = skewed[3].split(',').map(String::from).collect();
    cells[0] = "1000".into();
    skewed[3] = cells.join(",");
    let e = trajectory::from_csv(model(), &(skewed.join("\n") + "\n")).unwrap_err().to_string();
    assert!(e.contains("line 4") && e.contains("uniform grid"), "{e}");
    // An interval's inputs left empty before the last row: the line and the column.
    let mut gap = lines.clone();
    let mut cells: Vec<String> = gap[3].split(',').map(String::from).collect();
    cells[9].clear();
    gap[3] = cells.join(",");
    let e = trajectory::from_csv(model(), &(gap.join("\n") + "\n")).unwrap_err().to_string();
    assert!(e.starts_with("line 4") && e.contains(" u "), "{e}");
    // Finding 22: a byte-order mark and comment lines are read as elsewhere.
    let with_bom = format!("\u{feff}# written by a spreadsheet\n{csv}");
    assert_eq!(trajectory::from_csv(model(), &with_bom).unwrap().states, traj.states);
    let resampled = traj.resample(20);
    assert_eq!(resampled.knots(), 20);
    assert!((resampled.duration() - traj.duration()).abs() < 1e-12);
}

#[test]
fn a_previous_trajectory_file_seeds_a_solve_and_results_are_deterministic() {
    // A solution read back through the file format, as `--guess` does,
    // solves again to the same motion. (Not necessarily in fewer
    // iterations: the continuation starts again at eps = 1e-2 and the
    // barrier moves the point off its active bounds.)
    let cfg = config("swing-up", Preset::Strict, 40, Friction::Cone);
    let (_, first) = solve(&cfg, None);
    assert!(first.success);
    // Through the file format, as `--guess` does.
    let csv = trajectory::to_csv(model(), &first.trajectory);
    let guess = trajectory::from_csv(model(), &csv).unwrap().resample(40);
    let mut t = trajopt::build(&cfg).unwrap();
    t.set_guess(&guess);
    let again = trajopt::solve(&mut t, None, None);
    assert!(again.success, "{:?}", again.stages);
    assert!((again.objective - first.objective).abs() < 1e-6 * first.objective.max(1.0));
    // Same inputs, bit-identical outputs.
    let (_, repeat) = solve(&cfg, None);
    assert_eq!(repeat.trajectory, first.trajectory);
    assert_eq!(repeat.iterations, first.iterations);
}

#[test]
fn solves_are_deterministic_where_mumps_orders_with_scotch() {
    // Coulomb friction at N = 100 gives a KKT matrix (n = 10706) for which
    // Debian's MUMPS picks the SCOTCH ordering; SCOTCH's threads and random
    // generator used to make repeated solves in one process (and across
    // processes) take different paths. A short, cut-off solve shows it,
    // with MUMPS and with the default multifrontal factorization.
    for factorization in ["mumps", "multifrontal"] {
        let mut raw = RawConfig { problem: Some("roll".into()), knots: Some(100), friction: Some(Friction::Coulomb), ..RawConfig::default() };
        raw.ipopt.max_iter = Some(40);
        raw.ipopt.options.insert("condensed_factorization".into(), ConfigValue::Text(factorization.into()));
        let cfg = trajopt::resolve(raw).unwrap();
        let (_, first) = solve(&cfg, Some(4));
        let (_, second) = solve(&cfg, Some(4));
        assert!(first.iterations >= 40, "{factorization}: the cut-off should bind: {:?}", first.stages);
        assert_eq!(first.iterations, second.iterations, "{factorization}");
        assert_eq!(first.trajectory, second.trajectory, "{factorization}");
    }
}

fn with_mesh_refinement(mut cfg: TrajoptConfig, base: u64, factor: u64) -> TrajoptConfig {
    cfg.strategy.mesh_base_knots = base;
    cfg.strategy.mesh_factor = factor;
    cfg
}

/// Mesh refinement (issue 36): the roll, which has an objective, solved on
/// 40 intervals, then refined to 80 from that solution. The answer on 80 is
/// strict by the recomputed residuals, and the coarse mesh did converge
/// (so the stages on 80 started from it, unless the fallback ran).
#[test]
fn mesh_refinement_solves_the_roll_from_a_coarser_mesh() {
    let cfg = with_mesh_refinement(config("roll", Preset::Strict, 80, Friction::Cone), 40, 2);
    let mut t = trajopt::build(&cfg).unwrap();
    let out = trajopt::solve(&mut t, None, None);
    assert_strict_solution(&t, &out);
    assert_eq!(out.trajectory.knots(), 80);
    assert!(out.stages.iter().any(|s| s.knots == 40 && s.converged), "no coarse stage converged: {:?}", out.stages);
    let periodic_gap = (out.trajectory.states[80][2] - out.trajectory.states[0][2] - std::f64::consts::FRAC_PI_2).abs();
    assert!(periodic_gap < 1e-6, "the roll turns by a quarter: {periodic_gap:e}");
}

/// The multipliers a refinement interpolates (issue 36), the costates and
/// the bounds' (the contact rows' start at zero, see `refine_from`), are
/// the finer mesh's to first order: at the interpolated point the gradient
/// of the Lagrangian, grad f + J^T lambda - z_L + z_U over the free
/// variables, is a fraction of what it is with every multiplier zero, and
/// smaller than with the costates scaled by the step.
#[test]
fn refined_multipliers_nearly_make_the_lagrangian_stationary() {
    let coarse_cfg = config("roll", Preset::Strict, 40, Friction::Cone);
    let mut coarse = trajopt::build(&coarse_cfg).unwrap();
    let out = trajopt::solve(&mut coarse, None, None);
    assert!(out.success, "{:?}", out.stages);
    let point = out.point.clone().expect("a converged point");
    let mut fine = trajopt::build(&config("roll", Preset::Strict, 80, Friction::Cone)).unwrap();
    let start = fine.refine_from(&coarse, &point);
    let (g, zl, zu) = (start.mult_g.clone().unwrap(), start.mult_x_l.clone().unwrap(), start.mult_x_u.clone().unwrap());
    let ratio = 40.0 / 80.0;
    let nlp = &mut fine.nlp;
    let (n, m) = (nlp.num_variables(), nlp.num_constraints());
    let (mut xl, mut xu, mut gl, mut gu) = (vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]);
    nlp.bounds(&mut xl, &mut xu, &mut gl, &mut gu);
    let x = start.x.clone();
    let mut grad = vec![0.0; n];
    nlp.gradient(&x, true, &mut grad).unwrap();
    let nnz = nlp.jacobian_nnz();
    let (mut rows, mut cols, mut vals) = (vec![0i32; nnz], vec![0i32; nnz], vec![0.0; nnz]);
    nlp.jacobian_structure(&mut rows, &mut cols);
    nlp.jacobian_values(&x, false, &mut vals).unwrap();
    let stationarity = |lambda: &[f64], z_l: &[f64], z_u: &[f64]| -> f64 {
        let mut r = grad.clone();
        for k in 0..nnz {
            r[cols[k] as usize] += vals[k] * lambda[rows[k] as usize];
        }
        (0..n).filter(|&i| xl[i] != xu[i]).map(|i| (r[i] - z_l[i] + z_u[i]).powi(2)).sum::<f64>().sqrt()
    };
    let refined = stationarity(&g, &zl, &zu);
    let zero = stationarity(&vec![0.0; m], &vec![0.0; n], &vec![0.0; n]);
    // The costates scaled with the step as the bounds' multipliers are:
    // wrong, they are the objective's change per unit of state.
    let step_scaled = stationarity(&g.iter().map(|v| v * ratio).collect::<Vec<_>>(), &zl, &zu);
    eprintln!("Lagrangian gradient at the refined point: {refined:.3e} (multipliers zero: {zero:.3e}, costates scaled by the step: {step_scaled:.3e})");
    assert!(refined < 0.5 * zero, "refined {refined:e} against {zero:e} with no multipliers");
    assert!(refined < step_scaled, "refined {refined:e} against {step_scaled:e} with the costates scaled by the step");
}

/// `cube trajopt-bench --scaling` (issue 36): one row per N, in increasing
/// N, each with its iterations, time, peak memory and objective; with mesh
/// refinement the finer mesh's iterations on N are fewer than its total.
#[test]
fn the_scaling_bench_reports_every_mesh() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cube"))
        .args(["trajopt-bench", "--scaling", "--problems", "roll", "--knots", "40,20", "--frictions", "cone"])
        .args(["--strategy", "mesh_base_knots=20", "--strategy", "mesh_factor=2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let rows: Vec<Vec<&str>> = stdout.lines().filter(|l| l.starts_with("| roll")).map(|l| l.split('|').map(str::trim).collect()).collect();
    assert_eq!(rows.len(), 2, "{stdout}");
    // | problem | friction | N | success | iterations | on N | s | ms/it | peak MB | objective |
    assert_eq!((rows[0][3], rows[1][3]), ("20", "40"), "in increasing N: {stdout}");
    for r in &rows {
        assert_eq!(r[4], "true", "{stdout}");
        let peak: f64 = r[9].parse().unwrap_or_else(|_| panic!("peak memory {:?}", r[9]));
        assert!(peak > 1.0, "{stdout}");
        assert!(r[10].parse::<f64>().unwrap() > 0.0, "the roll's effort: {stdout}");
    }
    let (all, on_n): (usize, usize) = (rows[1][5].parse().unwrap(), rows[1][6].parse().unwrap());
    assert!(on_n < all, "N = 40 is refined from N = 20: {stdout}");
}

/// A stop during a coarse mesh's solve ends the refinement there: no finer
/// mesh is started, and the outcome is the coarse iterate on N, stopped.
#[test]
fn a_stop_on_the_coarse_mesh_ends_the_refinement() {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    let cfg = with_mesh_refinement(config("roll", Preset::Strict, 80, Friction::Cone), 40, 2);
    let mut t = trajopt::build(&cfg).unwrap();
    let cancel = Arc::new(AtomicBool::new(false));
    let flag = cancel.clone();
    let progress: trajopt::ProgressFn = Arc::new(move |p: &trajopt::Progress| {
        if p.knots == 40 && p.iteration >= 3 {
            flag.store(true, Ordering::SeqCst);
        }
    });
    let out = trajopt::solve(&mut t, Some(cancel), Some(progress));
    assert!(!out.success);
    assert_eq!(out.status.to_string(), "User_Requested_Stop", "{:?}", out.stages);
    assert_eq!(out.trajectory.knots(), 80);
    assert!(out.stages.iter().all(|s| s.knots == 40), "a finer mesh started: {:?}", out.stages);
}
