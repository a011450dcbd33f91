//! The re-weighting (14)-(15) equals rebuilding the model from its sufficient statistics scaled
//! by $N_0/(N_0+1)$ under a non-informative prior. Derivation: `reweighting.md`.

use fastslow_blr::Nig;
use fastslow_proofs::{config, dataset, nig_distance, prior, stats_of};
use proptest::prelude::*;

proptest! {
    #![proptest_config(config(256))]

    /// The model built from prior + data, re-weighted with (14)-(15), equals the posterior of a
    /// non-informative prior given (prior pseudo-data + data) × N0/(N0+1).
    #[test]
    fn reweighting_equals_scaled_rebuild(p in prior(), data in dataset(0..50), n0 in 1.0f64..500.0) {
        let c = n0 / (n0 + 1.0);
        let mut model = p.posterior(&stats_of(&data)).unwrap();
        model.reweight(n0).unwrap();
        let pooled = p.as_pseudo_stats() + stats_of(&data);
        let rebuilt = Nig::from_stats_noninformative(&pooled.scaled(c)).unwrap();
        let d = nig_distance(&model, &rebuilt);
        prop_assert!(d < 1e-8, "relative distance {d}");
    }

    /// Fast adaptation keeps the strength bounded: after many adapt steps the pseudo-count 2a
    /// tends to N0 (from the recursion a ← (a + 1/2)·N0/(N0+1), whose fixed point is N0/2).
    #[test]
    fn adaptation_keeps_strength_at_n0(p in prior(), data in dataset(1..40), n0 in 5.0f64..200.0) {
        let mut m = p;
        for _ in 0..(40.0 * n0) as usize / data.len().max(1) + 1 {
            for (x, y, _) in &data {
                m.adapt(x, *y, n0).unwrap();
            }
        }
        let steps = ((40.0 * n0) as usize / data.len().max(1) + 1) * data.len();
        // a_k − N0/2 = (a_0 − N0/2)·c^k exactly; after k ≥ 40·N0 steps c^k ≤ e^{-39}.
        let expected = n0 / 2.0 + (p.a() - n0 / 2.0) * (n0 / (n0 + 1.0)).powi(steps as i32);
        prop_assert!((m.a() - expected).abs() < 1e-8 * n0, "a = {}, expected {expected}", m.a());
    }

    /// The fused `adapt` equals `update` (weight 1) followed by `reweight`.
    #[test]
    fn fused_adapt_equals_update_then_reweight(p in prior(), data in dataset(1..40), n0 in 1.0f64..500.0) {
        let (mut fused, mut two_step) = (p, p);
        for (x, y, _) in &data {
            fused.adapt(x, *y, n0).unwrap();
            two_step.update(x, *y, 1.0).unwrap();
            two_step.reweight(n0).unwrap();
        }
        let d = nig_distance(&fused, &two_step);
        prop_assert!(d < 1e-9, "relative distance {d}");
    }
}
