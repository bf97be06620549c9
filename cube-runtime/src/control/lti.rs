//! Linear time-invariant pieces of the controllers, on nalgebra: the
//! zero-order-hold discretization and the discrete algebraic Riccati
//! equation with its LQR gain.

use nalgebra::DMatrix;

/// Zero-order-hold discretization of `xdot = A x + B u` over `dt`: the
/// exponential of the augmented matrix `[[A, B], [0, 0]] dt`.
pub fn discretize_zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt));
    let e = aug.exp();
    (e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned())
}

/// The stabilizing solution of the discrete algebraic Riccati equation
/// `P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA`, by fixed-point iteration from
/// `P = Q`, and the gain `K = (R + B'PB)^-1 B'PA` (so `u = -K x`). `None`
/// when the iteration does not converge (an unstabilizable pair).
pub fn dare(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let gain = |p: &DMatrix<f64>| -> Option<DMatrix<f64>> {
        let btp = b.transpose() * p;
        (r + &btp * b).lu().solve(&(&btp * a))
    };
    let mut p = q.clone();
    for _ in 0..100_000 {
        let k = gain(&p)?;
        let next = q + a.transpose() * &p * a - a.transpose() * (&p * b) * &k;
        let change = (&next - &p).amax();
        p = next;
        if !change.is_finite() {
            return None;
        }
        if change <= 1e-12 * p.amax().max(1.0) {
            let k = gain(&p)?;
            return Some((p, k));
        }
    }
    None
}

/// `P - (Q + A'PA - A'PB (R + B'PB)^-1 B'PA)`: zero at a solution.
pub fn riccati_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, p: &DMatrix<f64>) -> f64 {
    let btp = b.transpose() * p;
    let Some(k) = (r + &btp * b).lu().solve(&(&btp * a)) else { return f64::INFINITY };
    (p - (q + a.transpose() * p * a - a.transpose() * (p * b) * k)).amax()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_discretization_solves_the_ode_over_a_step() {
        // A damped oscillator with an input: d/dt (x, v) = (v, -4x - 0.3v + u).
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, -0.3]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let dt = 0.05;
        let (ad, bd) = discretize_zoh(&a, &b, dt);
        // Integrate the ODE from x0 under a constant u with RK4 at a fine step.
        let (x0, u) = (nalgebra::DVector::from_vec(vec![0.3, -0.2]), 0.7);
        let f = |x: &nalgebra::DVector<f64>| &a * x + &b * u;
        let mut x = x0.clone();
        let n = 2000;
        let h = dt / n as f64;
        for _ in 0..n {
            let k1 = f(&x);
            let k2 = f(&(&x + &k1 * (h / 2.0)));
            let k3 = f(&(&x + &k2 * (h / 2.0)));
            let k4 = f(&(&x + &k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        let zoh = &ad * &x0 + &bd * u;
        assert!((zoh - x).amax() < 1e-12);
    }

    #[test]
    fn the_riccati_solution_satisfies_its_equation() {
        let (ad, bd) = discretize_zoh(&DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]), &DMatrix::from_row_slice(2, 1, &[0.0, 1.0]), 0.1);
        assert!((ad[(0, 1)] - 0.1).abs() < 1e-14 && (bd[(0, 0)] - 0.005).abs() < 1e-14);
        let (q, r) = (DMatrix::identity(2, 2), DMatrix::identity(1, 1));
        let (p, k) = dare(&ad, &bd, &q, &r).unwrap();
        assert!(riccati_residual(&ad, &bd, &q, &r, &p) < 1e-9);
        // The gain stabilizes the double integrator.
        let closed = &ad - &bd * &k;
        assert!(closed.complex_eigenvalues().iter().all(|l| l.norm() < 1.0));
    }
}
