//! A compliant-contact plant: the other kind of physics a controller meets on
//! hardware and in engines such as MuJoCo, next to the exact-contact
//! simulator of [`crate::sim`].
//!
//! Every contact is a spring-damper on its penetration `delta = -phi(q)`,
//! set, as MuJoCo's `solref`, by a time constant `tau` and a damping ratio
//! `zeta` against the contact's effective mass `m_c = 1 / (Jn M^-1 Jn')`
//! at the current pose:
//!
//! ```text
//! k = m_c / tau^2,   d = 2 zeta m_c / tau,   ln = max(0, k delta - d Jn v)
//! ```
//!
//! so a contact alone on a body of mass `m_c` rings at `1 / tau` rad/s with
//! damping ratio `zeta` (critically damped by default: no bounce), and a
//! body at rest sinks by its load over `k`. It never pulls.
//!
//! Friction is regularized Coulomb: `lt = -mu ln s(vt)` with `vt = Jt v`
//! the contact's sliding speed and `s(v) = v / sqrt(v^2 + vs^2)` (`vs` =
//! [`CompliantSettings::slip_velocity`]): full Coulomb friction while
//! sliding faster than `vs`, and a sticking contact under a tangential load
//! `r mu ln` (`r < 1`) creeps at `vs r / sqrt(1 - r^2)`. A brake of
//! commanded capacity `c` is the same law on its joint, with
//! [`CompliantSettings::brake_slip_rate`].
//!
//! The model is the same as the exact-contact simulator's, by role
//! (`mass_matrix`, `tau`, `contact_gap`, `contact_jacobian`, and
//! `brake_jacobian` for a model with brakes): the plant knows no model.
//!
//! # Time stepping
//!
//! The damper and both friction laws are stiff: the friction's slope
//! `mu ln / vs` makes a time constant `m_c vs / (mu ln)` of tens of
//! microseconds. Each step of `dt` is cut into substeps of at most `tau /
//! 10`, and in each substep the damper, the friction and the brakes are
//! linearized in the end-of-substep velocity `v+` (linearly implicit, as
//! Rosenbrock-Euler), while the spring acts on the penetration at its start
//! (symplectic Euler, which keeps the spring's energy: an implicit spring
//! would damp the contact numerically, by 14 % of the rebound at `h = tau
//! / 10`):
//!
//! ```text
//! (M + h Jn' d Jn + h Jt' mu ln s'(vt) Jt + h Jb' c s'(wb) Jb) v+ =
//!     M v + h (tau + Jn' k delta - Jt' mu ln (s(vt) - s'(vt) vt) - Jb' c (s(wb) - s'(wb) wb)),
//! q+ = q + h v+
//! ```
//!
//! The damped and frictional parts are then stable however stiff, and the
//! spring is stable for `h < 2 tau` (its substep is a twentieth of that). A
//! contact whose force at `v+` would pull is taken out and the substep
//! solved again. [`CompliantPlant::step`] reports the mean force of its
//! substeps.
//!
//! Buffers are sized at construction: a step allocates nothing.

use nalgebra::{DMatrix, DVector};

use crate::control::closed_loop::Plant;
use crate::function::Evaluator;
use crate::model::ModelInfo;
use crate::sim::{check_function, SimError};
use crate::sparsity::Sparsity;

/// Settings of the compliant plant (`CompliantSettings::default().time_constant(5e-4)`).
#[derive(Clone, Debug, PartialEq)]
pub struct CompliantSettings {
    /// Step of the plant (s): the closed loop's fine step. Default 1e-3.
    pub dt: f64,
    /// The contact's time constant `tau` (s). Default 2e-3.
    pub time_constant: f64,
    /// The contact's damping ratio `zeta`. Default 1 (critically damped).
    pub damping_ratio: f64,
    /// The sliding speed `vs` below which friction is regularized (m/s).
    /// Default 1e-4.
    pub slip_velocity: f64,
    /// A brake's slip rate, its `vs` (rad/s). Default 1e-3.
    pub brake_slip_rate: f64,
}

impl Default for CompliantSettings {
    fn default() -> Self {
        CompliantSettings { dt: 1e-3, time_constant: 2e-3, damping_ratio: 1.0, slip_velocity: 1e-4, brake_slip_rate: 1e-3 }
    }
}

impl CompliantSettings {
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    pub fn time_constant(mut self, tau: f64) -> Self {
        self.time_constant = tau;
        self
    }

    pub fn damping_ratio(mut self, zeta: f64) -> Self {
        self.damping_ratio = zeta;
        self
    }

    pub fn slip_velocity(mut self, vs: f64) -> Self {
        self.slip_velocity = vs;
        self
    }

    /// Every field in its allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let check = |name: &'static str, value: f64, lo: f64, hi: f64, allowed: &'static str| {
            if value.is_finite() && value > lo && value <= hi {
                Ok(())
            } else {
                Err(SimError::Settings { name, value, allowed })
            }
        };
        check("dt", self.dt, 0.0, 1.0, "(0, 1]")?;
        check("time_constant", self.time_constant, 1e-6, 1.0, "(1e-6, 1]")?;
        check("slip_velocity", self.slip_velocity, 0.0, 1.0, "(0, 1]")?;
        check("brake_slip_rate", self.brake_slip_rate, 0.0, 10.0, "(0, 10]")?;
        if !(self.damping_ratio.is_finite() && (0.0..=100.0).contains(&self.damping_ratio)) {
            return Err(SimError::Settings { name: "damping_ratio", value: self.damping_ratio, allowed: "[0, 100]" });
        }
        Ok(())
    }

    /// Substeps per step: the substep is at most a tenth of the time constant.
    pub fn substeps(&self) -> usize {
        (self.dt / (0.1 * self.time_constant)).ceil().max(1.0) as usize
    }
}

/// The compliant-contact plant of a model (see the module docs).
pub struct CompliantPlant {
    model: &'static ModelInfo,
    settings: CompliantSettings,
    params: Vec<f64>,
    nq: usize,
    nc: usize,
    mass: (Evaluator, Sparsity),
    tau: (Evaluator, Sparsity),
    gap: (Evaluator, Sparsity),
    jac: (Evaluator, Sparsity),
    brake_jac: Option<(Evaluator, Sparsity)>,
    state: Vec<f64>,
    steps: u64,
    /// Mean `(lt, ln)` per contact over the last step's substeps.
    forces: Vec<f64>,
    /// Stiffness of each contact in the last substep (0: not touching).
    stiffness: Vec<f64>,
    // Scratch, sized at construction.
    nz: Vec<f64>,
    m: DMatrix<f64>,
    /// The Cholesky factor of `m`.
    l: DMatrix<f64>,
    a: DMatrix<f64>,
    /// The state at the start of a step, restored if the step fails.
    saved: Vec<f64>,
    /// This substep's `(q, v)`.
    qv: Vec<f64>,
    rhs: DVector<f64>,
    v: DVector<f64>,
    tau_v: Vec<f64>,
    phi: Vec<f64>,
    /// Column-major `2 nc x nq`: rows tangential then normal of each contact.
    j: Vec<f64>,
    /// Column-major `nb x nq`.
    jb: Vec<f64>,
    u_tau: Vec<f64>,
    brake_c: Vec<f64>,
    minv_jn: DVector<f64>,
    /// Per contact: in the implicit normal law this substep.
    engaged: Vec<bool>,
    /// Per contact: `(k, d, delta, ln_explicit)`.
    law: Vec<(f64, f64, f64, f64)>,
    substep_forces: Vec<f64>,
}

impl CompliantPlant {
    /// The plant of `model` with parameters `params` (validated); the state
    /// starts at zero: call [`Plant::reset`].
    pub fn new(model: &'static ModelInfo, params: &[f64], settings: CompliantSettings) -> Result<Self, SimError> {
        settings.validate()?;
        model.validate_params(params)?;
        let d = model.dims;
        let (nq, nu, nc, np) = (d.nq, d.nu, d.n_contacts, model.params.len());
        if d.nx != 2 * nq || d.n_forces != 2 * nc {
            return Err(SimError::ModelShape { function: model.name, what: format!("dimensions {d:?}: need nx = 2 nq and n_forces = 2 n_contacts") });
        }
        let with_sparsity = |spec: &'static crate::function::FunctionSpec| (Evaluator::new(spec), spec.outputs[0].sparsity);
        let mass = with_sparsity(check_function(model, "mass_matrix", &[("q", nq), ("p", np)], (nq, nq))?);
        let tau = with_sparsity(check_function(model, "tau", &[("q", nq), ("v", nq), ("u", nu), ("p", np)], (nq, 1))?);
        let gap = with_sparsity(check_function(model, "contact_gap", &[("q", nq), ("p", np)], (nc, 1))?);
        let jac = with_sparsity(check_function(model, "contact_jacobian", &[("q", nq), ("p", np)], (2 * nc, nq))?);
        let nb = model.brakes.len();
        let brake_jac = if nb > 0 { Some(with_sparsity(check_function(model, "brake_jacobian", &[("q", nq), ("p", np)], (nb, nq))?)) } else { None };
        let nz = [&mass, &tau, &gap, &jac].iter().map(|(_, sp)| sp.nnz()).chain(brake_jac.iter().map(|(_, sp)| sp.nnz())).max().unwrap_or(0);
        Ok(CompliantPlant {
            model,
            settings,
            params: params.to_vec(),
            nq,
            nc,
            mass,
            tau,
            gap,
            jac,
            brake_jac,
            state: vec![0.0; 2 * nq],
            steps: 0,
            forces: vec![0.0; 2 * nc],
            stiffness: vec![0.0; nc],
            nz: vec![0.0; nz],
            m: DMatrix::zeros(nq, nq),
            l: DMatrix::zeros(nq, nq),
            a: DMatrix::zeros(nq, nq),
            saved: vec![0.0; 2 * nq],
            qv: vec![0.0; 2 * nq],
            rhs: DVector::zeros(nq),
            v: DVector::zeros(nq),
            tau_v: vec![0.0; nq],
            phi: vec![0.0; nc],
            j: vec![0.0; 2 * nc * nq],
            jb: vec![0.0; nb * nq],
            u_tau: vec![0.0; nu],
            brake_c: vec![0.0; nb],
            minv_jn: DVector::zeros(nq),
            engaged: vec![false; nc],
            law: vec![(0.0, 0.0, 0.0, 0.0); nc],
            substep_forces: vec![0.0; 2 * nc],
        })
    }

    pub fn settings(&self) -> &CompliantSettings {
        &self.settings
    }

    /// Time since the last reset.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.settings.dt
    }

    /// Each contact's spring stiffness `k` in the last substep (N/m; 0 for
    /// a contact that did not touch).
    pub fn contact_stiffness(&self) -> &[f64] {
        &self.stiffness
    }

    fn eval_dense(ev: &mut (Evaluator, Sparsity), inputs: &[&[f64]], nz: &mut [f64], out: &mut [f64]) -> Result<(), SimError> {
        let n = ev.1.nnz();
        ev.0.eval(inputs, &mut [&mut nz[..n]])?;
        ev.1.to_dense_column_major(&nz[..n], out);
        Ok(())
    }

    /// One substep of `h` from `self.state`; adds its forces, weighted by
    /// `weight`, to `self.forces`.
    fn substep(&mut self, h: f64, weight: f64) -> Result<(), SimError> {
        let (nq, nc) = (self.nq, self.nc);
        let nr = 2 * nc;
        let time = self.time();
        self.qv.copy_from_slice(&self.state);
        let (q, v) = self.qv.split_at(nq);
        Self::eval_dense(&mut self.mass, &[q, &self.params], &mut self.nz, self.m.as_mut_slice())?;
        Self::eval_dense(&mut self.tau, &[q, v, &self.u_tau, &self.params], &mut self.nz, &mut self.tau_v)?;
        Self::eval_dense(&mut self.gap, &[q, &self.params], &mut self.nz, &mut self.phi)?;
        Self::eval_dense(&mut self.jac, &[q, &self.params], &mut self.nz, &mut self.j)?;
        let braking = self.brake_c.iter().any(|&c| c > 0.0);
        if braking {
            if let Some(ev) = &mut self.brake_jac {
                Self::eval_dense(ev, &[q, &self.params], &mut self.nz, &mut self.jb)?;
            }
        }
        if self.m.iter().chain(&self.tau_v).chain(&self.phi).chain(&self.j).chain(&self.jb).any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult { time, what: "model evaluation (M, tau, gap or a Jacobian)" });
        }
        self.l.copy_from(&self.m);
        if !cholesky_in_place(&mut self.l) {
            return Err(SimError::MassMatrixNotPositiveDefinite { time });
        }
        let row = |j: &[f64], r: usize, c: usize| j[r + c * nr];
        let (tc, zeta) = (self.settings.time_constant, self.settings.damping_ratio);
        let mu = self.params[self.model.friction_param];
        // Each touching contact's law from its effective mass at this pose.
        for c in 0..nc {
            let delta = -self.phi[c];
            self.engaged[c] = delta > 0.0;
            self.law[c] = (0.0, 0.0, delta, 0.0);
            if !self.engaged[c] {
                continue;
            }
            for i in 0..nq {
                self.minv_jn[i] = row(&self.j, 2 * c + 1, i);
            }
            forward_substitute(&self.l, &mut self.minv_jn);
            let inv_mass: f64 = self.minv_jn.norm_squared();
            let m_c = 1.0 / inv_mass;
            let (k, d) = (m_c / (tc * tc), 2.0 * zeta * m_c / tc);
            let vn: f64 = (0..nq).map(|i| row(&self.j, 2 * c + 1, i) * v[i]).sum();
            self.law[c] = (k, d, delta, (k * delta - d * vn).max(0.0));
        }
        // Solve, dropping any contact whose implicit force would pull.
        loop {
            self.a.copy_from(&self.m);
            for i in 0..nq {
                self.rhs[i] = h * self.tau_v[i] + (0..nq).map(|j| self.m[(i, j)] * v[j]).sum::<f64>();
            }
            for c in 0..nc {
                if !self.engaged[c] {
                    continue;
                }
                let (k, d, delta, ln) = self.law[c];
                let w = h * d;
                let vt = tangential_speed(&self.j, nc, c, v);
                let (s, ds) = regularized(vt, self.settings.slip_velocity);
                let wt = h * mu * ln * ds;
                let ft = -mu * ln * (s - ds * vt);
                for i in 0..nq {
                    let (jn_i, jt_i) = (row(&self.j, 2 * c + 1, i), row(&self.j, 2 * c, i));
                    self.rhs[i] += h * (jn_i * k * delta + jt_i * ft);
                    for jj in 0..nq {
                        let (jn_j, jt_j) = (row(&self.j, 2 * c + 1, jj), row(&self.j, 2 * c, jj));
                        self.a[(i, jj)] += w * jn_i * jn_j + wt * jt_i * jt_j;
                    }
                }
            }
            if braking {
                let nb = self.brake_c.len();
                for b in 0..nb {
                    let cap = self.brake_c[b];
                    if cap <= 0.0 {
                        continue;
                    }
                    let wb: f64 = (0..nq).map(|i| self.jb[b + i * nb] * v[i]).sum();
                    let (s, ds) = regularized(wb, self.settings.brake_slip_rate);
                    let fb = -cap * (s - ds * wb);
                    for i in 0..nq {
                        let jb_i = self.jb[b + i * nb];
                        self.rhs[i] += h * jb_i * fb;
                        for jj in 0..nq {
                            self.a[(i, jj)] += h * cap * ds * jb_i * self.jb[b + jj * nb];
                        }
                    }
                }
            }
            self.v.copy_from(&self.rhs);
            if !cholesky_in_place(&mut self.a) {
                return Err(SimError::MassMatrixNotPositiveDefinite { time });
            }
            forward_substitute(&self.a, &mut self.v);
            backward_substitute(&self.a, &mut self.v);
            let mut dropped = false;
            for c in 0..nc {
                if self.engaged[c] {
                    let (k, d, delta, _) = self.law[c];
                    let vn_next: f64 = (0..nq).map(|i| row(&self.j, 2 * c + 1, i) * self.v[i]).sum();
                    if k * delta - d * vn_next < 0.0 {
                        self.engaged[c] = false;
                        dropped = true;
                    }
                }
            }
            if !dropped {
                break;
            }
        }
        if self.v.iter().any(|x| !x.is_finite()) {
            return Err(SimError::NonFiniteResult { time, what: "state" });
        }
        // The forces at v+, as the linearized laws give them.
        for c in 0..nc {
            let (k, d, delta, ln) = self.law[c];
            self.stiffness[c] = if self.engaged[c] { k } else { 0.0 };
            if !self.engaged[c] {
                self.substep_forces[2 * c] = 0.0;
                self.substep_forces[2 * c + 1] = 0.0;
                continue;
            }
            let vn_next: f64 = (0..nq).map(|i| row(&self.j, 2 * c + 1, i) * self.v[i]).sum();
            let vt = tangential_speed(&self.j, nc, c, v);
            let vt_next: f64 = (0..nq).map(|i| row(&self.j, 2 * c, i) * self.v[i]).sum();
            let (s, ds) = regularized(vt, self.settings.slip_velocity);
            self.substep_forces[2 * c] = -mu * ln * (s + ds * (vt_next - vt));
            self.substep_forces[2 * c + 1] = k * delta - d * vn_next;
        }
        for (f, &fs) in self.forces.iter_mut().zip(&self.substep_forces) {
            *f += weight * fs;
        }
        for i in 0..nq {
            self.state[nq + i] = self.v[i];
            self.state[i] += h * self.v[i];
        }
        Ok(())
    }

    /// One step of `dt` under `u` (a brake input is its commanded capacity).
    pub fn advance(&mut self, u: &[f64]) -> Result<(), SimError> {
        if u.len() != self.u_tau.len() {
            return Err(SimError::Length { what: "u", expected: self.u_tau.len(), got: u.len() });
        }
        for (j, b) in self.model.brakes.iter().enumerate() {
            let (c, capacity) = (u[b.input], self.params[b.capacity_param]);
            if !(c >= 0.0 && c <= capacity) {
                return Err(SimError::BrakeCapacity {
                    input: self.model.input_names.get(b.input).copied().unwrap_or("?"),
                    value: c,
                    capacity,
                    capacity_param: self.model.params[b.capacity_param].name,
                });
            }
            self.brake_c[j] = c;
        }
        if let Some(i) = u.iter().position(|x| !x.is_finite()) {
            return Err(SimError::NonFinite { what: "u", index: i, value: u[i] });
        }
        self.u_tau.copy_from_slice(u);
        for b in self.model.brakes {
            self.u_tau[b.input] = 0.0;
        }
        self.saved.copy_from_slice(&self.state);
        let n = self.settings.substeps();
        let h = self.settings.dt / n as f64;
        self.forces.fill(0.0);
        for _ in 0..n {
            if let Err(e) = self.substep(h, 1.0 / n as f64) {
                self.state.copy_from_slice(&self.saved);
                return Err(e);
            }
        }
        self.steps += 1;
        Ok(())
    }
}

/// The Cholesky factor `L` of the symmetric positive definite `a`, in its
/// lower triangle (the upper one is left as it was); false if `a` is not
/// positive definite.
fn cholesky_in_place(a: &mut DMatrix<f64>) -> bool {
    let n = a.nrows();
    for j in 0..n {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= a[(j, k)] * a[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..n {
            let mut x = a[(i, j)];
            for k in 0..j {
                x -= a[(i, k)] * a[(j, k)];
            }
            a[(i, j)] = x / d;
        }
    }
    true
}

/// `b <- L^-1 b` for the factor in the lower triangle of `l`.
fn forward_substitute(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    for i in 0..l.nrows() {
        let mut x = b[i];
        for k in 0..i {
            x -= l[(i, k)] * b[k];
        }
        b[i] = x / l[(i, i)];
    }
}

/// `b <- L^-T b`.
fn backward_substitute(l: &DMatrix<f64>, b: &mut DVector<f64>) {
    for i in (0..l.nrows()).rev() {
        let mut x = b[i];
        for k in i + 1..l.nrows() {
            x -= l[(k, i)] * b[k];
        }
        b[i] = x / l[(i, i)];
    }
}

/// `Jt v` of contact `c`, for the column-major `2 nc x nq` contact Jacobian `j`.
fn tangential_speed(j: &[f64], nc: usize, c: usize, v: &[f64]) -> f64 {
    v.iter().enumerate().map(|(i, vi)| j[2 * c + i * 2 * nc] * vi).sum()
}

/// `s(v) = v / sqrt(v^2 + vs^2)` and its derivative.
fn regularized(v: f64, vs: f64) -> (f64, f64) {
    let r = (v * v + vs * vs).sqrt();
    (v / r, vs * vs / (r * r * r))
}

impl Plant for CompliantPlant {
    fn model(&self) -> &'static ModelInfo {
        self.model
    }

    fn reset(&mut self, state: &[f64]) -> Result<(), String> {
        if state.len() != 2 * self.nq {
            return Err(SimError::Length { what: "state", expected: 2 * self.nq, got: state.len() }.to_string());
        }
        if let Some(i) = state.iter().position(|x| !x.is_finite()) {
            return Err(SimError::NonFinite { what: "state", index: i, value: state[i] }.to_string());
        }
        self.state.copy_from_slice(state);
        self.steps = 0;
        self.forces.fill(0.0);
        self.stiffness.fill(0.0);
        Ok(())
    }

    fn step(&mut self, u: &[f64]) -> Result<(), String> {
        self.advance(u).map_err(|e| e.to_string())
    }

    fn state(&self) -> &[f64] {
        &self.state
    }

    fn forces(&self) -> &[f64] {
        &self.forces
    }

    fn dt(&self) -> f64 {
        self.settings.dt
    }

    /// `v += M(q)^-1 impulse`.
    fn push(&mut self, impulse: &[f64]) -> Result<(), String> {
        let nq = self.nq;
        if impulse.len() != nq {
            return Err(SimError::Length { what: "impulse", expected: nq, got: impulse.len() }.to_string());
        }
        Self::eval_dense(&mut self.mass, &[&self.state[..nq], &self.params], &mut self.nz, self.m.as_mut_slice()).map_err(|e| e.to_string())?;
        self.l.copy_from(&self.m);
        if !cholesky_in_place(&mut self.l) {
            return Err(SimError::MassMatrixNotPositiveDefinite { time: self.time() }.to_string());
        }
        for i in 0..nq {
            self.v[i] = impulse[i];
        }
        forward_substitute(&self.l, &mut self.v);
        backward_substitute(&self.l, &mut self.v);
        for i in 0..nq {
            self.state[nq + i] += self.v[i];
        }
        Ok(())
    }

    fn params(&self) -> &[f64] {
        &self.params
    }
}
