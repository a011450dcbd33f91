//! Property-based verification of fastslow's identities.
//!
//! Each property lives in `tests/<identity>.rs` with its derivation in `tests/<identity>.md`
//! beside it (the exact conditions under which the identity holds, and the tolerance used).
//! This library holds the shared generators and comparison helpers.

use fastslow_blr::{Nig, SuffStats};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// A weighted data point $(\mathbf x, y, l)$ of the two-dimensional actuator regression.
pub type Point = (Vector2<f64>, f64, f64);

/// Proptest configuration used by every property: a fixed seed so that CI runs are repeatable
/// (a failure found once stays found), and `cases` cases.
pub fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x5eed_fa57_510e),
        ..Config::default()
    }
}

/// Regressors like the robot's $[u^{cmd}, \text{state}]$: each component in $[-3, 3]$.
pub fn regressor() -> impl Strategy<Value = Vector2<f64>> {
    (-3.0f64..3.0, -3.0f64..3.0).prop_map(|(a, b)| Vector2::new(a, b))
}

/// A weighted dataset of `len` points from a noisy linear model with weights in $[0, 1]$
/// (a quarter of them exactly 0 or 1, the edge cases).
pub fn dataset(len: std::ops::Range<usize>) -> impl Strategy<Value = Vec<Point>> {
    let w = (-3.0f64..3.0, -3.0f64..3.0);
    let point = (
        regressor(),
        -1.0f64..1.0,
        prop_oneof![Just(0.0), Just(1.0), 0.0f64..1.0, 0.0f64..1.0],
    );
    (w, proptest::collection::vec(point, len)).prop_map(|((w0, w1), pts)| {
        pts.into_iter()
            .map(|(x, noise, l)| (x, w0 * x[0] + w1 * x[1] + 0.3 * noise, l))
            .collect()
    })
}

/// A proper NIG prior: mean in $[-3, 3]^2$, $V_0 = (N_0 M)^{-1}$ with a random positive
/// definite second moment $M$, $N_0 \in [1, 200]$, noise variance in $[0.01, 1]$.
pub fn prior() -> impl Strategy<Value = Nig<2>> {
    (
        regressor(),
        0.01f64..1.0,
        1.0f64..200.0,
        0.2f64..3.0,
        0.2f64..3.0,
        -0.9f64..0.9,
    )
        .prop_map(|(w0, s2, n0, sa, sb, rho)| {
            let m = Matrix2::new(sa * sa, rho * sa * sb, rho * sa * sb, sb * sb);
            Nig::from_strength(w0, s2, n0, m).expect("generator builds a proper prior")
        })
}

/// The sufficient statistics of a dataset.
pub fn stats_of(points: &[Point]) -> SuffStats<2> {
    SuffStats::from_points(points.iter().map(|(x, y, l)| (x, *y, *l)))
        .expect("generated data are valid")
}

/// Largest relative difference between two NIGs' parameters
/// ($\mathbf w$, $\Lambda$, $a$, $b$), each relative to $1 + |\cdot|$ of the first.
pub fn nig_distance(p: &Nig<2>, q: &Nig<2>) -> f64 {
    let rel = |a: f64, b: f64| (a - b).abs() / (1.0 + a.abs());
    let mut d: f64 = 0.0;
    for i in 0..2 {
        d = d.max(rel(p.mean()[i], q.mean()[i]));
        for j in 0..2 {
            d = d.max(rel(p.precision()[(i, j)], q.precision()[(i, j)]));
        }
    }
    d.max(rel(p.a(), q.a())).max(rel(p.b(), q.b()))
}

/// The batch posterior (8)-(11) written out densely: $X$ ($N\times 2$), $\mathbf y$ and the
/// weight matrix $L = \mathrm{diag}(l_1..l_N)$ as [`DMatrix`] / [`DVector`], then
/// $\Lambda_N = \Lambda_0 + X^TLX$, $\mathbf w_N = \Lambda_N^{-1}(\Lambda_0\mathbf w_0 +
/// X^TL\mathbf y)$ (an LU solve, not the crate's Cholesky), $a_N = a_0 + \mathrm{tr}(L)/2$ and
/// $b_N$ by (11) as printed in the paper. Independent of [`SuffStats`] and of
/// [`Nig::posterior`]; `None` if $\Lambda_N$ is singular.
pub fn dense_posterior(prior: &Nig<2>, data: &[Point]) -> Option<Nig<2>> {
    let (x, y, l) = dense_data(data);
    let lam0 = DMatrix::from_iterator(2, 2, prior.precision().iter().copied());
    let w0 = DVector::from_iterator(2, prior.mean().iter().copied());
    let xt_l = x.transpose() * &l;
    let lam_n = &lam0 + &xt_l * &x;
    let rhs = &lam0 * &w0 + &xt_l * &y;
    let w_n = lam_n.clone().lu().solve(&rhs)?;
    let a_n = prior.a() + l.trace() / 2.0;
    let quad = (w0.transpose() * &lam0 * &w0)[(0, 0)] + (y.transpose() * &l * &y)[(0, 0)]
        - (w_n.transpose() * &lam_n * &w_n)[(0, 0)];
    let b_n = prior.b() + 0.5 * quad;
    Nig::from_precision(
        Vector2::new(w_n[0], w_n[1]),
        Matrix2::new(lam_n[(0, 0)], lam_n[(0, 1)], lam_n[(1, 0)], lam_n[(1, 1)]),
        a_n,
        b_n,
    )
    .ok()
}

/// $b_N$ in residual form for a given $\mathbf w_N$, $b_0 + \tfrac12[(\mathbf y -
/// X\mathbf w_N)^TL(\mathbf y - X\mathbf w_N) + (\mathbf w_N - \mathbf w_0)^T\Lambda_0
/// (\mathbf w_N - \mathbf w_0)]$, dense with the explicit $L$: free of the cancellation of (11).
pub fn dense_b_residual_form(prior: &Nig<2>, data: &[Point], w_n: &Vector2<f64>) -> f64 {
    let (x, y, l) = dense_data(data);
    let w = DVector::from_iterator(2, w_n.iter().copied());
    let r = &y - &x * &w;
    let dw = w_n - prior.mean();
    prior.b() + 0.5 * ((r.transpose() * &l * &r)[(0, 0)] + dw.dot(&(prior.precision() * dw)))
}

/// $X$, $\mathbf y$ and the explicit diagonal $L$ of a dataset.
pub fn dense_data(data: &[Point]) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>) {
    let n = data.len();
    let x = DMatrix::from_fn(n, 2, |i, j| data[i].0[j]);
    let y = DVector::from_iterator(n, data.iter().map(|p| p.1));
    let l = DMatrix::from_diagonal(&DVector::from_iterator(n, data.iter().map(|p| p.2)));
    (x, y, l)
}
