//! Compressed sparse column matrices.

use crate::problem::QpError;

/// A sparse matrix in compressed sparse column (CSC) form, 0-based, row indices sorted within
/// each column, no duplicates.
#[derive(Debug, Clone, PartialEq)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column pointers, length `ncols + 1`.
    pub colptr: Vec<usize>,
    /// Row index of each stored entry.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// An all-zero matrix with no stored entries.
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ncols,
            colptr: vec![0; ncols + 1],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    /// Builds a matrix from (row, column, value) triplets; duplicates are summed. Entries are
    /// kept even when their value is zero, so a sparsity pattern built once stays fixed when
    /// values later change.
    ///
    /// # Errors
    /// [`QpError::Dimension`] when an index is out of range.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        triplets: &[(usize, usize, f64)],
    ) -> Result<Self, QpError> {
        let mut sorted: Vec<(usize, usize, f64)> = Vec::with_capacity(triplets.len());
        for &(r, c, v) in triplets {
            if r >= nrows || c >= ncols {
                return Err(QpError::Dimension(format!(
                    "triplet ({r}, {c}) outside a {nrows}x{ncols} matrix"
                )));
            }
            sorted.push((r, c, v));
        }
        sorted.sort_by_key(|&(r, c, _)| (c, r));
        let mut colptr = vec![0usize; ncols + 1];
        let mut rowval = Vec::with_capacity(sorted.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(sorted.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in sorted {
            if last == Some((r, c)) {
                *nzval.last_mut().expect("an entry was pushed for `last`") += v;
                continue;
            }
            rowval.push(r);
            nzval.push(v);
            colptr[c + 1] += 1;
            last = Some((r, c));
        }
        for c in 0..ncols {
            colptr[c + 1] += colptr[c];
        }
        Ok(Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.nzval.len()
    }

    /// True when `other` has the same shape and stored positions.
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// Checks the CSC invariants.
    ///
    /// # Errors
    /// [`QpError::Dimension`] naming the first broken invariant.
    pub fn check(&self, name: &str) -> Result<(), QpError> {
        let bad = |why: String| Err(QpError::Dimension(format!("matrix {name}: {why}")));
        if self.colptr.len() != self.ncols + 1 {
            return bad(format!(
                "colptr has length {}, expected {}",
                self.colptr.len(),
                self.ncols + 1
            ));
        }
        if self.colptr[0] != 0 || *self.colptr.last().unwrap_or(&0) != self.nzval.len() {
            return bad("colptr does not start at 0 and end at nnz".into());
        }
        if self.rowval.len() != self.nzval.len() {
            return bad("rowval and nzval differ in length".into());
        }
        for c in 0..self.ncols {
            let (a, b) = (self.colptr[c], self.colptr[c + 1]);
            if a > b {
                return bad(format!("colptr decreases at column {c}"));
            }
            for k in a..b {
                if self.rowval[k] >= self.nrows {
                    return bad(format!(
                        "row index {} out of range in column {c}",
                        self.rowval[k]
                    ));
                }
                if k > a && self.rowval[k] <= self.rowval[k - 1] {
                    return bad(format!("row indices not strictly increasing in column {c}"));
                }
            }
        }
        if self.nzval.iter().any(|v| !v.is_finite()) {
            return bad("a stored value is not finite".into());
        }
        Ok(())
    }

    /// True when every stored entry lies on or above the diagonal.
    pub fn is_upper_triangular(&self) -> bool {
        (0..self.ncols).all(|c| (self.colptr[c]..self.colptr[c + 1]).all(|k| self.rowval[k] <= c))
    }

    /// $y = M x$.
    ///
    /// # Panics
    /// If `x` is shorter than `ncols`.
    pub fn mul_vec(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; self.nrows];
        for (c, &xc) in x[..self.ncols].iter().enumerate() {
            for k in self.colptr[c]..self.colptr[c + 1] {
                y[self.rowval[k]] += self.nzval[k] * xc;
            }
        }
        y
    }
}
