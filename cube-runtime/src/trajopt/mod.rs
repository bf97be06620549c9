//! Contact-implicit trajectory optimization of any generated model
//! (FORMULATION.md, sections 2 and 3): the direct transcription, driven by
//! the model's dimensions and a [`Problem`]'s boundary conditions, its
//! residuals recomputed from the model, and the eps continuation.
//!
//! ```text
//! settings (TOML / flags) --RawConfig::resolve--> TrajoptConfig
//! Problem::spec(params, config) -------------> ProblemSpec (boundary values, pins, bounds)
//! Transcription::build(params, config, spec) -> the NLP (NlpBuilder, exact sparse derivatives)
//! solve(&mut transcription, ...) ------------> SolveOutcome (coarse mesh, continuation, fallbacks, residuals, success)
//! ```

pub mod config;
pub mod continuation;
pub mod guess;
pub mod problem;
pub mod residuals;
pub mod strategy;

use crate::ipopt::WarmStart;
use crate::model::ModelInfo;
use crate::nlp::{Arg, BuildError, ConstraintRows, Nlp, NlpBuilder, VarBlock};
use crate::params::ParamValues;
use crate::trajectory::Trajectory;

pub use config::{ConfigError, FeasibilityStop, Friction, Integrator, MuOracle, Objective, Preset, ProblemDefaults, RawConfig, Strategy, TrajoptConfig};
pub use continuation::{Progress, ProgressFn, SolveOutcome, StageAttempt, StageFaults, StageReport, ACCEPT_TOL};
pub use strategy::{configured_guess, solve};
pub use guess::{naive_guess, perturb};
pub use problem::{Pin, Problem, ProblemError, ProblemSpec, SolutionReport, StateBound, TargetCost};
pub use residuals::Residuals;

/// Where every knot's and interval's variables sit in the decision vector.
#[derive(Clone, Debug)]
pub struct Layout {
    pub knots: usize,
    pub nq: usize,
    pub s: Vec<VarBlock>,
    pub u: Vec<VarBlock>,
    pub lam: Vec<VarBlock>,
    pub slack: Vec<VarBlock>,
    pub h: usize,
}

impl Layout {
    /// The variables of the coordinates at knot `n`.
    pub fn q(&self, n: usize) -> Vec<usize> {
        (self.s[n].start..self.s[n].start + self.nq).collect()
    }

    fn trajectory(&self, x: &[f64]) -> Trajectory {
        let n = self.knots;
        Trajectory {
            h: x[self.h],
            states: (0..=n).map(|k| x[self.s[k].range()].to_vec()).collect(),
            inputs: (0..n).map(|k| x[self.u[k].range()].to_vec()).collect(),
            forces: (0..n).map(|k| x[self.lam[k].range()].to_vec()).collect(),
            slacks: self.slack.iter().map(|b| x[b.range()].to_vec()).collect(),
        }
    }

    /// Write `traj` into `x`; blocks `traj` lacks (e.g. slacks of a cone
    /// solution used for Coulomb friction) are zero.
    fn write(&self, traj: &Trajectory, x: &mut [f64]) {
        x[self.h] = traj.h;
        for (k, s) in traj.states.iter().enumerate().take(self.knots + 1) {
            x[self.s[k].range()].copy_from_slice(s);
        }
        for k in 0..self.knots.min(traj.knots()) {
            x[self.u[k].range()].copy_from_slice(&traj.inputs[k]);
            x[self.lam[k].range()].copy_from_slice(&traj.forces[k]);
        }
        for (k, b) in self.slack.iter().enumerate() {
            match traj.slacks.get(k) {
                Some(s) => x[b.range()].copy_from_slice(s),
                None => x[b.range()].fill(0.0),
            }
        }
    }
}

/// What a solve of `knots` intervals needs, in bytes, before anything is
/// allocated: Ipopt's and MUMPS's memory grows with the KKT system, about
/// 1.45 kB per variable and constraint row of an interval (measured as the
/// peak resident size of the cube's cone roll: 153 MB at N = 2000, 528 MB
/// at N = 8000, 43 of them per interval), plus 30 MB of the process.
pub fn memory_estimate(model: &ModelInfo, knots: usize, friction: Friction) -> f64 {
    let d = model.dims;
    let nc = d.n_contacts;
    let (vars, rows) = match friction {
        Friction::Cone => (d.nx + d.nu + d.n_forces, d.nx + 2 * nc + 2 * nc + 2),
        Friction::Coulomb => (d.nx + d.nu + d.n_forces + d.n_slacks, d.nx + 2 * nc + 7 * nc + 2),
    };
    30e6 + 1.45e3 * (vars + rows) as f64 * knots as f64
}

/// The memory a solve may use: `INERTIA_CUBE_MEMORY_BYTES` when set (a cap
/// for shared machines, and for tests), else the kernel's MemAvailable;
/// `None` where neither is known.
pub fn available_memory() -> Option<f64> {
    if let Some(v) = std::env::var("INERTIA_CUBE_MEMORY_BYTES").ok().and_then(|v| v.trim().parse::<f64>().ok()) {
        return Some(v);
    }
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// The NLP of one problem, with the rows an eps continuation moves.
pub struct Transcription {
    pub config: TrajoptConfig,
    pub params: ParamValues,
    pub spec: ProblemSpec,
    pub layout: Layout,
    pub nlp: Nlp,
    /// Rows bounded above by eps (complementarity products).
    complementarity_rows: Vec<usize>,
    /// The rows of each interval, in the same order for every interval
    /// (the dynamics' defect first): what mesh refinement maps the
    /// multipliers by.
    interval_rows: Vec<Vec<usize>>,
    periodic_rows: Vec<usize>,
    /// The next solve starts on the configured coarse mesh: true from the
    /// build when `coarse_knots` is set, false once
    /// [`set_guess`](Self::set_guess) gives a guess of its own.
    coarse_start: bool,
    /// The guess is still the one it was built with (no
    /// [`set_guess`](Self::set_guess) since): what mesh refinement may
    /// replace by a coarser mesh's solution.
    fresh: bool,
    /// Stages to fail on purpose (tests of the retry, the inserted
    /// relaxations and the fallbacks); none in normal use.
    pub stage_faults: Option<StageFaults>,
    /// The problem it was built for ([`Transcription::for_problem`]): what
    /// the strategy's coarse mesh and shorter guess are built from.
    problem: Option<&'static dyn Problem>,
}

impl Transcription {
    pub fn model(&self) -> &'static ModelInfo {
        self.params.model()
    }

    /// The transcription of FORMULATION.md section 2 for `spec`: per knot
    /// the state, per interval the inputs, the contact forces (and the
    /// Coulomb slacks), one shared time step; dynamics defects, contact
    /// gaps with relaxed complementarity and the friction model on every
    /// interval, then the pins and the periodicity rows. The guess is the
    /// naive one until [`set_guess`](Self::set_guess).
    pub fn build(params: &ParamValues, config: &TrajoptConfig, spec: ProblemSpec, guess: &Trajectory) -> Result<Self, BuildError> {
        let model = params.model();
        let d = model.dims;
        let (nq, nx, nc) = (d.nq, d.nx, d.n_contacts);
        let n = config.knots;
        spec.check(model, n).map_err(|e| BuildError::BadProblem(e))?;
        // Refused before allocating: a problem that cannot fit would
        // otherwise swap or be killed inside MUMPS's analysis.
        if let Some(available) = available_memory() {
            let estimate = memory_estimate(model, n, config.friction);
            if estimate > 0.9 * available {
                return Err(BuildError::TooLarge { knots: n, estimate_bytes: estimate, available_bytes: available });
            }
        }
        let p = params.as_slice().to_vec();
        let mut b = NlpBuilder::new(model);
        let s: Vec<VarBlock> = (0..=n).map(|_| b.add_variables(nx)).collect();
        let mut u = vec![];
        let mut lam = vec![];
        let mut slack = vec![];
        for _ in 0..n {
            u.push(b.add_variables(d.nu));
            lam.push(b.add_variables(d.n_forces));
            if config.friction == Friction::Coulomb {
                slack.push(b.add_variables(d.n_slacks));
            }
        }
        let h = b.add_variables(1).start;
        let layout = Layout { knots: n, nq, s, u, lam, slack, h };

        // Variable bounds.
        b.set_bounds(h, config.t_min / n as f64, config.t_max / n as f64);
        for k in 0..n {
            for (i, &(lo, hi)) in spec.input_bounds.iter().enumerate() {
                b.set_bounds(layout.u[k].index(i), lo, hi);
            }
            for c in 0..nc {
                b.set_bounds(layout.lam[k].index(2 * c), -config.f_max, config.f_max);
                b.set_bounds(layout.lam[k].index(2 * c + 1), 0.0, config.f_max);
            }
            for &i in layout.slack.get(k).map(|s| s.indices()).unwrap_or_default().iter() {
                b.set_bounds(i, 0.0, f64::INFINITY);
            }
        }
        for i in 0..nx {
            if let Some(v) = spec.start[i] {
                b.fix(layout.s[0].index(i), v);
            }
            if let Some(v) = spec.end[i] {
                b.fix(layout.s[n].index(i), v);
            }
        }
        for bound in &spec.state_bounds {
            for k in 0..=n {
                let i = layout.s[k].index(bound.state);
                let (lo, hi) = b.bounds(i);
                b.set_bounds(i, lo.max(bound.lower), hi.min(bound.upper));
            }
        }

        // Dynamics, contact and friction of every interval.
        let defect = match config.integrator {
            Integrator::SemiImplicitEuler => "defect_sie",
            Integrator::ExplicitEuler => "defect_ee",
        };
        let inf = f64::INFINITY;
        let eps = config.eps_schedule()[0];
        let mut complementarity_rows = vec![];
        let push_rows = |rows: &ConstraintRows, range: std::ops::Range<usize>, out: &mut Vec<usize>| {
            out.extend(range.filter_map(|k| rows.rows[k]));
        };
        // A brake only opposes its joint's rate; released brakes (fixed at
        // 0) leave the NLP exactly as for a model without them.
        let braking = model.brakes.iter().any(|br| spec.input_bounds[br.input] != (0.0, 0.0));
        let mut interval_rows = Vec::with_capacity(n);
        let some_rows = |rows: &ConstraintRows, out: &mut Vec<usize>| out.extend(rows.rows.iter().flatten());
        for k in 0..n {
            let mut rows_k = vec![];
            let sv = Arg::from(layout.s[k]);
            let sn = Arg::from(layout.s[k + 1]);
            let dt = config.defect_tol;
            let rows = b.add_constraint(
                defect,
                vec![sv, layout.u[k].into(), layout.lam[k].into(), Arg::Vars(vec![h]), sn, Arg::Const(p.clone())],
                &vec![-dt; nx],
                &vec![dt; nx],
            )?;
            some_rows(&rows, &mut rows_k);
            if braking {
                let nb = model.brakes.len();
                let rows = b.add_constraint("brake_power", vec![layout.s[k + 1].into(), layout.u[k].into(), Arg::Const(p.clone())], &vec![-inf; nb], &vec![0.0; nb])?;
                some_rows(&rows, &mut rows_k);
            }
            let mut lo = vec![-config.pen_max; nc];
            lo.extend(vec![-inf; nc]);
            let mut hi = vec![inf; nc];
            hi.extend(vec![eps; nc]);
            let rows = b.add_constraint("contact_normal", vec![Arg::Vars(layout.q(k + 1)), layout.lam[k].into(), Arg::Const(p.clone())], &lo, &hi)?;
            push_rows(&rows, nc..2 * nc, &mut complementarity_rows);
            some_rows(&rows, &mut rows_k);
            match config.friction {
                Friction::Cone => {
                    let rows = b.add_constraint("friction_cone", vec![layout.lam[k].into(), Arg::Const(p.clone())], &vec![0.0; 2 * nc], &vec![inf; 2 * nc])?;
                    some_rows(&rows, &mut rows_k);
                }
                Friction::Coulomb => {
                    let mut lo = vec![0.0; 4 * nc];
                    lo.extend(vec![-inf; 3 * nc]);
                    let mut hi = vec![0.0; nc];
                    hi.extend(vec![inf; 3 * nc]);
                    hi.extend(vec![eps; 3 * nc]);
                    let rows = b.add_constraint(
                        "coulomb",
                        vec![
                            Arg::Vars(layout.q(k)),
                            Arg::Vars(layout.q(k + 1)),
                            layout.lam[k].into(),
                            layout.slack[k].into(),
                            Arg::Vars(vec![h]),
                            Arg::Const(p.clone()),
                        ],
                        &lo,
                        &hi,
                    )?;
                    push_rows(&rows, 4 * nc..7 * nc, &mut complementarity_rows);
                    some_rows(&rows, &mut rows_k);
                }
            }
            interval_rows.push(rows_k);
        }
        // Pinned contacts, both coordinates, where they are at the pin's first knot.
        for pin in &spec.pins {
            let mut lo = vec![-inf; 2 * nc];
            let mut hi = vec![inf; 2 * nc];
            for r in [2 * pin.contact, 2 * pin.contact + 1] {
                lo[r] = 0.0;
                hi[r] = 0.0;
            }
            for k in pin.from + 1..=pin.to {
                b.add_constraint("contact_pin", vec![Arg::Vars(layout.q(k)), Arg::Vars(layout.q(pin.from)), Arg::Const(p.clone())], &lo, &hi)?;
            }
        }
        let mut periodic_rows = vec![];
        for &i in &spec.periodic {
            periodic_rows.push(b.add_linear_constraint(vec![(layout.s[n].index(i), 1.0), (layout.s[0].index(i), -1.0)], 0.0, 0.0)?);
        }

        // Objective.
        let effort = |b: &mut NlpBuilder, weight: f64| -> Result<(), BuildError> {
            for k in 0..n {
                b.add_cost("effort", vec![layout.u[k].into(), Arg::Vars(vec![h])], weight)?;
            }
            Ok(())
        };
        match config.objective {
            Objective::None => {
                if config.feasibility_stop == FeasibilityStop::Regularize {
                    effort(&mut b, 1e-6)?;
                }
            }
            Objective::Effort => effort(&mut b, 1.0)?,
            Objective::Time => b.add_linear_cost(h, n as f64),
            Objective::Speed => b.add_cost("inverse_duration", vec![Arg::Vars(vec![h]), Arg::Const(vec![n as f64])], -1.0)?,
        }
        if let Some(tc) = &spec.target {
            for k in 1..=n {
                let w = if k == n { &tc.terminal_weights } else { &tc.stage_weights };
                b.add_cost("state_cost", vec![layout.s[k].into(), Arg::Const(tc.state.clone()), Arg::Const(w.clone())], 1.0)?;
            }
            if tc.input_weight > 0.0 {
                effort(&mut b, tc.input_weight)?;
            }
        }

        let nlp = b.build()?;
        let mut t = Transcription {
            config: config.clone(),
            params: params.clone(),
            spec,
            layout,
            nlp,
            complementarity_rows,
            interval_rows,
            periodic_rows,
            coarse_start: false,
            fresh: false,
            stage_faults: None,
            problem: None,
        };
        t.set_guess(guess);
        t.coarse_start = config.coarse_knots > 0;
        t.fresh = true;
        Ok(t)
    }

    /// The transcription of `problem` on `params` with the settings `cfg`,
    /// started from the guess the settings configure ([`configured_guess`]):
    /// what [`solve`] needs for the whole strategy.
    pub fn for_problem(problem: &'static dyn Problem, params: &ParamValues, cfg: &TrajoptConfig) -> Result<Self, String> {
        let spec = problem.spec(params, cfg).map_err(|e| e.to_string())?;
        let guess = configured_guess(problem, params, cfg, &spec)?;
        let mut t = Transcription::build(params, cfg, spec, &guess).map_err(|e| e.to_string())?;
        t.problem = Some(problem);
        Ok(t)
    }

    /// The problem it was built for, if any.
    pub fn problem(&self) -> Option<&'static dyn Problem> {
        self.problem
    }

    /// Start the next solve from `traj` (its N must be the problem's;
    /// [`Trajectory::resample`] adapts another). Fixed variables keep their
    /// fixed values.
    pub fn set_guess(&mut self, traj: &Trajectory) {
        let mut x = self.nlp.guess().to_vec();
        self.layout.write(traj, &mut x);
        let (lo, hi) = self.nlp.variable_bounds();
        for i in 0..x.len() {
            if lo[i] == hi[i] {
                x[i] = lo[i];
            }
        }
        self.nlp.set_guess(&x);
        self.coarse_start = false;
        self.fresh = false;
    }

    /// The rows of each interval, the dynamics' defect (the state's
    /// dimension) first, in one order for every interval.
    pub fn interval_rows(&self) -> &[Vec<usize>] {
        &self.interval_rows
    }

    /// Whether the guess is still the one the transcription was built with.
    pub fn starts_fresh(&self) -> bool {
        self.fresh
    }

    /// Start the next solve on the configured coarse mesh again (after
    /// [`set_guess`](Self::set_guess) put the built guess back).
    pub(crate) fn restore_coarse_start(&mut self) {
        self.coarse_start = self.config.coarse_knots > 0;
    }

    /// Whether the next solve starts on the coarse mesh of `coarse_knots`
    /// (a freshly built transcription whose settings ask for one).
    pub fn starts_coarse(&self) -> bool {
        self.coarse_start
    }

    /// The guess the next solve starts from.
    pub fn guess(&self) -> Trajectory {
        self.trajectory(self.nlp.guess())
    }

    pub(crate) fn set_eps(&mut self, eps: f64) {
        for &r in &self.complementarity_rows {
            self.nlp.set_constraint_bounds(r, f64::NEG_INFINITY, eps);
        }
    }

    pub fn trajectory(&self, x: &[f64]) -> Trajectory {
        self.layout.trajectory(x)
    }

    /// The decision vector of a trajectory (for diagnostics).
    pub fn decision_vector(&self, traj: &Trajectory) -> Vec<f64> {
        let mut x = self.nlp.guess().to_vec();
        self.layout.write(traj, &mut x);
        x
    }

    /// Start the next solve from a coarser transcription's primal-dual
    /// point (mesh refinement): the trajectory resampled to this mesh
    /// ([`Trajectory::resample`]: states linear between knots, the
    /// intervals' inputs, forces and slacks constant over each coarse
    /// interval), and the multipliers taken from the coarse interval (or
    /// knot) each fine one lies in. A multiplier measures the objective's
    /// change per unit of its row; the defect rows' are the costate and do
    /// not depend on the step, while every bound of an interval or a knot
    /// enters the Lagrangian with one step's weight, so its multiplier
    /// scales with h; the step's own bound multiplier sums over all
    /// intervals and scales with 1/h. The contact rows' multipliers start
    /// at zero: at a strict relaxation the gap's and the product's are
    /// large and cancel each other (complementarity constraints have no
    /// unique multipliers), and interpolated they no longer cancel (on the
    /// roll, 40 to 80 intervals, they made the Lagrangian's gradient 10x
    /// larger than the costates alone; `tests/trajopt.rs`). Returns the
    /// point (primal only when `point` has no multipliers).
    pub fn refine_from(&mut self, coarse: &Transcription, point: &WarmStart) -> WarmStart {
        let (nf, nc) = (self.layout.knots, coarse.layout.knots);
        self.set_guess(&coarse.trajectory(&point.x).resample(nf));
        let x = self.nlp.guess().to_vec();
        let (Some(cg), Some(cl), Some(cu)) = (&point.mult_g, &point.mult_x_l, &point.mult_x_u) else {
            return WarmStart::primal(x);
        };
        let ratio = nc as f64 / nf as f64; // h on this mesh over h on the coarse one
        let at = |k: usize| {
            let t = k as f64 * ratio;
            let i = (t.floor() as usize).min(nc.saturating_sub(1));
            (i, t - i as f64)
        };
        // An interval's multipliers, linear in time between the coarse
        // intervals' midpoints (constant before the first and after the
        // last): the defect multipliers' differences between neighbouring
        // intervals then balance the other rows' multipliers at every fine
        // knot as they did at the coarse ones, scaled by the step.
        let between = |k: usize| {
            let t = ((k as f64 + 0.5) * ratio - 0.5).clamp(0.0, (nc - 1) as f64);
            let i = (t.floor() as usize).min(nc.saturating_sub(2));
            (i, (i + 1).min(nc - 1), t - i as f64)
        };
        let nx = self.params.model().dims.nx;
        let mut g = vec![0.0; crate::ipopt::NlpProblem::num_constraints(&self.nlp)];
        for (k, rows) in self.interval_rows.iter().enumerate() {
            let (i, next, w) = between(k);
            let (a, b) = (&coarse.interval_rows[i], &coarse.interval_rows[next]);
            if a.len() == rows.len() && b.len() == rows.len() {
                for (j, &row) in rows.iter().enumerate().take(nx) {
                    g[row] = cg[a[j]] + w * (cg[b[j]] - cg[a[j]]);
                }
            }
        }
        if self.periodic_rows.len() == coarse.periodic_rows.len() {
            for (&row, &from) in self.periodic_rows.iter().zip(&coarse.periodic_rows) {
                g[row] = cg[from];
            }
        }
        let n = x.len();
        let (mut zl, mut zu) = (vec![0.0; n], vec![0.0; n]);
        let (fine, rough) = (&self.layout, &coarse.layout);
        // Ipopt reports a fixed variable's multiplier as whatever balances
        // its gradient (the start and end states'): no bound's, so none
        // that a free variable near it could take over.
        let (lo, hi) = coarse.nlp.variable_bounds();
        let bound = |z: &[f64], i: usize| if lo[i] == hi[i] { 0.0 } else { z[i] };
        let mut copy = |to: std::ops::Range<usize>, from: std::ops::Range<usize>, next: Option<(std::ops::Range<usize>, f64)>, scale: f64| {
            for (j, (t, f)) in to.zip(from).enumerate() {
                let (mut l, mut u) = (bound(cl, f), bound(cu, f));
                if let Some((other, w)) = &next {
                    let o = other.start + j;
                    l += w * (bound(cl, o) - l);
                    u += w * (bound(cu, o) - u);
                }
                zl[t] = l * scale;
                zu[t] = u * scale;
            }
        };
        for k in 0..=nf {
            let (i, f) = at(k);
            let next = (i < nc).then(|| (rough.s[i + 1].range(), f));
            copy(fine.s[k].range(), rough.s[i].range(), next, ratio);
        }
        for k in 0..nf {
            let (i, next, w) = between(k);
            copy(fine.u[k].range(), rough.u[i].range(), Some((rough.u[next].range(), w)), ratio);
            copy(fine.lam[k].range(), rough.lam[i].range(), Some((rough.lam[next].range(), w)), ratio);
            if let (Some(to), Some(from), Some(other)) = (fine.slack.get(k), rough.slack.get(i), rough.slack.get(next)) {
                copy(to.range(), from.range(), Some((other.range(), w)), ratio);
            }
        }
        copy(fine.h..fine.h + 1, rough.h..rough.h + 1, None, 1.0 / ratio);
        WarmStart { x, mult_g: Some(g), mult_x_l: Some(zl), mult_x_u: Some(zu) }
    }

    /// The worst violation of the NLP's constraint rows at a trajectory.
    pub fn constraint_violation(&mut self, traj: &Trajectory) -> Result<f64, String> {
        use crate::ipopt::NlpProblem;
        let x = self.decision_vector(traj);
        let mut g = vec![0.0; self.nlp.num_constraints()];
        self.nlp.constraints(&x, true, &mut g).map_err(|e| e.to_string())?;
        Ok(self.nlp.constraint_violation(&g))
    }
}

/// The problem's own objective at a trajectory (effort, time, speed; 0 for none).
pub fn objective_value(cfg: &TrajoptConfig, traj: &Trajectory) -> f64 {
    match cfg.objective {
        Objective::None => 0.0,
        Objective::Effort => traj.effort(),
        Objective::Time => traj.duration(),
        Objective::Speed => 1.0 / traj.duration(),
    }
}
