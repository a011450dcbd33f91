//! The Riccati backend's control step against OSQP's, timed in pairs on one machine: two
//! controllers (the benches' set-up: circle course at 2 m/s, 30 stages, 3 SQP iterations, EKF)
//! run the same closed loop side by side, and each step of one is timed right next to the same
//! step of the other (the order alternating from step to step). A shared machine whose speed
//! drifts over seconds or minutes (as ours does, by up to 1.5×) then moves both figures of a
//! pair alike, and their ratio stays meaningful where two separate benchmark runs are not.
//!
//! Per run (a whole course, each controller from its own fresh start): the median step time of
//! each backend and their ratio. Over the runs: the ratio's geometric mean with a 95 %
//! t-interval (on the log ratios; the runs are independent repetitions) and each backend's
//! median of run medians.
//!
//! `cargo run --release -p fastslow-mpc --example step_ratio [runs] [backend] [reference]`
//! (defaults: 10 runs, `riccati` against `osqp`).

use std::time::Instant;

use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Course, DriveParams, Plant, PlantConfig};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if !n.is_multiple_of(2) {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The two-sided 95 % quantile of Student's t with `df` degrees of freedom (a table to 30,
/// the normal quantile beyond).
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => T[df - 1],
        _ => 1.960,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let runs: usize = match args.next() {
        Some(a) => a
            .parse()
            .map_err(|_| format!("runs must be a positive integer, got {a:?}"))?,
        None => 10,
    };
    if runs == 0 {
        return Err("runs must be a positive integer, got 0".into());
    }
    let backend = args.next().unwrap_or_else(|| "riccati".into());
    let reference = args.next().unwrap_or_else(|| "osqp".into());
    let model = DriveParams::NOMINAL.first_order_model(2.0, 1e-3);
    let course = Course::circle();
    let make = |name: &str| -> Result<(Plant, MpcController), Box<dyn std::error::Error>> {
        let plant = Plant::new(&course, PlantConfig::default())?;
        let config = MpcConfig {
            backend: name.into(),
            ..MpcConfig::default()
        };
        Ok((plant, MpcController::new(config, course.path().clone())?))
    };
    let (mut log_ratios, mut med_b, mut med_r) = (Vec::new(), Vec::new(), Vec::new());
    println!("run  steps  {backend} median ms  {reference} median ms  ratio");
    for run in 0..runs {
        let mut sides = [make(&backend)?, make(&reference)?];
        let mut times: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        let mut done = [false, false];
        let mut step = 0usize;
        while !(done[0] || done[1]) {
            // Alternate which backend goes first, so that neither always runs in the other's
            // wake (caches, frequency).
            let order = if step.is_multiple_of(2) {
                [0, 1]
            } else {
                [1, 0]
            };
            for i in order {
                let (plant, mpc) = &mut sides[i];
                let measured = plant.measure();
                let t = Instant::now();
                let out = mpc.step(&measured, &model)?;
                times[i].push(t.elapsed().as_secs_f64());
                done[i] = out.finished;
                if !out.finished {
                    plant.step(out.command)?;
                }
            }
            step += 1;
        }
        let (b, r) = (median(&mut times[0]), median(&mut times[1]));
        println!(
            "{run:3}  {step:5}  {:16.4}  {:18.4}  {:.4}",
            1e3 * b,
            1e3 * r,
            b / r
        );
        log_ratios.push((b / r).ln());
        med_b.push(b);
        med_r.push(r);
    }
    let n = log_ratios.len();
    let mean = log_ratios.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (log_ratios.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        f64::NAN
    };
    let half = t975(n.saturating_sub(1)) * sd / (n as f64).sqrt();
    println!(
        "{backend} / {reference}: geometric mean ratio {:.4}, 95 % CI [{:.4}, {:.4}], n = {n} runs; \
         medians of run medians {:.4} ms / {:.4} ms",
        mean.exp(),
        (mean - half).exp(),
        (mean + half).exp(),
        1e3 * median(&mut med_b),
        1e3 * median(&mut med_r)
    );
    Ok(())
}
