//! Statistics of the evidence (issue #9): summaries over replicates, a seeded bootstrap, paired
//! tests, verdicts on claims and binomial proportion intervals.
//!
//! Every function is pure, takes plain slices or counts and returns a [`Result`] with a
//! [`StatsError`] for bad input (empty, non-finite, mismatched lengths, a level outside
//! $(0, 1)$...); nothing here panics.
//!
//! # Conventions, and why
//!
//! - **Spread**: [`sample_std`] divides by $n-1$ (numpy `ddof=1`) and is an error for $n < 2$
//!   (undefined, not 0).
//! - **Bootstrap** ([`bootstrap_mean_ci`]): the *percentile* bootstrap of the mean. $B$
//!   resamples of size $n$ are drawn with replacement, their means sorted, and the interval is the
//!   $\alpha/2$ and $1-\alpha/2$ quantiles ($\alpha = 1 - \text{level}$) of those $B$ means, with the
//!   linear-interpolation quantile (numpy's default, Hyndman & Fan type 7, as
//!   [`crate::aggregate::percentile`]). Percentile rather than BCa or studentised: with the 3-30
//!   replicates of a sweep it needs no jackknife or inner bootstrap, is transformation-respecting
//!   and is what the issue specifies. With $n = 1$ the interval collapses to the point (there is
//!   nothing to resample), so any single non-zero difference "excludes 0": callers should require
//!   $n \ge 2$ (better $\ge 5$) before they report a verdict.
//! - **Random numbers**: a self-contained SplitMix64 generator (Steele, Lea & Flood 2014) seeded
//!   with the caller's `seed`, and Lemire's unbiased multiply-and-reject mapping to an index in
//!   $[0, n)$. Only `u64` arithmetic, so the same seed gives bit-identical intervals on every
//!   platform and with every version of the `rand` crate (whose stream is not a stability
//!   promise); SplitMix64 passes BigCrush, ample for resampling. Indices are drawn resample by
//!   resample, $n$ per resample, in order.
//! - **Wilcoxon signed-rank** ([`wilcoxon_signed_rank`]), two-sided, as
//!   `scipy.stats.wilcoxon(d, zero_method="wilcox", correction=True)`: zero differences are
//!   dropped before ranking (the "wilcox" zero method, scipy's default, not Pratt's); ties in
//!   $|d|$ get average ranks. With at most [`WILCOXON_EXACT_MAX_N`] $= 25$ non-zero differences
//!   and neither zeros nor ties, the $p$-value is exact (the null distribution of $T^+$ counted by
//!   dynamic programming over the ranks); otherwise the normal approximation with the tie
//!   correction of the variance and a continuity correction of $\tfrac12$ (scipy
//!   `method="asymptotic"`). scipy ≥ 1.13's `method="auto"` goes exact up to $n = 50$ and uses a
//!   permutation test for small samples with ties or zeros; our reference values therefore name
//!   the method explicitly. With no non-zero difference at all the $p$-value is 1 (scipy: NaN).
//! - **Sign test** ([`sign_test_p_value`]): the exact two-sided binomial test of the number of
//!   positive among the non-zero differences against $p = \tfrac12$, as
//!   `scipy.stats.binomtest(k, n, 0.5).pvalue`; zeros dropped, $n = 0$ gives 1.
//! - **Verdicts** ([`verdict`], [`verdict_bound`]) compare a *closed* interval with the claim: an
//!   interval that touches the bound (or 0) contains it, so it is "not separated".
//! - **Proportions** ([`wilson_ci`], [`clopper_pearson_ci`]): scipy's
//!   `binomtest(k, n).proportion_ci(level, method="wilson" | "exact")`, with the limits exactly 0
//!   at $k = 0$ and exactly 1 at $k = n$. Clopper–Pearson is solved by bisection on the binomial
//!   tail [`fastslow_learn::binomial_upper_tail`] (reused: $P(K \ge k) = I_p(k, n-k+1)$ is the
//!   regularised incomplete beta function the beta quantile inverts; `fastslow-learn`'s own
//!   continued-fraction `reg_inc_beta` is private to that crate, and this avoids a second copy).
//! - **Normal distribution**: [`normal_cdf`] from the regularised incomplete gamma function
//!   ($\operatorname{erfc} x = Q(\tfrac12, x^2)$, series and Lentz continued fraction, about
//!   $10^{-15}$ relative); [`normal_quantile`] by Acklam's rational approximation and one Halley
//!   step on that CDF (full double precision). `fastslow_mpc::uncertainty::erfc` is not reused:
//!   its $1.2\cdot10^{-7}$ accuracy would cap the quantile's.
//!
//! The tests compare with reference values computed independently with scipy 1.17.1 / numpy
//! 2.4.6 (and, for the far normal tail where scipy itself is off by $10^{-13}$, mpmath 1.3.0)
//! under Python 3.11; each value's comment gives the exact call.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Bad input to a statistics function.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StatsError {
    /// No values (or no trials) where at least one is needed.
    #[error("no values")]
    Empty,
    /// Fewer values than the statistic needs (e.g. a sample standard deviation of one value).
    #[error("{got} value(s), at least {needed} needed")]
    TooFew {
        /// Values needed.
        needed: usize,
        /// Values given.
        got: usize,
    },
    /// A value (or a paired difference) is NaN or infinite.
    #[error("value {index} is not finite ({value})")]
    NonFinite {
        /// Position of the value in its slice.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Paired slices of different lengths.
    #[error("paired samples differ in length: {a} vs {b}")]
    LengthMismatch {
        /// Length of the first slice.
        a: usize,
        /// Length of the second slice.
        b: usize,
    },
    /// A confidence level outside the open interval $(0, 1)$.
    #[error("confidence level {0} is not in (0, 1)")]
    InvalidLevel(f64),
    /// A bootstrap with no resamples.
    #[error("the bootstrap needs at least one resample")]
    NoResamples,
    /// More successes than trials.
    #[error("{successes} successes in {n} trials")]
    SuccessesExceedTrials {
        /// Successes given.
        successes: usize,
        /// Trials given.
        n: usize,
    },
    /// A probability outside $[0, 1]$ (or NaN).
    #[error("probability {0} is not in [0, 1]")]
    InvalidProbability(f64),
}

/// Result of the statistics functions.
pub type Result<T> = std::result::Result<T, StatsError>;

/// A closed confidence interval $[\text{low}, \text{high}]$.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ConfidenceInterval {
    /// Lower limit.
    pub low: f64,
    /// Upper limit.
    pub high: f64,
}

impl ConfidenceInterval {
    /// Whether $x$ lies in the closed interval.
    pub fn contains(&self, x: f64) -> bool {
        (self.low..=self.high).contains(&x)
    }

    /// $\text{high} - \text{low}$.
    pub fn width(&self) -> f64 {
        self.high - self.low
    }
}

/// A percentile-bootstrap confidence interval (see [`bootstrap_mean_ci`]).
pub type BootstrapCi = ConfidenceInterval;

/// A binomial proportion confidence interval (see [`wilson_ci`], [`clopper_pearson_ci`]).
pub type ProportionCi = ConfidenceInterval;

fn check_finite(xs: &[f64]) -> Result<()> {
    match xs.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(StatsError::NonFinite {
            index,
            value: xs[index],
        }),
        None => Ok(()),
    }
}

fn check_level(level: f64) -> Result<()> {
    if level > 0.0 && level < 1.0 {
        Ok(())
    } else {
        Err(StatsError::InvalidLevel(level))
    }
}

fn checked(xs: &[f64]) -> Result<()> {
    if xs.is_empty() {
        return Err(StatsError::Empty);
    }
    check_finite(xs)
}

/// Arithmetic mean $\bar x = \tfrac1n\sum_i x_i$ (summed left to right).
///
/// # Errors
/// [`StatsError::Empty`] for no values, [`StatsError::NonFinite`] for a NaN or infinite one.
pub fn mean(xs: &[f64]) -> Result<f64> {
    checked(xs)?;
    Ok(xs.iter().sum::<f64>() / xs.len() as f64)
}

/// Sample standard deviation $s = \sqrt{\tfrac{1}{n-1}\sum_i (x_i - \bar x)^2}$ (numpy
/// `std(ddof=1)`), two-pass.
///
/// # Errors
/// [`StatsError::Empty`], [`StatsError::NonFinite`], and [`StatsError::TooFew`] for a single
/// value (the $n-1$ estimate is undefined there).
pub fn sample_std(xs: &[f64]) -> Result<f64> {
    let m = mean(xs)?;
    if xs.len() < 2 {
        return Err(StatsError::TooFew {
            needed: 2,
            got: xs.len(),
        });
    }
    let ss: f64 = xs.iter().map(|x| (x - m) * (x - m)).sum();
    Ok((ss / (xs.len() - 1) as f64).sqrt())
}

/// SplitMix64 (Steele, Lea & Flood 2014): the whole state is one `u64`, the output a bijective
/// mix of it; identical on every platform.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in $[0, n)$ for $n \ge 1$, without bias (Lemire 2019, multiply and reject).
    fn below(&mut self, n: u64) -> u64 {
        let mut m = u128::from(self.next_u64()) * u128::from(n);
        if (m as u64) < n {
            let threshold = n.wrapping_neg() % n;
            while (m as u64) < threshold {
                m = u128::from(self.next_u64()) * u128::from(n);
            }
        }
        (m >> 64) as u64
    }
}

/// The $p$-quantile of sorted, non-empty `sorted` by linear interpolation between order
/// statistics (numpy's default): with $h = (B-1)p$,
/// $x_{\lfloor h\rfloor} + (h - \lfloor h\rfloor)(x_{\lfloor h\rfloor+1} - x_{\lfloor h\rfloor})$.
fn quantile_linear(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Percentile-bootstrap confidence interval of the mean of `xs`, seeded and deterministic.
///
/// Draws `resamples` ($B$) resamples of size $n$ with replacement (SplitMix64 seeded with `seed`,
/// see the module docs), takes each one's mean $\bar x^*_b$, and returns the
/// $\alpha/2$ and $1 - \alpha/2$ linear-interpolation quantiles of the sorted
/// $\bar x^*_1 \le \dots \le \bar x^*_B$, $\alpha = 1 - \text{level}$. For $n = 1$ the interval is
/// the point $[x_1, x_1]$ and nothing is drawn. A few thousand resamples make the limits
/// reproducible to well below the interval's own uncertainty; 10 000 is a good default.
///
/// # Errors
/// [`StatsError::Empty`], [`StatsError::NonFinite`], [`StatsError::InvalidLevel`] (`level` not in
/// $(0, 1)$) and [`StatsError::NoResamples`] (`resamples == 0`).
pub fn bootstrap_mean_ci(
    xs: &[f64],
    level: f64,
    resamples: usize,
    seed: u64,
) -> Result<BootstrapCi> {
    checked(xs)?;
    check_level(level)?;
    if resamples == 0 {
        return Err(StatsError::NoResamples);
    }
    if xs.len() == 1 {
        return Ok(BootstrapCi {
            low: xs[0],
            high: xs[0],
        });
    }
    let n = xs.len();
    let mut rng = SplitMix64(seed);
    let mut means: Vec<f64> = (0..resamples)
        .map(|_| {
            (0..n)
                .map(|_| xs[rng.below(n as u64) as usize])
                .sum::<f64>()
                / n as f64
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let alpha = 1.0 - level;
    Ok(BootstrapCi {
        low: quantile_linear(&means, 0.5 * alpha),
        high: quantile_linear(&means, 1.0 - 0.5 * alpha),
    })
}

/// One row of an aggregate table: $n$, mean, sample std and bootstrap CI of the mean (see
/// [`summarize`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// [`mean`].
    pub mean: f64,
    /// [`sample_std`]; `None` for a single value.
    pub std: Option<f64>,
    /// [`bootstrap_mean_ci`] of the mean.
    pub ci: BootstrapCi,
}

/// [`mean`], [`sample_std`] (`None` when $n = 1$) and [`bootstrap_mean_ci`] of `xs` in one call,
/// e.g. for the `n, mean, std, ci_low, ci_high` columns of an aggregate table over replicates.
///
/// # Errors
/// As [`bootstrap_mean_ci`].
pub fn summarize(xs: &[f64], level: f64, resamples: usize, seed: u64) -> Result<Summary> {
    let ci = bootstrap_mean_ci(xs, level, resamples, seed)?;
    Ok(Summary {
        n: xs.len(),
        mean: mean(xs)?,
        std: if xs.len() < 2 {
            None
        } else {
            Some(sample_std(xs)?)
        },
        ci,
    })
}

/// Largest number of non-zero differences for which [`wilcoxon_signed_rank`] uses the exact null
/// distribution (when there are also no ties and no zeros).
pub const WILCOXON_EXACT_MAX_N: usize = 25;

/// How a Wilcoxon signed-rank $p$-value was computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WilcoxonMethod {
    /// Exact null distribution of $T^+$ (no ties, no zeros, $n \le 25$).
    Exact,
    /// Normal approximation with tie and continuity corrections.
    Normal,
    /// No non-zero difference: nothing to test, $p = 1$.
    NoData,
}

/// A two-sided Wilcoxon signed-rank test of paired differences (see [`wilcoxon_signed_rank`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wilcoxon {
    /// Non-zero differences, the $n$ of the test.
    pub n_nonzero: usize,
    /// $T^+$: sum of the ranks of $|d_i|$ over the positive differences.
    pub r_plus: f64,
    /// $T^-$: sum of the ranks over the negative differences ($T^+ + T^- = n(n+1)/2$).
    pub r_minus: f64,
    /// The two-sided statistic $\min(T^+, T^-)$ (scipy's `statistic`).
    pub statistic: f64,
    /// Corrected standard score of the normal approximation (`None` unless
    /// [`WilcoxonMethod::Normal`]).
    pub z: Option<f64>,
    /// Two-sided $p$-value.
    pub p_value: f64,
    /// How `p_value` was computed.
    pub method: WilcoxonMethod,
}

/// Two-sided Wilcoxon signed-rank test of $H_0$: the differences `d` are symmetric about 0.
///
/// Zeros are dropped (the "wilcox" zero method); the $n$ remaining $|d_i|$ are ranked
/// $1..n$, ties getting their average rank, and $T^+ = \sum_{d_i > 0} R_i$.
///
/// - **Exact** (no ties, no zeros, $n \le$ [`WILCOXON_EXACT_MAX_N`]): $c_n(s)$, the number of
///   subsets of $\{1..n\}$ with sum $s$, by the recursion $c_k(s) = c_{k-1}(s) + c_{k-1}(s-k)$, and
///   $p = \min\bigl(1,\ 2\min(P(T^+ \le t), P(T^+ \ge t))\bigr)$ with
///   $P(T^+ \le t) = 2^{-n}\sum_{s \le t} c_n(s)$.
/// - **Normal** otherwise: $\mu = n(n+1)/4$,
///   $\sigma^2 = \frac{n(n+1)(2n+1)}{24} - \frac{\sum_j (t_j^3 - t_j)}{48}$ over tie groups of size
///   $t_j$, $z = \frac{T^+ - \mu - \tfrac12\operatorname{sgn}(T^+ - \mu)}{\sigma}$ and
///   $p = 2\Phi(-|z|)$.
///
/// Ties are exact floating-point equality of $|d_i|$, as in scipy.
///
/// # Errors
/// [`StatsError::Empty`] for no differences, [`StatsError::NonFinite`].
pub fn wilcoxon_signed_rank(d: &[f64]) -> Result<Wilcoxon> {
    checked(d)?;
    let mut nz: Vec<f64> = d.iter().copied().filter(|&x| x != 0.0).collect();
    let n = nz.len();
    let has_zeros = n < d.len();
    if n == 0 {
        return Ok(Wilcoxon {
            n_nonzero: 0,
            r_plus: 0.0,
            r_minus: 0.0,
            statistic: 0.0,
            z: None,
            p_value: 1.0,
            method: WilcoxonMethod::NoData,
        });
    }
    nz.sort_by(|x, y| x.abs().total_cmp(&y.abs()));
    // Average ranks over groups of equal |d|; tie term Σ (t³ − t).
    let (mut r_plus, mut r_minus, mut tie_term) = (0.0f64, 0.0f64, 0.0f64);
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && nz[j].abs() == nz[i].abs() {
            j += 1;
        }
        let t = (j - i) as f64;
        let rank = (i + 1 + j) as f64 / 2.0; // mean of ranks i+1 ..= j
        for x in &nz[i..j] {
            if *x > 0.0 {
                r_plus += rank;
            } else {
                r_minus += rank;
            }
        }
        tie_term += t * t * t - t;
        i = j;
    }
    let has_ties = tie_term > 0.0;
    let statistic = r_plus.min(r_minus);
    let nf = n as f64;
    if !has_ties && !has_zeros && n <= WILCOXON_EXACT_MAX_N {
        let counts = signed_rank_counts(n);
        let t = r_plus as usize; // an integer without ties
        let below: u64 = counts[..=t].iter().sum();
        let above: u64 = counts[t..].iter().sum();
        let total = (1u64 << n) as f64;
        let p_value = (2.0 * below.min(above) as f64 / total).min(1.0);
        return Ok(Wilcoxon {
            n_nonzero: n,
            r_plus,
            r_minus,
            statistic,
            z: None,
            p_value,
            method: WilcoxonMethod::Exact,
        });
    }
    let mu = nf * (nf + 1.0) / 4.0;
    let sigma = ((nf * (nf + 1.0) * (2.0 * nf + 1.0) - tie_term / 2.0) / 24.0).sqrt();
    let dev = r_plus - mu;
    let z = (dev - 0.5 * sign(dev)) / sigma;
    let p_value = (2.0 * normal_cdf(-z.abs())).min(1.0);
    Ok(Wilcoxon {
        n_nonzero: n,
        r_plus,
        r_minus,
        statistic,
        z: Some(z),
        p_value,
        method: WilcoxonMethod::Normal,
    })
}

/// $\operatorname{sgn} x$ with $\operatorname{sgn} 0 = 0$ (numpy's `sign`).
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// $c_n(s)$ for $s = 0..n(n+1)/2$: subsets of $\{1..n\}$ summing to $s$ ($\sum_s c_n(s) = 2^n$,
/// exact in `u64` for $n \le 63$).
fn signed_rank_counts(n: usize) -> Vec<u64> {
    let max = n * (n + 1) / 2;
    let mut c = vec![0u64; max + 1];
    c[0] = 1;
    for k in 1..=n {
        for s in (k..=k * (k + 1) / 2).rev() {
            c[s] += c[s - k];
        }
    }
    c
}

/// Exact two-sided sign test: the $p$-value of `positive` successes in
/// $m = \text{positive} + \text{negative}$ trials under $\mathrm{Binomial}(m, \tfrac12)$
/// (`scipy.stats.binomtest(positive, m, 0.5).pvalue`).
///
/// With $k = \min(\text{positive}, \text{negative})$: $p = 1$ when $2k = m$ (including $m = 0$),
/// else $p = \min\bigl(1,\ 2P(K \le k)\bigr)$, by the symmetry of the null.
pub fn sign_test_p_value(positive: usize, negative: usize) -> f64 {
    let m = positive + negative;
    let k = positive.min(negative);
    if 2 * k == m {
        return 1.0;
    }
    // P(K ≤ k) = P(K ≥ m − k) for p = 1/2.
    (2.0 * fastslow_learn::binomial_upper_tail(m - k, m, 0.5)).min(1.0)
}

/// A paired comparison of two arms over replicates (see [`paired_comparison`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedComparison {
    /// The differences $d_i = a_i - b_i$, in the input order.
    pub differences: Vec<f64>,
    /// Number of pairs.
    pub n: usize,
    /// Mean difference $\bar d$.
    pub mean_difference: f64,
    /// Percentile-bootstrap confidence interval of $\bar d$.
    pub ci: BootstrapCi,
    /// Confidence level of `ci`.
    pub level: f64,
    /// Pairs with $d_i > 0$.
    pub n_positive: usize,
    /// Pairs with $d_i < 0$.
    pub n_negative: usize,
    /// Pairs with $d_i = 0$ (dropped by both tests).
    pub n_zero: usize,
    /// Two-sided Wilcoxon signed-rank test of the differences.
    pub wilcoxon: Wilcoxon,
    /// Exact two-sided sign test $p$-value ([`sign_test_p_value`]).
    pub sign_test_p: f64,
}

/// Paired comparison of arm `a` against arm `b` ($a_i$ and $b_i$ from the same replicate, i.e.
/// common random numbers): the differences $d = a - b$, their mean, its percentile-bootstrap CI
/// ([`bootstrap_mean_ci`] with `level`, `resamples`, `seed`), the signs, and both paired tests.
///
/// A claim "a < b" is a claim that $\bar d < 0$: pass `ci` to [`verdict`] with
/// [`Direction::Less`].
///
/// # Errors
/// [`StatsError::LengthMismatch`], [`StatsError::Empty`], [`StatsError::NonFinite`] (on `a`, on
/// `b`, or on a difference that overflows), [`StatsError::InvalidLevel`],
/// [`StatsError::NoResamples`].
pub fn paired_comparison(
    a: &[f64],
    b: &[f64],
    level: f64,
    resamples: usize,
    seed: u64,
) -> Result<PairedComparison> {
    if a.len() != b.len() {
        return Err(StatsError::LengthMismatch {
            a: a.len(),
            b: b.len(),
        });
    }
    checked(a)?;
    check_finite(b)?;
    let differences: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let mean_difference = mean(&differences)?;
    let ci = bootstrap_mean_ci(&differences, level, resamples, seed)?;
    let wilcoxon = wilcoxon_signed_rank(&differences)?;
    let n_positive = differences.iter().filter(|&&x| x > 0.0).count();
    let n_negative = differences.iter().filter(|&&x| x < 0.0).count();
    Ok(PairedComparison {
        n: differences.len(),
        n_zero: differences.len() - n_positive - n_negative,
        differences,
        mean_difference,
        ci,
        level,
        n_positive,
        n_negative,
        wilcoxon,
        sign_test_p: sign_test_p_value(n_positive, n_negative),
    })
}

/// The direction of a claim: the quantity is claimed below (`Less`) or above (`Greater`) a bound;
/// for a paired difference $a - b$ against 0, "a < b" is `Less`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Claimed below the bound (for differences: $a < b$, $\bar d < 0$).
    Less,
    /// Claimed above the bound (for differences: $a > b$, $\bar d > 0$).
    Greater,
}

/// The verdict on a claim, given a confidence interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The interval lies strictly on the claimed side of the bound.
    Reproduced,
    /// The interval contains the bound (touching counts as containing).
    NotSeparated,
    /// The interval lies strictly on the other side of the bound.
    Contradicted,
}

impl std::fmt::Display for Verdict {
    /// `reproduced`, `not separated`, `contradicted`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Reproduced => "reproduced",
            Verdict::NotSeparated => "not separated",
            Verdict::Contradicted => "contradicted",
        })
    }
}

/// Verdict on a claimed sign of a difference from the CI of the difference: [`verdict_bound`]
/// with bound 0. For "a < b" (`Direction::Less`): reproduced when $\text{high} < 0$,
/// contradicted when $\text{low} > 0$, not separated otherwise.
pub fn verdict(ci: ConfidenceInterval, claimed: Direction) -> Verdict {
    verdict_bound(ci, 0.0, claimed)
}

/// Verdict on a claim "quantity < bound" (`Direction::Less`) or "quantity > bound"
/// (`Direction::Greater`), e.g. "mean M-RMSZ < 1", from the quantity's CI: reproduced when the
/// closed interval lies strictly on the claimed side of `bound`, contradicted when it lies
/// strictly on the other side, not separated when it contains `bound`. A NaN limit or bound
/// gives not separated.
pub fn verdict_bound(ci: ConfidenceInterval, bound: f64, claimed: Direction) -> Verdict {
    let (below, above) = (ci.high < bound, ci.low > bound);
    match (claimed, below, above) {
        (Direction::Less, true, _) | (Direction::Greater, _, true) => Verdict::Reproduced,
        (Direction::Less, _, true) | (Direction::Greater, true, _) => Verdict::Contradicted,
        _ => Verdict::NotSeparated,
    }
}

fn check_counts(successes: usize, n: usize, level: f64) -> Result<()> {
    if n == 0 {
        return Err(StatsError::Empty);
    }
    if successes > n {
        return Err(StatsError::SuccessesExceedTrials { successes, n });
    }
    check_level(level)
}

/// Wilson score interval for a binomial proportion ($k$ = `successes` in $n$ trials), e.g. a
/// constraint-violation rate:
///
/// $$\frac{k + z^2/2}{n + z^2} \pm \frac{z}{n + z^2}\sqrt{\frac{k(n-k)}{n} + \frac{z^2}{4}},
/// \qquad z = \Phi^{-1}\!\left(\tfrac{1 + \text{level}}{2}\right),$$
///
/// without continuity correction, the low limit exactly 0 at $k = 0$ and the high limit exactly 1
/// at $k = n$ (as `scipy.stats.binomtest(k, n).proportion_ci(level, method="wilson")`). Good
/// coverage at small $n$ and at rates near 0, unlike the Wald interval.
///
/// # Errors
/// [`StatsError::Empty`] ($n = 0$), [`StatsError::SuccessesExceedTrials`],
/// [`StatsError::InvalidLevel`].
pub fn wilson_ci(successes: usize, n: usize, level: f64) -> Result<ProportionCi> {
    check_counts(successes, n, level)?;
    let z = normal_quantile(0.5 + 0.5 * level)?;
    let (k, nf) = (successes as f64, n as f64);
    let p = k / nf;
    let denom = 2.0 * (nf + z * z);
    let center = (2.0 * nf * p + z * z) / denom;
    let delta = z / denom * (4.0 * nf * p * (1.0 - p) + z * z).sqrt();
    Ok(ProportionCi {
        low: if successes == 0 { 0.0 } else { center - delta },
        high: if successes == n { 1.0 } else { center + delta },
    })
}

/// Clopper–Pearson ("exact") interval for a binomial proportion: with $\alpha = 1 - \text{level}$,
/// the low limit $p_L$ solves $P(K \ge k \mid p_L) = \alpha/2$ and the high limit $p_U$ solves
/// $P(K \le k \mid p_U) = \alpha/2$, i.e. the beta quantiles
/// $p_L = B^{-1}(\alpha/2;\ k, n-k+1)$, $p_U = B^{-1}(1-\alpha/2;\ k+1, n-k)$; $p_L = 0$ at $k = 0$,
/// $p_U = 1$ at $k = n$. Conservative: coverage at least `level` for every true rate.
///
/// Each limit is found by bisection on $[0, 1]$ to adjacent doubles, on
/// [`fastslow_learn::binomial_upper_tail`] ($= I_p(k, n-k+1)$); $p_U$ through the mirror
/// $p_U(k) = 1 - p_L(n - k)$. Agrees with scipy's `beta.ppf` to $10^{-13}$ at $n \le 1000$ and
/// about $3\cdot10^{-11}$ relative at $n = 10^6$ (the log-gamma terms of the tail), and with
/// `method="exact"` to its root-finder's tolerance ($\approx 4\cdot10^{-13}$); an interval at
/// $n = 10^6$ costs about 70 ms.
///
/// # Errors
/// [`StatsError::Empty`] ($n = 0$), [`StatsError::SuccessesExceedTrials`],
/// [`StatsError::InvalidLevel`].
pub fn clopper_pearson_ci(successes: usize, n: usize, level: f64) -> Result<ProportionCi> {
    check_counts(successes, n, level)?;
    let half_alpha = 0.5 * (1.0 - level);
    Ok(ProportionCi {
        low: clopper_pearson_low(successes, n, half_alpha),
        high: 1.0 - clopper_pearson_low(n - successes, n, half_alpha),
    })
}

/// $p$ with $P(K \ge k \mid n, p) = t$ ($0$ for $k = 0$), by bisection; the tail increases in $p$.
fn clopper_pearson_low(k: usize, n: usize, t: f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..1100 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if fastslow_learn::binomial_upper_tail(k, n, mid) < t {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// $1/\sqrt{\pi}$.
const FRAC_1_SQRT_PI: f64 = 0.564_189_583_547_756_3;

/// $e^{-x^2/2}$ without the error of rounding $x^2$: with $x_h$ = $x$ truncated to a multiple of
/// $1/16$ (so $x_h^2$ is exact), $e^{-x_h^2/2}\,e^{-(x - x_h)(x + x_h)/2}$ (Cody's trick).
fn exp_neg_half_square(x: f64) -> f64 {
    let xh = (16.0 * x).trunc() / 16.0;
    (-0.5 * xh * xh).exp() * (-0.5 * (x - xh) * (x + xh)).exp()
}

/// The upper tail $1 - \Phi(x) = \tfrac12 Q(\tfrac12, x^2/2)$ for $x \ge 0$, $Q$ the regularised
/// upper incomplete gamma function: the series of $P = 1 - Q$ for $x^2/2 < \tfrac32$, the
/// modified-Lentz continued fraction of $Q$ otherwise (Numerical Recipes' `gser`/`gcf`). The
/// common factor $e^{-s}s^{1/2}/\Gamma(\tfrac12)$, $s = x^2/2$, is formed from $x$ directly.
fn normal_upper_tail(x: f64) -> f64 {
    const A: f64 = 0.5;
    if x == 0.0 {
        return 0.5;
    }
    if x > 40.0 {
        return 0.0; // below the smallest subnormal
    }
    let s = 0.5 * x * x;
    let front = exp_neg_half_square(x) * x * std::f64::consts::FRAC_1_SQRT_2 * FRAC_1_SQRT_PI;
    if s < A + 1.0 {
        let (mut ap, mut del) = (A, 1.0 / A);
        let mut sum = del;
        for _ in 0..500 {
            ap += 1.0;
            del *= s / ap;
            sum += del;
            if del.abs() < sum.abs() * 0.25 * f64::EPSILON {
                break;
            }
        }
        0.5 * (1.0 - sum * front)
    } else {
        const TINY: f64 = 1e-300;
        let mut b = s + 1.0 - A;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..500 {
            let an = -(i as f64) * (i as f64 - A);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() <= f64::EPSILON {
                break;
            }
        }
        0.5 * front * h
    }
}

/// Standard normal CDF $\Phi(x) = \tfrac12\operatorname{erfc}(-x/\sqrt2)$, accurate to about
/// $10^{-15}$ relative in both tails (the tail is computed directly, never as $1 - \Phi$). Total:
/// $\Phi(-\infty) = 0$, $\Phi(+\infty) = 1$, and NaN gives NaN.
pub fn normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    let tail = normal_upper_tail(x.abs());
    if x < 0.0 { tail } else { 1.0 - tail }
}

/// Standard normal quantile $\Phi^{-1}(p)$: Acklam's rational approximation (relative error
/// $1.15\cdot10^{-9}$) refined by one Halley step on [`normal_cdf`], which brings it to about
/// $10^{-15}$; the upper half by symmetry, $\Phi^{-1}(p) = -\Phi^{-1}(1-p)$. $\Phi^{-1}(0) = -\infty$,
/// $\Phi^{-1}(1) = +\infty$ (as `scipy.stats.norm.ppf`).
///
/// # Errors
/// [`StatsError::InvalidProbability`] for $p \notin [0, 1]$ or NaN.
pub fn normal_quantile(p: f64) -> Result<f64> {
    if !(0.0..=1.0).contains(&p) {
        return Err(StatsError::InvalidProbability(p));
    }
    if p == 0.0 {
        return Ok(f64::NEG_INFINITY);
    }
    if p == 1.0 {
        return Ok(f64::INFINITY);
    }
    Ok(if p > 0.5 {
        -lower_normal_quantile(1.0 - p)
    } else {
        lower_normal_quantile(p)
    })
}

/// $\Phi^{-1}(p)$ for $0 < p \le \tfrac12$.
fn lower_normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.024_25;
    let x = if p < P_LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    };
    // One Halley step on Φ(x) − p: u = (Φ(x) − p)/φ(x).
    let e = normal_cdf(x) - p;
    let u = e * (2.0 * std::f64::consts::PI).sqrt() * (0.5 * x * x).exp();
    if u.is_finite() {
        x - u / (1.0 + 0.5 * x * u)
    } else {
        // p below ~1e-306: φ(x) underflows; keep the approximation.
        x
    }
}

#[cfg(test)]
mod tests;
