//! Cost of one step of the long-term model against the number of past runs, on the learn
//! bench's data, as medians of per-step times (robust to a loaded machine, unlike a mean):
//! `cargo run --release --example select_profile -p fastslow-learn -- RUNS [REPS]
//! [exhaustive]`. With `exhaustive`, only the exhaustive run selection of both actuators is
//! timed (what `model` cost before the index, less the cheap posterior); without, the
//! learner's `model` (indexed selection and posterior).

use fastslow_blr::Nig;
use fastslow_learn::selection::{LiveWindow, SelectionParams, select_runs};
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, AxisSelection, BlrKind, BlrLearner, DofCache,
    LearnerConfig, ModelQuery, WeakPrior,
};
use nalgebra::Vector2;
use std::time::Instant;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// The bench's runs: 50 vertices × 6 samples, yaw gain 1.3 or 0.7 alternating.
fn run_samples(run: u64, rng: &mut Lcg) -> Vec<ActuatorSample> {
    let gain = if run.is_multiple_of(2) { 1.3 } else { 0.7 };
    let (wv, ww) = (Vector2::new(1.8, -1.8), Vector2::new(2.8 * gain, -2.8));
    let (mut v, mut omega) = (0.0, 0.0);
    let mut out = Vec::new();
    for k in 0..300u32 {
        let t = f64::from(k) * 0.1;
        let (vc, wc) = (
            1.5 + 0.3 * (0.2 * t).sin(),
            0.3 * (0.3 * t).sin() + 0.1 * (1.3 * t).sin(),
        );
        let (xv, xw) = (Vector2::new(vc, v), Vector2::new(wc, omega));
        let (yv, yw) = (
            wv.dot(&xv) + 0.2 * rng.next(),
            ww.dot(&xw) + 0.2 * rng.next(),
        );
        out.push(ActuatorSample {
            vertex: Some(k / 6),
            v: Some((xv, yv)),
            omega: Some((xw, yw)),
        });
        v += 0.1 * yv;
        omega += 0.1 * yw;
    }
    out
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    let mut l = BlrLearner::new(BlrKind::FastSlow, &LearnerConfig::default()).unwrap();
    let mut rng = Lcg(7);
    for run in 0..n {
        l.start_run();
        for s in run_samples(run, &mut rng) {
            l.observe(&s).unwrap();
        }
        l.finish_run();
    }
    let cfg = LearnerConfig::default();
    let exhaustive = std::env::args().nth(3).is_some_and(|a| a == "exhaustive");
    let weak = Axis::BOTH.map(|axis| {
        let p = cfg.prior_config(axis);
        WeakPrior::new(
            Nig::from_strength(p.w0, p.noise_var, cfg.local_prior_strength, p.second_moment)
                .unwrap(),
        )
    });
    let params = SelectionParams {
        alpha: cfg.alpha,
        sigma_bound: cfg.sigma_bound,
        min_live_points: cfg.min_live_points,
        min_local_points: cfg.min_local_points,
    };
    let (mut window, mut cache, mut out) = (
        LiveWindow::default(),
        DofCache::default(),
        AxisSelection::default(),
    );
    let live = run_samples(0, &mut Lcg(99));
    l.start_run();
    let mut times = Vec::new();
    // Steps where a new vertex is entered (the recent and upcoming sections move) and the rest.
    let (mut moved, mut still) = (Vec::new(), Vec::new());
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(3);
    for rep in 0..reps {
        for (k, s) in live.iter().enumerate() {
            l.observe(s).unwrap();
            let q = ModelQuery {
                vertex: s.vertex,
                upcoming: 8,
            };
            let t = Instant::now();
            if exhaustive {
                // The selection as before the index: exhaustive, both axes.
                for axis in Axis::BOTH {
                    let store = l.store(axis);
                    window.fill(store);
                    let prior = *l.fast_model(axis);
                    std::hint::black_box(
                        select_runs(
                            store,
                            &window,
                            &prior,
                            &weak[axis.index()],
                            q.section(),
                            &params,
                            &mut cache,
                            &mut out,
                        )
                        .unwrap(),
                    );
                }
            } else {
                std::hint::black_box(l.model(&q).unwrap());
            }
            if k >= 10 && rep > 0 {
                let us = t.elapsed().as_secs_f64() * 1e6;
                times.push(us);
                if k % 6 == 0 {
                    moved.push(us);
                } else {
                    still.push(us);
                }
            }
        }
        l.start_run();
    }
    for v in [&mut times, &mut moved, &mut still] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "  steps entering a vertex: median {:.1} µs; other steps: median {:.1} µs",
        moved[moved.len() / 2],
        still[still.len() / 2]
    );
    let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
    println!(
        "{n} runs{}: model step median {:.1} µs, p90 {:.1}, p99 {:.1}, max {:.1}",
        if exhaustive {
            " (exhaustive selection only)"
        } else {
            ""
        },
        p(0.5),
        p(0.9),
        p(0.99),
        p(1.0)
    );
}
