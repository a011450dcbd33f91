//! Known answers for `stats`. Unless noted, every reference value was computed independently with
//! scipy 1.17.1 / numpy 2.4.6 (Python 3.11.7) by the call in its comment, after
//! `import numpy as np; from scipy import stats`.

use super::*;

#[track_caller]
fn assert_close(got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "got {got:e}, want {want:e} (|Δ| = {:e} > {tol:e})",
        (got - want).abs()
    );
}

#[track_caller]
fn assert_rel(got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs(),
        "got {got:e}, want {want:e} (relative {:e} > {rel:e})",
        ((got - want) / want).abs()
    );
}

const D3: [f64; 3] = [1.5, -0.5, 2.0];
const D10: [f64; 10] = [
    0.31, -0.12, 0.57, 0.08, -0.44, 0.92, 0.15, 0.66, -0.03, 0.27,
];
/// `[0.1*(i+1)*(-1)**(i*i%3==0) + 0.001*i for i in range(25)]`: 25 distinct |d|.
const D25: [f64; 25] = [
    -0.1,
    0.201,
    0.302_000_000_000_000_05,
    -0.397,
    0.504,
    0.605_000_000_000_000_1,
    -0.694_000_000_000_000_1,
    0.807,
    0.908,
    -0.991,
    1.11,
    1.211,
    -1.288,
    1.413,
    1.514,
    -1.585_000_000_000_000_2,
    1.716_000_000_000_000_2,
    1.817,
    -1.882_000_000_000_000_1,
    2.019,
    2.12,
    -2.179_000_000_000_000_3,
    2.322,
    2.423_000_000_000_000_5,
    -2.476,
];
/// Ties in |d| (0.5 ×3, 1.0 ×4, 0.25 ×2), no zeros.
const TIES: [f64; 12] = [
    0.5, -0.5, 1.0, 1.0, -0.25, 0.75, 0.5, 2.0, 1.0, -1.0, 0.25, 1.5,
];
/// Three zeros, otherwise distinct |d|.
const ZEROS: [f64; 15] = [
    0.0, 0.3, -0.1, 0.0, 0.45, 0.2, -0.05, 0.6, 0.0, 0.35, 0.15, -0.25, 0.5, 0.4, 0.55,
];
/// `np.round(np.random.default_rng(20261215).normal(0.3, 1.0, 30), 6)`: 30 distinct |d|.
const D30: [f64; 30] = [
    2.09112, -2.003026, 0.903875, -0.375512, 0.410817, 1.905975, -0.021443, 0.754847, -0.33429,
    0.601266, 2.633233, 1.937685, 0.576198, -0.30916, 0.588119, 0.467514, -0.636445, 1.390303,
    0.218863, 0.390904, 0.37831, 0.271416, 0.193834, 0.087357, -0.364117, 0.262559, 1.251708,
    -0.233098, 0.548252, 0.379549,
];

#[test]
fn mean_and_sample_std_match_numpy() {
    let xs = [2.5, 3.1, 4.7, 1.2, 3.3];
    // np.mean(xs) = 2.96; np.std(xs, ddof=1) = 1.2720062892926278
    assert_close(mean(&xs).unwrap(), 2.96, 1e-14);
    assert_close(sample_std(&xs).unwrap(), 1.272_006_289_292_627_8, 1e-14);
    assert_eq!(mean(&[4.0]).unwrap(), 4.0);
    let s = summarize(&xs, 0.95, 1000, 1).unwrap();
    assert_eq!(
        (s.n, s.mean, s.std),
        (5, mean(&xs).unwrap(), sample_std(&xs).ok())
    );
    assert_eq!(s.ci, bootstrap_mean_ci(&xs, 0.95, 1000, 1).unwrap());
    let one = summarize(&[4.0], 0.95, 1000, 1).unwrap();
    assert_eq!(
        (one.n, one.std, one.ci.low, one.ci.high),
        (1, None, 4.0, 4.0)
    );
    assert_eq!(sample_std(&[1.0, 1.0, 1.0]).unwrap(), 0.0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    assert_eq!(mean(&[]), Err(StatsError::Empty));
    assert!(matches!(
        mean(&[1.0, f64::NAN]),
        Err(StatsError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        sample_std(&[1.0, f64::INFINITY]),
        Err(StatsError::NonFinite { index: 1, .. })
    ));
    assert_eq!(
        sample_std(&[1.0]),
        Err(StatsError::TooFew { needed: 2, got: 1 })
    );
    assert_eq!(bootstrap_mean_ci(&[], 0.95, 100, 0), Err(StatsError::Empty));
    for level in [0.0, 1.0, -0.5, 1.5, f64::NAN] {
        assert!(matches!(
            bootstrap_mean_ci(&[1.0, 2.0], level, 100, 0),
            Err(StatsError::InvalidLevel(_))
        ));
        assert!(matches!(
            wilson_ci(1, 2, level),
            Err(StatsError::InvalidLevel(_))
        ));
        assert!(matches!(
            clopper_pearson_ci(1, 2, level),
            Err(StatsError::InvalidLevel(_))
        ));
    }
    assert_eq!(
        bootstrap_mean_ci(&[1.0, 2.0], 0.95, 0, 0),
        Err(StatsError::NoResamples)
    );
    assert_eq!(
        paired_comparison(&[1.0, 2.0], &[1.0], 0.95, 100, 0),
        Err(StatsError::LengthMismatch { a: 2, b: 1 })
    );
    assert_eq!(
        paired_comparison(&[], &[], 0.95, 100, 0),
        Err(StatsError::Empty)
    );
    assert!(matches!(
        paired_comparison(&[1.0, 2.0], &[1.0, f64::NEG_INFINITY], 0.95, 100, 0),
        Err(StatsError::NonFinite { index: 1, .. })
    ));
    // Finite inputs whose difference overflows.
    assert!(matches!(
        paired_comparison(&[f64::MAX], &[-f64::MAX], 0.95, 100, 0),
        Err(StatsError::NonFinite { index: 0, .. })
    ));
    assert_eq!(wilcoxon_signed_rank(&[]), Err(StatsError::Empty));
    assert_eq!(wilson_ci(0, 0, 0.95), Err(StatsError::Empty));
    assert_eq!(
        clopper_pearson_ci(3, 2, 0.95),
        Err(StatsError::SuccessesExceedTrials { successes: 3, n: 2 })
    );
    for p in [-0.1, 1.1, f64::NAN] {
        assert!(matches!(
            normal_quantile(p),
            Err(StatsError::InvalidProbability(_))
        ));
    }
}

#[test]
fn wilcoxon_exact_small_samples() {
    // stats.wilcoxon([1.5, -0.5, 2.0], method='exact') -> statistic 1.0, pvalue 0.5
    let w = wilcoxon_signed_rank(&D3).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Exact);
    assert_eq!(
        (w.n_nonzero, w.r_plus, w.r_minus, w.statistic),
        (3, 5.0, 1.0, 1.0)
    );
    assert_close(w.p_value, 0.5, 1e-10);
    // stats.wilcoxon(D10, method='exact') -> statistic 11.0, pvalue 0.10546875
    let w = wilcoxon_signed_rank(&D10).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Exact);
    assert_eq!(w.statistic, 11.0);
    assert_eq!(w.r_plus + w.r_minus, 55.0);
    assert_close(w.p_value, 0.105_468_75, 1e-10);
    // stats.wilcoxon(D25, method='exact') -> statistic 117.0, pvalue 0.23036134243011475
    let w = wilcoxon_signed_rank(&D25).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Exact);
    assert_eq!(w.statistic, 117.0);
    assert_close(w.p_value, 0.230_361_342_430_114_75, 1e-10);
    // n = 1: stats.wilcoxon([0.7], method='exact') -> statistic 0.0, pvalue 1.0
    let w = wilcoxon_signed_rank(&[0.7]).unwrap();
    assert_eq!(
        (w.method, w.statistic, w.p_value),
        (WilcoxonMethod::Exact, 0.0, 1.0)
    );
    // The sign of the differences does not matter for a two-sided test.
    let flipped: Vec<f64> = D10.iter().map(|x| -x).collect();
    assert_eq!(
        wilcoxon_signed_rank(&flipped).unwrap().p_value,
        wilcoxon_signed_rank(&D10).unwrap().p_value
    );
}

#[test]
fn signed_rank_counts_are_the_null_distribution() {
    // n = 3: subsets of {1,2,3} by sum 0..6 are 1,1,1,2,1,1,1.
    assert_eq!(signed_rank_counts(3), vec![1, 1, 1, 2, 1, 1, 1]);
    for n in [1, 10, 25] {
        let c = signed_rank_counts(n);
        assert_eq!(c.iter().sum::<u64>(), 1 << n);
        assert!(c.iter().eq(c.iter().rev()), "symmetric for n = {n}");
    }
}

#[test]
fn wilcoxon_normal_approximation_with_ties_zeros_and_large_n() {
    // stats.wilcoxon(TIES, zero_method='wilcox', correction=True, method='asymptotic')
    // -> statistic 14.0, pvalue 0.05322103310800582, zstatistic -1.9331231157235553
    let w = wilcoxon_signed_rank(&TIES).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Normal);
    assert_eq!((w.n_nonzero, w.statistic), (12, 14.0));
    assert_close(w.p_value, 0.053_221_033_108_005_82, 1e-12);
    assert_close(-w.z.unwrap().abs(), -1.933_123_115_723_555_3, 1e-12);
    // stats.wilcoxon(ZEROS, zero_method='wilcox', correction=True, method='asymptotic')
    // -> statistic 8.0, pvalue 0.016728700389704677, zstatistic -2.392616848685845
    let w = wilcoxon_signed_rank(&ZEROS).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Normal);
    assert_eq!((w.n_nonzero, w.statistic), (12, 8.0));
    assert_close(w.p_value, 0.016_728_700_389_704_677, 1e-12);
    assert_close(-w.z.unwrap().abs(), -2.392_616_848_685_845, 1e-12);
    // n = 30 > 25, no ties: stats.wilcoxon(D30, zero_method='wilcox', correction=True,
    // method='asymptotic') -> statistic 93.0, pvalue 0.004249798962163189,
    // zstatistic -2.8589991703302804
    let w = wilcoxon_signed_rank(&D30).unwrap();
    assert_eq!(w.method, WilcoxonMethod::Normal);
    assert_eq!((w.n_nonzero, w.statistic), (30, 93.0));
    assert_close(w.p_value, 0.004_249_798_962_163_189, 1e-12);
    assert_close(-w.z.unwrap().abs(), -2.858_999_170_330_280_4, 1e-12);
}

#[test]
fn wilcoxon_without_nonzero_differences_has_p_one() {
    let w = wilcoxon_signed_rank(&[0.0; 6]).unwrap();
    assert_eq!(w.method, WilcoxonMethod::NoData);
    assert_eq!((w.n_nonzero, w.p_value), (0, 1.0));
}

#[test]
fn sign_test_matches_binomtest() {
    // stats.binomtest(k, n, 0.5).pvalue for (k, n): (1, 1) 1.0, (3, 10) 0.34375,
    // (2, 12) 0.03857421875, (9, 10) 0.021484375, (10, 10) 0.001953125, (0, 5) 0.0625,
    // (7, 30) 0.005222879350185395, (40, 100) 0.05688793364098089
    let cases = [
        (1, 1, 1.0),
        (3, 10, 0.343_75),
        (2, 12, 0.038_574_218_75),
        (9, 10, 0.021_484_375),
        (10, 10, 0.001_953_125),
        (0, 5, 0.0625),
        (7, 30, 0.005_222_879_350_185_395),
        (40, 100, 0.056_887_933_640_980_89),
    ];
    for (k, n, want) in cases {
        assert_close(sign_test_p_value(k, n - k), want, 1e-10);
        assert_close(sign_test_p_value(n - k, k), want, 1e-10);
    }
    assert_eq!(sign_test_p_value(0, 0), 1.0);
    assert_eq!(sign_test_p_value(5, 5), 1.0);
}

#[test]
fn paired_comparison_matches_scipy() {
    let a = [1.20, 0.95, 1.40, 1.10, 0.88, 1.31, 1.05, 0.99, 1.22, 1.17];
    let b = [1.05, 1.00, 1.18, 0.97, 0.91, 1.12, 0.96, 1.06, 1.04, 1.16];
    let c = paired_comparison(&a, &b, 0.95, 10_000, 7).unwrap();
    // np.mean(np.subtract(a, b)) = 0.08199999999999999
    assert_eq!(c.n, 10);
    assert_close(c.mean_difference, 0.081_999_999_999_999_99, 1e-15);
    assert_eq!(c.differences[1], 0.95 - 1.00);
    // (d > 0).sum(), (d < 0).sum() = 7, 3; stats.binomtest(7, 10, 0.5).pvalue = 0.34375
    assert_eq!((c.n_positive, c.n_negative, c.n_zero), (7, 3, 0));
    assert_close(c.sign_test_p, 0.343_75, 1e-10);
    // stats.wilcoxon(a, b, method='exact') -> statistic 9.0, pvalue 0.064453125
    assert_eq!(c.wilcoxon.method, WilcoxonMethod::Exact);
    assert_eq!(c.wilcoxon.statistic, 9.0);
    assert_close(c.wilcoxon.p_value, 0.064_453_125, 1e-10);
    // The CI is the bootstrap of the differences with the same arguments.
    assert_eq!(
        c.ci,
        bootstrap_mean_ci(&c.differences, 0.95, 10_000, 7).unwrap()
    );
    assert!(c.ci.contains(c.mean_difference) && c.ci.low > 0.0);
    assert_eq!(verdict(c.ci, Direction::Greater), Verdict::Reproduced);
    assert_eq!(verdict(c.ci, Direction::Less), Verdict::Contradicted);
}

#[test]
fn all_equal_arms_are_not_separated() {
    let a = [0.3, 0.1, 0.7, 0.2];
    let c = paired_comparison(&a, &a, 0.95, 1000, 1).unwrap();
    assert_eq!((c.n, c.n_positive, c.n_negative, c.n_zero), (4, 0, 0, 4));
    assert_eq!(c.mean_difference, 0.0);
    assert_eq!(
        c.ci,
        BootstrapCi {
            low: 0.0,
            high: 0.0
        }
    );
    assert_eq!(c.wilcoxon.method, WilcoxonMethod::NoData);
    assert_eq!((c.wilcoxon.p_value, c.sign_test_p), (1.0, 1.0));
    assert_eq!(verdict(c.ci, Direction::Less), Verdict::NotSeparated);
    // All-equal (non-zero) input: every resample has the same mean.
    let ci = bootstrap_mean_ci(&[0.1; 8], 0.95, 500, 3).unwrap();
    assert_eq!(ci.low, ci.high);
    assert_close(ci.low, 0.1, 1e-15);
}

#[test]
fn bootstrap_single_value_and_two_values() {
    // n = 1 collapses to the point, whatever the level and seed.
    assert_eq!(
        bootstrap_mean_ci(&[2.5], 0.9, 10, 99).unwrap(),
        BootstrapCi {
            low: 2.5,
            high: 2.5
        }
    );
    // n = 2 ([0, 1]): resample means are 0, 1/2, 1 with probabilities 1/4, 1/2, 1/4, so the
    // 2.5 % and 97.5 % quantiles of 10 000 of them are 0 and 1.
    assert_eq!(
        bootstrap_mean_ci(&[0.0, 1.0], 0.95, 10_000, 5).unwrap(),
        BootstrapCi {
            low: 0.0,
            high: 1.0
        }
    );
    let paired = paired_comparison(&[1.0], &[0.25], 0.95, 100, 0).unwrap();
    assert_eq!(
        paired.ci,
        BootstrapCi {
            low: 0.75,
            high: 0.75
        }
    );
    assert_eq!((paired.wilcoxon.p_value, paired.sign_test_p), (1.0, 1.0));
}

#[test]
fn quantile_convention_is_numpy_linear() {
    // np.quantile([1, 2, 3, 4], [0.025, 0.5, 0.975]) = [1.075, 2.5, 3.925]
    let s = [1.0, 2.0, 3.0, 4.0];
    assert_close(quantile_linear(&s, 0.025), 1.075, 1e-15);
    assert_close(quantile_linear(&s, 0.5), 2.5, 1e-15);
    assert_close(quantile_linear(&s, 0.975), 3.925, 1e-15);
    assert_eq!(quantile_linear(&[7.0], 0.3), 7.0);
}

#[test]
fn splitmix64_is_the_reference_generator() {
    // First outputs of Vigna's splitmix64.c seeded with 0.
    let mut r = SplitMix64(0);
    assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
    assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
    assert_eq!(r.next_u64(), 0x06c4_5d18_8009_454f);
    let mut r = SplitMix64(42);
    assert!((0..1000).all(|_| r.below(1) == 0));
    let mut hits = [0usize; 3];
    for _ in 0..30_000 {
        hits[r.below(3) as usize] += 1;
    }
    assert!(
        hits.iter().all(|&h| (9_500..10_500).contains(&h)),
        "{hits:?}"
    );
}

/// $n$ draws of $N(\mu, \sigma^2)$ by inversion of SplitMix64 uniforms.
fn normal_sample(n: usize, mu: f64, sigma: f64, seed: u64) -> Vec<f64> {
    let mut r = SplitMix64(seed);
    (0..n)
        .map(|_| {
            let u = ((r.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
            mu + sigma * normal_quantile(u).unwrap()
        })
        .collect()
}

#[test]
fn bootstrap_is_deterministic_per_seed() {
    let xs = normal_sample(20, 1.0, 0.5, 11);
    let a = bootstrap_mean_ci(&xs, 0.95, 4000, 123).unwrap();
    assert_eq!(a, bootstrap_mean_ci(&xs, 0.95, 4000, 123).unwrap());
    let b = bootstrap_mean_ci(&xs, 0.95, 4000, 124).unwrap();
    assert_ne!(a, b);
    // ... but only by resampling noise: a few percent of the width.
    assert!((a.low - b.low).abs() < 0.1 * a.width(), "{a:?} vs {b:?}");
    assert!((a.high - b.high).abs() < 0.1 * a.width(), "{a:?} vs {b:?}");
    // A lower level gives a nested, narrower interval from the same resamples.
    let c = bootstrap_mean_ci(&xs, 0.8, 4000, 123).unwrap();
    assert!(a.low < c.low && c.high < a.high);
}

#[test]
fn bootstrap_covers_the_true_mean_with_the_normal_width() {
    let (n, mu, sigma) = (2000, 3.0, 2.0);
    let xs = normal_sample(n, mu, sigma, 2026);
    let ci = bootstrap_mean_ci(&xs, 0.95, 2000, 9).unwrap();
    let m = mean(&xs).unwrap();
    assert!(ci.contains(mu) && ci.contains(m), "{ci:?}, mean {m}");
    let want = 2.0 * 1.959_963_984_540_054 * sigma / (n as f64).sqrt();
    assert!(
        (ci.width() / want - 1.0).abs() < 0.1,
        "width {} vs {want}",
        ci.width()
    );
}

#[test]
fn verdicts() {
    let below = ConfidenceInterval {
        low: -0.3,
        high: -0.1,
    };
    let spans = ConfidenceInterval {
        low: -0.3,
        high: 0.1,
    };
    let above = ConfidenceInterval {
        low: 0.1,
        high: 0.3,
    };
    let touches = ConfidenceInterval {
        low: -0.3,
        high: 0.0,
    };
    use Direction::{Greater, Less};
    assert_eq!(verdict(below, Less), Verdict::Reproduced);
    assert_eq!(verdict(below, Greater), Verdict::Contradicted);
    assert_eq!(verdict(spans, Less), Verdict::NotSeparated);
    assert_eq!(verdict(spans, Greater), Verdict::NotSeparated);
    assert_eq!(verdict(above, Less), Verdict::Contradicted);
    assert_eq!(verdict(above, Greater), Verdict::Reproduced);
    assert_eq!(verdict(touches, Less), Verdict::NotSeparated);
    // "mean M-RMSZ < 1"
    let rmsz = ConfidenceInterval {
        low: 0.82,
        high: 0.97,
    };
    assert_eq!(verdict_bound(rmsz, 1.0, Less), Verdict::Reproduced);
    assert_eq!(verdict_bound(rmsz, 0.9, Less), Verdict::NotSeparated);
    assert_eq!(verdict_bound(rmsz, 0.8, Less), Verdict::Contradicted);
    assert_eq!(verdict_bound(rmsz, 0.8, Greater), Verdict::Reproduced);
    assert_eq!(verdict_bound(rmsz, f64::NAN, Less), Verdict::NotSeparated);
    assert_eq!(Verdict::NotSeparated.to_string(), "not separated");
    assert_eq!(serde_json::to_string(&Direction::Less).unwrap(), "\"less\"");
}

/// `[low, high]` of a reference interval.
type Limits = [f64; 2];

#[test]
fn proportion_intervals_match_scipy() {
    // bt = stats.binomtest(k, n); bt.proportion_ci(level, 'wilson'), bt.proportion_ci(level,
    // 'exact'), and for the exact limits also stats.beta.ppf(a/2, k, n-k+1) and
    // stats.beta.ppf(1-a/2, k+1, n-k) with a = 1 - level (which agree with 'exact' to ~4e-13,
    // brentq's tolerance; the beta.ppf values are listed).
    #[rustfmt::skip]
    let cases: [(usize, usize, f64, Limits, Limits); 8] = [
        (0, 20, 0.95, [0.0, 0.161_125_158_052_819_35], [0.0, 0.168_433_470_983_085_3]),
        (20, 20, 0.95, [0.838_874_841_947_180_8, 1.0], [0.831_566_529_016_914_7, 1.0]),
        (3, 20, 0.95, [0.052_368_745_896_216_62, 0.360_418_864_740_756_9],
            [0.032_070_937_185_463_715, 0.378_926_826_545_313_96]),
        (7, 50, 0.9, [0.077_720_897_820_629_96, 0.239_238_995_945_484_6],
            [0.067_596_699_003_557_19, 0.246_935_201_731_209_2]),
        (1, 1000, 0.95, [0.000_176_546_370_626_078_09, 0.005_642_558_597_957_935_5],
            [2.531_748_749_129_406_5e-5, 0.005_558_924_279_826_672]),
        (12, 12, 0.99, [0.643_953_130_351_278, 1.0], [0.643_054_083_417_572_1, 1.0]),
        (0, 1, 0.95, [0.0, 0.793_450_685_622_762_6], [0.0, 0.975]),
        (500, 1000, 0.95, [0.469_069_600_368_104_2, 0.530_930_399_631_895_8],
            [0.468_549_172_971_792, 0.531_450_827_028_208]),
    ];
    for (k, n, level, wilson, exact) in cases {
        let w = wilson_ci(k, n, level).unwrap();
        assert_close(w.low, wilson[0], 1e-12);
        assert_close(w.high, wilson[1], 1e-12);
        let e = clopper_pearson_ci(k, n, level).unwrap();
        assert_close(e.low, exact[0], 1e-10);
        assert_close(e.high, exact[1], 1e-10);
        let rate = k as f64 / n as f64;
        assert!(e.contains(rate) && w.contains(rate), "{k}/{n}: {e:?} {w:?}");
    }
    // Exactly 0 at no successes, exactly 1 at all successes.
    for ci in [
        wilson_ci(0, 7, 0.95).unwrap(),
        clopper_pearson_ci(0, 7, 0.95).unwrap(),
    ] {
        assert_eq!(ci.low, 0.0);
    }
    for ci in [
        wilson_ci(7, 7, 0.95).unwrap(),
        clopper_pearson_ci(7, 7, 0.95).unwrap(),
    ] {
        assert_eq!(ci.high, 1.0);
    }
}

#[test]
fn normal_quantile_and_cdf_match_scipy() {
    // stats.norm.ppf(p)
    let ppf = [
        (1e-300, -37.047_096_299_361_2),
        (1e-20, -9.262_340_089_798_409),
        (1e-10, -6.361_340_902_404_056),
        (0.001, -3.090_232_306_167_813),
        (0.024_25, -1.972_961_051_311_885),
        (0.025, -1.959_963_984_540_054_5),
        (0.3, -0.524_400_512_708_040_9),
        (0.7, 0.524_400_512_708_040_7),
        (0.975, 1.959_963_984_540_054),
        (0.999_999, 4.753_424_308_817_087),
        (1.0 - 1e-12, 7.034_486_910_047_835_6),
    ];
    for (p, want) in ppf {
        assert_rel(normal_quantile(p).unwrap(), want, 1e-13);
    }
    assert_eq!(normal_quantile(0.5).unwrap(), 0.0);
    assert_eq!(normal_quantile(0.0).unwrap(), f64::NEG_INFINITY);
    assert_eq!(normal_quantile(1.0).unwrap(), f64::INFINITY);
    // float(mpmath.ncdf(x)) with mpmath 1.3.0 at mp.dps = 40: an independent multiprecision
    // reference, because scipy's stats.norm.cdf is itself off by 5.7e-14 relative at x = -30
    // (4.906713927147908e-198) and 1.1e-13 at x = -37 (5.7255712225239266e-300); elsewhere
    // scipy agrees with these to 1e-16.
    let cdf = [
        (-37.0, 5.725_571_222_524_577e-300),
        (-30.0, 4.906_713_927_148_187e-198),
        (-8.0, 6.220_960_574_271_784e-16),
        (-5.0, 2.866_515_718_791_939e-7),
        (-1.96, 0.024_997_895_148_220_435),
        (-0.3, 0.382_088_577_811_047_4),
        (0.5, 0.691_462_461_274_013_1),
        (1.2247, 0.889_655_862_929_054_3),
        (3.0, 0.998_650_101_968_369_9),
        (8.0, 0.999_999_999_999_999_3),
    ];
    for (x, want) in cdf {
        assert_rel(normal_cdf(x), want, 1e-14);
    }
    assert_eq!(normal_cdf(0.0), 0.5);
    assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    assert_eq!(normal_cdf(f64::INFINITY), 1.0);
    assert!(normal_cdf(f64::NAN).is_nan());
}
