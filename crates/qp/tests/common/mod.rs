//! Shared helpers for the integration tests.
#![allow(dead_code)] // each test binary uses a different subset

use fastslow_qp::{ClarabelBackend, CscMatrix, OsqpBackend, QpBackend, QpProblem, QpSettings};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Tight settings for comparisons between the backends.
pub fn tight() -> QpSettings {
    QpSettings {
        eps_abs: 1e-9,
        eps_rel: 1e-9,
        max_iter: 50_000,
        ..QpSettings::default()
    }
}

/// Both backends with the given settings.
pub fn backends(settings: QpSettings) -> Vec<Box<dyn QpBackend>> {
    vec![
        Box::new(ClarabelBackend::new(settings).expect("valid settings")),
        Box::new(OsqpBackend::new(settings).expect("valid settings")),
    ]
}

/// A dense matrix (row-major) as CSC, keeping only entries with `keep(r, c)`.
pub fn csc_from_dense(
    rows: usize,
    cols: usize,
    val: impl Fn(usize, usize) -> f64,
    keep: impl Fn(usize, usize) -> bool,
) -> CscMatrix {
    let mut t = Vec::new();
    for r in 0..rows {
        for c in 0..cols {
            if keep(r, c) {
                t.push((r, c, val(r, c)));
            }
        }
    }
    CscMatrix::from_triplets(rows, cols, &t).expect("in range")
}

/// A random strictly convex QP with a known strictly feasible point: $P = M^T M + \delta I$, a
/// random sparse A, and bounds around $A z_0$ for a random $z_0$, with equalities (fewer than
/// n), two-sided, one-sided and free rows.
pub fn random_feasible_qp(seed: u64, n: usize, m: usize, delta: f64) -> QpProblem {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut unif = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let mmat: Vec<f64> = (0..n * n).map(|_| unif(-1.0, 1.0)).collect();
    let mut p_dense = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let mut s = 0.0;
            for k in 0..n {
                s += mmat[k * n + i] * mmat[k * n + j];
            }
            p_dense[i * n + j] = s + if i == j { delta } else { 0.0 };
        }
    }
    let p = csc_from_dense(n, n, |r, c| p_dense[r * n + c], |r, c| r <= c);
    let q: Vec<f64> = (0..n).map(|_| unif(-3.0, 3.0)).collect();

    // Sparse A with at least one entry per row, entries of magnitude in [0.2, 2]: a row whose
    // only entry is tiny (say 1e-4) is a badly scaled constraint, on which OSQP wrongly reported
    // primal infeasibility (found by the agreement proptest).
    let mut a_dense = vec![0.0; m * n];
    let mut mask = vec![false; m * n];
    for r in 0..m {
        for c in 0..n {
            if unif(0.0, 1.0) < 0.6 {
                mask[r * n + c] = true;
                let sign = if unif(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
                a_dense[r * n + c] = sign * unif(0.2, 2.0);
            }
        }
        let c = (unif(0.0, 1.0) * n as f64) as usize % n;
        if !mask[r * n + c] {
            mask[r * n + c] = true;
            a_dense[r * n + c] = unif(0.5, 2.0);
        }
    }
    let a = csc_from_dense(m, n, |r, c| a_dense[r * n + c], |r, c| mask[r * n + c]);

    let z0: Vec<f64> = (0..n).map(|_| unif(-1.0, 1.0)).collect();
    let w = a.mul_vec(&z0);
    let (mut l, mut u) = (vec![0.0; m], vec![0.0; m]);
    let mut n_eq = 0;
    for i in 0..m {
        let kind = unif(0.0, 1.0);
        // z0 is strictly inside every inequality (Slater), by at least 0.05.
        let (below, above) = (unif(0.05, 1.0), unif(0.05, 1.0));
        // Fewer equalities than variables: with n independent equalities the feasible set is
        // the single point z0, on which OSQP (first order) stalls or wrongly reports
        // infeasibility (found by the agreement proptest: see its regressions file).
        (l[i], u[i]) = if kind < 0.2 && n_eq + 1 < n {
            n_eq += 1;
            (w[i], w[i])
        } else if kind < 0.5 {
            (w[i] - below, w[i] + above)
        } else if kind < 0.7 {
            (f64::NEG_INFINITY, w[i] + above)
        } else if kind < 0.9 {
            (w[i] - below, f64::INFINITY)
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
    }
    QpProblem { p, q, a, l, u }
}

/// Largest constraint violation of `x`.
pub fn max_violation(problem: &QpProblem, x: &[f64]) -> f64 {
    let ax = problem.a.mul_vec(x);
    ax.iter()
        .zip(problem.l.iter().zip(&problem.u))
        .map(|(&v, (&lo, &hi))| (lo - v).max(v - hi).max(0.0))
        .fold(0.0, f64::max)
}

/// $\max_i |a_i - b_i|$.
pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}
