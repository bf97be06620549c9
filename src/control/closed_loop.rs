//! The closed loop: a controller at its period, the simulator at its fine
//! step, disturbances, and the success criteria of FORMULATION.md.

use std::f64::consts::FRAC_PI_4;

use cube_runtime::rng::SplitMix64;
use serde::Serialize;

use super::{ControlOutput, Controller};
use crate::model::{ContactPoints, Params, NX, N_CONTACTS, N_FORCES};

/// What the closed loop needs from a plant.
pub trait Plant {
    fn reset(&mut self, state: &[f64; NX]) -> Result<(), String>;
    /// Advance one fine step under torque `u`; returns the contact forces.
    fn step(&mut self, u: f64) -> Result<[f64; N_FORCES], String>;
    fn state(&self) -> [f64; NX];
    fn dt(&self) -> f64;
    /// Add a generalized impulse (a push).
    fn push(&mut self, impulse: &[f64; 4]) -> Result<(), String>;
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    pub time: f64,
    /// Generalized impulse on (x, y, theta, alpha).
    pub impulse: [f64; 4],
    /// Spread evenly over this many seconds (0: all at once). A push at
    /// the centre delivered in one step would need more friction than the
    /// pivot has, so realistic pushes last a few tens of milliseconds.
    #[serde(default)]
    pub duration: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct LoopSettings {
    pub duration: f64,
    pub torque_noise_std: f64,
    /// Standard deviation of the measurement noise per state.
    pub state_noise_std: [f64; NX],
    pub pushes: Vec<Push>,
    pub seed: u64,
    /// Keep every k-th fine step in the record.
    pub record_every: usize,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings { duration: 5.0, torque_noise_std: 0.0, state_noise_std: [0.0; NX], pushes: vec![], seed: 0, record_every: 10 }
    }
}

#[derive(Clone, Debug)]
pub struct Record {
    pub t: f64,
    pub state: [f64; NX],
    pub u: f64,
    pub forces: [f64; N_FORCES],
    /// Controller time of the control step that set `u` (NaN between steps).
    pub solve_seconds: f64,
}

/// The balance criteria and the statistics of a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Metrics {
    pub success: bool,
    /// First time from which |theta - pi/4| < 0.01 and |thetad| < 0.05 hold to the end.
    pub settle_time: Option<f64>,
    pub max_abs_u: f64,
    /// Largest height of corner A above the ground.
    pub corner_lift: f64,
    /// Largest horizontal displacement of corner A from its start.
    pub corner_slip: f64,
    pub control_steps: usize,
    pub fallbacks: usize,
    pub solve_min: f64,
    pub solve_median: f64,
    pub solve_p99: f64,
    pub solve_max: f64,
    pub final_theta: f64,
    pub error: Option<String>,
}

pub struct LoopResult {
    pub records: Vec<Record>,
    pub metrics: Metrics,
}

/// Success criteria: settled by `settle_deadline`, corner A never lifting by
/// more than 1e-3 nor sliding by more than 1e-2.
pub fn run(
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    params: &Params,
    initial: &[f64; NX],
    settings: &LoopSettings,
    settle_deadline: f64,
) -> LoopResult {
    run_with_progress(plant, controller, params, initial, settings, settle_deadline, &mut |_, _| {})
}

/// [`run`], reporting (simulated time, duration) about every simulated 0.1 s.
pub fn run_with_progress(
    plant: &mut dyn Plant,
    controller: &mut dyn Controller,
    params: &Params,
    initial: &[f64; NX],
    settings: &LoopSettings,
    settle_deadline: f64,
    progress: &mut dyn FnMut(f64, f64),
) -> LoopResult {
    let mut records = vec![];
    let mut metrics = Metrics { solve_min: f64::INFINITY, ..Metrics::default() };
    let mut solve_times = vec![];
    let mut points = ContactPoints::new();
    let p = params.to_array();
    let corner_a = |points: &mut ContactPoints, s: &[f64; NX]| {
        let mut pts = [0.0; 2 * N_CONTACTS];
        points.eval(&[s[0], s[1], s[2], s[3]], &p, &mut pts).expect("contact points");
        (pts[0], pts[1])
    };
    if let Err(e) = plant.reset(initial) {
        metrics.error = Some(e);
        return LoopResult { records, metrics };
    }
    let (xa0, _) = corner_a(&mut points, initial);
    let dt = plant.dt();
    let per_control = ((controller.period() / dt).round() as usize).max(1);
    let steps = (settings.duration / dt).round() as usize;
    let mut rng = SplitMix64::new(settings.seed);
    let mut out = ControlOutput::default();
    let mut noisy_u = 0.0;
    let mut settled_since: Option<f64> = None;
    let mut pushes = settings.pushes.clone();
    pushes.sort_by(|a, b| a.time.total_cmp(&b.time));
    let mut next_push = 0;
    let mut forces = [0.0; N_FORCES];
    let report_every = ((0.1 / dt).round() as usize).max(1);
    for k in 0..steps {
        let t = k as f64 * dt;
        if k % report_every == 0 {
            progress(t, settings.duration);
        }
        let state = plant.state();
        let mut solve = f64::NAN;
        if k % per_control == 0 {
            let mut measured = state;
            for (x, s) in measured.iter_mut().zip(&settings.state_noise_std) {
                if *s > 0.0 {
                    *x += s * rng.normal();
                }
            }
            out = controller.control(t, &measured);
            if !out.u.is_finite() {
                out.u = 0.0;
                out.fallback = true;
            }
            metrics.control_steps += 1;
            metrics.fallbacks += out.fallback as usize;
            solve = out.solve_seconds;
            solve_times.push(out.solve_seconds);
            noisy_u = out.u;
            if settings.torque_noise_std > 0.0 {
                noisy_u += settings.torque_noise_std * rng.normal();
            }
        }
        while next_push < pushes.len() && pushes[next_push].time <= t {
            next_push += 1;
        }
        for push in &pushes[..next_push] {
            let steps_of_push = (push.duration / dt).round().max(1.0);
            if t < push.time + steps_of_push * dt - 0.5 * dt {
                let part = push.impulse.map(|v| v / steps_of_push);
                if let Err(e) = plant.push(&part) {
                    metrics.error = Some(e);
                }
            }
        }
        if k % settings.record_every.max(1) == 0 {
            records.push(Record { t, state, u: out.u, forces, solve_seconds: solve });
        }
        match plant.step(noisy_u) {
            Ok(f) => forces = f,
            Err(e) => {
                metrics.error = Some(e);
                break;
            }
        }
        let s = plant.state();
        metrics.max_abs_u = metrics.max_abs_u.max(out.u.abs());
        let (xa, ya) = corner_a(&mut points, &s);
        metrics.corner_lift = metrics.corner_lift.max(ya);
        metrics.corner_slip = metrics.corner_slip.max((xa - xa0).abs());
        let near = (s[2] - FRAC_PI_4).abs() < 0.01 && s[6].abs() < 0.05;
        match (near, settled_since) {
            (true, None) => settled_since = Some(t + dt),
            (false, Some(_)) => settled_since = None,
            _ => {}
        }
    }
    let s = plant.state();
    records.push(Record { t: steps as f64 * dt, state: s, u: f64::NAN, forces, solve_seconds: f64::NAN });
    metrics.final_theta = s[2];
    metrics.settle_time = settled_since;
    solve_times.sort_by(f64::total_cmp);
    if !solve_times.is_empty() {
        let at = |q: f64| solve_times[((solve_times.len() - 1) as f64 * q).round() as usize];
        metrics.solve_min = solve_times[0];
        metrics.solve_median = at(0.5);
        metrics.solve_p99 = at(0.99);
        metrics.solve_max = *solve_times.last().unwrap();
    }
    metrics.success = metrics.error.is_none()
        && settled_since.is_some_and(|t| t <= settle_deadline)
        && metrics.corner_lift <= 1e-3
        && metrics.corner_slip <= 1e-2;
    LoopResult { records, metrics }
}

/// CSV with the trajectory optimizer's columns plus the controller's time.
pub fn records_csv(records: &[Record]) -> String {
    use std::fmt::Write as _;
    let mut out = crate::trajopt::output::LEADING_COLUMNS.join(",") + ",solve_seconds\n";
    for r in records {
        let mut row: Vec<String> = vec![format!("{:.6}", r.t)];
        row.extend(r.state.iter().map(|v| format!("{v:.9e}")));
        if r.u.is_finite() {
            row.push(format!("{:.9e}", r.u));
            row.extend(r.forces.iter().map(|v| format!("{v:.9e}")));
        } else {
            row.extend(std::iter::repeat(String::new()).take(1 + N_FORCES));
        }
        row.push(if r.solve_seconds.is_finite() { format!("{:.3e}", r.solve_seconds) } else { String::new() });
        let _ = writeln!(out, "{}", row.join(","));
    }
    out
}

/// The runtime's exact-contact simulator as a [`Plant`].
pub struct SimPlant {
    pub sim: cube_runtime::sim::Simulator,
}

impl SimPlant {
    /// The cube simulator at `dt` with parameters `params` (may differ from
    /// the controller's).
    pub fn new(params: &Params, dt: f64) -> Result<Self, String> {
        let settings = cube_runtime::sim::SimSettings::default().dt(dt);
        let sim = cube_runtime::sim::Simulator::new(&crate::model::MODEL_INFO, &params.to_array(), settings).map_err(|e| e.to_string())?;
        Ok(SimPlant { sim })
    }
}

impl Plant for SimPlant {
    fn reset(&mut self, state: &[f64; NX]) -> Result<(), String> {
        self.sim.reset(state).map_err(|e| e.to_string())
    }

    fn step(&mut self, u: f64) -> Result<[f64; N_FORCES], String> {
        let info = self.sim.step(&[u]).map_err(|e| e.to_string())?;
        let mut f = [0.0; N_FORCES];
        f.copy_from_slice(info.contact_forces());
        Ok(f)
    }

    fn state(&self) -> [f64; NX] {
        let mut s = [0.0; NX];
        s.copy_from_slice(self.sim.state());
        s
    }

    fn dt(&self) -> f64 {
        self.sim.dt()
    }

    fn push(&mut self, impulse: &[f64; 4]) -> Result<(), String> {
        self.sim.apply_impulse(impulse).map_err(|e| e.to_string())
    }
}
