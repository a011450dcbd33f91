//! Splitting the data (the first part's posterior as the second part's prior), prefix-sum
//! windows, zero weights and any order of recursive updates all give the dense batch posterior
//! of the data, computed with the explicit weight matrix. Derivation:
//! `merge_order_zero_weight.md`.

use fastslow_proofs::{config, dataset, dense_posterior, nig_distance, prior, regressor, stats_of};
use proptest::prelude::*;

proptest! {
    #![proptest_config(config(256))]

    /// Posterior of $\mathcal D_1$, used as the prior of $\mathcal D_2$, equals the dense batch
    /// posterior of $\mathcal D_1 \cup \mathcal D_2$ (this fails for any posterior that is not
    /// Bayes' rule of the weighted likelihood, e.g. one that drops the prior's $b$ or mean).
    #[test]
    fn split_posterior_as_prior_equals_dense_batch(p in prior(), data in dataset(2..80), cut in 0.0f64..1.0) {
        let k = ((data.len() as f64) * cut) as usize;
        let (head, tail) = data.split_at(k);
        let chained = p.posterior(&stats_of(head)).unwrap().posterior(&stats_of(tail)).unwrap();
        let d = nig_distance(&dense_posterior(&p, &data).unwrap(), &chained);
        prop_assert!(d < 1e-9, "relative distance {d}");
    }

    /// Prefix sums: the window [i, j) from prefix[j] − prefix[i] gives the dense posterior of
    /// data[i..j] (one subtraction of larger sums: cancellation, hence 1e-8).
    #[test]
    fn prefix_difference_gives_the_dense_window_posterior(p in prior(), data in dataset(2..80), a in 0.0f64..1.0, b in 0.0f64..1.0) {
        let (mut i, mut j) = (((data.len() as f64) * a) as usize, ((data.len() as f64) * b) as usize);
        if i > j { std::mem::swap(&mut i, &mut j); }
        let window = stats_of(&data[..j]) - stats_of(&data[..i]);
        let d = nig_distance(&dense_posterior(&p, &data[i..j]).unwrap(), &p.posterior(&window).unwrap());
        prop_assert!(d < 1e-8, "relative distance {d}");
    }

    /// A point of weight 0, however far off ($|y| \le 10^4$), in the batch or as a recursive
    /// update: the dense posterior of the data *without* that row.
    #[test]
    fn zero_weight_point_equals_dense_posterior_without_it(p in prior(), data in dataset(0..40), x in regressor(), y in -1e4f64..1e4, at in 0.0f64..1.0) {
        let without = dense_posterior(&p, &data).unwrap();
        let mut with = data.clone();
        with.insert(((data.len() as f64) * at) as usize, (x, y, 0.0));
        let d = nig_distance(&without, &p.posterior(&stats_of(&with)).unwrap());
        prop_assert!(d < 1e-9, "batch: relative distance {d}");
        let mut rec = p;
        for (x, y, l) in &with {
            rec.update(x, *y, *l).unwrap();
        }
        let d = nig_distance(&without, &rec);
        prop_assert!(d < 1e-9, "recursive: relative distance {d}");
    }

    /// Recursive updates in a random order equal the dense batch posterior of the data in the
    /// original order (the rank-one path is order-dependent in its arithmetic, the dense one is a
    /// different computation).
    #[test]
    fn any_update_order_equals_dense_batch(p in prior(), data in dataset(2..60), seed in any::<u64>()) {
        let mut shuffled = data.clone();
        // Fisher–Yates with a tiny LCG: the permutation only needs to be arbitrary.
        let mut s = seed | 1;
        for i in (1..shuffled.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            shuffled.swap(i, (s >> 33) as usize % (i + 1));
        }
        let mut rec = p;
        for (x, y, l) in &shuffled {
            rec.update(x, *y, *l).unwrap();
        }
        let d = nig_distance(&dense_posterior(&p, &data).unwrap(), &rec);
        prop_assert!(d < 1e-9, "relative distance {d}");
    }
}
