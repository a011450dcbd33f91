//! The data gate of the BLR learners (module docs of `learner`, *Data gate*): isolated gross
//! outliers are dropped and counted, a genuine sudden change is still learnt, and a run with
//! injected garbage does not move later runs' models beyond a stated bound (or not at all when
//! it is discarded).

use fastslow_dynamics::first_order_weights;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, BlrKind, BlrLearner, LearnError, LearnerConfig,
    ModelQuery,
};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.1;

/// A rotational actuator with weights `w(k)` at step `k`: 4 steps per vertex, two-tone command,
/// rate noise σ = 0.2.
fn simulate(
    n: usize,
    w: impl Fn(usize) -> Vector2<f64>,
    seed: u64,
) -> Vec<(u32, Vector2<f64>, f64)> {
    let mut rng = StdRng::seed_from_u64(seed);
    let noise = Normal::new(0.0, 0.2).unwrap();
    let mut omega = 0.0;
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            let u = 0.5 * (0.3 * t).sin() + 0.3 * (1.1 * t + 0.5).sin();
            let x = Vector2::new(u, omega);
            let y = w(k).dot(&x) + noise.sample(&mut rng);
            omega += DT * y;
            ((k / 4) as u32, x, y)
        })
        .collect()
}

fn sample(vertex: u32, x: Vector2<f64>, y: f64) -> ActuatorSample {
    ActuatorSample {
        vertex: Some(vertex),
        v: None,
        omega: Some((x, y)),
    }
}

/// Feeds points; non-finite ones must be refused with `NonFinite`.
fn feed(l: &mut BlrLearner, pts: &[(u32, Vector2<f64>, f64)]) {
    for &(v, x, y) in pts {
        match l.observe(&sample(v, x, y)) {
            Ok(()) => {}
            Err(LearnError::NonFinite { .. }) => assert!(!y.is_finite() || !x[0].is_finite()),
            Err(e) => panic!("{e}"),
        }
    }
}

fn gated(kind: BlrKind) -> BlrLearner {
    let cfg = LearnerConfig {
        gate_z: 6.0,
        gate_run: 3,
        ..Default::default()
    };
    BlrLearner::new(kind, &cfg).unwrap()
}

fn plain(kind: BlrKind) -> BlrLearner {
    BlrLearner::new(kind, &LearnerConfig::default()).unwrap()
}

/// Injects garbage: NaN at every 97th sample, a 1e6 spike at every 41st.
fn garbage(pts: &[(u32, Vector2<f64>, f64)]) -> (Vec<(u32, Vector2<f64>, f64)>, usize) {
    let mut spikes = 0;
    let out = pts
        .iter()
        .enumerate()
        .map(|(k, &(v, x, y))| {
            if k % 97 == 50 {
                (v, x, f64::NAN)
            } else if k % 41 == 20 {
                spikes += 1;
                (v, x, y + 1e6)
            } else {
                (v, x, y)
            }
        })
        .collect();
    (out, spikes)
}

/// Isolated spikes are dropped and counted; a sudden change (the yaw gain jumps from 0.8 to
/// 3) is learnt: none of its samples is dropped (the fast model's noise variance grows with
/// the first large residuals, so they stay within the gate): the gated model is exactly the
/// ungated model of the surviving clean samples.
#[test]
fn spikes_are_dropped_and_a_sudden_change_is_learnt() {
    let (w1, w2) = (first_order_weights(0.8, 0.3), first_order_weights(3.0, 0.3));
    let clean = simulate(800, |k| if k < 400 { w1 } else { w2 }, 3);
    let (dirty, spikes) = garbage(&clean);
    // The clean samples that survive the corruption, fed to an ungated learner.
    let survivors: Vec<_> = clean
        .iter()
        .zip(&dirty)
        .filter(|(a, b)| a.2 == b.2)
        .map(|(a, _)| *a)
        .collect();
    let finite: Vec<_> = dirty.iter().filter(|s| s.2.is_finite()).copied().collect();
    let (mut g, mut p, mut reference) = (
        gated(BlrKind::Fast),
        plain(BlrKind::Fast),
        plain(BlrKind::Fast),
    );
    for l in [&mut g, &mut p, &mut reference] {
        l.start_run();
    }
    feed(&mut g, &dirty);
    feed(&mut p, &finite);
    feed(&mut reference, &survivors);
    let st = g.gate_stats(Axis::Omega);
    let nans = dirty.iter().filter(|s| !s.2.is_finite()).count() as u64;
    assert_eq!(st.rejected_non_finite, nans);
    // Every spike is dropped (the last one, at the final sample, is still held back) and no
    // clean sample is.
    assert_eq!(st.rejected_outliers + st.held, spikes as u64, "{st:?}");
    assert_eq!(st.accepted, survivors.len() as u64);
    let q = ModelQuery::default();
    let wg = g.model(&q).unwrap().omega.w;
    let wp = p.model(&q).unwrap().omega.w;
    let wr = reference.model(&q).unwrap().omega.w;
    // Gated, the model is exactly the one of the surviving clean samples and has learnt the
    // new gain; ungated, the spikes wreck it.
    assert_eq!(wg, wr);
    // (N0 = 100 smooths: 400 samples after the jump the model is more than half way there.)
    assert!(
        (wg - w2).norm() < 0.5 * (w1 - w2).norm(),
        "{wg:?} vs {w2:?}"
    );
    assert!((wp - w2).norm() > 10.0 * w2.norm(), "{wp:?}");
    println!("gate {st:?}; gated {wg:?}, clean {wr:?}, truth {w2:?}");
}

/// Past runs 0–3 are clean, run 4 carries garbage (NaN, 1e6 spikes at 7 % of its samples),
/// run 5 is clean and live. With the gate, run 5's models are bit-identical to those of a
/// learner whose run 4 simply lacks the corrupted samples, and differ from those of a learner
/// that saw a clean run 4 by less than 5 % of the weights at every step (the price of losing
/// those samples); without the gate the garbage moves them by more than 10 %. A run with a block of wrong data (sign flipped for 60 steps, which the gate
/// takes as a change) that is discarded leaves no trace at all: later models are bit-identical
/// to those of a learner that never saw it.
#[test]
fn garbage_run_does_not_poison_later_runs() {
    let w = first_order_weights(0.8, 0.3);
    let runs: Vec<_> = (0..6).map(|r| simulate(400, |_| w, 10 + r)).collect();
    let (dirty4, _) = garbage(&runs[4]);
    let removed: Vec<_> = runs[4]
        .iter()
        .zip(&dirty4)
        .filter(|(a, b)| a.2 == b.2)
        .map(|(a, _)| *a)
        .collect();
    let mut clean = gated(BlrKind::FastSlow);
    let mut dirty = gated(BlrKind::FastSlow);
    let mut ungated = plain(BlrKind::FastSlow);
    let mut without = plain(BlrKind::FastSlow);
    for (r, pts) in runs.iter().enumerate().take(5) {
        for (l, data) in [
            (
                &mut without,
                if r == 4 { removed.clone() } else { pts.clone() },
            ),
            (&mut clean, pts.clone()),
            (
                &mut dirty,
                if r == 4 { dirty4.clone() } else { pts.clone() },
            ),
            (
                &mut ungated,
                if r == 4 {
                    dirty4.iter().filter(|s| s.2.is_finite()).copied().collect()
                } else {
                    pts.clone()
                },
            ),
        ] {
            l.start_run();
            feed(l, &data);
            l.finish_run();
        }
    }
    for l in [&mut clean, &mut dirty, &mut ungated, &mut without] {
        l.start_run();
    }
    let (mut worst_gated, mut worst_ungated) = (0.0f64, 0.0f64);
    for chunk in runs[5].chunks(4).take(80) {
        for l in [&mut clean, &mut dirty, &mut ungated, &mut without] {
            feed(l, chunk);
        }
        let q = ModelQuery {
            vertex: Some(chunk[0].0),
            upcoming: 8,
        };
        let mc = clean.model(&q).unwrap().omega;
        let md = dirty.model(&q).unwrap().omega;
        let mu = ungated.model(&q).unwrap().omega;
        assert_eq!(md, without.model(&q).unwrap().omega);
        worst_gated = worst_gated.max((md.w - mc.w).norm() / mc.w.norm());
        worst_ungated = worst_ungated.max((mu.w - mc.w).norm() / mc.w.norm());
    }
    println!(
        "relative weight change in run 5: gated {worst_gated:.2e}, ungated {worst_ungated:.2e}"
    );
    assert!(worst_gated < 0.05, "{worst_gated}");
    assert!(worst_ungated > 0.1, "{worst_ungated}");

    // A block of wrong data, discarded.
    // (A stuck-sensor offset of 5 rad/s² — 25 noise standard deviations — for 60 steps.)
    let mut wrong = runs[4].clone();
    for s in &mut wrong[100..160] {
        s.2 += 5.0;
    }
    let mut seen = gated(BlrKind::FastSlow);
    let mut never = gated(BlrKind::FastSlow);
    for (r, pts) in runs.iter().enumerate().take(4) {
        for l in [&mut seen, &mut never] {
            l.start_run();
            feed(l, pts);
            l.finish_run();
        }
        let _ = r;
    }
    seen.start_run();
    feed(&mut seen, &wrong);
    assert!(seen.gate_stats(Axis::Omega).changes >= 1);
    seen.discard_run();
    assert_eq!(seen.gate_stats(Axis::Omega).discarded_runs, 1);
    assert_eq!(seen.store(Axis::Omega).n_runs(), 4);
    for l in [&mut seen, &mut never] {
        l.start_run();
    }
    for chunk in runs[5].chunks(4).take(80) {
        feed(&mut seen, chunk);
        feed(&mut never, chunk);
        let q = ModelQuery {
            vertex: Some(chunk[0].0),
            upcoming: 8,
        };
        assert_eq!(seen.model(&q).unwrap(), never.model(&q).unwrap());
    }
}

/// With the gate off (the default) nothing is held back and the counts are of accepted and
/// non-finite samples only.
#[test]
fn gate_off_counts_only() {
    let w = first_order_weights(0.8, 0.3);
    let (dirty, _) = garbage(&simulate(300, |_| w, 1));
    let mut l = plain(BlrKind::FastSlow);
    l.start_run();
    feed(&mut l, &dirty);
    let st = l.gate_stats(Axis::Omega);
    assert_eq!(st.rejected_outliers + st.held + st.changes, 0);
    assert_eq!(st.accepted + st.rejected_non_finite, 300);
    assert!(st.rejected_non_finite >= 3);
}

/// The streak rule on its own: a persistent offset (25 σ) of 20 samples is a change — all its
/// samples are learnt, the first two a step late — while two such samples in a row are dropped.
#[test]
fn a_streak_of_gate_run_outliers_is_a_change() {
    let w = first_order_weights(0.8, 0.3);
    let pts = simulate(400, |_| w, 2);
    let shifted = |range: std::ops::Range<usize>| {
        let mut p = pts.clone();
        for s in &mut p[range] {
            s.2 += 5.0;
        }
        p
    };
    let mut l = gated(BlrKind::Fast);
    l.start_run();
    feed(&mut l, &shifted(200..220));
    let st = l.gate_stats(Axis::Omega);
    assert_eq!(
        (st.changes, st.rejected_outliers, st.held),
        (1, 0, 0),
        "{st:?}"
    );
    assert_eq!(st.accepted, 400);
    // Learnt as if ungated: the same samples in the same order, the first two held back for two
    // steps only.
    let mut p = plain(BlrKind::Fast);
    p.start_run();
    feed(&mut p, &shifted(200..220));
    let q = ModelQuery::default();
    assert_eq!(l.model(&q).unwrap(), p.model(&q).unwrap());

    let mut l = gated(BlrKind::Fast);
    l.start_run();
    feed(&mut l, &shifted(200..202));
    let st = l.gate_stats(Axis::Omega);
    assert_eq!(
        (st.changes, st.rejected_outliers, st.accepted),
        (0, 2, 398),
        "{st:?}"
    );
}
