//! The swing-up by the contact-implicit MPC alone (no reference), its
//! solve-time report and its robustness table.

use std::sync::atomic::AtomicBool;

use serde::Serialize;

use super::{RunError, near_rest, no_observer, MpcConfig, Setup};
use crate::control::balance::BalanceMpc;
use crate::control::closed_loop::{quantile, run, Criteria, LoopResult};
use crate::control::contact_implicit::{ContactImplicitMpc, ContactImplicitSettings, SolveRecord};
use crate::control::task::{Family, ReferenceFreeDefaults};
use crate::control::{Controller, NearTarget};
use crate::trajopt::{self, TargetCost};

/// The contact-implicit MPC's settings, its start and its held contact
/// for the model's reference-free swing-up ([`ReferenceFreeDefaults`]).
pub fn reference_free_settings(cfg: &MpcConfig, setup: &Setup) -> Result<(ContactImplicitSettings, Vec<f64>, ReferenceFreeDefaults), RunError> {
    let model = setup.model;
    let d = setup.task.reference_free().ok_or_else(|| not_offered(setup))?;
    let problem = setup.family.problem(model, d.problem).map_err(|e| RunError::invalid("problem", e))?;
    let raw = trajopt::RawConfig { model: Some(model.name.to_string()), problem: Some(d.problem.to_string()), ..trajopt::RawConfig::default() };
    let tcfg = raw.resolve(model, &problem.defaults()).map_err(|e| e.to_string())?;
    // The run starts where the plant lies; the controller aims where its
    // own model says the end is.
    let plant_spec = problem.spec(&setup.plant_params, &tcfg).map_err(|e| e.to_string())?;
    let spec = problem.spec(&setup.params, &tcfg).map_err(|e| e.to_string())?;
    let start: Vec<f64> = plant_spec.start.iter().map(|v| v.unwrap_or(0.0)).collect();
    let target: Vec<f64> = spec.end.iter().zip(&start).map(|(e, s)| e.unwrap_or(*s)).collect();
    let mut w = vec![0.0; model.dims.nx];
    for (name, value) in &d.state_weights {
        w[model.state(name)?] = *value;
    }
    let terminal = w.iter().map(|v| v * d.terminal_factor).collect();
    let settings = ContactImplicitSettings {
        solve: cfg.horizon_solve.clone().unwrap_or_else(|| d.solve.clone()),
        input_limits: (0..model.dims.nu).map(|i| if model.is_brake(i) { (0.0, 0.0) } else { (-cfg.u_max, cfg.u_max) }).collect(),
        friction: trajopt::Friction::Cone,
        f_max: tcfg.f_max,
        target: TargetCost { state: target, stage_weights: w, terminal_weights: terminal, input_weight: d.input_weight },
        hold: spec.pins.first().map(|p| p.contact),
    };
    Ok((settings, start, d))
}

/// The error of a model whose task has no reference-free swing-up.
fn not_offered(setup: &Setup) -> RunError {
    RunError::NotOffered { model: setup.model.name, run: "reference-free swing-up", offers: Family::offers(Some(&setup.family), setup.model) }
}

/// The solve times of one phase of a reference-free run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PhaseTimes {
    pub solves: usize,
    pub fallbacks: usize,
    /// Solve times (s).
    pub median: f64,
    pub p99: f64,
    pub max: f64,
    /// The same over the period.
    pub factor_median: f64,
    pub factor_p99: f64,
    pub factor_max: f64,
}

impl PhaseTimes {
    fn of(records: &[SolveRecord], period: f64) -> Self {
        let mut times: Vec<f64> = records.iter().map(|r| r.seconds).collect();
        times.sort_by(f64::total_cmp);
        let pick = |q: f64| quantile(&times, q);
        PhaseTimes {
            solves: records.len(),
            fallbacks: records.iter().filter(|r| r.fallback).count(),
            median: pick(0.5),
            p99: pick(0.99),
            max: pick(1.0),
            factor_median: pick(0.5) / period,
            factor_p99: pick(0.99) / period,
            factor_max: pick(1.0) / period,
        }
    }
}

/// What a reference-free swing-up adds to its run's summary.
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceFreeReport {
    pub handover_time: Option<f64>,
    pub solves: usize,
    pub fallbacks: usize,
    pub iterations: usize,
    /// The contact-implicit MPC's period (s).
    pub period: f64,
    /// The first plan, made from the start before the loop runs.
    pub first_plan_seconds: f64,
    pub first_plan_iterations: usize,
    /// The solves up to the first time near the upright (the swing-up),
    /// and after it (the contact-implicit MPC balancing, if it does).
    pub swing_up: PhaseTimes,
    pub balancing: PhaseTimes,
    /// The deepest penetration of a measured state the planner lifted (m).
    pub max_start_lift: f64,
    /// First time the body is within the handover tolerance of the target.
    pub upright_time: Option<f64>,
    /// The wheel's rate and the motor's torque at the end (the first motor
    /// and the state of largest |rate| among the coordinates the balance
    /// task does not keep still: for the cube, the wheel).
    pub final_free_rate: f64,
    pub final_input: f64,
    /// Every solve time of the swing-up and of the balancing (s).
    #[serde(skip)]
    pub swing_up_seconds: Vec<f64>,
    #[serde(skip)]
    pub balancing_seconds: Vec<f64>,
    /// Ipopt's iterations over the swing-up's solves.
    pub swing_up_iterations: usize,
}

/// Every solve time of the swing-up phases (or of the balancing ones) of
/// `reports`, sorted.
pub fn phase_seconds(reports: &[&ReferenceFreeReport], swing_up: bool) -> Vec<f64> {
    let mut all: Vec<f64> = reports.iter().flat_map(|r| if swing_up { r.swing_up_seconds.iter() } else { r.balancing_seconds.iter() }).copied().collect();
    all.sort_by(f64::total_cmp);
    all
}

/// A start of the reference-free swing-up: the problem's start plus
/// `shift` (by state name), then, with `settle`, left to the plant for that
/// long with no input (a compliant plant sinks into its resting
/// penetration, an exact one stays).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Start {
    pub shift: Vec<(&'static str, f64)>,
    pub settle: f64,
}

/// The swing-up with the contact-implicit MPC alone, from the model's
/// problem's start (moved by `start`), on the configured plant with the
/// plant's parameters. With `handover`, the balance MPC takes over near the
/// upright (and brings the wheel to rest); otherwise the contact-implicit
/// MPC balances too. Success as for the tracking run (FORMULATION.md's
/// mpc-swing-up): balanced within 10 s, the contact never sliding more than
/// 1 cm.
pub fn reference_free_in(
    cfg: &MpcConfig,
    setup: &Setup,
    start: &Start,
    handover: bool,
    progress: &mut dyn FnMut(f64, f64),
    cancel: Option<&AtomicBool>,
) -> Result<(LoopResult, ReferenceFreeReport), RunError> {
    let model = setup.model;
    let (_, mut x0, _) = reference_free_settings(cfg, setup)?;
    for (name, dv) in &start.shift {
        x0[model.state(name)?] += dv;
    }
    let mut plant = cfg.plant.build(model, setup.plant_params.as_slice(), cfg.sim_dt)?;
    if start.settle > 0.0 {
        plant.reset(&x0)?;
        let idle = vec![0.0; model.dims.nu];
        for _ in 0..(start.settle / plant.dt()).round() as usize {
            plant.step(&idle)?;
        }
        x0 = plant.state().to_vec();
    }
    let near = near_rest(setup);
    let mut controller = reference_free_controller(cfg, setup, &x0, handover)?;
    let (dt, target) = (controller.period(), controller.target().to_vec());
    let mut loop_settings = cfg.loop_settings(setup);
    loop_settings.duration = cfg.duration.max(12.0);
    let criteria: Criteria = setup.task.criteria(model, &setup.rest, 10.0)?;
    let r = run(plant.as_mut(), &mut controller, setup.plant_params.as_slice(), &x0, &loop_settings, &criteria, &mut no_observer, progress, cancel);
    let upright_time = r.records.iter().find(|rec| near.reached(&rec.state, &target)).map(|rec| rec.t);
    let records = &controller.stats.records;
    let split = records.partition_point(|rec| upright_time.map_or(true, |u| rec.t < u));
    let kept = setup.coords.kept();
    let nq = model.dims.nq;
    let free = (0..nq).filter(|i| !kept.contains(i) || model.dims.nq == kept.len()).max_by(|&a, &b| r.metrics.final_state[nq + a].abs().total_cmp(&r.metrics.final_state[nq + b].abs()));
    let last_u = r.records.iter().rev().find(|rec| !rec.u.is_empty()).map_or(f64::NAN, |rec| rec.u[0]);
    let report = ReferenceFreeReport {
        handover_time: controller.handover_time,
        solves: controller.stats.solves,
        fallbacks: controller.stats.fallbacks,
        iterations: controller.stats.iterations,
        period: dt,
        first_plan_seconds: controller.stats.first_plan_seconds,
        first_plan_iterations: controller.stats.first_plan_iterations,
        swing_up: PhaseTimes::of(&records[..split], dt),
        balancing: PhaseTimes::of(&records[split..], dt),
        max_start_lift: controller.stats.max_start_lift,
        upright_time,
        final_free_rate: free.map_or(f64::NAN, |i| r.metrics.final_state[nq + i]),
        final_input: last_u,
        swing_up_seconds: records[..split].iter().map(|r| r.seconds).collect(),
        balancing_seconds: records[split..].iter().map(|r| r.seconds).collect(),
        swing_up_iterations: records[..split].iter().map(|r| r.iterations).sum(),
    };
    Ok((r, report))
}

/// The contact-implicit MPC of the model's reference-free swing-up, its
/// first plan's guess at `start`; with `handover`, passing to the balance
/// MPC near the upright.
pub fn reference_free_controller(cfg: &MpcConfig, setup: &Setup, start: &[f64], handover: bool) -> Result<ContactImplicitMpc, RunError> {
    let model = setup.model;
    let (settings, _, d) = reference_free_settings(cfg, setup)?;
    let mut planning = setup.params.clone();
    let mu = model.params[model.friction_param].name;
    planning.set(mu, d.friction_fraction * setup.params.friction()).map_err(|e| e.to_string())?;
    let mut controller = ContactImplicitMpc::new(&planning, settings, start)?;
    controller.prepare(start);
    if handover {
        let mut settings = cfg.balance_settings(setup);
        for (name, w) in &d.handover_state_weights {
            // The run's own weights win.
            if !cfg.state_weights.contains_key(*name) {
                if let Some(entry) = settings.state_weights.iter_mut().find(|(n, _)| n == name) {
                    entry.1 = *w;
                }
            }
        }
        let balance = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, settings).map_err(|e| e.to_string())?;
        let near = NearTarget { kept: setup.coords.kept(), tolerance: d.handover.0, rate_tolerance: d.handover.1 };
        controller = controller.then(Box::new(balance), near);
    }
    Ok(controller)
}

/// One row of the reference-free swing-up's robustness table.
#[derive(Clone, Debug, Serialize)]
pub struct ReferenceFreeRow {
    pub case: String,
    pub success: bool,
    pub upright_time: Option<f64>,
    pub settle_time: Option<f64>,
    pub max_abs_u: f64,
    pub contact_slip: f64,
    pub fallbacks: usize,
    pub swing_up_factor_median: f64,
    pub swing_up_factor_p99: f64,
    pub swing_up_factor_max: f64,
    pub final_free_rate: f64,
    pub final_input: f64,
    #[serde(skip)]
    pub report: Option<ReferenceFreeReport>,
}

/// The cases of the reference-free swing-up's robustness table: the
/// nominal start, the model's perturbed starts, the start left to settle
/// on the plant for 1 s (a compliant plant's resting penetration), and
/// +-20 % of each of the balance task's masses (`m_*`) and of the friction
/// coefficient in the plant.
pub fn reference_free_cases(cfg: &MpcConfig, setup: &Setup) -> Result<Vec<(String, MpcConfig, Start)>, RunError> {
    let d = setup.task.reference_free().ok_or_else(|| not_offered(setup))?;
    let model = setup.model;
    let mu = model.params[model.friction_param].name;
    let mut cases: Vec<(String, MpcConfig, Start)> = vec![("nominal".into(), cfg.clone(), Start::default())];
    for p in &d.perturbed_starts {
        let name = p.iter().map(|(n, v)| format!("{n} {v:+e}").replace("e0", "")).collect::<Vec<_>>().join(", ");
        cases.push((format!("start {name}"), cfg.clone(), Start { shift: p.clone(), settle: 0.0 }));
    }
    cases.push(("start settled 1 s on the plant".into(), cfg.clone(), Start { shift: vec![], settle: 1.0 }));
    for name in setup.task.mismatch_params().iter().filter(|n| n.starts_with("m_") || **n == mu) {
        for f in [0.8, 1.2] {
            let mut c = cfg.clone();
            c.plant_params.insert(name.to_string(), f * setup.params.get(name).map_err(|e| e.to_string())?);
            cases.push((format!("plant {name} x{f}"), c, Start::default()));
        }
    }
    Ok(cases)
}

/// Every case of [`reference_free_cases`], run on `jobs` threads. The
/// closed loops are the same for any number, except where a step's solve
/// met its wall-clock limit (the real-time factors are measured with the
/// other jobs running: `jobs = 1` measures a core to itself).
pub fn reference_free_table(cfg: &MpcConfig, setup: &Setup, handover: bool, jobs: usize, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<ReferenceFreeRow>, RunError> {
    let cases = reference_free_cases(cfg, setup)?;
    let total = cases.len();
    let mut finished = 0;
    progress(0, total);
    let rows = crate::parallel::map(
        &cases,
        jobs,
        |(case, c, start)| -> Result<ReferenceFreeRow, RunError> {
        let s = c.setup_like(setup)?;
        let (r, rep) = reference_free_in(c, &s, start, handover, &mut |_, _| {}, None)?;
        Ok(ReferenceFreeRow {
            case: case.clone(),
            success: r.metrics.success,
            upright_time: rep.upright_time,
            settle_time: r.metrics.settle_time,
            max_abs_u: r.metrics.max_abs_u,
            contact_slip: r.metrics.contact_slip,
            fallbacks: rep.fallbacks,
            swing_up_factor_median: rep.swing_up.factor_median,
            swing_up_factor_p99: rep.swing_up.factor_p99,
            swing_up_factor_max: rep.swing_up.factor_max,
            final_free_rate: rep.final_free_rate,
            final_input: rep.final_input,
            report: Some(rep),
        })
        },
        |_, _| {
            finished += 1;
            progress(finished, total);
        },
    );
    rows.into_iter().collect()
}
