//! The batch posterior (8)-(11) equals the same data added one point at a time.
//! Derivation: `batch_equals_recursive.md`.

use fastslow_blr::SuffStats;
use fastslow_proofs::{config, dataset, nig_distance, prior, stats_of};
use proptest::prelude::*;

proptest! {
    #![proptest_config(config(256))]

    /// Rank-one recursive updates reproduce the batch posterior.
    #[test]
    fn recursive_updates_equal_batch(p in prior(), data in dataset(1..60)) {
        let batch = p.posterior(&stats_of(&data)).unwrap();
        let mut rec = p;
        for (x, y, l) in &data {
            rec.update(x, *y, *l).unwrap();
        }
        let d = nig_distance(&batch, &rec);
        prop_assert!(d < 1e-9, "relative distance {d}");
    }

    /// Chaining posteriors of single-point statistics (the posterior as the next prior) is the
    /// batch posterior too.
    #[test]
    fn chained_posteriors_equal_batch(p in prior(), data in dataset(1..30)) {
        let batch = p.posterior(&stats_of(&data)).unwrap();
        let mut chained = p;
        for (x, y, l) in &data {
            let mut s = SuffStats::zero();
            s.add_point(x, *y, *l).unwrap();
            chained = chained.posterior(&s).unwrap();
        }
        prop_assert!(nig_distance(&batch, &chained) < 1e-9);
    }
}
