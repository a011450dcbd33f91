//! The named long-term options of [`fastslow_learn::variants`] change the model the intended way
//! on constructed cases, and their defaults change nothing.

mod common;

use common::Noise;
use fastslow_learn::config::zoh_weights;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, BlrKind, BlrLearner, LearnerConfig, ModelQuery,
    SelectionThreshold, Verdict,
};
use nalgebra::Vector2;

/// Feeds `n` yaw samples of a first-order actuator (gain from `gain(vertex)`, τ = 0.3 s) under
/// an exciting command, two samples per vertex from `vertex0`, rate noise of std `sd`.
fn drive(
    l: &mut BlrLearner,
    n: usize,
    vertex0: u32,
    gain: impl Fn(u32) -> f64,
    sd: f64,
    noise: &mut Noise,
) {
    let mut om = 0.3;
    for k in 0..n {
        let vertex = vertex0 + (k / 2) as u32;
        let u = 0.5 + 0.3 * (0.7 * k as f64).sin();
        let w = zoh_weights(gain(vertex), 0.3);
        let y = w[0] * u + w[1] * om + sd * noise.normal();
        l.observe(&ActuatorSample {
            vertex: Some(vertex),
            v: None,
            omega: Some((Vector2::new(u, om), y)),
        })
        .unwrap();
        om += 0.1 * y;
    }
}

fn gain_of(l: &mut BlrLearner, q: &ModelQuery) -> f64 {
    let w = l.model(q).unwrap().omega.w;
    -w[0] / w[1]
}

/// Past run: yaw gain 0.8 before vertex 25, 0.4 from it. Live run: gain 0.8 up to vertex 20,
/// queried there with a 10-vertex horizon, whose far half lies in the past run's 0.4 part.
fn edge_case(cfg: &LearnerConfig) -> (BlrLearner, ModelQuery) {
    let mut l = BlrLearner::new(BlrKind::FastSlow, cfg).unwrap();
    let mut noise = Noise(7);
    l.start_run();
    drive(
        &mut l,
        100,
        0,
        |v| if v < 25 { 0.8 } else { 0.4 },
        0.01,
        &mut noise,
    );
    l.finish_run();
    l.start_run();
    drive(&mut l, 40, 0, |_| 0.8, 0.01, &mut noise);
    let q = ModelQuery {
        vertex: Some(20),
        upcoming: 10,
    };
    (l, q)
}

#[test]
fn a_shorter_upcoming_window_keeps_the_far_side_of_an_edge_out() {
    let (mut full, q) = edge_case(&LearnerConfig::default());
    let k_full = gain_of(&mut full, &q);
    assert_eq!(full.selection().unwrap().omega.n_accepted(), 1);
    let (mut near, _) = edge_case(&LearnerConfig {
        upcoming_scale: 0.4,
        ..LearnerConfig::default()
    });
    let k_near = gain_of(&mut near, &q);
    // The full window mixes in the 0.4 data beyond the edge; the near window does not.
    assert!(k_full < 0.78, "full-window gain {k_full}");
    assert!((k_near - 0.8).abs() < 0.01, "near-window gain {k_near}");
}

#[test]
fn past_run_weight_scales_the_trust_in_past_runs() {
    let k = |w: f64| {
        let (mut l, q) = edge_case(&LearnerConfig {
            past_run_weight: w,
            ..LearnerConfig::default()
        });
        let g = gain_of(&mut l, &q);
        let fast = l.fast_model(Axis::Omega);
        (g, -fast.mean()[0] / fast.mean()[1])
    };
    let (k0, fast0) = k(0.0);
    let (k1, _) = k(1.0);
    let (k3, _) = k(3.0);
    // Weight 0 is the fast model itself; more weight pulls further towards the past run's data.
    assert!((k0 - fast0).abs() < 1e-12, "{k0} vs {fast0}");
    assert!(k3 < k1 && k1 < k0, "{k3} {k1} {k0}");
}

#[test]
fn the_static_threshold_accepts_a_run_the_fast_model_outscores() {
    // The fast model has adapted to the live gain 0.5 on the very points the test scores; a
    // past run at gain 0.55 is close (passes the binomial test) but less likely than it, and
    // far more likely than the static prior's 0.8.
    let run = |threshold| {
        let cfg = LearnerConfig {
            selection_threshold: threshold,
            ..LearnerConfig::default()
        };
        let mut l = BlrLearner::new(BlrKind::FastSlow, &cfg).unwrap();
        let mut noise = Noise(11);
        l.start_run();
        drive(&mut l, 400, 0, |_| 0.55, 0.1, &mut noise);
        l.finish_run();
        l.start_run();
        drive(&mut l, 300, 0, |_| 0.5, 0.1, &mut noise);
        let q = ModelQuery {
            vertex: Some(150),
            upcoming: 10,
        };
        l.model(&q).unwrap();
        l.selection().unwrap().omega.runs[0].verdict
    };
    assert_eq!(
        run(SelectionThreshold::FitPrior),
        Verdict::LessLikelyThanPrior
    );
    assert_eq!(run(SelectionThreshold::Static), Verdict::Accepted);
}
