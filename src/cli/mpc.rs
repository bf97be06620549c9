//! `cube mpc ...`: closed loops on either plant, tables, sweeps, benchmarks.

use super::*;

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
    if c.model.is_empty() {
        // The run file says which model ran.
        c.model = crate::registry::Registry::current().default_model().to_string();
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

pub(super) fn run_mpc(given: Option<&str>, action: MpcAction) -> Result<bool, String> {
    let cancel = cancel_flag();
    let model = given.unwrap_or(crate::models::DEFAULT);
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
                    let jobs = a.jobs.map_or_else(cube_runtime::parallel::available_jobs, |j| j as usize);
                    let rows = runs::reference_free_table(&cfg, &setup, handover, jobs, &mut |d, t| progress::set(&bar, d as f64, t as f64))?;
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
            let jump_model = given.unwrap_or(crate::problems::default_model("jump-up"));
            let jump_problem = crate::problems::find(crate::models::by_name(jump_model)?, "jump-up")?;
            // The balance after the jump keeps the plan's motor limit.
            args.u_max = args.u_max.or(Some(jump_problem.defaults().u_max));
            let cfg = mpc_config(Some(jump_model), &args)?;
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
            let jump = jump_problem.report(&setup.params, &plan).ok_or("the plan has no spin-up and brake to report")?;
            if !args.quiet {
                print_metrics("mpc jump-up", &r.metrics);
                println!("  plan {:.2} s: {}; handover to balance at {:?} s", plan.duration(), jump.text, handover);
            }
            let c = write_loop(
                folder,
                setup.model,
                &cfg,
                &r,
                serde_json::json!({"handover_time": handover, "plan_duration": plan.duration(), "plan": jump.fields}),
                vec![("plan.csv", trajectory::to_csv(setup.model, &plan))],
            )?;
            report_committed(&c, &args.out);
            if !args.quiet {
                println!("  wrote {}", c.path.display());
            }
            Ok(r.metrics.success)
        }
        MpcAction::Sweep { out, overwrite, plant, jobs } => {
            use ControllerKind::*;
            run_folder::check_owned_file(&out, overwrite).map_err(|e| e.to_string())?;
            let controllers = [Mpc, Lqr, Pd];
            let bar = progress::counter("sweep cases", 1, false);
            let plant = cube_runtime::control::plants::PlantConfig { contact: plant, ..Default::default() };
            let jobs = jobs.map_or_else(cube_runtime::parallel::available_jobs, |j| j as usize);
            let rows = runs::sweep(model, &plant, &controllers, jobs, &mut |done, total| {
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
                return Err(format!("invalid `minutes`: {} is outside the allowed range (0, 600]", crate::runtime::fmt_number(minutes)));
            }
            if !(push_every > 0.2 && push_every.is_finite()) {
                return Err(format!("invalid `push-every`: {} is outside the allowed range (0.2, inf) s", crate::runtime::fmt_number(push_every)));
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
                for t in crate::control::qp_bench::compare(model, h, 0.2)? {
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
                for plant in [crate::runtime::control::plants::PlantConfig::default(), crate::runtime::control::plants::PlantConfig::compliant()] {
                    let cfg = MpcConfig { plant: plant.clone(), ..cfg.clone() };
                    // One job: the solve times are the measurement.
                    let rows = runs::reference_free_table(&cfg, &cfg.setup()?, true, 1, &mut |_, _| {})?;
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
    use crate::runtime::control::plants::PlantConfig;
    let base = MpcConfig { model: model.to_string(), ..MpcConfig::default() };
    let setup = base.setup()?;
    let d = setup.task.reference_free().ok_or_else(|| format!("model {model} has no reference-free swing-up; it offers {}", Registry::current().offers(setup.model)))?;
    let default = d.solve.clone();
    let with = |f: &dyn Fn(&mut crate::runtime::control::contact_implicit::HorizonSolve)| {
        let mut s = default.clone();
        f(&mut s);
        s
    };
    let levers: Vec<(String, crate::runtime::control::contact_implicit::HorizonSolve)> = vec![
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
