//! Run folders: `trajectory.csv`, `summary.json`, `problem.toml`, written
//! through [`RunFolder`] (checked before the solve, moved into place
//! atomically when complete), and reading a trajectory back as an initial
//! guess.

use std::fmt::Write as _;

use cube_runtime::run_folder::{Committed, RunFolder};

use serde::Serialize;

use super::{Residuals, SolveOutcome, StageReport, Trajectory, TrajoptConfig};
use crate::model::{FORCE_NAMES, NX, N_FORCES, N_SLACKS, SLACK_NAMES, STATE_NAMES};

pub const LEADING_COLUMNS: [&str; 18] = [
    "t", "x", "y", "theta", "alpha", "xd", "yd", "thetad", "alphad", "u", "lt_A", "ln_A", "lt_B", "ln_B", "lt_C", "ln_C", "lt_D", "ln_D",
];

/// The CSV: u, forces and slacks belong to the interval starting at a knot;
/// the last row leaves them empty.
pub fn trajectory_csv(traj: &Trajectory) -> String {
    debug_assert_eq!(&LEADING_COLUMNS[1..9], &STATE_NAMES[..]);
    debug_assert_eq!(&LEADING_COLUMNS[10..], &FORCE_NAMES[..]);
    let mut header: Vec<&str> = LEADING_COLUMNS.to_vec();
    let with_slacks = !traj.slacks.is_empty();
    if with_slacks {
        header.extend(SLACK_NAMES);
    }
    let mut out = header.join(",") + "\n";
    let n = traj.knots();
    for k in 0..=n {
        let mut row = vec![format!("{:.17e}", k as f64 * traj.h)];
        row.extend(traj.states[k].iter().map(|v| format!("{v:.17e}")));
        if k < n {
            row.push(format!("{:.17e}", traj.inputs[k]));
            row.extend(traj.forces[k].iter().map(|v| format!("{v:.17e}")));
            if with_slacks {
                row.extend(traj.slacks[k].iter().map(|v| format!("{v:.17e}")));
            }
        } else {
            let empty = 1 + N_FORCES + if with_slacks { N_SLACKS } else { 0 };
            row.extend(std::iter::repeat(String::new()).take(empty));
        }
        let _ = writeln!(out, "{}", row.join(","));
    }
    out
}

/// Parse a trajectory CSV (as written by [`trajectory_csv`]). Errors name the line.
pub fn parse_trajectory_csv(text: &str) -> Result<Trajectory, String> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or("empty trajectory file")?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.len() < LEADING_COLUMNS.len() || cols[..LEADING_COLUMNS.len()] != LEADING_COLUMNS {
        return Err(format!("line 1: header must start with {}", LEADING_COLUMNS.join(",")));
    }
    let slack_cols: Option<usize> = cols.iter().position(|c| *c == SLACK_NAMES[0]);
    let mut times = vec![];
    let mut states = vec![];
    let mut inputs = vec![];
    let mut forces = vec![];
    let mut slacks = vec![];
    let rows: Vec<(usize, &str)> = lines.collect();
    for (i, (lineno, line)) in rows.iter().enumerate() {
        let lineno = lineno + 1;
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(format!("line {lineno}: {} fields, the header has {}", fields.len(), cols.len()));
        }
        let num = |j: usize| -> Result<f64, String> {
            let v: f64 = fields[j].parse().map_err(|_| format!("line {lineno}: column {} = {:?} is not a number", cols[j], fields[j]))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("line {lineno}: column {} is not finite", cols[j]))
            }
        };
        times.push(num(0)?);
        let mut s = [0.0; NX];
        for (k, v) in s.iter_mut().enumerate() {
            *v = num(1 + k)?;
        }
        states.push(s);
        let last = i + 1 == rows.len();
        if !last {
            inputs.push(num(9)?);
            let mut f = [0.0; N_FORCES];
            for (k, v) in f.iter_mut().enumerate() {
                *v = num(10 + k)?;
            }
            forces.push(f);
            if let Some(c0) = slack_cols {
                let mut sl = [0.0; N_SLACKS];
                for (k, v) in sl.iter_mut().enumerate() {
                    *v = num(c0 + k)?;
                }
                slacks.push(sl);
            }
        }
    }
    if states.len() < 2 {
        return Err("a trajectory needs at least two knots".into());
    }
    let n = states.len() - 1;
    let h = (times[n] - times[0]) / n as f64;
    if h.is_nan() || h <= 0.0 {
        return Err("time column must increase".into());
    }
    Ok(Trajectory { h, states, inputs, forces, slacks })
}

/// Resample a trajectory to `knots` intervals (linear interpolation), so a
/// solution at one N can seed another.
pub fn resample(traj: &Trajectory, knots: usize) -> Trajectory {
    let n = traj.knots();
    if n == knots {
        return traj.clone();
    }
    let at = |k: usize| -> (usize, f64) {
        let t = k as f64 * n as f64 / knots as f64;
        let i = (t.floor() as usize).min(n - 1);
        (i, t - i as f64)
    };
    let lerp = |a: &[f64], b: &[f64], f: f64| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x + f * (y - x)).collect() };
    let states = (0..=knots)
        .map(|k| {
            let (i, f) = at(k);
            lerp(&traj.states[i], &traj.states[i + 1], f).try_into().unwrap()
        })
        .collect();
    let pick = |k: usize| at(k).0.min(n - 1);
    Trajectory {
        h: traj.h * n as f64 / knots as f64,
        states,
        inputs: (0..knots).map(|k| traj.inputs[pick(k)]).collect(),
        forces: (0..knots).map(|k| traj.forces[pick(k)]).collect(),
        slacks: if traj.slacks.is_empty() { vec![] } else { (0..knots).map(|k| traj.slacks[pick(k)]).collect() },
    }
}

#[derive(Serialize)]
pub struct Summary<'a> {
    pub problem: String,
    pub preset: String,
    pub success: bool,
    pub status: String,
    pub stopping_rule: &'a str,
    /// The relaxation the returned point was solved at.
    pub eps: f64,
    /// The point is an earlier converged stage's (at eps <= eps_accept)
    /// because the stages after it failed.
    pub from_earlier_stage: bool,
    pub iterations: usize,
    pub solve_seconds: f64,
    pub ipopt_seconds: f64,
    pub eval_seconds: f64,
    pub objective: f64,
    pub effort: f64,
    pub knots: usize,
    pub h: f64,
    pub total_time: f64,
    pub peak_torque: f64,
    pub residuals: &'a Residuals,
    pub stages: &'a [StageReport],
}

pub fn summary<'a>(cfg: &TrajoptConfig, out: &'a SolveOutcome) -> Summary<'a> {
    let t = &out.trajectory;
    Summary {
        problem: format!("{:?}", cfg.problem),
        preset: format!("{:?}", cfg.preset),
        success: out.success,
        status: out.status.to_string(),
        stopping_rule: out.stopping_rule,
        eps: out.eps,
        from_earlier_stage: out.from_earlier_stage,
        iterations: out.iterations,
        solve_seconds: out.solve_seconds,
        ipopt_seconds: out.ipopt_seconds,
        eval_seconds: out.eval_seconds,
        objective: out.objective,
        effort: super::effort(t),
        knots: t.knots(),
        h: t.h,
        total_time: t.duration(),
        peak_torque: t.inputs.iter().fold(0.0f64, |m, u| m.max(u.abs())),
        residuals: &out.residuals,
        stages: &out.stages,
    }
}

/// Write `problem.toml`, `trajectory.csv` and `summary.json` into the
/// prepared run folder (see [`RunFolder`] for what happens to an existing
/// run there).
pub fn write_run(folder: RunFolder, cfg: &TrajoptConfig, out: &SolveOutcome) -> Result<Committed, String> {
    let json = serde_json::to_string_pretty(&summary(cfg, out)).map_err(|e| e.to_string())? + "\n";
    let (toml, csv) = (cfg.to_toml(), trajectory_csv(&out.trajectory));
    folder
        .commit("trajopt", out.success, &[("problem.toml", toml.as_bytes()), ("trajectory.csv", csv.as_bytes()), ("summary.json", json.as_bytes())])
        .map_err(|e| e.to_string())
}
