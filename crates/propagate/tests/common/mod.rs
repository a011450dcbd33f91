//! Helpers shared by the integration tests.
#![allow(dead_code)]

use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State, first_order_weights};
use fastslow_propagate::Matrix5;
use nalgebra::{Matrix2, Vector2};

/// Weight covariance of one actuator with standard deviations `sd` (relative to the weights'
/// magnitudes) and correlation `rho`. BLR posteriors of first-order actuators are strongly
/// negatively correlated: the regressors $v^{cmd}$ and $v$ are nearly collinear near steady
/// state, so only $w_0 v^{cmd} + w_1 v$ is well determined.
pub fn weight_cov(w: Vector2<f64>, rel_sd: f64, rho: f64) -> Matrix2<f64> {
    let (s0, s1) = (rel_sd * w[0].abs(), rel_sd * w[1].abs());
    Matrix2::new(s0 * s0, rho * s0 * s1, rho * s0 * s1, s1 * s1)
}

/// A realistic Grizzly-like model: speed lag 0.5 s, turn-rate lag 0.3 s with gain 0.9,
/// relative weight standard deviation `rel_sd` (correlation -0.9) and noise standard deviation
/// `noise_sd` on both rates.
pub fn grizzly_model(rel_sd: f64, noise_sd: f64) -> RobotModel {
    let wv = first_order_weights(1.0, 0.5);
    let ww = first_order_weights(0.9, 0.3);
    RobotModel {
        v: ActuatorModel {
            w: wv,
            w_cov: weight_cov(wv, rel_sd, -0.9),
            noise_var: noise_sd * noise_sd,
        },
        omega: ActuatorModel {
            w: ww,
            w_cov: weight_cov(ww, rel_sd, -0.9),
            noise_var: noise_sd * noise_sd,
        },
    }
}

/// Initial belief of the full-unicycle scenarios: moving at 1 m/s, heading 0.3 rad,
/// localisation-like uncertainty (5 cm, 0.02 rad, 5 cm/s, 0.05 rad/s).
pub fn initial_belief() -> (State, Matrix5) {
    let mean = State::new(0.0, 0.0, 0.3, 1.0, 0.1);
    let sd = [0.05, 0.05, 0.02, 0.05, 0.05];
    let mut cov = Matrix5::zeros();
    for i in 0..5 {
        cov[(i, i)] = sd[i] * sd[i];
    }
    (mean, cov)
}

/// Thirty commands (3 s): accelerate to 1.5 m/s while weaving.
pub fn weaving_commands() -> Vec<Input> {
    (0..30)
        .map(|k| Input::new(1.5, 0.4 * (k as f64 / 6.0).sin()))
        .collect()
}

/// Relative Frobenius error $\|A - B\|_F / \|B\|_F$ of the position ($x, y$) block.
pub fn position_rel_error(a: &Matrix5, reference: &Matrix5) -> f64 {
    let da = a.fixed_view::<2, 2>(0, 0) - reference.fixed_view::<2, 2>(0, 0);
    da.norm() / reference.fixed_view::<2, 2>(0, 0).norm()
}

/// Variance of the position along the unit normal to the heading `theta` (lateral variance).
pub fn lateral_var(cov: &Matrix5, theta: f64) -> f64 {
    let n = Vector2::new(-theta.sin(), theta.cos());
    (n.transpose() * cov.fixed_view::<2, 2>(0, 0) * n)[(0, 0)]
}

/// Standard error of the sample covariance entry $(i, j)$ of $M$ Gaussian samples with true
/// covariance `c`: $\sqrt{(c_{ii}c_{jj} + c_{ij}^2)/(M-1)}$ (the Wishart variance; for $i = j$ it
/// is the $\chi^2_{M-1}$ result $\sigma^2\sqrt{2/(M-1)}$).
pub fn gaussian_cov_se(c: &Matrix5, i: usize, j: usize, m: usize) -> f64 {
    ((c[(i, i)] * c[(j, j)] + c[(i, j)] * c[(i, j)]) / (m as f64 - 1.0)).sqrt()
}
