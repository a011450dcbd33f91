//! Run selection (`fastslow_learn::selection::select_runs`: binomial test, run posterior
//! (16)-(17), weights, weighted statistics) against a naive re-implementation from the raw
//! points: the local models by the dense posterior, Student-t densities written out with a
//! Lanczos log-gamma, the tail probability by quadrature of the density, and the binomial tail
//! as a direct sum. Derivation: `selection_naive.md`.

use std::collections::HashMap;

use fastslow_blr::Nig;
use fastslow_learn::selection::{LiveWindow, SelectionParams, select_runs};
use fastslow_learn::{
    AxisSelection, DofCache, ExperienceStore, LivePoint, Section, Verdict, WeakPrior,
};
use fastslow_proofs::{Point, config, dense_posterior};
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

/// $\ln\Gamma(x)$, $x > 0$, by the Lanczos approximation ($g = 7$, 9 terms; relative error
/// about $10^{-15}$), independent of the crates' implementation.
fn ln_gamma_lanczos(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1−x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln()
            - ln_gamma_lanczos(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// $\ln$ of the Student-t density with location `loc`, squared scale `s2` and `nu` degrees of
/// freedom, written out.
fn ln_t(y: f64, loc: f64, s2: f64, nu: f64) -> f64 {
    let z2 = (y - loc).powi(2) / s2;
    ln_gamma_lanczos(0.5 * (nu + 1.0))
        - ln_gamma_lanczos(0.5 * nu)
        - 0.5 * (nu * std::f64::consts::PI * s2).ln()
        - 0.5 * (nu + 1.0) * (1.0 + z2 / nu).ln()
}

/// $P(|T_\nu| > t_0)$ by composite Simpson quadrature of the density on $t = t_0/u$,
/// $u \in (0, 1]$: $2\int_0^1 f_\nu(t_0/u)\,t_0/u^2\,du$.
fn t_tail_quadrature(t0: f64, nu: f64) -> f64 {
    let m = 40_000;
    let h = 1.0 / m as f64;
    let f = |u: f64| {
        if u <= 0.0 {
            // The limit u → 0: C ν^{(ν+1)/2} t0^{−ν} u^{ν−1}, i.e. 1/(π t0) for ν = 1, else 0.
            return if nu == 1.0 {
                1.0 / (std::f64::consts::PI * t0)
            } else {
                0.0
            };
        }
        let t = t0 / u;
        ln_t(t, 0.0, 1.0, nu).exp() * t0 / (u * u)
    };
    let mut s = f(0.0) + f(1.0);
    for i in 1..m {
        s += f(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    2.0 * s * h / 3.0
}

/// $P(K \ge k)$ for $K \sim \mathrm{Bin}(n, p)$ as the direct sum of the pmf.
fn binomial_tail_direct(k: usize, n: usize, p: f64) -> f64 {
    (k..=n)
        .map(|j| {
            let mut c = 1.0;
            for i in 0..j {
                c *= (n - i) as f64 / (i + 1) as f64;
            }
            c * p.powi(j as i32) * (1.0 - p).powi((n - j) as i32)
        })
        .sum()
}

/// The naive verdict of one past run.
#[derive(Debug, Clone, Copy)]
struct Naive {
    verdict: Verdict,
    log_lik: f64,
    /// The verdict is within 1e-9 of a threshold (binomial p-value vs α, or the likelihood vs
    /// the prior's).
    ambiguous: bool,
}

/// One past run: (vertex, x, y) points.
type Run = Vec<(u32, Vector2<f64>, f64)>;

fn points_of(run: &Run, v0: u32, v1: u32) -> Vec<Point> {
    run.iter()
        .filter(|p| v0 <= p.0 && p.0 < v1)
        .map(|p| (p.1, p.2, 1.0))
        .collect()
}

fn window_ll(m: &Nig<2>, live: &[(u32, Vector2<f64>, f64)]) -> f64 {
    live.iter()
        .map(|(_, x, y)| {
            let q = 1.0 + x.dot(&(m.cov_factor() * x));
            ln_t(*y, m.mean().dot(x), m.noise_var() * q, m.dof())
        })
        .sum()
}

/// A scenario: past runs with weights near or far from the live run's, a live run, the prior
/// that runs must beat, the weak prior, the test's constants and the upcoming section.
#[derive(Debug, Clone)]
struct Scenario {
    past: Vec<Run>,
    live: Run,
    n_recent: usize,
    prior: Nig<2>,
    weak: Nig<2>,
    params: SelectionParams,
    upcoming: (u32, u32),
}

fn run_points(w: Vector2<f64>, noise: f64, n: usize, vmax: u32, phase: f64) -> Run {
    // Deterministic excitation and a fixed pseudo-noise sequence: the randomness is in the
    // weights, noise level, lengths and phase drawn by proptest.
    (0..n)
        .map(|j| {
            let t = phase + 0.37 * j as f64;
            let x = Vector2::new(t.sin(), 0.8 * (0.6 * t + 1.0).cos());
            let e = ((j as f64 * 12.9898 + phase * 78.233).sin() * 43_758.545).fract() * 2.0 - 1.0;
            ((j as u32 * vmax) / n as u32, x, w.dot(&x) + noise * e)
        })
        .collect()
}

fn scenario() -> impl Strategy<Value = Scenario> {
    let run = (
        prop_oneof![Just(0.0), 0.0f64..0.3, 0.5f64..3.0],
        -1.0f64..1.0,
        0.05f64..0.4,
        20usize..60,
        0.0f64..10.0,
    );
    (
        (-2.0f64..2.0, -3.0f64..0.0),
        proptest::collection::vec(run, 1..6),
        (0.05f64..0.3, 15usize..50, 0.0f64..10.0, 8usize..40),
        (5.0f64..100.0, 0.5f64..3.0, 0.005f64..0.2),
        (
            prop_oneof![Just(0.05), 0.01f64..0.3],
            1.5f64..2.5,
            5usize..15,
            5.0f64..15.0,
        ),
        (0u32..20, 1u32..20),
    )
        .prop_map(|(w, runs, live, prior, params, up)| {
            let w_live = Vector2::new(w.0, w.1);
            let past = runs
                .into_iter()
                .map(|(mag, dir, noise, n, phase)| {
                    let dw = Vector2::new(dir.cos(), dir.sin()) * mag;
                    run_points(w_live + dw, noise, n, 20, phase)
                })
                .collect();
            let m = Matrix2::new(0.5, 0.05, 0.05, 0.3);
            let (noise, n_live, phase, n_recent) = live;
            let live = run_points(w_live, noise, n_live, 20 * n_live as u32 / 50, phase);
            let prior = Nig::from_strength(
                w_live + Vector2::new(prior.1 - 1.5, 0.3),
                prior.2,
                prior.0,
                m,
            )
            .expect("proper prior");
            let weak = Nig::from_strength(Vector2::new(0.5, -1.0), 0.05, 2.0, m)
                .expect("proper weak prior");
            Scenario {
                past,
                live,
                n_recent,
                prior,
                weak,
                params: SelectionParams {
                    alpha: params.0,
                    sigma_bound: params.1,
                    min_live_points: params.2.min(n_recent),
                    min_local_points: params.3,
                },
                upcoming: (up.0, up.0 + up.1),
            }
        })
}

proptest! {
    #![proptest_config(config(96))]

    #[test]
    fn selection_matches_naive_reimplementation(s in scenario()) {
        // --- The crate.
        let mut store = ExperienceStore::new(s.n_recent);
        for run in &s.past {
            store.start_run();
            for (v, x, y) in run {
                store.push(LivePoint { x: *x, y: *y, vertex: Some(*v) }).unwrap();
            }
            store.finish_run();
        }
        store.start_run();
        for (v, x, y) in &s.live {
            store.push(LivePoint { x: *x, y: *y, vertex: Some(*v) }).unwrap();
        }
        let mut window = LiveWindow::default();
        window.fill(&store);
        let mut out = AxisSelection::default();
        let up = Section::Vertices(s.upcoming.0, s.upcoming.1);
        let stats = select_runs(
            &store, &window, &s.prior, &WeakPrior::new(s.weak), up, &s.params,
            &mut DofCache::default(), &mut out,
        ).unwrap();

        // --- Naive.
        let recent = &s.live[s.live.len().saturating_sub(s.n_recent)..];
        let n = recent.len();
        if n < s.params.min_live_points {
            prop_assert!(out.runs.is_empty());
            prop_assert_eq!(stats.sum_w, 0.0);
            return Ok(());
        }
        let v0 = recent.iter().map(|p| p.0).min().unwrap();
        let v1 = recent.iter().map(|p| p.0).max().unwrap() + 1;
        let prior_ll = window_ll(&s.prior, recent);
        prop_assert!((out.prior_log_lik - prior_ll).abs() <= 1e-9 * (1.0 + prior_ll.abs()),
            "prior ln p {} vs naive {prior_ll}", out.prior_log_lik);
        let mut tails: HashMap<u64, f64> = HashMap::new();
        let k = s.params.sigma_bound;
        let naive: Vec<Naive> = s.past.iter().map(|run| {
            let local = points_of(run, v0, v1);
            if (local.len() as f64) < s.params.min_local_points {
                return Naive { verdict: Verdict::TooLittleData, log_lik: f64::NEG_INFINITY, ambiguous: false };
            }
            let m = dense_posterior(&s.weak, &local).expect("weak prior keeps it proper");
            let nu = m.dof();
            // Live points beyond ±kσ, σ² = s²(1 + xᵀVx)·ν/(ν − 2) the predictive variance.
            let outside = recent.iter().filter(|(_, x, y)| {
                let var = m.noise_var() * (1.0 + x.dot(&(m.cov_factor() * x))) * nu / (nu - 2.0);
                (y - m.mean().dot(x)).abs() > k * var.sqrt()
            }).count();
            let p = *tails.entry(nu.to_bits()).or_insert_with(|| t_tail_quadrature(k * (nu / (nu - 2.0)).sqrt(), nu));
            let pval = binomial_tail_direct(outside, n, p);
            let ll = window_ll(&m, recent);
            let near_binomial = (pval - s.params.alpha).abs() < 1e-9;
            if pval < s.params.alpha {
                return Naive { verdict: Verdict::FailedBinomial, log_lik: f64::NAN, ambiguous: near_binomial };
            }
            let near_prior = (ll - prior_ll).abs() < 1e-9 * (1.0 + prior_ll.abs());
            let verdict = if ll < prior_ll { Verdict::LessLikelyThanPrior } else { Verdict::Accepted };
            Naive { verdict, log_lik: ll, ambiguous: near_binomial || near_prior }
        }).collect();

        prop_assert_eq!(out.runs.len(), naive.len());
        let any_ambiguous = naive.iter().any(|r| r.ambiguous);
        for (c, r) in out.runs.iter().zip(&naive) {
            if !r.ambiguous {
                prop_assert_eq!(c.verdict, r.verdict, "run {}: crate {:?} naive {:?}", c.run, c, r);
            }
            if c.verdict == Verdict::Accepted && r.verdict == Verdict::Accepted {
                prop_assert!((c.log_lik - r.log_lik).abs() <= 1e-9 * (1.0 + r.log_lik.abs()),
                    "run {}: ln p {} vs naive {}", c.run, c.log_lik, r.log_lik);
            }
        }
        if any_ambiguous {
            return Ok(());
        }
        // Weights l_i = exp(ln p_i − max ln p) over the accepted runs, and the weighted
        // statistics of the upcoming section summed from the raw points.
        let best = naive.iter().filter(|r| r.verdict == Verdict::Accepted)
            .map(|r| r.log_lik).fold(f64::NEG_INFINITY, f64::max);
        let (mut sxx, mut sxy, mut syy, mut sw) = (Matrix2::zeros(), Vector2::zeros(), 0.0, 0.0);
        for ((c, r), run) in out.runs.iter().zip(&naive).zip(&s.past) {
            let l = if r.verdict == Verdict::Accepted { (r.log_lik - best).exp() } else { 0.0 };
            prop_assert!((c.weight - l).abs() <= 1e-9, "run {}: weight {} vs naive {l}", c.run, c.weight);
            for (x, y, _) in points_of(run, s.upcoming.0, s.upcoming.1) {
                sxx += x * x.transpose() * l;
                sxy += x * y * l;
                syy += l * y * y;
                sw += l;
            }
        }
        let rel = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + b.abs());
        prop_assert!(rel(stats.sum_w, sw) && rel(stats.ytly, syy), "{stats:?} vs {sw} {syy}");
        for i in 0..2 {
            prop_assert!(rel(stats.xtly[i], sxy[i]));
            for j in 0..2 {
                prop_assert!(rel(stats.xtlx[(i, j)], sxx[(i, j)]));
            }
        }
    }
}

/// The naive pieces themselves against known values: $\ln\Gamma$ at integers and halves, the
/// Cauchy tail ($\nu = 1$: $1 - \frac2\pi\arctan t$), the $\nu = 2$ tail
/// ($1 - t/\sqrt{2 + t^2}$) and a binomial tail summed by hand.
#[test]
fn naive_pieces_match_known_values() {
    assert!((ln_gamma_lanczos(5.0) - 24f64.ln()).abs() < 1e-13);
    assert!((ln_gamma_lanczos(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    assert!((ln_gamma_lanczos(10.5) - 1_133_278.388_7f64.ln()).abs() < 1e-9);
    for t in [0.5, 2.0, 4.0] {
        let cauchy = 1.0 - 2.0 / std::f64::consts::PI * f64::atan(t);
        assert!((t_tail_quadrature(t, 1.0) - cauchy).abs() < 1e-9, "t={t}");
        let two = 1.0 - t / (2.0 + t * t).sqrt();
        assert!((t_tail_quadrature(t, 2.0) - two).abs() < 1e-9, "t={t}");
    }
    // P(K ≥ 2), K ~ Bin(3, 0.5) = (3 + 1)/8.
    assert!((binomial_tail_direct(2, 3, 0.5) - 0.5).abs() < 1e-15);
    // P(K ≥ 1) = 1 − (1−p)^n.
    assert!((binomial_tail_direct(1, 30, 0.05) - (1.0 - 0.95f64.powi(30))).abs() < 1e-14);
}
