//! Limits: a very strong prior keeps the posterior at the prior; much data drives it to weighted
//! least squares. The evidence obeys the chain rule. Derivation: `limits.md`.

use fastslow_blr::{Nig, SuffStats};
use fastslow_proofs::{config, dataset, prior, regressor, stats_of};
use nalgebra::Matrix2;
use proptest::prelude::*;

fn min_eig(m: &Matrix2<f64>) -> f64 {
    m.symmetric_eigenvalues().min()
}

proptest! {
    #![proptest_config(config(128))]

    /// $\mathbf w_N - \mathbf w_0 = \Lambda_N^{-1}(S_{xy} - S_{xx}\mathbf w_0)$, so
    /// $\|\mathbf w_N - \mathbf w_0\| \le \|S_{xy} - S_{xx}\mathbf w_0\|/\lambda_{min}(\Lambda_N)$,
    /// which vanishes as $N_0 \to \infty$.
    #[test]
    fn strong_prior_stays_at_prior(w0 in regressor(), s2 in 0.01f64..1.0, data in dataset(1..50)) {
        let n0 = 1e9;
        let p = Nig::from_strength(w0, s2, n0, Matrix2::new(1.0, 0.1, 0.1, 0.6)).unwrap();
        let s = stats_of(&data);
        let post = p.posterior(&s).unwrap();
        let bound = (s.xtly - s.xtlx * w0).norm() / min_eig(post.precision());
        let shift = (post.mean() - w0).norm();
        prop_assert!(shift <= bound * (1.0 + 1e-6) + 1e-15, "shift {shift} > bound {bound}");
        prop_assert!(shift < 1e-6, "shift {shift}");
        // b_N − b_0 = ½ min_w [Σ l (y − wᵀx)² + (w − w0)ᵀΛ0(w − w0)] ∈ [0, ½ Σ l (y − w0ᵀx)²],
        // a_N − a_0 = tr L / 2: both increments are O(data) while a_0, b_0 are O(N0).
        let rss0: f64 = data.iter().map(|(x, y, l)| l * (y - w0.dot(x)).powi(2)).sum();
        let db = post.b() - p.b();
        prop_assert!(db >= -1e-9 * p.b() && db <= 0.5 * rss0 * (1.0 + 1e-9) + 1e-9 * p.b(), "Δb {db}, ½RSS0 {}", 0.5 * rss0);
        prop_assert!((post.a() - p.a() - 0.5 * s.sum_w).abs() < 1e-6);
        // Hence the exact bracket (b0 + Δb)/(a0 + Δa) with Δb ∈ [0, ½RSS0], Δa = tr L/2:
        // σ²_N/σ0² ∈ [1/(1 + Δa/a0), 1 + ½RSS0/b0]. At N0 = 1e9 the upper end reaches
        // RSS0/(N0 σ0²) ≈ 6.5e-3 on this generator (limits.md), so 1e-5 is checked below at
        // N0 = 1e12, where it holds.
        let ratio = post.noise_var() / s2;
        let lo = 1.0 / (1.0 + 0.5 * s.sum_w / p.a());
        let hi = 1.0 + 0.5 * rss0 / p.b();
        prop_assert!(ratio >= lo * (1.0 - 1e-12) && ratio <= hi * (1.0 + 1e-12), "σ²_N/σ0² = {ratio} outside [{lo}, {hi}]");
        prop_assert!((ratio - 1.0).abs() < 1e-2, "noise variance moved to {}", post.noise_var());
    }

    /// At $N_0 = 10^{12}$ the data move the noise variance by at most
    /// $\mathrm{RSS}_0/(N_0\sigma_0^2) \le 6.5\cdot10^{-6}$ over the generator's range: within
    /// $10^{-5}$ relative, as `limits.md` promises, and the mean by less than $10^{-6}$.
    #[test]
    fn very_strong_prior_keeps_the_noise_variance(w0 in regressor(), s2 in 0.01f64..1.0, data in dataset(1..50)) {
        let n0 = 1e12;
        let p = Nig::from_strength(w0, s2, n0, Matrix2::new(1.0, 0.1, 0.1, 0.6)).unwrap();
        let post = p.posterior(&stats_of(&data)).unwrap();
        prop_assert!((post.mean() - w0).norm() < 1e-6, "shift {}", (post.mean() - w0).norm());
        let rel = (post.noise_var() / s2 - 1.0).abs();
        prop_assert!(rel < 1e-5, "noise variance moved by {rel} (relative)");
    }

    /// $\mathbf w_N - \hat{\mathbf w}_{WLS} = \Lambda_N^{-1}\Lambda_0(\mathbf w_0 - \hat{\mathbf w}_{WLS})$:
    /// bounded by $\|\Lambda_0\|\,\|\mathbf w_0 - \hat{\mathbf w}\|/\lambda_{min}(\Lambda_N)$.
    #[test]
    fn much_data_approaches_weighted_least_squares(p in prior(), data in dataset(20..40), reps in 200usize..400) {
        // Repeating a dataset multiplies its statistics: reps × ~30 points (6 000–16 000).
        let s = stats_of(&data).scaled(reps as f64);
        prop_assume!(min_eig(&s.xtlx) > 1e-3 * reps as f64);
        let wls = s.xtlx.cholesky().unwrap().solve(&s.xtly);
        let post = p.posterior(&s).unwrap();
        let lam0 = p.precision();
        let bound = lam0.symmetric_eigenvalues().max() * (p.mean() - wls).norm() / min_eig(post.precision());
        let gap = (post.mean() - wls).norm();
        prop_assert!(gap <= bound * (1.0 + 1e-6) + 1e-12, "gap {gap} > bound {bound}");
        // And the bound itself is small: prior precision ≤ 200·9 against ≥ 1 000× more data.
        let ratio = lam0.symmetric_eigenvalues().max() / min_eig(post.precision());
        prop_assert!(gap <= ratio * (p.mean() - wls).norm() + 1e-12);
    }

    /// $\ln p(\mathcal D) = \sum_i \ln p(y_i \mid \mathcal D_{<i})$ for unit weights.
    #[test]
    fn evidence_is_the_product_of_one_step_predictives(p in prior(), data in dataset(1..40)) {
        let unit: Vec<_> = data.iter().map(|(x, y, _)| (*x, *y, 1.0)).collect();
        let lml = p.log_marginal_likelihood(&stats_of(&unit)).unwrap();
        let mut m = p;
        let mut chain = 0.0;
        for (x, y, _) in &unit {
            chain += m.predictive(x).ln_pdf(*y);
            m.update(x, *y, 1.0).unwrap();
        }
        prop_assert!((lml - chain).abs() < 1e-8 * (1.0 + chain.abs()), "{lml} vs {chain}");
        // No data, evidence 1. The posterior's b is recomputed as b0 + ½(w0ᵀΛ0w0 − w_Nᵀ(Λ0w0)),
        // a difference of terms up to ~2·10⁴ against b0 ≥ 5·10⁻³, times a0 ≤ 100: round-off
        // of about 1e-16 · 2·10⁴ / 5·10⁻³ · 100 ≈ 4·10⁻¹⁰ is expected.
        let empty = p.log_marginal_likelihood(&SuffStats::zero()).unwrap();
        prop_assert!(empty.abs() < 1e-8, "ln p(∅) = {empty}");
    }
}
