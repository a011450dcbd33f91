//! Shared by the integration tests: the simulated plant behind [`ClosedLoopPlant`] and the
//! static nominal model.

#![allow(dead_code)]

use fastslow_dynamics::{Input, RobotModel, State};
use fastslow_mpc::ClosedLoopPlant;
use fastslow_sim::{DriveParams, Plant};

/// The simulated Grizzly, recording the true lateral error after each step.
pub struct SimPlant {
    pub plant: Plant,
    pub true_lateral: Vec<f64>,
}

impl SimPlant {
    pub fn new(plant: Plant) -> Self {
        Self {
            plant,
            true_lateral: Vec::new(),
        }
    }
}

impl ClosedLoopPlant for SimPlant {
    fn measure(&mut self) -> State {
        self.plant.measure()
    }

    fn apply(&mut self, command: &Input) {
        let info = self
            .plant
            .step(*command)
            .expect("the controller's commands are finite");
        // The controller plans within the plant's limits: nothing is clipped by the plant.
        assert!(
            (info.applied - info.commanded).norm() < 1e-9,
            "the plant clipped {:?} to {:?}",
            info.commanded,
            info.applied
        );
        self.true_lateral.push(self.plant.lateral_error());
    }

    fn true_lateral_error(&self) -> Option<f64> {
        Some(self.plant.lateral_error())
    }
}

/// The "static" model: the sim's Nominal configuration on concrete as first-order lags
/// ($K$, $\tau$ from [`DriveParams::NOMINAL`]), with a small weight covariance and the sim's
/// process-noise variance at 2 m/s.
pub fn static_model() -> RobotModel {
    DriveParams::NOMINAL.first_order_model(2.0, 1e-3)
}

/// The robot at rest at the start of `course`'s path, facing along it.
pub fn at_rest_at_start(course: &fastslow_sim::Course) -> State {
    let p0 = course.path().point(0.0);
    State::new(p0.position.x, p0.position.y, p0.heading, 0.0, 0.0)
}

pub fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

pub fn max_abs(x: &[f64]) -> f64 {
    x.iter().map(|v| v.abs()).fold(0.0, f64::max)
}
