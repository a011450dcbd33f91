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
//! Cost per step: O(runs × $N_n$) for [`select_runs`], the reference, with no allocation once
//! the verdict buffer has grown. [`select_runs_indexed`] gives the same result bit for bit in
//! O(runs) per step while the local models stay the same (see [`RunIndex`]): the
//! log-likelihoods are taken from window products multiplied in a fixed blocked order
//! (`blocked_products`) that a sliding window can maintain exactly.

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
    /// Absolute index (in the live run) of the first point: the number of points pushed into
    /// the live run before it.
    start: u64,
    x0: Vec<f64>,
    x1: Vec<f64>,
    y: Vec<f64>,
    /// Quadratic features $(x_0^2, 2x_0x_1, x_1^2)$, so $\mathbf x^TV\mathbf x$ is a dot product.
    quad: Vec<[f64; 3]>,
    /// Per point $(x_0, x_1, y, x_0^2, 2x_0x_1, x_1^2)$ together: what the index's lane loops
    /// read of a point, one load (and bounds check) instead of four.
    packed: Vec<[f64; 6]>,
}

impl LiveWindow {
    /// Refills from the store's recent live points.
    pub fn fill(&mut self, store: &ExperienceStore) {
        self.x0.clear();
        self.x1.clear();
        self.y.clear();
        self.quad.clear();
        self.packed.clear();
        for p in store.recent() {
            let (a, b) = (p.x[0], p.x[1]);
            let f = [a * a, 2.0 * a * b, b * b];
            self.x0.push(a);
            self.x1.push(b);
            self.y.push(p.y);
            self.quad.push(f);
            self.packed.push([a, b, p.y, f[0], f[1], f[2]]);
        }
        self.start = store.live_stamp().1 - self.y.len() as u64;
    }

    /// Absolute index in the live run of the first point (the points pushed before it).
    pub fn start(&self) -> u64 {
        self.start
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
    /// Per entry: $(n, [P(K \ge c)]_{c=0..=n})$, the binomial p-values of every count of $n$
    /// live points (NaN until needed): the same numbers [`binomial_upper_tail`] gives, computed
    /// once per distinct $(\nu, n, c)$ instead of once per run and step.
    p_values: Vec<(usize, Vec<f64>)>,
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
            self.p_values.clear();
        }
        let c = ln_gamma(0.5 * (nu + 1.0))
            - ln_gamma(0.5 * nu)
            - 0.5 * (nu * std::f64::consts::PI).ln();
        self.entries.push((nu, c, f64::NAN));
        self.critical.push((usize::MAX, usize::MAX));
        self.p_values.push((usize::MAX, Vec::new()));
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
        let i = self.index(nu);
        let (memo_n, memo) = &mut self.p_values[i];
        if *memo_n != n {
            *memo_n = n;
            memo.clear();
            memo.resize(n + 1, f64::NAN);
        }
        match memo.get_mut(count) {
            Some(v) => {
                if v.is_nan() {
                    *v = binomial_upper_tail(count, n, p);
                }
                *v
            }
            None => binomial_upper_tail(count, n, p),
        }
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

/// Length of the blocks of the window products (in absolute live-point indices; see
/// `blocked_products`).
const BLOCK: u64 = 8;

/// What scoring one live point needs of a local model: $w_0, w_1, V_{00}, V_{01}, V_{11}$,
/// the band $k^2 s^2\nu/(\nu-2)$ and $1/(\nu s^2)$.
type PointModel = [f64; 7];

/// The two factors of live point `j` under model `pm` and whether it lies beyond the band:
/// $q_j = 1 + \mathbf x_j^TV\mathbf x_j$, $g_j = q_j + r_j^2/(\nu s^2)$, $r_j^2 > \text{band}
/// \cdot q_j$. Every path of run selection evaluates a point through these expressions (Rust
/// never contracts them into fused multiply-adds), so they all see the same bits.
#[inline(always)]
fn point_factors(pm: &PointModel, a: f64, b: f64, y: f64, f: [f64; 3]) -> (f64, f64, bool) {
    let [w0, w1, v00, v01, v11, band, inv] = *pm;
    let q1 = 1.0 + v00 * f[0] + v01 * f[1] + v11 * f[2];
    let r = y - w0 * a - w1 * b;
    let r2 = r * r;
    (q1, q1 + r2 * inv, r2 > band * q1)
}

/// The products $\prod_j q_j$ and $\prod_j g_j$ over the live window, multiplied in a fixed
/// order that depends only on the window's absolute position, so that a sliding window can
/// update them exactly (bit for bit) in $O(1)$ per step ([`RunIndex`]).
///
/// The window's absolute point indices $[p_0, p_1)$ are cut at the multiples of
/// `BLOCK` (8) into pieces. Each product is $(T \cdot M)\cdot H$ with
/// - $T$: the first piece multiplied from its last point down to $p_0$ (a suffix product, so
///   that dropping the oldest point is the next suffix, already computed);
/// - $M = 1 \cdot P_1 \cdot P_2 \cdots$: the complete blocks in between in order, each block
///   $P_b$ multiplied from its first point to its last;
/// - $H$: the last piece from its first point to the newest (a prefix product, so that
///   appending a point is one multiplication);
///
/// and a window inside one block is just $T$. Every partial product starts at 1.
fn blocked_products(pm: &PointModel, live: &LiveWindow) -> (f64, f64) {
    let n = live.len() as u64;
    if n == 0 {
        return (1.0, 1.0);
    }
    let p0 = live.start;
    let factors = |j: usize| {
        let (q, g, _) = point_factors(pm, live.x0[j], live.x1[j], live.y[j], live.quad[j]);
        (q, g)
    };
    let product = |range: std::ops::Range<usize>, backwards: bool| {
        let (mut pq, mut pg) = (1.0f64, 1.0f64);
        let mut step = |j: usize| {
            let (q, g) = factors(j);
            pq *= q;
            pg *= g;
        };
        if backwards {
            range.rev().for_each(&mut step);
        } else {
            range.for_each(&mut step);
        }
        (pq, pg)
    };
    let (bt, bh) = (p0 / BLOCK, (p0 + n - 1) / BLOCK);
    if bt == bh {
        return product(0..n as usize, true);
    }
    let at = |b: u64| (b * BLOCK - p0) as usize;
    let t = product(0..at(bt + 1), true);
    let mut m = (1.0f64, 1.0f64);
    for b in bt + 1..bh {
        let p = product(at(b)..at(b + 1), false);
        m.0 *= p.0;
        m.1 *= p.1;
    }
    let h = product(at(bh)..n as usize, false);
    ((t.0 * m.0) * h.0, (t.1 * m.1) * h.1)
}

/// Products up to this are taken as they are; beyond (or an infinity or NaN: a grossly wrong
/// model) the log-likelihood is summed by `flushed_log_lik` instead. All factors are at
/// least 1 (up to round-off), so a final product below it proves that no partial product
/// overflowed.
const PRODUCT_LIMIT: f64 = 1e300;

/// $\sum_j \ln\mathcal T(y_j \mid m)$ from the window products (see `blocked_products`):
/// $\ln T_j = c - \tfrac12\ln q_j - \tfrac{\nu+1}2\ln(1 + r_j^2/(\nu s^2q_j)) = c +
/// \tfrac\nu2\ln q_j - \tfrac{\nu+1}2\ln g_j$, so the sum needs two logarithms per model,
/// not two per point.
fn log_lik_of(t: &Tested, pq: f64, pg: f64, live: &LiveWindow) -> f64 {
    if pq <= PRODUCT_LIMIT && pg <= PRODUCT_LIMIT {
        let nu = t.m.nu;
        t.c * live.len() as f64 + 0.5 * nu * pq.ln() - 0.5 * (nu + 1.0) * pg.ln()
    } else {
        flushed_log_lik(&t.point_model(), t.c, t.m.nu, live)
    }
}

/// The same sum when the products overflow: products flushed into their logarithm before
/// they could overflow.
fn flushed_log_lik(pm: &PointModel, c: f64, nu: f64, live: &LiveWindow) -> f64 {
    let (mut prod_q, mut prod_g) = (1.0f64, 1.0f64);
    let (mut ln_q, mut ln_g) = (0.0, 0.0);
    for j in 0..live.len() {
        let (q, g, _) = point_factors(pm, live.x0[j], live.x1[j], live.y[j], live.quad[j]);
        prod_q *= q;
        prod_g *= g;
        if prod_q > 1e100 {
            ln_q += prod_q.ln();
            prod_q = 1.0;
        }
        if prod_g > 1e100 {
            ln_g += prod_g.ln();
            prod_g = 1.0;
        }
    }
    ln_q += prod_q.ln();
    ln_g += prod_g.ln();
    c * live.len() as f64 + 0.5 * nu * ln_q - 0.5 * (nu + 1.0) * ln_g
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
    let t = Tested::new(*m, k, cache);
    let pm = t.point_model();
    let mut outside = 0usize;
    for j in 0..live.len() {
        let (_, _, out) = point_factors(&pm, live.x0[j], live.x1[j], live.y[j], live.quad[j]);
        outside += usize::from(out);
        if outside >= stop_at {
            return (f64::NAN, outside);
        }
    }
    let (pq, pg) = blocked_products(&pm, live);
    (log_lik_of(&t, pq, pg, live), outside)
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

/// A past run's local model with the per-model constants of the test, as the index keeps it.
#[derive(Debug, Clone, Copy)]
struct Tested {
    m: Local,
    /// $k^2 s^2\nu/(\nu-2)$: point $j$ is beyond the band iff $r_j^2 > \text{band}\cdot q_j$.
    band: f64,
    /// $1/(\nu s^2)$.
    inv_nu_s2: f64,
    /// $\ln\Gamma(\tfrac{\nu+1}2) - \ln\Gamma(\tfrac\nu2) - \tfrac12\ln(\nu\pi) - \tfrac12\ln s^2$.
    c: f64,
}

impl Tested {
    fn new(m: Local, k: f64, cache: &mut DofCache) -> Self {
        let log_const = cache.log_const(m.nu);
        Self {
            c: Self::log_density_const(log_const, m.s2),
            ..Self::without_const(m, k)
        }
    }

    /// As [`Tested::new`] with `c` left NaN: the index computes it only for runs whose
    /// log-likelihood it needs (those that pass the binomial test).
    fn without_const(m: Local, k: f64) -> Self {
        let (s2, nu) = (m.s2, m.nu);
        // The same expressions as `window_log_lik_cached`, so every number is bit-identical.
        let band = if nu > 2.0 {
            k * k * s2 * nu / (nu - 2.0)
        } else {
            f64::INFINITY
        };
        Self {
            m,
            band,
            inv_nu_s2: 1.0 / (nu * s2),
            c: f64::NAN,
        }
    }

    /// `c` from [`DofCache::log_const`]`(ν)` and $s^2$.
    #[inline(always)]
    fn log_density_const(log_const: f64, s2: f64) -> f64 {
        log_const - 0.5 * s2.ln()
    }

    /// The constants `point_factors` needs.
    fn point_model(&self) -> PointModel {
        let m = &self.m;
        [
            m.w[0],
            m.w[1],
            m.v[0],
            m.v[1],
            m.v[2],
            self.band,
            self.inv_nu_s2,
        ]
    }
}

/// The past runs' prefix sums vertex-major: `rows[v][run]` = [`ExperienceStore::prefix_at`]
/// `(run, v)`. A window of every run is then two sequential rows instead of two cache misses
/// per run (the runs' own arrays are kilobytes apart). Runs are appended as the store grows;
/// the copy is rebuilt only when the store's runs are replaced. Not kept (`usable` false) when
/// it would exceed [`VertexMajor::MAX_ENTRIES`] statistics.
#[derive(Debug, Clone, Default)]
struct VertexMajor {
    /// False until the first sync.
    synced: bool,
    epoch: u64,
    n_runs: usize,
    usable: bool,
    rows: Vec<Vec<SuffStats<2>>>,
    /// Largest [`ExperienceStore::span_end`] of the runs so far.
    end: u64,
    has_vertices: Vec<bool>,
    totals: Vec<SuffStats<2>>,
}

impl VertexMajor {
    /// 2²⁵ statistics (2 GiB would be 2²⁵ · 64 B): enough for 10,000 runs of a 3,000-vertex
    /// path; beyond it the index reads the store directly.
    const MAX_ENTRIES: u64 = 1 << 25;

    fn sync(&mut self, store: &ExperienceStore) {
        if !self.synced || self.epoch != store.epoch() || self.n_runs > store.n_runs() {
            *self = Self {
                synced: true,
                epoch: store.epoch(),
                usable: true,
                ..Self::default()
            };
        }
        if !self.usable {
            return;
        }
        let n = store.n_runs();
        if n == self.n_runs && !self.rows.is_empty() {
            return;
        }
        // Only the new runs can move the end of the covered vertices.
        let end = (self.n_runs..n)
            .filter_map(|r| store.span_end(r))
            .fold(self.end, u64::max);
        self.end = end;
        if (end + 1).saturating_mul(n as u64) > Self::MAX_ENTRIES {
            self.usable = false;
            self.rows = Vec::new();
            return;
        }
        for run in self.n_runs..n {
            for (v, row) in self.rows.iter_mut().enumerate() {
                row.push(store.prefix_at(run, v as u32));
            }
            self.has_vertices.push(store.has_vertices(run));
            self.totals.push(store.total(run));
        }
        // New rows (a run reached further along the path) hold every run.
        let end = end as usize;
        while self.rows.len() <= end {
            let v = self.rows.len() as u32;
            self.rows
                .push((0..n).map(|run| store.prefix_at(run, v)).collect());
        }
        self.n_runs = n;
    }

    /// [`ExperienceStore::section`] of every run, in run order, into `out`.
    fn sections(&self, store: &ExperienceStore, section: Section, out: &mut Vec<SuffStats<2>>) {
        out.clear();
        out.resize(store.n_runs(), SuffStats::zero());
        self.sections_of(store, section, 0, out);
    }

    /// [`ExperienceStore::section`] of runs `first .. first + out.len()` into `out`.
    fn sections_of(
        &self,
        store: &ExperienceStore,
        section: Section,
        first: usize,
        out: &mut [SuffStats<2>],
    ) {
        let runs = first..first + out.len();
        match section {
            Section::Vertices(v0, v1) if self.usable && !self.rows.is_empty() => {
                let last = self.rows.len() - 1;
                let row = |v: u32| &self.rows[(v as usize).min(last)][runs.clone()];
                let (a, b) = (row(v0), row(v1));
                let it = a
                    .iter()
                    .zip(b)
                    .zip(&self.has_vertices[runs.clone()])
                    .zip(&self.totals[runs.clone()]);
                for (o, (((pa, pb), &hv), tot)) in out.iter_mut().zip(it) {
                    *o = if !hv {
                        *tot
                    } else if v0 >= v1 {
                        SuffStats::zero()
                    } else {
                        *pb - *pa
                    };
                }
            }
            _ => {
                for (o, run) in out.iter_mut().zip(runs) {
                    *o = store.section(run, section);
                }
            }
        }
    }
}

/// Widest live window the index keeps excursion flags for (bits of a `u64`); wider windows
/// are scored by the exhaustive loop, with the same result.
const MAX_FLAGGED: usize = 64;

/// Runs scored together: independent computations in flight hide the latency and let the
/// compiler use SIMD across runs.
const LANES: usize = 8;

/// Slots of the ring of complete-block products: a window of at most `MAX_FLAGGED` points
/// has at most 7 complete blocks between its first and last piece, plus the one just
/// completed.
const RING: usize = MAX_FLAGGED / BLOCK as usize + 2;

/// `LANES` values, one per run of a `Chunk`.
type Lanes = [f64; LANES];

/// The two products $(\prod q, \prod g)$ of `LANES` runs.
type Pair = [Lanes; 2];

/// `LANES` past runs' index state, interleaved (structure of arrays within the chunk, array of
/// chunks), so a step streams the chunks in order and every lane loop vectorises.
#[derive(Debug, Clone, Copy)]
struct Chunk {
    /// The `PointModel` entries (zeros for runs without a model and the padding).
    pm: [Lanes; 7],
    /// Bit $l$ set iff run $l$ of the chunk has a local model (enough data in the section).
    has: u32,
    /// Per run: $\nu$ of its local model.
    nu: Lanes,
    /// Per run: $s^2$ of its local model.
    s2: Lanes,
    /// Per run: `Tested::c`, the log-density constant of its local model (NaN until its
    /// log-likelihood is first needed: a run that fails the binomial test needs none).
    c: Lanes,
    /// Per run: critical count $k^*$ for the window length `RunIndex::kc_for`.
    kc: [usize; LANES],
    /// Per run: bit $i$ set iff the $i$-th newest live point is beyond its band.
    flags: [u64; LANES],
    /// Per run: the number of set `flags` (counted where the flags change, in the lane loops,
    /// which the x86-64 build compiles with the `popcnt` instruction).
    count: [u32; LANES],
    /// Row $k$ (of `BLOCK` (8)): the suffix products of the first block from offset $k$ on.
    tail: [Pair; BLOCK as usize],
    /// Row `b % RING`: the products of complete block $b$.
    ring: [Pair; RING],
    /// $M$: the products of the complete blocks between the first and the last piece.
    mid: Pair,
    /// $H$: the products of the last piece.
    head: Pair,
    /// The window products $(T\cdot M)\cdot H$.
    prod: Pair,
}

impl Chunk {
    const EMPTY: Self = Self {
        pm: [[0.0; LANES]; 7],
        has: 0,
        nu: [0.0; LANES],
        s2: [0.0; LANES],
        c: [0.0; LANES],
        kc: [usize::MAX; LANES],
        flags: [0; LANES],
        count: [0; LANES],
        tail: [[[1.0; LANES]; 2]; BLOCK as usize],
        ring: [[[1.0; LANES]; 2]; RING],
        mid: [[1.0; LANES]; 2],
        head: [[1.0; LANES]; 2],
        prod: [[1.0; LANES]; 2],
    };

    /// The factors and excursion bits of live point `j` (as `point_factors`: the same
    /// expressions, so the same bits).
    #[inline(always)]
    fn point(&self, live: &LiveWindow, j: usize) -> (Pair, [u64; LANES]) {
        let [a, b, y, f0, f1, f2] = live.packed[j];
        let f = [f0, f1, f2];
        let [w0, w1, v00, v01, v11, band, inv] = &self.pm;
        let mut p = [[0.0; LANES]; 2];
        let mut out = [0u64; LANES];
        for l in 0..LANES {
            let q1 = 1.0 + v00[l] * f[0] + v01[l] * f[1] + v11[l] * f[2];
            let r = y - w0[l] * a - w1[l] * b;
            let r2 = r * r;
            p[0][l] = q1;
            p[1][l] = q1 + r2 * inv[l];
            out[l] = u64::from(r2 > band[l] * q1);
        }
        (p, out)
    }

    /// `log_lik_of` of run `l` from its window products (the same expressions, so the same
    /// bits).
    #[inline(always)]
    fn log_lik(&self, l: usize, live: &LiveWindow) -> f64 {
        let (pq, pg) = (self.prod[0][l], self.prod[1][l]);
        if pq <= PRODUCT_LIMIT && pg <= PRODUCT_LIMIT {
            let nu = self.nu[l];
            self.c[l] * live.len() as f64 + 0.5 * nu * pq.ln() - 0.5 * (nu + 1.0) * pg.ln()
        } else {
            flushed_log_lik(&self.pm.map(|v| v[l]), self.c[l], self.nu[l], live)
        }
    }

    /// Flags and products over the whole window, in the order of `blocked_products`.
    #[inline(always)]
    fn rebuild(&mut self, live: &LiveWindow) {
        let n = live.len();
        let p0 = live.start;
        let (bt, bh) = (p0 / BLOCK, (p0 + n as u64).saturating_sub(1) / BLOCK);
        let at = |b: u64| (b * BLOCK - p0) as usize;
        let mut bits = [0u64; LANES];
        let t_end = if n == 0 || bt == bh { n } else { at(bt + 1) };
        let mut t = [[1.0; LANES]; 2];
        for j in (0..t_end).rev() {
            let (p, o) = self.point(live, j);
            or_bits(&mut bits, &o, n - 1 - j);
            mul_pair(&mut t, &p);
            self.tail[((p0 + j as u64) % BLOCK) as usize] = t;
        }
        let mut mid = [[1.0; LANES]; 2];
        let mut head = [[1.0; LANES]; 2];
        if t_end < n {
            for b in bt + 1..bh {
                let mut block = [[1.0; LANES]; 2];
                for j in at(b)..at(b + 1) {
                    let (p, o) = self.point(live, j);
                    or_bits(&mut bits, &o, n - 1 - j);
                    mul_pair(&mut block, &p);
                }
                self.ring[(b % RING as u64) as usize] = block;
                mul_pair(&mut mid, &block);
            }
            for j in at(bh)..n {
                let (p, o) = self.point(live, j);
                or_bits(&mut bits, &o, n - 1 - j);
                mul_pair(&mut head, &p);
            }
        }
        self.flags = bits;
        self.count_flags();
        self.finish(t, mid, head);
    }

    /// `count` from `flags`.
    #[inline(always)]
    fn count_flags(&mut self) {
        for (c, f) in self.count.iter_mut().zip(&self.flags) {
            *c = f.count_ones();
        }
    }

    /// Stores $M$, $H$ and the window products $(T\cdot M)\cdot H$.
    #[inline(always)]
    fn finish(&mut self, tail: Pair, mid: Pair, head: Pair) {
        let mut p = tail;
        mul_pair(&mut p, &mid);
        mul_pair(&mut p, &head);
        self.mid = mid;
        self.head = head;
        self.prod = p;
    }

    /// The window slid by one point (`RunIndex::step` decides when and builds `s`).
    #[inline(always)]
    fn slide(&mut self, live: &LiveWindow, s: &Slide) {
        let n = live.len();
        let (p, o) = self.point(live, n - 1);
        for (f, o) in self.flags.iter_mut().zip(o) {
            *f = ((*f << 1) | o) & s.mask;
        }
        self.count_flags();
        let mut head = self.head;
        if s.completes {
            // The previous last block is complete: into the ring; the new point starts H.
            self.ring[((s.bh - 1) % RING as u64) as usize] = head;
            head = [[1.0; LANES]; 2];
        }
        mul_pair(&mut head, &p);
        if s.tail_moved {
            // Block bt (complete, the window's first BLOCK points) becomes the first piece.
            let mut t = [[1.0; LANES]; 2];
            for j in (0..BLOCK as usize).rev() {
                let (p, _) = self.point(live, j);
                mul_pair(&mut t, &p);
                self.tail[j] = t;
            }
        }
        let mid = if s.completes || s.tail_moved {
            let mut mid = [[1.0; LANES]; 2];
            for b in s.bt + 1..s.bh {
                mul_pair(&mut mid, &self.ring[(b % RING as u64) as usize]);
            }
            mid
        } else {
            self.mid
        };
        self.finish(self.tail[s.k0], mid, head);
    }
}

/// Elementwise `a *= b` of both products.
#[inline(always)]
fn mul_pair(a: &mut Pair, b: &Pair) {
    for i in 0..2 {
        for l in 0..LANES {
            a[i][l] *= b[i][l];
        }
    }
}

/// Sets bit `at` of each lane whose `o` is 1.
#[inline(always)]
fn or_bits(bits: &mut [u64; LANES], o: &[u64; LANES], at: usize) {
    for l in 0..LANES {
        bits[l] |= o[l] << at;
    }
}

/// What a one-point slide of the window does, the same for every run.
struct Slide {
    /// Keeps the window's `n` bits.
    mask: u64,
    /// The new point starts a block (the previous last one is complete).
    completes: bool,
    /// The first point left its block: the next block becomes the first piece.
    tail_moved: bool,
    /// First and last block of the new window.
    bt: u64,
    bh: u64,
    /// Offset of the new first point in its block.
    k0: usize,
}

/// An index over the past runs' local models that makes run selection cheap per step while
/// giving exactly the selection of [`select_runs`] (same verdicts, counts, p-values,
/// log-likelihoods and weights, bit for bit; tested against it).
///
/// Why it is exact and what it saves:
/// - **Local models** $\hat m_i$ depend only on the stored runs and the recent section
///   $\mathcal D_i^-$, so they are fitted once per change of either (the store's
///   [`ExperienceStore::generation`] and [`ExperienceStore::recent_section`]), not at every step:
///   the section changes when the robot enters a new vertex, the window slides every step.
/// - **Excursion flags**: for each run, one bit per live point, set iff the point lies beyond
///   $\pm k\hat\sigma_{ij}$. While the local model is unchanged a point's bit never changes, so
///   when the window slides by one point only the new point is scored and the count $K$ is a
///   popcount. A run with $K \ge k^\*$ fails the binomial test — the exhaustive loop reports
///   exactly this (it stops at $k^\*$, records $k^\*$ and its p-value, no likelihood).
/// - **Log-likelihoods** (17) need the products $\prod_j q_j$, $\prod_j g_j$ over the window
///   (see `log_lik_of`). Both paths multiply in the blocked order of `blocked_products`,
///   which the index maintains per run as it slides: the newest point multiplies the last
///   piece $H$; the first piece's suffix products $T$ are computed once when a block becomes
///   the first one, so dropping the oldest point is a lookup; the complete blocks in between
///   are kept in a ring and $M$ is re-multiplied when a block enters or leaves. A step that
///   slides the window by one point thus scores one point per run (plus, every `BLOCK` (8)
///   steps, the block that becomes the first) and forms $(T\cdot M)\cdot H$, instead of
///   scoring the whole window. Anything else (new local models, a window that grew by more
///   than one point or moved by more, a restart) rebuilds the products over the whole window
///   in the same order.
///
/// A step is one pass over the runs, `LANES` (8) at a time: each chunk is refitted (new
/// section), rebuilt or slid, and its verdicts are taken while it is in cache.
///
/// Memory per past run and actuator: about 600 bytes (340 of them the window products),
/// plus the vertex-major copy of its prefix sums (64 bytes per vertex).
#[derive(Debug, Clone, Default)]
pub struct RunIndex {
    /// (store generation, recent section) the local models were fitted for.
    models_for: Option<(u64, Section)>,
    /// (live serial, $p_0$, $p_1$): the absolute live-point range the flags and products are
    /// for (`None`: rebuild).
    window_for: Option<(u64, u64, u64)>,
    /// Window length the critical counts are for.
    kc_for: usize,
    /// (store generation, upcoming section) the runs' `upcoming` statistics are for.
    upcoming_for: Option<(u64, Section)>,
    /// The prior's constants (its $\nu$ changes every step; kept apart so they do not crowd
    /// the local models' entries out of the shared cache).
    prior_cache: DofCache,
    /// Per run: effective number of its points in the recent section (a run has a local
    /// model, `Chunk::has`, iff this is at least `min_local_points`).
    n_local: Vec<f64>,
    /// Per run: `(count, n, p-value)` of the last binomial p-value computed for it.
    p_memo: Vec<(usize, usize, f64)>,
    /// The runs' flags, models and window products, `LANES` runs per chunk.
    chunks: Vec<Chunk>,
    /// Per run: its statistics over the upcoming section of `upcoming_for`.
    upcoming: Vec<SuffStats<2>>,
    /// Scratch: the runs' statistics in the recent or upcoming section.
    locals: Vec<SuffStats<2>>,
    /// Scratch: the accepted runs of the step, in run order.
    accepted: Vec<usize>,
    /// The store's prefix sums vertex-major.
    vm: VertexMajor,
    /// How often each path ran: rebuild, slide, slide completing a block, slide moving the
    /// first piece (for the tests, which must see every path).
    #[cfg(test)]
    paths: [usize; 4],
    /// Tests only: take the portable lane loops even where the CPU has AVX2, so that the
    /// randomised equality test covers both compilations of the same source.
    #[cfg(test)]
    portable_only: bool,
}

impl RunIndex {
    /// The upcoming-section statistics of every run, refreshed when the section moved.
    fn refresh_upcoming(&mut self, store: &ExperienceStore, upcoming: Section) {
        let key = (store.generation(), upcoming);
        if self.upcoming_for != Some(key) {
            self.vm.sync(store);
            self.vm.sections(store, upcoming, &mut self.locals);
            std::mem::swap(&mut self.upcoming, &mut self.locals);
            self.upcoming_for = Some(key);
        }
    }

    /// Brings local models, critical counts, excursion flags and window products up to date and
    /// appends every run's verdict to `out.runs`, one chunk at a time: each chunk is refitted,
    /// rebuilt or slid and then read while it is in cache, so a step is one pass over the
    /// index. The accepted runs are left in `accepted` (in run order); returns the largest
    /// log-likelihood among them (−∞ if none).
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        store: &ExperienceStore,
        live: &LiveWindow,
        weak: &WeakPrior,
        params: &SelectionParams,
        cache: &mut DofCache,
        prior_ll: f64,
        out: &mut AxisSelection,
    ) -> Result<f64, LearnError> {
        let n = live.len();
        let k = params.sigma_bound;
        let n_runs = store.n_runs();
        let recent = store.recent_section();
        let key = (store.generation(), recent);
        let refit = self.models_for != Some(key) || self.n_local.len() != n_runs;
        if refit {
            // New local models: everything derived from them is invalid until the pass ends.
            self.models_for = None;
            self.window_for = None;
            self.upcoming_for = None;
            self.kc_for = usize::MAX;
            self.vm.sync(store);
            // Only the models are reset: flags and products are rebuilt below, and clearing
            // 3 kB per chunk would cost more than the fits.
            self.chunks.resize(n_runs.div_ceil(LANES), Chunk::EMPTY);
            self.n_local.clear();
            self.n_local.resize(n_runs, 0.0);
            self.p_memo.clear();
            self.p_memo
                .resize(n_runs, (usize::MAX, usize::MAX, f64::NAN));
        }
        let new_kc = self.kc_for != n;
        let serial = store.live_stamp().0;
        let (p0, p1) = (live.start, live.start + n as u64);
        let op = match self.window_for {
            Some(w) if w == (serial, p0, p1) => WindowOp::Keep,
            Some((s, q0, q1))
                if s == serial
                    && q1 + 1 == p1
                    && (p0 == q0 || p0 == q0 + 1)
                    && q0 / BLOCK < (q1 - 1) / BLOCK
                    && (p0 / BLOCK == q0 / BLOCK || p0 / BLOCK < (q1 - 1) / BLOCK) =>
            {
                #[cfg(test)]
                {
                    self.paths[1] += 1;
                    self.paths[2] += usize::from((p1 - 1).is_multiple_of(BLOCK));
                    self.paths[3] += usize::from(p0 / BLOCK != q0 / BLOCK);
                }
                // The window slid by one point (it may also have grown by one): score the new
                // point, extend H, and when a block boundary is crossed move the completed
                // block into the ring or make the next block the first piece.
                WindowOp::Slide(Slide {
                    mask: if n >= 64 { u64::MAX } else { (1u64 << n) - 1 },
                    completes: (p1 - 1).is_multiple_of(BLOCK),
                    tail_moved: p0 / BLOCK != q0 / BLOCK,
                    bt: p0 / BLOCK,
                    bh: (p1 - 1) / BLOCK,
                    k0: (p0 % BLOCK) as usize,
                })
            }
            _ => {
                #[cfg(test)]
                {
                    self.paths[0] += 1;
                }
                WindowOp::Rebuild
            }
        };
        #[cfg(target_arch = "x86_64")]
        let wide = self.avx2();
        #[cfg(not(target_arch = "x86_64"))]
        let wide = false;
        let mut best = f64::NEG_INFINITY;
        self.accepted.clear();
        out.runs.reserve(n_runs);
        // Consecutive runs mostly share ν: the constants of the last one are reused.
        let mut last_const = (f64::NAN, 0.0);
        let mut last_kc = (f64::NAN, 0usize);
        let mut locals = [SuffStats::<2>::zero(); LANES];
        for (ci, chunk) in self.chunks.iter_mut().enumerate() {
            let first = ci * LANES;
            let len = LANES.min(n_runs - first);
            if refit {
                let locals = &mut locals[..len];
                self.vm.sections_of(store, recent, first, locals);
                chunk.has = 0;
                for (l, local) in locals.iter().enumerate() {
                    let pm = if local.sum_w >= params.min_local_points {
                        let m = match weak.fit(local) {
                            Some(m) => m,
                            None => Local::of(&weak.nig().posterior(local)?),
                        };
                        let t = Tested::without_const(m, k);
                        chunk.has |= 1 << l;
                        chunk.nu[l] = t.m.nu;
                        chunk.s2[l] = t.m.s2;
                        chunk.c[l] = f64::NAN;
                        t.point_model()
                    } else {
                        [0.0; 7]
                    };
                    for (v, x) in chunk.pm.iter_mut().zip(pm) {
                        v[l] = x;
                    }
                    self.n_local[first + l] = local.sum_w;
                }
                for l in len..LANES {
                    for v in &mut chunk.pm {
                        v[l] = 0.0;
                    }
                }
            }
            if new_kc {
                for l in 0..len {
                    if chunk.has & (1 << l) != 0 {
                        let nu = chunk.nu[l];
                        if nu != last_kc.0 {
                            last_kc = (nu, cache.critical_count(nu, k, n, params.alpha));
                        }
                        chunk.kc[l] = last_kc.1;
                    }
                }
            }
            match &op {
                WindowOp::Keep => {}
                WindowOp::Slide(s) => slide_chunk(wide, chunk, live, s),
                WindowOp::Rebuild => rebuild_chunk(wide, chunk, live),
            }
            for l in 0..len {
                let run = first + l;
                let mut verdict = RunVerdict {
                    run,
                    n_local: self.n_local[run],
                    outside: 0,
                    p_value: 1.0,
                    log_lik: f64::NEG_INFINITY,
                    verdict: Verdict::TooLittleData,
                    weight: 0.0,
                };
                if chunk.has & (1 << l) != 0 {
                    let count = chunk.count[l] as usize;
                    let kc = chunk.kc[l];
                    // Where the exhaustive loop stops: at the critical count.
                    let reported = count.min(kc);
                    if reported > 0 {
                        let memo = &mut self.p_memo[run];
                        if memo.0 != reported || memo.1 != n {
                            *memo = (
                                reported,
                                n,
                                cache.binomial_tail(chunk.nu[l], k, reported, n),
                            );
                        }
                        verdict.p_value = memo.2;
                    }
                    verdict.outside = reported;
                    if count >= kc {
                        verdict.log_lik = f64::NAN;
                        verdict.verdict = Verdict::FailedBinomial;
                    } else {
                        if chunk.c[l].is_nan() {
                            let nu = chunk.nu[l];
                            if nu.to_bits() != last_const.0.to_bits() {
                                last_const = (nu, cache.log_const(nu));
                            }
                            chunk.c[l] = Tested::log_density_const(last_const.1, chunk.s2[l]);
                        }
                        let ll = chunk.log_lik(l, live);
                        verdict.log_lik = ll;
                        verdict.verdict = if ll < prior_ll || ll.is_nan() {
                            Verdict::LessLikelyThanPrior
                        } else {
                            best = best.max(ll);
                            self.accepted.push(run);
                            Verdict::Accepted
                        };
                    }
                }
                out.runs.push(verdict);
            }
        }
        self.models_for = Some(key);
        self.kc_for = n;
        self.window_for = Some((serial, p0, p1));
        Ok(best)
    }

    /// Whether the AVX2 compilation of the lane loops is used: the CPU has it (and, in tests,
    /// the portable loops are not forced).
    #[cfg(target_arch = "x86_64")]
    fn avx2(&self) -> bool {
        #[cfg(test)]
        if self.portable_only {
            return false;
        }
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("popcnt")
    }
}

/// What a step does to the flags and window products of every chunk.
enum WindowOp {
    /// The same window as last time, the same models.
    Keep,
    /// The window slid by one point.
    Slide(Slide),
    /// Anything else: flags and products over the whole window.
    Rebuild,
}

/// `Chunk::rebuild`, through the AVX2 compilation if `wide`.
#[inline(always)]
fn rebuild_chunk(wide: bool, c: &mut Chunk, live: &LiveWindow) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` is `RunIndex::avx2`: the CPU has AVX2 and POPCNT.
        unsafe { avx2::rebuild(c, live) };
        return;
    }
    let _ = wide;
    c.rebuild(live);
}

/// `Chunk::slide`, through the AVX2 compilation if `wide`.
#[inline(always)]
fn slide_chunk(wide: bool, c: &mut Chunk, live: &LiveWindow, s: &Slide) {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` is `RunIndex::avx2`: the CPU has AVX2 and POPCNT.
        unsafe { avx2::slide(c, live, s) };
        return;
    }
    let _ = wide;
    c.slide(live, s);
}

/// The lane loops compiled for AVX2 (4 doubles per instruction instead of SSE2's 2) and
/// POPCNT, chosen at run time. Only the vector width differs: the same IEEE multiplications,
/// additions and comparisons in the same order (AVX2 without FMA, and Rust never contracts
/// `a * b + c`), so the results are the same bits as the portable loops and the exhaustive
/// selection's.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Chunk, LiveWindow, Slide};

    #[target_feature(enable = "avx2,popcnt")]
    pub(super) fn rebuild(c: &mut Chunk, live: &LiveWindow) {
        c.rebuild(live);
    }

    #[target_feature(enable = "avx2,popcnt")]
    pub(super) fn slide(c: &mut Chunk, live: &LiveWindow, s: &Slide) {
        c.slide(live, s);
    }
}

/// [`select_runs`] through a [`RunIndex`]: the same result, bit for bit, at a fraction of the
/// cost per step (see [`RunIndex`]). The index must be used with one store, weak prior and
/// `params` only (the learner keeps one per actuator).
///
/// # Errors
/// As [`select_runs`].
#[allow(clippy::too_many_arguments)]
pub fn select_runs_indexed(
    store: &ExperienceStore,
    live: &LiveWindow,
    prior: &Nig<2>,
    weak: &WeakPrior,
    upcoming: Section,
    params: &SelectionParams,
    cache: &mut DofCache,
    index: &mut RunIndex,
    out: &mut AxisSelection,
) -> Result<SuffStats<2>, LearnError> {
    if live.len() > MAX_FLAGGED {
        return select_runs(store, live, prior, weak, upcoming, params, cache, out);
    }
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
        &mut index.prior_cache,
    );
    out.prior_log_lik = prior_ll;
    let best = index.step(store, live, weak, params, cache, prior_ll, out)?;
    let mut stats = SuffStats::zero();
    if best > f64::NEG_INFINITY {
        index.refresh_upcoming(store, upcoming);
        for &run in &index.accepted {
            let r = &mut out.runs[run];
            r.weight = (r.log_lik - best).exp();
            let s = index.upcoming[run];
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
        for (w, s2, overflows) in [
            (Vector2::new(3.0, -1.0), 0.01, false),
            (Vector2::new(-30.0, 40.0), 1e-4, false),
            (Vector2::new(-30.0, 40.0), 1e-12, true),
        ] {
            let m = Nig::from_strength(w, s2, 12.0, Matrix2::new(0.5, 0.1, 0.1, 0.2)).unwrap();
            // The last model is so wrong that the window products overflow and the
            // log-likelihood is summed by the flushed loop instead.
            let t = Tested::new(Local::of(&m), 2.0, &mut DofCache::default());
            let (pq, pg) = blocked_products(&t.point_model(), &live);
            assert_eq!(!(pq <= PRODUCT_LIMIT && pg <= PRODUCT_LIMIT), overflows);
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

#[cfg(test)]
mod index_tests {
    use super::*;
    use crate::store::LivePoint;
    use nalgebra::{Matrix2, Vector2};
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    fn same_bits(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    fn assert_same(a: &AxisSelection, b: &AxisSelection, sa: &SuffStats<2>, sb: &SuffStats<2>) {
        assert_eq!(a.n_live, b.n_live);
        assert!(same_bits(a.prior_log_lik, b.prior_log_lik));
        assert!(same_bits(a.fit_points, b.fit_points));
        assert_eq!(a.runs.len(), b.runs.len());
        for (x, y) in a.runs.iter().zip(&b.runs) {
            assert_eq!(
                (x.run, x.outside, x.verdict),
                (y.run, y.outside, y.verdict),
                "{x:?} vs {y:?}"
            );
            assert!(same_bits(x.n_local, y.n_local), "{x:?} vs {y:?}");
            assert!(same_bits(x.p_value, y.p_value), "{x:?} vs {y:?}");
            assert!(same_bits(x.log_lik, y.log_lik), "{x:?} vs {y:?}");
            assert!(same_bits(x.weight, y.weight), "{x:?} vs {y:?}");
        }
        let bits = |s: &SuffStats<2>| {
            let mut v: Vec<u64> = s
                .xtlx
                .iter()
                .chain(s.xtly.iter())
                .map(|x| x.to_bits())
                .collect();
            v.push(s.ytly.to_bits());
            v.push(s.sum_w.to_bits());
            v
        };
        assert_eq!(bits(sa), bits(sb));
    }

    /// One point of a run in condition `gain` at step `k` (two-tone command, rate noise), with
    /// occasional gross spikes so that some runs pass the test with excursions and some
    /// products must be flushed.
    fn point(rng: &mut StdRng, k: usize, per_vertex: usize, gain: f64, spikes: bool) -> LivePoint {
        let t = k as f64 * 0.1;
        let x = Vector2::new(
            0.4 * (0.3 * t).sin() + 0.2 * (1.1 * t).sin(),
            0.3 * (0.2 * t + 0.4).sin(),
        );
        let mut y = 2.3 * gain * x[0] - 2.8 * x[1] + 0.2 * (rng.random::<f64>() - 0.5);
        if spikes && rng.random::<f64>() < 0.02 {
            y += 1e4 * (rng.random::<f64>() - 0.5);
        }
        LivePoint {
            x,
            y,
            vertex: (rng.random::<f64>() < 0.97).then_some((k / per_vertex) as u32),
        }
    }

    /// The index gives the exhaustive selection bit for bit: over many steps of live runs in
    /// several conditions against stores of up to 60 runs in four conditions, with gross
    /// spikes, points without vertex, whole runs without vertices (live and past: the
    /// `Section::Whole` paths), model calls after 0, 1 or several new points, run restarts, a
    /// growing store, a store whose runs are replaced by fewer (import), and windows of every
    /// length up to `n_recent`.
    #[test]
    fn indexed_selection_equals_exhaustive() {
        let weak = WeakPrior::new(
            Nig::from_strength(
                Vector2::new(2.3, -2.8),
                0.04,
                2.0,
                Matrix2::new(0.04, 0.036, 0.036, 0.04),
            )
            .unwrap(),
        );
        let prior = Nig::from_strength(
            Vector2::new(2.0, -2.8),
            0.04,
            100.0,
            Matrix2::new(0.04, 0.036, 0.036, 0.04),
        )
        .unwrap();
        let gains = [1.0, 1.3, 0.7, 1.05];
        let mut compared = [0usize; 4];
        let mut paths = [0usize; 4];
        let mut whole = 0usize;
        for (seed, n_recent) in [(1u64, 30usize), (2, 12), (3, 64), (4, 30)] {
            let mut rng = StdRng::seed_from_u64(seed);
            let params = SelectionParams {
                alpha: 0.05,
                sigma_bound: 2.0,
                min_live_points: 10.min(n_recent),
                min_local_points: 10.0,
            };
            let mut store = ExperienceStore::new(n_recent);
            let (mut c1, mut c2) = (DofCache::default(), DofCache::default());
            // Odd seeds take the portable lane loops, even seeds the AVX2 ones where the CPU
            // has them: both compilations must give the exhaustive selection's bits.
            let mut index = RunIndex {
                portable_only: seed % 2 == 1,
                ..RunIndex::default()
            };
            let mut live = LiveWindow::default();
            let (mut a, mut b) = (AxisSelection::default(), AxisSelection::default());
            for run in 0..60usize {
                if run == 45 && seed % 2 == 0 {
                    // The stored runs replaced by fewer of them: the index must start over.
                    let mut e = store.export();
                    e.runs.truncate(17);
                    store.import(&e).unwrap();
                }
                store.start_run();
                let gain = gains[run % gains.len()];
                let len = 80 + (run * 37) % 200;
                let spikes = run % 3 == 0;
                // Some runs without any vertex: past runs whose candidate experience is the
                // whole run, and live windows whose recent section is the whole run.
                let no_vertices = run % 11 == 5;
                // 3 to 9 points per vertex, so that new vertices (refits) fall on every
                // position relative to the blocks of the window products.
                let per_vertex = 3 + run % 7;
                let mut k = 0;
                while k < len {
                    // 0, 1 or several new points between model calls.
                    let d = [1usize, 1, 1, 0, 2, 5][rng.random_range(0..6)];
                    for _ in 0..d {
                        let mut p = point(&mut rng, k, per_vertex, gain, spikes);
                        if no_vertices {
                            p.vertex = None;
                        }
                        store.push(p).unwrap();
                        k += 1;
                    }
                    live.fill(&store);
                    let v = (k / per_vertex) as u32;
                    let upcoming = if no_vertices {
                        Section::Whole
                    } else {
                        Section::Vertices(v, v + 9)
                    };
                    whole += usize::from(store.recent_section() == Section::Whole);
                    let sa = select_runs(
                        &store, &live, &prior, &weak, upcoming, &params, &mut c1, &mut a,
                    )
                    .unwrap();
                    let sb = select_runs_indexed(
                        &store, &live, &prior, &weak, upcoming, &params, &mut c2, &mut index,
                        &mut b,
                    )
                    .unwrap();
                    assert_same(&a, &b, &sa, &sb);
                    for v in &a.runs {
                        compared[match v.verdict {
                            Verdict::Accepted => 0,
                            Verdict::FailedBinomial => 1,
                            Verdict::LessLikelyThanPrior => 2,
                            Verdict::TooLittleData => 3,
                        }] += 1;
                    }
                }
                store.finish_run();
            }
            paths.iter_mut().zip(index.paths).for_each(|(a, b)| *a += b);
        }
        // Every verdict occurred many times, and the index rebuilt and slid its window
        // products (also across block boundaries) many times, so each path was compared.
        assert!(compared.iter().all(|&c| c > 1000), "{compared:?}");
        assert!(paths.iter().all(|&c| c > 200), "{paths:?}");
        assert!(whole > 200, "{whole} steps with a whole-run recent section");
    }
}
