//! Seeded Monte Carlo propagation: the reference the EKF and the sigma-point propagator are
//! tested against.
//!
//! Each of the $M$ samples draws an initial state $s^{(j)}\_0 \sim \mathcal N(\bar s_0,
//! \Sigma^{ss}\_0)$ and one weight vector $\mathbf w^{(j)} \sim \mathcal N(\bar{\mathbf w},
//! \Sigma^{ww})$ held for the whole horizon, and fresh actuator noise
//! $\eta^{(j)}\_k \sim \mathcal N(0, \sigma^2)$ at every step. The ancillary feedback acts on the
//! deviation from the **nominal** mean trajectory $\bar s_{k+1} = f(\bar s_k, u_k, \bar{\mathbf w})$
//! (what the tube MPC plans, and what the EKF propagates as its mean), not on the sample mean.
//! Reported per step: sample mean, unbiased sample covariance ($M-1$), and in
//! [`Trajectory::feedback_std`] the root mean square deviation of $v$ and $\theta$ from the
//! nominal trajectory.
//!
//! **Determinism**: every call reseeds its generator from the constructor's seed, so a call is
//! a pure function of its input (same seed and input, bit-identical output), and two inputs
//! are compared with common random numbers (e.g. with and without feedback). The draw order is
//! fixed: per sample, 5 initial-state and 4 weight normals; then per step, per sample, 2 noise
//! normals (drawn even when a variance is zero, so the stream does not depend on the model).
//!
//! **Per-stage models** ([`PropagationInput::stage_models`]): each sample's 4 weight normals
//! are its draw $\boldsymbol\xi^{(j)}$, and at step $k$ it uses
//! $\bar{\mathbf w}\_k + L_k\boldsymbol\xi^{(j)}$ and the stage's noise variance; the nominal
//! trajectory uses $\bar{\mathbf w}\_k$ (see
//! [Per-stage models](crate::PropagationInput#per-stage-models)). Same draw order, so with all
//! stages equal the result is the single model's, bit for bit.

use fastslow_dynamics::{ActuatorWeights, STATE_DIM, State, WEIGHT_DIM, step};
use nalgebra::{SVector, Vector2};
use rand::{RngExt, SeedableRng, rngs::StdRng};
use rand_distr::StandardNormal;

use crate::error::PropagateError;
use crate::linalg::psd_cholesky;
use crate::propagator::{
    Matrix5, PropagationInput, Propagator, Trajectory, check, closed_loop_step, weight_sqrt,
};

type Weights = SVector<f64, WEIGHT_DIM>;

/// Monte Carlo propagator with a fixed number of samples and a seed; the sample storage is
/// allocated once in [`MonteCarlo::new`].
#[derive(Debug, Clone)]
pub struct MonteCarlo {
    seed: u64,
    states: Vec<State>,
    weights: Vec<Weights>,
    /// The standard-normal weight draws $\boldsymbol\xi^{(j)}$ (per-stage models).
    xi: Vec<Weights>,
}

impl MonteCarlo {
    /// A propagator with `samples` samples whose draws are seeded by `seed`.
    ///
    /// # Errors
    /// [`PropagateError::TooFewSamples`] if `samples < 2`.
    pub fn new(samples: usize, seed: u64) -> Result<Self, PropagateError> {
        if samples < 2 {
            return Err(PropagateError::TooFewSamples(samples));
        }
        Ok(Self {
            seed,
            states: vec![State::zeros(); samples],
            weights: vec![Weights::zeros(); samples],
            xi: vec![Weights::zeros(); samples],
        })
    }

    /// Number of samples $M$.
    pub fn sample_count(&self) -> usize {
        self.states.len()
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The sample states at the last step of the most recent propagation (all zero before the
    /// first one; partly advanced after a failed one): for quantiles, higher moments or plots.
    pub fn final_samples(&self) -> &[State] {
        &self.states
    }

    /// The weight draws of the most recent propagation, stacked as $[\mathbf w^v; \mathbf
    /// w^\omega]$, in the same order as [`MonteCarlo::final_samples`] (with per-stage models:
    /// those of the last stage).
    pub fn weight_samples(&self) -> &[Weights] {
        &self.weights
    }

    /// Sample statistics of the current states around the nominal mean `nominal`.
    fn record(
        &self,
        k: usize,
        nominal: &State,
        out: &mut Trajectory,
    ) -> Result<(), PropagateError> {
        // Moments about the nominal state, which is close to the sample mean: no cancellation.
        let m = self.states.len() as f64;
        let mut sum = State::zeros();
        let mut outer = Matrix5::zeros();
        for s in &self.states {
            let d = s - nominal;
            sum += d;
            outer += d * d.transpose();
        }
        let offset = sum / m;
        let mean = nominal + offset;
        let cov = (outer - m * offset * offset.transpose()) / (m - 1.0);
        let rms = Vector2::new((outer[(3, 3)] / m).sqrt(), (outer[(2, 2)] / m).sqrt());
        out.set(k, mean, cov, rms)
    }
}

impl Propagator for MonteCarlo {
    fn name(&self) -> &'static str {
        "monte-carlo"
    }

    fn propagate(
        &mut self,
        input: &PropagationInput<'_>,
        out: &mut Trajectory,
    ) -> Result<(), PropagateError> {
        check(input, out)?;
        let dt = input.dt;
        let fb = &input.feedback;
        let w_mean = input.model.weights();
        let w_mean_stacked = w_mean.stacked();
        // Validated PSD above; the weight covariance is PSD by `is_valid`, but a tolerance-level
        // indefiniteness there is reported rather than unwrapped.
        let l0 = psd_cholesky(&input.cov).map_err(|e| PropagateError::NotPositiveSemiDefinite {
            index: e.index,
            pivot: e.pivot,
        })?;
        let lw =
            psd_cholesky(&input.model.weight_cov()).map_err(|_| PropagateError::InvalidModel {
                actuator: "v or omega",
            })?;
        let noise_std = Vector2::new(
            dt * input.model.v.noise_var.sqrt(),
            dt * input.model.omega.noise_var.sqrt(),
        );

        let mut rng = StdRng::seed_from_u64(self.seed);
        for ((s, w), xi) in self
            .states
            .iter_mut()
            .zip(self.weights.iter_mut())
            .zip(self.xi.iter_mut())
        {
            let zs = SVector::<f64, STATE_DIM>::from_fn(|_, _| rng.sample(StandardNormal));
            let zw = Weights::from_fn(|_, _| rng.sample(StandardNormal));
            *s = input.mean + l0 * zs;
            *w = w_mean_stacked + lw * zw;
            *xi = zw;
        }

        let mut nominal = input.mean;
        let mut w_mean = w_mean;
        let mut noise_std = noise_std;
        self.record(0, &nominal, out)?;
        for (k, u) in input.commands.iter().enumerate() {
            if let Some(models) = input.stage_models {
                // This stage's weights for every sample: w̄_k + L_k ξ (same arithmetic as the
                // draw above, so equal stages give the same numbers).
                let m = &models[k];
                w_mean = m.weights();
                let w_k = w_mean.stacked();
                let l_k = weight_sqrt(m, k)?;
                for (w, xi) in self.weights.iter_mut().zip(&self.xi) {
                    *w = w_k + l_k * xi;
                }
                noise_std = Vector2::new(dt * m.v.noise_var.sqrt(), dt * m.omega.noise_var.sqrt());
            }
            for (s, w) in self.states.iter_mut().zip(self.weights.iter()) {
                let wj = ActuatorWeights::from_stacked(w);
                let mut next = closed_loop_step(s, u, &wj, &nominal, fb, dt);
                let nv: f64 = rng.sample(StandardNormal);
                let nw: f64 = rng.sample(StandardNormal);
                next[3] += noise_std[0] * nv;
                next[4] += noise_std[1] * nw;
                *s = next;
            }
            nominal = step(&nominal, u, &w_mean, dt);
            self.record(k + 1, &nominal, out)?;
        }
        Ok(())
    }
}
