//! Extended Kalman filter prediction over the horizon, eqs. (20)-(22), on the stacked state
//! $[s; \mathbf w]$.
//!
//! The weights $\mathbf w \sim \mathcal N(\bar{\mathbf w}, \Sigma^{ww})$ are one draw held
//! constant over the horizon, so the stacked state evolves as
//! $[s_{k+1}; \mathbf w] = [f(s_k, u_k, \mathbf w); \mathbf w]$ with Jacobian
//! $F_k = \begin{bmatrix} A_s & A_w \\\\ 0 & I \end{bmatrix}$ and covariance
//! $P_k = \begin{bmatrix} \Sigma^{ss}\_k & \Sigma^{sw}\_k \\\\ \Sigma^{ws}\_k & \Sigma^{ww}\end{bmatrix}$.
//! The exact linearised update $P_{k+1} = F_k P_k F_k^T + \mathrm{diag}(Q_k, 0)$ is
//!
//! $$
//! \Sigma^{ss}\_{k+1} = A_s\Sigma^{ss}\_kA_s^T + A_s\Sigma^{sw}\_kA_w^T + A_w\Sigma^{ws}\_kA_s^T +
//!   A_w\Sigma^{ww}A_w^T + Q_k,\qquad
//! \Sigma^{sw}\_{k+1} = A_s\Sigma^{sw}\_k + A_w\Sigma^{ww}.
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
//!
//! **Per-stage models** ([`PropagationInput::stage_models`]): the stacked state is
//! $[s; \boldsymbol\xi]$ with the standard-normal draw $\boldsymbol\xi$ of
//! $\mathbf w_k = \bar{\mathbf w}\_k + L_k\boldsymbol\xi$ (constant over the horizon,
//! $\Sigma^{\xi\xi} = I$), so the same step holds with $A_w$ replaced by $A_{w,k}L_k$ and
//! $\Sigma^{sw}$ by $\Sigma^{s\xi}$; with all stages equal it is the single-model
//! propagation up to round-off ($\Sigma^{s\xi} = \Sigma^{sw}L^{-T}$).

use fastslow_dynamics::{STATE_DIM, WEIGHT_DIM, jacobian_weights, step};
use nalgebra::SMatrix;

use crate::error::PropagateError;
use crate::linalg::symmetrize;
use crate::propagator::{
    Matrix5, PropagationInput, Propagator, Trajectory, check, closed_loop_jacobian_state,
    error_std, weight_sqrt,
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

/// The non-identity entries of the closed-loop $A_s$ (eq. (31) with (32)): the unicycle's
/// Jacobian is the identity plus eight entries, so products with it are row operations.
/// Reading them out of the dense Jacobian keeps one source of truth (the dynamics crate);
/// `sparse_structure_matches_dense_jacobian` checks no other entry is non-trivial.
struct SparseA {
    a02: f64,
    a03: f64,
    a12: f64,
    a13: f64,
    a24: f64,
    a33: f64,
    a42: f64,
    a44: f64,
}

impl SparseA {
    fn from_dense(a: &Matrix5) -> Self {
        Self {
            a02: a[(0, 2)],
            a03: a[(0, 3)],
            a12: a[(1, 2)],
            a13: a[(1, 3)],
            a24: a[(2, 4)],
            a33: a[(3, 3)],
            a42: a[(4, 2)],
            a44: a[(4, 4)],
        }
    }

    /// $A_s M$.
    #[inline]
    fn left<const C: usize>(&self, m: &SMatrix<f64, STATE_DIM, C>) -> SMatrix<f64, STATE_DIM, C> {
        let mut r = SMatrix::<f64, STATE_DIM, C>::zeros();
        for c in 0..C {
            let (m0, m1, m2, m3, m4) = (m[(0, c)], m[(1, c)], m[(2, c)], m[(3, c)], m[(4, c)]);
            r[(0, c)] = m0 + self.a02 * m2 + self.a03 * m3;
            r[(1, c)] = m1 + self.a12 * m2 + self.a13 * m3;
            r[(2, c)] = m2 + self.a24 * m4;
            r[(3, c)] = self.a33 * m3;
            r[(4, c)] = self.a42 * m2 + self.a44 * m4;
        }
        r
    }
}

/// The four non-zero entries of $A_w$: row $v$ holds $dt\\,[v^{cmd}, v]$, row $\omega$ holds
/// $dt\\,[\omega^{cmd}, \omega]$.
struct SparseAw {
    b30: f64,
    b31: f64,
    b42: f64,
    b43: f64,
}

impl SparseAw {
    fn from_dense(a: &SMatrix<f64, STATE_DIM, WEIGHT_DIM>) -> Self {
        Self {
            b30: a[(3, 0)],
            b31: a[(3, 1)],
            b42: a[(4, 2)],
            b43: a[(4, 3)],
        }
    }

    /// $A_w X$.
    #[inline]
    fn left<const C: usize>(&self, x: &SMatrix<f64, WEIGHT_DIM, C>) -> SMatrix<f64, STATE_DIM, C> {
        let mut r = SMatrix::<f64, STATE_DIM, C>::zeros();
        for c in 0..C {
            r[(3, c)] = self.b30 * x[(0, c)] + self.b31 * x[(1, c)];
            r[(4, c)] = self.b42 * x[(2, c)] + self.b43 * x[(3, c)];
        }
        r
    }
}

/// One exact stacked covariance step with the sparse Jacobians:
/// with $G = [A_s, A_w]$, $M_1 = G P_{:,s} = A_s\Sigma^{ss} + A_w\Sigma^{ws}$ and
/// $M_2 = G P_{:,w} = A_s\Sigma^{sw} + A_w\Sigma^{ww}$ (the new $\Sigma^{sw}$), the new
/// $\Sigma^{ss} = G P G^T + Q = M_1A_s^T + M_2A_w^T = A_sM_1^T + A_wM_2^T$ (symmetric).
fn covariance_step(
    a: &SparseA,
    aw: &SparseAw,
    sss: &Matrix5,
    ssw: &SMatrix<f64, STATE_DIM, WEIGHT_DIM>,
    sww: &SMatrix<f64, WEIGHT_DIM, WEIGHT_DIM>,
    q: &Matrix5,
) -> (Matrix5, SMatrix<f64, STATE_DIM, WEIGHT_DIM>) {
    let m1 = a.left(sss) + aw.left(&ssw.transpose());
    let m2 = a.left(ssw) + aw.left(sww);
    let mut next = a.left(&m1.transpose()) + aw.left(&m2.transpose()) + q;
    symmetrize(&mut next);
    (next, m2)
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
        if let Some(models) = input.stage_models {
            return self.propagate_stages(input, models, out);
        }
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
            let a = SparseA::from_dense(&closed_loop_jacobian_state(&mean, u, &w, fb, dt));
            let aw = SparseAw::from_dense(&jacobian_weights(&mean, u, &w, dt));
            if !self.carry_cross_covariance {
                ssw.fill(0.0);
            }
            (sss, ssw) = covariance_step(&a, &aw, &sss, &ssw, &sww, &q);
            mean = step(&mean, u, &w, dt);
            out.set(k + 1, mean, sss, error_std(&sss))?;
        }
        Ok(())
    }
}

impl Ekf {
    /// [`Propagator::propagate`] with one model per step, on $[s; \boldsymbol\xi]$ (module
    /// docs). `input` is checked.
    fn propagate_stages(
        &self,
        input: &PropagationInput<'_>,
        models: &[fastslow_dynamics::RobotModel],
        out: &mut Trajectory,
    ) -> Result<(), PropagateError> {
        let dt = input.dt;
        let fb = &input.feedback;
        let identity = SMatrix::<f64, WEIGHT_DIM, WEIGHT_DIM>::identity();
        let mut mean = input.mean;
        let mut sss: Matrix5 = input.cov;
        let mut ssx = SMatrix::<f64, STATE_DIM, WEIGHT_DIM>::zeros();
        out.set(0, mean, sss, error_std(&sss))?;
        for (k, (u, m)) in input.commands.iter().zip(models).enumerate() {
            let w = m.weights();
            let l = weight_sqrt(m, k)?;
            let q = m.process_noise(dt);
            let a = SparseA::from_dense(&closed_loop_jacobian_state(&mean, u, &w, fb, dt));
            // A_w L keeps A_w's four entries: L is block-diagonal per actuator.
            let awl = SparseAw::from_dense(&(jacobian_weights(&mean, u, &w, dt) * l));
            if !self.carry_cross_covariance {
                ssx.fill(0.0);
            }
            (sss, ssx) = covariance_step(&a, &awl, &sss, &ssx, &identity, &q);
            mean = step(&mean, u, &w, dt);
            out.set(k + 1, mean, sss, error_std(&sss))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::propagator::Feedback;
    use fastslow_dynamics::{ActuatorWeights, Input, State, first_order_weights};

    fn sample() -> (State, Input, ActuatorWeights, Feedback) {
        (
            State::new(0.3, -0.7, 1.1, 1.4, -0.35),
            Input::new(1.7, 0.45),
            ActuatorWeights {
                v: first_order_weights(0.95, 0.6),
                omega: first_order_weights(0.8, 0.35),
            },
            Feedback {
                k_v: -5.0,
                k_theta: -4.0,
            },
        )
    }

    /// The sparse operators reproduce the dense Jacobians: no entry outside the eight (and
    /// four) read is different from the identity (zero).
    #[test]
    fn sparse_structure_matches_dense_jacobian() {
        let (s, u, w, fb) = sample();
        let a = closed_loop_jacobian_state(&s, &u, &w, &fb, 0.1);
        let aw = jacobian_weights(&s, &u, &w, 0.1);
        let eye = Matrix5::identity();
        let w_eye = SMatrix::<f64, WEIGHT_DIM, WEIGHT_DIM>::identity();
        assert_eq!(SparseA::from_dense(&a).left(&eye), a);
        assert_eq!(SparseAw::from_dense(&aw).left(&w_eye), aw);
    }

    /// The sparse step equals the dense stacked formula $F P F^T + \mathrm{diag}(Q, 0)$ on a
    /// full random-looking $9\times9$ covariance.
    #[test]
    fn sparse_step_equals_dense_stacked_update() {
        let (s, u, w, fb) = sample();
        let a = closed_loop_jacobian_state(&s, &u, &w, &fb, 0.1);
        let aw = jacobian_weights(&s, &u, &w, 0.1);
        let b = SMatrix::<f64, 9, 9>::from_fn(|i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.4);
        let p = b * b.transpose();
        let mut f = SMatrix::<f64, 9, 9>::identity();
        f.fixed_view_mut::<5, 5>(0, 0).copy_from(&a);
        f.fixed_view_mut::<5, 4>(0, 5).copy_from(&aw);
        let mut qq = SMatrix::<f64, 9, 9>::zeros();
        qq[(3, 3)] = 0.01;
        qq[(4, 4)] = 0.02;
        let dense = f * p * f.transpose() + qq;
        let q: Matrix5 = qq.fixed_view::<5, 5>(0, 0).into_owned();
        let (sss, ssw) = covariance_step(
            &SparseA::from_dense(&a),
            &SparseAw::from_dense(&aw),
            &p.fixed_view::<5, 5>(0, 0).into_owned(),
            &p.fixed_view::<5, 4>(0, 5).into_owned(),
            &p.fixed_view::<4, 4>(5, 5).into_owned(),
            &q,
        );
        assert!((sss - dense.fixed_view::<5, 5>(0, 0)).amax() < 1e-13);
        assert!((ssw - dense.fixed_view::<5, 4>(0, 5)).amax() < 1e-13);
    }
}
