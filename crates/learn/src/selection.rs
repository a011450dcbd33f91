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
//!    $K \sim \mathrm{Bin}(N_n, p)$; reject when the upper tail $P(K' \ge K) < \alpha$.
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
    /// Number of live points beyond ±`sigma_bound`·σ of its local model.
    pub outside: usize,
    /// Binomial upper-tail p-value of `outside` (1 when not tested).
    pub p_value: f64,
    /// $\ln p(\mathcal D_n^- \mid \hat m_i)$ (−∞ when not computed).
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
}

impl LiveWindow {
    /// Refills from the store's recent live points.
    pub fn fill(&mut self, store: &ExperienceStore) {
        self.x0.clear();
        self.x1.clear();
        self.y.clear();
        for p in store.recent() {
            self.x0.push(p.x[0]);
            self.x1.push(p.x[1]);
            self.y.push(p.y);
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

/// $\sum_j \ln \mathcal T(y_j \mid m)$ over the live window and the number of points beyond
/// $\pm k\sigma_j$ ($\sigma_j$ the predictive standard deviation; none when $\nu \le 2$).
pub fn window_log_lik(m: &Nig<2>, live: &LiveWindow, k: f64) -> (f64, usize) {
    let w = m.mean();
    let v = m.cov_factor();
    let s2 = m.noise_var();
    let nu = m.dof();
    let (v00, v01, v11) = (v[(0, 0)], v[(0, 1)], v[(1, 1)]);
    let c = ln_gamma(0.5 * (nu + 1.0))
        - ln_gamma(0.5 * nu)
        - 0.5 * (nu * std::f64::consts::PI * s2).ln();
    let half_nu1 = 0.5 * (nu + 1.0);
    // |r| > kσ  ⟺  r² > k² s²(1+q) ν/(ν−2).
    let band = if nu > 2.0 {
        k * k * s2 * nu / (nu - 2.0)
    } else {
        f64::INFINITY
    };
    let inv_nu_s2 = 1.0 / (nu * s2);
    let mut ll = 0.0;
    let mut outside = 0usize;
    // Σ ln(1+q_j) as the log of a product: q_j ≥ 0 is small (≈ 2/n), so the product of ≤ 1000
    // such factors stays far from overflow, and one log replaces N_n of them.
    let mut prod_q = 1.0;
    for j in 0..live.y.len() {
        let (a, b) = (live.x0[j], live.x1[j]);
        let q1 = 1.0 + v00 * a * a + 2.0 * v01 * a * b + v11 * b * b;
        let r = live.y[j] - w[0] * a - w[1] * b;
        let r2 = r * r;
        prod_q *= q1;
        ll -= half_nu1 * (r2 * inv_nu_s2 / q1).ln_1p();
        if r2 > band * q1 {
            outside += 1;
        }
        if prod_q > 1e250 {
            ll -= 0.5 * prod_q.ln();
            prod_q = 1.0;
        }
    }
    ll += c * live.y.len() as f64 - 0.5 * prod_q.ln();
    (ll, outside)
}

/// Runs selection for one actuator and returns the weighted statistics of the accepted runs
/// over `upcoming`. `prior` is the model accepted runs must beat (static or fast); `weak` the
/// weak prior of the local models. With fewer than `min_live_points` live points nothing is
/// selected (zero statistics, `out.runs` empty).
///
/// # Errors
/// Inconsistent statistics from the BLR core (not expected for data the store accepted).
pub fn select_runs(
    store: &ExperienceStore,
    live: &LiveWindow,
    prior: &Nig<2>,
    weak: &Nig<2>,
    upcoming: Section,
    params: &SelectionParams,
    out: &mut AxisSelection,
) -> Result<SuffStats<2>, LearnError> {
    out.runs.clear();
    out.n_live = live.len();
    out.fit_points = 0.0;
    out.prior_log_lik = f64::NEG_INFINITY;
    if live.len() < params.min_live_points || store.n_runs() == 0 {
        return Ok(SuffStats::zero());
    }
    let (prior_ll, _) = window_log_lik(prior, live, params.sigma_bound);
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
            let m = weak.posterior(&local)?;
            let (ll, outside) = window_log_lik(&m, live, params.sigma_bound);
            verdict.log_lik = ll;
            verdict.outside = outside;
            let p = tail_beyond_k_sigma(params.sigma_bound, m.dof());
            verdict.p_value = binomial_upper_tail(outside, n, p);
            verdict.verdict = if verdict.p_value < params.alpha {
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
