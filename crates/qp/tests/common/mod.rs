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

/// Dimensions of a random stage-structured QP.
#[derive(Debug, Clone, Copy)]
pub struct OcpDims {
    /// Number of stages.
    pub stages: usize,
    /// Largest state dimension.
    pub nx_max: usize,
    /// Largest input dimension.
    pub nu_max: usize,
}

/// A random strictly convex, feasible stage-structured QP: per stage
/// $[[Q, S^T], [S, R]] = M^T M + \delta I$, random dynamics, and bounds drawn around a
/// trajectory of those dynamics (so that it is feasible), some of them tight enough to be
/// active at the optimum; general rows likewise; soft rows with bands that the trajectory may
/// violate (the slack takes it), a linear slack penalty ≥ 0.2 and a quadratic one ≥ 0.5
/// (strictly convex). Random data makes exact degeneracy a zero-probability event; near
/// degeneracy is possible (see [`strict_complementarity_margin`]). `x_0` is free with probability
/// 1/2, otherwise the first stage has no state (as the MPC's).
#[allow(clippy::needless_range_loop)] // index loops over dense blocks, as the formulas
pub fn random_ocp(seed: u64, dims: OcpDims) -> fastslow_qp::OcpQp {
    use fastslow_qp::{OcpQp, OcpStage};
    let mut rng = StdRng::seed_from_u64(seed);
    let mut unif = |lo: f64, hi: f64| lo + (hi - lo) * rng.random::<f64>();
    let n = dims.stages.max(1);
    let mut nxs = Vec::with_capacity(n);
    let mut nus = Vec::with_capacity(n);
    for k in 0..n {
        let nx = if k == 0 && unif(0.0, 1.0) < 0.5 {
            0
        } else {
            1 + (unif(0.0, dims.nx_max as f64) as usize).min(dims.nx_max - 1)
        };
        let nu = if k == n - 1 && n > 1 && unif(0.0, 1.0) < 0.5 {
            0
        } else {
            1 + (unif(0.0, dims.nu_max as f64) as usize).min(dims.nu_max - 1)
        };
        nxs.push(nx);
        nus.push(nu);
    }
    let mut stages = Vec::with_capacity(n);
    // Reference trajectory: x_0 random, u random, rolled out.
    let mut x: Vec<f64> = (0..nxs[0]).map(|_| unif(-1.0, 1.0)).collect();
    let inf = f64::INFINITY;
    for k in 0..n {
        let (nx, nu) = (nxs[k], nus[k]);
        let nx1 = if k + 1 < n { nxs[k + 1] } else { 0 };
        let ng = (unif(0.0, 3.0) as usize).min(2);
        let ns = (unif(0.0, 3.0) as usize).min(2);
        let mut st = OcpStage::new(nx, nu, nx1, ng, ns);
        let nw = nx + nu;
        let mm: Vec<f64> = (0..nw * nw).map(|_| unif(-1.0, 1.0)).collect();
        let mut h = vec![0.0; nw * nw];
        for i in 0..nw {
            for j in 0..nw {
                let mut s = 0.0;
                for p in 0..nw {
                    s += mm[p * nw + i] * mm[p * nw + j];
                }
                h[i * nw + j] = s + if i == j { 0.5 } else { 0.0 };
            }
        }
        for i in 0..nx {
            for j in 0..nx {
                st.q_mat[i * nx + j] = h[i * nw + j];
            }
            st.q_vec[i] = unif(-3.0, 3.0);
        }
        for i in 0..nu {
            for j in 0..nx {
                st.s_mat[i * nx + j] = h[(nx + i) * nw + j];
            }
            for j in 0..nu {
                st.r_mat[i * nu + j] = h[(nx + i) * nw + nx + j];
            }
            st.r_vec[i] = unif(-3.0, 3.0);
        }
        let u: Vec<f64> = (0..nu).map(|_| unif(-1.0, 1.0)).collect();
        // Bounds around the reference: finite with probability 0.7 each side.
        let bound = |v: f64, lo: &mut f64, hi: &mut f64, unif: &mut dyn FnMut(f64, f64) -> f64| {
            if unif(0.0, 1.0) < 0.7 {
                *lo = v - unif(0.05, 1.0);
            }
            if unif(0.0, 1.0) < 0.7 {
                *hi = v + unif(0.05, 1.0);
            }
        };
        for i in 0..nx {
            bound(x[i], &mut st.lbx[i], &mut st.ubx[i], &mut unif);
        }
        for i in 0..nu {
            bound(u[i], &mut st.lbu[i], &mut st.ubu[i], &mut unif);
        }
        for j in 0..ng {
            let mut a = 0.0;
            for i in 0..nx {
                st.c[j * nx + i] = unif(-1.0, 1.0);
                a += st.c[j * nx + i] * x[i];
            }
            for i in 0..nu {
                st.d[j * nu + i] = unif(-1.0, 1.0);
                a += st.d[j * nu + i] * u[i];
            }
            bound(a, &mut st.lg[j], &mut st.ug[j], &mut unif);
        }
        for j in 0..ns {
            let mut a = 0.0;
            for i in 0..nx {
                st.cs[j * nx + i] = unif(-1.0, 1.0);
                a += st.cs[j * nx + i] * x[i];
            }
            for i in 0..nu {
                st.ds[j * nu + i] = unif(-1.0, 1.0);
                a += st.ds[j * nu + i] * u[i];
            }
            let c = a + unif(-1.0, 1.0);
            let w = unif(0.1, 0.8);
            st.ls[j] = if unif(0.0, 1.0) < 0.8 { c - w } else { -inf };
            st.us[j] = if unif(0.0, 1.0) < 0.8 { c + w } else { inf };
            // Bounded away from 0: an unused slack's bound σ ≥ 0 then has a multiplier of at
            // least 0.2 (z^l = 0 would make it degenerate).
            st.z_lin[j] = unif(0.2, 2.0);
            st.z_quad[j] = unif(0.5, 2.0);
        }
        let mut xn = vec![0.0; nx1];
        for i in 0..nx1 {
            let mut s = unif(-0.5, 0.5);
            st.b_vec[i] = s;
            for j in 0..nx {
                st.a[i * nx + j] = unif(-0.8, 0.8);
                s += st.a[i * nx + j] * x[j];
            }
            for j in 0..nu {
                st.b[i * nu + j] = unif(-1.0, 1.0);
                s += st.b[i * nu + j] * u[j];
            }
            xn[i] = s;
        }
        stages.push(st);
        x = xn;
    }
    OcpQp { stages }
}

/// The smallest, over the rows of `problem` that are inequalities, of
/// $\max(\text{distance to the nearer finite bound}, |y_i|)$ at a solution $(x, y)$: how far the
/// solution is from degenerate (an active row with a vanishing multiplier, at which the
/// solution's accuracy is limited by the complementarity tolerance, not the solver).
pub fn strict_complementarity_margin(problem: &QpProblem, x: &[f64], y: &[f64]) -> f64 {
    let az = problem.a.mul_vec(x);
    let mut margin = f64::INFINITY;
    for i in 0..problem.m() {
        let (l, u) = (problem.l[i], problem.u[i]);
        if l == u {
            continue;
        }
        let mut dist = f64::INFINITY;
        if !fastslow_qp::is_infinite_bound(l) {
            dist = dist.min(az[i] - l);
        }
        if !fastslow_qp::is_infinite_bound(u) {
            dist = dist.min(u - az[i]);
        }
        if dist.is_finite() {
            margin = margin.min(dist.max(y[i].abs()));
        }
    }
    margin
}

/// The names in `BACKEND_NAMES` whose backend takes a generic sparse `QpProblem`
/// ([`fastslow_qp::QpCapabilities::sparse`]).
pub fn sparse_backend_names() -> Vec<&'static str> {
    fastslow_qp::BACKEND_NAMES
        .into_iter()
        .filter(|n| {
            fastslow_qp::backend_by_name(n, QpSettings::default())
                .expect("a listed name")
                .capabilities()
                .sparse
        })
        .collect()
}
