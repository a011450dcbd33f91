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

/// $y_i \leftarrow f(y_i, x_i)$ over the shorter of the two slices.
///
/// Two entries at a time, both computed before either is stored: with the sizes constant the
/// loops of the Riccati kernels unroll, and a store to $y_i$ followed by a load of $x_{i+1}$
/// (which, for all the compiler knows, may be the same memory) keeps the unrolled code scalar.
/// Loaded first, each pair becomes one vector operation. The arithmetic is `f` entry by entry
/// either way (the same bits).
#[inline(always)]
fn pairwise(y: &mut [f64], x: &[f64], f: impl Fn(f64, f64) -> f64) {
    let n = y.len().min(x.len());
    let (y, x) = (&mut y[..n], &x[..n]);
    let mut yc = y.chunks_exact_mut(2);
    let mut xc = x.chunks_exact(2);
    for (yy, xx) in (&mut yc).zip(&mut xc) {
        let (s0, s1) = (f(yy[0], xx[0]), f(yy[1], xx[1]));
        yy[0] = s0;
        yy[1] = s1;
    }
    for (yy, &xx) in yc.into_remainder().iter_mut().zip(xc.remainder()) {
        *yy = f(*yy, xx);
    }
}

/// $y \mathrel{+}= a x$ (over the shorter of the two), entry-wise $y_i + a x_i$ (see
/// [`pairwise`]).
#[inline(always)]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    pairwise(y, x, |yi, xi| yi + a * xi);
}

/// $y \mathrel{-}= a x$ (over the shorter of the two), entry-wise $y_i - a x_i$ (see
/// [`pairwise`]).
#[inline(always)]
pub(crate) fn axmy(y: &mut [f64], a: f64, x: &[f64]) {
    pairwise(y, x, |yi, xi| yi - a * xi);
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
        axpy(y, xi, row);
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
        axmy(y, xi, row);
    }
}

/// Largest absolute entry (0 for an empty slice; NaN entries are skipped, as `f64::max`
/// skips them).
#[inline(always)]
pub(crate) fn norm_inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| larger(a, x.abs()))
}

/// The larger of `a` and `b`, or `a` when `b` is NaN: the same number as `a.max(b)` for an `a`
/// that is not NaN (a running maximum started at a number), in one `maxsd`. `f64::max` also
/// handles a NaN `a`, which costs a compare and a blend per call and lengthens the dependency
/// chain of a running maximum to several instructions.
#[inline(always)]
pub(crate) fn larger(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// The smaller of `a` and `b`, or `a` when `b` is NaN: as [`larger`], for a running minimum.
#[inline(always)]
pub(crate) fn smaller(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `larger`, `smaller` and `norm_inf` give `f64::max`'s and `f64::min`'s numbers for a
    /// running extremum that starts at a number, NaN entries included (skipped by both).
    #[test]
    fn fast_extrema_agree_with_the_standard_ones() {
        let v = [
            3.0,
            -7.5,
            f64::NAN,
            0.0,
            -0.0,
            f64::INFINITY,
            -f64::INFINITY,
            1e-300,
            -2.0,
        ];
        for &a in &v[..2] {
            for &b in &v {
                assert_eq!(larger(a, b).to_bits(), a.max(b).to_bits(), "{a} {b}");
                assert_eq!(smaller(a, b).to_bits(), a.min(b).to_bits(), "{a} {b}");
            }
        }
        for n in 0..=v.len() {
            let w = &v[..n];
            let want = w.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
            assert_eq!(norm_inf(w).to_bits(), want.to_bits(), "{w:?}");
        }
        assert_eq!(norm_inf(&[f64::NAN, -4.0, 2.0]), 4.0);
    }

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
        // Odd and even lengths, and the entry-wise arithmetic (the same bits as the loop).
        for n in 0..6 {
            let x: Vec<f64> = (0..n).map(|i| 0.1 + i as f64 / 3.0).collect();
            let mut y: Vec<f64> = (0..n).map(|i| 1.0 / (1.0 + i as f64)).collect();
            let want: Vec<f64> = y.iter().zip(&x).map(|(y, x)| y + 0.7 * x).collect();
            axpy(&mut y, 0.7, &x);
            assert_eq!(y, want);
            let want: Vec<f64> = y.iter().zip(&x).map(|(y, x)| y - 1.3 * x).collect();
            axmy(&mut y, 1.3, &x);
            assert_eq!(y, want);
        }
    }
}
