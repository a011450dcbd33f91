//! Where the time of a control step goes: runs the circle course at 2 m/s on the simulated
//! Grizzly with each backend and prints the median time of each part of the step.
//!
//! `cargo run --release -p fastslow-mpc --example step_profile [osqp|clarabel|riccati] [eps] [steps]`

use fastslow_mpc::{MpcConfig, MpcController, StepTiming};
use fastslow_sim::{Course, DriveParams, Plant, PlantConfig};

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = DriveParams::NOMINAL.first_order_model(2.0, 1e-3);
    let course = Course::circle();
    let only: Option<String> = std::env::args().nth(1);
    for backend in ["osqp", "clarabel", "riccati"] {
        if only.as_deref().is_some_and(|b| b != backend) {
            continue;
        }
        let mut plant = Plant::new(&course, PlantConfig::default())?;
        let mut config = MpcConfig {
            backend: backend.into(),
            ..MpcConfig::default()
        };
        if let Some(eps) = std::env::args().nth(2).and_then(|e| e.parse::<f64>().ok()) {
            config.qp.eps_abs = eps;
            config.qp.eps_rel = eps;
        }
        let mut mpc = MpcController::new(config, course.path().clone())?;
        let mut timings: Vec<StepTiming> = Vec::new();
        let mut iters: Vec<Vec<u32>> = Vec::new();
        let max_steps: usize = std::env::args()
            .nth(3)
            .and_then(|v| v.parse().ok())
            .unwrap_or(600);
        for _ in 0..max_steps {
            let out = mpc.step(&plant.measure(), &model)?;
            timings.push(out.timing);
            iters.push(out.iterations.clone());
            if out.finished {
                break;
            }
            plant.step(out.command)?;
        }
        let ms = |f: fn(&StepTiming) -> std::time::Duration| {
            1e3 * median(timings.iter().map(|t| f(t).as_secs_f64()).collect())
        };
        let it = |i: usize| {
            median(
                iters
                    .iter()
                    .filter_map(|v| v.get(i))
                    .map(|&x| x as f64)
                    .collect(),
            )
        };
        println!(
            "{backend:9} total {:.3} ms | linearise {:.3} | propagate {:.3} | assemble {:.3} | solve {:.3} | solver iterations (median) per SQP iteration: {} {} {}",
            ms(|t| t.total),
            ms(|t| t.linearise),
            ms(|t| t.propagate),
            ms(|t| t.assemble),
            ms(|t| t.solve),
            it(0),
            it(1),
            it(2)
        );
        println!("  backend stats: {:?}", mpc.backend_stats());
    }
    Ok(())
}
