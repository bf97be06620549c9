//! A model with one contact held in place (a pivot, a foot), from its
//! generated functions: the pinned dynamics anywhere (with the `J-dot v`
//! term), and their linearization at rest with exact derivatives.
//!
//! With contact `c` held (`p_c(q) = const`) the motion is parametrized by
//! `nq - 2` *independent* coordinates `z` (for the cube: its angle and the
//! wheel's); the others follow from the pin. A *cyclic* independent
//! coordinate (the wheel angle) enters no force: its position is left out
//! of the reduced state, its rate kept. The reduced state is
//! `x = (z_kept - z0_kept, zdot)`.
//!
//! The accelerations and the contact force solve the pinned KKT system
//!
//! ```text
//! [ M    -J_c' ] [ vdot   ]   [ tau(q, v, u) ]
//! [ J_c   0    ] [ lambda ] = [ -Jdot_c v    ]
//! ```
//!
//! At rest (`v = 0`) its first-order variation in `(dq, dv, du)` has the
//! right-hand side `(tau_q + K) dq + tau_v dv + tau_u du`, with
//! `K = d(J_c' lambda0)/dq` the Hessian of `lambda0 . p_c(q)` (the
//! generated `contact_points_hess`); `dq = T dz` with the pin's tangent map
//! `T`. The contact force is affine in the reduced state and the input, so
//! a friction cone on it is a linear constraint of an MPC.

use nalgebra::{DMatrix, DVector};

use crate::equilibrium::{dense, RestingPose};
use crate::function::Evaluator;
use crate::model::ModelInfo;
use crate::params::ParamValues;

/// Which contact is held and which coordinates parametrize the motion.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PinnedCoordinates {
    pub contact: usize,
    /// `nq - 2` coordinates; the other two follow from the pin.
    pub independent: Vec<usize>,
    /// Independent coordinates whose position enters no force.
    pub cyclic: Vec<usize>,
}

impl PinnedCoordinates {
    /// Look the coordinates up by name.
    pub fn by_name(model: &ModelInfo, contact: &str, independent: &[&str], cyclic: &[&str]) -> Result<Self, String> {
        let q = |n: &str| model.coordinate(n);
        let contact_index = model.contact(contact)?;
        let me = PinnedCoordinates {
            contact: contact_index,
            independent: independent.iter().map(|n| q(n)).collect::<Result<_, _>>()?,
            cyclic: cyclic.iter().map(|n| q(n)).collect::<Result<_, _>>()?,
        };
        me.check(model)?;
        Ok(me)
    }

    pub fn check(&self, model: &ModelInfo) -> Result<(), String> {
        let nq = model.dims.nq;
        if self.contact >= model.dims.n_contacts || self.independent.len() + 2 != nq || self.independent.iter().any(|&i| i >= nq) {
            return Err(format!("a pinned contact of model {} needs {} independent coordinates", model.name, nq.saturating_sub(2)));
        }
        if self.cyclic.iter().any(|c| !self.independent.contains(c)) {
            return Err("a cyclic coordinate must be one of the independent ones".into());
        }
        Ok(())
    }

    /// The two coordinates the pin determines.
    pub fn dependent(&self, nq: usize) -> Vec<usize> {
        (0..nq).filter(|i| !self.independent.contains(i)).collect()
    }

    /// The independent coordinates whose positions are in the reduced state.
    pub fn kept(&self) -> Vec<usize> {
        self.independent.iter().copied().filter(|i| !self.cyclic.contains(i)).collect()
    }

    /// Length of the reduced state.
    pub fn reduced_len(&self) -> usize {
        self.kept().len() + self.independent.len()
    }

    /// Names of the reduced state's entries (`theta`, `thetad`, `alphad`).
    pub fn reduced_names(&self, model: &ModelInfo) -> Vec<&'static str> {
        let nq = model.dims.nq;
        self.kept().iter().map(|&i| model.state_names[i]).chain(self.independent.iter().map(|&i| model.state_names[nq + i])).collect()
    }

    /// The state indices the reduced state's entries come from.
    pub fn reduced_state_indices(&self, nq: usize) -> Vec<usize> {
        self.kept().into_iter().chain(self.independent.iter().map(|&i| nq + i)).collect()
    }

    /// The reduced state of a full state, relative to positions `q0`.
    /// Reads the independent coordinates only, so it does not matter where
    /// on the ground the contact sits. No allocation.
    pub fn reduce(&self, state: &[f64], q0: &[f64], out: &mut [f64]) {
        let nq = q0.len();
        let mut k = 0;
        for &i in &self.independent {
            if !self.cyclic.contains(&i) {
                out[k] = state[i] - q0[i];
                k += 1;
            }
        }
        for &i in &self.independent {
            out[k] = state[nq + i];
            k += 1;
        }
    }
}

/// The evaluators of the pinned dynamics.
struct Functions {
    mass: Evaluator,
    tau: Evaluator,
    tau_jac: Evaluator,
    jac: Evaluator,
    points_hess: Evaluator,
    vel_jac: Evaluator,
}

impl Functions {
    fn new(model: &'static ModelInfo) -> Result<Self, String> {
        let f = |role: &str| model.evaluator(role).map_err(|e| e.to_string());
        Ok(Functions {
            mass: f("mass_matrix")?,
            tau: f("tau")?,
            tau_jac: f("tau_jac")?,
            jac: f("contact_jacobian")?,
            points_hess: f("contact_points_hess")?,
            vel_jac: f("contact_velocities_jac")?,
        })
    }
}

/// The two rows of contact `c` of the stacked contact Jacobian.
fn contact_rows(jac_all: &DMatrix<f64>, c: usize) -> DMatrix<f64> {
    jac_all.rows(2 * c, 2).into_owned()
}

/// `T = dq/dz`: identity on the independent coordinates, `-J_dep^-1 J_ind`
/// on the dependent ones.
fn tangent_map(jc: &DMatrix<f64>, coords: &PinnedCoordinates) -> Result<DMatrix<f64>, String> {
    let nq = jc.ncols();
    let dep = coords.dependent(nq);
    let r = coords.independent.len();
    let j_dep = DMatrix::from_fn(2, 2, |i, k| jc[(i, dep[k])]);
    let j_ind = DMatrix::from_fn(2, r, |i, k| jc[(i, coords.independent[k])]);
    let t_dep = j_dep.lu().solve(&(-j_ind)).ok_or("the pin does not determine the dependent coordinates (singular contact Jacobian)")?;
    let mut t = DMatrix::zeros(nq, r);
    for (k, &i) in coords.independent.iter().enumerate() {
        t[(i, k)] = 1.0;
    }
    for (a, &i) in dep.iter().enumerate() {
        for k in 0..r {
            t[(i, k)] = t_dep[(a, k)];
        }
    }
    Ok(t)
}

/// The linearization of a pinned model at rest.
#[derive(Clone, Debug)]
pub struct PinnedLinearization {
    pub coords: PinnedCoordinates,
    pub rest: RestingPose,
    /// Continuous-time reduced dynamics: `d/dt x = a x + b du`.
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    /// Contact force `(tangential, normal)` = `rest.force + force_x x + force_u du`.
    pub force_x: DMatrix<f64>,
    pub force_u: DMatrix<f64>,
}

/// Linearize at the resting pose `rest` (which must hold: see
/// [`crate::equilibrium::rest_on_contact`]) with `coords` pinned.
pub fn linearize_at_rest(params: &ParamValues, coords: &PinnedCoordinates, rest: &RestingPose) -> Result<PinnedLinearization, String> {
    let model = params.model();
    coords.check(model)?;
    if rest.contact != coords.contact {
        return Err("the resting pose stands on another contact than the pinned one".into());
    }
    let d = model.dims;
    let (nq, nu) = (d.nq, d.nu);
    let p = params.as_slice();
    let mut f = Functions::new(model)?;
    let (q0, u0) = (&rest.q[..], &rest.u[..]);
    let v0 = vec![0.0; nq];
    let m = dense(&mut f.mass, &[q0, p])?;
    let tau = dense(&mut f.tau, &[q0, &v0, u0, p])?;
    let dtau = dense(&mut f.tau_jac, &[q0, &v0, u0, p])?;
    let jc = contact_rows(&dense(&mut f.jac, &[q0, p])?, coords.contact);
    // The pose must be at rest under the force it claims.
    let lambda0 = DVector::from_row_slice(&rest.force);
    let residual = (&tau + jc.transpose() * &lambda0).amax();
    if residual > 1e-8 * tau.amax().max(1.0) {
        return Err(format!(
            "model {} ({}): the pose is not at rest on contact {}: force residual {residual:e}",
            model.name, model.model_file, model.contact_names[coords.contact]
        ));
    }
    let mut weights = vec![0.0; 2 * d.n_contacts];
    weights[2 * coords.contact] = rest.force[0];
    weights[2 * coords.contact + 1] = rest.force[1];
    let k_lower = dense(&mut f.points_hess, &[q0, p, &weights])?;
    let k = DMatrix::from_fn(nq, nq, |i, j| if i >= j { k_lower[(i, j)] } else { k_lower[(j, i)] });

    // KKT solve for all right-hand sides at once: columns dq, dv, du.
    let mut kkt = DMatrix::zeros(nq + 2, nq + 2);
    kkt.view_mut((0, 0), (nq, nq)).copy_from(&m);
    kkt.view_mut((0, nq), (nq, 2)).copy_from(&(-jc.transpose()));
    kkt.view_mut((nq, 0), (2, nq)).copy_from(&jc);
    let mut rhs = DMatrix::zeros(nq + 2, 2 * nq + nu);
    rhs.view_mut((0, 0), (nq, nq)).copy_from(&(dtau.columns(0, nq) + &k));
    rhs.view_mut((0, nq), (nq, nq)).copy_from(&dtau.columns(nq, nq));
    rhs.view_mut((0, 2 * nq), (nq, nu)).copy_from(&dtau.columns(2 * nq, nu));
    let sol = kkt.lu().solve(&rhs).ok_or("the pinned KKT system is singular")?;
    let (acc, force) = (sol.rows(0, nq), sol.rows(nq, 2));

    let t = tangent_map(&jc, coords)?;
    let ind = &coords.independent;
    let kept = coords.kept();
    let (nk, r) = (kept.len(), ind.len());
    // z-ddot = the independent rows of q-ddot.
    let select = |mat: &DMatrix<f64>| DMatrix::from_fn(r, mat.ncols(), |i, j| mat[(ind[i], j)]);
    let acc = acc.into_owned();
    let acc_q = select(&acc.columns(0, nq).into_owned()) * &t;
    let acc_v = select(&acc.columns(nq, nq).into_owned()) * &t;
    let acc_u = select(&acc.columns(2 * nq, nu).into_owned());
    for &c in &coords.cyclic {
        let col = ind.iter().position(|&i| i == c).expect("checked");
        if acc_q.column(col).amax() > 1e-9 * acc_q.amax().max(1.0) {
            return Err(format!("coordinate {} is declared cyclic but enters the pinned dynamics", model.coordinate_names[c]));
        }
    }
    let kept_cols: Vec<usize> = kept.iter().map(|k| ind.iter().position(|i| i == k).expect("kept is independent")).collect();
    let n = nk + r;
    let mut a = DMatrix::zeros(n, n);
    for (row, &col) in kept_cols.iter().enumerate() {
        a[(row, nk + col)] = 1.0;
    }
    for i in 0..r {
        for (j, &col) in kept_cols.iter().enumerate() {
            a[(nk + i, j)] = acc_q[(i, col)];
        }
        for j in 0..r {
            a[(nk + i, nk + j)] = acc_v[(i, j)];
        }
    }
    let mut b = DMatrix::zeros(n, nu);
    b.view_mut((nk, 0), (r, nu)).copy_from(&acc_u);
    // A brake is not a torque a linear controller may command (its sign
    // follows the joint's rate): its columns are zero, so it stays released.
    let brakes: Vec<usize> = params.model().brakes.iter().map(|br| br.input).collect();
    for &i in &brakes {
        b.column_mut(i).fill(0.0);
    }
    let force = force.into_owned();
    let force_q = force.columns(0, nq) * &t;
    let force_v = force.columns(nq, nq) * &t;
    let mut force_x = DMatrix::zeros(2, n);
    for (j, &col) in kept_cols.iter().enumerate() {
        force_x.set_column(j, &force_q.column(col));
    }
    force_x.view_mut((0, nk), (2, r)).copy_from(&force_v);
    let mut force_u = force.columns(2 * nq, nu).into_owned();
    for &i in &brakes {
        force_u.column_mut(i).fill(0.0);
    }
    Ok(PinnedLinearization { coords: coords.clone(), rest: rest.clone(), a, b, force_x, force_u })
}

/// The pinned dynamics anywhere along a motion (not only at rest), for
/// controllers that track a pinned trajectory.
pub struct PinnedDynamics {
    params: ParamValues,
    coords: PinnedCoordinates,
    /// Where the pinned contact is held.
    anchor: [f64; 2],
    f: Functions,
    points: Evaluator,
}

/// Accelerations of the independent coordinates and the pinned contact's force.
#[derive(Clone, Debug)]
pub struct PinnedAccel {
    pub zdd: Vec<f64>,
    pub force: [f64; 2],
}

impl PinnedDynamics {
    pub fn new(params: &ParamValues, coords: &PinnedCoordinates, anchor: [f64; 2]) -> Result<Self, String> {
        let model = params.model();
        coords.check(model)?;
        let e = |role: &str| model.evaluator(role).map_err(|e| e.to_string());
        Ok(PinnedDynamics {
            params: params.clone(),
            coords: coords.clone(),
            anchor,
            f: Functions::new(model)?,
            points: e("contact_points")?,
        })
    }

    pub fn coords(&self) -> &PinnedCoordinates {
        &self.coords
    }

    /// The full state with the independent coordinates `z` and rates `zd`
    /// (and `q_guess`'s values as the start of the pin's Newton solve).
    pub fn full_state(&mut self, q_guess: &[f64], z: &[f64], zd: &[f64]) -> Result<Vec<f64>, String> {
        let p = self.params.as_slice().to_vec();
        let nq = q_guess.len();
        let dep = self.coords.dependent(nq);
        let c = self.coords.contact;
        let mut q = q_guess.to_vec();
        for (k, &i) in self.coords.independent.iter().enumerate() {
            q[i] = z[k];
        }
        for _ in 0..50 {
            let pts = dense(&mut self.points, &[&q, &p])?;
            let r = DVector::from_vec(vec![pts[(2 * c, 0)] - self.anchor[0], pts[(2 * c + 1, 0)] - self.anchor[1]]);
            if r.amax() <= 1e-13 {
                break;
            }
            let jac = dense(&mut self.f.jac, &[&q, &p])?;
            let j_dep = DMatrix::from_fn(2, 2, |a, b| jac[(2 * c + a, dep[b])]);
            let step = j_dep.lu().solve(&r).ok_or("the pin does not determine the dependent coordinates")?;
            for (a, &i) in dep.iter().enumerate() {
                q[i] -= step[a];
            }
        }
        let jc = contact_rows(&dense(&mut self.f.jac, &[&q, &p])?, c);
        let t = tangent_map(&jc, &self.coords)?;
        let v = &t * DVector::from_row_slice(zd);
        q.extend(v.iter());
        Ok(q)
    }

    /// Accelerations and contact force at a full pinned state under `u`.
    pub fn accel(&mut self, state: &[f64], u: &[f64]) -> Result<PinnedAccel, String> {
        let nq = state.len() / 2;
        let (q, v) = (&state[..nq], &state[nq..]);
        let p = self.params.as_slice().to_vec();
        let c = self.coords.contact;
        let m = dense(&mut self.f.mass, &[q, &p])?;
        let tau = dense(&mut self.f.tau, &[q, v, u, &p])?;
        let jc = contact_rows(&dense(&mut self.f.jac, &[q, &p])?, c);
        // d(J v)/dq . v is the J-dot v term of the pinned acceleration.
        let jv = contact_rows(&dense(&mut self.f.vel_jac, &[q, v, &p])?, c).columns(0, nq) * DVector::from_row_slice(v);
        let mut kkt = DMatrix::zeros(nq + 2, nq + 2);
        kkt.view_mut((0, 0), (nq, nq)).copy_from(&m);
        kkt.view_mut((0, nq), (nq, 2)).copy_from(&(-jc.transpose()));
        kkt.view_mut((nq, 0), (2, nq)).copy_from(&jc);
        let mut rhs = DVector::zeros(nq + 2);
        rhs.rows_mut(0, nq).copy_from(&tau.column(0));
        rhs[nq] = -jv[0];
        rhs[nq + 1] = -jv[1];
        let sol = kkt.lu().solve(&rhs).ok_or("the pinned KKT system is singular")?;
        Ok(PinnedAccel { zdd: self.coords.independent.iter().map(|&i| sol[i]).collect(), force: [sol[nq], sol[nq + 1]] })
    }
}
