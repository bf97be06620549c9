//! The closed loop: a controller at its period, a plant at its fine step,
//! pushes and noise, and the metrics of the run.
//!
//! Nothing here knows a model: the plant and the controller work on slices
//! of the model's lengths, and what counts as success comes in as
//! [`Criteria`] (settle checks on named states, one contact that must
//! neither lift nor slide).

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use super::{ControlOutput, Controller};
use crate::function::Evaluator;
use crate::model::ModelInfo;
use crate::rng::SplitMix64;
use crate::sim::{SimSettings, Simulator};

/// What the closed loop needs from a plant.
pub trait Plant {
    fn model(&self) -> &'static ModelInfo;
    fn reset(&mut self, state: &[f64]) -> Result<(), String>;
    /// Advance one fine step under the inputs `u`.
    fn step(&mut self, u: &[f64]) -> Result<(), String>;
    fn state(&self) -> &[f64];
    /// The contact forces of the last step, `(lt, ln)` per contact.
    fn forces(&self) -> &[f64];
    fn dt(&self) -> f64;
    /// Add a generalized impulse (a push), length `nq`.
    fn push(&mut self, impulse: &[f64]) -> Result<(), String>;
    /// The plant's physical parameters (a brake's capacity is one).
    fn params(&self) -> &[f64];
}

/// The runtime's exact-contact simulator as a [`Plant`].
pub struct SimPlant {
    pub sim: Simulator,
}

impl SimPlant {
    /// The simulator of `model` at step `dt` with parameters `params` (they
    /// may differ from the controller's).
    pub fn new(model: &'static ModelInfo, params: &[f64], dt: f64) -> Result<Self, String> {
        let sim = Simulator::new(model, params, SimSettings::default().dt(dt)).map_err(|e| e.to_string())?;
        Ok(SimPlant { sim })
    }
}

impl Plant for SimPlant {
    fn model(&self) -> &'static ModelInfo {
        self.sim.model()
    }

    fn reset(&mut self, state: &[f64]) -> Result<(), String> {
        self.sim.reset(state).map_err(|e| e.to_string())
    }

    fn step(&mut self, u: &[f64]) -> Result<(), String> {
        self.sim.step(u).map(|_| ()).map_err(|e| e.to_string())
    }

    fn state(&self) -> &[f64] {
        self.sim.state()
    }

    fn forces(&self) -> &[f64] {
        self.sim.contact_forces()
    }

    fn dt(&self) -> f64 {
        self.sim.dt()
    }

    fn push(&mut self, impulse: &[f64]) -> Result<(), String> {
        self.sim.apply_impulse(impulse).map_err(|e| e.to_string())
    }

    fn params(&self) -> &[f64] {
        self.sim.params()
    }
}

/// A push: a generalized impulse spread evenly over `duration` seconds from
/// `time` (0: all in one step). A push at the centre delivered in one step
/// would need more friction than a pivot has, so realistic pushes last a
/// few tens of milliseconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    pub time: f64,
    /// One value per coordinate.
    pub impulse: Vec<f64>,
    #[serde(default)]
    pub duration: f64,
}

impl Push {
    /// Finite, non-negative time and duration (at most 1000 s), an impulse
    /// of the model's length; `k` names the push in errors.
    pub fn validate(&self, k: usize, nq: usize) -> Result<(), String> {
        let bad = |field: &str, v: f64, range: &str| Err(format!("invalid `pushes[{k}].{field}`: {} is outside the allowed range {range}", crate::fmt_number(v)));
        if !(self.time.is_finite() && (0.0..=1e6).contains(&self.time)) {
            return bad("time", self.time, "[0, 1e6]");
        }
        if !(self.duration.is_finite() && (0.0..=1000.0).contains(&self.duration)) {
            return bad("duration", self.duration, "[0, 1000]");
        }
        if self.impulse.len() != nq {
            return Err(format!("invalid `pushes[{k}].impulse`: {} values, the model has {nq} coordinates", self.impulse.len()));
        }
        if let Some(v) = self.impulse.iter().find(|v| !(v.is_finite() && v.abs() <= 1e6)) {
            return bad("impulse", *v, "[-1e6, 1e6]");
        }
        Ok(())
    }
}

/// Disturbances and recording of a run.
#[derive(Clone, Debug, Serialize)]
pub struct LoopSettings {
    pub duration: f64,
    /// Standard deviation of the noise added to every input at every control step.
    pub input_noise_std: f64,
    /// Standard deviation of the measurement noise per state.
    pub state_noise_std: Vec<f64>,
    pub pushes: Vec<Push>,
    pub seed: u64,
    /// Keep every k-th fine step in the record.
    pub record_every: usize,
}

impl LoopSettings {
    pub fn new(model: &ModelInfo, duration: f64) -> Self {
        LoopSettings { duration, input_noise_std: 0.0, state_noise_std: vec![0.0; model.dims.nx], pushes: vec![], seed: 0, record_every: 10 }
    }
}

/// One recorded instant.
#[derive(Clone, Debug)]
pub struct Record {
    pub t: f64,
    pub state: Vec<f64>,
    /// The inputs applied from `t` on (empty in the last record).
    pub u: Vec<f64>,
    /// The contact forces of the step that ended at `t`.
    pub forces: Vec<f64>,
    /// Controller time of the control step that set `u` (NaN between steps).
    pub solve_seconds: f64,
}

/// One settle condition: `|state[state] - target| < tolerance`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SettleCheck {
    pub state: usize,
    pub target: f64,
    pub tolerance: f64,
}

/// What a successful run is: the settle checks hold from some time no
/// later than `deadline` to the end, and `contact` never lifts by more than
/// `max_lift` nor slides by more than `max_slip` from where it started.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Criteria {
    pub settle: Vec<SettleCheck>,
    pub deadline: f64,
    pub contact: usize,
    pub max_lift: f64,
    pub max_slip: f64,
}

/// The criteria and the statistics of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Metrics {
    pub success: bool,
    /// First time from which every settle check holds to the end.
    #[serde(serialize_with = "crate::json::optional_number")]
    pub settle_time: Option<f64>,
    /// The largest |u| of any motor (brakes are not torques the plant is
    /// commanded: see `max_brake`).
    #[serde(serialize_with = "crate::json::number")]
    pub max_abs_u: f64,
    /// The largest brake capacity commanded (0 for a model without brakes).
    #[serde(serialize_with = "crate::json::number")]
    pub max_brake: f64,
    /// The watched contact's name.
    pub contact: String,
    /// Largest height of the watched contact above the ground.
    #[serde(serialize_with = "crate::json::number")]
    pub contact_lift: f64,
    /// Largest horizontal displacement of the watched contact from its start.
    #[serde(serialize_with = "crate::json::number")]
    pub contact_slip: f64,
    pub control_steps: usize,
    pub fallbacks: usize,
    #[serde(serialize_with = "crate::json::number")]
    pub solve_min: f64,
    #[serde(serialize_with = "crate::json::number")]
    pub solve_median: f64,
    #[serde(serialize_with = "crate::json::number")]
    pub solve_p99: f64,
    #[serde(serialize_with = "crate::json::number")]
    pub solve_max: f64,
    /// The simulated time the run reached (short of `duration` on an error).
    #[serde(serialize_with = "crate::json::number")]
    pub end_time: f64,
    pub final_state: Vec<f64>,
    pub error: Option<String>,
}

/// Called after every fine step with the time, the state and the inputs.
pub trait Observer {
    fn observe(&mut self, t: f64, state: &[f64], u: &[f64]);
}

impl<F: FnMut(f64, &[f64], &[f64])> Observer for F {
    fn observe(&mut self, t: f64, state: &[f64], u: &[f64]) {
        self(t, state, u)
    }
}

pub struct LoopResult {
    pub records: Vec<Record>,
    pub metrics: Metrics,
}

/// Run `controller` on `plant` from `initial`. `params` are the plant's
/// (for the watched contact's position). `progress` is told (simulated
/// time, duration) about every simulated 0.1 s; `cancel` stops the run at
/// the next control step, reported as an error.
#[allow(clippy::too_many_arguments)]
pub fn run(
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    params: &[f64],
    initial: &[f64],
    settings: &LoopSettings,
    criteria: &Criteria,
    observer: &mut dyn Observer,
    progress: &mut dyn FnMut(f64, f64),
    cancel: Option<&AtomicBool>,
) -> LoopResult {
    let model = plant.model();
    let d = model.dims;
    let mut records = vec![];
    let mut metrics = Metrics { solve_min: f64::INFINITY, contact: model.contact_names.get(criteria.contact).unwrap_or(&"?").to_string(), ..Metrics::default() };
    let mut solve_times = vec![];
    let mut points = match model.evaluator("contact_points") {
        Ok(e) => e,
        Err(e) => {
            metrics.error = Some(e.to_string());
            return LoopResult { records, metrics };
        }
    };
    let mut pts = vec![0.0; 2 * d.n_contacts];
    let c = criteria.contact;
    let contact_at = |points: &mut Evaluator, s: &[f64], pts: &mut Vec<f64>| -> Result<(f64, f64), String> {
        points.eval(&[&s[..d.nq], params], &mut [pts]).map_err(|e| e.to_string())?;
        Ok((pts[2 * c], pts[2 * c + 1]))
    };
    let fail = |mut metrics: Metrics, records, e: String| {
        metrics.error = Some(e);
        LoopResult { records, metrics }
    };
    if c >= d.n_contacts || initial.len() != d.nx || settings.state_noise_std.len() != d.nx {
        return fail(metrics, records, "the criteria's contact or the lengths of the initial state / noise do not fit the model".into());
    }
    if let Some(e) = settings.pushes.iter().enumerate().find_map(|(k, p)| p.validate(k, d.nq).err()) {
        return fail(metrics, records, e);
    }
    if let Err(e) = plant.reset(initial) {
        return fail(metrics, records, e);
    }
    let (xa0, _) = match contact_at(&mut points, initial, &mut pts) {
        Ok(v) => v,
        Err(e) => return fail(metrics, records, e),
    };
    let dt = plant.dt();
    // The next fine step with a control step; the period is asked after
    // each one (a controller that hands over may change it).
    let mut next_control = 0;
    let steps = (settings.duration / dt).round() as usize;
    let mut rng = SplitMix64::new(settings.seed);
    let mut u = vec![0.0; d.nu];
    let mut noisy_u = vec![0.0; d.nu];
    // A brake's command is its capacity: the actuator saturates it to
    // [0, capacity] as a motor saturates its torque (and a linear
    // controller's zero with round-off stays zero).
    let brakes: Vec<(usize, f64)> = plant.model().brakes.iter().map(|b| (b.input, plant.params()[b.capacity_param])).collect();
    let mut measured = vec![0.0; d.nx];
    let mut push = vec![0.0; d.nq];
    let mut settled_since: Option<f64> = None;
    let mut pushes = settings.pushes.clone();
    pushes.sort_by(|a, b| a.time.total_cmp(&b.time));
    // Each push is spread over a whole number of fine steps.
    let push_steps: Vec<f64> = pushes.iter().map(|p| (p.duration / dt).round().max(1.0)).collect();
    let push_end = |i: usize| pushes[i].time + push_steps[i] * dt - 0.5 * dt;
    let mut next_push = 0;
    // Pushes before this one have ended (a soak has a push every few
    // seconds for minutes: do not scan them all on every step).
    let mut first_live = 0;
    let mut forces = vec![0.0; d.n_forces];
    let report_every = ((0.1 / dt).round() as usize).max(1);
    let mut reached = 0;
    for k in 0..steps {
        let t = k as f64 * dt;
        if k % report_every == 0 {
            progress(t, settings.duration);
        }
        let mut solve = f64::NAN;
        if k == next_control {
            if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                metrics.error = Some(format!("interrupted at t = {t:.3} s"));
                break;
            }
            for ((m, &x), &s) in measured.iter_mut().zip(plant.state()).zip(&settings.state_noise_std) {
                *m = if s > 0.0 { x + s * rng.normal() } else { x };
            }
            let out: ControlOutput = controller.control(t, &measured, &mut u);
            next_control = k + ((controller.period() / dt).round() as usize).max(1);
            let mut fallback = out.fallback;
            if u.iter().any(|v| !v.is_finite()) {
                u.fill(0.0);
                fallback = true;
            }
            metrics.control_steps += 1;
            metrics.fallbacks += fallback as usize;
            solve = out.solve_seconds;
            solve_times.push(out.solve_seconds);
            for (n, &v) in noisy_u.iter_mut().zip(&u) {
                *n = v;
                if settings.input_noise_std > 0.0 {
                    *n += settings.input_noise_std * rng.normal();
                }
            }
            for &(i, capacity) in &brakes {
                noisy_u[i] = noisy_u[i].clamp(0.0, capacity);
            }
        }
        while next_push < pushes.len() && pushes[next_push].time <= t {
            next_push += 1;
        }
        while first_live < next_push && t >= push_end(first_live) {
            first_live += 1;
        }
        for i in first_live..next_push {
            if t < push_end(i) {
                for (a, v) in push.iter_mut().zip(&pushes[i].impulse) {
                    *a = v / push_steps[i];
                }
                if let Err(e) = plant.push(&push) {
                    metrics.error = Some(e);
                }
            }
        }
        if k % settings.record_every.max(1) == 0 {
            records.push(Record { t, state: plant.state().to_vec(), u: u.clone(), forces: forces.clone(), solve_seconds: solve });
        }
        if let Err(e) = plant.step(&noisy_u) {
            metrics.error = Some(e);
            break;
        }
        reached = k + 1;
        forces.copy_from_slice(plant.forces());
        let s = plant.state();
        observer.observe(reached as f64 * dt, s, &u);
        for (i, v) in u.iter().enumerate() {
            if brakes.iter().any(|&(b, _)| b == i) {
                metrics.max_brake = metrics.max_brake.max(v.abs());
            } else {
                metrics.max_abs_u = metrics.max_abs_u.max(v.abs());
            }
        }
        match contact_at(&mut points, s, &mut pts) {
            Ok((xa, ya)) => {
                metrics.contact_lift = metrics.contact_lift.max(ya);
                metrics.contact_slip = metrics.contact_slip.max((xa - xa0).abs());
            }
            Err(e) => {
                metrics.error = Some(e);
                break;
            }
        }
        let near = criteria.settle.iter().all(|ch| (s[ch.state] - ch.target).abs() < ch.tolerance);
        match (near, settled_since) {
            (true, None) => settled_since = Some(reached as f64 * dt),
            (false, Some(_)) => settled_since = None,
            _ => {}
        }
    }
    let s = plant.state().to_vec();
    metrics.end_time = reached as f64 * dt;
    records.push(Record { t: metrics.end_time, state: s.clone(), u: vec![], forces, solve_seconds: f64::NAN });
    metrics.final_state = s;
    metrics.settle_time = settled_since;
    solve_times.sort_by(f64::total_cmp);
    if !solve_times.is_empty() {
        metrics.solve_min = solve_times[0];
        metrics.solve_median = quantile(&solve_times, 0.5);
        metrics.solve_p99 = quantile(&solve_times, 0.99);
        metrics.solve_max = quantile(&solve_times, 1.0);
    }
    metrics.success = metrics.error.is_none()
        && settled_since.is_some_and(|t| t <= criteria.deadline)
        && metrics.contact_lift <= criteria.max_lift
        && metrics.contact_slip <= criteria.max_slip;
    LoopResult { records, metrics }
}

/// The `q`-quantile of sorted values (nearest rank; NaN for none).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[(((sorted.len() - 1) as f64 * q).round() as usize).min(sorted.len() - 1)]
}

/// The CSV of a run: the trajectory optimizer's columns (t, states, inputs,
/// forces) plus the controller's time, `solve_seconds`.
pub fn records_csv(model: &ModelInfo, records: &[Record]) -> String {
    use std::fmt::Write as _;
    let mut out = crate::trajectory::csv_columns(model, false).join(",") + ",solve_seconds\n";
    let empty = model.dims.nu + model.dims.n_forces;
    for r in records {
        let mut row: Vec<String> = vec![format!("{:.6}", r.t)];
        row.extend(r.state.iter().map(|v| format!("{v:.9e}")));
        if r.u.is_empty() {
            row.extend(std::iter::repeat_n(String::new(), empty));
        } else {
            row.extend(r.u.iter().map(|v| format!("{v:.9e}")));
            row.extend(r.forces.iter().map(|v| format!("{v:.9e}")));
        }
        row.push(if r.solve_seconds.is_finite() { format!("{:.3e}", r.solve_seconds) } else { String::new() });
        let _ = writeln!(out, "{}", row.join(","));
    }
    out
}
