//! `cube trajopt`, `cube trajopt-grid`, `cube trajopt-bench`.

use super::*;

pub(super) fn run_grid(model: &str, a: GridArgs) -> Result<bool, String> {
    use crate::trajopt::grid;
    let timings = a.out.with_extension("timings.csv");
    run_folder::check_owned_file(&a.out, a.overwrite).map_err(|e| e.to_string())?;
    run_folder::check_owned_file(&timings, a.overwrite).map_err(|e| e.to_string())?;
    let jobs = a.jobs.map_or_else(cube_runtime::parallel::available_jobs, |j| j as usize);
    let base = a.continuation.base(ipopt_config(a.ipopt_options)?)?;
    let every_model = a.models.iter().any(|m| m == "all");
    let models: Vec<String> = if every_model {
        crate::models::ALL.iter().map(|m| m.name.to_string()).collect()
    } else if a.models.is_empty() {
        vec![model.to_string()]
    } else {
        a.models.clone()
    };
    let mut cases = vec![];
    for m in &models {
        let problems = if every_model && !a.problems.is_empty() {
            // Over every model, a problem list names those of each model that has them.
            let info = crate::models::by_name(m)?;
            a.problems.iter().filter(|p| crate::problems::find(info, p).is_ok()).cloned().collect()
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
    let outcomes = grid::run_cases(&cases, &base, jobs, |case, r| {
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
    run_folder::write_owned_file(&timings, grid::timings_csv(&results).as_bytes(), a.overwrite).map_err(|e| e.to_string())?;
    eprintln!("wrote {} and {}", a.out.display(), timings.display());
    let ran = !results.is_empty();
    Ok(ran && results.iter().all(|r| r.success))
}

/// The problems asked for, checked against the model, or all of its problems.
fn problems_or_all(model: &str, asked: Vec<String>) -> Result<Vec<String>, String> {
    let info = crate::models::by_name(model)?;
    if asked.is_empty() {
        return Ok(crate::problems::of(info).iter().map(|p| p.name().to_string()).collect());
    }
    for p in &asked {
        crate::problems::find(info, p)?;
    }
    Ok(asked)
}

pub(super) fn run_bench(model: &str, mut a: BenchArgs) -> Result<bool, String> {
    use crate::trajopt::{grid, reference};
    if a.knots.is_empty() {
        a.knots = if a.scaling { vec![100, 400, 800, 1600] } else { vec![50, 100, 200, 400] };
    }
    if a.frictions.is_empty() {
        a.frictions = if a.scaling { vec![Friction::Cone, Friction::Coulomb] } else { vec![Friction::Cone] };
    }
    let base = a.continuation.base(ipopt_config(a.ipopt_options)?)?;
    let problems = problems_or_all(model, a.problems)?;
    if a.scaling {
        if a.reference {
            return Err("--scaling and --reference: the scaling table has no reference columns; give one".into());
        }
        return run_scaling(model, &problems, &a.frictions, &a.knots, &base);
    }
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

/// `cube trajopt-bench --scaling`: each case solved once, in increasing N,
/// with its own peak memory (the process's peak reset before each solve).
fn run_scaling(model: &str, problems: &[String], frictions: &[Friction], knots: &[usize], base: &RawConfig) -> Result<bool, String> {
    use crate::trajopt::grid;
    println!("| problem | friction | N | success | iterations | iterations on N | solve s | ms / iteration on N | peak MB | objective |");
    println!("|---|---|---:|---|---:|---:|---:|---:|---:|---:|");
    let mut any_success = false;
    let mut knots = knots.to_vec();
    knots.sort_unstable();
    for p in problems {
        for &friction in frictions {
            for &n in &knots {
                forget_factorization_analyses();
                let peak_known = reset_peak_memory();
                let r = grid::run_case(model, p, Preset::Strict, n, friction, None, base)?;
                any_success |= r.success;
                let peak = peak_memory_bytes().filter(|_| peak_known).map_or("-".into(), |b| format!("{:.0}", b as f64 / 1e6));
                let (seconds_on_n, iterations_on_n) = (r.solve_seconds - r.coarse_seconds, r.iterations - r.coarse_iterations);
                let per = if iterations_on_n > 0 { format!("{:.1}", 1e3 * seconds_on_n / iterations_on_n as f64) } else { "-".into() };
                println!(
                    "| {p} | {friction} | {n} | {} | {} | {} | {:.2} | {per} | {peak} | {:.4} |",
                    r.success, r.iterations, iterations_on_n, r.solve_seconds, r.objective
                );
            }
        }
    }
    Ok(any_success)
}

/// Lets the kernel's peak resident size (VmHWM) start again from the
/// current size (Linux: `5` into /proc/self/clear_refs), after handing the
/// allocator's free memory back (the last, larger solve's would otherwise
/// count); false where it cannot.
fn reset_peak_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages of glibc's heap to the kernel.
    unsafe {
        libc::malloc_trim(0);
    }
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The process's peak resident size since the last reset (Linux).
fn peak_memory_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The runs, fastest first.
fn by_time<T>(mut runs: Vec<T>, seconds: impl Fn(&T) -> f64) -> Vec<T> {
    runs.sort_by(|x, y| seconds(x).total_cmp(&seconds(y)));
    runs
}

pub(super) fn run_trajopt(model: Option<&str>, a: TrajoptArgs) -> Result<bool, String> {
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
        let ls = &outcome.linear_solver;
        if ls.fallbacks() > 0 || ls.shadow_factorizations > 0 {
            println!(
                "  factorizations: {}, refactorized by MUMPS {} (no stable pivot {}, weak pivot {}, quality exhausted {}), shadow-checked {} with {} inertia mismatches ({} found singular that MUMPS factorized)",
                ls.factorizations,
                ls.fallbacks(),
                ls.fallback_unstable,
                ls.fallback_weak,
                ls.fallback_quality,
                ls.shadow_factorizations,
                ls.shadow_mismatches,
                ls.shadow_singular_disputed
            );
        }
        if ls.checked_right_hand_sides > 0 {
            println!(
                "  linear solves checked against the full KKT system: {}, worst backward error {:.1e}",
                ls.checked_right_hand_sides, ls.worst_backward_error
            );
        }
        let (model, problem) = trajopt::lookup(&cfg.model, &cfg.problem)?;
        let params = cfg.model_params(model).map_err(|e| e.to_string())?;
        if let Some(report) = problem.report(&params, &outcome.trajectory) {
            println!("  {}: {}", report.label, report.text);
        }
        println!("  wrote {}", committed.path.display());
    }
    Ok(outcome.success)
}
