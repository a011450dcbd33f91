//! The tail of the control step time over whole runs: several runs of the circle course at
//! 2 m/s on the simulated Grizzly (a reset between runs, as the experiments do), with and without
//! [`MpcController::warm_up`] before each run, reporting p50 / p99 / max of the step time over all
//! steps, over the first five steps of each run and over the rest, with the solver iterations of
//! the first steps. Timing is wall clock; each step's time is the fastest of `repeats`
//! identical repetitions of the whole (deterministic) sequence, which removes preemption by other
//! processes on a shared machine.
//!
//! `cargo run --release -p fastslow-mpc --example closed_loop_timing [osqp|clarabel] [runs] [sqp|rti] [repeats]`

use std::time::Instant;

use fastslow_dynamics::State;
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Course, Disturbance, DriveParams, Plant, PlantConfig};

fn pct(v: &[f64], p: f64) -> f64 {
    let mut v = v.to_vec();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)]
}

fn line(what: &str, v: &[f64]) {
    println!(
        "  {what:24} n {:5}  p50 {:6.3} ms  p99 {:6.3} ms  max {:6.3} ms",
        v.len(),
        1e3 * pct(v, 0.5),
        1e3 * pct(v, 0.99),
        1e3 * pct(v, 1.0)
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = DriveParams::NOMINAL.first_order_model(2.0, 1e-3);
    let backend = std::env::args().nth(1).unwrap_or_else(|| "osqp".into());
    let runs: usize = std::env::args()
        .nth(2)
        .and_then(|v| v.parse().ok())
        .unwrap_or(8);
    let rti = std::env::args().nth(3).is_some_and(|v| v == "rti");
    let repeats: usize = std::env::args()
        .nth(4)
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let course = Course::circle();
    let start = {
        let s = course.path().point(0.0);
        State::new(s.position.x, s.position.y, s.heading, 0.0, 0.0)
    };
    for warm in [false, true] {
        let config = MpcConfig {
            backend: backend.clone(),
            rti,
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(config, course.path().clone())?;
        // Each run is deterministic (same seeds, reset between runs), so repeating the whole
        // sequence and keeping each step's fastest time removes the preemption by other
        // processes from the tail without hiding any spike of the controller's own.
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); runs];
        let mut first_iters: Vec<Vec<u32>> = vec![Vec::new(); 5];
        let (mut sq, mut count) = (0.0, 0usize);
        let mut phases: Vec<(f64, f64)> = Vec::new();
        let (mut not_solved, mut max_qp_iterations, mut relaxed) = (0usize, 0u32, 0usize);
        // Solver iterations per step (all SQP iterations): a load-independent view of the tail.
        let (mut iters_all, mut iters_rest) = (Vec::new(), Vec::new());
        for rep in 0..repeats {
            for (run, run_times) in times.iter_mut().enumerate() {
                let plant_cfg = PlantConfig {
                    disturbance: Some(Disturbance::ice_patch()),
                    seed: 100 + run as u64,
                    ..PlantConfig::default()
                };
                let mut plant = Plant::new(&course, plant_cfg)?;
                mpc.reset();
                if warm {
                    mpc.warm_up(&start, &model)?;
                }
                for k in 0..2000 {
                    let t = Instant::now();
                    let out = mpc.step(&plant.measure(), &model)?;
                    let dt = t.elapsed().as_secs_f64();
                    if rep == 0 {
                        not_solved += out
                            .statuses
                            .iter()
                            .filter(|s| **s != fastslow_qp::QpStatus::Solved)
                            .count();
                        max_qp_iterations = max_qp_iterations
                            .max(out.iterations.iter().copied().max().unwrap_or(0));
                        relaxed += usize::from(out.tightening_relaxed > 0);
                        let it = f64::from(out.iterations.iter().sum::<u32>());
                        iters_all.push(it);
                        if k >= 5 {
                            iters_rest.push(it);
                        }
                        phases.push((
                            out.timing.prepare.as_secs_f64(),
                            out.timing.feedback.as_secs_f64(),
                        ));
                        run_times.push(dt);
                        if let Some(it) = first_iters.get_mut(k) {
                            it.push(out.iterations.iter().sum());
                        }
                    } else if let Some(t) = run_times.get_mut(k) {
                        *t = t.min(dt);
                    }
                    if out.finished {
                        break;
                    }
                    plant.step(out.command)?;
                    if rep == 0 {
                        let e = plant.lateral_error();
                        sq += e * e;
                        count += 1;
                    }
                }
            }
        }
        let all: Vec<f64> = times.iter().flatten().copied().collect();
        let first: Vec<f64> = times
            .iter()
            .flat_map(|t| t.iter().take(5))
            .copied()
            .collect();
        let rest: Vec<f64> = times
            .iter()
            .flat_map(|t| t.iter().skip(5))
            .copied()
            .collect();
        println!(
            "{backend}{} {} ({runs} runs, RMS lateral error {:.4} m)",
            if rti { " rti" } else { "" },
            if warm { "with warm_up" } else { "cold start" },
            (sq / count as f64).sqrt()
        );
        line("all steps", &all);
        line("first 5 steps of a run", &first);
        line("steps 6..", &rest);
        let med: Vec<f64> = first_iters
            .iter()
            .map(|v| pct(&v.iter().map(|&x| x as f64).collect::<Vec<_>>(), 0.5))
            .collect();
        let prep: Vec<f64> = phases.iter().map(|p| p.0).collect();
        let feed: Vec<f64> = phases.iter().map(|p| p.1).collect();
        println!(
            "  phases (first repetition, p50): prepare {:.3} ms, feedback {:.3} ms",
            1e3 * pct(&prep, 0.5),
            1e3 * pct(&feed, 0.5)
        );
        println!(
            "  solver iterations per step: all p50 {} p99 {} max {}; steps 6.. p50 {} p99 {} max {}",
            pct(&iters_all, 0.5),
            pct(&iters_all, 0.99),
            pct(&iters_all, 1.0),
            pct(&iters_rest, 0.5),
            pct(&iters_rest, 0.99),
            pct(&iters_rest, 1.0)
        );
        println!(
            "  QPs not `Solved`: {not_solved}; most solver iterations of one QP: {max_qp_iterations}; steps with relaxed (26): {relaxed}"
        );
        println!("  solver iterations (sum over SQP, median over runs) of steps 1-5: {med:?}");
    }
    Ok(())
}
