//! Controllers of any model, and the closed loop that runs them on a plant
//! that obeys physics by itself (the exact-contact simulator): the
//! controller chooses the inputs, never the contact forces.
//!
//! - [`balance`]: the balance MPC on a pinned contact (Clarabel) and its LQR;
//! - [`tracking`]: a time-varying MPC along a pinned reference trajectory;
//! - [`contact_implicit`]: a nonlinear MPC over the full contact model
//!   (Ipopt every period), no reference needed;
//! - [`Pd`]: a PD law on one coordinate;
//! - [`playback`]: a plan's inputs fed forward, then a feedback controller;
//! - [`closed_loop`]: plant, controller, pushes and noise, and the metrics
//!   of a run (through an [`closed_loop::Observer`]);
//! - [`plants`]: which physics a loop runs on (exact or compliant contact);
//! - [`task`]: what a model's problem definitions tell the runs (its
//!   balance task and problems);
//! - [`runs`]: the closed-loop runs of any model with a balance task.

pub mod balance;
pub mod closed_loop;
pub mod contact_implicit;
pub mod lti;
pub mod pinned;
pub mod plants;
pub mod playback;
pub mod runs;
pub mod task;
pub mod tracking;

/// When a maneuver counts as arrived, for a handover to a balance
/// controller: the kept coordinates within `tolerance` of a target pose
/// and their rates below `rate_tolerance`.
#[derive(Clone, Debug, PartialEq)]
pub struct NearTarget {
    /// Coordinates (indices into q).
    pub kept: Vec<usize>,
    pub tolerance: f64,
    pub rate_tolerance: f64,
}

impl NearTarget {
    /// Whether the full `state` is near the pose `target_q` (q only read).
    pub fn reached(&self, state: &[f64], target_q: &[f64]) -> bool {
        let nq = state.len() / 2;
        self.kept.iter().all(|&i| (state[i] - target_q[i]).abs() < self.tolerance && state[nq + i].abs() < self.rate_tolerance)
    }
}

/// What a controller reports about one control step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// Time spent computing the inputs.
    pub solve_seconds: f64,
    /// The optimizer failed or ran out of time; a safe input was applied.
    pub fallback: bool,
    /// The optimizer's iterations in this step (0 for a law without one).
    pub iterations: usize,
    /// The optimizer was stopped by the step's wall-clock limit (its point
    /// was used if feasible, else `fallback`): what it returned depends on
    /// the machine's speed and load.
    pub late: bool,
}

/// A feedback law: every `period` seconds, inputs from the measured state.
pub trait Controller {
    fn name(&self) -> &str;
    /// Control period (the inputs are held in between).
    fn period(&self) -> f64;
    /// Write the inputs for time `t` and the measured full `state` into `u`.
    fn control(&mut self, t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput;
}

/// A PD law on one coordinate, clamped: `u_i = Kp (q_j - target) + Kd qdot_j`
/// (the sign convention of the paper's PD + QP baseline, whose QP
/// `min (u - u_pd)^2 s.t. |u| <= u_max` is this clamp). The other inputs
/// are zero.
#[derive(Clone, Debug, PartialEq)]
pub struct Pd {
    pub input: usize,
    pub coordinate: usize,
    pub nq: usize,
    pub target: f64,
    pub kp: f64,
    pub kd: f64,
    pub u_max: f64,
    pub dt: f64,
}

impl Controller for Pd {
    fn name(&self) -> &str {
        "pd"
    }

    fn period(&self) -> f64 {
        self.dt
    }

    fn control(&mut self, _t: f64, state: &[f64], u: &mut [f64]) -> ControlOutput {
        let start = std::time::Instant::now();
        u.fill(0.0);
        let j = self.coordinate;
        u[self.input] = (self.kp * (state[j] - self.target) + self.kd * state[self.nq + j]).clamp(-self.u_max, self.u_max);
        ControlOutput { solve_seconds: start.elapsed().as_secs_f64(), ..ControlOutput::default() }
    }
}
