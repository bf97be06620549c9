//! Closed-loop runs of any model whose problem definitions have a balance
//! task ([`Balancing`]): balance from an offset, tracking a trajectory-
//! optimization reference to the balance, the swing-up by the
//! contact-implicit MPC alone, the jump-up's playback, the robustness
//! sweep and the soak. A run is set up once ([`MpcConfig::setup_for`]:
//! the model and its [`Family`], which a program's registry knows) and
//! reaches every problem it needs through that family, never by a global
//! look-up.

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use crate::control::balance::{BalanceMpc, BalanceSettings, Formulation, Lqr};
use crate::control::closed_loop::{run, Criteria, LoopResult, LoopSettings, Push};
use crate::control::contact_implicit::HorizonSolve;
use crate::control::pinned::PinnedCoordinates;
use crate::control::plants::PlantConfig;
use crate::control::task::{Balancing, Family, LookupError, TrackingDefaults};
use crate::control::tracking::{TrackingMpc, TrackingSettings};
use crate::control::{Controller, NearTarget};
use crate::equilibrium::RestingPose;
use crate::trajectory::Trajectory;
use crate::trajopt::{self, Transcription, TrajoptConfig};
use crate::{ModelInfo, ParamValues};

mod error;
mod reference_free;
mod robustness;

pub use error::RunError;
pub use reference_free::*;
pub use robustness::*;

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

fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), RunError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(RunError::invalid(
            field,
            format!("{} is outside the allowed range [{}, {}]", crate::fmt_number(v), crate::fmt_number(lo), crate::fmt_number(hi)),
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
    pub fn validate_for(&self, model: &'static ModelInfo) -> Result<(), RunError> {
        self.checked(model).map(|_| ())
    }

    /// Validate; the controller's and the plant's parameters.
    fn checked(&self, model: &'static ModelInfo) -> Result<(ParamValues, ParamValues), RunError> {
        check("offset", self.offset, -1.0, 1.0)?;
        check("duration", self.duration, 1e-3, 3600.0)?;
        if self.horizon == 0 || self.horizon > 500 {
            return Err(RunError::invalid("horizon", format!("{} is outside the allowed range [1, 500]", self.horizon)));
        }
        check("dt", self.dt, 1e-3, 1.0)?;
        check("sim_dt", self.sim_dt, 1e-5, 1e-2)?;
        if self.dt < self.sim_dt {
            return Err(RunError::invalid("dt", format!("the control period {} is shorter than sim_dt {}", self.dt, self.sim_dt)));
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
            return Err(RunError::invalid("seed", format!("{} is outside the allowed range [0, {}]", self.seed, i64::MAX)));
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
    pub fn setup_for(&self, model: &'static ModelInfo, family: Option<Family>) -> Result<Setup, RunError> {
        let (params, plant_params) = self.checked(model)?;
        let family = family.ok_or(LookupError::NoBalanceTask { model: model.name })?;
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
    pub fn setup_like(&self, setup: &Setup) -> Result<Setup, RunError> {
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
    pub fn tracking_settings(&self, setup: &Setup) -> Result<TrackingSettings, RunError> {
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
    pub fn controller(&self, setup: &Setup) -> Result<Box<dyn Controller + Send>, RunError> {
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
fn overridden(mut p: ParamValues, overrides: &BTreeMap<String, f64>, field: &str) -> Result<ParamValues, RunError> {
    for (k, &v) in overrides {
        p.set(k, v).map_err(|e| RunError::invalid(format!("{field}.{k}"), e))?;
    }
    Ok(p)
}

/// Balance from the resting pose plus `offset` at rest, the contact on the
/// ground; success as in FORMULATION.md (settled within 5 s).
pub fn balance_in(cfg: &MpcConfig, setup: &Setup, progress: &mut dyn FnMut(f64, f64), cancel: Option<&AtomicBool>) -> Result<LoopResult, RunError> {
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
fn tracking_of(setup: &Setup) -> Result<TrackingDefaults, RunError> {
    setup.task.tracking().ok_or_else(|| RunError::NotOffered { model: setup.model.name, run: "tracking swing-up", offers: Family::offers(Some(&setup.family), setup.model) })
}

/// The settings of the reference a model's tracking run follows (the
/// cube's: a strict swing-up under |u| <= 8).
pub fn reference_config(setup: &Setup) -> Result<TrajoptConfig, RunError> {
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
    let problem = setup.family.problem(setup.model, t.problem).map_err(|e| RunError::invalid("problem", e))?;
    Ok(raw.resolve(setup.model, &problem.defaults()).map_err(|e| e.to_string())?)
}

/// Solve the reference of [`reference_config`] (the runtime's strategy,
/// [`trajopt::solve`]).
pub fn tracking_reference_in(setup: &Setup) -> Result<Trajectory, RunError> {
    let mut t = transcription(setup, &reference_config(setup)?)?;
    let out = trajopt::solve(&mut t, None, None);
    if !out.success {
        return Err(RunError::NotConverged { what: "reference", status: out.status.to_string(), residuals: format!("{:?}", out.residuals) });
    }
    Ok(out.trajectory)
}

/// Check that `reference` is a trajectory the tracking run can follow: of
/// the model, starting at rest where the reference problem starts, and
/// ending within the handover tolerance of the resting pose.
pub fn check_reference_in(setup: &Setup, reference: &Trajectory) -> Result<(), RunError> {
    let t = tracking_of(setup)?;
    reference.check(setup.model).map_err(RunError::Reference)?;
    let rc = reference_config(setup)?;
    let problem = setup.family.problem(setup.model, &rc.problem)?;
    let spec = problem.spec(&setup.params, &rc).map_err(|e| e.to_string())?;
    let start = &reference.states[0];
    if let Some((i, want)) = spec.start.iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).find(|&(i, v)| (start[i] - v).abs() > 1e-6) {
        return Err(RunError::Reference(format!(
            "the reference does not start where a {} starts: {} = {} instead of {} (is it a {} trajectory?)",
            t.problem,
            setup.model.state_names[i],
            crate::fmt_number(start[i]),
            crate::fmt_number(want),
            t.problem
        )));
    }
    let end = reference.states.last().expect("checked");
    for i in setup.coords.kept() {
        let want = spec.end[i].unwrap_or(end[i]);
        if (end[i] - want).abs() > t.handover_tolerance {
            return Err(RunError::Reference(format!(
                "the reference does not end at the resting pose: {} = {} instead of {} (is it a {} trajectory?)",
                setup.model.state_names[i],
                crate::fmt_number(end[i]),
                crate::fmt_number(want),
                t.problem
            )));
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
) -> Result<(LoopResult, Option<f64>), RunError> {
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
) -> Result<(LoopResult, Option<f64>), RunError> {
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
pub fn tracking_controller(cfg: &MpcConfig, setup: &Setup, reference: &Trajectory) -> Result<TrackingMpc, RunError> {
    let balance = BalanceMpc::new(&setup.params, &setup.coords, &setup.rest, cfg.balance_settings(setup)).map_err(|e| e.to_string())?;
    // The handover happens near the balance controller's resting pose.
    Ok(TrackingMpc::new(&setup.params, &setup.coords, reference, cfg.tracking_settings(setup)?, Box::new(balance), setup.rest.q.clone())?)
}

/// The transcription of a resolved problem of the set-up's family, started
/// from the guess its settings configure.
fn transcription(setup: &Setup, cfg: &TrajoptConfig) -> Result<Transcription, RunError> {
    let problem = setup.family.problem(setup.model, &cfg.problem)?;
    let params = cfg.model_params(setup.model).map_err(|e| e.to_string())?;
    Ok(Transcription::for_problem(problem, &params, cfg)?)
}

/// An observer of a closed loop that looks at nothing.
pub(super) fn no_observer(_: f64, _: &[f64], _: &[f64]) {}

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
pub(super) fn with_released_brakes(setup: &Setup, motor_limits: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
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

/// Near the resting pose, by the model's balance task: where the jump-up's
/// and the reference-free swing-up's handovers happen, and the latter's
/// "near the upright" time.
pub(super) fn near_rest(setup: &Setup) -> NearTarget {
    let (tolerance, rate_tolerance) = setup.task.near_rest();
    NearTarget { kept: setup.coords.kept(), tolerance, rate_tolerance }
}

