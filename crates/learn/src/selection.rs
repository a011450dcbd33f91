//! Run selection of long-term learning (paper Sec. IV-B.2) for one actuator.
//!
//! At each control step, for every past run $i$:
//! 1. **Local model.** $\hat m_i$ is the posterior of a *weak prior* given $\mathcal D_i^-$, run
//!    $i$'s statistics at the vertices the live run's newest $N_n$ points visited
//!    ([`ExperienceStore::recent_section`]). The weak prior has the static prior's mean and
//!    noise variance but a strength of only `local_prior_strength` (default 2) points, so
//!    $\hat m_i$ is essentially run $i$'s own least-squares fit, regularised just enough to be
//!    proper when its data are nearly collinear (e.g. a straight at constant turn rate). Runs
//!    with fewer than `min_local_points` points there are no candidates (verdict
//!    [`Verdict::TooLittleData`]).
//! 2. **Binomial test.** With the Student-t predictive of $\hat m_i$ at each live point $j$,
//!    count $K$ = the points with $|y_j - \hat\mu_{ij}| > 2\hat\sigma_{ij}$ ($\hat\sigma$ the
//!    predictive standard deviation). Under $\hat m_i$ each point is beyond with probability
//!    $p = P(|T_\nu| > 2\sqrt{\nu/(\nu-2)})$ ($\nu = 2a$, the model's own two-sided tail), so
//!    $K \sim \mathrm{Bin}(N_n, p)$; reject when the upper tail $P(K\' \ge K) < \alpha$.
//! 3. **Likelihood against the prior.** $\ln p(\mathcal D_n^- \mid \hat m_i) = \sum_j \ln
//!    \mathcal T(y_j \mid \hat m_i)$ (eq. 17); with equal run priors this is the log run
//!    posterior (16) up to a constant. Reject the run if it is below the same sum under the
//!    *prior* (the static prior for `longterm`, the fast-adaptation model for `fastslow`).
//! 4. **Weights.** $l_i = \exp(\ln p_i - \max_{\text{accepted}} \ln p)$, computed in log space,
//!    so the best run has weight 1 and $l_i \in (0, 1]$.
//! 5. **Fit.** The statistics $\sum_i l_i S_i^{\text{upcoming}}$ of the accepted runs over the
//!    upcoming section, which the caller turns into the posterior of its prior (8)-(11).
//!
//! Cost per step: O(runs × $N_n$), with no allocation once the verdict buffer has grown.

use fastslow_blr::{Nig, SuffStats, ln_gamma};

use crate::LearnError;
use crate::special::{binomial_upper_tail, tail_beyond_k_sigma};
use crate::store::{ExperienceStore, Section};

/// Why a past run was or was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Used in the fit with its weight.
    Accepted,
    /// Fewer than `min_local_points` points in the recently traversed section.
    TooLittleData,
    /// Too many live points beyond ±2σ of its predictions (binomial test).
    FailedBinomial,
    /// Less likely than the prior to have generated the live data.
    LessLikelyThanPrior,
}

/// The outcome of run selection for one past run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunVerdict {
    /// Past-run number (order of [`crate::ActuatorLearner::finish_run`] calls, from 0).
    pub run: usize,
    /// Effective number of its points in the recently traversed section $\mathcal D_i^-$.
    pub n_local: f64,
    /// Number of live points beyond ±`sigma_bound`·σ of its local model. Counting stops at the
    /// critical count once the run is sure to fail the binomial test.
    pub outside: usize,
    /// Binomial upper-tail p-value of `outside` (1 when not tested; for a failed run the
    /// p-value of the count where counting stopped, already below $\alpha$).
    pub p_value: f64,
    /// $\ln p(\mathcal D_n^- \mid \hat m_i)$ (−∞ when not computed: too little data; NaN when
    /// the run failed the binomial test before all live points were scored).
    pub log_lik: f64,
    /// Accepted or why not.
    pub verdict: Verdict,
    /// Data weight $l_i \in (0, 1]$ of its experience (0 unless accepted).
    pub weight: f64,
}

/// Run selection of one actuator at one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AxisSelection {
    /// Number of live points the test used.
    pub n_live: usize,
    /// $\ln p(\mathcal D_n^- \mid \text{prior})$, the rejection threshold of step 3.
    pub prior_log_lik: f64,
    /// One verdict per past run, in run order (empty when selection was not attempted).
    pub runs: Vec<RunVerdict>,
    /// Effective number of points $\sum_i l_i n_i$ of the upcoming-section fit.
    pub fit_points: f64,
}

impl AxisSelection {
    /// The accepted runs.
    pub fn accepted(&self) -> impl Iterator<Item = &RunVerdict> + '_ {
        self.runs.iter().filter(|r| r.verdict == Verdict::Accepted)
    }

    /// Number of accepted runs.
    pub fn n_accepted(&self) -> usize {
        self.accepted().count()
    }

    /// Sum of the accepted runs' weights.
    pub fn total_weight(&self) -> f64 {
        self.accepted().map(|r| r.weight).sum()
    }
}

/// Run selection of both actuators at the latest step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Selection {
    /// Translational actuator.
    pub v: AxisSelection,
    /// Rotational actuator.
    pub omega: AxisSelection,
}

/// The constants of run selection (from [`crate::LearnerConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SelectionParams {
    /// Significance level of the binomial test.
    pub alpha: f64,
    /// Band half-width in predictive standard deviations.
    pub sigma_bound: f64,
    /// Minimum live points for selection to be attempted.
    pub min_live_points: usize,
    /// Minimum points of a run in $\mathcal D_i^-$.
    pub min_local_points: f64,
}

/// The live points of the similarity test in structure-of-arrays form (built once per step).
#[derive(Debug, Clone, Default)]
pub struct LiveWindow {
    x0: Vec<f64>,
    x1: Vec<f64>,
    y: Vec<f64>,
    /// Quadratic features $(x_0^2, 2x_0x_1, x_1^2)$, so $\mathbf x^TV\mathbf x$ is a dot product.
    quad: Vec<[f64; 3]>,
}

impl LiveWindow {
    /// Refills from the store's recent live points.
    pub fn fill(&mut self, store: &ExperienceStore) {
        self.x0.clear();
        self.x1.clear();
        self.y.clear();
        self.quad.clear();
        for p in store.recent() {
            let (a, b) = (p.x[0], p.x[1]);
            self.x0.push(a);
            self.x1.push(b);
            self.y.push(p.y);
            self.quad.push([a * a, 2.0 * a * b, b * b]);
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}

/// Per-degrees-of-freedom constants, memoised: the local models of one step have only a few
/// distinct $\nu = 2a$ (the point counts of the runs in the recent section), and the log-gamma
/// and incomplete-beta evaluations dominate the per-run cost otherwise.
#[derive(Debug, Clone, Default)]
pub struct DofCache {
    /// $(\nu,\\; \ln\Gamma(\tfrac{\nu+1}2) - \ln\Gamma(\tfrac\nu2) - \tfrac12\ln(\nu\pi),\\; p)$ with
    /// $p$ the tail probability beyond `sigma_bound` (NaN until needed).
    entries: Vec<(f64, f64, f64)>,
    /// Per entry: $(n, k^*)$, the smallest count of $n$ live points that fails the binomial
    /// test (`usize::MAX` until needed).
    critical: Vec<(usize, usize)>,
    /// Index of the last hit: consecutive runs mostly share $\nu$.
    last: usize,
}

impl DofCache {
    const CAPACITY: usize = 256;

    fn index(&mut self, nu: f64) -> usize {
        if self.entries.get(self.last).is_some_and(|e| e.0 == nu) {
            return self.last;
        }
        if let Some(i) = self.entries.iter().position(|e| e.0 == nu) {
            self.last = i;
            return i;
        }
        if self.entries.len() >= Self::CAPACITY {
            self.entries.clear();
            self.critical.clear();
        }
        let c = ln_gamma(0.5 * (nu + 1.0))
            - ln_gamma(0.5 * nu)
            - 0.5 * (nu * std::f64::consts::PI).ln();
        self.entries.push((nu, c, f64::NAN));
        self.critical.push((usize::MAX, usize::MAX));
        self.last = self.entries.len() - 1;
        self.last
    }

    /// The log-density constant of a standard Student-t with $\nu$ degrees of freedom.
    fn log_const(&mut self, nu: f64) -> f64 {
        let i = self.index(nu);
        self.entries[i].1
    }

    /// [`tail_beyond_k_sigma`]`(k, ν)` (the cache holds one `k`: the caller's `sigma_bound`).
    fn tail(&mut self, nu: f64, k: f64) -> f64 {
        let i = self.index(nu);
        if self.entries[i].2.is_nan() {
            self.entries[i].2 = tail_beyond_k_sigma(k, nu);
        }
        self.entries[i].2
    }

    /// The smallest number of the `n` live points beyond the band that makes the binomial test
    /// reject at level `alpha` (`n + 1` if none does).
    fn critical_count(&mut self, nu: f64, k: f64, n: usize, alpha: f64) -> usize {
        let i = self.index(nu);
        if self.critical[i].0 != n {
            let p = self.tail(nu, k);
            let start = (n as f64 * p).floor() as usize;
            let kc = (start..=n)
                .find(|&c| binomial_upper_tail(c, n, p) < alpha)
                .unwrap_or(n + 1);
            self.critical[i] = (n, kc);
        }
        self.critical[i].1
    }

    /// [`binomial_upper_tail`]`(count, n, p)` with $p$ = [`DofCache::tail`]: the p-value of
    /// `count` of `n` live points beyond the band of a model with $\nu$ degrees of freedom.
    fn binomial_tail(&mut self, nu: f64, k: f64, count: usize, n: usize) -> f64 {
        let p = self.tail(nu, k);
        binomial_upper_tail(count, n, p)
    }
}

/// What the test needs of a model: mean weights, covariance factor $V$ (upper triangle),
/// noise scale $s^2 = b/a$ and $\nu = 2a$.
#[derive(Debug, Clone, Copy)]
struct Local {
    w: [f64; 2],
    v: [f64; 3],
    s2: f64,
    nu: f64,
}

impl Local {
    fn of(m: &Nig<2>) -> Self {
        let v = m.cov_factor();
        Self {
            w: [m.mean()[0], m.mean()[1]],
            v: [v[(0, 0)], v[(0, 1)], v[(1, 1)]],
            s2: m.noise_var(),
            nu: m.dof(),
        }
    }
}

/// The weak prior of the local models with the parts of (8)-(11) that do not depend on data
/// precomputed, so a local fit is a closed-form 2×2 solve (the same numbers as
/// [`Nig::posterior`], without its general checks, in the hot loop over past runs).
#[derive(Debug, Clone, Copy)]
pub struct WeakPrior {
    nig: Nig<2>,
    lam: [f64; 3],
    lam_w: [f64; 2],
    w_lam_w: f64,
}

impl WeakPrior {
    /// Wraps a NIG used as the local models' prior.
    pub fn new(nig: Nig<2>) -> Self {
        let l = nig.precision();
        let lw = l * nig.mean();
        Self {
            nig,
            lam: [l[(0, 0)], l[(0, 1)], l[(1, 1)]],
            lam_w: [lw[0], lw[1]],
            w_lam_w: nig.mean().dot(&lw),
        }
    }

    /// The NIG.
    pub fn nig(&self) -> &Nig<2> {
        &self.nig
    }

    /// The posterior given `s`, or `None` if its precision is numerically singular.
    fn fit(&self, s: &SuffStats<2>) -> Option<Local> {
        let l00 = self.lam[0] + s.xtlx[(0, 0)];
        let l01 = self.lam[1] + 0.5 * (s.xtlx[(0, 1)] + s.xtlx[(1, 0)]);
        let l11 = self.lam[2] + s.xtlx[(1, 1)];
        let det = l00 * l11 - l01 * l01;
        if det.is_nan() || det <= 1e-12 * l00 * l11 {
            return None;
        }
        let (r0, r1) = (self.lam_w[0] + s.xtly[0], self.lam_w[1] + s.xtly[1]);
        let inv = 1.0 / det;
        let (v00, v01, v11) = (l11 * inv, -l01 * inv, l00 * inv);
        let w0 = v00 * r0 + v01 * r1;
        let w1 = v01 * r0 + v11 * r1;
        let quad = (self.w_lam_w + s.ytly - (w0 * r0 + w1 * r1)).max(0.0);
        let a = self.nig.a() + 0.5 * s.sum_w.max(0.0);
        let b = self.nig.b() + 0.5 * quad;
        Some(Local {
            w: [w0, w1],
            v: [v00, v01, v11],
            s2: b / a,
            nu: 2.0 * a,
        })
    }
}

/// $\sum_j \ln \mathcal T(y_j \mid m)$ over the live window and the number of points beyond
/// $\pm k\sigma_j$ ($\sigma_j$ the predictive standard deviation; none when $\nu \le 2$).
pub fn window_log_lik(m: &Nig<2>, live: &LiveWindow, k: f64) -> (f64, usize) {
    window_log_lik_cached(&Local::of(m), live, k, usize::MAX, &mut DofCache::default())
}

/// As [`window_log_lik`]; stops counting as soon as `stop_at` points are beyond the band
/// (the run then fails the binomial test whatever the rest) and returns a NaN log-likelihood.
fn window_log_lik_cached(
    m: &Local,
    live: &LiveWindow,
    k: f64,
    stop_at: usize,
    cache: &mut DofCache,
) -> (f64, usize) {
    let w = m.w;
    let (s2, nu) = (m.s2, m.nu);
    let [v00, v01, v11] = m.v;
    let c = cache.log_const(nu) - 0.5 * s2.ln();
    let half_nu1 = 0.5 * (nu + 1.0);
    // |r| > kσ  ⟺  r² > k² s²(1+q) ν/(ν−2).
    let band = if nu > 2.0 {
        k * k * s2 * nu / (nu - 2.0)
    } else {
        f64::INFINITY
    };
    let inv_nu_s2 = 1.0 / (nu * s2);
    let mut outside = 0usize;
    // ln T_j = c − ½ln q_j − (ν+1)/2·ln(1 + r_j²/(νs²q_j)), q_j = 1 + xᵀVx
    //        = c + (ν/2)·ln q_j − (ν+1)/2·ln(q_j + r_j²/(νs²)).
    // Both sums of logs are taken as logs of products (all factors ≥ 1), flushed before they
    // could overflow: no division and only a handful of logs per run instead of 2 N_n.
    let (mut prod_q, mut prod_r) = (1.0f64, 1.0f64);
    let (mut ln_q, mut ln_r) = (0.0, 0.0);
    for j in 0..live.y.len() {
        let (a, b) = (live.x0[j], live.x1[j]);
        let f = live.quad[j];
        let q1 = 1.0 + v00 * f[0] + v01 * f[1] + v11 * f[2];
        let r = live.y[j] - w[0] * a - w[1] * b;
        let r2 = r * r;
        prod_q *= q1;
        prod_r *= q1 + r2 * inv_nu_s2;
        outside += usize::from(r2 > band * q1);
        if outside >= stop_at {
            return (f64::NAN, outside);
        }
        if prod_q > 1e100 {
            ln_q += prod_q.ln();
            prod_q = 1.0;
        }
        if prod_r > 1e100 {
            ln_r += prod_r.ln();
            prod_r = 1.0;
        }
    }
    ln_q += prod_q.ln();
    ln_r += prod_r.ln();
    let ll = c * live.y.len() as f64 + 0.5 * nu * ln_q - half_nu1 * ln_r;
    (ll, outside)
}

/// Runs selection for one actuator and returns the weighted statistics of the accepted runs
/// over `upcoming`. `prior` is the model accepted runs must beat (static or fast); `weak` the
/// weak prior of the local models. With fewer than `min_live_points` live points nothing is
/// selected (zero statistics, `out.runs` empty).
///
/// # Errors
/// Inconsistent statistics from the BLR core (not expected for data the store accepted).
// The inputs are distinct borrowed parts of the learner's state; bundling them would only
// move the same eight names into a struct built for every call.
#[allow(clippy::too_many_arguments)]
pub fn select_runs(
    store: &ExperienceStore,
    live: &LiveWindow,
    prior: &Nig<2>,
    weak: &WeakPrior,
    upcoming: Section,
    params: &SelectionParams,
    cache: &mut DofCache,
    out: &mut AxisSelection,
) -> Result<SuffStats<2>, LearnError> {
    out.runs.clear();
    out.n_live = live.len();
    out.fit_points = 0.0;
    out.prior_log_lik = f64::NEG_INFINITY;
    if live.len() < params.min_live_points || store.n_runs() == 0 {
        return Ok(SuffStats::zero());
    }
    let (prior_ll, _) = window_log_lik_cached(
        &Local::of(prior),
        live,
        params.sigma_bound,
        usize::MAX,
        cache,
    );
    out.prior_log_lik = prior_ll;
    let recent = store.recent_section();
    let n = live.len();
    let mut best = f64::NEG_INFINITY;
    for run in 0..store.n_runs() {
        let local = store.section(run, recent);
        let mut verdict = RunVerdict {
            run,
            n_local: local.sum_w,
            outside: 0,
            p_value: 1.0,
            log_lik: f64::NEG_INFINITY,
            verdict: Verdict::TooLittleData,
            weight: 0.0,
        };
        if local.sum_w >= params.min_local_points {
            let m = match weak.fit(&local) {
                Some(m) => m,
                // Singular only for degenerate statistics: let the BLR core name the problem.
                None => Local::of(&weak.nig().posterior(&local)?),
            };
            let kc = cache.critical_count(m.nu, params.sigma_bound, n, params.alpha);
            let (ll, outside) = window_log_lik_cached(&m, live, params.sigma_bound, kc, cache);
            verdict.log_lik = ll;
            verdict.outside = outside;
            if outside > 0 {
                verdict.p_value = cache.binomial_tail(m.nu, params.sigma_bound, outside, n);
            }
            verdict.verdict = if outside >= kc {
                Verdict::FailedBinomial
            } else if ll < prior_ll || ll.is_nan() {
                Verdict::LessLikelyThanPrior
            } else {
                best = best.max(ll);
                Verdict::Accepted
            };
        }
        out.runs.push(verdict);
    }
    let mut stats = SuffStats::zero();
    if best > f64::NEG_INFINITY {
        for r in out
            .runs
            .iter_mut()
            .filter(|r| r.verdict == Verdict::Accepted)
        {
            r.weight = (r.log_lik - best).exp();
            let s = store.section(r.run, upcoming);
            out.fit_points += r.weight * s.sum_w;
            stats += s.scaled(r.weight);
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::LivePoint;
    use nalgebra::{Matrix2, Vector2};

    /// The product-of-factors log-likelihood equals the sum of Student-t log densities, also
    /// for a model so wrong that the products must be flushed.
    #[test]
    fn window_log_lik_is_the_sum_of_predictive_log_densities() {
        let mut store = ExperienceStore::new(30);
        store.start_run();
        for j in 0..40 {
            let t = j as f64 * 0.1;
            let x = Vector2::new(t.sin(), 0.5 * (2.0 * t).cos());
            store
                .push(LivePoint {
                    x,
                    y: 3.0 * x[0] - x[1] + 0.1 * (7.0 * t).sin(),
                    vertex: None,
                })
                .unwrap();
        }
        let mut live = LiveWindow::default();
        live.fill(&store);
        assert_eq!(live.len(), 30);
        for (w, s2) in [
            (Vector2::new(3.0, -1.0), 0.01),
            (Vector2::new(-30.0, 40.0), 1e-4),
        ] {
            let m = Nig::from_strength(w, s2, 12.0, Matrix2::new(0.5, 0.1, 0.1, 0.2)).unwrap();
            let direct: f64 = store.recent().map(|p| m.predictive(&p.x).ln_pdf(p.y)).sum();
            let outside = store
                .recent()
                .filter(|p| {
                    let t = m.predictive(&p.x);
                    (p.y - t.loc).abs() > 2.0 * t.std_dev()
                })
                .count();
            let (ll, k) = window_log_lik(&m, &live, 2.0);
            assert!(
                (ll - direct).abs() < 1e-9 * (1.0 + direct.abs()),
                "{ll} vs {direct}"
            );
            assert_eq!(k, outside);
        }
    }
}

#[cfg(test)]
mod weak_tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    /// The critical count is the boundary of the binomial test: it rejects, one fewer does not.
    #[test]
    fn critical_count_is_the_test_boundary() {
        let mut cache = DofCache::default();
        for nu in [5.0, 12.0, 40.0, 1e6] {
            for n in [10usize, 30] {
                let kc = cache.critical_count(nu, 2.0, n, 0.05);
                let p = tail_beyond_k_sigma(2.0, nu);
                assert!(binomial_upper_tail(kc, n, p) < 0.05, "nu={nu} n={n}");
                assert!(binomial_upper_tail(kc - 1, n, p) >= 0.05, "nu={nu} n={n}");
            }
        }
    }

    /// The closed-form local fit is eqs. (8)-(11) of the BLR core.
    #[test]
    fn closed_form_fit_matches_posterior() {
        let nig = Nig::from_strength(
            Vector2::new(2.3, -2.8),
            0.04,
            2.0,
            Matrix2::new(0.04, 0.036, 0.036, 0.04),
        )
        .unwrap();
        let weak = WeakPrior::new(nig);
        let mut s = SuffStats::zero();
        for j in 0..25 {
            let t = j as f64 * 0.1;
            let x = Vector2::new(0.3 * t.sin(), 0.25 * (t - 0.3).sin());
            s.add_point(&x, 2.0 * x[0] - 2.5 * x[1] + 0.05 * (5.0 * t).cos(), 1.0)
                .unwrap();
        }
        let exact = Local::of(&nig.posterior(&s).unwrap());
        let fast = weak.fit(&s).unwrap();
        for (a, b) in exact
            .w
            .iter()
            .zip(fast.w.iter())
            .chain(exact.v.iter().zip(fast.v.iter()))
        {
            assert!((a - b).abs() < 1e-10 * (1.0 + a.abs()), "{a} vs {b}");
        }
        assert!((exact.s2 - fast.s2).abs() < 1e-12 && exact.nu == fast.nu);
    }
}
