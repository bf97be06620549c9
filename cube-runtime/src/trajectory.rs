//! Trajectories of any model, and their one CSV form (`trajectory.csv`).
//!
//! The columns come from the model's manifest: `t`, the states, the inputs,
//! the contact forces, then (Coulomb friction only) the slacks. Inputs,
//! forces and slacks belong to the interval that starts at a row's knot,
//! so the last row leaves them empty. [`to_csv`] writes it and [`from_csv`]
//! reads it back (columns found by name, through [`CsvTable`] and
//! [`TrajectoryRows`], which the animation reads too); closed-loop
//! runs write the same columns plus their own (see
//! [`crate::control::closed_loop::records_csv`]).

use std::fmt::Write as _;

pub use crate::csv_table::CsvError;
use crate::csv_table::CsvTable;
use crate::model::ModelInfo;

/// A trajectory in the model's units: knots `0..=N`, intervals `0..N`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The time step shared by every interval.
    pub h: f64,
    /// `N + 1` states of `nx` values.
    pub states: Vec<Vec<f64>>,
    /// `N` inputs of `nu` values.
    pub inputs: Vec<Vec<f64>>,
    /// `N` contact forces of `n_forces` values, `(tangential, normal)` per contact.
    pub forces: Vec<Vec<f64>>,
    /// Maximal-dissipation slacks of `n_slacks` values per interval
    /// (Coulomb friction only; empty otherwise).
    pub slacks: Vec<Vec<f64>>,
}

impl Trajectory {
    /// Number of intervals N.
    pub fn knots(&self) -> usize {
        self.inputs.len()
    }

    pub fn duration(&self) -> f64 {
        self.h * self.knots() as f64
    }

    /// The time of knot `k`.
    pub fn time(&self, k: usize) -> f64 {
        k as f64 * self.h
    }

    /// `sum h |u|^2` over the intervals.
    pub fn effort(&self) -> f64 {
        self.inputs.iter().map(|u| self.h * u.iter().map(|v| v * v).sum::<f64>()).sum()
    }

    /// The largest `|u_i|` of input `i`.
    pub fn peak_input(&self, i: usize) -> f64 {
        self.inputs.iter().fold(0.0f64, |m, u| m.max(u[i].abs()))
    }

    /// The largest `|u|` of any input.
    pub fn peak_inputs(&self) -> f64 {
        self.inputs.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()))
    }

    /// Every block has the model's length and there are N + 1 states.
    pub fn check(&self, model: &ModelInfo) -> Result<(), String> {
        let d = model.dims;
        let n = self.knots();
        if self.states.len() != n + 1 || self.forces.len() != n {
            return Err(format!("{} states and {} force rows for {n} intervals", self.states.len(), self.forces.len()));
        }
        if !self.slacks.is_empty() && self.slacks.len() != n {
            return Err(format!("{} slack rows for {n} intervals", self.slacks.len()));
        }
        let bad = |what: &str, rows: &[Vec<f64>], len: usize| rows.iter().position(|r| r.len() != len).map(|k| format!("{what} {k} has {} values, the model {} has {len}", rows[k].len(), model.name));
        if let Some(e) = bad("state", &self.states, d.nx).or_else(|| bad("input", &self.inputs, d.nu)).or_else(|| bad("force row", &self.forces, d.n_forces)).or_else(|| bad("slack row", &self.slacks, d.n_slacks)) {
            return Err(e);
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            return Err(format!("the time step {} is not positive", self.h));
        }
        Ok(())
    }

    /// A trajectory of `knots` intervals (linear interpolation of the
    /// states, the interval values of the interval each new one starts in),
    /// so a solution at one N can seed another.
    pub fn resample(&self, knots: usize) -> Trajectory {
        let n = self.knots();
        if n == knots || n == 0 || knots == 0 {
            return self.clone();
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
                lerp(&self.states[i], &self.states[i + 1], f)
            })
            .collect();
        let pick = |k: usize| at(k).0.min(n - 1);
        let intervals = |rows: &[Vec<f64>]| -> Vec<Vec<f64>> {
            if rows.is_empty() {
                vec![]
            } else {
                (0..knots).map(|k| rows[pick(k)].clone()).collect()
            }
        };
        Trajectory {
            h: self.h * n as f64 / knots as f64,
            states,
            inputs: intervals(&self.inputs),
            forces: intervals(&self.forces),
            slacks: intervals(&self.slacks),
        }
    }
}

/// The columns of `model`'s `trajectory.csv`.
pub fn csv_columns(model: &ModelInfo, with_slacks: bool) -> Vec<&'static str> {
    let mut c = vec!["t"];
    c.extend(model.state_names);
    c.extend(model.input_names);
    c.extend(model.force_names);
    if with_slacks {
        c.extend(model.slack_names);
    }
    c
}

/// Numbers as the CSV writes them: every digit, so a written trajectory
/// reads back bit for bit.
fn exact(v: f64) -> String {
    format!("{v:.17e}")
}

/// The CSV of a trajectory of `model`.
pub fn to_csv(model: &ModelInfo, traj: &Trajectory) -> String {
    let with_slacks = !traj.slacks.is_empty();
    let mut out = csv_columns(model, with_slacks).join(",") + "\n";
    let n = traj.knots();
    let empty = model.dims.nu + model.dims.n_forces + if with_slacks { model.dims.n_slacks } else { 0 };
    for k in 0..=n {
        let mut row = vec![exact(traj.time(k))];
        row.extend(traj.states[k].iter().map(|&v| exact(v)));
        if k < n {
            row.extend(traj.inputs[k].iter().map(|&v| exact(v)));
            row.extend(traj.forces[k].iter().map(|&v| exact(v)));
            if with_slacks {
                row.extend(traj.slacks[k].iter().map(|&v| exact(v)));
            }
        } else {
            row.extend(std::iter::repeat_n(String::new(), empty));
        }
        let _ = writeln!(out, "{}", row.join(","));
    }
    out
}

/// A trajectory CSV of `model` row by row, as every reader of one takes it
/// before its own rules: `t` and the coordinates in every row, each other
/// group of columns (velocities, inputs, forces, slacks) given whole or left
/// empty in a row (`None`, also where the header lacks the group).
/// [`from_csv`] wants a transcription's knots of it, the animation only the
/// motion.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryRows {
    /// The 1-based line of the header.
    pub header_line: usize,
    /// The 1-based line of each row.
    pub lines: Vec<usize>,
    pub t: Vec<f64>,
    /// The first `nq` states.
    pub coordinates: Vec<Vec<f64>>,
    /// The other `nx - nq` states.
    pub velocities: Vec<Option<Vec<f64>>>,
    pub inputs: Vec<Option<Vec<f64>>>,
    pub forces: Vec<Option<Vec<f64>>>,
    pub slacks: Vec<Option<Vec<f64>>>,
}

impl TrajectoryRows {
    /// Reads `text` (see [`CsvTable`] for what the file may hold). Errors
    /// name the line: `t` or a coordinate missing, empty or not finite, a
    /// value that is not finite, a group given in part.
    pub fn read(model: &ModelInfo, text: &str) -> Result<Self, CsvError> {
        Self::from_table(model, &CsvTable::parse(text)?)
    }

    /// [`TrajectoryRows::read`] of a table already parsed (a caller that
    /// looks at the header first, to find the model).
    pub fn from_table(model: &ModelInfo, table: &CsvTable) -> Result<Self, CsvError> {
        let mut required = vec!["t"];
        required.extend(model.coordinate_names);
        let required = table.require(&required)?;
        let optional = |names: &[&'static str]| -> Vec<(&'static str, Option<usize>)> { names.iter().map(|n| (*n, table.index(n))).collect() };
        let velocity_names = &model.state_names[model.coordinate_names.len()..];
        let groups = [
            (optional(velocity_names), "velocities"),
            (optional(model.input_names), "inputs"),
            (optional(model.force_names), "contact forces"),
            (optional(model.slack_names), "friction slacks"),
        ];
        let rows = table.rows();
        let mut out = TrajectoryRows {
            header_line: table.header_line,
            lines: table.row_lines.clone(),
            t: Vec::with_capacity(rows),
            coordinates: Vec::with_capacity(rows),
            velocities: Vec::with_capacity(rows),
            inputs: Vec::with_capacity(rows),
            forces: Vec::with_capacity(rows),
            slacks: Vec::with_capacity(rows),
        };
        for (row, &line) in table.row_lines.iter().enumerate() {
            let finite = |i: usize| -> Result<Option<f64>, CsvError> {
                match table.values[i][row] {
                    Some(v) if !v.is_finite() => Err(CsvError::at(line, format!("column {:?} is not finite ({v})", table.columns[i]))),
                    v => Ok(v),
                }
            };
            let mut q = Vec::with_capacity(required.len());
            for &i in &required {
                q.push(finite(i)?.ok_or_else(|| CsvError::at(line, format!("column {:?} is empty", table.columns[i])))?);
            }
            let group = |(cols, what): &(Vec<(&'static str, Option<usize>)>, &str)| -> Result<Option<Vec<f64>>, CsvError> {
                let mut values = vec![];
                let mut missing = vec![];
                for (name, idx) in cols {
                    match idx.map(finite).transpose()?.flatten() {
                        Some(v) => values.push(v),
                        None => missing.push(*name),
                    }
                }
                match missing.len() {
                    0 => Ok(Some(values)),
                    k if k == cols.len() => Ok(None),
                    _ => Err(CsvError::at(line, format!("some {what} are given but {} missing", missing.join(", ")))),
                }
            };
            let [v, u, f, s] = &groups;
            let (v, u, f, s) = (group(v)?, group(u)?, group(f)?, group(s)?);
            out.t.push(q[0]);
            q.remove(0);
            out.coordinates.push(q);
            out.velocities.push(v);
            out.inputs.push(u);
            out.forces.push(f);
            out.slacks.push(s);
        }
        Ok(out)
    }
}

/// Read a trajectory of `model` (as [`to_csv`] writes it; columns in any
/// order, extra columns ignored), through [`TrajectoryRows`]. Every row
/// gives the whole state, every row but the last (whose interval values are
/// not read) its inputs and forces, and its slacks when the header has them.
/// Errors name the line and the column: a missing or non-finite value,
/// slack columns given only in part, or time stamps that are not the
/// uniform grid `t_0 + k h` of a transcription.
pub fn from_csv(model: &ModelInfo, text: &str) -> Result<Trajectory, CsvError> {
    let table = CsvTable::parse(text)?;
    let d = model.dims;
    table.require(&["t"])?;
    table.require(model.state_names)?;
    table.require(model.input_names)?;
    table.require(model.force_names)?;
    let slack_found: Vec<Option<usize>> = model.slack_names.iter().map(|n| table.index(n)).collect();
    let with_slacks = match slack_found.iter().filter(|s| s.is_some()).count() {
        0 => false,
        k if k == d.n_slacks => true,
        _ => {
            let missing: Vec<&str> = model.slack_names.iter().zip(&slack_found).filter(|(_, f)| f.is_none()).map(|(n, _)| *n).collect();
            return Err(CsvError::at(
                table.header_line,
                format!("the header has some friction slack columns but not {} (give all {} or none)", missing.join(", "), d.n_slacks),
            ));
        }
    };
    let rows = table.rows();
    if rows < 2 {
        return Err(CsvError::whole("a trajectory needs at least two rows (knots)"));
    }
    let mut r = TrajectoryRows::from_table(model, &table)?;
    let n = rows - 1;
    let mut traj = Trajectory { h: 0.0, states: Vec::with_capacity(rows), inputs: vec![], forces: vec![], slacks: vec![] };
    let given = |group: &mut Vec<Option<Vec<f64>>>, row: usize, names: &[&str]| -> Result<Vec<f64>, CsvError> {
        group[row].take().ok_or_else(|| CsvError::at(table.row_lines[row], format!("the column(s) {} are empty", names.join(", "))))
    };
    for row in 0..rows {
        let mut x = std::mem::take(&mut r.coordinates[row]);
        x.extend(given(&mut r.velocities, row, &model.state_names[model.coordinate_names.len()..])?);
        traj.states.push(x);
        if row < n {
            traj.inputs.push(given(&mut r.inputs, row, model.input_names)?);
            traj.forces.push(given(&mut r.forces, row, model.force_names)?);
            if with_slacks {
                traj.slacks.push(given(&mut r.slacks, row, model.slack_names)?);
            }
        }
    }
    let times = &r.t;
    let h = (times[n] - times[0]) / n as f64;
    if !(h.is_finite() && h > 0.0) {
        return Err(CsvError::at(table.row_lines[n], format!("the time column must increase (first {}, last {})", times[0], times[n])));
    }
    let tolerance = 1e-6 * h;
    for (k, &t) in times.iter().enumerate() {
        let expected = times[0] + k as f64 * h;
        if (t - expected).abs() > tolerance {
            return Err(CsvError::at(
                table.row_lines[k],
                format!(
                    "t = {} is not on the uniform grid of this trajectory (expected {}, step h = {}); the knots of a transcription are equally spaced",
                    crate::fmt_number(t),
                    crate::fmt_number(expected),
                    crate::fmt_number(h)
                ),
            ));
        }
    }
    traj.h = h;
    Ok(traj)
}
