//! Feed-forward of a planned trajectory's inputs, then a feedback
//! controller: how a maneuver too fast and too violent for a linear
//! tracker (a jump by braking) is run on the plant.
//!
//! The plan's inputs are held over each of its intervals. A motor's input
//! is its torque; a brake's is played as the capacity `|u_b|` (the plan's
//! torque opposes the joint's rate, so on the plant a slipping brake with
//! that capacity gives the same torque, and a brake that has stopped its
//! joint holds it instead of turning it back). The controller hands over
//! to `then` once the plan has ended, or earlier once the kept coordinates
//! are within `tolerance` of the target and their rates below
//! `rate_tolerance` after the plan's last brake.
//!
//! With [`Playback::brake_at_rate`] the first braking is triggered by the
//! plant instead of the clock: the spin-up is played until the braked
//! joint turns `scale` times as fast as the plan had it at its first brake,
//! and the rest of the plan follows from there (a study of how much wheel
//! speed a jump needs). A plan's brake torque below 1e-6 of its peak is
//! the solver's round-off around zero and is played as released.

use super::{ControlOutput, Controller, NearTarget};
use crate::function::Evaluator;
use crate::model::ModelInfo;
use crate::trajectory::Trajectory;

/// When a [`Playback`] hands over: near `target_q` (full q; only the
/// kept coordinates are read).
#[derive(Clone, Debug, PartialEq)]
pub struct Handover {
    pub near: NearTarget,
    pub target_q: Vec<f64>,
}

pub struct Playback {
    model: &'static ModelInfo,
    plan: Trajectory,
    handover: Handover,
    then: Box<dyn Controller + Send>,
    /// The playback's period (fine: a brake interval is played to the step).
    period: f64,
    /// When `then` runs next, and what it last asked for (held between its
    /// periods).
    next_then: f64,
    then_u: Vec<f64>,
    /// The plan's time after which an early handover may happen (the end
    /// of its last brake interval).
    after_brakes: f64,
    /// The plan's first braking interval, if it brakes.
    first_brake: Option<usize>,
    /// Brake torques below this are played as released.
    brake_floor: f64,
    /// Triggered first brake: the rate to reach, and the evaluator and
    /// buffer of the brake's Jacobian (set up once).
    trigger: Option<Trigger>,
    /// Plant time minus plan time (0 unless a trigger moved the plan).
    offset: f64,
    pub handover_time: Option<f64>,
}

struct Trigger {
    rate: f64,
    jacobian: Evaluator,
    nz: Vec<f64>,
    params: Vec<f64>,
    fired: bool,
}

impl Playback {
    /// The plan's inputs are read every `period` (the plant's step, so that
    /// an interval of braking is played as planned, not rounded to a control
    /// period); `then` runs at its own period after the handover.
    pub fn new(model: &'static ModelInfo, plan: Trajectory, handover: Handover, then: Box<dyn Controller + Send>, period: f64) -> Result<Self, String> {
        plan.check(model)?;
        let nq = model.dims.nq;
        if handover.target_q.len() != nq || handover.near.kept.iter().any(|&i| i >= nq) {
            return Err(format!("the handover's target needs {nq} coordinates and kept indices below {nq}"));
        }
        if !(handover.near.tolerance > 0.0 && handover.near.rate_tolerance > 0.0) {
            return Err("the handover tolerances must be positive".into());
        }
        let peak = plan.inputs.iter().flat_map(|u| model.brakes.iter().map(move |b| u[b.input].abs())).fold(0.0, f64::max);
        let brake_floor = 1e-6 * peak;
        let brakes_at = |k: usize| model.brakes.iter().any(|b| plan.inputs[k][b.input].abs() > brake_floor);
        let first_brake = (0..plan.knots()).find(|&k| brakes_at(k));
        let last_brake = (0..plan.knots()).rfind(|&k| brakes_at(k)).map_or(0.0, |k| (k + 1) as f64 * plan.h);
        if !(period > 0.0 && period <= then.period()) {
            return Err(format!("the playback's period {period} must be positive and at most the feedback's {}", then.period()));
        }
        let then_u = vec![0.0; model.dims.nu];
        Ok(Playback {
            model,
            plan,
            handover,
            then,
            period,
            next_then: 0.0,
            then_u,
            after_brakes: last_brake,
            first_brake,
            brake_floor,
            trigger: None,
            offset: 0.0,
            handover_time: None,
        })
    }

    /// Brake first when the (first) brake's joint turns `scale` times as
    /// fast as the plan had it at its first brake (see the module docs).
    /// `params` are the controller's (the joint's rate comes from the
    /// model's `brake_jacobian`).
    pub fn brake_at_rate(mut self, scale: f64, params: &[f64]) -> Result<Self, String> {
        let Some(k) = self.first_brake else {
            return Err("the plan never brakes".into());
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!("invalid brake-rate scale {scale}: must be positive"));
        }
        self.model.validate_params(params).map_err(|e| e.to_string())?;
        let spec = self.model.function("brake_jacobian").map_err(|e| e.to_string())?;
        let mut trigger =
            Trigger { rate: 0.0, jacobian: Evaluator::new(spec), nz: vec![0.0; spec.outputs[0].sparsity.nnz()], params: params.to_vec(), fired: false };
        trigger.rate = scale * joint_rate(self.model, &mut trigger, &self.plan.states[k]).map_err(|e| e.to_string())?;
        self.trigger = Some(trigger);
        Ok(self)
    }

    /// Plant time minus plan time once a triggered brake has moved the plan.
    pub fn time_offset(&self) -> f64 {
        self.offset
    }

    pub fn plan_duration(&self) -> f64 {
        self.plan.duration()
    }

    fn near_target(&self, state: &[f64]) -> bool {
        self.handover.near.reached(state, &self.handover.target_q)
    }
}

impl Controller for Playback {
    fn name(&self) -> &str {
        "playback"
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn control(&mut self, t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = std::time::Instant::now();
        let mut plan_t = t - self.offset;
        if let (Some(trigger), Some(k)) = (self.trigger.as_mut(), self.first_brake) {
            if !trigger.fired {
                let fast_enough = joint_rate(self.model, trigger, state).is_ok_and(|r| r.abs() >= trigger.rate.abs());
                if fast_enough {
                    trigger.fired = true;
                    self.offset = t - k as f64 * self.plan.h;
                    plan_t = t - self.offset;
                } else {
                    // Keep spinning up: the last input before the brake, held.
                    plan_t = plan_t.min((k as f64 - 0.5) * self.plan.h).max(0.0);
                }
            }
        }
        let triggered = self.trigger.as_ref().map_or(true, |tr| tr.fired);
        if self.handover_time.is_none() && triggered && (plan_t >= self.plan.duration() - 1e-9 || (plan_t >= self.after_brakes && self.near_target(state))) {
            self.handover_time = Some(t);
        }
        if self.handover_time.is_some() {
            let mut out = ControlOutput::default();
            if t >= self.next_then - 1e-9 {
                out = self.then.control(t, state, &mut self.then_u);
                self.next_then = t + self.then.period();
            }
            u.copy_from_slice(&self.then_u);
            out.solve_seconds = start.elapsed().as_secs_f64();
            return out;
        }
        let k = ((plan_t / self.plan.h + 1e-9).floor() as usize).min(self.plan.knots() - 1);
        u.copy_from_slice(&self.plan.inputs[k]);
        for b in self.model.brakes {
            let torque = u[b.input].abs();
            u[b.input] = if torque > self.brake_floor { torque } else { 0.0 };
        }
        ControlOutput { solve_seconds: start.elapsed().as_secs_f64(), ..ControlOutput::default() }
    }
}

/// The first brake's joint rate, Jb v, at a full state.
fn joint_rate(model: &ModelInfo, trigger: &mut Trigger, state: &[f64]) -> Result<f64, crate::function::EvalError> {
    let nq = model.dims.nq;
    let (q, v) = state.split_at(nq);
    trigger.jacobian.eval(&[q, &trigger.params], &mut [&mut trigger.nz])?;
    let sp = &trigger.jacobian.spec().outputs[0].sparsity;
    Ok(sp.entries().zip(&trigger.nz).filter(|((i, _), _)| *i == 0).map(|((_, j), &x)| x * v[j]).sum())
}
