//! One full control step of the tube MPCC (30-step horizon, 3 SQP iterations, EKF propagation
//! under the ancillary feedback, chance-constraint tightening, QP assembly and solve) per QP
//! backend, in closed loop with the simulated Grizzly on the circle course at 2 m/s.
//!
//! Each iteration is `controller.step` plus one plant step (about a microsecond), so the warm start
//! and the shifted initial guess are exercised as in a real run; the course restarts when it is
//! finished, and each run is set up as the experiments' driver sets up every run (`reset`, then
//! `warm_up` at the start state: the solver set up and a first plan made before the first
//! measurement, issue #12 item 3), outside the timed steps as it is outside the run. The
//! controller is kept across the restarts, so with riccati each lap after the first starts its
//! first 12 steps from the last lap's warm starts (the start memory, `MpcConfig::start_memory_steps`).
//! `mpc_step_30x3_ekf_cold_restarts/riccati` keeps the definition before 2026-12-22: runs after the
//! first start cold, inside the timed steps. `riccati` is the stage-wise interior point (issue #12;
//! target ≤ 0.15 ms): with its warm start (shifted one stage per control step) and a full Newton
//! step towards a centring target at 1e-2 eps_abs, 1, 1 and 0 interior-point iterations in the
//! three SQP iterations (the SQP stops after two when the second QP's start is its solution, a
//! fixed point: 122 of 408 steps); callgrind (`step_profile riccati x 100`, the whole program):
//! 1.54 M instructions per step, from 5.50 M at `4045d10` (README, "Performance"). Each criterion
//! sample times hundreds of steps in a row: its median is that of per-sample means, which the
//! cheaper steps move (a per-step median would not). Against osqp's step on one shared, drifting
//! machine, `crates/mpc/examples/step_ratio.rs` times the two in pairs on the same closed loop,
//! which is steadier than two of these benchmarks. Its RTI feedback (`mpc_rti_feedback`; the
//! preparation has factorised and run the backward pass above stage 0) is 0.19 M instructions
//! (`rti_phases riccati 200`). Paper (C++, i7 2.7 GHz): 70 ms per step. Targets here: median ≤ 1 ms
//! with osqp, ≤ 5 ms with clarabel. `osqp-sigma-point` swaps the EKF for the unscented propagator
//! (19 sigma points per step).
//!
//! Measured on the 2-core development machine while other builds ran (load 6–12): wall-clock
//! medians 1.6 ms (osqp) and 7.0 ms (clarabel); CPU time per step (perf task-clock over a
//! 407-step closed loop, set-up subtracted) 0.79 ms (osqp) and 4.0 ms (clarabel). The solve is
//! over 90 % of the step (OSQP: Ruiz re-scaling and one refactorisation per in-place update,
//! ~30 ADMM iterations over the 3 SQP solves; clarabel: 7 interior-point iterations per solve
//! with iterative refinement).

use criterion::{Criterion, criterion_group, criterion_main};
use fastslow_dynamics::RobotModel;
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Course, DriveParams, Plant, PlantConfig};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn static_model() -> RobotModel {
    DriveParams::NOMINAL.first_order_model(2.0, 1e-3)
}

fn bench_mpc(c: &mut Criterion) {
    let course = Course::circle();
    let model = static_model();
    let mut group = c.benchmark_group("mpc_step_30x3_ekf");
    for (name, backend, propagator) in [
        ("osqp", "osqp", "ekf"),
        ("clarabel", "clarabel", "ekf"),
        ("riccati", "riccati", "ekf"),
        ("osqp-sigma-point", "osqp", "sigma-point"),
    ] {
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let config = MpcConfig {
            backend: backend.into(),
            propagator: propagator.into(),
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
        mpc.warm_up(&plant.measure(), &model).unwrap();
        // Past the start transient.
        for _ in 0..30 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            plant.step(out.command).unwrap();
        }
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let t = Instant::now();
                    let out = mpc.step(black_box(&plant.measure()), &model).unwrap();
                    let (finished, command) = (out.finished, out.command);
                    // Dropped inside the timed part, as `b.iter` drops its routine's output.
                    drop(out);
                    if !finished {
                        plant.step(command).unwrap();
                    }
                    total += t.elapsed();
                    black_box(command);
                    if finished {
                        // The next run, set up as the experiments' driver sets up every run
                        // (`drive.rs`): outside the timed steps, as it is outside the run.
                        plant.reset_to_start();
                        mpc.reset();
                        mpc.warm_up(&plant.measure(), &model).unwrap();
                    }
                }
                total
            })
        });
    }
    group.finish();
}

/// The riccati step as [`bench_mpc`] times it, but with every run after the first started
/// cold (`reset` only, no `warm_up`), inside the timed steps: the definition of this bench
/// before 2026-12-22, kept for comparison. The cold first step of a run (14, 4 and 2
/// interior-point iterations, about 1 ms) is then one step in 408.
fn bench_mpc_cold_restarts(c: &mut Criterion) {
    let course = Course::circle();
    let model = static_model();
    let mut group = c.benchmark_group("mpc_step_30x3_ekf_cold_restarts");
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let config = MpcConfig {
        backend: "riccati".into(),
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    for _ in 0..30 {
        let out = mpc.step(&plant.measure(), &model).unwrap();
        plant.step(out.command).unwrap();
    }
    group.bench_function("riccati", |b| {
        b.iter(|| {
            let out = mpc.step(black_box(&plant.measure()), &model).unwrap();
            if out.finished {
                plant.reset_to_start();
                mpc.reset();
            } else {
                plant.step(out.command).unwrap();
            }
            out.command
        })
    });
    group.finish();
}

/// The feedback phase of a real-time-iteration step alone (issue #12 target: ≤ 30 µs): 30
/// stages, one QP per step, in closed loop on the circle. Each timed iteration is
/// `feedback` from the measured state; `prepare` (shift, rollout, linearisation, propagation,
/// tightening, and whatever assembly and solver set-up the controller does before the
/// measurement) and the plant step run outside the timed part (`iter_custom`).
fn bench_rti_feedback(c: &mut Criterion) {
    let course = Course::circle();
    let model = static_model();
    let mut group = c.benchmark_group("mpc_rti_feedback");
    for backend in ["osqp", "riccati"] {
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let config = MpcConfig {
            backend: backend.into(),
            rti: true,
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
        // Past the start transient and the cold first step (full SQP).
        for _ in 0..30 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            plant.step(out.command).unwrap();
        }
        group.bench_function(backend, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    mpc.prepare(&model).unwrap();
                    let s = plant.measure();
                    let t = Instant::now();
                    let out = mpc.feedback(black_box(&s), &model).unwrap();
                    total += t.elapsed();
                    black_box(out.command);
                    if out.finished {
                        plant.reset_to_start();
                        mpc.reset();
                        // The next step would be a cold start (full SQP): not the phase timed.
                        let out = mpc.step(&plant.measure(), &model).unwrap();
                        plant.step(out.command).unwrap();
                    } else {
                        plant.step(out.command).unwrap();
                    }
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50);
    targets = bench_mpc, bench_mpc_cold_restarts, bench_rti_feedback
}
criterion_main!(benches);
