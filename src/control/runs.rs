//! The runtime's closed-loop runs ([`cube_runtime::control::runs`]) over
//! the current registry: a configuration names its model, the
//! [`Registry`] finds it and its problem definitions ([`Resolve`]), and
//! every run is the runtime's. The cube family's jump-up plan and margins
//! are [`crate::problems::cube`]'s, re-exported here.

use std::sync::atomic::AtomicBool;

pub use crate::problems::cube::{jump_margins, jump_plan, jump_plan_config, JumpMarginRow};
pub use cube_runtime::control::runs::*;
use cube_runtime::control::closed_loop::{Criteria, LoopResult};
use cube_runtime::control::plants::PlantConfig;
use cube_runtime::trajectory::Trajectory;

use crate::registry::Registry;
use crate::trajopt;

/// A run's configuration set up in the current registry.
pub trait Resolve {
    /// Validate and compute the model's resting poses ([`MpcConfig::setup_for`]
    /// with the registry's model of that name, the default one if the
    /// name is empty, and its problem definitions).
    fn setup(&self) -> Result<Setup, RunError>;
    /// Validate every field.
    fn validate(&self) -> Result<(), RunError>;
}

impl Resolve for MpcConfig {
    fn setup(&self) -> Result<Setup, RunError> {
        let registry = Registry::current();
        let model = model_of(&registry, self)?;
        self.setup_for(model, registry.family(model))
    }

    fn validate(&self) -> Result<(), RunError> {
        self.validate_for(model_of(&Registry::current(), self)?)
    }
}

fn model_of(registry: &Registry, cfg: &MpcConfig) -> Result<&'static cube_runtime::ModelInfo, RunError> {
    let name = if cfg.model.is_empty() { registry.default_model() } else { cfg.model.as_str() };
    registry.model(name).map_err(|e| RunError::Invalid { field: "model".into(), reason: e.to_string() })
}

/// Balance from the resting pose plus `offset` at rest, the contact on the
/// ground; success as in FORMULATION.md (settled within 5 s).
pub fn balance(cfg: &MpcConfig) -> Result<LoopResult, RunError> {
    balance_with_progress(cfg, &mut |_, _| {}, None)
}

/// [`balance`] with a progress report (simulated time, duration) and a cancel flag.
pub fn balance_with_progress(cfg: &MpcConfig, progress: &mut dyn FnMut(f64, f64), cancel: Option<&AtomicBool>) -> Result<LoopResult, RunError> {
    balance_in(cfg, &cfg.setup()?, progress, cancel)
}

/// The settings of the reference a model's tracking run follows (the
/// cube's: a strict swing-up under |u| <= 8).
pub fn tracking_reference_config(cfg: &MpcConfig) -> Result<trajopt::TrajoptConfig, RunError> {
    reference_config(&cfg.setup()?)
}

/// Solve the reference of [`tracking_reference_config`].
pub fn tracking_reference(cfg: &MpcConfig) -> Result<Trajectory, RunError> {
    tracking_reference_in(&cfg.setup()?)
}

/// Check that `reference` is a trajectory the tracking run can follow
/// ([`check_reference_in`]).
pub fn check_reference(cfg: &MpcConfig, reference: &Trajectory) -> Result<(), RunError> {
    check_reference_in(&cfg.setup()?, reference)
}

/// Track `reference` from its first state, then balance; success: the
/// balance criteria hold from some time within 10 s on.
pub fn tracking(cfg: &MpcConfig, reference: &Trajectory) -> Result<(LoopResult, Option<f64>), RunError> {
    tracking_with_progress(cfg, reference, &mut |_, _| {}, None)
}

/// [`tracking`] with a progress report and a cancel flag.
pub fn tracking_with_progress(
    cfg: &MpcConfig,
    reference: &Trajectory,
    progress: &mut dyn FnMut(f64, f64),
    cancel: Option<&AtomicBool>,
) -> Result<(LoopResult, Option<f64>), RunError> {
    let setup = cfg.setup()?;
    check_reference_in(&setup, reference)?;
    tracking_in(cfg, &setup, reference, progress, cancel)
}

/// Offsets, model mismatch, pushes and noise on `model`'s balance
/// ([`sweep_in`]); every case for every controller, on `jobs` threads.
pub fn sweep(model: &str, plant: &PlantConfig, controllers: &[ControllerKind], jobs: usize, progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<SweepRow>, RunError> {
    let base = MpcConfig { model: model.to_string(), plant: plant.clone(), ..MpcConfig::default() };
    let setup = base.setup()?;
    sweep_in(&base, &setup, controllers, jobs, progress)
}

/// Long closed-loop balance of `model` with a push every `push_every`
/// seconds ([`soak_in`]). Returns the loop result and the resident memory
/// (KiB) before and after, where the platform tells it.
pub fn soak(model: &str, duration: f64, push_every: f64, seed: u64) -> Result<(LoopResult, Option<(u64, u64)>), RunError> {
    soak_with_criteria(model, duration, push_every, seed).map(|(r, memory, _)| (r, memory))
}

/// [`soak`], also returning the balance criteria it was judged by.
pub fn soak_with_criteria(model: &str, duration: f64, push_every: f64, seed: u64) -> Result<(LoopResult, Option<(u64, u64)>, Criteria), RunError> {
    let cfg = MpcConfig { model: model.to_string(), offset: 0.05, duration, ..MpcConfig::default() };
    soak_in(&cfg, &cfg.setup()?, push_every, seed)
}
