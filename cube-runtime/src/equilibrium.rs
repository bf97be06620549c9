//! Poses and equilibria computed from a model's generated functions, so
//! that every pose a problem or a controller needs follows the model and
//! its parameters (no literal angle or side length anywhere).
//!
//! - [`solve_pose`]: move some coordinates until contact points reach
//!   targets (a body lying on a face, a corner held where it is while
//!   another touches down);
//! - [`rest_on_contact`]: the pose, inputs and contact force at which the
//!   model stands at rest on one contact: the contact is on the ground and
//!   the generalized forces vanish, `tau(q, 0, u) + J_c(q)' lambda = 0`;
//! - [`gravity_load`]: the model's weight, along a vertical translation.
//!
//! All by Newton's method on the generated functions and their exact
//! derivatives.

use std::fmt;

use nalgebra::{DMatrix, DVector};

use crate::function::Evaluator;
use crate::model::ModelInfo;
use crate::params::ParamValues;

/// Why a pose could not be found; names the model and its file.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseError {
    pub model: &'static str,
    pub model_file: &'static str,
    pub message: String,
}

impl fmt::Display for PoseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "model {} ({}): {}", self.model, self.model_file, self.message)
    }
}

impl std::error::Error for PoseError {}

fn pose_error(model: &ModelInfo, message: impl Into<String>) -> PoseError {
    PoseError { model: model.name, model_file: model.model_file, message: message.into() }
}

/// A generated function's output as a dense matrix.
pub fn dense(ev: &mut Evaluator, inputs: &[&[f64]]) -> Result<DMatrix<f64>, String> {
    let sp = ev.spec().outputs[0].sparsity;
    let mut nz = vec![0.0; sp.nnz()];
    ev.eval(inputs, &mut [&mut nz]).map_err(|e| e.to_string())?;
    let mut values = vec![0.0; sp.numel()];
    sp.to_dense_column_major(&nz, &mut values);
    Ok(DMatrix::from_column_slice(sp.nrow, sp.ncol, &values))
}

/// The evaluators the pose solvers use, made once per call.
struct Functions {
    points: Evaluator,
    points_jac: Evaluator,
    points_hess: Evaluator,
    tau: Evaluator,
    tau_jac: Evaluator,
    gap: Evaluator,
}

impl Functions {
    fn new(model: &'static ModelInfo) -> Result<Self, PoseError> {
        let f = |role: &str| model.evaluator(role).map_err(|e| pose_error(model, e.to_string()));
        Ok(Functions {
            points: f("contact_points")?,
            points_jac: f("contact_points_jac")?,
            points_hess: f("contact_points_hess")?,
            tau: f("tau")?,
            tau_jac: f("tau_jac")?,
            gap: f("contact_gap")?,
        })
    }
}

/// Which coordinate of a contact point a [`PointTarget`] fixes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
}

/// Contact `contact`'s `axis` coordinate shall be `value`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointTarget {
    pub contact: usize,
    pub axis: Axis,
    pub value: f64,
}

const MAX_NEWTON: usize = 60;

/// Newton with a backtracking line search on the residual's norm.
fn newton(
    mut z: DVector<f64>,
    mut residual: impl FnMut(&DVector<f64>) -> Result<(DVector<f64>, DMatrix<f64>), String>,
    tol: f64,
) -> Result<(DVector<f64>, f64), (DVector<f64>, f64, String)> {
    let (mut r, mut jac) = residual(&z).map_err(|e| (z.clone(), f64::NAN, e))?;
    for _ in 0..MAX_NEWTON {
        let norm = r.amax();
        if norm <= tol {
            // Polish to the last bits: poses are compared with bounds and
            // pins at 1e-14, and full steps converge quadratically here.
            for _ in 0..3 {
                let Some(step) = jac.clone().lu().solve(&r) else { break };
                let trial = &z - &step;
                match residual(&trial) {
                    Ok((rt, jt)) if rt.amax() < r.amax() => {
                        z = trial;
                        r = rt;
                        jac = jt;
                    }
                    _ => break,
                }
            }
            return Ok((z, r.amax()));
        }
        let Some(step) = jac.clone().lu().solve(&r) else {
            return Err((z, norm, "the Jacobian of the pose equations is singular".into()));
        };
        let mut t = 1.0;
        loop {
            let trial = &z - t * &step;
            match residual(&trial) {
                Ok((rt, jt)) if rt.amax() < norm || t < 1e-8 => {
                    z = trial;
                    r = rt;
                    jac = jt;
                    break;
                }
                _ => t *= 0.5,
            }
            if t < 1e-12 {
                return Err((z, norm, "the line search found no smaller residual".into()));
            }
        }
    }
    let norm = r.amax();
    if norm <= tol {
        Ok((z, norm))
    } else {
        Err((z, norm, format!("no convergence in {MAX_NEWTON} Newton steps")))
    }
}

/// Move the coordinates `free` of `q` (the others stay) until every target
/// is met: as many targets as free coordinates.
pub fn solve_pose(params: &ParamValues, q: &[f64], free: &[usize], targets: &[PointTarget]) -> Result<Vec<f64>, PoseError> {
    let model = params.model();
    let (nq, nc) = (model.dims.nq, model.dims.n_contacts);
    if q.len() != nq || free.len() != targets.len() || free.iter().any(|&i| i >= nq) || targets.iter().any(|t| t.contact >= nc) {
        return Err(pose_error(model, "solve_pose: as many free coordinates as targets, all in range"));
    }
    let mut f = Functions::new(model)?;
    let p = params.as_slice();
    let row = |t: &PointTarget| 2 * t.contact + usize::from(t.axis == Axis::Y);
    let base = q.to_vec();
    let full = |z: &DVector<f64>| {
        let mut q = base.clone();
        for (k, &i) in free.iter().enumerate() {
            q[i] = z[k];
        }
        q
    };
    let residual = |z: &DVector<f64>| -> Result<(DVector<f64>, DMatrix<f64>), String> {
        let qz = full(z);
        let pts = dense(&mut f.points, &[&qz, p])?;
        let jac = dense(&mut f.points_jac, &[&qz, p])?;
        let r = DVector::from_iterator(targets.len(), targets.iter().map(|t| pts[(row(t), 0)] - t.value));
        let j = DMatrix::from_fn(targets.len(), free.len(), |a, b| jac[(row(&targets[a]), free[b])]);
        Ok((r, j))
    };
    let z0 = DVector::from_iterator(free.len(), free.iter().map(|&i| q[i]));
    match newton(z0, residual, 1e-13) {
        Ok((z, _)) => Ok(full(&z)),
        Err((_, norm, why)) => Err(pose_error(model, format!("no pose meets the contact targets {targets:?}: {why} (residual {norm:e})"))),
    }
}

/// The model at rest on one contact.
#[derive(Clone, Debug, PartialEq)]
pub struct RestingPose {
    pub contact: usize,
    pub q: Vec<f64>,
    pub u: Vec<f64>,
    /// The contact's `(tangential, normal)` force.
    pub force: [f64; 2],
}

impl RestingPose {
    /// The full state: the pose with every velocity zero.
    pub fn state(&self) -> Vec<f64> {
        let mut s = self.q.clone();
        s.extend(std::iter::repeat_n(0.0, self.q.len()));
        s
    }
}

/// Where the model stands at rest on contact `contact`, with that contact
/// at `(at_x, 0)`: the coordinates `held` keep their values in `q_guess`
/// and the inputs `held_inputs` theirs in `u_guess`; everything else (the
/// other coordinates, the other inputs, the contact force) is solved for.
/// `held.len() + held_inputs.len()` must equal the number of inputs, so
/// that the equations are square; brakes count neither way (released, at
/// their value in `u_guess`).
///
/// The answer is checked: the normal force pushes, the friction cone holds
/// the tangential force, and no other contact is below the ground. An
/// error names the model file, the contact and the residual, e.g. for a
/// centre of mass that cannot be brought above the contact.
#[allow(clippy::too_many_arguments)]
pub fn rest_on_contact(
    params: &ParamValues,
    contact: usize,
    at_x: f64,
    q_guess: &[f64],
    held: &[usize],
    u_guess: &[f64],
    held_inputs: &[usize],
) -> Result<RestingPose, PoseError> {
    let model = params.model();
    let d = model.dims;
    let (nq, nu) = (d.nq, d.nu);
    let cname = model.contact_names.get(contact).copied().unwrap_or("?");
    // A brake is released at rest: held at its value in `u_guess`, like the
    // inputs `held_inputs`, and not counted among the motors.
    let held_u = |i: usize| held_inputs.contains(&i) || model.is_brake(i);
    let motors = (0..nu).filter(|&i| !model.is_brake(i)).count();
    let held_motors = held_inputs.iter().filter(|&&i| !model.is_brake(i)).count();
    if contact >= d.n_contacts || q_guess.len() != nq || u_guess.len() != nu || held.len() + held_motors != motors {
        return Err(pose_error(model, format!("rest_on_contact: hold as many coordinates and motor inputs as there are motor inputs ({motors})")));
    }
    let free_q: Vec<usize> = (0..nq).filter(|i| !held.contains(i)).collect();
    let free_u: Vec<usize> = (0..nu).filter(|&i| !held_u(i)).collect();
    let mut f = Functions::new(model)?;
    // The normal force starts at the model's weight.
    let weight = gravity_load_with(&mut f, params, q_guess).unwrap_or(1.0);
    let p = params.as_slice();
    let v0 = vec![0.0; nq];
    let unpack = |z: &DVector<f64>| {
        let mut q = q_guess.to_vec();
        let mut u = u_guess.to_vec();
        for (k, &i) in free_q.iter().enumerate() {
            q[i] = z[k];
        }
        for (k, &i) in free_u.iter().enumerate() {
            u[i] = z[free_q.len() + k];
        }
        let lam = [z[free_q.len() + free_u.len()], z[free_q.len() + free_u.len() + 1]];
        (q, u, lam)
    };
    let n_unknown = free_q.len() + free_u.len() + 2;
    let residual = |z: &DVector<f64>| -> Result<(DVector<f64>, DMatrix<f64>), String> {
        let (q, u, lam) = unpack(z);
        let pts = dense(&mut f.points, &[&q, p])?;
        let jac = dense(&mut f.points_jac, &[&q, p])?;
        let tau = dense(&mut f.tau, &[&q, &v0, &u, p])?;
        let dtau = dense(&mut f.tau_jac, &[&q, &v0, &u, p])?;
        let mut weights = vec![0.0; 2 * d.n_contacts];
        weights[2 * contact] = lam[0];
        weights[2 * contact + 1] = lam[1];
        // d(J_c' lambda)/dq: the Hessian of lambda . p_c(q) (lower triangle).
        let k_lower = dense(&mut f.points_hess, &[&q, p, &weights])?;
        let k = DMatrix::from_fn(nq, nq, |i, j| if i >= j { k_lower[(i, j)] } else { k_lower[(j, i)] });
        let (rx, ry) = (2 * contact, 2 * contact + 1);
        let mut r = DVector::zeros(nq + 2);
        r[0] = pts[(rx, 0)] - at_x;
        r[1] = pts[(ry, 0)];
        for i in 0..nq {
            r[2 + i] = tau[(i, 0)] + jac[(rx, i)] * lam[0] + jac[(ry, i)] * lam[1];
        }
        let mut j = DMatrix::zeros(nq + 2, n_unknown);
        for (col, &qi) in free_q.iter().enumerate() {
            j[(0, col)] = jac[(rx, qi)];
            j[(1, col)] = jac[(ry, qi)];
            for i in 0..nq {
                j[(2 + i, col)] = dtau[(i, qi)] + k[(i, qi)];
            }
        }
        for (col, &ui) in free_u.iter().enumerate() {
            for i in 0..nq {
                j[(2 + i, free_q.len() + col)] = dtau[(i, 2 * nq + ui)];
            }
        }
        for i in 0..nq {
            j[(2 + i, n_unknown - 2)] = jac[(rx, i)];
            j[(2 + i, n_unknown - 1)] = jac[(ry, i)];
        }
        Ok((r, j))
    };
    let mut z0: Vec<f64> = free_q.iter().map(|&i| q_guess[i]).collect();
    z0.extend(free_u.iter().map(|&i| u_guess[i]));
    z0.extend([0.0, weight]);
    let scale = weight.abs().max(1.0);
    let (z, _) = newton(DVector::from_vec(z0), residual, 1e-12 * scale).map_err(|(_, norm, why)| {
        pose_error(model, format!("the model cannot stand at rest on contact {cname}: {why}; residual {norm:.3e}"))
    })?;
    let (q, u, lam) = unpack(&z);
    let mu = params.friction();
    if lam[1] <= 0.0 {
        return Err(pose_error(model, format!("at rest on contact {cname} the ground would have to pull (normal force {:.3e})", lam[1])));
    }
    if lam[0].abs() > mu * lam[1] * (1.0 + 1e-9) {
        return Err(pose_error(
            model,
            format!("at rest on contact {cname} friction cannot hold it (|lt| = {:.3e} > mu ln = {:.3e})", lam[0].abs(), mu * lam[1]),
        ));
    }
    let mut gaps = vec![0.0; d.n_contacts];
    f.gap.eval(&[&q, p], &mut [&mut gaps]).map_err(|e| pose_error(model, e.to_string()))?;
    for (c, &g) in gaps.iter().enumerate() {
        if c != contact && g < -1e-9 {
            return Err(pose_error(
                model,
                format!(
                    "the pose at rest on contact {cname} puts contact {} {:.3e} m below the ground: the centre of mass cannot be brought above {cname}",
                    model.contact_names[c], -g
                ),
            ));
        }
    }
    Ok(RestingPose { contact, q, u, force: lam })
}

/// The direction in q that translates the whole model straight up: where
/// a coordinate does exactly that (every contact point moves with it as
/// (0, 1)) that coordinate's unit vector, else the least-squares solution.
pub fn vertical_translation(params: &ParamValues, q: &[f64]) -> Result<Vec<f64>, PoseError> {
    vertical_translation_with(&mut Functions::new(params.model())?, params, q)
}

fn vertical_translation_with(f: &mut Functions, params: &ParamValues, q: &[f64]) -> Result<Vec<f64>, PoseError> {
    let model = params.model();
    let (nq, nc) = (model.dims.nq, model.dims.n_contacts);
    let jac = dense(&mut f.points_jac, &[q, params.as_slice()]).map_err(|e| pose_error(model, e))?;
    let target = DVector::from_fn(2 * nc, |r, _| if r % 2 == 1 { 1.0 } else { 0.0 });
    if let Some(j) = (0..nq).find(|&j| (0..2 * nc).all(|r| jac[(r, j)] == target[r])) {
        let mut t = vec![0.0; nq];
        t[j] = 1.0;
        return Ok(t);
    }
    let svd = jac.clone().svd(true, true);
    let t = svd.solve(&target, 1e-12).map_err(|e| pose_error(model, e.to_string()))?;
    if (&jac * &t - &target).amax() > 1e-9 {
        return Err(pose_error(model, "no motion of the coordinates lifts every contact point straight up"));
    }
    Ok(t.iter().copied().collect())
}

/// The model's weight: minus the generalized force at rest along a
/// vertical translation, `-tau(q, 0, 0) . t_y` (gravity only, at rest and
/// without input).
pub fn gravity_load(params: &ParamValues, q: &[f64]) -> Result<f64, PoseError> {
    gravity_load_with(&mut Functions::new(params.model())?, params, q)
}

fn gravity_load_with(f: &mut Functions, params: &ParamValues, q: &[f64]) -> Result<f64, PoseError> {
    let model = params.model();
    let t = vertical_translation_with(f, params, q)?;
    let v0 = vec![0.0; model.dims.nq];
    let u0 = vec![0.0; model.dims.nu];
    let tv = dense(&mut f.tau, &[q, &v0, &u0, params.as_slice()]).map_err(|e| pose_error(model, e))?;
    Ok(-(0..q.len()).map(|i| tv[(i, 0)] * t[i]).sum::<f64>())
}
