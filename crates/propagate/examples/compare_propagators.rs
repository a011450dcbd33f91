//! Getting started with `fastslow-propagate`: the uncertainty of the robot state over a 3 s
//! horizon for one command sequence, by the EKF (20)-(22), the sigma-point propagator and a
//! Monte Carlo reference, all under the tube's ancillary feedback (32).
//!
//! `cargo run --release -p fastslow-propagate --example compare_propagators`

use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State, first_order_weights};
use fastslow_propagate::{
    Ekf, Feedback, Matrix5, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};
use nalgebra::{Matrix2, Vector2};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The learned actuator models: mean weights of a first-order lag (gain, time constant), a
    // weight covariance (how unsure the learner is: here about 10 % of each weight) and the
    // noise variance of the rate.
    let actuator = |gain: f64, tau: f64, noise_var: f64| {
        let w = first_order_weights(gain, tau);
        ActuatorModel {
            w,
            w_cov: Matrix2::from_diagonal(&Vector2::new(
                (0.1 * w[0]).powi(2),
                (0.1 * w[1]).powi(2),
            )),
            noise_var,
        }
    };
    let model = RobotModel {
        v: actuator(1.0, 0.5, 0.01),
        omega: actuator(0.9, 0.3, 0.004),
    };

    // 30 steps of 0.1 s: drive at 1.5 m/s, weaving left then right.
    let commands: Vec<Input> = (0..30)
        .map(|k| Input::new(1.5, if k < 15 { 0.3 } else { -0.3 }))
        .collect();
    // Start moving at 1.5 m/s with a small localisation uncertainty (x, y, theta).
    let start = State::new(0.0, 0.0, 0.0, 1.5, 0.0);
    let cov0 = Matrix5::from_diagonal(&nalgebra::Vector5::new(1e-4, 1e-4, 1e-4, 0.0, 0.0));
    let input = PropagationInput::new(start, cov0, model, &commands).with_feedback(Feedback::PAPER);

    // All propagators take the same input and fill a preallocated trajectory.
    let mut propagators: Vec<Box<dyn Propagator>> = vec![
        Box::new(Ekf::new()),
        Box::new(SigmaPoint::default()),
        Box::new(MonteCarlo::new(20_000, 1)?),
    ];
    let mut out = Trajectory::new(commands.len());
    println!("propagator     mean (x, y) at 3 s     std x    std y    std theta  time");
    for p in &mut propagators {
        let t0 = std::time::Instant::now();
        p.propagate(&input, &mut out)?;
        let dt = t0.elapsed();
        let (mean, cov) = (out.means()[30], out.covs()[30]);
        println!(
            "{:13}  ({:6.3}, {:6.3})       {:.4}   {:.4}   {:.4}     {:>8.2?}",
            p.name(),
            mean[0],
            mean[1],
            cov[(0, 0)].sqrt(),
            cov[(1, 1)].sqrt(),
            cov[(2, 2)].sqrt(),
            dt
        );
    }
    Ok(())
}
