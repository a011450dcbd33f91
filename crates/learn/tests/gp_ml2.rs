//! ML-II of the GP baseline against a reference computation (numpy/scipy), a finite-difference
//! gradient check, and the optimiser on active bounds.
//!
//! The reference numbers below were produced by this Python (numpy 2.4.6, scipy 1.17.1), not
//! part of the project:
//!
//! ```text
//! import numpy as np
//! from scipy.optimize import minimize
//! n = 24; i = np.arange(n)
//! X = np.stack([np.sin(1.3 * i), 0.5 * np.cos(0.7 * i)], axis=1)
//! y = 0.8 * np.sin(2 * X[:, 0]) - 0.3 * X[:, 1] + 0.1 * np.sin(17.0 * i)
//! def lml(theta):                       # theta = [ln l0, ln l1, ln sf2, ln sn2]
//!     l = np.exp(theta[:2]); sf2, sn2 = np.exp(theta[2]), np.exp(theta[3])
//!     D = [(X[:, None, d] - X[None, :, d]) ** 2 / l[d] ** 2 for d in range(2)]
//!     K = sf2 * np.exp(-0.5 * (D[0] + D[1])); Ky = K + sn2 * np.eye(n)
//!     Kinv = np.linalg.inv(Ky); a = Kinv @ y
//!     val = -0.5 * y @ a - 0.5 * np.linalg.slogdet(Ky)[1] - 0.5 * n * np.log(2 * np.pi)
//!     W = np.outer(a, a) - Kinv         # R&W eq. 5.9
//!     g = [0.5 * np.sum(W * (K * D[0])), 0.5 * np.sum(W * (K * D[1])),
//!          0.5 * np.sum(W * K), 0.5 * sn2 * np.trace(W)]
//!     return val, np.array(g)
//! theta0 = np.log([0.5, 0.4, 0.3, 0.05]); print(lml(theta0))
//! s = np.maximum(X.std(axis=0), 1e-3); vv = max(np.mean(y ** 2), 1e-12)
//! lo = np.log([0.05 * s[0], 0.05 * s[1], 1e-4 * vv, 1e-4 * vv])
//! hi = np.log([20 * s[0], 20 * s[1], 10 * vv, 10 * vv])
//! neg = lambda t: tuple(-q for q in lml(t))
//! opts = dict(ftol=1e-15, gtol=1e-10, maxiter=10000)
//! r = minimize(neg, np.clip(theta0, lo, hi), jac=True, method='L-BFGS-B',
//!              bounds=list(zip(lo, hi)), options=opts)
//! lo2 = lo.copy(); lo2[3] = -4.5; hi2 = hi.copy(); hi2[0] = -0.5
//! r2 = minimize(neg, np.clip(theta0, lo2, hi2), jac=True, method='L-BFGS-B',
//!               bounds=list(zip(lo2, hi2)), options=opts)
//! print(X, y, lo, hi, r.x, -r.fun, r2.x, -r2.fun)   # all printed with repr()
//! ```

// Element-wise comparisons of parameter arrays read best with an index.
#![allow(clippy::needless_range_loop)]

use fastslow_learn::GpHyper;
use fastslow_learn::gp::ml2::{
    Ml2Bounds, Ml2Outcome, default_settings, fit_ml2, hyper_of, log_marginal_likelihood, theta_of,
};
use fastslow_learn::gp::optim::{BoxLbfgsSettings, minimize_box};
use nalgebra::Vector2;

/// `(X[:, 0], X[:, 1], y)` of the Python above, as printed by `repr`.
const DATA: [(f64, f64, f64); 24] = [
    (0.0, 0.5, -0.15),
    (0.963558185417193, 0.38242109364224425, 0.5388833926639948),
    (0.5155013718214642, 0.08498357145012052, 0.7136650287140366),
    (
        -0.6877661591839741,
        -0.25242305229992856,
        -0.6420473502155635,
    ),
    (
        -0.8834546557201531,
        -0.47111117033432903,
        -0.7331245391982321,
    ),
    (
        0.21511998808781552,
        -0.46822834364539817,
        0.4565320775371673,
    ),
    (0.998543345374605, -0.2451304106703501, 0.9014265469528151),
    (0.3190983623493521, 0.09325618471128744, 0.4114811917999885),
    (-0.8278264690856537, 0.3877829392551248, -0.9924996725457045),
    (
        -0.7619835839190321,
        0.49992931819170755,
        -0.8684617096207372,
    ),
    (0.4201670368266409, 0.3769511271716523, 0.5174724555248844),
    (0.9867719642746133, 0.07668693101893262, 0.6132668600677896),
    (0.1077536522994423, -0.25964432705834206, 0.269179754403964),
    (
        -0.9291240127343697,
        -0.47386080106555595,
        -0.5364234445477605,
    ),
    (
        -0.6048328224062841,
        -0.46521313605237696,
        -0.6778020028140584,
    ),
    (0.605539869719601, -0.23776846399799625, 0.7694886757562932),
    (0.9287952340772404, 0.1015024319093752, 0.8337095020053257),
    (
        -0.10863659542407976,
        0.39303514807051915,
        -0.29301682961863995,
    ),
    (
        -0.9869155581206493,
        0.49971729275050236,
        -0.9811913205211591,
    ),
    (
        -0.41936091607323134,
        0.37137458635183535,
        -0.6513037284461869,
    ),
    (0.7625584504796027, 0.0683686091039168, 0.8436859924284836),
    (0.8273279005953786, -0.26679219329455883, 0.7862978533237722),
    (
        -0.3199399618841981,
        -0.4764764584435899,
        -0.34972706334963416,
    ),
    (
        -0.9984950306638145,
        -0.46206640003656546,
        -0.49063851487087884,
    ),
];

/// scipy's `lo`.
const LO: [f64; 4] = [
    -3.342077873918014,
    -4.009995934888158,
    -10.02583617783043,
    -10.02583617783043,
];
/// scipy's `hi`.
const HI: [f64; 4] = [
    2.649386673189968,
    1.9814686122198242,
    1.4870892871397987,
    1.4870892871397987,
];

fn points() -> Vec<(Vector2<f64>, f64)> {
    DATA.iter()
        .map(|&(a, b, y)| (Vector2::new(a, b), y))
        .collect()
}

fn hand_set() -> GpHyper {
    GpHyper {
        length_scales: [0.5, 0.4],
        signal_var: 0.3,
        noise_var: 0.05,
    }
}

fn tight() -> BoxLbfgsSettings {
    BoxLbfgsSettings {
        max_iter: 500,
        gtol: 1e-9,
        ftol: 0.0,
        memory: 8,
    }
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (1.0 + b.abs())
}

/// numpy's value and R&W 5.9 gradient at θ₀ = ln[0.5, 0.4, 0.3, 0.05].
#[test]
fn log_marginal_likelihood_and_gradient_match_numpy() {
    let l = log_marginal_likelihood(&hand_set(), &points()).unwrap();
    let value = -3.212723450874204;
    let grad = [
        4.824571134568124,
        4.75430348205354,
        -1.6882365076430133,
        -5.8229993129572035,
    ];
    assert!(rel(l.value, value) < 1e-12, "{} vs {value}", l.value);
    for d in 0..4 {
        assert!(
            rel(l.grad[d], grad[d]) < 1e-11,
            "d={d}: {} vs {}",
            l.grad[d],
            grad[d]
        );
    }
}

/// Central differences of the value against the analytic gradient, at the reference point, near
/// the optimum and at two far-off points of the box (short and long length scales, high and low
/// noise).
#[test]
fn gradient_matches_finite_differences() {
    let pts = points();
    let at = [
        theta_of(&hand_set()),
        [-0.122, 0.834, -0.725, -5.04],
        [-3.0, 1.5, 1.0, -1.0],
        [1.5, -3.5, -8.0, -9.0],
    ];
    for theta in at {
        let l = log_marginal_likelihood(&hyper_of(&theta), &pts).unwrap();
        for d in 0..4 {
            let h = 1e-5;
            let (mut tp, mut tm) = (theta, theta);
            tp[d] += h;
            tm[d] -= h;
            let fp = log_marginal_likelihood(&hyper_of(&tp), &pts).unwrap().value;
            let fm = log_marginal_likelihood(&hyper_of(&tm), &pts).unwrap().value;
            let fd = (fp - fm) / (2.0 * h);
            // Truncation O(h² f⁽³⁾) and round-off O(ε|f|/h) are both far below 1e-6 here.
            assert!(
                (l.grad[d] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
                "θ={theta:?} d={d}: analytic {} vs fd {fd}",
                l.grad[d]
            );
        }
    }
}

#[test]
fn data_scaled_bounds_match_numpy() {
    let b = Ml2Bounds::for_data(&points()).unwrap();
    for d in 0..4 {
        assert!(
            rel(b.lo[d], LO[d]) < 1e-13,
            "lo {d}: {} vs {}",
            b.lo[d],
            LO[d]
        );
        assert!(
            rel(b.hi[d], HI[d]) < 1e-13,
            "hi {d}: {} vs {}",
            b.hi[d],
            HI[d]
        );
    }
    assert!(b.contains(&theta_of(&hand_set())));
}

/// From the same start, the box L-BFGS reaches scipy's L-BFGS-B optimum (interior here).
#[test]
fn ml2_optimum_matches_scipy_lbfgsb() {
    let pts = points();
    let scipy_theta = [
        -0.12238171795319157,
        0.8340895545010579,
        -0.725290564199127,
        -5.038065206816155,
    ];
    let scipy_lml = 12.40908935243441;
    let b = Ml2Bounds { lo: LO, hi: HI };
    // The default settings (one start: the hand-set values) reach the optimum's value.
    let fit = fit_ml2(&hand_set(), &pts, &b, 1, &default_settings());
    assert_eq!(fit.outcome, Ml2Outcome::Fitted);
    assert_eq!(fit.starts_converged, 1);
    assert!(
        (fit.lml - scipy_lml).abs() < 1e-7,
        "{} vs {scipy_lml}",
        fit.lml
    );
    assert!(fit.lml > fit.lml_hand_set);
    // Tight settings pin the parameters down.
    let fit = fit_ml2(&hand_set(), &pts, &b, 1, &tight());
    let theta = theta_of(&fit.hyper);
    for d in 0..4 {
        assert!(
            (theta[d] - scipy_theta[d]).abs() < 1e-6,
            "d={d}: {} vs {}",
            theta[d],
            scipy_theta[d]
        );
    }
    assert!((fit.lml - scipy_lml).abs() < 1e-10, "{}", fit.lml);
    // More (Halton) starts can only find the same or a better optimum.
    let multi = fit_ml2(&hand_set(), &pts, &b, 6, &default_settings());
    assert_eq!(multi.starts_ok, 6);
    assert!(multi.lml >= scipy_lml - 1e-7, "{}", multi.lml);
}

/// With bounds that cut the optimum off (ℓ₀ ≤ e^{-0.5}, σn² ≥ e^{-4.5}), both solvers stop on
/// the same face of the box: two active bounds, the free coordinates at scipy's values.
#[test]
fn active_bounds_match_scipy_lbfgsb() {
    let pts = points();
    let (mut lo, mut hi) = (LO, HI);
    lo[3] = -4.5;
    hi[0] = -0.5;
    let scipy_theta = [-0.5, 0.6514240569614084, -1.3095567779585597, -4.5];
    let scipy_lml = 10.233321176457554;
    let fit = fit_ml2(&hand_set(), &pts, &Ml2Bounds { lo, hi }, 1, &tight());
    let theta = theta_of(&fit.hyper);
    assert!((theta[0] - -0.5).abs() < 1e-15, "{}", theta[0]);
    assert!((theta[3] - -4.5).abs() < 1e-15, "{}", theta[3]);
    for d in [1, 2] {
        assert!(
            (theta[d] - scipy_theta[d]).abs() < 1e-6,
            "d={d}: {} vs {}",
            theta[d],
            scipy_theta[d]
        );
    }
    assert!((fit.lml - scipy_lml).abs() < 1e-10, "{}", fit.lml);
    // The answer is a KKT point: the objective's gradient pushes out of the box on both active
    // faces (−∂ln p/∂ln ℓ₀ < 0 at the upper bound, −∂ln p/∂ln σn² > 0 at the lower one).
    let neg = |t: &[f64], g: &mut [f64]| {
        let l = log_marginal_likelihood(&hyper_of(&[t[0], t[1], t[2], t[3]]), &pts)?;
        for i in 0..4 {
            g[i] = -l.grad[i];
        }
        Some(-l.value)
    };
    let r = minimize_box(neg, &[-0.5, theta[1], theta[2], -4.5], &lo, &hi, &tight()).unwrap();
    assert!(r.g[0] < -1.0 && r.g[3] > 1.0, "{:?}", r.g);
    assert!(r.g[1].abs() < 1e-8 && r.g[2].abs() < 1e-8, "{:?}", r.g);
}

// ---------------------------------------------------------------------------------------------
// The fitted GP in the learner: its log marginal likelihood against the hand-set one's, and the
// Fig. 4-style comparison (simulated Grizzly; the Warthog DRIVE logs when present).

use std::collections::BTreeMap;
use std::path::Path;

use fastslow_dynamics::{DT, RobotModel};
use fastslow_learn::gp::ml2::Ml2Fit;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, Block, GpFit, GpLearner, GpMean, LearnError,
    LearnerConfig, ModelQuery, Predictor, Quantiles, RunMetrics, evaluate_sequence, evaluate_with,
};
use fastslow_sim::{Course, PlantConfig, PurePursuit, fig4_sequence, simulate_runs};

/// The `gp` learner, recording the ML-II fit of each run before it is dropped.
struct Recorder {
    gp: GpLearner,
    fits: Vec<Ml2Fit>,
}

impl ActuatorLearner for Recorder {
    fn name(&self) -> &'static str {
        self.gp.name()
    }
    fn start_run(&mut self) {
        self.gp.start_run();
    }
    fn observe(&mut self, s: &ActuatorSample) -> Result<(), LearnError> {
        self.gp.observe(s)
    }
    fn model(&mut self, q: &ModelQuery) -> Result<RobotModel, LearnError> {
        self.gp.model(q)
    }
    fn finish_run(&mut self) {
        if let Some(f) = self.gp.ml2_fit(Axis::Omega) {
            self.fits.push(*f);
        }
        self.gp.finish_run();
    }
    fn predictor(&mut self, q: &ModelQuery, axis: Axis) -> Result<Predictor<'_>, LearnError> {
        self.gp.predictor(q, axis)
    }
}

/// The Fig. 4 runs on the simulated Grizzly (as `fig4_sim.rs`), the first `runs` of them.
fn sim_blocks(runs: usize) -> (Vec<Block>, BTreeMap<i64, String>) {
    let seq: Vec<_> = fig4_sequence().into_iter().take(runs).collect();
    let base = PlantConfig {
        seed: 4,
        ..PlantConfig::default()
    };
    let samples =
        simulate_runs(&Course::fig4(), &seq, &base, &PurePursuit::new(2.0), 200.0).unwrap();
    let mut blocks: Vec<Block> = Vec::new();
    let mut config = BTreeMap::new();
    for s in &samples {
        let run = i64::from(s.run);
        if blocks.last().is_none_or(|b| b.run != run) {
            blocks.push(Block {
                run,
                vertex: Some(Vec::new()),
                ..Block::default()
            });
            config.insert(run, s.config.clone());
        }
        let b = blocks.last_mut().unwrap();
        b.vertex.as_mut().unwrap().push(s.vertex as u32);
        b.v_cmd.push(s.v_cmd);
        b.omega_cmd.push(s.omega_cmd);
        b.v.push(s.v);
        b.omega.push(s.omega);
    }
    (blocks, config)
}

fn gp_cfg(fit: GpFit, mean: GpMean) -> LearnerConfig {
    LearnerConfig {
        gp_fit: fit,
        gp_mean: mean,
        ..LearnerConfig::default()
    }
}

/// Evaluates the GP with `cfg`, returning its metrics and the per-run ML-II fits.
fn eval_gp(
    blocks: &[Block],
    cfg: &LearnerConfig,
    h: usize,
    dt: f64,
) -> (Vec<RunMetrics>, Vec<Ml2Fit>) {
    let mut rec = Recorder {
        gp: GpLearner::new(cfg).unwrap(),
        fits: Vec::new(),
    };
    let m = evaluate_with(blocks, &mut rec, Axis::Omega, h, dt).unwrap();
    (m, rec.fits)
}

/// ML-II maximises the log marginal likelihood of each run's training data from a start at the
/// hand-set values, so the fitted value must not be below the hand-set one's (this fails if the
/// gradient's sign, the line search or the bookkeeping of the best start is wrong, or if the
/// hand-set values fall outside the data-scaled bounds).
#[test]
fn fitted_likelihood_is_at_least_the_hand_set_one_on_simulated_runs() {
    let (blocks, _) = sim_blocks(5);
    for mean in [GpMean::Prior, GpMean::LinearFit] {
        let (m, fits) = eval_gp(&blocks, &gp_cfg(GpFit::Ml2, mean), 30, DT);
        assert_eq!(m.len(), 5);
        // Run 1 has no previous run (too few points: hand-set kept); runs 2..5 fit on their
        // predecessor.
        assert_eq!(fits.len(), 5, "{mean:?}");
        assert_eq!(
            fits[0].outcome,
            fastslow_learn::gp::ml2::Ml2Outcome::TooFewPoints
        );
        for f in &fits[1..] {
            assert_eq!(f.outcome, fastslow_learn::gp::ml2::Ml2Outcome::Fitted);
            assert!(f.lml.is_finite() && f.lml_hand_set.is_finite());
            assert!(f.lml >= f.lml_hand_set, "{mean:?}: {f:?}");
            println!(
                "{mean:?}: ln p fitted {:.1} vs hand-set {:.1}; ℓ = [{:.3}, {:.3}], σf² = {:.4}, σn² = {:.4}",
                f.lml,
                f.lml_hand_set,
                f.hyper.length_scales[0],
                f.hyper.length_scales[1],
                f.hyper.signal_var,
                f.hyper.noise_var
            );
        }
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    Quantiles::of(&mut xs).unwrap().median
}

const VARIANTS: [(GpFit, GpMean, &str); 6] = [
    (GpFit::Fixed, GpMean::Prior, "gp fixed/prior"),
    (GpFit::Ml2, GpMean::Prior, "gp ml2/prior"),
    (GpFit::Fixed, GpMean::Zero, "gp fixed/zero"),
    (GpFit::Ml2, GpMean::Zero, "gp ml2/zero"),
    (GpFit::Fixed, GpMean::LinearFit, "gp fixed/linear-fit"),
    (GpFit::Ml2, GpMean::LinearFit, "gp ml2/linear-fit"),
];

/// Per variant: medians over runs of the runs' median RMSE and RMSZ (all runs, and per
/// configuration when `config` names them), with the BLR learners beside them.
fn table(blocks: &[Block], config: Option<&BTreeMap<i64, String>>, h: usize, dt: f64, label: &str) {
    let mut rows: Vec<(String, Vec<RunMetrics>)> = Vec::new();
    for (fit, mean, name) in VARIANTS {
        let (m, fits) = eval_gp(blocks, &gp_cfg(fit, mean), h, dt);
        for f in &fits {
            assert!(
                f.lml >= f.lml_hand_set || f.lml_hand_set.is_nan(),
                "{name}: {f:?}"
            );
        }
        rows.push((name.to_string(), m));
    }
    for name in ["static", "fast", "fastslow"] {
        let m =
            evaluate_sequence(blocks, name, &LearnerConfig::default(), Axis::Omega, h, dt).unwrap();
        rows.push((name.to_string(), m));
    }
    println!(
        "\n{label}: median over runs of M-RMSE / M-RMSZ (rotational dynamics, {h}-step horizon)"
    );
    for (name, m) in &rows {
        assert!(
            m.iter()
                .all(|r| r.mrmse.median.is_finite() && r.mrmsz.median.is_finite())
        );
        let e = median(m.iter().map(|r| r.mrmse.median).collect());
        let z = median(m.iter().map(|r| r.mrmsz.median).collect());
        let mut line = format!("{name:<20} all {e:.4} / {z:.2}");
        if let Some(cfgs) = config {
            let mut names: Vec<&String> = cfgs.values().collect();
            names.sort();
            names.dedup();
            for c in names {
                let sel: Vec<&RunMetrics> = m.iter().filter(|r| &cfgs[&r.run] == c).collect();
                if sel.is_empty() {
                    continue;
                }
                let e = median(sel.iter().map(|r| r.mrmse.median).collect());
                let z = median(sel.iter().map(|r| r.mrmsz.median).collect());
                line += &format!(" | {c} {e:.4} / {z:.2}");
            }
        }
        println!("{line}");
    }
}

/// Warthog DRIVE rawlog blocks (`run`, `v_cmd`, `omega_cmd`, `v`, `omega`; empty = NaN), the
/// first `runs` runs.
fn warthog_blocks(path: &Path, runs: usize) -> Vec<Block> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let c = [
        col("run"),
        col("v_cmd"),
        col("omega_cmd"),
        col("v"),
        col("omega"),
    ];
    let num = |s: &str| {
        if s.is_empty() {
            f64::NAN
        } else {
            s.parse::<f64>().unwrap()
        }
    };
    let mut blocks: Vec<Block> = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let run: i64 = f[c[0]].parse().unwrap();
        if blocks.last().is_none_or(|b| b.run != run) {
            if blocks.len() == runs {
                break;
            }
            blocks.push(Block {
                run,
                ..Block::default()
            });
        }
        let b = blocks.last_mut().unwrap();
        b.v_cmd.push(num(f[c[1]]));
        b.omega_cmd.push(num(f[c[2]]));
        b.v.push(num(f[c[3]]));
        b.omega.push(num(f[c[4]]));
    }
    blocks
}

/// The measurement behind the report (slow: run with
/// `cargo test -p fastslow-learn --release --test gp_ml2 -- --ignored --nocapture`): the six GP
/// variants against `static`, `fast` and `fastslow` on the 20 simulated Fig. 4 runs and, if the
/// shared DRIVE dataset is present, on the first 8 runs of the Warthog grass and asphalt logs.
///
/// Measured (December 2026; median over runs of each run's median, M-RMSE rad/s / M-RMSZ):
///
/// | learner | simulated Grizzly, 20 runs | Warthog grass, 8 runs |
/// |---|---|---|
/// | gp fixed/prior (the paper's) | 0.0556 / 1.77 | 0.0377 / 2.29 |
/// | gp ml2/prior | 0.0525 / 1.40 | 0.0372 / 1.30 |
/// | gp fixed/zero | 0.0525 / 1.17 | 0.0475 / 1.83 |
/// | gp ml2/zero | 0.0533 / 1.00 | 0.0311 / 1.19 |
/// | gp fixed/linear-fit | 0.0516 / 1.48 | 0.0465 / 2.20 |
/// | gp ml2/linear-fit | 0.0452 / 1.19 | 0.0276 / 1.10 |
/// | static | 0.0642 / 2.18 | 0.0953 / 4.77 |
/// | fast | 0.0478 / 1.00 | 0.0344 / 1.03 |
/// | fastslow | 0.0460 / 0.97 | 0.0280 / 0.91 |
///
/// The asphalt log's runs are mostly shorter than the 61 samples a 3 s window needs, so its few
/// windows say nothing about the GP (every `prior`-mean variant equals `static` there).
#[test]
#[ignore = "slow measurement; run with --ignored --nocapture"]
fn fig4_style_comparison_of_the_gp_variants() {
    let (blocks, config) = sim_blocks(20);
    table(
        &blocks,
        Some(&config),
        30,
        DT,
        "simulated Grizzly, Fig. 4 sequence",
    );
    let dir = Path::new("/work/shared/datasets/drive-warthog");
    for file in ["warthog_grass_rawlog.csv", "warthog_asphalt_rawlog.csv"] {
        let p = dir.join(file);
        if !p.exists() {
            eprintln!("skipped: {} not found", p.display());
            continue;
        }
        // 20 Hz logs: a 3 s horizon is 60 steps.
        table(&warthog_blocks(&p, 8), None, 60, 0.05, file);
    }
}
