//! Sigma-point (unscented) propagation on the stacked state $z = [s; \mathbf w]$ of dimension
//! $n = 9$ (5 states, 4 actuator weights).
//!
//! At every step the joint Gaussian $\mathcal N(\bar z_k, P_k)$, with $P_k$ holding the
//! cross-covariance $\Sigma^{sw}\_k$ exactly as in the EKF, is represented by $2n+1 = 19$
//! points $\chi_0 = \bar z_k$, $\chi_{\pm i} = \bar z_k \pm \sqrt{n+\lambda}\\,L_i$ ($L L^T = P_k$,
//! a semi-definite Cholesky factor so singular covariances are fine). Each point is moved by
//! the closed-loop step ([`crate::closed_loop_step`]) whose feedback reference is the
//! propagated mean $\bar s_k$; the weights part of each point is unchanged. The new mean,
//! $\Sigma^{ss}\_{k+1}$ and $\Sigma^{sw}\_{k+1}$ are the weighted moments of the moved points.
//!
//! **Actuator noise** $\eta$ enters the rate additively and independently of $z$, so the
//! state sees $f(z) + [0,0,0,dt\\,\eta^v, dt\\,\eta^\omega]$ whose covariance is exactly
//! $\mathrm{Cov}(f(z)) + Q_k$: $Q_k$ is added after the transform instead of augmenting $z$
//! with the two noise terms (same result, 19 instead of 23 points).
//!
//! **Weights** (scaled unscented transform, Wan & van der Merwe):
//! $\lambda = \alpha^2(n+\kappa) - n$, $W^m_0 = \lambda/(n+\lambda)$,
//! $W^c_0 = W^m_0 + 1 - \alpha^2 + \beta$, $W^m_i = W^c_i = 1/(2(n+\lambda))$, spread
//! $\sqrt{n+\lambda}$ standard deviations.
//!
//! The default ([`SigmaPointParams::FOURTH_MOMENT`]: $\alpha = 1/\sqrt3$, $\beta = 2$,
//! $\kappa = 0$) gives $n + \lambda = 3$: the points sit at $\pm\sqrt3$ standard deviations, which
//! matches the fourth moment of a Gaussian along every axis (Julier's $n + \kappa = 3$ rule).
//! Then $W^m_0 = -2$, but every **covariance** weight is positive ($W^c_0 = 2/3$, $W_i = 1/6$),
//! so the propagated covariance is a positive combination of outer products and stays PSD.
//! The alternative with all weights non-negative ([`SigmaPointParams::POSITIVE`]: $\alpha = 1$,
//! $\kappa = 0$, $W^m_0 = 0$, $W_i = 1/18$) spreads the points to $\pm3$ standard deviations; on
//! the unicycle with a 0.5 rad heading standard deviation its position covariance is about
//! 30 % off a Monte Carlo reference against 12 % for the default (test
//! `unicycle_agreement`), because $\cos$ and $\sin$ sampled three standard deviations out
//! misrepresent the heading spread. For small uncertainty both agree with the EKF.
//!
//! **Per-stage models** ([`PropagationInput::stage_models`]): the weights part of $z$ is the
//! standard-normal draw $\boldsymbol\xi$ (mean 0, covariance $I$) and a point's weights at step
//! $k$ are $\bar{\mathbf w}\_k + L_k\boldsymbol\xi_i$ (see
//! [Per-stage models](crate::PropagationInput#per-stage-models)); $Q_k$ is the stage's.

use fastslow_dynamics::{ActuatorWeights, STATE_DIM, State, WEIGHT_DIM};
use nalgebra::{SMatrix, SVector};

use crate::error::PropagateError;
use crate::linalg::{psd_cholesky, symmetrize};
use crate::propagator::{
    Matrix5, PropagationInput, Propagator, Trajectory, check, closed_loop_step, error_std,
    weight_sqrt,
};

/// Dimension of the stacked state $[s; \mathbf w]$.
pub const STACKED_DIM: usize = STATE_DIM + WEIGHT_DIM;
/// Number of sigma points, $2n + 1$.
pub const SIGMA_POINTS: usize = 2 * STACKED_DIM + 1;

type Stacked = SVector<f64, STACKED_DIM>;
type StackedCov = SMatrix<f64, STACKED_DIM, STACKED_DIM>;

/// Parameters of the scaled unscented transform (see the [module docs](self) for the weights).
///
/// | name | default | purpose | range |
/// |---|---|---|---|
/// | `alpha` | $1/\sqrt3$ | spread of the points, $\sqrt{\alpha^2(n+\kappa)}$ standard deviations | $> 0$ |
/// | `beta` | 2 | prior-distribution correction of the centre covariance weight (2 is optimal for Gaussians) | finite; keep $W^c_0 \ge 0$ |
/// | `kappa` | 0 | secondary scaling | $n + \kappa > 0$ |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SigmaPointParams {
    /// $\alpha$.
    pub alpha: f64,
    /// $\beta$.
    pub beta: f64,
    /// $\kappa$.
    pub kappa: f64,
}

impl SigmaPointParams {
    /// Points at $\pm\sqrt3$ standard deviations ($\alpha = 1/\sqrt3$, $\beta = 2$, $\kappa = 0$):
    /// the default. Covariance weights $2/3$ and $1/6$, centre mean weight $-2$.
    pub const FOURTH_MOMENT: Self = Self {
        alpha: 0.577_350_269_189_625_8,
        beta: 2.0,
        kappa: 0.0,
    };
    /// Every weight non-negative ($\alpha = 1$, $\beta = 2$, $\kappa = 0$): points at $\pm3$
    /// standard deviations, mean weights $0$ and $1/18$, centre covariance weight $2$.
    pub const POSITIVE: Self = Self {
        alpha: 1.0,
        beta: 2.0,
        kappa: 0.0,
    };
}

impl Default for SigmaPointParams {
    /// [`SigmaPointParams::FOURTH_MOMENT`].
    fn default() -> Self {
        Self::FOURTH_MOMENT
    }
}

/// Unscented propagation of the stacked state. Holds only its weights; no allocation per call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SigmaPoint {
    params: SigmaPointParams,
    /// $\sqrt{n+\lambda}$.
    spread: f64,
    wm0: f64,
    wc0: f64,
    wi: f64,
}

impl SigmaPoint {
    /// A sigma-point propagator with the given parameters.
    ///
    /// # Errors
    /// [`PropagateError::InvalidSigmaPointParams`] if a parameter is not finite, $\alpha \le 0$
    /// or $n + \kappa \le 0$ (then $n + \lambda \le 0$ and the points are undefined).
    pub fn new(params: SigmaPointParams) -> Result<Self, PropagateError> {
        let SigmaPointParams { alpha, beta, kappa } = params;
        if !(alpha.is_finite() && beta.is_finite() && kappa.is_finite()) {
            return Err(PropagateError::InvalidSigmaPointParams(
                "alpha, beta and kappa must be finite",
            ));
        }
        if alpha <= 0.0 {
            return Err(PropagateError::InvalidSigmaPointParams("alpha must be > 0"));
        }
        let n = STACKED_DIM as f64;
        if n + kappa <= 0.0 {
            return Err(PropagateError::InvalidSigmaPointParams(
                "n + kappa must be > 0 (n = 9)",
            ));
        }
        let lambda = alpha * alpha * (n + kappa) - n;
        let c = n + lambda;
        let wm0 = lambda / c;
        Ok(Self {
            params,
            spread: c.sqrt(),
            wm0,
            wc0: wm0 + 1.0 - alpha * alpha + beta,
            wi: 0.5 / c,
        })
    }

    /// The parameters.
    pub fn params(&self) -> SigmaPointParams {
        self.params
    }

    /// The weights $(W^m_0, W^c_0, W_i)$.
    pub fn weights(&self) -> (f64, f64, f64) {
        (self.wm0, self.wc0, self.wi)
    }
}

impl Default for SigmaPoint {
    /// [`SigmaPointParams::default`].
    fn default() -> Self {
        Self::new(SigmaPointParams::default()).expect("default parameters are valid")
    }
}

impl Propagator for SigmaPoint {
    fn name(&self) -> &'static str {
        "sigma-point"
    }

    fn propagate(
        &mut self,
        input: &PropagationInput<'_>,
        out: &mut Trajectory,
    ) -> Result<(), PropagateError> {
        check(input, out)?;
        let dt = input.dt;
        let fb = &input.feedback;
        let mut q = input.model.process_noise(dt);
        let per_stage = input.stage_models.is_some();

        let mut z = Stacked::zeros();
        z.fixed_rows_mut::<STATE_DIM>(0).copy_from(&input.mean);
        let mut p = StackedCov::zeros();
        p.fixed_view_mut::<STATE_DIM, STATE_DIM>(0, 0)
            .copy_from(&input.cov);
        if per_stage {
            // The weights part is the standard-normal draw ξ: mean 0 (already), covariance I.
            p.fixed_view_mut::<WEIGHT_DIM, WEIGHT_DIM>(STATE_DIM, STATE_DIM)
                .fill_with_identity();
        } else {
            z.fixed_rows_mut::<WEIGHT_DIM>(STATE_DIM)
                .copy_from(&input.model.weights().stacked());
            p.fixed_view_mut::<WEIGHT_DIM, WEIGHT_DIM>(STATE_DIM, STATE_DIM)
                .copy_from(&input.model.weight_cov());
        }
        out.set(0, input.mean, input.cov, error_std(&input.cov))?;

        let mut moved = [State::zeros(); SIGMA_POINTS];
        for (k, u) in input.commands.iter().enumerate() {
            // Per stage: the point's ξ becomes the stage's weights w̄_k + L_k ξ.
            let stage = match input.stage_models {
                Some(models) => {
                    let m = &models[k];
                    q = m.process_noise(dt);
                    Some((m.weights().stacked(), weight_sqrt(m, k)?))
                }
                None => None,
            };
            let l = psd_cholesky(&p)
                .map_err(|_| PropagateError::LostPositiveDefiniteness { step: k })?;
            let mean_s: State = z.fixed_rows::<STATE_DIM>(0).into_owned();
            let point = |i: usize| -> Stacked {
                if i == 0 {
                    z
                } else if i <= STACKED_DIM {
                    z + self.spread * l.column(i - 1)
                } else {
                    z - self.spread * l.column(i - 1 - STACKED_DIM)
                }
            };
            let mut new_mean = State::zeros();
            for (i, m) in moved.iter_mut().enumerate() {
                let chi = point(i);
                let s: State = chi.fixed_rows::<STATE_DIM>(0).into_owned();
                let chi_w = chi.fixed_rows::<WEIGHT_DIM>(STATE_DIM).into_owned();
                let wi = match &stage {
                    Some((w_mean, l)) => ActuatorWeights::from_stacked(&(w_mean + l * chi_w)),
                    None => ActuatorWeights::from_stacked(&chi_w),
                };
                *m = closed_loop_step(&s, u, &wi, &mean_s, fb, dt);
                new_mean += if i == 0 { self.wm0 } else { self.wi } * *m;
            }
            let mut sss: Matrix5 = q;
            let mut ssw = SMatrix::<f64, STATE_DIM, WEIGHT_DIM>::zeros();
            for (i, m) in moved.iter().enumerate() {
                let d = m - new_mean;
                let wc = if i == 0 { self.wc0 } else { self.wi };
                sss += wc * d * d.transpose();
                if i > 0 {
                    // The weights part of the point minus the weights mean: ±spread·L_i.
                    let col = if i <= STACKED_DIM {
                        i - 1
                    } else {
                        i - 1 - STACKED_DIM
                    };
                    let sign = if i <= STACKED_DIM { 1.0 } else { -1.0 };
                    let dw = (sign * self.spread) * l.fixed_view::<WEIGHT_DIM, 1>(STATE_DIM, col);
                    ssw += wc * d * dw.transpose();
                }
            }
            symmetrize(&mut sss);
            z.fixed_rows_mut::<STATE_DIM>(0).copy_from(&new_mean);
            p.fixed_view_mut::<STATE_DIM, STATE_DIM>(0, 0)
                .copy_from(&sss);
            p.fixed_view_mut::<STATE_DIM, WEIGHT_DIM>(0, STATE_DIM)
                .copy_from(&ssw);
            p.fixed_view_mut::<WEIGHT_DIM, STATE_DIM>(STATE_DIM, 0)
                .copy_from(&ssw.transpose());
            out.set(k + 1, new_mean, sss, error_std(&sss))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_and_covariance_weights_are_positive() {
        let n2 = 2.0 * STACKED_DIM as f64;
        let (wm0, wc0, wi) = SigmaPoint::default().weights();
        assert!((wm0 + 2.0).abs() < 1e-12 && (wc0 - 2.0 / 3.0).abs() < 1e-12);
        assert!((wi - 1.0 / 6.0).abs() < 1e-12);
        assert!((wm0 + n2 * wi - 1.0).abs() < 1e-12);
        let (wm0, wc0, wi) = SigmaPoint::new(SigmaPointParams::POSITIVE)
            .unwrap()
            .weights();
        assert!(wm0 >= 0.0 && wc0 >= 0.0 && wi > 0.0);
        assert!((wm0 + n2 * wi - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_params_are_errors() {
        for params in [
            SigmaPointParams {
                alpha: 0.0,
                ..Default::default()
            },
            SigmaPointParams {
                kappa: -9.0,
                ..Default::default()
            },
            SigmaPointParams {
                beta: f64::NAN,
                ..Default::default()
            },
        ] {
            assert!(matches!(
                SigmaPoint::new(params),
                Err(PropagateError::InvalidSigmaPointParams(_))
            ));
        }
    }
}
