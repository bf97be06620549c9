//! The robustness sweep and the soak of the balance task.

use std::fmt::Write as _;

use serde::Serialize;

use super::{RunError, balance_in, no_observer, resident_kib, ControllerKind, MpcConfig, Setup};
use crate::control::balance::BalanceMpc;
use crate::control::closed_loop::{run, Criteria, LoopResult, LoopSettings, Push};
use crate::ParamValues;

/// One row of the robustness sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub category: String,
    pub case: String,
    pub controller: ControllerKind,
    pub success: bool,
    pub settle_time: Option<f64>,
    pub contact_slip: f64,
    pub max_abs_u: f64,
}

/// Offsets, model mismatch (each of the task's parameters +-20 % in the
/// plant), pushes, and noise; every case for every controller. The cases
/// are `base` (the set-up's configuration) with their changes, run on
/// `jobs` threads (the rows are the same for any number).
pub fn sweep_in(base: &MpcConfig, setup: &Setup, controllers: &[ControllerKind], jobs: usize, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<SweepRow>, RunError> {
    let (info, task) = (setup.model, setup.task);
    let defaults = ParamValues::defaults(info);
    let mut cases: Vec<(String, String, MpcConfig)> = vec![];
    for k in -6..=6 {
        let d = k as f64 * 0.05;
        cases.push(("offset".into(), format!("{d:+.2}"), MpcConfig { offset: d, ..base.clone() }));
    }
    for &name in task.mismatch_params() {
        for f in [0.8, 1.2] {
            for d in [-0.2, 0.2] {
                let mut c = MpcConfig { offset: d, ..base.clone() };
                c.plant_params.insert(name.into(), defaults.get(name).map_err(|e| e.to_string())? * f);
                cases.push(("mismatch".into(), format!("{name} x{f} at {d:+.1}"), c));
            }
        }
    }
    // Pushes along the task's push direction, 0.1 s long: 0.5 N and 1.5 N
    // for the cube (about 1.96 N would need more friction than the pivot
    // has, whatever the torque).
    let dir = task.push_direction(info);
    for px in [-0.15, -0.05, 0.05, 0.15] {
        let impulse = dir.iter().map(|d| d * px).collect();
        let c = MpcConfig { offset: 0.0, pushes: vec![Push { time: 0.5, impulse, duration: 0.1 }], ..base.clone() };
        cases.push(("push".into(), format!("impulse {px:+.2} N s over 0.1 s at 0.5 s"), c));
    }
    for (seed, d) in [(1, 0.1), (2, -0.1), (3, 0.2), (4, -0.2)] {
        let c = MpcConfig { offset: d, torque_noise_std: 0.2, angle_noise_std: 1e-3, rate_noise_std: 1e-2, seed, ..base.clone() };
        cases.push(("noise".into(), format!("noise seed {seed} at {d:+.1}"), c));
    }
    let runs: Vec<(&String, &String, MpcConfig)> = cases
        .iter()
        .flat_map(|(category, case, cfg)| controllers.iter().map(move |&ck| (category, case, MpcConfig { controller: ck, ..cfg.clone() })))
        .collect();
    let total = runs.len();
    let mut finished = 0;
    let rows = crate::parallel::map(
        &runs,
        jobs,
        |(category, case, cfg)| -> Result<SweepRow, RunError> {
            let r = balance_in(cfg, &cfg.setup_like(setup)?, &mut |_, _| {}, None)?;
            Ok(SweepRow {
                category: (*category).clone(),
                case: (*case).clone(),
                controller: cfg.controller,
                success: r.metrics.success,
                settle_time: r.metrics.settle_time,
                contact_slip: r.metrics.contact_slip,
                max_abs_u: r.metrics.max_abs_u,
            })
        },
        |_, _| {
            finished += 1;
            progress(finished, total);
        },
    );
    rows.into_iter().collect()
}

/// Success rate per category and controller, as a Markdown table.
pub fn sweep_table(rows: &[SweepRow], controllers: &[ControllerKind]) -> String {
    let mut cats: Vec<&str> = rows.iter().map(|r| r.category.as_str()).collect();
    cats.dedup();
    let mut out = String::from("| cases |");
    for c in controllers {
        let _ = write!(out, " {c:?} |");
    }
    out += "\n|---|";
    for _ in controllers {
        out += "---|";
    }
    out += "\n";
    for cat in cats.iter().copied().chain(std::iter::once("all")) {
        let _ = write!(out, "| {cat} |");
        for &c in controllers {
            let sel: Vec<&SweepRow> = rows.iter().filter(|r| r.controller == c && (cat == "all" || r.category == cat)).collect();
            let ok = sel.iter().filter(|r| r.success).count();
            let _ = write!(out, " {ok}/{} |", sel.len());
        }
        out += "\n";
    }
    out
}

pub fn sweep_csv(rows: &[SweepRow]) -> String {
    let mut out = String::from("category,case,controller,success,settle_time,contact_slip,max_abs_u\n");
    for r in rows {
        let _ = writeln!(
            out,
            "{},\"{}\",{:?},{},{},{:.3e},{:.3}",
            r.category,
            r.case,
            r.controller,
            r.success,
            r.settle_time.map_or(String::new(), |t| format!("{t:.3}")),
            r.contact_slip,
            r.max_abs_u
        );
    }
    out
}

/// Long closed-loop balance with a push every `push_every` seconds
/// (alternating sides, 0.05-0.1 N s over 0.1 s along the task's push
/// direction) for `cfg.duration`: the soak of the reliability checks.
/// Returns the loop result, the resident memory (KiB) before and after,
/// where the platform tells it, and the balance criteria it was judged by.
pub fn soak_in(cfg: &MpcConfig, setup: &Setup, push_every: f64, seed: u64) -> Result<(LoopResult, Option<(u64, u64)>, Criteria), RunError> {
    let duration = cfg.duration;
    let mut rng = crate::rng::SplitMix64::new(seed);
    let n = (duration / push_every).floor() as usize;
    let dir = setup.task.push_direction(setup.model);
    let pushes = (1..=n)
        .map(|k| {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            let size = side * rng.uniform(0.05, 0.1);
            Push { time: push_every * k as f64, impulse: dir.iter().map(|d| d * size).collect(), duration: 0.1 }
        })
        .collect();
    let mut plant = cfg.plant.build(setup.model, setup.plant_params.as_slice(), 1e-3)?;
    let mut mpc = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(setup)).map_err(|e| e.to_string())?;
    let x0 = setup.task.start(&setup.plant_params, &setup.plant_rest, cfg.offset)?;
    let mut settings = LoopSettings::new(setup.model, duration);
    settings.pushes = pushes;
    settings.record_every = 1000;
    settings.seed = seed;
    let criteria = setup.task.criteria(setup.model, &setup.rest, duration)?;
    let before = resident_kib();
    let r = run(
        plant.as_mut(), &mut mpc, setup.plant_params.as_slice(), &x0, &settings, &criteria, &mut no_observer, &mut |_, _| {}, None);
    let after = resident_kib();
    Ok((r, before.zip(after), criteria))
}

