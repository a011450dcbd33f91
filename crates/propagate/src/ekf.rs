//! Extended Kalman filter prediction over the horizon, eqs. (20)-(22), on the stacked state
//! $[s; \mathbf w]$.
//!
//! The weights $\mathbf w \sim \mathcal N(\bar{\mathbf w}, \Sigma^{ww})$ are one draw held
//! constant over the horizon, so the stacked state evolves as
//! $[s_{k+1}; \mathbf w] = [f(s_k, u_k, \mathbf w); \mathbf w]$ with Jacobian
//! $F_k = \begin{bmatrix} A_s & A_w \\ 0 & I \end{bmatrix}$ and covariance
//! $P_k = \begin{bmatrix} \Sigma^{ss}_k & \Sigma^{sw}_k \\ \Sigma^{ws}_k & \Sigma^{ww}\end{bmatrix}$.
//! The exact linearised update $P_{k+1} = F_k P_k F_k^T + \mathrm{diag}(Q_k, 0)$ is
//!
//! $$
//! \Sigma^{ss}_{k+1} = A_s\Sigma^{ss}_kA_s^T + A_s\Sigma^{sw}_kA_w^T + A_w\Sigma^{ws}_kA_s^T +
//!   A_w\Sigma^{ww}A_w^T + Q_k,\qquad
//! \Sigma^{sw}_{k+1} = A_s\Sigma^{sw}_k + A_w\Sigma^{ww}.
//! $$
//!
//! Eq. (22) of the paper writes $P_k$ with a zero off-diagonal block. That is its value at the
//! first step only ($\Sigma^{sw}_0 = 0$: the initial state estimate is independent of the
//! learned weights); from then on the state depends on the very weights used at the next
//! step, and dropping $\Sigma^{sw}$ every step treats the weights as redrawn each step, which
//! underestimates the variance that weight error builds up (it grows like $k^2$, not $k$).
//! [`Ekf::new`] carries the cross-covariance; [`Ekf::without_cross_covariance`] is the literal
//! reading of (22), kept as an ablation.
//!
//! With the ancillary feedback (32), $A_s$ is the closed-loop Jacobian
//! ([`crate::closed_loop_jacobian_state`]); the feedback error is zero at the mean, so the
//! mean (20) is propagated open loop and $A_w$ is unchanged.

use fastslow_dynamics::{STATE_DIM, WEIGHT_DIM, jacobian_weights, step};
use nalgebra::SMatrix;

use crate::error::PropagateError;
use crate::linalg::symmetrize;
use crate::propagator::{
    Matrix5, PropagationInput, Propagator, Trajectory, check, closed_loop_jacobian_state, error_std,
};

/// EKF prediction (20)-(22) with the cross-covariance between state and weights carried over
/// the horizon. Stateless apart from that choice; cost $O(N)$ small fixed-size products, no
/// allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ekf {
    carry_cross_covariance: bool,
}

impl Ekf {
    /// The exact stacked propagation (the default).
    pub fn new() -> Self {
        Self {
            carry_cross_covariance: true,
        }
    }

    /// Ablation: reset $\Sigma^{sw}$ to zero before every step, the literal reading of (22).
    /// Underestimates the effect of weight uncertainty; do not use it for tightening.
    pub fn without_cross_covariance() -> Self {
        Self {
            carry_cross_covariance: false,
        }
    }

    /// Whether $\Sigma^{sw}$ is carried across steps.
    pub fn carries_cross_covariance(&self) -> bool {
        self.carry_cross_covariance
    }
}

impl Default for Ekf {
    fn default() -> Self {
        Self::new()
    }
}

impl Propagator for Ekf {
    fn name(&self) -> &'static str {
        if self.carry_cross_covariance {
            "ekf"
        } else {
            "ekf-no-cross"
        }
    }

    fn propagate(
        &mut self,
        input: &PropagationInput<'_>,
        out: &mut Trajectory,
    ) -> Result<(), PropagateError> {
        check(input, out)?;
        let dt = input.dt;
        let fb = &input.feedback;
        let w = input.model.weights();
        let sww = input.model.weight_cov();
        let q = input.model.process_noise(dt);

        let mut mean = input.mean;
        let mut sss: Matrix5 = input.cov;
        let mut ssw = SMatrix::<f64, STATE_DIM, WEIGHT_DIM>::zeros();
        out.set(0, mean, sss, error_std(&sss))?;

        for (k, u) in input.commands.iter().enumerate() {
            let a = closed_loop_jacobian_state(&mean, u, &w, fb, dt);
            let aw = jacobian_weights(&mean, u, &w, dt);
            if !self.carry_cross_covariance {
                ssw.fill(0.0);
            }
            let aw_sww = aw * sww;
            let cross = a * ssw * aw.transpose();
            let mut next =
                a * sss * a.transpose() + cross + cross.transpose() + aw_sww * aw.transpose() + q;
            symmetrize(&mut next);
            ssw = a * ssw + aw_sww;
            sss = next;
            mean = step(&mean, u, &w, dt);
            out.set(k + 1, mean, sss, error_std(&sss))?;
        }
        Ok(())
    }
}
