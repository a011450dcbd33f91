//! Uncertainty propagation over the MPC horizon (30 steps, 3 s): EKF vs sigma-point vs Monte
//! Carlo with 1,000 samples, with the paper's ancillary feedback (K = -5). Each iteration is
//! one `propagate` call into a preallocated trajectory, as the MPC makes at every SQP
//! iteration.

use criterion::{Criterion, criterion_group, criterion_main};
use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State, first_order_weights};
use fastslow_propagate::{
    Ekf, Feedback, Matrix5, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};
use nalgebra::Matrix2;
use std::hint::black_box;

const HORIZON: usize = 30;

fn actuator(gain: f64, tau: f64) -> ActuatorModel {
    let w = first_order_weights(gain, tau);
    let (s0, s1) = (0.1 * w[0].abs(), 0.1 * w[1].abs());
    let c = -0.9 * s0 * s1;
    ActuatorModel {
        w,
        w_cov: Matrix2::new(s0 * s0, c, c, s1 * s1),
        noise_var: 0.01,
    }
}

fn bench_propagate(c: &mut Criterion) {
    let model = RobotModel {
        v: actuator(1.0, 0.5),
        omega: actuator(0.9, 0.3),
    };
    let mean = State::new(0.0, 0.0, 0.3, 1.0, 0.1);
    let cov = Matrix5::from_diagonal(&nalgebra::SVector::<f64, 5>::from([
        0.05f64.powi(2),
        0.05f64.powi(2),
        0.02f64.powi(2),
        0.05f64.powi(2),
        0.05f64.powi(2),
    ]));
    let commands: Vec<Input> = (0..HORIZON)
        .map(|k| Input::new(1.5, 0.4 * (k as f64 / 6.0).sin()))
        .collect();
    let input = PropagationInput::new(mean, cov, model, &commands).with_feedback(Feedback::PAPER);

    let mut group = c.benchmark_group("propagate_30_steps");
    let mut out = Trajectory::new(HORIZON);
    let mut ekf = Ekf::new();
    group.bench_function("ekf", |b| {
        b.iter(|| ekf.propagate(black_box(&input), &mut out).unwrap())
    });
    let mut ut = SigmaPoint::default();
    group.bench_function("sigma_point", |b| {
        b.iter(|| ut.propagate(black_box(&input), &mut out).unwrap())
    });
    let mut mc = MonteCarlo::new(1000, 1).unwrap();
    group.bench_function("monte_carlo_1000", |b| {
        b.iter(|| mc.propagate(black_box(&input), &mut out).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_propagate);
criterion_main!(benches);
