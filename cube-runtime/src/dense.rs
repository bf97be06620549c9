//! Small dense linear algebra for controller set-up (linearization,
//! discretization, Riccati). Sizes are a handful of states: clarity over
//! speed, and nothing here runs inside a control step.

use std::fmt;
use std::ops::{Add, Index, IndexMut, Mul, Neg, Sub};

/// A row-major dense matrix.
#[derive(Clone, PartialEq)]
pub struct Mat {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
}

impl fmt::Debug for Mat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "Mat {}x{}", self.rows, self.cols)?;
        for i in 0..self.rows {
            let row: Vec<String> = (0..self.cols)
                .map(|j| format!("{:10.4}", self[(i, j)]))
                .collect();
            writeln!(f, "  [{}]", row.join(" "))?;
        }
        Ok(())
    }
}

impl Mat {
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Mat {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    pub fn identity(n: usize) -> Self {
        let mut m = Mat::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    pub fn from_rows(rows: &[&[f64]]) -> Self {
        let r = rows.len();
        let c = rows.first().map_or(0, |x| x.len());
        let mut m = Mat::zeros(r, c);
        for (i, row) in rows.iter().enumerate() {
            assert_eq!(row.len(), c, "ragged rows");
            m.data[i * c..(i + 1) * c].copy_from_slice(row);
        }
        m
    }

    /// From a column-major buffer (CasADi's layout).
    pub fn from_column_major(rows: usize, cols: usize, data: &[f64]) -> Self {
        let mut m = Mat::zeros(rows, cols);
        for j in 0..cols {
            for i in 0..rows {
                m[(i, j)] = data[i + j * rows];
            }
        }
        m
    }

    pub fn diag(values: &[f64]) -> Self {
        let mut m = Mat::zeros(values.len(), values.len());
        for (i, &v) in values.iter().enumerate() {
            m[(i, i)] = v;
        }
        m
    }

    pub fn transpose(&self) -> Mat {
        let mut t = Mat::zeros(self.cols, self.rows);
        for i in 0..self.rows {
            for j in 0..self.cols {
                t[(j, i)] = self[(i, j)];
            }
        }
        t
    }

    pub fn scale(&self, s: f64) -> Mat {
        Mat {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().map(|v| v * s).collect(),
        }
    }

    /// Rows `r0..r1`, columns `c0..c1`.
    pub fn block(&self, r0: usize, r1: usize, c0: usize, c1: usize) -> Mat {
        let mut b = Mat::zeros(r1 - r0, c1 - c0);
        for i in r0..r1 {
            for j in c0..c1 {
                b[(i - r0, j - c0)] = self[(i, j)];
            }
        }
        b
    }

    pub fn set_block(&mut self, r0: usize, c0: usize, b: &Mat) {
        for i in 0..b.rows {
            for j in 0..b.cols {
                self[(r0 + i, c0 + j)] = b[(i, j)];
            }
        }
    }

    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        assert_eq!(x.len(), self.cols);
        (0..self.rows)
            .map(|i| (0..self.cols).map(|j| self[(i, j)] * x[j]).sum())
            .collect()
    }

    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// Solve `self * X = b` by LU with partial pivoting; `None` if singular.
    pub fn solve(&self, b: &Mat) -> Option<Mat> {
        assert_eq!(self.rows, self.cols);
        assert_eq!(b.rows, self.rows);
        let n = self.rows;
        let mut a = self.clone();
        let mut x = b.clone();
        let scale = a.max_abs().max(1e-300);
        for k in 0..n {
            let p = (k..n).max_by(|&i, &j| a[(i, k)].abs().total_cmp(&a[(j, k)].abs()))?;
            if a[(p, k)].abs() <= 1e-14 * scale {
                return None;
            }
            if p != k {
                for j in 0..n {
                    a.data.swap(k * n + j, p * n + j);
                }
                for j in 0..x.cols {
                    x.data.swap(k * x.cols + j, p * x.cols + j);
                }
            }
            for i in k + 1..n {
                let f = a[(i, k)] / a[(k, k)];
                if f == 0.0 {
                    continue;
                }
                for j in k..n {
                    a[(i, j)] -= f * a[(k, j)];
                }
                for j in 0..x.cols {
                    x[(i, j)] -= f * x[(k, j)];
                }
            }
        }
        for k in (0..n).rev() {
            for j in 0..x.cols {
                let mut v = x[(k, j)];
                for i in k + 1..n {
                    v -= a[(k, i)] * x[(i, j)];
                }
                x[(k, j)] = v / a[(k, k)];
            }
        }
        Some(x)
    }

    pub fn inverse(&self) -> Option<Mat> {
        self.solve(&Mat::identity(self.rows))
    }

    /// Matrix exponential by scaling and squaring with a Taylor series
    /// (ample for the small, well-scaled matrices of a discretization).
    pub fn expm(&self) -> Mat {
        let norm = self.max_abs() * self.rows as f64;
        let mut s = 0;
        while norm / f64::powi(2.0, s) > 0.5 {
            s += 1;
        }
        let a = self.scale(1.0 / f64::powi(2.0, s));
        let mut term = Mat::identity(self.rows);
        let mut sum = Mat::identity(self.rows);
        for k in 1..20 {
            term = &(&term * &a) * (1.0 / k as f64);
            sum = &sum + &term;
        }
        for _ in 0..s {
            sum = &sum * &sum;
        }
        sum
    }
}

impl Index<(usize, usize)> for Mat {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        &self.data[i * self.cols + j]
    }
}

impl IndexMut<(usize, usize)> for Mat {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        &mut self.data[i * self.cols + j]
    }
}

impl Mul for &Mat {
    type Output = Mat;
    fn mul(self, b: &Mat) -> Mat {
        assert_eq!(self.cols, b.rows, "inner dimensions");
        let mut c = Mat::zeros(self.rows, b.cols);
        for i in 0..self.rows {
            for k in 0..self.cols {
                let a = self[(i, k)];
                if a == 0.0 {
                    continue;
                }
                for j in 0..b.cols {
                    c[(i, j)] += a * b[(k, j)];
                }
            }
        }
        c
    }
}

impl Mul<f64> for &Mat {
    type Output = Mat;
    fn mul(self, s: f64) -> Mat {
        self.scale(s)
    }
}

impl Add for &Mat {
    type Output = Mat;
    fn add(self, b: &Mat) -> Mat {
        assert_eq!((self.rows, self.cols), (b.rows, b.cols));
        Mat {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().zip(&b.data).map(|(x, y)| x + y).collect(),
        }
    }
}

impl Sub for &Mat {
    type Output = Mat;
    fn sub(self, b: &Mat) -> Mat {
        assert_eq!((self.rows, self.cols), (b.rows, b.cols));
        Mat {
            rows: self.rows,
            cols: self.cols,
            data: self.data.iter().zip(&b.data).map(|(x, y)| x - y).collect(),
        }
    }
}

impl Neg for &Mat {
    type Output = Mat;
    fn neg(self) -> Mat {
        self.scale(-1.0)
    }
}

/// Zero-order-hold discretization of `xdot = A x + B u` over `dt`.
pub fn discretize_zoh(a: &Mat, b: &Mat, dt: f64) -> (Mat, Mat) {
    let (n, m) = (a.rows, b.cols);
    let mut aug = Mat::zeros(n + m, n + m);
    aug.set_block(0, 0, &a.scale(dt));
    aug.set_block(0, n, &b.scale(dt));
    let e = aug.expm();
    (e.block(0, n, 0, n), e.block(0, n, n, n + m))
}

/// Solution of the discrete algebraic Riccati equation
/// `P = Q + A'PA - A'PB (R + B'PB)^-1 B'PA`, by fixed-point iteration, and
/// the gain `K = (R + B'PB)^-1 B'PA` (so `u = -K x`).
pub fn dare(a: &Mat, b: &Mat, q: &Mat, r: &Mat) -> Option<(Mat, Mat)> {
    let mut p = q.clone();
    let at = a.transpose();
    let bt = b.transpose();
    for _ in 0..100_000 {
        let btp = &bt * &p;
        let s = r + &(&btp * b);
        let k = s.solve(&(&btp * a))?;
        let next = &(q + &(&(&at * &p) * a)) - &(&(&at * &(&p * b)) * &k);
        let change = (&next - &p).max_abs();
        p = next;
        if change <= 1e-12 * p.max_abs().max(1.0) {
            let btp = &bt * &p;
            let k = (r + &(&btp * b)).solve(&(&btp * a))?;
            return Some((p, k));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_expm_and_dare() {
        let a = Mat::from_rows(&[&[4.0, 1.0], &[2.0, 3.0]]);
        let x = a.solve(&Mat::from_rows(&[&[1.0], &[2.0]])).unwrap();
        assert!((x[(0, 0)] - 0.1).abs() < 1e-14 && (x[(1, 0)] - 0.6).abs() < 1e-14);
        // exp of a rotation generator is a rotation.
        let w = Mat::from_rows(&[&[0.0, -1.0], &[1.0, 0.0]]);
        let e = w.expm();
        assert!((e[(0, 0)] - 1f64.cos()).abs() < 1e-13 && (e[(1, 0)] - 1f64.sin()).abs() < 1e-13);
        // Double integrator: the Riccati solution satisfies its equation.
        let (ad, bd) = discretize_zoh(
            &Mat::from_rows(&[&[0.0, 1.0], &[0.0, 0.0]]),
            &Mat::from_rows(&[&[0.0], &[1.0]]),
            0.1,
        );
        assert!((ad[(0, 1)] - 0.1).abs() < 1e-14 && (bd[(0, 0)] - 0.005).abs() < 1e-14);
        let (q, r) = (Mat::identity(2), Mat::identity(1));
        let (p, k) = dare(&ad, &bd, &q, &r).unwrap();
        let closed = &ad - &(&bd * &k);
        let residual = &(&(&q + &(&k.transpose() * &(&r * &k)))
            + &(&(&closed.transpose() * &p) * &closed))
            - &p;
        assert!(residual.max_abs() < 1e-9);
    }
}
