//! Lemke's complementary pivoting method for the linear complementarity
//! problem `w = A z + b, z >= 0, w >= 0, z'w = 0`: the simulator's contact
//! solver, in a module of its own (see the simulator's docs for the LCP it
//! poses and why the attempts are chained).

use std::fmt;

use super::LCP_ATTEMPTS;

/// Why Lemke's method stopped without a solution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LcpFailure {
    /// No pivot row for the entering variable (secondary ray).
    Ray,
    /// The pivot limit was reached.
    PivotLimit { limit: usize },
    /// The returned point violates the LCP by more than the tolerance.
    Inaccurate { residual: f64 },
    /// The data or the tableau is not finite.
    NonFinite,
    /// The problem is larger than the solver was sized for, or inconsistent.
    Dimension { n: usize, capacity: usize },
}

impl fmt::Display for LcpFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LcpFailure::Ray => write!(f, "ray termination (no pivot row)"),
            LcpFailure::PivotLimit { limit } => write!(f, "pivot limit {limit} reached"),
            LcpFailure::Inaccurate { residual } => {
                write!(f, "returned point has residual {residual:.3e}")
            }
            LcpFailure::NonFinite => write!(f, "non-finite data or tableau"),
            LcpFailure::Dimension { n, capacity } => {
                write!(f, "LCP of size {n} for a solver of capacity {capacity}")
            }
        }
    }
}

/// Default of [`Lemke::pivot_tol`].
pub const PIVOT_TOL: f64 = 1e-9;
/// Default of [`Lemke::tie_tol`].
pub const TIE_TOL: f64 = 1e-9;

/// Result of a successful [`Lemke::solve`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LcpStats {
    pub pivots: usize,
    /// [`lcp_residual`] at the returned point.
    pub residual: f64,
}

/// Result of a successful [`Lemke::solve_robust`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustLcpStats {
    /// Pivots of all attempts.
    pub pivots: usize,
    pub residual: f64,
    /// Failed attempts before the successful one.
    pub retries: usize,
    /// The successful attempt was the regularized one.
    pub regularized: bool,
}

/// Lemke's complementary pivoting method for `w = A z + b, z >= 0, w >= 0,
/// z'w = 0`, with covering vector `e = 1` and a lexicographic ratio test.
///
/// The dense tableau `[I, -A, -e, b]` is allocated once for the largest size;
/// [`Lemke::solve`] does not allocate.
#[derive(Clone, Debug)]
pub struct Lemke {
    capacity: usize,
    tab: Vec<f64>,
    basis: Vec<usize>,
    cand: Vec<usize>,
    cover: Vec<f64>,
    lu: Vec<f64>,
    xr: Vec<f64>,
    zr: Vec<f64>,
    pivots: usize,
    /// Pivot candidates at most this times the column's largest entry are
    /// treated as zero.
    pub pivot_tol: f64,
    /// Ratios (and lexicographic keys) within this relative distance
    /// (`tie_tol * (1 + |min|)`) are ties.
    pub tie_tol: f64,
}

impl Lemke {
    /// A solver for LCPs of size up to `capacity`.
    pub fn new(capacity: usize) -> Self {
        Lemke {
            capacity,
            tab: vec![0.0; capacity * (2 * capacity + 2)],
            basis: vec![0; capacity],
            cand: Vec::with_capacity(capacity),
            cover: vec![1.0; capacity],
            lu: vec![0.0; capacity * capacity],
            xr: vec![0.0; capacity],
            zr: vec![0.0; capacity],
            pivots: 0,
            pivot_tol: PIVOT_TOL,
            tie_tol: TIE_TOL,
        }
    }

    /// Pivots of the last solve, successful or not.
    pub fn last_pivots(&self) -> usize {
        self.pivots
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Solve the LCP with `a` (`n x n`, row-major) and `b`; `z` receives the
    /// solution. `tol` bounds the residual ([`lcp_residual`]) relative to
    /// `1 + max(-b)`; a point above it is an error, never returned.
    pub fn solve(
        &mut self,
        a: &[f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len().min(self.capacity);
        self.cover[..n].fill(1.0);
        self.solve_covered(a, b, z, max_pivots, tol)
    }

    /// [`Lemke::solve`] with the covering vector `d > 0` (the column of the
    /// artificial variable `z0`): a different path to a solution, for a
    /// retry after a numerical failure. `d` is copied.
    pub fn solve_with_cover(
        &mut self,
        a: &[f64],
        b: &[f64],
        d: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len();
        if n > self.capacity || d.len() != n {
            return Err(LcpFailure::Dimension {
                n,
                capacity: self.capacity,
            });
        }
        if d.iter().any(|&x| !(x > 0.0 && x.is_finite())) {
            return Err(LcpFailure::NonFinite);
        }
        self.cover[..n].copy_from_slice(d);
        self.solve_covered(a, b, z, max_pivots, tol)
    }

    fn solve_covered(
        &mut self,
        a: &[f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
    ) -> Result<LcpStats, LcpFailure> {
        let n = b.len();
        self.pivots = 0;
        if n > self.capacity || a.len() != n * n || z.len() != n {
            return Err(LcpFailure::Dimension {
                n,
                capacity: self.capacity,
            });
        }
        z.fill(0.0);
        if n == 0 {
            return Ok(LcpStats {
                pivots: 0,
                residual: 0.0,
            });
        }
        if a.iter().chain(b).any(|x| !x.is_finite()) {
            return Err(LcpFailure::NonFinite);
        }
        // z = 0 solves it when b >= 0. Otherwise the row of the largest
        // -b_i / d_i leaves first; among ties the largest index keeps the
        // tableau lexicographically positive.
        if b.iter().all(|&x| x >= 0.0) {
            return Ok(LcpStats {
                pivots: 0,
                residual: 0.0,
            });
        }
        let d = &self.cover[..n];
        let mut r = 0;
        for i in 1..n {
            if -b[i] / d[i] >= -b[r] / d[r] {
                r = i;
            }
        }
        let s = 2 * n + 2;
        let (z0, rhs) = (2 * n, 2 * n + 1);
        for (i, row) in self.tab[..n * s].chunks_exact_mut(s).enumerate() {
            row.fill(0.0);
            row[i] = 1.0;
            for (t, &aij) in row[n..2 * n].iter_mut().zip(&a[i * n..(i + 1) * n]) {
                *t = -aij;
            }
            row[z0] = -self.cover[i];
            row[rhs] = b[i];
            self.basis[i] = i;
        }
        self.pivot(n, r, z0);
        let mut leaving = self.basis[r];
        self.basis[r] = z0;
        let mut entering = leaving + n;
        self.pivots = 1;
        loop {
            if self.pivots >= max_pivots {
                return Err(LcpFailure::PivotLimit { limit: max_pivots });
            }
            let row = self.ratio_test(n, entering)?;
            self.pivot(n, row, entering);
            self.pivots += 1;
            leaving = self.basis[row];
            self.basis[row] = entering;
            if leaving == z0 {
                break;
            }
            entering = if leaving < n {
                leaving + n
            } else {
                leaving - n
            };
        }
        for i in 0..n {
            let var = self.basis[i];
            if (n..2 * n).contains(&var) {
                z[var - n] = self.tab[i * s + rhs].max(0.0);
            }
        }
        let mut residual = lcp_residual(a, b, z);
        if residual > 0.0 && self.refine(n, a, b) {
            let refined = lcp_residual(a, b, &self.zr[..n]);
            if refined < residual || residual.is_nan() {
                residual = refined;
                z.copy_from_slice(&self.zr[..n]);
            }
        }
        // Rows with a large positive b (contacts far away) only loosen a
        // scale based on |b|: measure against what z has to compensate.
        let scale = 1.0 + b.iter().fold(0.0f64, |m, &x| m.max(-x));
        if residual.is_nan() || residual > tol * scale {
            return Err(if residual.is_finite() {
                LcpFailure::Inaccurate { residual }
            } else {
                LcpFailure::NonFinite
            });
        }
        Ok(LcpStats {
            pivots: self.pivots,
            residual,
        })
    }

    /// The simulator's attempt chain ([`LCP_ATTEMPTS`] pivot paths, see the
    /// module docs): covering vector 1; a perturbed covering vector; tight
    /// tolerances; `a + eps max(1, max diag a) I` (which changes `a`). The
    /// error carries the last failure and the pivots of all attempts.
    pub fn solve_robust(
        &mut self,
        a: &mut [f64],
        b: &[f64],
        z: &mut [f64],
        max_pivots: usize,
        tol: f64,
        regularization: f64,
    ) -> Result<RobustLcpStats, (LcpFailure, usize)> {
        let n = b.len();
        if n > self.capacity {
            return Err((
                LcpFailure::Dimension {
                    n,
                    capacity: self.capacity,
                },
                0,
            ));
        }
        let mut stats = RobustLcpStats {
            pivots: 0,
            residual: 0.0,
            retries: 0,
            regularized: false,
        };
        let mut failure = LcpFailure::Ray;
        for attempt in 0..LCP_ATTEMPTS {
            let result = match attempt {
                0 => self.solve(a, b, z, max_pivots, tol),
                1 => {
                    for (i, d) in self.cover[..n].iter_mut().enumerate() {
                        *d = 1.0 + 0.5 * ((i as f64 + 1.0) * 0.618_033_988_749_894_9).fract();
                    }
                    self.solve_covered(a, b, z, max_pivots, tol)
                }
                2 => {
                    let saved = (self.pivot_tol, self.tie_tol);
                    (self.pivot_tol, self.tie_tol) = (1e-12, 1e-13);
                    let r = self.solve(a, b, z, max_pivots, tol);
                    (self.pivot_tol, self.tie_tol) = saved;
                    r
                }
                _ => {
                    stats.regularized = true;
                    let dmax = (0..n).fold(1.0f64, |m, i| m.max(a[i * n + i].abs()));
                    for i in 0..n {
                        a[i * n + i] += regularization * dmax;
                    }
                    self.solve(a, b, z, max_pivots, tol)
                }
            };
            stats.pivots += self.pivots;
            match result {
                Ok(s) => {
                    stats.residual = s.residual;
                    return Ok(stats);
                }
                Err(f) => {
                    failure = f;
                    stats.retries += 1;
                }
            }
        }
        Err((failure, stats.pivots))
    }

    /// Recompute the basic variables of the final basis from the original
    /// data (`B x_B = b`, Gaussian elimination with partial pivoting) into
    /// `zr`: this removes the round-off the tableau gathered along the path.
    /// False when the basis matrix is numerically singular.
    ///
    /// Written out rather than nalgebra's `LU` (measured this session):
    /// `LU::new` allocates its permutation on every call, and a step must
    /// not allocate; and a version on nalgebra's in-place views, which
    /// takes the first of equal pivots and sums the back-substitution by
    /// columns, changed the simulator's bits (the jump-up's closed loop: 922
    /// of its trajectory's cells in the last digits, up to 1e-9), so every
    /// closed-loop number of the README would have to be re-measured for no
    /// gain in accuracy.
    fn refine(&mut self, n: usize, a: &[f64], b: &[f64]) -> bool {
        let lu = &mut self.lu[..n * n];
        for (i, row) in lu.chunks_exact_mut(n).enumerate() {
            for (k, e) in row.iter_mut().enumerate() {
                let var = self.basis[k];
                *e = if var < n {
                    if var == i {
                        1.0
                    } else {
                        0.0
                    }
                } else if var < 2 * n {
                    -a[i * n + var - n]
                } else {
                    -self.cover[i]
                };
            }
        }
        let x = &mut self.xr[..n];
        x.copy_from_slice(b);
        let norm = lu.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for k in 0..n {
            let p = (k..n)
                .max_by(|&i, &j| lu[i * n + k].abs().total_cmp(&lu[j * n + k].abs()))
                .unwrap_or(k);
            let pivot = lu[p * n + k].abs();
            if pivot.is_nan() || pivot <= 1e-13 * norm {
                return false;
            }
            if p != k {
                for j in 0..n {
                    lu.swap(k * n + j, p * n + j);
                }
                x.swap(k, p);
            }
            let piv = lu[k * n + k];
            for i in k + 1..n {
                let f = lu[i * n + k] / piv;
                if f != 0.0 {
                    for j in k..n {
                        lu[i * n + j] -= f * lu[k * n + j];
                    }
                    x[i] -= f * x[k];
                }
            }
        }
        for k in (0..n).rev() {
            let mut v = x[k];
            for j in k + 1..n {
                v -= lu[k * n + j] * x[j];
            }
            x[k] = v / lu[k * n + k];
        }
        let zr = &mut self.zr[..n];
        zr.fill(0.0);
        for (k, &xk) in x.iter().enumerate() {
            let var = self.basis[k];
            if (n..2 * n).contains(&var) {
                zr[var - n] = xk.max(0.0);
            }
        }
        zr.iter().all(|v| v.is_finite())
    }

    /// Row of the entering column `col` that leaves: minimum ratio, ties
    /// resolved in favour of `z0`, then lexicographically on `B^-1`, then
    /// by the largest pivot.
    fn ratio_test(&mut self, n: usize, col: usize) -> Result<usize, LcpFailure> {
        let s = 2 * n + 2;
        let (z0, rhs) = (2 * n, 2 * n + 1);
        let tab = &self.tab[..n * s];
        let colmax = tab
            .chunks_exact(s)
            .fold(0.0f64, |m, row| m.max(row[col].abs()));
        if !colmax.is_finite() {
            return Err(LcpFailure::NonFinite);
        }
        if colmax == 0.0 {
            return Err(LcpFailure::Ray);
        }
        let ptol = self.pivot_tol * colmax;
        let mut rmin = f64::INFINITY;
        for row in tab.chunks_exact(s) {
            if row[col] > ptol {
                rmin = rmin.min(row[rhs].max(0.0) / row[col]);
            }
        }
        if !rmin.is_finite() {
            return Err(LcpFailure::Ray);
        }
        let rtol = self.tie_tol * (1.0 + rmin);
        self.cand.clear();
        for (i, row) in tab.chunks_exact(s).enumerate() {
            if row[col] > ptol && row[rhs].max(0.0) / row[col] <= rmin + rtol {
                self.cand.push(i);
            }
        }
        if self.cand.len() > 1 {
            if let Some(&i) = self.cand.iter().find(|&&i| self.basis[i] == z0) {
                return Ok(i);
            }
            for j in 0..n {
                let key = |i: usize| tab[i * s + j] / tab[i * s + col];
                let best = self.cand.iter().fold(f64::INFINITY, |m, &i| m.min(key(i)));
                let ktol = self.tie_tol * (1.0 + best.abs());
                self.cand.retain(|&i| key(i) <= best + ktol);
                if self.cand.len() == 1 {
                    break;
                }
            }
        }
        let best = self
            .cand
            .iter()
            .copied()
            .max_by(|&i, &k| tab[i * s + col].total_cmp(&tab[k * s + col]))
            .ok_or(LcpFailure::Ray)?;
        Ok(best)
    }

    fn pivot(&mut self, n: usize, r: usize, c: usize) {
        let s = 2 * n + 2;
        let tab = &mut self.tab[..n * s];
        let (before, rest) = tab.split_at_mut(r * s);
        let (prow, after) = rest.split_at_mut(s);
        let inv = 1.0 / prow[c];
        prow.iter_mut().for_each(|x| *x *= inv);
        prow[c] = 1.0;
        for row in before.chunks_exact_mut(s).chain(after.chunks_exact_mut(s)) {
            let f = row[c];
            if f != 0.0 {
                row.iter_mut()
                    .zip(prow.iter())
                    .for_each(|(x, &p)| *x -= f * p);
                row[c] = 0.0;
            }
        }
    }
}

/// `max_i max(-w_i, -z_i, min(z_i, w_i))` with `w = A z + b`.
pub fn lcp_residual(a: &[f64], b: &[f64], z: &[f64]) -> f64 {
    let n = b.len();
    let mut res = 0.0f64;
    for i in 0..n {
        let w = b[i]
            + a[i * n..(i + 1) * n]
                .iter()
                .zip(z)
                .map(|(x, y)| x * y)
                .sum::<f64>();
        // f64::max drops a NaN: test the operands themselves.
        if w.is_nan() || z[i].is_nan() {
            return f64::NAN;
        }
        let r = (-w).max(-z[i]).max(z[i].min(w));
        res = res.max(r);
    }
    res
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    fn solve(a: &[f64], b: &[f64]) -> Result<Vec<f64>, LcpFailure> {
        let n = b.len();
        let mut lemke = Lemke::new(n);
        let mut z = vec![0.0; n];
        lemke.solve(a, b, &mut z, 100, 1e-10).map(|_| z)
    }

    #[test]
    fn a_positive_definite_lcp_is_solved_to_its_complementary_point() {
        // w = A z + b with A = [[2, 1], [1, 2]], b = (-1, -1): z = (1/3, 1/3), w = 0.
        let a = [2.0, 1.0, 1.0, 2.0];
        let b = [-1.0, -1.0];
        let z = solve(&a, &b).unwrap();
        assert!((z[0] - 1.0 / 3.0).abs() < 1e-12 && (z[1] - 1.0 / 3.0).abs() < 1e-12, "{z:?}");
        assert!(lcp_residual(&a, &b, &z) < 1e-12);
        // b >= 0: z = 0 at once (w = b).
        assert_eq!(solve(&a, &[1.0, 0.0]).unwrap(), vec![0.0, 0.0]);
    }

    #[test]
    fn one_side_active_and_a_degenerate_tie_are_solved() {
        // A = I, b = (-2, 3): z = (2, 0), w = (0, 3).
        let a = [1.0, 0.0, 0.0, 1.0];
        let z = solve(&a, &[-2.0, 3.0]).unwrap();
        assert_eq!(z, vec![2.0, 0.0]);
        // Two equal entries of b: a tie in the ratio test, broken
        // lexicographically without cycling.
        let a = [1.0, 1.0, 1.0, 1.0];
        let b = [-1.0, -1.0];
        let z = solve(&a, &b).unwrap();
        assert!(lcp_residual(&a, &b, &z) < 1e-12, "{z:?}");
    }

    #[test]
    fn an_infeasible_lcp_ends_on_a_secondary_ray() {
        // w = -z - 1 >= 0 has no z >= 0.
        match solve(&[-1.0], &[-1.0]) {
            Err(LcpFailure::Ray) => {}
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_residual_measures_each_condition() {
        let a = [1.0];
        assert_eq!(lcp_residual(&a, &[-1.0], &[1.0]), 0.0);
        assert_eq!(lcp_residual(&a, &[-1.0], &[0.0]), 1.0, "w = -1 < 0");
        assert_eq!(lcp_residual(&a, &[1.0], &[2.0]), 2.0, "z and w both positive");
        assert!(lcp_residual(&a, &[f64::NAN], &[0.0]).is_nan());
    }

    fn check_solution(a: &[f64], b: &[f64], z: &[f64]) -> f64 {
        lcp_residual(a, b, z)
    }

    #[test]
    fn lemke_solves_random_positive_definite_lcps() {
        let mut rng = SplitMix64::new(7);
        let mut lemke = Lemke::new(12);
        for trial in 0..200 {
            let n = 1 + trial % 12;
            // A = R R' + 0.1 I (a P-matrix: unique solution).
            let r: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| r[i * n + k] * r[j * n + k]).sum::<f64>()
                        + if i == j { 0.1 } else { 0.0 };
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut z = vec![0.0; n];
            let stats = lemke.solve(&a, &b, &mut z, 1000, 1e-9).unwrap();
            assert!(
                check_solution(&a, &b, &z) < 1e-12,
                "trial {trial}: residual {}",
                stats.residual
            );
        }
    }

    #[test]
    fn lemke_handles_degenerate_and_reports_rays() {
        let mut lemke = Lemke::new(4);
        // Degenerate: two identical rows, zero entries in b.
        let a = [1.0, 1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let b = [-1.0, -1.0, 0.0];
        let mut z = [0.0; 3];
        lemke.solve(&a, &b, &mut z, 100, 1e-9).unwrap();
        assert!(lcp_residual(&a, &b, &z) < 1e-14);
        assert!((z[0] + z[1] - 1.0).abs() < 1e-14);
        // b >= 0: zero pivots.
        assert_eq!(
            lemke
                .solve(&a, &[1.0, 0.0, 2.0], &mut z, 100, 1e-9)
                .unwrap()
                .pivots,
            0
        );
        // Infeasible: w = -z - 1 >= 0 has no solution.
        assert_eq!(
            lemke.solve(&[-1.0], &[-1.0], &mut z[..1], 100, 1e-9),
            Err(LcpFailure::Ray)
        );
        // Too large.
        assert!(matches!(
            lemke.solve(&[0.0; 25], &[0.0; 5], &mut [0.0; 5], 100, 1e-9),
            Err(LcpFailure::Dimension { .. })
        ));
        assert_eq!(
            lemke.solve(&[f64::NAN], &[-1.0], &mut z[..1], 100, 1e-9),
            Err(LcpFailure::NonFinite)
        );
    }

    #[test]
    fn lemke_solves_a_stewart_trinkle_block() {
        // One contact, unit mass point, sliding at vt = 1 while pressed down:
        // pn = 1 (from vn = -1), friction saturates at mu pn against the slide.
        let mu = 0.3;
        // z = (pn, b+, b-, gamma); A = [[1,0,0,0],[0,1,-1,1],[0,-1,1,1],[mu,-1,-1,0]].
        let a = [
            1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 1.0, 0.0, -1.0, 1.0, 1.0, mu, -1.0, -1.0, 0.0,
        ];
        let b = [-1.0, 1.0, -1.0, 0.0];
        let mut lemke = Lemke::new(4);
        let mut z = [0.0; 4];
        lemke.solve(&a, &b, &mut z, 100, 1e-12).unwrap();
        assert!((z[0] - 1.0).abs() < 1e-14);
        assert!(z[1].abs() < 1e-14 && (z[2] - mu).abs() < 1e-14);
        assert!(
            (z[3] - (1.0 - mu)).abs() < 1e-14,
            "gamma = remaining slide speed {}",
            z[3]
        );
        // Pressed harder: sticks (b- - b+ = 1 cancels vt, below mu pn = 1.5).
        let b = [-5.0, 1.0, -1.0, 0.0];
        lemke.solve(&a, &b, &mut z, 100, 1e-12).unwrap();
        assert!((z[2] - z[1] - 1.0).abs() < 1e-14 && z[3].abs() < 1e-14);
    }

    /// Recorded from a simulation: four contacts of one rigid planar body
    /// (rank-3 Jacobian), two touching, two 1 m away; sliding. With the
    /// tolerances 1e-11 / 1e-12 the tableau path ends on a ray.
    #[rustfmt::skip]
    const DEGENERATE_A: [f64; 256] = [
        1.4999975221540764, 1.4999999999938596, 0.5000024779959238, 0.5000000000061404,
        0.4999999999938595, -0.49999752200407616, -0.4999999999938595, 0.49999752200407616,
        -0.4999999999938595, 0.49999752200407616, 0.4999999999938595, -0.49999752200407616,
        0.0, 0.0, 0.0, 0.0,
        1.4999999999938596, 1.500002478145924, 0.5000000000061404, 0.4999975220040762,
        0.5000024779959238, -0.4999999999938595, -0.5000024779959238, 0.4999999999938595,
        -0.5000024779959238, 0.4999999999938595, 0.5000024779959238, -0.4999999999938595,
        0.0, 0.0, 0.0, 0.0,
        0.5000024779959238, 0.5000000000061404, 1.4999975221540764, 1.4999999999938596,
        -0.4999999999938595, 0.49999752200407616, 0.4999999999938595, -0.49999752200407616,
        0.4999999999938595, -0.49999752200407616, -0.4999999999938595, 0.49999752200407616,
        0.0, 0.0, 0.0, 0.0,
        0.5000000000061404, 0.4999975220040762, 1.4999999999938596, 1.500002478145924,
        -0.5000024779959238, 0.4999999999938595, 0.5000024779959238, -0.4999999999938595,
        0.5000024779959238, -0.4999999999938595, -0.5000024779959238, 0.4999999999938595,
        0.0, 0.0, 0.0, 0.0,
        0.4999999999938595, 0.5000024779959238, -0.4999999999938595, -0.5000024779959238,
        1.500002478145924, 0.5000000000061404, 0.4999975220040762, 1.4999999999938596,
        -1.5000024779959238, -0.5000000000061404, -0.4999975220040762, -1.4999999999938596,
        1.0, 0.0, 0.0, 0.0,
        -0.49999752200407616, -0.4999999999938595, 0.49999752200407616, 0.4999999999938595,
        0.5000000000061404, 1.4999975221540764, 1.4999999999938596, 0.5000024779959238,
        -0.5000000000061404, -1.4999975220040762, -1.4999999999938596, -0.5000024779959238,
        0.0, 1.0, 0.0, 0.0,
        -0.4999999999938595, -0.5000024779959238, 0.4999999999938595, 0.5000024779959238,
        0.4999975220040762, 1.4999999999938596, 1.500002478145924, 0.5000000000061404,
        -0.4999975220040762, -1.4999999999938596, -1.5000024779959238, -0.5000000000061404,
        0.0, 0.0, 1.0, 0.0,
        0.49999752200407616, 0.4999999999938595, -0.49999752200407616, -0.4999999999938595,
        1.4999999999938596, 0.5000024779959238, 0.5000000000061404, 1.4999975221540764,
        -1.4999999999938596, -0.5000024779959238, -0.5000000000061404, -1.4999975220040762,
        0.0, 0.0, 0.0, 1.0,
        -0.4999999999938595, -0.5000024779959238, 0.4999999999938595, 0.5000024779959238,
        -1.5000024779959238, -0.5000000000061404, -0.4999975220040762, -1.4999999999938596,
        1.500002478145924, 0.5000000000061404, 0.4999975220040762, 1.4999999999938596,
        1.0, 0.0, 0.0, 0.0,
        0.49999752200407616, 0.4999999999938595, -0.49999752200407616, -0.4999999999938595,
        -0.5000000000061404, -1.4999975220040762, -1.4999999999938596, -0.5000024779959238,
        0.5000000000061404, 1.4999975221540764, 1.4999999999938596, 0.5000024779959238,
        0.0, 1.0, 0.0, 0.0,
        0.4999999999938595, 0.5000024779959238, -0.4999999999938595, -0.5000024779959238,
        -0.4999975220040762, -1.4999999999938596, -1.5000024779959238, -0.5000000000061404,
        0.4999975220040762, 1.4999999999938596, 1.500002478145924, 0.5000000000061404,
        0.0, 0.0, 1.0, 0.0,
        -0.49999752200407616, -0.4999999999938595, 0.49999752200407616, 0.4999999999938595,
        -1.4999999999938596, -0.5000024779959238, -0.5000000000061404, -1.4999975220040762,
        1.4999999999938596, 0.5000024779959238, 0.5000000000061404, 1.4999975221540764,
        0.0, 0.0, 0.0, 1.0,
        0.1, 0.0, 0.0, 0.0,
        -1.0, 0.0, 0.0, 0.0,
        -1.0, 0.0, 0.0, 0.0,
        1.5000024779959237e-10, 0.0, 0.0, 0.0,
        0.0, 0.1, 0.0, 0.0,
        0.0, -1.0, 0.0, 0.0,
        0.0, -1.0, 0.0, 0.0,
        0.0, 1.5000024779959237e-10, 0.0, 0.0,
        0.0, 0.0, 0.1, 0.0,
        0.0, 0.0, -1.0, 0.0,
        0.0, 0.0, -1.0, 0.0,
        0.0, 0.0, 1.5000024779959237e-10, 0.0,
        0.0, 0.0, 0.0, 0.1,
        0.0, 0.0, 0.0, -1.0,
        0.0, 0.0, 0.0, -1.0,
        0.0, 0.0, 0.0, 1.5000024779959237e-10,
    ];
    const DEGENERATE_B: [f64; 16] = [
        -0.009845959200104783,
        999.9901540504976,
        999.9874795170023,
        -0.012520492695422209,
        0.12535147210201145,
        0.1201989426828499,
        0.12019892991490301,
        0.12535145933406455,
        -0.12535147210201145,
        -0.1201989426828499,
        -0.12019892991490301,
        -0.12535145933406455,
        0.0,
        0.0,
        0.0,
        0.0,
    ];

    #[test]
    fn lemke_solves_a_recorded_degenerate_lcp() {
        let mut lemke = Lemke::new(16);
        let mut a = DEGENERATE_A;
        let mut z = [0.0; 16];
        let stats = lemke
            .solve_robust(&mut a, &DEGENERATE_B, &mut z, 1000, 1e-8, 1e-10)
            .unwrap();
        assert!(stats.residual < 1e-12 && !stats.regularized, "{stats:?}");
        // The default path fails on it; another path succeeds.
        assert!(stats.retries >= 1, "{stats:?}");
        // Lemke in exact rational arithmetic (on the same data) gives these
        // normal impulses; the far contacts (rows 1, 2) carry nothing.
        let exact = [0.004813519364251433, 0.0, 0.0, 0.006369703268931771];
        for i in 0..4 {
            assert!(
                (z[i] - exact[i]).abs() < 1e-12,
                "pn[{i}]: {} vs {}",
                z[i],
                exact[i]
            );
        }
        assert!(z[1] == 0.0 && z[2] == 0.0);
    }

    #[test]
    fn covering_vectors_give_the_same_unique_solution() {
        let mut rng = SplitMix64::new(9);
        let mut lemke = Lemke::new(8);
        for trial in 0..100 {
            let n = 1 + trial % 8;
            let r: Vec<f64> = (0..n * n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = (0..n).map(|k| r[i * n + k] * r[j * n + k]).sum::<f64>()
                        + if i == j { 0.2 } else { 0.0 };
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let d: Vec<f64> = (0..n).map(|_| rng.uniform(0.5, 2.0)).collect();
            let (mut z1, mut z2) = (vec![0.0; n], vec![0.0; n]);
            lemke.solve(&a, &b, &mut z1, 1000, 1e-9).unwrap();
            lemke
                .solve_with_cover(&a, &b, &d, &mut z2, 1000, 1e-9)
                .unwrap();
            for i in 0..n {
                assert!((z1[i] - z2[i]).abs() < 1e-10, "trial {trial}");
            }
        }
        assert!(lemke
            .solve_with_cover(&[1.0], &[-1.0], &[0.0], &mut [0.0], 10, 1e-9)
            .is_err());
        assert!(matches!(
            lemke.solve(&[1.0, 0.0, 0.0, 1.0], &[-1.0, -1.0], &mut [0.0; 2], 1, 1e-9),
            Err(LcpFailure::PivotLimit { limit: 1 })
        ));
    }
}
