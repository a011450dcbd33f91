//! Unicycle with first-order actuator dynamics, paper eq. (31).
//!
//! State $s = [x, y, \theta, v, \omega]$, input $u = [v^{cmd}, \omega^{cmd}]$, and one discrete
//! step of length $dt$:
//!
//! $$
//! s_{k+1} = s_k + dt\\,\bigl[v\cos\theta,\\; v\sin\theta,\\; \omega,\\;
//!   [v^{cmd}, v]\\,\mathbf w^v,\\; [\omega^{cmd}, \omega]\\,\mathbf w^\omega\bigr]^T .
//! $$
//!
//! The actuator regressors are $x^v = [v^{cmd}, v]$ and $x^\omega = [\omega^{cmd}, \omega]$ (the
//! paper's "$[\omega^{cmd}, \omega^{cmd}]$" is a typo: a first-order lag needs the current rate).
//! The learned quantity for each actuator is $y = (\text{next} - \text{now})/dt = \mathbf w^T x$.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Control period of the robot and of the controller, seconds (10 Hz, paper VI-A).
pub const DT: f64 = 0.1;
/// Dimension of the state $[x, y, \theta, v, \omega]$.
pub const STATE_DIM: usize = 5;
/// Dimension of the input $[v^{cmd}, \omega^{cmd}]$.
pub const INPUT_DIM: usize = 2;
/// Number of actuator weights: $[\mathbf w^v; \mathbf w^\omega]$, two each.
pub const WEIGHT_DIM: usize = 4;

/// Robot state $[x, y, \theta, v, \omega]$ (m, m, rad, m/s, rad/s).
pub type State = SVector<f64, STATE_DIM>;
/// Robot input $[v^{cmd}, \omega^{cmd}]$ (m/s, rad/s).
pub type Input = SVector<f64, INPUT_DIM>;

/// Mean weights of the two first-order actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorWeights {
    /// $\mathbf w^v$: $\dot v \approx w^v_0 v^{cmd} + w^v_1 v$.
    pub v: Vector2<f64>,
    /// $\mathbf w^\omega$: $\dot\omega \approx w^\omega_0 \omega^{cmd} + w^\omega_1 \omega$.
    pub omega: Vector2<f64>,
}

impl ActuatorWeights {
    /// The weights stacked as $[\mathbf w^v; \mathbf w^\omega]$, the order of
    /// [`jacobian_weights`].
    pub fn stacked(&self) -> SVector<f64, WEIGHT_DIM> {
        SVector::<f64, WEIGHT_DIM>::new(self.v[0], self.v[1], self.omega[0], self.omega[1])
    }

    /// Inverse of [`ActuatorWeights::stacked`].
    pub fn from_stacked(w: &SVector<f64, WEIGHT_DIM>) -> Self {
        Self {
            v: Vector2::new(w[0], w[1]),
            omega: Vector2::new(w[2], w[3]),
        }
    }
}

/// Weights of a first-order lag $\dot y = (K u - y)/\tau$ with steady-state gain `gain` ($K$) and
/// time constant `tau` ($\tau$, seconds): $\mathbf w = [K/\tau, -1/\tau]$.
pub fn first_order_weights(gain: f64, tau: f64) -> Vector2<f64> {
    Vector2::new(gain / tau, -1.0 / tau)
}

/// One actuator's model as a learner hands it to the controller: the mean weights, their
/// covariance (the Student-t scale matrix $(b_N/a_N) V_N$ of eq. (13)), and the output noise
/// variance used as process noise $Q$ in eq. (21).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    /// Mean weights $\mathbf w$.
    pub w: Vector2<f64>,
    /// Weight covariance $\Sigma^{ww}$.
    pub w_cov: Matrix2<f64>,
    /// Output noise variance $\sigma^2$ of $y = \mathbf w^T x + \eta$ (units of $y^2$).
    pub noise_var: f64,
}

impl ActuatorModel {
    /// A model with no weight uncertainty.
    pub fn certain(w: Vector2<f64>, noise_var: f64) -> Self {
        Self {
            w,
            w_cov: Matrix2::zeros(),
            noise_var,
        }
    }

    /// True when every number is finite, the covariance is symmetric positive semi-definite
    /// (within round-off) and the noise variance is non-negative.
    pub fn is_valid(&self) -> bool {
        let finite = self
            .w
            .iter()
            .chain(self.w_cov.iter())
            .all(|v| v.is_finite())
            && self.noise_var.is_finite();
        let c = &self.w_cov;
        let sym = (c[(0, 1)] - c[(1, 0)]).abs() <= 1e-9 * (1.0 + c[(0, 1)].abs());
        let psd = c[(0, 0)] >= 0.0 && c[(1, 1)] >= 0.0 && c.determinant() >= -1e-12;
        finite && sym && psd && self.noise_var >= 0.0
    }
}

/// The model of both actuators for the upcoming horizon: what an `ActuatorLearner` gives the
/// controller at each control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    /// Translational actuator ($v$).
    pub v: ActuatorModel,
    /// Rotational actuator ($\omega$).
    pub omega: ActuatorModel,
}

impl RobotModel {
    /// The mean weights of both actuators.
    pub fn weights(&self) -> ActuatorWeights {
        ActuatorWeights {
            v: self.v.w,
            omega: self.omega.w,
        }
    }

    /// Block-diagonal weight covariance $\Sigma^{ww}$ in the stacked order of
    /// [`ActuatorWeights::stacked`] (eq. (22)).
    pub fn weight_cov(&self) -> SMatrix<f64, WEIGHT_DIM, WEIGHT_DIM> {
        let mut c = SMatrix::<f64, WEIGHT_DIM, WEIGHT_DIM>::zeros();
        c.fixed_view_mut::<2, 2>(0, 0).copy_from(&self.v.w_cov);
        c.fixed_view_mut::<2, 2>(2, 2).copy_from(&self.omega.w_cov);
        c
    }

    /// Process noise $Q = \mathrm{diag}(0, 0, 0, dt^2\sigma_v^2, dt^2\sigma_\omega^2)$ of one step:
    /// the actuator noise $\eta$ enters the rate, so the state sees it scaled by $dt$.
    pub fn process_noise(&self, dt: f64) -> SMatrix<f64, STATE_DIM, STATE_DIM> {
        let mut q = SMatrix::<f64, STATE_DIM, STATE_DIM>::zeros();
        q[(3, 3)] = dt * dt * self.v.noise_var;
        q[(4, 4)] = dt * dt * self.omega.noise_var;
        q
    }
}

/// One discrete step of eq. (31) without noise.
// `#[inline]` here and on the Jacobians: they are a few multiplications, called per stage in
// the controller's linearisation and the propagators, where inlining also lets the sine and
// cosine of one state be computed once for the step and its Jacobian.
#[inline]
pub fn step(s: &State, u: &Input, w: &ActuatorWeights, dt: f64) -> State {
    let (theta, v, omega) = (s[2], s[3], s[4]);
    let v_rate = w.v[0] * u[0] + w.v[1] * v;
    let omega_rate = w.omega[0] * u[1] + w.omega[1] * omega;
    State::new(
        s[0] + dt * v * theta.cos(),
        s[1] + dt * v * theta.sin(),
        theta + dt * omega,
        v + dt * v_rate,
        omega + dt * omega_rate,
    )
}

/// $A_s = \partial s_{k+1} / \partial s_k$ of [`step`].
#[inline]
pub fn jacobian_state(
    s: &State,
    _u: &Input,
    w: &ActuatorWeights,
    dt: f64,
) -> SMatrix<f64, STATE_DIM, STATE_DIM> {
    let (theta, v) = (s[2], s[3]);
    let (sin, cos) = theta.sin_cos();
    let mut a = SMatrix::<f64, STATE_DIM, STATE_DIM>::identity();
    a[(0, 2)] = -dt * v * sin;
    a[(0, 3)] = dt * cos;
    a[(1, 2)] = dt * v * cos;
    a[(1, 3)] = dt * sin;
    a[(2, 4)] = dt;
    a[(3, 3)] = 1.0 + dt * w.v[1];
    a[(4, 4)] = 1.0 + dt * w.omega[1];
    a
}

/// $B = \partial s_{k+1} / \partial u_k$ of [`step`].
#[inline]
pub fn jacobian_input(
    _s: &State,
    _u: &Input,
    w: &ActuatorWeights,
    dt: f64,
) -> SMatrix<f64, STATE_DIM, INPUT_DIM> {
    let mut b = SMatrix::<f64, STATE_DIM, INPUT_DIM>::zeros();
    b[(3, 0)] = dt * w.v[0];
    b[(4, 1)] = dt * w.omega[0];
    b
}

/// $A_w = \partial s_{k+1} / \partial [\mathbf w^v; \mathbf w^\omega]$ of [`step`] (eq. (21)).
#[inline]
pub fn jacobian_weights(
    s: &State,
    u: &Input,
    _w: &ActuatorWeights,
    dt: f64,
) -> SMatrix<f64, STATE_DIM, WEIGHT_DIM> {
    let mut a = SMatrix::<f64, STATE_DIM, WEIGHT_DIM>::zeros();
    a[(3, 0)] = dt * u[0];
    a[(3, 1)] = dt * s[3];
    a[(4, 2)] = dt * u[1];
    a[(4, 3)] = dt * s[4];
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> (State, Input, ActuatorWeights) {
        (
            State::new(1.0, -2.0, 0.7, 1.3, -0.4),
            Input::new(1.8, 0.6),
            ActuatorWeights {
                v: first_order_weights(0.95, 0.6),
                omega: first_order_weights(0.8, 0.4),
            },
        )
    }

    /// Central finite differences agree with the analytic Jacobians to 1e-7.
    #[test]
    fn jacobians_match_finite_differences() {
        let (s, u, w) = sample();
        let h = 1e-6;
        let a = jacobian_state(&s, &u, &w, DT);
        for j in 0..STATE_DIM {
            let (mut p, mut m) = (s, s);
            p[j] += h;
            m[j] -= h;
            let col = (step(&p, &u, &w, DT) - step(&m, &u, &w, DT)) / (2.0 * h);
            assert!((col - a.column(j)).norm() < 1e-7, "state column {j}");
        }
        let b = jacobian_input(&s, &u, &w, DT);
        for j in 0..INPUT_DIM {
            let (mut p, mut m) = (u, u);
            p[j] += h;
            m[j] -= h;
            let col = (step(&s, &p, &w, DT) - step(&s, &m, &w, DT)) / (2.0 * h);
            assert!((col - b.column(j)).norm() < 1e-7, "input column {j}");
        }
        let aw = jacobian_weights(&s, &u, &w, DT);
        for j in 0..WEIGHT_DIM {
            let (mut p, mut m) = (w.stacked(), w.stacked());
            p[j] += h;
            m[j] -= h;
            let fp = step(&s, &u, &ActuatorWeights::from_stacked(&p), DT);
            let fm = step(&s, &u, &ActuatorWeights::from_stacked(&m), DT);
            assert!(
                ((fp - fm) / (2.0 * h) - aw.column(j)).norm() < 1e-7,
                "weight column {j}"
            );
        }
    }

    /// A first-order lag driven by a constant command settles at gain × command.
    #[test]
    fn first_order_lag_settles_at_gain() {
        let w = ActuatorWeights {
            v: first_order_weights(0.9, 0.5),
            omega: first_order_weights(0.5, 0.3),
        };
        let u = Input::new(2.0, 1.0);
        let mut s = State::zeros();
        for _ in 0..300 {
            s = step(&s, &u, &w, DT);
        }
        assert!((s[3] - 1.8).abs() < 1e-9);
        assert!((s[4] - 0.5).abs() < 1e-9);
    }
}
