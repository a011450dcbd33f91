//! The [`Propagator`] trait and the types it shares with its implementations: the input
//! ([`PropagationInput`]), the ancillary feedback ([`Feedback`], eq. (32)) and the preallocated
//! output ([`Trajectory`]).

use fastslow_dynamics::{
    ActuatorWeights, DT, Input, RobotModel, STATE_DIM, State, WEIGHT_DIM, jacobian_state, step,
};
use nalgebra::{SMatrix, Vector2};

use crate::error::PropagateError;
use crate::linalg::psd_cholesky;

/// The weights' $4\times4$ block-diagonal covariance.
pub type WeightCov = SMatrix<f64, WEIGHT_DIM, WEIGHT_DIM>;

/// A $5\times5$ state covariance.
pub type Matrix5 = SMatrix<f64, STATE_DIM, STATE_DIM>;

/// Ancillary state feedback of the tube MPC, eq. (32).
///
/// The command applied to the robot at step $k$ is the feed-forward command plus a correction
/// on the deviation from the predicted **mean** trajectory $\bar s_k$:
///
/// $$ v^{cmd}\_k + K_v (v_k - \bar v_k), \qquad \omega^{cmd}\_k + K_\theta(\theta_k - \bar\theta_k). $$
///
/// The paper uses $K_v = K_\theta = -5$ ([`Feedback::PAPER`]). With first-order actuators the
/// closed-loop speed pole is $1 + dt\\,(w^v_1 + w^v_0 K_v)$: negative gains pull the state
/// towards the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feedback {
    /// $K_v$: gain on the speed error, (m/s of command) per (m/s of error).
    pub k_v: f64,
    /// $K_\theta$: gain on the heading error, (rad/s of command) per rad of error.
    pub k_theta: f64,
}

impl Feedback {
    /// No ancillary feedback: open-loop propagation, eqs. (20)-(22) as written.
    pub const NONE: Self = Self {
        k_v: 0.0,
        k_theta: 0.0,
    };
    /// The paper's gains, $K_v = K_\theta = -5$ (VI-A).
    pub const PAPER: Self = Self {
        k_v: -5.0,
        k_theta: -5.0,
    };

    /// The correction $[K_v (v - \bar v),\\; K_\theta(\theta - \bar\theta)]$ added to the
    /// commands for state `s` when the predicted mean is `mean`.
    #[inline]
    pub fn correction(&self, s: &State, mean: &State) -> Input {
        Input::new(self.k_v * (s[3] - mean[3]), self.k_theta * (s[2] - mean[2]))
    }
}

impl Default for Feedback {
    /// [`Feedback::NONE`].
    fn default() -> Self {
        Self::NONE
    }
}

/// Everything a propagation needs. Borrowing the command slice keeps a call allocation-free.
///
/// # Per-stage models
/// With [`PropagationInput::stage_models`], step $k$ uses its own model: mean weights
/// $\bar{\mathbf w}\_k$, weight covariance $\Sigma^{ww}\_k$ and noise variance. The weights
/// of the steps are then **one draw, fully correlated along the horizon**:
/// $\mathbf w_k = \bar{\mathbf w}\_k + L_k\boldsymbol\xi$ with $L_k L_k^T = \Sigma^{ww}\_k$
/// (lower Cholesky factor, block-diagonal per actuator) and one standard-normal
/// $\boldsymbol\xi \in \mathbb R^4$ per horizon. Why: the models of neighbouring stages share
/// their prior (the fast model) and most of their data, so their errors are nearly the same
/// error; this coupling is the one that reduces exactly to the single model when all stages
/// are equal (the draw constant over the horizon), and it keeps the state–weight
/// cross-covariance meaningful across stages (the EKF carries $\Sigma^{s\xi}$ instead of
/// $\Sigma^{sw}$). Redrawing the weights at every stage (independent stages) would be the
/// `ekf-no-cross` reading, which underestimates the variance (see [`crate::ekf`]).
#[derive(Debug, Clone, Copy)]
pub struct PropagationInput<'a> {
    /// Mean $\bar s_0$ of the initial state.
    pub mean: State,
    /// Covariance $\Sigma^{ss}_0$ of the initial state (symmetric PSD; may be singular).
    pub cov: Matrix5,
    /// Actuator models for the horizon: mean weights, weight covariance $\Sigma^{ww}$ and noise
    /// variance (the weights are one draw, constant over the horizon). With
    /// [`PropagationInput::stage_models`] set, this is not used by the propagation (set it to
    /// the first stage's model).
    pub model: RobotModel,
    /// One model per step $k = 0..N-1$ instead of `model` (`None`: `model` for every step), e.g.
    /// a long-term model per horizon stage. See [Per-stage models](#per-stage-models).
    pub stage_models: Option<&'a [RobotModel]>,
    /// Feed-forward commands $u_0, \dots, u_{N-1}$.
    pub commands: &'a [Input],
    /// Ancillary feedback around the predicted mean, eq. (32).
    pub feedback: Feedback,
    /// Step length, seconds.
    pub dt: f64,
}

impl<'a> PropagationInput<'a> {
    /// An input without feedback and with the robot's control period [`DT`].
    pub fn new(mean: State, cov: Matrix5, model: RobotModel, commands: &'a [Input]) -> Self {
        Self {
            mean,
            cov,
            model,
            stage_models: None,
            commands,
            feedback: Feedback::NONE,
            dt: DT,
        }
    }

    /// The same input with one model per step (`models.len()` must equal the number of
    /// commands; checked by [`PropagationInput::validate`]). `model` is set to the first one.
    pub fn with_stage_models(mut self, models: &'a [RobotModel]) -> Self {
        if let Some(m) = models.first() {
            self.model = *m;
        }
        self.stage_models = Some(models);
        self
    }

    /// The model of step `k`: the stage's own with [`PropagationInput::stage_models`],
    /// otherwise `model`.
    ///
    /// # Panics
    /// If `k` is out of range of the stage models (an index out of range, as for a slice).
    #[inline]
    pub fn model_at(&self, k: usize) -> &RobotModel {
        match self.stage_models {
            Some(m) => &m[k],
            None => &self.model,
        }
    }

    /// The same input with the ancillary feedback `feedback`.
    pub fn with_feedback(mut self, feedback: Feedback) -> Self {
        self.feedback = feedback;
        self
    }

    /// The same input with step length `dt`.
    pub fn with_dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    /// Horizon $N$ (number of commands).
    pub fn horizon(&self) -> usize {
        self.commands.len()
    }

    /// Checks every number of the input.
    ///
    /// # Errors
    /// The first problem found, in the order: mean, covariance (finite, symmetric, PSD),
    /// models, commands, gains, time step.
    pub fn validate(&self) -> Result<(), PropagateError> {
        if let Some((index, &value)) = self.mean.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(PropagateError::NonFiniteMean { index, value });
        }
        let c = &self.cov;
        let mut max_abs = 0.0_f64;
        for row in 0..STATE_DIM {
            for col in 0..STATE_DIM {
                let value = c[(row, col)];
                if !value.is_finite() {
                    return Err(PropagateError::NonFiniteCovariance { row, col, value });
                }
                max_abs = max_abs.max(value.abs());
            }
        }
        for row in 0..STATE_DIM {
            for col in (row + 1)..STATE_DIM {
                let (upper, lower) = (c[(row, col)], c[(col, row)]);
                if (upper - lower).abs() > 1e-9 * max_abs {
                    return Err(PropagateError::AsymmetricCovariance {
                        row,
                        col,
                        upper,
                        lower,
                    });
                }
            }
        }
        if let Err(e) = psd_cholesky(c) {
            return Err(PropagateError::NotPositiveSemiDefinite {
                index: e.index,
                pivot: e.pivot,
            });
        }
        if !self.model.v.is_valid() {
            return Err(PropagateError::InvalidModel { actuator: "v" });
        }
        if !self.model.omega.is_valid() {
            return Err(PropagateError::InvalidModel { actuator: "omega" });
        }
        if let Some(models) = self.stage_models {
            if models.len() != self.commands.len() {
                return Err(PropagateError::StageModelsMismatch {
                    models: models.len(),
                    commands: self.commands.len(),
                });
            }
            for (stage, m) in models.iter().enumerate() {
                if !m.v.is_valid() {
                    return Err(PropagateError::InvalidStageModel {
                        stage,
                        actuator: "v",
                    });
                }
                if !m.omega.is_valid() {
                    return Err(PropagateError::InvalidStageModel {
                        stage,
                        actuator: "omega",
                    });
                }
            }
        }
        if let Some(step) = self
            .commands
            .iter()
            .position(|u| !u.iter().all(|x| x.is_finite()))
        {
            return Err(PropagateError::NonFiniteCommand { step });
        }
        let Feedback { k_v, k_theta } = self.feedback;
        if !(k_v.is_finite() && k_theta.is_finite()) {
            return Err(PropagateError::NonFiniteGain { k_v, k_theta });
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(PropagateError::InvalidTimeStep(self.dt));
        }
        Ok(())
    }
}

/// Predicted means and covariances over a horizon of $N$ steps: $N+1$ entries each, entry 0
/// being the initial belief.
///
/// Allocated once with [`Trajectory::new`] and overwritten by every
/// [`Propagator::propagate`] call, so the MPC's SQP loop does not allocate. The lengths are
/// fixed at construction (a propagation with another number of commands is a
/// [`PropagateError::HorizonMismatch`]); [`Trajectory::set_horizon`] changes them outside the
/// hot path.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    means: Vec<State>,
    covs: Vec<Matrix5>,
    feedback_std: Vec<Vector2<f64>>,
}

impl Trajectory {
    /// Storage for a horizon of `horizon` steps (`horizon + 1` entries), zero-filled.
    pub fn new(horizon: usize) -> Self {
        Self {
            means: vec![State::zeros(); horizon + 1],
            covs: vec![Matrix5::zeros(); horizon + 1],
            feedback_std: vec![Vector2::zeros(); horizon + 1],
        }
    }

    /// Resizes to a horizon of `horizon` steps (allocates only if it grows past the capacity).
    pub fn set_horizon(&mut self, horizon: usize) {
        self.means.resize(horizon + 1, State::zeros());
        self.covs.resize(horizon + 1, Matrix5::zeros());
        self.feedback_std.resize(horizon + 1, Vector2::zeros());
    }

    /// Horizon $N$ (the number of commands this trajectory is for).
    pub fn horizon(&self) -> usize {
        self.means.len() - 1
    }

    /// Predicted means $\bar s_0, \dots, \bar s_N$.
    pub fn means(&self) -> &[State] {
        &self.means
    }

    /// Predicted covariances $\Sigma^{ss}\_0, \dots, \Sigma^{ss}\_N$.
    pub fn covs(&self) -> &[Matrix5] {
        &self.covs
    }

    /// Per step $k = 0..N$, the standard deviations $[\sigma(v_k - \bar v_k),\\;
    /// \sigma(\theta_k - \bar\theta_k)]$ of the errors the ancillary feedback acts on: the
    /// $\sigma^e_k$ of the input tightening (26). Ordered like the commands
    /// $[v^{cmd}, \omega^{cmd}]$.
    ///
    /// For the EKF and the sigma-point propagator the feedback reference is the propagated
    /// mean, so this is the square root of the corresponding diagonal entries of
    /// [`Trajectory::covs`]. For Monte Carlo the reference is the nominal (noise-free) mean
    /// trajectory, and this is the root mean square of the samples' deviation from it (which
    /// also counts the small offset between the sample mean and the nominal mean).
    pub fn feedback_std(&self) -> &[Vector2<f64>] {
        &self.feedback_std
    }

    /// Standard deviation of the feedback part of the command at step `k`:
    /// $[|K_v|\sigma(e^v_k),\\; |K_\theta|\sigma(e^\theta_k)]$. The tightened input limit (26) is
    /// $u^{(i)}\_k + r^{u^{(i)}}\\,$`command_std(k, fb)[i]` $\le u^{(i),max}$.
    ///
    /// # Panics
    /// If `k > horizon()` (an index out of range, as for a slice).
    pub fn command_std(&self, k: usize, feedback: &Feedback) -> Vector2<f64> {
        let s = self.feedback_std[k];
        Vector2::new(feedback.k_v.abs() * s[0], feedback.k_theta.abs() * s[1])
    }

    /// Writes entry `k`; checks finiteness so no NaN leaves a propagator.
    #[inline]
    pub(crate) fn set(
        &mut self,
        k: usize,
        mean: State,
        cov: Matrix5,
        feedback_std: Vector2<f64>,
    ) -> Result<(), PropagateError> {
        let finite = all_finite(mean.as_slice())
            & all_finite(cov.as_slice())
            & all_finite(feedback_std.as_slice());
        if !finite {
            return Err(PropagateError::NonFiniteResult { step: k });
        }
        self.means[k] = mean;
        self.covs[k] = cov;
        self.feedback_std[k] = feedback_std;
        Ok(())
    }
}

/// True when every entry is finite. Without early exit (unlike `Iterator::all`) it is a few
/// vector comparisons for the propagators' small fixed-size matrices, checked every step.
#[inline]
fn all_finite(xs: &[f64]) -> bool {
    xs.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// An uncertainty propagator: the belief over the horizon from the initial belief, the
/// actuator models, the feed-forward commands and the ancillary feedback.
///
/// Implementations keep their working memory inside `self` (allocated at construction), so a
/// call allocates nothing (checked for all three by `tests/no_allocation.rs`); that is why
/// `propagate` takes `&mut self`. The trait is object safe:
/// the MPC can hold a `Box<dyn Propagator + Send>` chosen by name
/// ([`crate::propagator_by_name`]).
pub trait Propagator {
    /// Short name for tables and command-line flags.
    fn name(&self) -> &'static str;

    /// Propagates `input` over its horizon into `out`.
    ///
    /// A function of `input`: the same input gives the same bits, whatever was propagated
    /// before (the Monte Carlo propagator reseeds at every call). The MPC relies on it: its SQP
    /// stops at a fixed point, where another iteration would propagate the same input again.
    ///
    /// # Errors
    /// Any [`PropagationInput::validate`] error; [`PropagateError::HorizonMismatch`] when
    /// `out.horizon() != input.commands.len()`; [`PropagateError::NonFiniteResult`] or
    /// [`PropagateError::LostPositiveDefiniteness`] if the numbers blow up. On error `out` may
    /// be partly overwritten.
    fn propagate(
        &mut self,
        input: &PropagationInput<'_>,
        out: &mut Trajectory,
    ) -> Result<(), PropagateError>;

    /// Convenience for code outside a hot loop: allocates a [`Trajectory`] and propagates.
    ///
    /// # Errors
    /// As [`Propagator::propagate`].
    fn trajectory(&mut self, input: &PropagationInput<'_>) -> Result<Trajectory, PropagateError> {
        let mut out = Trajectory::new(input.commands.len());
        self.propagate(input, &mut out)?;
        Ok(out)
    }
}

/// Validation shared by all propagators.
pub(crate) fn check(input: &PropagationInput<'_>, out: &Trajectory) -> Result<(), PropagateError> {
    input.validate()?;
    if out.horizon() != input.commands.len() {
        return Err(PropagateError::HorizonMismatch {
            trajectory: out.horizon(),
            commands: input.commands.len(),
        });
    }
    Ok(())
}

/// One step of eq. (31) under the ancillary feedback (32) around the predicted mean `mean`.
#[inline]
pub fn closed_loop_step(
    s: &State,
    u: &Input,
    w: &ActuatorWeights,
    mean: &State,
    feedback: &Feedback,
    dt: f64,
) -> State {
    step(s, &(u + feedback.correction(s, mean)), w, dt)
}

/// $\partial s_{k+1}/\partial s_k$ of [`closed_loop_step`], evaluated at the mean (where the
/// feedback error is zero): [`jacobian_state`] plus the feedback terms
/// $dt\\,w^v_0 K_v$ at $(v, v)$ and $dt\\,w^\omega_0 K_\theta$ at $(\omega, \theta)$.
#[inline]
pub fn closed_loop_jacobian_state(
    s: &State,
    u: &Input,
    w: &ActuatorWeights,
    feedback: &Feedback,
    dt: f64,
) -> Matrix5 {
    let mut a = jacobian_state(s, u, w, dt);
    a[(3, 3)] += dt * w.v[0] * feedback.k_v;
    a[(4, 2)] += dt * w.omega[0] * feedback.k_theta;
    a
}

/// $L$ with $L L^T = \Sigma^{ww}$ of `model` (block-diagonal, lower triangular): the map
/// from the standard-normal draw $\boldsymbol\xi$ to the weights of a stage (see
/// [Per-stage models](PropagationInput#per-stage-models)).
pub(crate) fn weight_sqrt(model: &RobotModel, stage: usize) -> Result<WeightCov, PropagateError> {
    psd_cholesky(&model.weight_cov()).map_err(|_| PropagateError::InvalidStageModel {
        stage,
        actuator: "v or omega",
    })
}

/// $[\sigma(v), \sigma(\theta)]$ from a covariance (negative round-off clamped to zero).
#[inline]
pub(crate) fn error_std(cov: &Matrix5) -> Vector2<f64> {
    Vector2::new(cov[(3, 3)].max(0.0).sqrt(), cov[(2, 2)].max(0.0).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastslow_dynamics::{ActuatorModel, first_order_weights};

    /// The closed-loop Jacobian matches central finite differences of the closed-loop step at
    /// the mean (the mean reference held fixed, as in the propagation).
    #[test]
    fn closed_loop_jacobian_matches_finite_differences() {
        let s = State::new(0.5, -1.0, 0.4, 1.2, 0.3);
        let u = Input::new(1.5, -0.2);
        let w = ActuatorWeights {
            v: first_order_weights(0.9, 0.5),
            omega: first_order_weights(0.8, 0.3),
        };
        let fb = Feedback {
            k_v: -5.0,
            k_theta: -3.0,
        };
        let a = closed_loop_jacobian_state(&s, &u, &w, &fb, DT);
        let h = 1e-6;
        for j in 0..STATE_DIM {
            let (mut p, mut m) = (s, s);
            p[j] += h;
            m[j] -= h;
            let col = (closed_loop_step(&p, &u, &w, &s, &fb, DT)
                - closed_loop_step(&m, &u, &w, &s, &fb, DT))
                / (2.0 * h);
            assert!((col - a.column(j)).norm() < 1e-7, "column {j}");
        }
        // The feedback really entered: it differs from the open-loop Jacobian.
        assert!((a - jacobian_state(&s, &u, &w, DT)).norm() > 0.1);
    }

    #[test]
    fn validate_accepts_singular_covariance() {
        let model = RobotModel {
            v: ActuatorModel::certain(first_order_weights(1.0, 0.5), 0.01),
            omega: ActuatorModel::certain(first_order_weights(1.0, 0.5), 0.01),
        };
        let cmds = [Input::new(1.0, 0.0)];
        let input = PropagationInput::new(State::zeros(), Matrix5::zeros(), model, &cmds);
        assert!(input.validate().is_ok());
    }
}
