//! `cube demo`: the one-command tour.

use super::*;

pub(super) fn run_demo(model: &str, out: &Path, overwrite: bool) -> Result<bool, String> {
    let started = std::time::Instant::now();
    let cfg_mpc = MpcConfig { model: model.to_string(), ..MpcConfig::default() };
    let setup = cfg_mpc.setup()?;
    // The demo is a swing-up by trajectory optimization, tracked, and a
    // balance: a model's problem definitions must have them.
    if setup.task.tracking().is_none() {
        return Err(format!("the demo swings up and tracks; model {model} has no tracking swing-up (it offers {})", Registry::current().offers(setup.model)));
    }
    // Every output is checked before any work.
    let swing_folder = prepare(&out.join("trajopt-swing-up"), overwrite)?;
    let mpc_swing_folder = prepare(&out.join("mpc-swing-up"), overwrite)?;
    let balance_folder = prepare(&out.join("mpc-balance"), overwrite)?;
    // The jump-up needs a model with a brake: with the default model the
    // demo also jumps its braked twin.
    let jump_model = (model == crate::models::DEFAULT && Registry::current().model(crate::problems::default_model("jump-up")).is_ok()).then(|| crate::problems::default_model("jump-up"));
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
        let jump_problem = crate::problems::find(crate::models::by_name(jump_model)?, "jump-up")?;
        let u_max = jump_problem.defaults().u_max;
        eprintln!("[4/{steps}] trajectory optimization: the jump-up by braking ({jump_model}, strict, |u| <= {u_max} N m) ...");
        let cfg_jump = MpcConfig { model: jump_model.to_string(), u_max, ..MpcConfig::default() };
        let jump_setup = cfg_jump.setup()?;
        let plan_cfg = runs::jump_plan_config(&cfg_jump)?;
        let mut t = trajopt::build(&plan_cfg)?;
        let sol = trajopt::solve(&mut t, Some(cancel_flag()), None);
        writing_results();
        dirs.push(output::write_run(plan_folder, &plan_cfg, &sol)?.path);
        let jump = jump_problem.report(&jump_setup.params, &sol.trajectory).ok_or("the jump-up's plan has no spin-up and brake to report")?;
        rows.push((format!("trajopt jump-up (strict, {jump_model})"), sol.success, format!("T = {:.2} s, {}, {} iterations", sol.trajectory.duration(), jump.text, sol.iterations)));
        if sol.success {
            eprintln!("[5/{steps}] MPC jump-up on the simulator: the plan fed forward, then balance ...");
            let (r, handover) = runs::jump_up_in(&cfg_jump, &jump_setup, &sol.trajectory, None, &mut |_, _| {}, Some(&cancel_flag()))?;
            let dir = write_loop(loop_folder, jump_setup.model, &cfg_jump, &r, serde_json::json!({"handover_time": handover, "plan": jump.fields}), vec![])?.path;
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
        figures.extend(crate::plot::plot_run(d, None, false)?);
        let html = d.join("animation.html");
        crate::animate::animate_run(d, &html, false)?;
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
