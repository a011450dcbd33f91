//! Splitting and merging sufficient statistics equals the batch fit; a weight of 0 is a no-op;
//! the posterior does not depend on the order of the data. Derivation:
//! `merge_order_zero_weight.md`.

use fastslow_proofs::{config, dataset, nig_distance, prior, regressor, stats_of};
use proptest::prelude::*;

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn split_and_merge_equals_batch(p in prior(), data in dataset(2..80), cut in 0.0f64..1.0) {
        let k = ((data.len() as f64) * cut) as usize;
        let (head, tail) = data.split_at(k);
        let merged = stats_of(head) + stats_of(tail);
        let d = nig_distance(&p.posterior(&stats_of(&data)).unwrap(), &p.posterior(&merged).unwrap());
        prop_assert!(d < 1e-10, "relative distance {d}");
    }

    /// Prefix sums: the window [a, b) is prefix[b] − prefix[a].
    #[test]
    fn prefix_difference_is_the_window(p in prior(), data in dataset(2..80), a in 0.0f64..1.0, b in 0.0f64..1.0) {
        let (mut i, mut j) = (((data.len() as f64) * a) as usize, ((data.len() as f64) * b) as usize);
        if i > j { std::mem::swap(&mut i, &mut j); }
        let window = stats_of(&data[..j]) - stats_of(&data[..i]);
        let d = nig_distance(&p.posterior(&stats_of(&data[i..j])).unwrap(), &p.posterior(&window).unwrap());
        prop_assert!(d < 1e-8, "relative distance {d}");
    }

    #[test]
    fn zero_weight_is_a_no_op(p in prior(), data in dataset(0..40), x in regressor(), y in -50.0f64..50.0) {
        let base = p.posterior(&stats_of(&data)).unwrap();
        let mut with = data.clone();
        with.push((x, y, 0.0));
        prop_assert_eq!(stats_of(&with), stats_of(&data));
        let mut rec = base;
        rec.update(&x, y, 0.0).unwrap();
        prop_assert!(nig_distance(&base, &rec) < 1e-12);
    }

    #[test]
    fn order_does_not_matter(p in prior(), data in dataset(2..60), seed in any::<u64>()) {
        let mut shuffled = data.clone();
        // Fisher–Yates with a tiny LCG: the permutation only needs to be arbitrary.
        let mut s = seed | 1;
        for i in (1..shuffled.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            shuffled.swap(i, (s >> 33) as usize % (i + 1));
        }
        let d = nig_distance(&p.posterior(&stats_of(&data)).unwrap(), &p.posterior(&stats_of(&shuffled)).unwrap());
        prop_assert!(d < 1e-10, "relative distance {d}");
    }
}
