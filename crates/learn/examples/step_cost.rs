//! Instruction counts of the long-term model per control step, for before/after comparisons
//! that a loaded machine does not distort: the learn bench's data (50 vertices × 6 samples per
//! run, yaw gain 1.3 or 0.7 alternating) with RUNS past runs, then STEPS steps of the closed
//! loop's pattern (observe, then `model` for 8 vertices ahead) over a live run, or, with `same`,
//! STEPS re-queries of one state (the `fastslow_model_both_axes` bench).
//!
//! ```text
//! cargo build --release -p fastslow-learn --example step_cost
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*step_cost*steps*' \
//!     target/release/examples/step_cost 10000 300
//! ```
//! Divide the instructions (`Ir`) by STEPS for the cost of one step.

use fastslow_learn::{
    ActuatorLearner, ActuatorSample, BlrKind, BlrLearner, LearnerConfig, ModelQuery,
};
use nalgebra::Vector2;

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

/// The measured steps (callgrind collects inside this function only).
#[inline(never)]
fn steps(l: &mut BlrLearner, live: &[ActuatorSample], n: usize, same: bool) -> f64 {
    let mut acc = 0.0;
    let mut k = 0;
    for _ in 0..n {
        if !same {
            if k == live.len() {
                l.start_run();
                k = 0;
            }
            l.observe(&live[k]).unwrap();
            k += 1;
        }
        let q = ModelQuery {
            vertex: if same { Some(25) } else { live[k - 1].vertex },
            upcoming: 8,
        };
        acc += l.model(&q).unwrap().omega.w[0];
    }
    acc
}

fn main() {
    let mut args = std::env::args().skip(1);
    let n_runs: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(10_000);
    let n_steps: usize = args.next().and_then(|a| a.parse().ok()).unwrap_or(300);
    let same = args.next().is_some_and(|a| a == "same");
    let mut l = BlrLearner::new(BlrKind::FastSlow, &LearnerConfig::default()).unwrap();
    let mut rng = Lcg(7);
    for run in 0..n_runs {
        l.start_run();
        for s in run_samples(run, &mut rng) {
            l.observe(&s).unwrap();
        }
        l.finish_run();
    }
    l.start_run();
    let live = run_samples(0, &mut Lcg(99));
    if same {
        // The bench's state: 25 vertices driven (150 samples), then the same query again.
        for s in run_samples(0, &mut rng).into_iter().take(150) {
            l.observe(&s).unwrap();
        }
    }
    let t = std::time::Instant::now();
    let acc = steps(&mut l, &live, n_steps, same);
    let us = t.elapsed().as_secs_f64() * 1e6 / n_steps as f64;
    println!("{n_runs} runs, {n_steps} steps: {us:.1} µs per step (checksum {acc:.6})");
}
