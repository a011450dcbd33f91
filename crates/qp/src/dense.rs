//! Small dense kernels on row-major slices, for the Riccati backend's stage blocks.
//!
//! The stage blocks are at most about 10 × 10, where straightforward loops beat any blocking;
//! what matters is that nothing allocates. (The sparse stage matrices are in
//! [`crate::block_csr`].)

// Index loops over small dense row-major blocks read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

/// In-place Cholesky factorisation $M = L L^T$ of the symmetric positive definite `n × n`
/// matrix in `a` (row-major; only the lower triangle is read). On return the lower triangle
/// holds $L$ and the strict upper triangle is zeroed. Returns `false` (leaving `a` partly
/// overwritten) when a pivot is not positive and finite.
#[inline(always)]
pub(crate) fn cholesky(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
        for i in 0..j {
            a[i * n + j] = 0.0;
        }
    }
    true
}

/// Solves $L L^T x = b$ in place (`b` becomes $x$), with $L$ from [`cholesky`].
pub(crate) fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    lower_solve(l, n, b);
    upper_solve_t(l, n, b);
}

/// Solves $L y = b$ in place (forward substitution), with $L$ from [`cholesky`].
#[inline(always)]
pub(crate) fn lower_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves $L^T x = y$ in place (back substitution), with $L$ from [`cholesky`].
#[inline(always)]
pub(crate) fn upper_solve_t(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// $y \mathrel{+}= M x$ for the `rows × cols` matrix $M$.
#[inline(always)]
pub(crate) fn gemv_add(m: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    if cols == 0 {
        return;
    }
    let x = &x[..cols];
    for (row, yi) in m[..rows * cols].chunks_exact(cols).zip(&mut y[..rows]) {
        *yi += row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
    }
}

/// $y \mathrel{+}= M^T x$ for the `rows × cols` matrix $M$.
#[inline(always)]
pub(crate) fn gemv_t_add(m: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    if cols == 0 {
        return;
    }
    let y = &mut y[..cols];
    for (row, &xi) in m[..rows * cols].chunks_exact(cols).zip(&x[..rows]) {
        if xi == 0.0 {
            continue;
        }
        for (yj, a) in y.iter_mut().zip(row) {
            *yj += a * xi;
        }
    }
}

/// $y \mathrel{-}= M^T x$ for the `rows × cols` matrix $M$.
#[inline(always)]
pub(crate) fn gemv_t_sub(m: &[f64], rows: usize, cols: usize, x: &[f64], y: &mut [f64]) {
    if cols == 0 {
        return;
    }
    let y = &mut y[..cols];
    for (row, &xi) in m[..rows * cols].chunks_exact(cols).zip(&x[..rows]) {
        for (yj, a) in y.iter_mut().zip(row) {
            *yj -= a * xi;
        }
    }
}

/// Largest absolute entry (0 for an empty slice).
#[inline(always)]
pub(crate) fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        let m = [4.0, 2.0, 0.4, 2.0, 5.0, 1.0, 0.4, 1.0, 3.0];
        let mut l = m;
        assert!(cholesky(&mut l, 3));
        let mut x = [1.0, -2.0, 0.5];
        let b = x;
        cholesky_solve(&l, 3, &mut x);
        let mut back = [0.0; 3];
        gemv_add(&m, 3, 3, &x, &mut back);
        for i in 0..3 {
            assert!((back[i] - b[i]).abs() < 1e-12);
        }
        let mut indefinite = [1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky(&mut indefinite, 2));
    }

    #[test]
    fn products_match_their_definitions() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]; // 2 × 3
        let mut y = [0.0; 3];
        gemv_t_add(&a, 2, 3, &[1.0, 1.0], &mut y);
        assert_eq!(y, [5.0, 7.0, 9.0]);
        gemv_t_sub(&a, 2, 3, &[1.0, 1.0], &mut y);
        assert_eq!(y, [0.0; 3]);
    }
}
