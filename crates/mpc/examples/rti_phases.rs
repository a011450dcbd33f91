//! The two phases of a real-time-iteration step: runs the circle course at 2 m/s on the
//! simulated Grizzly with `rti = true`, calling [`MpcController::prepare`] before the
//! measurement and [`MpcController::feedback`] after it, and prints the median wall-clock time
//! of each phase (and of the feedback's QP solve) over the steps after the first `warm` ones.
//!
//! The measured calls go through two `#[inline(never)]` functions, `rti_prepare_phase` and
//! `rti_feedback_phase`, so that an instruction count can be restricted to one phase, e.g.
//! `valgrind --tool=callgrind --toggle-collect='*rti_feedback_phase*' target/release/examples/rti_phases osqp 200`.
//!
//! `cargo run --release -p fastslow-mpc --example rti_phases [osqp|clarabel|riccati] [steps] [warm]`

use std::hint::black_box;

use fastslow_dynamics::{RobotModel, State};
use fastslow_mpc::{ControlSummary, MpcConfig, MpcController};
use fastslow_sim::{Course, DriveParams, Plant, PlantConfig};

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[inline(never)]
fn rti_prepare_phase(mpc: &mut MpcController, model: &RobotModel) {
    mpc.prepare(black_box(model)).expect("valid model");
}

#[inline(never)]
fn rti_feedback_phase(mpc: &mut MpcController, s: &State, model: &RobotModel) -> ControlSummary {
    mpc.feedback(black_box(s), model).expect("valid input")
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = DriveParams::NOMINAL.first_order_model(2.0, 1e-3);
    let backend = std::env::args().nth(1).unwrap_or_else(|| "osqp".into());
    let steps: usize = std::env::args()
        .nth(2)
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    let warm: usize = std::env::args()
        .nth(3)
        .and_then(|v| v.parse().ok())
        .unwrap_or(30);
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::default())?;
    let config = MpcConfig {
        backend: backend.clone(),
        rti: true,
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(config, course.path().clone())?;
    // Past the start transient (and the cold first step, which runs the full SQP).
    for _ in 0..warm {
        let out = mpc.step(&plant.measure(), &model)?;
        plant.step(out.command)?;
    }
    let (mut prep, mut feed, mut solve, mut iters) = (vec![], vec![], vec![], vec![]);
    for _ in 0..steps {
        rti_prepare_phase(&mut mpc, &model);
        let s = plant.measure();
        let out = rti_feedback_phase(&mut mpc, &s, &model);
        prep.push(out.timing.prepare.as_secs_f64());
        feed.push(out.timing.feedback.as_secs_f64());
        solve.push(out.timing.solve.as_secs_f64());
        iters.push(f64::from(mpc.iterations().iter().sum::<u32>()));
        if out.finished {
            plant.reset_to_start();
            mpc.reset();
        } else {
            plant.step(out.command)?;
        }
    }
    println!(
        "{backend} rti, {steps} steps after {warm}: median prepare {:.1} µs, feedback {:.1} µs, \
         solve (all of the step) {:.1} µs, solver iterations {}",
        1e6 * median(prep),
        1e6 * median(feed),
        1e6 * median(solve),
        median(iters)
    );
    Ok(())
}
