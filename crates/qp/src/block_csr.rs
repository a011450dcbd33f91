//! A small dense block in compressed-row form, for the Riccati backend's stage matrices.
//!
//! The MPC's stage blocks are mostly zero (its $A_k$ has 11 of 81 entries, $B_k$ 6 of 27, a
//! general row 2 of 12), so the products of the interior-point iteration cost far less over
//! the nonzeros. The block is reloaded from its dense row-major form at every solve (values,
//! and so which entries are zero, may change between solves), into storage reserved for the
//! dense size: reloading never allocates.

use crate::dims::Dim;
#[cfg(test)]
use crate::dims::Dyn;

/// One nonzero of a [`BlockCsr`]: its row, column and value, side by side, so that a product
/// streams one array (one bounds check and one cache line per four entries) instead of three.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Entry {
    /// Row index (a block has fewer than $2^{32}$ rows, columns and entries: the Riccati
    /// backend refuses a larger stage, whose dense blocks would need 32 GiB).
    pub(crate) row: u32,
    /// Column index.
    pub(crate) col: u32,
    pub(crate) val: f64,
}

impl Entry {
    /// Row index as `usize`.
    #[inline(always)]
    pub(crate) fn i(&self) -> usize {
        self.row as usize
    }

    /// Column index as `usize`.
    #[inline(always)]
    pub(crate) fn j(&self) -> usize {
        self.col as usize
    }
}

/// A `rows × cols` matrix holding only its nonzero entries, row by row.
///
/// Kept small (64 bytes, a cache line: boxed slices, 32-bit sizes), since a stage holds nine
/// and every pass over the stages reads them.
#[derive(Debug, Clone, Default)]
pub(crate) struct BlockCsr {
    /// The nonzeros row by row (the first `nnz` slots): the whole-block products run one loop
    /// over them, without a per-row loop whose setup costs more than the row's one or two
    /// entries.
    entries: Box<[Entry]>,
    /// Number of nonzeros.
    nnz: u32,
    rows: u32,
    cols: u32,
    /// `entries`' indices, `pos` and `ptr` describe the zero pattern of the last load.
    loaded: bool,
    /// Row `i`'s entries are `entries[ptr[i]..ptr[i + 1]]`.
    ptr: Box<[usize]>,
    /// Position of each entry in the dense row-major block (for the reload of a block whose
    /// zero pattern did not change).
    pos: Box<[usize]>,
}

impl BlockCsr {
    /// Empty storage for a `rows × cols` block (room for every entry).
    pub(crate) fn new(rows: usize, cols: usize) -> Self {
        // The backend refuses larger stages before it builds a workspace
        // (`riccati_backend::fits_32_bit_indices`).
        debug_assert!(u32::try_from(rows.max(cols).max(rows * cols)).is_ok());
        Self {
            entries: vec![Entry::default(); rows * cols].into_boxed_slice(),
            nnz: 0,
            rows: rows as u32,
            cols: cols as u32,
            loaded: false,
            ptr: vec![0; rows + 1].into_boxed_slice(),
            pos: vec![0; rows * cols].into_boxed_slice(),
        }
    }

    /// Number of rows.
    #[inline(always)]
    fn nrows(&self) -> usize {
        self.rows as usize
    }

    /// Number of columns.
    #[inline(always)]
    fn ncols(&self) -> usize {
        self.cols as usize
    }

    /// Number of nonzeros.
    #[inline(always)]
    fn len(&self) -> usize {
        self.nnz as usize
    }

    /// Reloads from the dense row-major `m` (`rows × cols`), keeping its nonzeros.
    ///
    /// Every entry is written to the next free slot and the slot is kept only when the entry
    /// is nonzero: no branch on the values (whose zero pattern the branch predictor cannot
    /// learn across a row) and no `Vec` growth checks.
    #[cfg(test)]
    pub(crate) fn load(&mut self, m: &[f64]) {
        self.load_dims(m, Dyn(self.nrows()), Dyn(self.ncols()));
    }

    /// Reloads from `m` (as `load` does in the tests) with the block's dimensions as
    /// [`Dim`]s, which must equal its own: with [`crate::dims::Fixed`] ones the loops unroll.
    ///
    /// A block whose zero pattern is the last load's (the MPC's keep theirs from solve to
    /// solve) only has its values gathered: the pattern is the same when the block has as many
    /// nonzeros as before and every entry of the old pattern is nonzero (one counting pass,
    /// which vectorises, instead of the entry-by-entry compaction). Either way the entries and
    /// their order are the same, so the products give the same bits.
    #[inline(always)]
    pub(crate) fn load_dims<R: Dim, C: Dim>(&mut self, m: &[f64], r: R, c: C) {
        let (rows, cols) = (r.n(), c.n());
        debug_assert_eq!((rows, cols), (self.nrows(), self.ncols()));
        let m = &m[..rows * cols];
        if self.loaded {
            let n = self.len();
            let count: usize = m.iter().map(|&v| usize::from(v != 0.0)).sum();
            if count == n {
                let mut all_nonzero = true;
                for (e, &p) in self.entries[..n].iter_mut().zip(&self.pos[..n]) {
                    let v = m[p];
                    e.val = v;
                    all_nonzero &= v != 0.0;
                }
                if all_nonzero {
                    return;
                }
            }
        }
        self.loaded = true;
        let pos = &mut self.pos[..rows * cols];
        let entries = &mut self.entries[..rows * cols];
        let mut n = 0;
        if cols > 0 {
            for (i, (row, end)) in m.chunks_exact(cols).zip(&mut self.ptr[1..]).enumerate() {
                for (j, &v) in row.iter().enumerate() {
                    // n ≤ (entries seen so far) < rows·cols, so the slot exists.
                    entries[n] = Entry {
                        row: i as u32,
                        col: j as u32,
                        val: v,
                    };
                    pos[n] = i * cols + j;
                    n += usize::from(v != 0.0);
                }
                *end = n;
            }
        } else {
            self.ptr.iter_mut().for_each(|p| *p = 0);
        }
        self.nnz = n as u32;
    }

    /// Row `i`'s entries.
    #[inline(always)]
    pub(crate) fn row(&self, i: usize) -> &[Entry] {
        &self.entries[self.ptr[i]..self.ptr[i + 1]]
    }

    /// The nonzeros, row by row.
    #[inline(always)]
    pub(crate) fn entries(&self) -> &[Entry] {
        &self.entries[..self.len()]
    }

    /// $M_i x$, row `i` times `x`.
    #[inline(always)]
    pub(crate) fn row_dot(&self, i: usize, x: &[f64]) -> f64 {
        self.row(i).iter().map(|e| e.val * x[e.j()]).sum()
    }

    /// $y \mathrel{+}= M x$.
    #[inline(always)]
    pub(crate) fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        let (x, y) = (&x[..self.ncols()], &mut y[..self.nrows()]);
        for e in self.entries() {
            y[e.i()] += e.val * x[e.j()];
        }
    }

    /// $y \mathrel{+}= M^T x$.
    #[inline(always)]
    pub(crate) fn mul_t_add(&self, x: &[f64], y: &mut [f64]) {
        let (x, y) = (&x[..self.nrows()], &mut y[..self.ncols()]);
        for e in self.entries() {
            y[e.j()] += e.val * x[e.i()];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row `i`'s column indices and values, checking that its entries say they are in row `i`.
    fn row_of(c: &BlockCsr, i: usize) -> (Vec<usize>, Vec<f64>) {
        let row = c.row(i);
        assert!(row.iter().all(|e| e.i() == i), "{row:?}");
        (
            row.iter().map(Entry::j).collect(),
            row.iter().map(|e| e.val).collect(),
        )
    }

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
        assert_eq!(c.row(1).len(), 0);
        // Reloading with other zeros (a full row, an empty last row) reuses the storage.
        let ptr = c.entries.as_ptr();
        c.load(&[0.0, 5.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(c.entries.as_ptr(), ptr);
        assert_eq!(c.row_dot(0, &x), 10.0);
        assert_eq!(c.row_dot(1, &x), 6.0);
        assert_eq!(c.row(2).len(), 0);
        // A dense block keeps every entry.
        c.load(&[1.0; 9]);
        assert_eq!(row_of(&c, 2), (vec![0, 1, 2], vec![1.0; 3]));
        // The same pattern with other values (the gathering path), then a value that turns
        // zero and one that turns nonzero at once (same count, other pattern).
        c.load(&[2.0; 9]);
        assert_eq!(row_of(&c, 1), (vec![0, 1, 2], vec![2.0; 3]));
        c.load(&[1.0, 2.0, 3.0, 4.0, 0.0, 6.0, 7.0, 8.0, 9.0]);
        c.load(&[1.0, 2.0, 3.0, 4.0, 5.0, 0.0, 7.0, 8.0, 9.0]);
        assert_eq!(row_of(&c, 1), (vec![0, 1], vec![4.0, 5.0]));
        let mut yy = [0.0; 3];
        c.mul_add(&x, &mut yy);
        assert_eq!(yy, [14.0, 14.0, 50.0]);
        let mut e = BlockCsr::new(2, 0);
        e.load(&[]);
        assert_eq!(e.row(1).len(), 0);
    }
}
