//! Learners: long-term model construction per control step against the number of past runs
//! (targets: ≤ 50 µs with 100 runs, ≤ 0.5 ms with 10,000), and the GP baseline's fit + predict
//! against the BLR equivalent (target: BLR ≥ 100× cheaper at 300 points).
//!
//! Measured before the run index (2-core machine shared with other builds, load average 7-8,
//! so upper bounds):
//!
//! | bench | median |
//! |---|---|
//! | `learn_step/fastslow_model_both_axes/10` | 7.5 µs |
//! | `learn_step/fastslow_model_both_axes/100` | 56 µs (0.28 µs per run and actuator) |
//! | `learn_step/fastslow_model_both_axes/1000` | 0.63 ms |
//! | `learn_step/fastslow_model_both_axes/10000` | 11.8 ms (65 MB of statistics: cache misses) |
//! | `learn_fit_predict/gp/30`, `/100`, `/300` | 15 µs, 0.24 ms, 3.0 ms |
//! | `learn_fit_predict/blr/300` | 0.88 µs (3,500× cheaper than the GP) |
//!
//! With the run index (2026-12-15, load average 15-19 on the 2 cores, so criterion's means are
//! dominated by preemption; the per-step medians of `crates/learn/examples/select_profile.rs`,
//! exhaustive selection and indexed `model` timed back to back, are the fair comparison):
//!
//! | past runs | exhaustive selection, median per step | indexed `model`, median | steps that refit (new vertex) |
//! |---|---|---|---|
//! | 100 | 24.5 µs | 10.0 µs | 23 µs |
//! | 1,000 | 261 µs | 92 µs | 243 µs |
//! | 10,000 | 19–35 ms | 1.1–1.9 ms on steps that keep the section | 7–18 ms |
//!
//! Criterion means, the binaries before and after run back to back (load average 16):
//! `fastslow_model_both_axes` 582 → 296 µs at 1,000 runs and 8.96 → 6.22 ms at 10,000;
//! `fastslow_observe_model_both_axes` 742 → 454 µs and 14.1 → 7.2 ms (means include the
//! preemption and memory-bandwidth contention of the loaded machine).
//!
//! The log-likelihood of every run that passes the binomial test (in this data every run does
//! for $v$, half for $\omega$: 15,000 per step at 10,000 runs) was a 30-point pass per run and
//! step. Since 2026-12 (issue #12, item 4) the window products are multiplied in a blocked order
//! that the index slides exactly (one new point per run and step while the local models stay;
//! still bit for bit the exhaustive selection), and the index's lane loops use AVX2 when the
//! CPU has it. Instructions per step (`crates/learn/examples/step_cost.rs` under callgrind,
//! 300 steps; independent of the machine's load), before → after:
//!
//! | past runs | observe + model (closed-loop step) | model, same state again |
//! |---|---|---|
//! | 100 | 219 k → 115 k | 157 k → 73 k |
//! | 1,000 | 2.02 M → 1.04 M | 1.38 M → 0.64 M |
//! | 10,000 | 20.0 M → 10.3 M | 13.5 M → 6.2 M |
//!
//! Wall clock at 10,000 runs, the two `step_cost` binaries back to back (load average 14 on the
//! 2 cores): observe + model 6.7–7.3 → 4.8–5.0 ms, model again 3.9–4.4 → 1.9–2.0 ms. Criterion
//! medians under load 6 (before) and 14 (after), so not comparable with each other nor with
//! idle figures: `fastslow_model_both_axes` 7.1 / 34 / 247 µs / 3.00 ms → 4.5 / 15 / 155 µs /
//! 1.73 ms at 10 / 100 / 1,000 / 10,000 runs. What remains per step is about two logarithms
//! and one exponential per passing run (the reported log-likelihood and weight of each) and,
//! after each new vertex, the refit and a 30-point pass per run under the new local models.
//!
//! Since 2026-12-18 (issue #12, item 4: `eval` at 10,000 runs) a step of the index is one pass
//! over the runs, 8 at a time (refit, rebuild or slide, then the verdicts, while the chunk is in
//! cache); each run's $\nu$, critical count and excursion count live in its chunk (popcount
//! where the flags change), and the log-density constant (one logarithm) is computed only for
//! runs whose likelihood is needed. Still bit for bit the exhaustive selection (randomised
//! test, both lane compilations, now also with runs and live windows without vertices and an
//! import). Instructions per step (`step_cost`, callgrind, 300 steps), before → after:
//!
//! | past runs | observe + model (closed-loop step) | model, same state again |
//! |---|---|---|
//! | 10 | 23.7 k → 23.1 k | 17.1 k → 17.5 k |
//! | 100 | 115 k → 98 k | 73 k → 63 k |
//! | 1,000 | 1.04 M → 0.85 M | 0.64 M → 0.52 M |
//! | 10,000 | 10.3 M → 8.4 M | 6.24 M → 5.05 M |
//!
//! Criterion medians, old (`73f9faf`) and new binaries alternated twice (load 1.3–2.9):
//! `fastslow_model_both_axes` 1.43–1.44 / 6.3 / 53–55 µs / 0.57–0.64 ms → 1.46–1.92 / 5.4–5.6 /
//! 47–49 µs / **0.47 ms** at 10 / 100 / 1,000 / 10,000 runs; `fastslow_observe_model_both_axes`
//! 2.4–2.5 / 11.5–11.7 / 101–114 µs / 1.26–1.60 ms → 2.1–2.5 / 9.4–9.7 / 86 µs / 1.01–1.07 ms.
//! `eval` (`crates/learn/examples/eval_scale.rs`, user CPU time): 1,000 runs 6.4 → 5.3 s, 2,000
//! runs 26.2 → 20.9 s; 10,000 runs (old and new at the same time, `nice`, load 1.1–2.9)
//! 671 → 551 s (wall 15.6 → 13.6 min; the new one alone, load 2.8–3.5: 556 s, 11.8 min wall,
//! 300 MB peak); 300 runs under callgrind 6.60 G → 5.56 G instructions. `eval` stays quadratic
//! in the run count (each run selects over all earlier ones).
//!
//! Why no pruning before the exact test: the selection reports every run's verdict (its
//! excursion count up to $k^*$, p-value and log-likelihood), and in this data about half the
//! runs are accepted (486 of 999 at 1,000 runs), each of which needs its log-likelihood (two
//! logarithms of its window products) and its weight (an exponential) at every step. A step is
//! therefore $\Theta$(runs) whatever the index, and the rejected runs are already the cheap
//! ones (a popcount and a memoised p-value). What a step costs per run is spread out: the
//! logarithms and exponentials of the passing runs, the 30-point pass after each refit (the
//! recent section changes twice per vertex), the refit itself, the verdict records.
//! `fastslow_observe_model_both_axes` is the streaming step (observe, then model) the closed
//! loop runs; `fastslow_model_both_axes` re-queries one state.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fastslow_blr::{Nig, SuffStats};
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, BlrKind, BlrLearner, Gp, GpHyper, HorizonModels,
    LearnerConfig, ModelQuery, StageQuery,
};
use nalgebra::{Matrix2, Vector2};
use std::hint::black_box;
use std::time::Duration;

/// Deterministic uniform numbers in [-1, 1) (an LCG: the same bench inputs on every run).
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

const VERTICES: u32 = 50;
const PER_VERTEX: u32 = 6;

/// One run of both actuators: 50 vertices × 6 samples (30 s at 10 Hz), two alternating
/// operating conditions (yaw gain 1.3 or 0.7) so that run selection rejects half of the runs.
fn run_samples(run: u64, rng: &mut Lcg) -> Vec<ActuatorSample> {
    let gain = if run.is_multiple_of(2) { 1.3 } else { 0.7 };
    let (wv, ww) = (Vector2::new(1.8, -1.8), Vector2::new(2.8 * gain, -2.8));
    let (mut v, mut omega) = (0.0, 0.0);
    let mut out = Vec::new();
    for k in 0..VERTICES * PER_VERTEX {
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
            vertex: Some(k / PER_VERTEX),
            v: Some((xv, yv)),
            omega: Some((xw, yw)),
        });
        v += 0.1 * yv;
        omega += 0.1 * yw;
    }
    out
}

fn learner_with_runs(kind: BlrKind, n_runs: u64) -> BlrLearner {
    learner_with_runs_cfg(kind, n_runs, &LearnerConfig::default())
}

fn learner_with_runs_cfg(kind: BlrKind, n_runs: u64, cfg: &LearnerConfig) -> BlrLearner {
    let mut l = BlrLearner::new(kind, cfg).unwrap();
    let mut rng = Lcg(7);
    for run in 0..n_runs {
        l.start_run();
        for s in run_samples(run, &mut rng) {
            l.observe(&s).unwrap();
        }
        l.finish_run();
    }
    // The live run: condition of the even runs, 25 vertices driven (150 samples).
    l.start_run();
    for s in run_samples(0, &mut rng).into_iter().take(150) {
        l.observe(&s).unwrap();
    }
    l
}

fn bench_longterm(c: &mut Criterion) {
    let mut g = c.benchmark_group("learn_step");
    let query = ModelQuery {
        vertex: Some(25),
        upcoming: 8,
    };
    for n in [10u64, 100, 1_000, 10_000] {
        if n >= 1_000 {
            g.sample_size(10).measurement_time(Duration::from_secs(3));
        }
        let mut l = learner_with_runs(BlrKind::FastSlow, n);
        // The same state queried again and again (no new live point in between).
        g.bench_with_input(
            BenchmarkId::new("fastslow_model_both_axes", n),
            &n,
            |b, _| b.iter(|| black_box(l.model(black_box(&query)).unwrap())),
        );
        // One control step as the closed loop does it: observe the newest sample, then the
        // model for the horizon ahead. The live run (condition of the even runs) cycles through
        // its 300 samples and restarts, so the recent section moves as on the path (a new
        // vertex every 6 steps) and the share of steps right after a restart (fewer than
        // `min_live_points` live points, no selection) is 3 %.
        let live = run_samples(0, &mut Lcg(99));
        let mut k = 0usize;
        l.start_run();
        g.bench_with_input(
            BenchmarkId::new("fastslow_observe_model_both_axes", n),
            &n,
            |b, _| {
                b.iter(|| {
                    if k == live.len() {
                        l.start_run();
                        k = 0;
                    }
                    let s = &live[k];
                    l.observe(s).unwrap();
                    k += 1;
                    let q = ModelQuery {
                        vertex: s.vertex,
                        upcoming: 8,
                    };
                    black_box(l.model(black_box(&q)).unwrap())
                })
            },
        );
        drop(l);
    }
    g.finish();
}

/// Per-stage long-term models (`horizon_models = "per-stage"`) against the one whole-horizon
/// model, as the closed loop calls them: observe the newest sample, then the model(s) for a
/// 30-stage horizon over the 8 vertices ahead (`stage_models`; stage k at vertex
/// v + ⌊8k/30⌋). `whole` is the same call with the default option (one model).
///
/// Measured 2026-12-18 (criterion point estimates [95 % CI], load average 12-13 on the 2 cores,
/// release build run directly with `--measurement-time 2`/`3`):
///
/// | past runs | `whole` | `per_stage_w1` | `per_stage_w6` |
/// |---|---|---|---|
/// | 100 | 40.8 µs [39.5, 42.2] | 79.5 µs [77.7, 81.2] | 79.0 µs [73.1, 84.5] |
/// | 1,000 | 649 µs [533, 812] | 646 µs [636, 657] | 883 µs [877, 888] |
///
/// One selection per step either way; per stage adds (distinct sections) × (accepted runs)
/// window look-ups and 2×2 posteriors: about 2× at 100 runs, up to 1.4× at 1,000.
fn bench_stage_models(c: &mut Criterion) {
    let mut g = c.benchmark_group("learn_stage_models");
    for n in [100u64, 1_000] {
        if n >= 1_000 {
            g.sample_size(10).measurement_time(Duration::from_secs(3));
        }
        for (name, horizon_models, stage_window) in [
            ("whole", HorizonModels::Whole, 1),
            ("per_stage_w1", HorizonModels::PerStage, 1),
            ("per_stage_w6", HorizonModels::PerStage, 6),
        ] {
            let cfg = LearnerConfig {
                horizon_models,
                stage_window,
                ..LearnerConfig::default()
            };
            let mut l = learner_with_runs_cfg(BlrKind::FastSlow, n, &cfg);
            let live = run_samples(0, &mut Lcg(99));
            let mut k = 0usize;
            let mut stages = vec![0u32; 30];
            let mut out = Vec::with_capacity(30);
            l.start_run();
            g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| {
                b.iter(|| {
                    if k == live.len() {
                        l.start_run();
                        k = 0;
                    }
                    let s = &live[k];
                    l.observe(s).unwrap();
                    k += 1;
                    let v = s.vertex.unwrap_or(0);
                    for (j, st) in stages.iter_mut().enumerate() {
                        *st = v + (8 * j / 30) as u32;
                    }
                    let q = StageQuery {
                        whole: ModelQuery {
                            vertex: s.vertex,
                            upcoming: 8,
                        },
                        stage_vertices: &stages,
                    };
                    l.stage_models(black_box(&q), &mut out).unwrap();
                    black_box(out.len())
                })
            });
        }
    }
    g.finish();
}

fn gp_data(n: usize) -> Vec<(Vector2<f64>, f64)> {
    let mut rng = Lcg(11);
    (0..n)
        .map(|_| {
            let x = Vector2::new(0.3 * rng.next(), 0.3 * rng.next());
            (x, 2.3 * x[0] - 2.8 * x[1] + 0.2 * rng.next())
        })
        .collect()
}

fn bench_gp_vs_blr(c: &mut Criterion) {
    let cfg = LearnerConfig::default();
    let hyper: GpHyper = cfg.gp_omega;
    let w0 = cfg.prior_omega.w0;
    let xstar = Vector2::new(0.1, 0.05);
    let mut g = c.benchmark_group("learn_fit_predict");
    for n in [30usize, 100, 300] {
        let pts = gp_data(n);
        g.bench_with_input(BenchmarkId::new("gp", n), &n, |b, _| {
            b.iter(|| {
                let gp = Gp::fit(&hyper, w0, black_box(&pts)).unwrap();
                black_box(gp.predict(&xstar))
            })
        });
    }
    let pts = gp_data(300);
    let prior =
        Nig::from_strength(w0, 0.04, 100.0, Matrix2::new(0.04, 0.036, 0.036, 0.04)).unwrap();
    g.bench_function(BenchmarkId::new("blr", 300), |b| {
        b.iter(|| {
            let mut s = SuffStats::<2>::zero();
            for (x, y) in black_box(&pts) {
                s.add_point_unchecked(x, *y, 1.0);
            }
            let post = prior.posterior(&s).unwrap();
            black_box(post.predictive(&xstar))
        })
    });
    g.finish();
}

criterion_group!(benches, bench_longterm, bench_stage_models, bench_gp_vs_blr);
criterion_main!(benches);
