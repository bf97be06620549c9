//! Closed-loop runs of any model whose problem definitions have a balance
//! task ([`Balancing`]): balance from an offset, tracking a trajectory-
//! optimization reference to the balance, the swing-up by the
//! contact-implicit MPC alone, the jump-up's playback, the robustness
//! sweep and the soak. A run is set up once ([`MpcConfig::setup_for`]:
//! the model and its [`Family`], which a program's registry knows) and
//! reaches every problem it needs through that family, never by a global
//! look-up.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::control::balance::{BalanceMpc, BalanceSettings, Formulation, Lqr};
use crate::control::closed_loop::{quantile, run, Criteria, LoopResult, LoopSettings, Push};
use crate::control::contact_implicit::{ContactImplicitMpc, ContactImplicitSettings, HorizonSolve, SolveRecord};
use crate::control::pinned::PinnedCoordinates;
use crate::control::plants::PlantConfig;
use crate::control::task::{Balancing, Family, ReferenceFreeDefaults, TrackingDefaults};
use crate::control::tracking::{TrackingMpc, TrackingSettings};
use crate::control::{Controller, NearTarget};
use crate::equilibrium::RestingPose;
use crate::trajectory::Trajectory;
use crate::trajopt::{self, TargetCost, Transcription, TrajoptConfig};
use crate::{ModelInfo, ParamValues};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Linear MPC with the contact's friction cone (Clarabel).
    Mpc,
    /// The same model and weights, unconstrained, saturated.
    Lqr,
    /// The model's PD baseline (the cube's: the paper's PD + QP, Kp 50, Kd 10).
    Pd,
}

impl std::str::FromStr for ControllerKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mpc" => Ok(ControllerKind::Mpc),
            "lqr" => Ok(ControllerKind::Lqr),
            "pd" => Ok(ControllerKind::Pd),
            _ => Err(format!("{s:?} is not one of mpc, lqr, pd")),
        }
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ControllerKind::Mpc => "mpc",
            ControllerKind::Lqr => "lqr",
            ControllerKind::Pd => "pd",
        })
    }
}

/// Everything a closed-loop run can be told (TOML or flags).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// The model, by name in the program's registry (empty: its default
    /// model).
    pub model: String,
    pub controller: ControllerKind,
    /// Initial offset from the resting pose (balance), rad or m.
    pub offset: f64,
    pub duration: f64,
    pub horizon: usize,
    pub dt: f64,
    pub sim_dt: f64,
    /// The inputs' limit, `|u| <= u_max` (where the model's balance task
    /// does not set other limits).
    pub u_max: f64,
    /// Weights of the balance MPC's reduced state, by name, in physical
    /// units (default: the model's balance task's).
    pub state_weights: BTreeMap<String, f64>,
    /// Weights of the inputs, by name.
    pub input_weights: BTreeMap<String, f64>,
    pub friction_margin: f64,
    /// Least normal force the MPC keeps on the contact, as a fraction of
    /// its resting value.
    pub min_normal_fraction: f64,
    pub formulation: Formulation,
    /// Wall-clock limit of one QP solve, s.
    pub qp_time_limit: f64,
    /// Parameters the controller's model uses (`--param`): the defaults
    /// with these overrides.
    #[serde(alias = "model_params")]
    pub params: BTreeMap<String, f64>,
    /// Parameters of the simulated plant (`--plant-param`; default: the
    /// controller's), for mismatch studies.
    pub plant_params: BTreeMap<String, f64>,
    /// The physics of the plant (`[plant]`, `--plant`): exact contact (the
    /// default) or compliant contact.
    pub plant: PlantConfig,
    /// The contact-implicit MPC's horizon and solve settings instead of the
    /// model's (a benchmark's levers; not in a run file).
    #[serde(skip)]
    pub horizon_solve: Option<HorizonSolve>,
    pub pushes: Vec<Push>,
    pub torque_noise_std: f64,
    pub angle_noise_std: f64,
    pub rate_noise_std: f64,
    pub seed: u64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        MpcConfig {
            model: String::new(),
            controller: ControllerKind::Mpc,
            offset: 0.1,
            duration: 6.0,
            horizon: 30,
            dt: 0.02,
            sim_dt: 1e-3,
            u_max: 10.0,
            state_weights: BTreeMap::new(),
            input_weights: BTreeMap::new(),
            friction_margin: 0.7,
            min_normal_fraction: 0.2,
            formulation: Formulation::Sparse,
            qp_time_limit: 0.05,
            params: BTreeMap::new(),
            plant_params: BTreeMap::new(),
            plant: PlantConfig::default(),
            horizon_solve: None,
            pushes: vec![],
            torque_noise_std: 0.0,
            angle_noise_std: 0.0,
            rate_noise_std: 0.0,
            seed: 0,
        }
    }
}

fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(format!(
            "invalid `{field}`: {} is outside the allowed range [{}, {}]",
            crate::fmt_number(v),
            crate::fmt_number(lo),
            crate::fmt_number(hi)
        ))
    }
}

/// Everything a run needs, set up from a validated configuration.
pub struct Setup {
    pub model: &'static ModelInfo,
    /// The model's problem definitions: the runs' problems are looked up
    /// here.
    pub family: Family,
    /// The family's balance task.
    pub task: &'static dyn Balancing,
    /// The controller's parameters.
    pub params: ParamValues,
    /// The plant's.
    pub plant_params: ParamValues,
    pub coords: PinnedCoordinates,
    /// The resting pose of the controller's model.
    pub rest: RestingPose,
    /// The resting pose of the plant's model (where the runs start from).
    pub plant_rest: RestingPose,
}

impl MpcConfig {
    /// Validate every field for `model` (the model this configuration names).
    pub fn validate_for(&self, model: &'static ModelInfo) -> Result<(), String> {
        self.checked(model).map(|_| ())
    }

    /// Validate; the controller's and the plant's parameters.
    fn checked(&self, model: &'static ModelInfo) -> Result<(ParamValues, ParamValues), String> {
        check("offset", self.offset, -1.0, 1.0)?;
        check("duration", self.duration, 1e-3, 3600.0)?;
        if self.horizon == 0 || self.horizon > 500 {
            return Err(format!("invalid `horizon`: {} is outside the allowed range [1, 500]", self.horizon));
        }
        check("dt", self.dt, 1e-3, 1.0)?;
        check("sim_dt", self.sim_dt, 1e-5, 1e-2)?;
        if self.dt < self.sim_dt {
            return Err(format!("invalid `dt`: the control period {} is shorter than sim_dt {}", self.dt, self.sim_dt));
        }
        check("u_max", self.u_max, 1e-6, 1e6)?;
        check("friction_margin", self.friction_margin, 0.0, 1.0)?;
        check("min_normal_fraction", self.min_normal_fraction, 0.0, 1.0)?;
        check("qp_time_limit", self.qp_time_limit, 1e-4, 10.0)?;
        check("torque_noise_std", self.torque_noise_std, 0.0, 100.0)?;
        check("angle_noise_std", self.angle_noise_std, 0.0, 1.0)?;
        check("rate_noise_std", self.rate_noise_std, 0.0, 10.0)?;
        self.plant.validate()?;
        if self.seed > i64::MAX as u64 {
            // TOML integers are 64-bit signed: a larger seed could not be written back.
            return Err(format!("invalid `seed`: {} is outside the allowed range [0, {}]", self.seed, i64::MAX));
        }
        let params = overridden(ParamValues::defaults(model), &self.params, "params")?;
        // The plant is the controller's model unless told otherwise.
        let plant_params = overridden(params.clone(), &self.plant_params, "plant_params")?;
        for (k, p) in self.pushes.iter().enumerate() {
            p.validate(k, model.dims.nq)?;
        }
        Ok((params, plant_params))
    }

    /// Validate and compute the model's resting poses: the set-up of a run
    /// of `model` (the model this configuration names, found by the
    /// program's registry) with its problem definitions.
    pub fn setup_for(&self, model: &'static ModelInfo, family: Option<Family>) -> Result<Setup, String> {
        let (params, plant_params) = self.checked(model)?;
        let family = family.filter(|f| f.balance.is_some()).ok_or_else(|| crate::control::task::no_balance_task(model))?;
        let task = family.balancing(model)?;
        let coords = task.coordinates(model)?;
        let rest = task.rest(&params).map_err(|e| format!("the controller's model: {e}"))?;
        let plant_rest = if plant_params == params {
            rest.clone()
        } else {
            task.rest(&plant_params).map_err(|e| format!("the plant's model: {e}"))?
        };
        Ok(Setup { model, family, task, params, plant_params, coords, rest, plant_rest })
    }

    /// This configuration, another run of the same model: set up with
    /// `setup`'s model and family.
    pub fn setup_like(&self, setup: &Setup) -> Result<Setup, String> {
        self.setup_for(setup.model, Some(setup.family))
    }

    pub fn balance_settings(&self, setup: &Setup) -> BalanceSettings {
        let d = setup.task.defaults(self.u_max);
        let mut state_weights: BTreeMap<String, f64> = d.state_weights.into_iter().collect();
        state_weights.extend(self.state_weights.clone());
        let mut input_weights: BTreeMap<String, f64> = d.input_weights.into_iter().collect();
        for b in setup.model.brakes {
            input_weights.insert(setup.model.input_names[b.input].to_string(), 1.0);
        }
        input_weights.extend(self.input_weights.clone());
        BalanceSettings {
            horizon: self.horizon,
            dt: self.dt,
            input_limits: with_released_brakes(setup, d.input_limits),
            state_weights: state_weights.into_iter().collect(),
            input_weights: input_weights.into_iter().collect(),
            friction_margin: self.friction_margin,
            min_normal_fraction: self.min_normal_fraction,
            formulation: self.formulation,
            qp_time_limit: self.qp_time_limit,
        }
    }

    /// The tracking MPC's settings: the model's tracking defaults with this
    /// configuration's horizon, period and limits.
    pub fn tracking_settings(&self, setup: &Setup) -> Result<TrackingSettings, String> {
        let t = tracking_of(setup)?;
        Ok(TrackingSettings {
            horizon: self.horizon,
            dt: self.dt,
            input_limits: with_released_brakes(setup, setup.task.defaults(self.u_max).input_limits),
            state_weights: t.state_weights,
            input_weights: {
                let mut motors = t.input_weights.into_iter();
                (0..setup.model.dims.nu).map(|i| if setup.model.is_brake(i) { 1.0 } else { motors.next().unwrap_or(1.0) }).collect()
            },
            terminal_factor: t.terminal_factor,
            friction_margin: t.friction_margin,
            handover_tolerance: t.handover_tolerance,
            qp_time_limit: self.qp_time_limit,
            cone_slack: t.cone_slack,
            min_normal_fraction: t.min_normal_fraction,
        })
    }

    fn loop_settings(&self, setup: &Setup) -> LoopSettings {
        let mut s = LoopSettings::new(setup.model, self.duration);
        // Measurement noise on what the controller measures: the positions
        // and rates of the balance task's independent coordinates (the two
        // the contact pins, e.g. the cube's x and y, it does not read).
        let nq = setup.model.dims.nq;
        for &i in &setup.coords.independent {
            s.state_noise_std[i] = self.angle_noise_std;
            s.state_noise_std[nq + i] = self.rate_noise_std;
        }
        s.input_noise_std = self.torque_noise_std;
        s.pushes = self.pushes.clone();
        s.seed = self.seed;
        s
    }

    /// The balance controller of `self.controller` (MPC, LQR or PD).
    pub fn controller(&self, setup: &Setup) -> Result<Box<dyn Controller + Send>, String> {
        let settings = self.balance_settings(setup);
        Ok(match self.controller {
            ControllerKind::Mpc => Box::new(BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, settings).map_err(|e| e.to_string())?),
            ControllerKind::Lqr => Box::new(Lqr::new(&setup.params, &setup.coords, &setup.rest, settings).map_err(|e| e.to_string())?),
            ControllerKind::Pd => Box::new(
                setup.task.pd(setup.model, &setup.rest, self.u_max, self.dt).ok_or_else(|| format!("model {} has no PD baseline", setup.model.name))?,
            ),
        })
    }
}

/// `base` with the overrides set by name; errors name `field.NAME`.
fn overridden(mut p: ParamValues, overrides: &BTreeMap<String, f64>, field: &str) -> Result<ParamValues, String> {
    for (k, &v) in overrides {
        p.set(k, v).map_err(|e| format!("invalid `{field}.{k}`: {e}"))?;
    }
    Ok(p)
}

/// Balance from the resting pose plus `offset` at rest, the contact on the
/// ground; success as in FORMULATION.md (settled within 5 s).
pub fn balance_in(cfg: &MpcConfig, setup: &Setup, progress: &mut dyn FnMut(f64, f64), cancel: Option<&AtomicBool>) -> Result<LoopResult, String> {
    let mut plant = cfg.plant.build(setup.model, setup.plant_params.as_slice(), cfg.sim_dt)?;
    let mut controller = cfg.controller(setup)?;
    let x0 = setup.task.start(&setup.plant_params, &setup.plant_rest, cfg.offset)?;
    let criteria = setup.task.criteria(setup.model, &setup.rest, 5.0)?;
    Ok(run(
        plant.as_mut(),
        controller.as_mut(),
        setup.plant_params.as_slice(),
        &x0,
        &cfg.loop_settings(setup),
        &criteria,
        &mut no_observer,
        progress,
        cancel,
    ))
}

/// The model's tracking run, or an error naming the model.
fn tracking_of(setup: &Setup) -> Result<TrackingDefaults, String> {
    setup.task.tracking().ok_or_else(|| format!("model {} has no tracking swing-up; it offers {}", setup.model.name, Family::offers(Some(&setup.family), setup.model)))
}

/// The settings of the reference a model's tracking run follows (the
/// cube's: a strict swing-up under |u| <= 8).
pub fn reference_config(setup: &Setup) -> Result<TrajoptConfig, String> {
    let t = tracking_of(setup)?;
    let mut raw = trajopt::RawConfig {
        model: Some(setup.model.name.to_string()),
        problem: Some(t.problem.to_string()),
        objective: Some(trajopt::Objective::Effort),
        u_max: Some(t.reference_u_max),
        t_min: Some(t.reference_t_min),
        t_max: Some(t.reference_t_max),
        knots: Some(t.reference_knots),
        ..trajopt::RawConfig::default()
    };
    raw.params = setup.params.to_map();
    let mu = setup.model.params[setup.model.friction_param].name;
    raw.params.insert(mu.to_string(), t.reference_friction_fraction * setup.params.friction());
    let problem = setup.family.problem(setup.model, t.problem).map_err(|e| format!("invalid `problem`: {e}"))?;
    raw.resolve(setup.model, &problem.defaults()).map_err(|e| e.to_string())
}

/// Solve the reference of [`reference_config`] (the runtime's strategy,
/// [`trajopt::solve`]).
pub fn tracking_reference_in(setup: &Setup) -> Result<Trajectory, String> {
    let mut t = transcription(setup, &reference_config(setup)?)?;
    let out = trajopt::solve(&mut t, None, None);
    if !out.success {
        return Err(format!("the reference did not converge: {} {:?}", out.status, out.residuals));
    }
    Ok(out.trajectory)
}

/// Check that `reference` is a trajectory the tracking run can follow: of
/// the model, starting at rest where the reference problem starts, and
/// ending within the handover tolerance of the resting pose.
pub fn check_reference_in(setup: &Setup, reference: &Trajectory) -> Result<(), String> {
    let t = tracking_of(setup)?;
    reference.check(setup.model)?;
    let rc = reference_config(setup)?;
    let problem = setup.family.problem(setup.model, &rc.problem)?;
    let spec = problem.spec(&setup.params, &rc).map_err(|e| e.to_string())?;
    let start = &reference.states[0];
    if let Some((i, want)) = spec.start.iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).find(|&(i, v)| (start[i] - v).abs() > 1e-6) {
        return Err(format!(
            "the reference does not start where a {} starts: {} = {} instead of {} (is it a {} trajectory?)",
            t.problem,
            setup.model.state_names[i],
            crate::fmt_number(start[i]),
            crate::fmt_number(want),
            t.problem
        ));
    }
    let end = reference.states.last().expect("checked");
    for i in setup.coords.kept() {
        let want = spec.end[i].unwrap_or(end[i]);
        if (end[i] - want).abs() > t.handover_tolerance {
            return Err(format!(
                "the reference does not end at the resting pose: {} = {} instead of {} (is it a {} trajectory?)",
                setup.model.state_names[i],
                crate::fmt_number(end[i]),
                crate::fmt_number(want),
                t.problem
            ));
        }
    }
    Ok(())
}

/// Track `reference` (one that passed [`check_reference_in`]) from its
/// first state, then balance; success: the balance criteria hold from some
/// time within 10 s on. Returns the run and the handover time.
pub fn tracking_in(
    cfg: &MpcConfig,
    setup: &Setup,
    reference: &Trajectory,
    progress: &mut dyn FnMut(f64, f64),
    cancel: Option<&AtomicBool>,
) -> Result<(LoopResult, Option<f64>), String> {
    let mut plant = cfg.plant.build(setup.model, setup.plant_params.as_slice(), cfg.sim_dt)?;
    let mut controller = tracking_controller(cfg, setup, reference)?;
    let x0 = reference.states[0].clone();
    let mut loop_settings = cfg.loop_settings(setup);
    loop_settings.duration = cfg.duration.max(12.0);
    let criteria: Criteria = setup.task.criteria(setup.model, &setup.rest, 10.0)?;
    let r = run(
        plant.as_mut(), &mut controller, setup.plant_params.as_slice(), &x0, &loop_settings, &criteria, &mut no_observer, progress, cancel);
    Ok((r, controller.handover_time))
}

/// Jump-up on the simulator: the plan's motor torques and brake
/// capacities fed forward from lying on the face ([`Playback`](crate::control::playback::Playback)), then the
/// balance MPC (with the same motor limit) once the body is near the
/// upright and slow, after the plan's last brake; success: the balance
/// criteria hold from some time within 10 s on. Returns the run and the
/// handover time.
///
/// With `brake_speed_scale`, the first brake fires when the wheel turns
/// that many times as fast as the plan had it ([`Playback::brake_at_rate`](crate::control::playback::Playback::brake_at_rate)).
pub fn jump_up_in(
    cfg: &MpcConfig,
    setup: &Setup,
    plan: &Trajectory,
    brake_speed_scale: Option<f64>,
    progress: &mut dyn FnMut(f64, f64),
    cancel: Option<&AtomicBool>,
) -> Result<(LoopResult, Option<f64>), String> {
    use crate::control::playback::{Handover, Playback};
    let mut plant = cfg.plant.build(setup.model, setup.plant_params.as_slice(), cfg.sim_dt)?;
    let balance = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(setup)).map_err(|e| e.to_string())?;
    // The plan's end, not the balance rest (at A = 0): A stays where it lies.
    let target_q = plan.states.last().ok_or("the plan has no knots")?[..setup.model.dims.nq].to_vec();
    let handover = Handover { near: near_rest(setup), target_q };
    let mut controller = Playback::new(setup.model, plan.clone(), handover, Box::new(balance), cfg.sim_dt)?;
    if let Some(scale) = brake_speed_scale {
        controller = controller.brake_at_rate(scale, setup.params.as_slice())?;
    }
    let x0 = plan.states[0].clone();
    let mut loop_settings = cfg.loop_settings(setup);
    loop_settings.duration = cfg.duration.max(12.0);
    let criteria: Criteria = setup.task.criteria(setup.model, &setup.rest, 10.0)?;
    let r = run(
        plant.as_mut(), &mut controller, setup.plant_params.as_slice(), &x0, &loop_settings, &criteria, &mut no_observer, progress, cancel);
    Ok((r, controller.handover_time))
}

/// The tracking MPC along `reference` (checked by [`check_reference_in`]),
/// handing over to the balance MPC.
pub fn tracking_controller(cfg: &MpcConfig, setup: &Setup, reference: &Trajectory) -> Result<TrackingMpc, String> {
    let balance = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(setup)).map_err(|e| e.to_string())?;
    // The handover happens near the balance controller's resting pose.
    TrackingMpc::new(&setup.params, &setup.coords, reference, cfg.tracking_settings(setup)?, Box::new(balance), setup.rest.q.clone())
}

/// The transcription of a resolved problem of the set-up's family, started
/// from the guess its settings configure.
fn transcription(setup: &Setup, cfg: &TrajoptConfig) -> Result<Transcription, String> {
    let problem = setup.family.problem(setup.model, &cfg.problem)?;
    let params = cfg.model_params(setup.model).map_err(|e| e.to_string())?;
    Transcription::for_problem(problem, &params, cfg)
}

/// An observer of a closed loop that looks at nothing.
fn no_observer(_: f64, _: &[f64], _: &[f64]) {}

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
/// are `base` (the set-up's configuration) with their changes.
pub fn sweep_in(base: &MpcConfig, setup: &Setup, controllers: &[ControllerKind], progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<SweepRow>, String> {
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
    let total = cases.len() * controllers.len();
    let mut rows = vec![];
    for (category, case, cfg) in &cases {
        for &ck in controllers {
            let cfg = MpcConfig { controller: ck, ..cfg.clone() };
            let r = balance_in(&cfg, &cfg.setup_like(setup)?, &mut |_, _| {}, None)?;
            rows.push(SweepRow {
                category: category.clone(),
                case: case.clone(),
                controller: ck,
                success: r.metrics.success,
                settle_time: r.metrics.settle_time,
                contact_slip: r.metrics.contact_slip,
                max_abs_u: r.metrics.max_abs_u,
            });
            progress(rows.len(), total);
        }
    }
    Ok(rows)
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
pub fn soak_in(cfg: &MpcConfig, setup: &Setup, push_every: f64, seed: u64) -> Result<(LoopResult, Option<(u64, u64)>, Criteria), String> {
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

/// Resident set size of this process in KiB (Linux), for memory checks.
pub fn resident_kib() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4)
}

/// Per input the limits of the balance and tracking controllers: the
/// task's limits are its motors' (in order), and a brake stays released
/// (its columns of the linearization are zero, the controllers write 0
/// for it, and its QP bounds never bind).
fn with_released_brakes(setup: &Setup, motor_limits: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let model = setup.model;
    if model.brakes.is_empty() {
        return motor_limits;
    }
    let mut motors = motor_limits.into_iter();
    (0..model.dims.nu)
        .map(|i| match model.brakes.iter().find(|b| b.input == i) {
            Some(b) => {
                // Symmetric about the idle brake's optimum 0, so the QP's
                // interior-point path is not pulled by a bound at its answer.
                let c = setup.params.as_slice()[b.capacity_param].max(1.0);
                (-c, c)
            }
            None => motors.next().unwrap_or((-1.0, 1.0)),
        })
        .collect()
}

/// The contact-implicit MPC's settings, its start and its held contact
/// for the model's reference-free swing-up ([`ReferenceFreeDefaults`]).
pub fn reference_free_settings(cfg: &MpcConfig, setup: &Setup) -> Result<(ContactImplicitSettings, Vec<f64>, ReferenceFreeDefaults), String> {
    let model = setup.model;
    let d = setup.task.reference_free().ok_or_else(|| format!("model {} has no reference-free swing-up; it offers {}", model.name, Family::offers(Some(&setup.family), model)))?;
    let problem = setup.family.problem(model, d.problem).map_err(|e| format!("invalid `problem`: {e}"))?;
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
) -> Result<(LoopResult, ReferenceFreeReport), String> {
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

/// Near the resting pose, by the model's balance task: where the jump-up's
/// and the reference-free swing-up's handovers happen, and the latter's
/// "near the upright" time.
fn near_rest(setup: &Setup) -> NearTarget {
    let (tolerance, rate_tolerance) = setup.task.near_rest();
    NearTarget { kept: setup.coords.kept(), tolerance, rate_tolerance }
}

/// The contact-implicit MPC of the model's reference-free swing-up, its
/// first plan's guess at `start`; with `handover`, passing to the balance
/// MPC near the upright.
pub fn reference_free_controller(cfg: &MpcConfig, setup: &Setup, start: &[f64], handover: bool) -> Result<ContactImplicitMpc, String> {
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
pub fn reference_free_cases(cfg: &MpcConfig, setup: &Setup) -> Result<Vec<(String, MpcConfig, Start)>, String> {
    let d = setup.task.reference_free().ok_or_else(|| format!("model {} has no reference-free swing-up; it offers {}", setup.model.name, Family::offers(Some(&setup.family), setup.model)))?;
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

/// Every case of [`reference_free_cases`], run.
pub fn reference_free_table(cfg: &MpcConfig, setup: &Setup, handover: bool, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<ReferenceFreeRow>, String> {
    let cases = reference_free_cases(cfg, setup)?;
    let mut rows = vec![];
    for (i, (case, c, start)) in cases.iter().enumerate() {
        progress(i, cases.len());
        let s = c.setup_like(setup)?;
        let (r, rep) = reference_free_in(c, &s, start, handover, &mut |_, _| {}, None)?;
        rows.push(ReferenceFreeRow {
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
        });
    }
    progress(cases.len(), cases.len());
    Ok(rows)
}
