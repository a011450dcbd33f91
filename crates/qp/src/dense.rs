//! Small dense kernels on row-major slices, for the Riccati backend's stage blocks.
//!
//! The stage blocks are at most about 10 × 10, where straightforward loops beat any blocking;
//! what matters is that nothing allocates.

// Index loops over small dense row-major blocks read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

/// In-place Cholesky factorisation $M = L L^T$ of the symmetric positive definite `n × n`
/// matrix in `a` (row-major; only the lower triangle is read). On return the lower triangle
/// holds $L$ and the strict upper triangle is zeroed. Returns `false` (leaving `a` partly
/// overwritten) when a pivot is not positive and finite.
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
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// $y \mathrel{+}= M x$ for the `rows × cols` matrix $M$.
#[inline]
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
#[inline]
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

/// $C = A B$ with $A$ `n × k` and $B$ `k × m` (overwrites `c`, `n × m`). Skips the zero
/// entries of $B$: the dynamics matrices it multiplies are mostly zero (the MPC's $A_k$ has 11
/// of 81 entries), and the dense factor $A$ gains nothing from a test per entry.
#[inline]
pub(crate) fn gemm(a: &[f64], b: &[f64], c: &mut [f64], n: usize, k: usize, m: usize) {
    c[..n * m].iter_mut().for_each(|v| *v = 0.0);
    for p in 0..k {
        for j in 0..m {
            let bpj = b[p * m + j];
            if bpj == 0.0 {
                continue;
            }
            for i in 0..n {
                c[i * m + j] += a[i * k + p] * bpj;
            }
        }
    }
}

/// $C \mathrel{+}= A^T B$ with $A$ `k × n` and $B$ `k × m` (`c` is `n × m`).
#[inline]
pub(crate) fn gemm_tn_add(a: &[f64], b: &[f64], c: &mut [f64], k: usize, n: usize, m: usize) {
    if n == 0 || m == 0 {
        return;
    }
    let c = &mut c[..n * m];
    for (arow, brow) in a[..k * n].chunks_exact(n).zip(b[..k * m].chunks_exact(m)) {
        for (&api, crow) in arow.iter().zip(c.chunks_exact_mut(m)) {
            if api == 0.0 {
                continue;
            }
            for (cj, bj) in crow.iter_mut().zip(brow) {
                *cj += api * bj;
            }
        }
    }
}

/// Largest absolute entry (0 for an empty slice).
#[inline]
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
        let b = [1.0, 0.0, -1.0, 2.0, 0.5, 1.0]; // 3 × 2
        let mut c = [0.0; 4];
        gemm(&a, &b, &mut c, 2, 3, 2);
        assert_eq!(
            c,
            [
                1.0 - 2.0 + 1.5,
                0.0 + 4.0 + 3.0,
                4.0 - 5.0 + 3.0,
                10.0 + 6.0
            ]
        );
        let mut ata = [0.0; 9];
        gemm_tn_add(&a, &a, &mut ata, 2, 3, 3);
        assert_eq!(ata[0], 17.0);
        assert_eq!(ata[1], 22.0);
        let mut y = [0.0; 3];
        gemv_t_add(&a, 2, 3, &[1.0, 1.0], &mut y);
        assert_eq!(y, [5.0, 7.0, 9.0]);
    }
}
