//! The batch posterior (8)-(11) of the crate equals the same equations written out densely with
//! the weight matrix $L$ (nalgebra `DMatrix`), $b_N$ equals its residual form, and a decoupled
//! design has a scalar closed form. Derivation: `dense_posterior.md`.

use fastslow_blr::Nig;
use fastslow_proofs::{
    config, dataset, dense_b_residual_form, dense_posterior, nig_distance, prior, stats_of,
};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

proptest! {
    #![proptest_config(config(256))]

    /// `Nig::posterior` of the summed statistics and the recursive update both equal
    /// $X^TLX$, $X^TL\mathbf y$, $\mathbf y^TL\mathbf y$, $\mathrm{tr}L$ computed with the
    /// explicit diagonal $L$, pushed through (8)-(11).
    #[test]
    fn posterior_equals_dense_weighted_computation(p in prior(), data in dataset(0..60)) {
        let dense = dense_posterior(&p, &data).unwrap();
        let post = p.posterior(&stats_of(&data)).unwrap();
        let d = nig_distance(&dense, &post);
        prop_assert!(d < 1e-9, "posterior vs dense: relative distance {d}");
        let mut rec = p;
        for (x, y, l) in &data {
            rec.update(x, *y, *l).unwrap();
        }
        let d = nig_distance(&dense, &rec);
        prop_assert!(d < 1e-9, "recursive vs dense: relative distance {d}");
    }

    /// (11) equals the residual form $b_0 + \frac12[\|\mathbf y - X\mathbf w_N\|_L^2 +
    /// \|\mathbf w_N - \mathbf w_0\|_{\Lambda_0}^2]$ at the crate's $\mathbf w_N$; the residual
    /// form has no cancellation, so this also bounds the round-off of (11).
    #[test]
    fn b_equals_its_residual_form(p in prior(), data in dataset(0..60)) {
        let post = p.posterior(&stats_of(&data)).unwrap();
        let b_res = dense_b_residual_form(&p, &data, post.mean());
        prop_assert!((post.b() - b_res).abs() <= 1e-9 * (1.0 + b_res), "{} vs {b_res}", post.b());
        prop_assert!(b_res >= p.b());
    }

    /// Regressors $[c_i, 0]$ and a diagonal prior precision: the second weight keeps its prior,
    /// the first is the scalar weighted ridge estimate, and $b_N$ is its scalar closed form.
    #[test]
    fn decoupled_design_has_the_scalar_closed_form(
        w0 in (-3.0f64..3.0, -3.0f64..3.0), lam in (0.1f64..100.0, 0.1f64..100.0),
        a0 in 0.5f64..50.0, b0 in 0.01f64..10.0,
        pts in proptest::collection::vec((-3.0f64..3.0, -10.0f64..10.0, 0.0f64..1.0), 0..40),
    ) {
        let p = Nig::from_precision(Vector2::new(w0.0, w0.1), Matrix2::new(lam.0, 0.0, 0.0, lam.1), a0, b0).unwrap();
        let data: Vec<_> = pts.iter().map(|&(c, y, l)| (Vector2::new(c, 0.0), y, l)).collect();
        let post = p.posterior(&stats_of(&data)).unwrap();
        let (scc, scy, syy, sl) = pts.iter().fold((0.0, 0.0, 0.0, 0.0), |s, &(c, y, l)| {
            (s.0 + l * c * c, s.1 + l * c * y, s.2 + l * y * y, s.3 + l)
        });
        let lam_n = lam.0 + scc;
        let w_n = (lam.0 * w0.0 + scy) / lam_n;
        let b_n = b0 + 0.5 * (syy + lam.0 * w0.0 * w0.0 - lam_n * w_n * w_n);
        let rel = |a: f64, b: f64| (a - b).abs() / (1.0 + b.abs());
        prop_assert!(rel(post.mean()[0], w_n) < 1e-12, "w1 {} vs {w_n}", post.mean()[0]);
        prop_assert!(rel(post.mean()[1], w0.1) < 1e-14, "w2 {} vs {}", post.mean()[1], w0.1);
        prop_assert!(rel(post.precision()[(0, 0)], lam_n) < 1e-14);
        prop_assert_eq!(post.precision()[(1, 1)], lam.1);
        prop_assert_eq!(post.precision()[(0, 1)], 0.0);
        prop_assert!(rel(post.a(), a0 + sl / 2.0) < 1e-14);
        prop_assert!(rel(post.b(), b_n) < 1e-10, "b {} vs {b_n}", post.b());
    }
}
