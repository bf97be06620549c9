//! Closed-loop runs as the CLI and the tests use them: balance from an
//! offset, swing-up from lying flat, the robustness sweep.

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_4;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::closed_loop::{run, run_with_progress, LoopResult, LoopSettings, Push, SimPlant};
use super::swingup::{SwingUpMpc, SwingUpSettings};
use super::{on_corner_a, BalanceMpc, BalanceSettings, Controller, Lqr, PdBaseline};
use crate::model::{Params, NX};
use crate::trajopt::{self, Trajectory};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Linear MPC with the pivot's friction cone (Clarabel).
    Mpc,
    /// The same model and weights, unconstrained, saturated.
    Lqr,
    /// The paper's PD + QP (Kp 50, Kd 10).
    Pd,
}

/// Everything a closed-loop run can be told (TOML or flags).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    pub controller: ControllerKind,
    /// Initial offset from the upright (balance), rad.
    pub offset: f64,
    pub duration: f64,
    pub horizon: usize,
    pub dt: f64,
    pub sim_dt: f64,
    pub u_max: f64,
    pub q_angle: f64,
    pub q_rate: f64,
    pub q_wheel_rate: f64,
    pub r_torque: f64,
    pub friction_margin: f64,
    pub formulation: super::Formulation,
    /// Wall-clock limit of one QP solve, s.
    pub qp_time_limit: f64,
    /// Parameters of the simulated plant (defaults: the model's).
    pub plant_params: BTreeMap<String, f64>,
    /// Parameters the controller believes.
    pub model_params: BTreeMap<String, f64>,
    pub pushes: Vec<Push>,
    pub torque_noise_std: f64,
    pub angle_noise_std: f64,
    pub rate_noise_std: f64,
    pub seed: u64,
}

impl Default for MpcConfig {
    fn default() -> Self {
        let b = BalanceSettings::default();
        MpcConfig {
            controller: ControllerKind::Mpc,
            offset: 0.1,
            duration: 6.0,
            horizon: b.horizon,
            dt: b.dt,
            sim_dt: 1e-3,
            u_max: b.u_max,
            q_angle: b.q_angle,
            q_rate: b.q_rate,
            q_wheel_rate: b.q_wheel_rate,
            r_torque: b.r_torque,
            friction_margin: b.friction_margin,
            formulation: b.formulation,
            qp_time_limit: b.qp_time_limit,
            plant_params: BTreeMap::new(),
            model_params: BTreeMap::new(),
            pushes: vec![],
            torque_noise_std: 0.0,
            angle_noise_std: 0.0,
            rate_noise_std: 0.0,
            seed: 0,
        }
    }
}

fn params(overrides: &BTreeMap<String, f64>, field: &str) -> Result<Params, String> {
    let mut p = Params::default();
    for (k, &v) in overrides {
        p.set(k, v).map_err(|e| format!("invalid `{field}.{k}`: {e}"))?;
    }
    Ok(p)
}

fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), String> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(format!("invalid `{field}`: {v} is outside the allowed range [{lo}, {hi}]"))
    }
}

impl MpcConfig {
    pub fn validate(&self) -> Result<(), String> {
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
        for (name, v) in [("q_angle", self.q_angle), ("q_rate", self.q_rate), ("q_wheel_rate", self.q_wheel_rate)] {
            check(name, v, 0.0, 1e9)?;
        }
        check("r_torque", self.r_torque, 1e-9, 1e9)?;
        check("friction_margin", self.friction_margin, 0.0, 1.0)?;
        check("qp_time_limit", self.qp_time_limit, 1e-4, 10.0)?;
        check("torque_noise_std", self.torque_noise_std, 0.0, 100.0)?;
        check("angle_noise_std", self.angle_noise_std, 0.0, 1.0)?;
        check("rate_noise_std", self.rate_noise_std, 0.0, 10.0)?;
        if self.seed > i64::MAX as u64 {
            // TOML integers are 64-bit signed: a larger seed could not be written back.
            return Err(format!("invalid `seed`: {} is outside the allowed range [0, {}]", self.seed, i64::MAX));
        }
        params(&self.plant_params, "plant_params")?;
        params(&self.model_params, "model_params")?;
        for (k, p) in self.pushes.iter().enumerate() {
            check(&format!("pushes[{k}].time"), p.time, 0.0, 1e6)?;
            if p.impulse.iter().any(|v| !v.is_finite()) {
                return Err(format!("invalid `pushes[{k}].impulse`: not finite"));
            }
        }
        Ok(())
    }

    pub fn balance_settings(&self) -> BalanceSettings {
        BalanceSettings {
            horizon: self.horizon,
            dt: self.dt,
            u_max: self.u_max,
            q_angle: self.q_angle,
            q_rate: self.q_rate,
            q_wheel_rate: self.q_wheel_rate,
            r_torque: self.r_torque,
            friction_margin: self.friction_margin,
            formulation: self.formulation,
            qp_time_limit: self.qp_time_limit,
            ..BalanceSettings::default()
        }
    }

    fn loop_settings(&self) -> LoopSettings {
        let mut noise = [0.0; NX];
        noise[2] = self.angle_noise_std;
        noise[3] = self.angle_noise_std;
        noise[6] = self.rate_noise_std;
        noise[7] = self.rate_noise_std;
        LoopSettings {
            duration: self.duration,
            torque_noise_std: self.torque_noise_std,
            state_noise_std: noise,
            pushes: self.pushes.clone(),
            seed: self.seed,
            record_every: 10,
        }
    }

    fn controller(&self, model: &Params) -> Result<Box<dyn Controller>, String> {
        Ok(match self.controller {
            ControllerKind::Mpc => Box::new(BalanceMpc::new(model, self.balance_settings())?),
            ControllerKind::Lqr => Box::new(Lqr::new(model, self.balance_settings())?),
            ControllerKind::Pd => Box::new(PdBaseline { u_max: self.u_max, dt: self.dt, ..PdBaseline::default() }),
        })
    }
}

/// Balance from `theta = pi/4 + offset` at rest, corner A on the ground;
/// success as in FORMULATION.md (settled within 5 s).
pub fn balance(cfg: &MpcConfig) -> Result<LoopResult, String> {
    balance_with_progress(cfg, &mut |_, _| {})
}

/// [`balance`] with a progress report (simulated time, duration).
pub fn balance_with_progress(cfg: &MpcConfig, progress: &mut dyn FnMut(f64, f64)) -> Result<LoopResult, String> {
    cfg.validate()?;
    let plant_p = params(&cfg.plant_params, "plant_params")?;
    let model_p = params(&cfg.model_params, "model_params")?;
    let mut plant = SimPlant::new(&plant_p, cfg.sim_dt)?;
    let mut controller = cfg.controller(&model_p)?;
    let x0 = on_corner_a(&plant_p, FRAC_PI_4 + cfg.offset);
    Ok(run_with_progress(&mut plant, controller.as_mut(), &plant_p, &x0, &cfg.loop_settings(), 5.0, progress))
}

/// The reference the MPC swing-up tracks: a strict swing-up under |u| <= 8
/// (margin to the MPC's 10), minimum effort in T in [3, 8] s, planned with
/// mu = 0.07 so it stays inside the real cone (0.1) with margin.
pub fn swing_up_reference(model: &Params) -> Result<Trajectory, String> {
    let cfg = swing_up_reference_config(model)?;
    let mut t = trajopt::Transcription::build(&cfg).map_err(|e| e.to_string())?;
    let out = trajopt::solve(&mut t, None, None);
    if !out.success {
        return Err(format!("the swing-up reference did not converge: {} {:?}", out.status, out.residuals));
    }
    Ok(out.trajectory)
}

/// The settings of [`swing_up_reference`].
pub fn swing_up_reference_config(model: &Params) -> Result<trajopt::TrajoptConfig, String> {
    let mut raw = trajopt::RawConfig {
        problem: Some(trajopt::ProblemKind::SwingUp),
        objective: Some(trajopt::Objective::Effort),
        u_max: Some(8.0),
        t_min: Some(3.0),
        t_max: Some(8.0),
        t_guess: Some(4.0),
        knots: Some(100),
        ..trajopt::RawConfig::default()
    };
    for name in crate::model::Params::NAMES {
        raw.params.insert(name.to_string(), model.get(name).unwrap());
    }
    raw.params.insert("mu".into(), 0.7 * model.mu);
    raw.resolve().map_err(|e| e.to_string())
}

/// MPC swing-up from lying flat on face AB; success: the balance criteria
/// hold from some time within 10 s on, corner A never slides by 1e-2.
pub fn swing_up(cfg: &MpcConfig, reference: &Trajectory) -> Result<(LoopResult, Option<f64>), String> {
    swing_up_with_progress(cfg, reference, &mut |_, _| {})
}

/// [`swing_up`] with a progress report (simulated time, duration).
pub fn swing_up_with_progress(cfg: &MpcConfig, reference: &Trajectory, progress: &mut dyn FnMut(f64, f64)) -> Result<(LoopResult, Option<f64>), String> {
    cfg.validate()?;
    let plant_p = params(&cfg.plant_params, "plant_params")?;
    let model_p = params(&cfg.model_params, "model_params")?;
    let mut plant = SimPlant::new(&plant_p, cfg.sim_dt)?;
    let settings = SwingUpSettings { horizon: cfg.horizon, dt: cfg.dt, u_max: cfg.u_max, ..SwingUpSettings::default() };
    let mut controller = SwingUpMpc::new(&model_p, reference, settings, cfg.balance_settings())?;
    let x0 = reference.states[0];
    let mut loop_settings = cfg.loop_settings();
    loop_settings.duration = cfg.duration.max(12.0);
    let r = run_with_progress(&mut plant, &mut controller, &plant_p, &x0, &loop_settings, 10.0, progress);
    Ok((r, controller.handover_time))
}

/// One row of the robustness sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub category: String,
    pub case: String,
    pub controller: ControllerKind,
    pub success: bool,
    pub settle_time: Option<f64>,
    pub corner_slip: f64,
    pub max_abs_u: f64,
}

/// Offsets, model mismatch (each parameter +-20 % in the plant), pushes,
/// and noise; every case for every controller.
pub fn sweep(controllers: &[ControllerKind], progress: &mut dyn FnMut(usize, usize)) -> Result<Vec<SweepRow>, String> {
    let mut cases: Vec<(String, String, MpcConfig)> = vec![];
    for k in -6..=6 {
        let d = k as f64 * 0.05;
        cases.push(("offset".into(), format!("{d:+.2}"), MpcConfig { offset: d, ..MpcConfig::default() }));
    }
    for name in ["m_c", "m_w", "I_c", "I_w", "b_c", "b_w", "mu"] {
        for f in [0.8, 1.2] {
            for d in [-0.2, 0.2] {
                let mut c = MpcConfig { offset: d, ..MpcConfig::default() };
                c.plant_params.insert(name.into(), Params::default().get(name).unwrap() * f);
                cases.push(("mismatch".into(), format!("{name} x{f} at {d:+.1}"), c));
            }
        }
    }
    // Horizontal pushes at the centre, 0.1 s long: 0.5 N and 1.5 N (about
    // 1.96 N would need more friction than the pivot has, whatever the torque).
    for px in [-0.15, -0.05, 0.05, 0.15] {
        let c = MpcConfig { offset: 0.0, pushes: vec![Push { time: 0.5, impulse: [px, 0.0, 0.0, 0.0], duration: 0.1 }], ..MpcConfig::default() };
        cases.push(("push".into(), format!("x impulse {px:+.2} N s over 0.1 s at 0.5 s"), c));
    }
    for (seed, d) in [(1, 0.1), (2, -0.1), (3, 0.2), (4, -0.2)] {
        let c = MpcConfig { offset: d, torque_noise_std: 0.2, angle_noise_std: 1e-3, rate_noise_std: 1e-2, seed, ..MpcConfig::default() };
        cases.push(("noise".into(), format!("noise seed {seed} at {d:+.1}"), c));
    }
    let total = cases.len() * controllers.len();
    let mut rows = vec![];
    for (category, case, cfg) in &cases {
        for &ck in controllers {
            let cfg = MpcConfig { controller: ck, ..cfg.clone() };
            let r = balance(&cfg)?;
            rows.push(SweepRow {
                category: category.clone(),
                case: case.clone(),
                controller: ck,
                success: r.metrics.success,
                settle_time: r.metrics.settle_time,
                corner_slip: r.metrics.corner_slip,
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
    let mut out = String::from("category,case,controller,success,settle_time,corner_slip,max_abs_u\n");
    for r in rows {
        let _ = writeln!(
            out,
            "{},\"{}\",{:?},{},{},{:.3e},{:.3}",
            r.category,
            r.case,
            r.controller,
            r.success,
            r.settle_time.map_or(String::new(), |t| format!("{t:.3}")),
            r.corner_slip,
            r.max_abs_u
        );
    }
    out
}

/// Long closed-loop balance with a push every `push_every` seconds
/// (alternating sides, 0.05-0.1 N s over 0.1 s): the soak of the
/// reliability checks. Returns the loop result and the resident memory
/// (KiB) before and after, where the platform tells it.
pub fn soak(duration: f64, push_every: f64, seed: u64) -> Result<(LoopResult, Option<(u64, u64)>), String> {
    let p = Params::default();
    let mut rng = cube_runtime::rng::SplitMix64::new(seed);
    let n = (duration / push_every).floor() as usize;
    let pushes = (1..=n)
        .map(|k| {
            let side = if k % 2 == 0 { 1.0 } else { -1.0 };
            Push { time: push_every * k as f64, impulse: [side * rng.uniform(0.05, 0.1), 0.0, 0.0, 0.0], duration: 0.1 }
        })
        .collect();
    let mut plant = SimPlant::new(&p, 1e-3)?;
    let mut mpc = BalanceMpc::new(&p, BalanceSettings::default())?;
    let x0 = on_corner_a(&p, FRAC_PI_4 + 0.05);
    let settings = LoopSettings { duration, pushes, record_every: 1000, seed, ..LoopSettings::default() };
    let before = resident_kib();
    let r = run(&mut plant, &mut mpc, &p, &x0, &settings, duration);
    let after = resident_kib();
    Ok((r, before.zip(after)))
}

/// Resident set size of this process in KiB (Linux), for memory checks.
pub fn resident_kib() -> Option<u64> {
    let statm = std::fs::read_to_string("/proc/self/statm").ok()?;
    let pages: u64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    Some(pages * 4)
}
