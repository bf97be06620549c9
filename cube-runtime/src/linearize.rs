//! Linearization of a model pinned at one contact point, from its generated
//! functions and their exact derivatives.
//!
//! With contact `c` held fixed (`p_c(q) = const`), the motion lives in the
//! null space of that contact's Jacobian `J_c`. At an equilibrium
//! `(q0, v = 0, u0)` with contact force `lambda0`, the first-order dynamics
//! follow from the KKT system
//!
//! ```text
//! [ M    -J_c' ] [ d vdot   ]   [ (tau_q + K) dq + tau_v dv + tau_u du ]
//! [ J_c   0    ] [ d lambda ] = [ 0                                     ]
//! ```
//!
//! where `K = d(J_c(q)' lambda0)/dq` is the Hessian of `lambda0 . p_c(q)`
//! (the generated `contact_points_hess`). With an orthonormal basis `Z` of
//! the null space, the reduced state is `(z, zdot) = (Z'dq, Z'dv)` and the
//! contact force is an affine function of reduced state and input: the
//! friction cone becomes a linear constraint of the MPC.

use crate::dense::Mat;
use crate::function::Evaluator;
use crate::model::ModelInfo;

#[derive(Clone, Debug)]
pub struct PinnedLinearization {
    pub q0: Vec<f64>,
    pub u0: Vec<f64>,
    /// Orthonormal basis of the pinned motions (nq x nr).
    pub basis: Mat,
    /// Continuous-time reduced dynamics: d/dt (z, zdot) = a (z, zdot) + b du.
    pub a: Mat,
    pub b: Mat,
    /// Contact force (tangential, normal) at the equilibrium.
    pub force0: [f64; 2],
    /// d force / d (z, zdot) (2 x 2nr) and d force / d u (2 x nu).
    pub force_x: Mat,
    pub force_u: Mat,
}

/// Evaluate a single-output function and return its output as a dense matrix.
pub fn dense_output(ev: &mut Evaluator, inputs: &[&[f64]]) -> Result<Mat, String> {
    let spec = ev.spec();
    let sp = spec.outputs[0].sparsity;
    let mut nz = vec![0.0; sp.nnz()];
    ev.eval(inputs, &mut [&mut nz]).map_err(|e| e.to_string())?;
    let mut dense = vec![0.0; sp.numel()];
    sp.to_dense_column_major(&nz, &mut dense);
    Ok(Mat::from_column_major(sp.nrow, sp.ncol, &dense))
}

/// Orthonormal basis of the null space of `j` (rows independent).
pub fn null_space(j: &Mat) -> Result<Mat, String> {
    let n = j.cols;
    let jjt = j * &j.transpose();
    let proj_part = j
        .transpose()
        .matmul_solve(&jjt, j)
        .ok_or("contact Jacobian rows are dependent")?;
    let proj = &Mat::identity(n) - &proj_part;
    let mut basis: Vec<Vec<f64>> = vec![];
    for col in 0..n {
        let mut v: Vec<f64> = (0..n).map(|i| proj[(i, col)]).collect();
        for b in &basis {
            let d: f64 = v.iter().zip(b).map(|(x, y)| x * y).sum();
            for (x, y) in v.iter_mut().zip(b) {
                *x -= d * y;
            }
        }
        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 1e-8 {
            basis.push(v.iter().map(|x| x / norm).collect());
        }
    }
    let r = n - j.rows;
    if basis.len() != r {
        return Err(format!(
            "null space has dimension {}, expected {r}",
            basis.len()
        ));
    }
    let mut z = Mat::zeros(n, r);
    for (k, b) in basis.iter().enumerate() {
        for i in 0..n {
            z[(i, k)] = b[i];
        }
    }
    Ok(z)
}

impl Mat {
    /// `self * a^-1 * b`.
    fn matmul_solve(&self, a: &Mat, b: &Mat) -> Option<Mat> {
        a.solve(b).map(|x| self * &x)
    }
}

/// Linearize with contact `contact` pinned, at `(q0, v = 0, u0)`, which must
/// be an equilibrium that the pinned contact's force alone can hold.
pub fn linearize_pinned(
    model: &'static ModelInfo,
    params: &[f64],
    q0: &[f64],
    u0: &[f64],
    contact: usize,
) -> Result<PinnedLinearization, String> {
    let d = model.dims;
    if q0.len() != d.nq || u0.len() != d.nu || contact >= d.n_contacts {
        return Err("linearize_pinned: wrong q0/u0 length or contact index".into());
    }
    model.validate_params(params).map_err(|e| e.to_string())?;
    let f = |role: &str| model.evaluator(role).map_err(|e| e.to_string());
    let nq = d.nq;
    let v0 = vec![0.0; nq];
    let m = dense_output(&mut f("mass_matrix")?, &[q0, params])?;
    let tau = dense_output(&mut f("tau")?, &[q0, &v0, u0, params])?;
    let dtau = dense_output(&mut f("tau_jac")?, &[q0, &v0, u0, params])?;
    let jac_all = dense_output(&mut f("contact_jacobian")?, &[q0, params])?;
    let jc = jac_all.block(2 * contact, 2 * contact + 2, 0, nq);

    // Equilibrium force: J_c' lambda0 = -tau.
    let jjt = &jc * &jc.transpose();
    let rhs = &jc * &tau;
    let lambda0 = jjt
        .solve(&rhs.scale(-1.0))
        .ok_or("contact Jacobian is singular")?;
    let residual = &tau + &(&jc.transpose() * &lambda0);
    if residual.max_abs() > 1e-8 * tau.max_abs().max(1.0) {
        return Err(format!(
            "(q0, u0) is not an equilibrium held by contact {contact}: residual {:e}",
            residual.max_abs()
        ));
    }
    let force0 = [lambda0[(0, 0)], lambda0[(1, 0)]];

    // K = d(J_c' lambda0)/dq from the generated Hessian of weights . points.
    let mut weights = vec![0.0; 2 * d.n_contacts];
    weights[2 * contact] = force0[0];
    weights[2 * contact + 1] = force0[1];
    let k_lower = dense_output(&mut f("contact_points_hess")?, &[q0, params, &weights])?;
    let mut k = k_lower.clone();
    for i in 0..nq {
        for j in 0..i {
            k[(j, i)] = k_lower[(i, j)];
        }
    }

    // KKT solve for all right-hand sides at once: columns dq, dv, du.
    let nu = d.nu;
    let mut kkt = Mat::zeros(nq + 2, nq + 2);
    kkt.set_block(0, 0, &m);
    kkt.set_block(0, nq, &jc.transpose().scale(-1.0));
    kkt.set_block(nq, 0, &jc);
    let tau_q = &dtau.block(0, nq, 0, nq) + &k;
    let tau_v = dtau.block(0, nq, nq, 2 * nq);
    let tau_u = dtau.block(0, nq, 2 * nq, 2 * nq + nu);
    let mut rhs = Mat::zeros(nq + 2, 2 * nq + nu);
    rhs.set_block(0, 0, &tau_q);
    rhs.set_block(0, nq, &tau_v);
    rhs.set_block(0, 2 * nq, &tau_u);
    let sol = kkt.solve(&rhs).ok_or("pinned KKT system is singular")?;
    let (acc, force) = (
        sol.block(0, nq, 0, 2 * nq + nu),
        sol.block(nq, nq + 2, 0, 2 * nq + nu),
    );

    let z = null_space(&jc)?;
    let r = z.cols;
    let zt = z.transpose();
    let mut a = Mat::zeros(2 * r, 2 * r);
    a.set_block(0, r, &Mat::identity(r));
    a.set_block(r, 0, &(&(&zt * &acc.block(0, nq, 0, nq)) * &z));
    a.set_block(r, r, &(&(&zt * &acc.block(0, nq, nq, 2 * nq)) * &z));
    let mut b = Mat::zeros(2 * r, nu);
    b.set_block(r, 0, &(&zt * &acc.block(0, nq, 2 * nq, 2 * nq + nu)));
    let mut force_x = Mat::zeros(2, 2 * r);
    force_x.set_block(0, 0, &(&force.block(0, 2, 0, nq) * &z));
    force_x.set_block(0, r, &(&force.block(0, 2, nq, 2 * nq) * &z));
    let force_u = force.block(0, 2, 2 * nq, 2 * nq + nu);
    Ok(PinnedLinearization {
        q0: q0.to_vec(),
        u0: u0.to_vec(),
        basis: z,
        a,
        b,
        force0,
        force_x,
        force_u,
    })
}

impl PinnedLinearization {
    /// Reduced state (z, zdot) of a full state (q, v).
    pub fn reduce(&self, state: &[f64], out: &mut [f64]) {
        let (nq, r) = (self.basis.rows, self.basis.cols);
        for k in 0..r {
            let mut z = 0.0;
            let mut zd = 0.0;
            for i in 0..nq {
                z += self.basis[(i, k)] * (state[i] - self.q0[i]);
                zd += self.basis[(i, k)] * state[nq + i];
            }
            out[k] = z;
            out[r + k] = zd;
        }
    }
}
