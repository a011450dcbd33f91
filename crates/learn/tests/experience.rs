//! Persistent experience, learner side: export → import round trips give the models of an
//! uninterrupted learner bit for bit, and imports validate.

use fastslow_dynamics::first_order_weights;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, BlrKind, BlrLearner, EXPERIENCE_SCHEMA_VERSION,
    ExperienceExport, LearnError, LearnerConfig, ModelQuery, learner_by_name,
};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.1;

/// Run `r` of both actuators: yaw gain 1.3 or 0.7 alternating, 4 steps per vertex; every
/// 50th sample has no vertex, so runs' totals differ from their windows.
fn run(r: u64, n: usize) -> Vec<ActuatorSample> {
    let mut rng = StdRng::seed_from_u64(100 + r);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let ww = first_order_weights(if r.is_multiple_of(2) { 1.3 } else { 0.7 }, 0.3);
    let wv = first_order_weights(0.98, 0.5);
    let (mut v, mut omega) = (0.0, 0.0);
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let xv = Vector2::new(1.5 + 0.3 * (0.2 * t).sin(), v);
            let xw = Vector2::new(0.5 * (0.3 * t).sin() + 0.3 * (1.1 * t).sin(), omega);
            let (yv, yw) = (
                wv.dot(&xv) + noise.sample(&mut rng),
                ww.dot(&xw) + noise.sample(&mut rng),
            );
            v += DT * yv;
            omega += DT * yw;
            ActuatorSample {
                vertex: (k % 50 != 7).then_some((k / 4) as u32),
                v: Some((xv, yv)),
                omega: Some((xw, yw)),
            }
        })
        .collect()
}

/// What a run does to a learner: finished, or discarded (run 3 is invalid).
fn drive(l: &mut dyn ActuatorLearner, r: u64) {
    l.start_run();
    for s in run(r, 240) {
        l.observe(&s).unwrap();
    }
    if r == 3 {
        l.discard_run();
    } else {
        l.finish_run();
    }
}

fn fresh() -> BlrLearner {
    BlrLearner::new(BlrKind::FastSlow, &LearnerConfig::default()).unwrap()
}

/// Runs 0..8 (run 3 discarded) in one learner, and the same split over three "processes"
/// that hand the experience on by export → import: the live run 8 then gets the same models,
/// run selections and exports, bit for bit.
#[test]
fn split_sequence_equals_uninterrupted() {
    let mut whole = fresh();
    for r in 0..8 {
        drive(&mut whole, r);
    }
    let mut part = fresh();
    for r in 0..3 {
        drive(&mut part, r);
    }
    let mut carried = part.export_experience().unwrap();
    for range in [3..6, 6..8] {
        let mut next = fresh();
        next.import_experience(&carried).unwrap();
        for r in range {
            drive(&mut next, r);
        }
        carried = next.export_experience().unwrap();
    }
    let mut last = fresh();
    last.import_experience(&carried).unwrap();
    assert_eq!(carried, whole.export_experience().unwrap());
    assert_eq!(carried.schema_version, EXPERIENCE_SCHEMA_VERSION);
    // Seven valid runs, ids 0, 1, 2, 4, 5, 6, 7 (run 3 was discarded).
    let ids: Vec<u64> = carried.omega.runs.iter().map(|r| r.id).collect();
    assert_eq!(ids, vec![0, 1, 2, 4, 5, 6, 7]);
    assert_eq!(carried.omega.next_id, 8);
    assert_eq!(last.store(Axis::Omega).run_id(3), Some(4));

    for l in [&mut whole, &mut last] {
        l.start_run();
    }
    let mut accepted = 0;
    for (k, s) in run(8, 200).iter().enumerate() {
        whole.observe(s).unwrap();
        last.observe(s).unwrap();
        let q = ModelQuery {
            vertex: s.vertex.or(Some((k / 4) as u32)),
            upcoming: 8,
        };
        assert_eq!(
            whole.model(&q).unwrap(),
            last.model(&q).unwrap(),
            "step {k}"
        );
        let (a, b) = (whole.selection().unwrap(), last.selection().unwrap());
        for (x, y) in [(&a.v, &b.v), (&a.omega, &b.omega)] {
            assert_eq!(x.runs.len(), y.runs.len());
            for (p, q) in x.runs.iter().zip(&y.runs) {
                assert_eq!((p.verdict, p.outside), (q.verdict, q.outside));
                assert_eq!(p.weight.to_bits(), q.weight.to_bits());
            }
            accepted += x.n_accepted();
        }
    }
    assert!(accepted > 100, "selection must be exercised: {accepted}");
}

/// An import that fails names the problem and leaves the learner as it was.
#[test]
fn imports_validate() {
    let mut l = fresh();
    for r in 0..3 {
        drive(&mut l, r);
    }
    let good = l.export_experience().unwrap();
    let check = |l: &mut BlrLearner, e: &ExperienceExport, what: &str| {
        let before = l.export_experience().unwrap();
        match l.import_experience(e) {
            Err(LearnError::InvalidExperience { reason, .. }) => {
                assert!(reason.contains(what), "{what}: {reason}")
            }
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(l.export_experience().unwrap(), before);
    };
    let mut e = good.clone();
    e.schema_version = EXPERIENCE_SCHEMA_VERSION + 1;
    check(&mut l, &e, "schema version");
    let mut e = good.clone();
    e.omega.schema_version = 0;
    check(&mut l, &e, "schema version");
    let mut e = good.clone();
    e.omega.runs[1].prefix[5][3] = f64::NAN;
    check(&mut l, &e, "non-finite prefix sum at index 5");
    let mut e = good.clone();
    e.v.runs[0].total[6] = f64::INFINITY;
    check(&mut l, &e, "non-finite total");
    let mut e = good.clone();
    e.omega.runs[2].prefix[0][7] = 1.0;
    check(&mut l, &e, "first prefix sum is not zero");
    let mut e = good.clone();
    e.omega.runs[2].prefix[4][7] = -1.0;
    check(&mut l, &e, "point count decreases");
    let mut e = good.clone();
    e.omega.runs.swap(0, 1);
    e.v.runs.swap(0, 1);
    check(&mut l, &e, "not increasing");
    let mut e = good.clone();
    e.omega.runs.pop();
    check(&mut l, &e, "different runs");
    let mut e = good.clone();
    e.omega.next_id = 2;
    e.v.next_id = 2;
    check(&mut l, &e, "next_id");
    let mut e = good.clone();
    e.omega.runs[0].first_vertex = u32::MAX;
    check(&mut l, &e, "u32::MAX");
    // Learners without a store neither export nor import.
    let cfg = LearnerConfig::default();
    for name in ["static", "fast", "gp"] {
        let mut m = learner_by_name(name, &cfg).unwrap();
        assert!(m.export_experience().is_none());
        assert!(matches!(
            m.import_experience(&good),
            Err(LearnError::NoExperience(_))
        ));
    }
    l.import_experience(&good).unwrap();
    assert_eq!(l.export_experience().unwrap(), good);
}
