//! Seeded sampling from the posterior NIG reproduces the marginal of σ² (12) and the Student-t
//! predictive. Derivation and statistical bound: `monte_carlo_marginals.md`.

use fastslow_blr::Nig;
use fastslow_proofs::{config, dataset, regressor, stats_of};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Gamma, StandardNormal};

const SAMPLES: usize = 40_000;
/// Allowed deviation in standard errors (two-sided normal tail 5.7e-7 per check).
const Z: f64 = 5.0;

/// Sample mean, sample variance and the standard errors of both (the latter from the sample
/// fourth central moment: $SE(s^2) \approx \sqrt{(m_4 - s^4)/M}$).
fn moments(xs: &[f64]) -> (f64, f64, f64, f64) {
    let m = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / m;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m - 1.0);
    let m4 = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / m;
    (
        mean,
        var,
        (var / m).sqrt(),
        ((m4 - var * var).max(0.0) / m).sqrt(),
    )
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn sampled_moments_match_closed_forms(
        w0 in regressor(), n0 in 20.0f64..200.0, s2 in 0.01f64..1.0,
        data in dataset(0..60), x in regressor(), seed in any::<u64>(),
    ) {
        let prior = Nig::from_strength(w0, s2, n0, Matrix2::new(1.0, 0.2, 0.2, 0.5)).unwrap();
        let post = prior.posterior(&stats_of(&data)).unwrap();
        let (a, b) = (post.a(), post.b());
        let chol = post.cov_factor().cholesky().unwrap().l();
        let mut rng = StdRng::seed_from_u64(seed);
        // σ² ~ IG(a, b)  ⇔  1/σ² ~ Gamma(shape a, scale 1/b).
        let gamma = Gamma::new(a, 1.0 / b).unwrap();
        let (mut sig2, mut ys) = (Vec::with_capacity(SAMPLES), Vec::with_capacity(SAMPLES));
        for _ in 0..SAMPLES {
            let s2: f64 = 1.0 / gamma.sample(&mut rng);
            let z = Vector2::new(StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
            let w = post.mean() + chol * z * s2.sqrt();
            let eps: f64 = StandardNormal.sample(&mut rng);
            sig2.push(s2);
            ys.push(w.dot(&x) + s2.sqrt() * eps);
        }
        let (m, v, se_m, se_v) = moments(&sig2);
        let exact_mean = post.sigma2_mean().unwrap();
        let exact_var = post.sigma2_variance().unwrap();
        prop_assert!((m - exact_mean).abs() <= Z * se_m, "E[σ²]: {m} vs {exact_mean} (se {se_m})");
        prop_assert!((v - exact_var).abs() <= Z * se_v, "Var[σ²]: {v} vs {exact_var} (se {se_v})");
        let t = post.predictive(&x);
        let (m, v, se_m, se_v) = moments(&ys);
        prop_assert!((m - t.loc).abs() <= Z * se_m, "E[y]: {m} vs {} (se {se_m})", t.loc);
        prop_assert!((v - t.variance()).abs() <= Z * se_v, "Var[y]: {v} vs {} (se {se_v})", t.variance());
    }
}
