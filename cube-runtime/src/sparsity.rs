//! Compressed-column sparsity patterns, as CasADi lays them out.

use std::fmt;

/// A compressed-column (CCS) pattern known at build time.
///
/// `colind` has `ncol + 1` entries; the row indices of column `j` are
/// `row[colind[j]..colind[j + 1]]`, sorted. Values of a matrix with this
/// pattern are stored in the same order (column-major over the nonzeros).
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Sparsity {
    pub nrow: usize,
    pub ncol: usize,
    pub colind: &'static [usize],
    pub row: &'static [usize],
}

impl Sparsity {
    /// Number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.row.len()
    }

    pub fn is_dense(&self) -> bool {
        self.nnz() == self.nrow * self.ncol
    }

    /// Number of entries of a vector laid out by this pattern.
    pub fn numel(&self) -> usize {
        self.nrow * self.ncol
    }

    /// `(row, col)` of every nonzero, in storage order.
    pub fn entries(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.ncol).flat_map(move |j| {
            self.row[self.colind[j]..self.colind[j + 1]]
                .iter()
                .map(move |&i| (i, j))
        })
    }

    /// Storage position of entry `(i, j)`, if it is structurally nonzero.
    pub fn position(&self, i: usize, j: usize) -> Option<usize> {
        if j >= self.ncol {
            return None;
        }
        let (start, end) = (self.colind[j], self.colind[j + 1]);
        self.row[start..end]
            .binary_search(&i)
            .ok()
            .map(|k| start + k)
    }

    /// Scatter `values` (in storage order) into a dense column-major buffer.
    pub fn to_dense_column_major(&self, values: &[f64], dense: &mut [f64]) {
        debug_assert_eq!(values.len(), self.nnz());
        debug_assert_eq!(dense.len(), self.numel());
        dense.fill(0.0);
        for (k, (i, j)) in self.entries().enumerate() {
            dense[i + j * self.nrow] = values[k];
        }
    }

    /// Structural consistency: monotone column pointers, sorted in-range rows.
    pub fn validate(&self) -> Result<(), String> {
        if self.colind.len() != self.ncol + 1 {
            return Err(format!(
                "colind has {} entries, expected {}",
                self.colind.len(),
                self.ncol + 1
            ));
        }
        if self.colind[0] != 0 || self.colind[self.ncol] != self.row.len() {
            return Err("colind does not span the row indices".into());
        }
        for j in 0..self.ncol {
            if self.colind[j] > self.colind[j + 1] {
                return Err(format!("colind decreases at column {j}"));
            }
            let rows = &self.row[self.colind[j]..self.colind[j + 1]];
            if rows.windows(2).any(|w| w[0] >= w[1]) || rows.iter().any(|&i| i >= self.nrow) {
                return Err(format!("rows of column {j} unsorted or out of range"));
            }
        }
        Ok(())
    }

    /// Compare with CasADi's compressed form `[nrow, ncol, colind.., row..]`,
    /// where a dense pattern is abbreviated to `[nrow, ncol, 1]`.
    pub fn matches_casadi(&self, compressed: &[i64]) -> bool {
        if compressed.len() < 3
            || compressed[0] != self.nrow as i64
            || compressed[1] != self.ncol as i64
        {
            return false;
        }
        if compressed.len() == 3 && compressed[2] == 1 {
            return self.is_dense();
        }
        let n = self.ncol + 1 + self.nnz();
        compressed.len() == 2 + n
            && compressed[2..3 + self.ncol]
                .iter()
                .zip(self.colind)
                .all(|(&a, &b)| a == b as i64)
            && compressed[3 + self.ncol..]
                .iter()
                .zip(self.row)
                .all(|(&a, &b)| a == b as i64)
    }
}

impl fmt::Debug for Sparsity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "Sparsity({}x{}, nnz={})",
            self.nrow,
            self.ncol,
            self.nnz()
        )
    }
}

/// Read CasADi's compressed pattern at `ptr` (as returned by `*_sparsity_out`).
///
/// # Safety
/// `ptr` must point to a valid CasADi compressed sparsity array.
pub unsafe fn casadi_compressed_from_ptr(ptr: *const i64) -> Vec<i64> {
    if ptr.is_null() {
        return Vec::new();
    }
    let nrow = *ptr;
    let ncol = *ptr.add(1);
    let third = *ptr.add(2);
    // A dense pattern is `[nrow, ncol, 1]`; otherwise colind[0] == 0 sits there.
    if third == 1 && !(ncol == 0 && nrow == 0) {
        return vec![nrow, ncol, 1];
    }
    let ncol = ncol as usize;
    let nnz = *ptr.add(2 + ncol) as usize;
    std::slice::from_raw_parts(ptr, 2 + ncol + 1 + nnz).to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    static COLIND: [usize; 3] = [0, 1, 3];
    static ROW: [usize; 3] = [1, 0, 2];

    #[test]
    fn entries_and_positions() {
        let sp = Sparsity {
            nrow: 3,
            ncol: 2,
            colind: &COLIND,
            row: &ROW,
        };
        sp.validate().unwrap();
        assert_eq!(
            sp.entries().collect::<Vec<_>>(),
            vec![(1, 0), (0, 1), (2, 1)]
        );
        assert_eq!(sp.position(2, 1), Some(2));
        assert_eq!(sp.position(0, 0), None);
        let mut dense = [0.0; 6];
        sp.to_dense_column_major(&[1.0, 2.0, 3.0], &mut dense);
        assert_eq!(dense, [0.0, 1.0, 0.0, 2.0, 0.0, 3.0]);
        assert!(sp.matches_casadi(&[3, 2, 0, 1, 3, 1, 0, 2]));
        assert!(!sp.matches_casadi(&[3, 2, 0, 1, 3, 1, 0, 1]));
        assert!(!sp.matches_casadi(&[3, 2, 1]));
    }
}
