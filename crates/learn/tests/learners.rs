//! Learners, run selection and evaluation on synthetic first-order actuators.

use fastslow_dynamics::{ActuatorModel, RobotModel, first_order_weights};
use fastslow_learn::eval::{percentile_sorted, predict_horizon};
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, Block, BlrKind, BlrLearner, LearnError, LearnerConfig,
    ModelQuery, Predictor, Quantiles, Selection, Verdict, evaluate_with, learner_by_name,
};
use nalgebra::{Matrix2, Vector2};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.1;

/// One simulated run of a rotational actuator with weights `w(vertex)`: 4 steps per vertex,
/// a two-tone command so that both regressors are excited, rate noise σ = 0.2.
fn simulate(n: usize, w: impl Fn(u32) -> Vector2<f64>, seed: u64) -> Vec<(u32, Vector2<f64>, f64)> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let mut omega = 0.0;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        let u = 0.5 * (0.3 * t).sin() + 0.3 * (1.1 * t + 0.5).sin();
        let vertex = (k / 4) as u32;
        let x = Vector2::new(u, omega);
        let y = w(vertex).dot(&x) + noise.sample(&mut rng);
        out.push((vertex, x, y));
        omega += DT * y;
    }
    out
}

fn feed(l: &mut dyn ActuatorLearner, pts: &[(u32, Vector2<f64>, f64)]) {
    for &(vertex, x, y) in pts {
        l.observe(&ActuatorSample {
            vertex: Some(vertex),
            v: None,
            omega: Some((x, y)),
        })
        .unwrap();
    }
}

#[test]
fn names_build_and_unknown_is_an_error() {
    let cfg = LearnerConfig::default();
    for name in fastslow_learn::LEARNER_NAMES {
        assert_eq!(learner_by_name(name, &cfg).unwrap().name(), name);
    }
    assert!(matches!(
        learner_by_name("ilc", &cfg),
        Err(LearnError::UnknownLearner(_))
    ));
    let mut bad = cfg;
    bad.n0 = -1.0;
    assert!(matches!(
        learner_by_name("fast", &bad),
        Err(LearnError::InvalidConfig { field: "n0", .. })
    ));
    let mut l = learner_by_name("fast", &cfg).unwrap();
    let nan = ActuatorSample {
        vertex: None,
        v: None,
        omega: Some((Vector2::new(f64::NAN, 0.0), 0.0)),
    };
    assert!(matches!(l.observe(&nan), Err(LearnError::NonFinite { .. })));
}

/// Two operating conditions alternate over six past runs; the live run is in condition A.
/// Run selection must reject every B run and put all weight on A runs, and the long-term
/// model must then be close to A's weights.
#[test]
fn selection_picks_the_matching_condition() {
    // A nominal prior of gain 1 between the two conditions (gain 1.3 and 0.7).
    let mut cfg = LearnerConfig::default();
    cfg.prior_omega.w0 = first_order_weights(1.0, 0.3);
    let wa = first_order_weights(1.3, 0.3);
    let wb = first_order_weights(0.7, 0.3);
    let mut l = BlrLearner::new(BlrKind::LongTerm, &cfg).unwrap();
    for run in 0..6u64 {
        l.start_run();
        let w = if run % 2 == 0 { wa } else { wb };
        feed(&mut l, &simulate(400, |_| w, 100 + run));
        l.finish_run();
    }
    l.start_run();
    feed(&mut l, &simulate(200, |_| wa, 7));
    let q = ModelQuery {
        vertex: Some(50),
        upcoming: 8,
    };
    let m = l.model(&q).unwrap();
    let sel: &Selection = l.selection().unwrap();
    let s = &sel.omega;
    assert_eq!(s.runs.len(), 6);
    assert_eq!(s.n_live, 30);
    let on_a: f64 = s
        .runs
        .iter()
        .filter(|r| r.run % 2 == 0)
        .map(|r| r.weight)
        .sum();
    for r in &s.runs {
        if r.run % 2 == 1 {
            assert_ne!(r.verdict, Verdict::Accepted, "B run {r:?} accepted");
        }
    }
    assert!(s.n_accepted() >= 1);
    assert!(on_a >= 0.99 * s.total_weight() && on_a > 0.0, "{s:?}");
    // The v axis saw no data: no selection, the static prior.
    assert_eq!(sel.v.runs.len(), 0);
    assert_eq!(m.v.w, cfg.prior_v.w0);
    // Nominal (gain 1) prior pulled towards A (gain 1.3): w₀ = K/τ grows from 3.33 towards 4.33
    // (only part of the way: 9 upcoming vertices hold about 36 points per run against N0 = 100).
    let static_w0 = cfg.prior_omega.w0[0];
    assert!(
        m.omega.w[0] > static_w0 + 0.1 * (wa[0] - static_w0),
        "{:?}",
        m.omega.w
    );
    println!("selection: {s:#?}\nmodel {:?}", m.omega);
}

/// Fast adaptation tracks a changed plant within a run; the static learner does not move.
#[test]
fn fast_adapts_and_static_stays() {
    let cfg = LearnerConfig::default();
    let w = first_order_weights(0.6, 0.5);
    let data = simulate(600, |_| w, 3);
    let mut fast = learner_by_name("fast", &cfg).unwrap();
    let mut stat = learner_by_name("static", &cfg).unwrap();
    fast.start_run();
    stat.start_run();
    feed(fast.as_mut(), &data);
    feed(stat.as_mut(), &data);
    let q = ModelQuery::default();
    let mf = fast.model(&q).unwrap().omega;
    let ms = stat.model(&q).unwrap().omega;
    assert_eq!(ms.w, cfg.prior_omega.w0);
    assert!(
        (mf.w - w).norm() < 0.35 * (cfg.prior_omega.w0 - w).norm(),
        "{:?} vs {w:?}",
        mf.w
    );
    // The prior strength stays N0: a = N0/2 after re-weighting, so the noise variance is an
    // average over roughly the last N0 points and is near the true 0.04.
    assert!((mf.noise_var - 0.04).abs() < 0.02, "{}", mf.noise_var);
    // A new run restarts from the static prior.
    fast.start_run();
    assert_eq!(fast.model(&q).unwrap().omega.w, cfg.prior_omega.w0);
}

/// Dynamics that change along the path (two "terrains"): the long-term fit over the upcoming
/// section uses the past runs' data there, not the recent section's.
#[test]
fn longterm_uses_the_upcoming_section() {
    let w1 = first_order_weights(1.0, 0.3);
    let w2 = first_order_weights(0.5, 0.3);
    // The static prior is right on terrain 1.
    let mut cfg = LearnerConfig::default();
    cfg.prior_omega.w0 = w1;
    let terrain = |v: u32| if v < 60 { w1 } else { w2 };
    let mut l = BlrLearner::new(BlrKind::LongTerm, &cfg).unwrap();
    for run in 0..3 {
        l.start_run();
        feed(&mut l, &simulate(480, terrain, 20 + run));
        l.finish_run();
    }
    l.start_run();
    // The live run is at vertex 52 (on terrain 1); the horizon reaches into terrain 2.
    feed(&mut l, &simulate(210, terrain, 9));
    let near = l
        .model(&ModelQuery {
            vertex: Some(52),
            upcoming: 6,
        })
        .unwrap()
        .omega;
    let ahead = l
        .model(&ModelQuery {
            vertex: Some(61),
            upcoming: 6,
        })
        .unwrap()
        .omega;
    assert!(l.selection().unwrap().omega.n_accepted() >= 1);
    assert!((near.w[0] - w1[0]).abs() < 0.6, "{near:?}");
    assert!(
        ahead.w[0] < near.w[0] - 0.5,
        "ahead {ahead:?} near {near:?}"
    );
}

/// A learner returning a fixed, certain model and recording what it was shown.
struct Fixed {
    model: RobotModel,
    observed: usize,
    queries: Vec<(usize, ModelQuery)>,
}

impl ActuatorLearner for Fixed {
    fn name(&self) -> &'static str {
        "fixed"
    }
    fn start_run(&mut self) {
        self.observed = 0;
    }
    fn observe(&mut self, _s: &ActuatorSample) -> Result<(), LearnError> {
        self.observed += 1;
        Ok(())
    }
    fn model(&mut self, q: &ModelQuery) -> Result<RobotModel, LearnError> {
        self.queries.push((self.observed, *q));
        Ok(self.model)
    }
    fn finish_run(&mut self) {}
}

/// Known answer: a model that predicts a constant output ($\mathbf w = 0$, noise $\sigma^2$)
/// on data that ramp by $\delta$ per step. From any $k$: $e_j = -j\delta$, $\sigma_j^2 =
/// j\,dt^2\sigma^2$, so $\mathrm{RMSE}_k = \delta\sqrt{(H+1)(2H+1)/6}$ and $\mathrm{RMSZ}_k =
/// \frac{\delta}{dt\,\sigma}\sqrt{(H+1)/2}$ for every window.
#[test]
fn metrics_known_answer_and_no_peeking() {
    let (n, h, delta, sigma2) = (40usize, 5usize, 0.03, 0.09);
    let ramp: Vec<f64> = (0..n).map(|k| k as f64 * delta).collect();
    let mut block = Block {
        run: 7,
        segment: 0,
        vertex: Some((0..n as u32).map(|k| k / 2).collect()),
        v_cmd: vec![1.0; n],
        omega_cmd: vec![0.2; n],
        v: vec![1.0; n],
        omega: ramp,
    };
    let certain = ActuatorModel::certain(Vector2::zeros(), sigma2);
    let mut l = Fixed {
        model: RobotModel {
            v: certain,
            omega: certain,
        },
        observed: 0,
        queries: Vec::new(),
    };
    let m = evaluate_with(std::slice::from_ref(&block), &mut l, Axis::Omega, h, DT).unwrap();
    assert_eq!(m.len(), 1);
    let m = &m[0];
    assert_eq!(
        (m.run, m.n_windows, m.learner.as_str()),
        (7, n - h, "fixed")
    );
    let hf = h as f64;
    let rmse = delta * ((hf + 1.0) * (2.0 * hf + 1.0) / 6.0).sqrt();
    let rmsz = delta / (DT * sigma2.sqrt()) * ((hf + 1.0) / 2.0).sqrt();
    for q in [m.mrmse.q25, m.mrmse.median, m.mrmse.q75] {
        assert!((q - rmse).abs() < 1e-12, "{q} vs {rmse}");
    }
    for q in [m.mrmsz.q25, m.mrmsz.median, m.mrmsz.q75] {
        assert!((q - rmsz).abs() < 1e-9, "{q} vs {rmsz}");
    }
    // At step k the learner had seen exactly the k samples 0..k-1, and the query covers the
    // vertices k/2 ..= (k+H)/2.
    for (k, (observed, q)) in l.queries.iter().enumerate() {
        assert_eq!(*observed, k);
        assert_eq!(q.vertex, Some(k as u32 / 2));
        assert_eq!(q.upcoming, (k + h) as u32 / 2 - k as u32 / 2);
    }
    // A missing value removes every window that needs it (k = 15..=20 for index 20) ...
    block.omega[20] = f64::NAN;
    l.queries.clear();
    let m2 = evaluate_with(std::slice::from_ref(&block), &mut l, Axis::Omega, h, DT).unwrap();
    assert_eq!(m2[0].n_windows, n - h - (h + 1));
    assert!((m2[0].mrmse.median - rmse).abs() < 1e-12);
    // ... a missing command the windows that apply it (k = 16..=20 for index 20).
    block.omega[20] = 20.0 * delta;
    block.omega_cmd[20] = f64::NAN;
    let m3 = evaluate_with(std::slice::from_ref(&block), &mut l, Axis::Omega, h, DT).unwrap();
    assert_eq!(m3[0].n_windows, n - h - h);
    // Bad blocks are errors naming the block.
    block.v.pop();
    assert!(matches!(
        evaluate_with(std::slice::from_ref(&block), &mut l, Axis::Omega, h, DT),
        Err(LearnError::InvalidBlock {
            index: 0,
            run: 7,
            ..
        })
    ));
}

/// Windows never cross a block boundary, and runs split over blocks must be contiguous.
#[test]
fn blocks_are_not_stitched() {
    let mk = |run, segment, n: usize| Block {
        run,
        segment,
        vertex: None,
        v_cmd: vec![0.0; n],
        omega_cmd: vec![0.0; n],
        v: vec![0.0; n],
        omega: (0..n).map(|k| k as f64 * 0.01).collect(),
    };
    let certain = ActuatorModel::certain(Vector2::zeros(), 0.01);
    let mut l = Fixed {
        model: RobotModel {
            v: certain,
            omega: certain,
        },
        observed: 0,
        queries: Vec::new(),
    };
    let blocks = [mk(1, 0, 10), mk(1, 1, 8), mk(2, 0, 4)];
    let m = evaluate_with(&blocks, &mut l, Axis::Omega, 5, DT).unwrap();
    // Run 1: 5 + 3 windows; run 2 is too short for any window and is left out.
    assert_eq!(m.len(), 1);
    assert_eq!(m[0].n_windows, 8);
    let bad = [mk(1, 0, 10), mk(2, 0, 10), mk(1, 1, 10)];
    assert!(matches!(
        evaluate_with(&bad, &mut l, Axis::Omega, 5, DT),
        Err(LearnError::InvalidBlock { index: 2, .. })
    ));
}

/// Two steps of the stacked propagation by hand, with weight uncertainty.
#[test]
fn propagation_with_weight_uncertainty_known_answer() {
    let w = Vector2::new(3.0, -3.0);
    let s = Matrix2::new(0.04, 0.01, 0.01, 0.09);
    let m = ActuatorModel {
        w,
        w_cov: s,
        noise_var: 0.25,
    };
    let (y0, u) = (0.2, [0.5, 0.4]);
    let (mut mean, mut var) = (Vec::new(), Vec::new());
    predict_horizon(&Predictor::Linear(m), y0, &u, DT, &mut mean, &mut var);
    // Step 1: y1 = y0 + dt wᵀ[u0, y0]; P1 = bᵀΣb + dt²σ², b = dt[u0, y0]; Pwy1 = Σb.
    let b1 = Vector2::new(DT * u[0], DT * y0);
    let y1 = y0 + DT * w.dot(&Vector2::new(u[0], y0));
    let p1 = b1.dot(&(s * b1)) + DT * DT * 0.25;
    let pwy1 = s * b1;
    // Step 2: a = 1 + dt w1, b = dt[u1, y1]; P2 = a²P1 + 2a bᵀPwy1 + bᵀΣb + dt²σ².
    let a = 1.0 + DT * w[1];
    let b2 = Vector2::new(DT * u[1], DT * y1);
    let y2 = y1 + DT * w.dot(&Vector2::new(u[1], y1));
    let p2 = a * a * p1 + 2.0 * a * b2.dot(&pwy1) + b2.dot(&(s * b2)) + DT * DT * 0.25;
    assert!((mean[0] - y1).abs() < 1e-15 && (mean[1] - y2).abs() < 1e-15);
    assert!(
        (var[0] - p1).abs() < 1e-15 && (var[1] - p2).abs() < 1e-15,
        "{var:?} vs {p1} {p2}"
    );
}

#[test]
fn quantiles_follow_numpy_linear() {
    // numpy.percentile([1, 2, 3, 4], [25, 50, 75]) = [1.75, 2.5, 3.25].
    let q = Quantiles::of(&mut [4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!((q.q25, q.median, q.q75), (1.75, 2.5, 3.25));
    // numpy.percentile([10, 0, 5, 7, 1], [25, 50, 75]) = [1, 5, 7].
    let q = Quantiles::of(&mut [10.0, 0.0, 5.0, 7.0, 1.0]).unwrap();
    assert_eq!((q.q25, q.median, q.q75), (1.0, 5.0, 7.0));
    assert_eq!(Quantiles::of(&mut [2.5]).unwrap().q75, 2.5);
    assert_eq!(percentile_sorted(&[0.0, 10.0], 0.1), 1.0);
    assert!(Quantiles::of(&mut []).is_err());
    assert!(Quantiles::of(&mut [1.0, f64::NAN]).is_err());
}

/// The one-axis predictor of the BLR learners is the model of that axis (the evaluation asks
/// for one actuator; the other axis' selection is not computed).
#[test]
fn predictor_is_the_model_of_its_axis() {
    let mut cfg = LearnerConfig::default();
    cfg.prior_omega.w0 = first_order_weights(1.0, 0.3);
    let wa = first_order_weights(1.3, 0.3);
    for kind in [BlrKind::Fast, BlrKind::LongTerm, BlrKind::FastSlow] {
        let mut l = BlrLearner::new(kind, &cfg).unwrap();
        for run in 0..3u64 {
            l.start_run();
            feed(&mut l, &simulate(300, |_| wa, 40 + run));
            l.finish_run();
        }
        l.start_run();
        feed(&mut l, &simulate(120, |_| wa, 5));
        let q = ModelQuery {
            vertex: Some(30),
            upcoming: 8,
        };
        let full = l.model(&q).unwrap();
        let Predictor::Linear(m) = l.predictor(&q, Axis::Omega).unwrap() else {
            panic!("BLR learners predict linearly");
        };
        assert_eq!(m, full.omega);
        if kind != BlrKind::Fast {
            assert_eq!(l.selection().unwrap().omega.runs.len(), 3);
            assert!(l.selection().unwrap().v.runs.is_empty());
        }
    }
}
