//! A small dense block in compressed-row form, for the Riccati backend's stage matrices.
//!
//! The MPC's stage blocks are mostly zero (its $A_k$ has 11 of 81 entries, $B_k$ 6 of 27, a
//! general row 2 of 12), so the products of the interior-point iteration cost far less over
//! the nonzeros. The block is reloaded from its dense row-major form at every solve (values,
//! and so which entries are zero, may change between solves), into storage reserved for the
//! dense size: reloading never allocates.

/// A `rows × cols` matrix holding only its nonzero entries, row by row.
#[derive(Debug, Clone, Default)]
pub(crate) struct BlockCsr {
    rows: usize,
    cols: usize,
    /// Row `i`'s entries are `idx[ptr[i]..ptr[i + 1]]`, `val[...]`.
    ptr: Vec<usize>,
    idx: Vec<usize>,
    val: Vec<f64>,
}

impl BlockCsr {
    /// Empty storage for a `rows × cols` block (room for every entry).
    pub(crate) fn new(rows: usize, cols: usize) -> Self {
        let mut ptr = Vec::with_capacity(rows + 1);
        ptr.push(0);
        Self {
            rows,
            cols,
            ptr,
            idx: Vec::with_capacity(rows * cols),
            val: Vec::with_capacity(rows * cols),
        }
    }

    /// Reloads from the dense row-major `m` (`rows × cols`), keeping its nonzeros.
    pub(crate) fn load(&mut self, m: &[f64]) {
        self.ptr.clear();
        self.idx.clear();
        self.val.clear();
        self.ptr.push(0);
        if self.cols > 0 {
            for row in m[..self.rows * self.cols].chunks_exact(self.cols) {
                for (j, &v) in row.iter().enumerate() {
                    if v != 0.0 {
                        self.idx.push(j);
                        self.val.push(v);
                    }
                }
                self.ptr.push(self.idx.len());
            }
        } else {
            self.ptr.extend(std::iter::repeat_n(0, self.rows));
        }
    }

    /// Row `i`'s column indices and values.
    #[inline]
    pub(crate) fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.ptr[i], self.ptr[i + 1]);
        (&self.idx[a..b], &self.val[a..b])
    }

    /// $M_i x$, row `i` times `x`.
    #[inline]
    pub(crate) fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        let (idx, val) = self.row(i);
        idx.iter().zip(val).map(|(&j, &v)| v * x[j]).sum()
    }

    /// $y \mathrel{+}= M x$.
    #[inline]
    pub(crate) fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for (i, yi) in y[..self.rows].iter_mut().enumerate() {
            *yi += self.row_dot(i, x);
        }
    }

    /// $y \mathrel{+}= M^T x$.
    #[inline]
    pub(crate) fn mul_t_add(&self, x: &[f64], y: &mut [f64]) {
        for (i, &xi) in x[..self.rows].iter().enumerate() {
            if xi == 0.0 {
                continue;
            }
            let (idx, val) = self.row(i);
            for (&j, &v) in idx.iter().zip(val) {
                y[j] += v * xi;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_the_dense_block() {
        let m = [1.0, 0.0, 2.0, 0.0, 0.0, 0.0, -3.0, 4.0, 0.0]; // 3 × 3, one empty row
        let mut c = BlockCsr::new(3, 3);
        c.load(&m);
        let x = [1.0, 2.0, 3.0];
        let mut y = [0.0; 3];
        c.mul_add(&x, &mut y);
        assert_eq!(y, [7.0, 0.0, 5.0]);
        let mut yt = [0.0; 3];
        c.mul_t_add(&x, &mut yt);
        assert_eq!(yt, [1.0 - 9.0, 12.0, 2.0]);
        assert_eq!(c.row(1).0.len(), 0);
        // Reloading with other zeros reuses the storage.
        let cap = c.val.capacity();
        c.load(&[0.0, 5.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(c.val.capacity(), cap);
        assert_eq!(c.row_dot(1, &x), 6.0);
        let mut e = BlockCsr::new(2, 0);
        e.load(&[]);
        assert_eq!(e.row(1).0.len(), 0);
    }
}
