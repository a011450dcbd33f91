//! Per-stage long-term models (`horizon_models = "per-stage"`, `ActuatorLearner::stage_models`):
//! each stage's fit uses the past runs' data at the vertices that stage visits.

mod common;

use common::Noise;
use fastslow_dynamics::RobotModel;
use fastslow_learn::config::zoh_weights;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, BlrKind, BlrLearner, HorizonModels, LearnError, LearnerConfig,
    ModelQuery, StageQuery, learner_by_name,
};
use nalgebra::Vector2;

/// `n` samples of both actuators, two per vertex from `vertex0`; yaw gain `gain(vertex)`,
/// τ = 0.3 s; the speed actuator is the static prior's nominal one.
fn drive(
    l: &mut dyn ActuatorLearner,
    n: usize,
    vertex0: u32,
    gain: impl Fn(u32) -> f64,
    noise: &mut Noise,
) {
    let (mut om, mut v) = (0.3, 1.0);
    let wv = zoh_weights(0.98, 0.5);
    for k in 0..n {
        let vertex = vertex0 + (k / 2) as u32;
        let u = 0.5 + 0.3 * (0.7 * k as f64).sin();
        let uv = 1.5 + 0.3 * (0.3 * k as f64).cos();
        let w = zoh_weights(gain(vertex), 0.3);
        let y = w[0] * u + w[1] * om + 0.01 * noise.normal();
        let yv = wv[0] * uv + wv[1] * v + 0.02 * noise.normal();
        l.observe(&ActuatorSample {
            vertex: Some(vertex),
            v: Some((Vector2::new(uv, v), yv)),
            omega: Some((Vector2::new(u, om), y)),
        })
        .unwrap();
        om += 0.1 * y;
        v += 0.1 * yv;
    }
}

fn gain(m: &RobotModel) -> f64 {
    -m.omega.w[0] / m.omega.w[1]
}

/// Past run: yaw gain 0.8 before vertex 25, 0.4 from it. Live run on 0.8 up to vertex 20, where
/// the horizon (10 stages, one vertex each) reaches vertex 29.
fn edge_case(kind: &str, cfg: &LearnerConfig) -> Box<dyn ActuatorLearner> {
    let mut l = learner_by_name(kind, cfg).unwrap();
    let mut noise = Noise(7);
    l.start_run();
    drive(
        l.as_mut(),
        100,
        0,
        |v| if v < 25 { 0.8 } else { 0.4 },
        &mut noise,
    );
    l.finish_run();
    l.start_run();
    drive(l.as_mut(), 40, 0, |_| 0.8, &mut noise);
    l
}

const WHOLE: ModelQuery = ModelQuery {
    vertex: Some(20),
    upcoming: 10,
};

fn per_stage(window: u32) -> LearnerConfig {
    LearnerConfig {
        horizon_models: HorizonModels::PerStage,
        stage_window: window,
        ..LearnerConfig::default()
    }
}

/// Mean yaw gain of the stages whose vertex satisfies `pick`.
fn mean_gain(out: &[RobotModel], stages: &[u32], pick: impl Fn(u32) -> bool) -> f64 {
    let g: Vec<f64> = out
        .iter()
        .zip(stages)
        .filter(|&(_, &v)| pick(v))
        .map(|(m, _)| gain(m))
        .collect();
    g.iter().sum::<f64>() / g.len() as f64
}

#[test]
fn each_stage_sees_its_own_side_of_the_edge() {
    let stages: Vec<u32> = (20..30).collect();
    let q = StageQuery {
        whole: WHOLE,
        stage_vertices: &stages,
    };
    let fast = gain(
        &edge_case("fast", &LearnerConfig::default())
            .model(&WHOLE)
            .unwrap(),
    );
    let mut icy_mean = Vec::new();
    for window in [1, 4] {
        let mut l = edge_case("fastslow", &per_stage(window));
        let mut out = Vec::new();
        l.stage_models(&q, &mut out).unwrap();
        assert_eq!(out.len(), 10);
        assert_eq!(l.selection().unwrap().omega.n_accepted(), 1);
        let whole = gain(&l.model(&WHOLE).unwrap());
        // The whole-horizon model mixes the icy half into every stage.
        assert!(whole < fast - 0.03, "whole {whole}, fast {fast}");
        for (k, m) in out.iter().enumerate() {
            let (v, g) = (stages[k], gain(m));
            assert!(m.v.is_valid() && m.omega.is_valid());
            if v + window <= 25 {
                // A section wholly before the edge: the past run's concrete data only.
                assert!((g - 0.8).abs() < 0.01, "window {window}, vertex {v}: {g}");
            } else if v >= 25 {
                // Wholly beyond: pulled towards the icy 0.4 (against the fast model's strength).
                assert!(g < fast - 0.005, "window {window}, vertex {v}: {g}");
            }
        }
        icy_mean.push(mean_gain(&out, &stages, |v| v >= 25));
        if window == 4 {
            // Eight icy points per stage pull as far as the whole model's twenty mixed ones.
            assert!(
                (icy_mean[1] - whole).abs() < 0.02,
                "{} vs {whole}",
                icy_mean[1]
            );
        }
    }
    // The trade-off of narrow sections: less data, less pull.
    assert!(icy_mean[0] > icy_mean[1] + 0.02, "{icy_mean:?}");
}

#[test]
fn a_stage_window_covering_the_whole_section_is_the_whole_model() {
    // Every stage at the current vertex with a window of upcoming + 1 vertices: each stage's
    // section is the whole upcoming section, so each stage's model is the whole model, bit for bit.
    let stages = vec![20; 10];
    let q = StageQuery {
        whole: WHOLE,
        stage_vertices: &stages,
    };
    for kind in ["fastslow", "longterm"] {
        let mut l = edge_case(kind, &per_stage(WHOLE.upcoming + 1));
        let mut out = Vec::new();
        l.stage_models(&q, &mut out).unwrap();
        let whole = l.model(&WHOLE).unwrap();
        assert_eq!(out.len(), 10);
        assert!(out.iter().all(|m| *m == whole), "{kind}");
    }
}

#[test]
fn whole_and_learners_without_memory_give_one_model() {
    let stages: Vec<u32> = (20..30).collect();
    let q = StageQuery {
        whole: WHOLE,
        stage_vertices: &stages,
    };
    let mut out = Vec::new();
    // The default reading: one model, exactly `model`.
    let mut l = edge_case("fastslow", &LearnerConfig::default());
    l.stage_models(&q, &mut out).unwrap();
    assert_eq!(out, vec![l.model(&WHOLE).unwrap()]);
    // Learners without long-term learning have one model for every stage anyway.
    for kind in ["static", "fast", "gp"] {
        let mut l = edge_case(kind, &per_stage(1));
        l.stage_models(&q, &mut out).unwrap();
        assert_eq!(out, vec![l.model(&WHOLE).unwrap()], "{kind}");
    }
}

#[test]
fn stage_window_is_checked() {
    assert!(matches!(
        BlrLearner::new(BlrKind::FastSlow, &per_stage(0)),
        Err(LearnError::InvalidConfig {
            field: "stage_window",
            ..
        })
    ));
    BlrLearner::new(BlrKind::FastSlow, &per_stage(1000)).unwrap();
}
