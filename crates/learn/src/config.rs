//! Learner configuration: the static prior, the long-term learning constants and the GP
//! hyperparameters, validated once by [`LearnerConfig::check`].
//!
//! | Name | Default | Purpose | Range |
//! |---|---|---|---|
//! | `prior_v.w0` | $[1.776, -1.813]$ ($K_v$ = 0.98, $\tau_v$ = 0.5 s) | nominal $\mathbf w^v$ of the static prior | finite |
//! | `prior_v.noise_var` | 0.1 (m/s²)² | prior noise variance $\sigma_0^2$ of the $v$ rate | > 0 |
//! | `prior_v.second_moment` | $[[2, 1.9], [1.9, 2]]$ (m/s)² | $E[x^v x^{vT}]$, sets $V_0^{-1} = N_0 E[xx^T]$ | SPD |
//! | `prior_omega.w0` | $[2.268, -2.835]$ ($K_\omega$ = 0.8, $\tau_\omega$ = 0.3 s) | nominal $\mathbf w^\omega$ | finite |
//! | `prior_omega.noise_var` | 0.04 (rad/s²)² | prior noise variance of the $\omega$ rate | > 0 |
//! | `prior_omega.second_moment` | $[[0.04, 0.036], [0.036, 0.04]]$ (rad/s)² | $E[x^\omega x^{\omega T}]$ | SPD |
//! | `n0` | 100 | prior strength $N_0$ (points), fast adaptation (14)-(15) and static prior | > 0 |
//! | `n_recent` | 30 | $N_n$: live points (3 s at 10 Hz) of the similarity test $\mathcal D_n^-$ | 1..=1000 |
//! | `min_live_points` | 10 | fewer live points than this: no run selection (prior only) | 1..=`n_recent` |
//! | `alpha` | 0.05 | significance level of the binomial test | (0, 0.5) |
//! | `sigma_bound` | 2 | the test counts live points beyond ±`sigma_bound`·σ of a run's prediction | > 0 |
//! | `local_prior_strength` | 2 | strength (points) of the weak prior of each run's local model $\hat m_i$ | > 0 |
//! | `min_local_points` | 10 | a past run with fewer points in $\mathcal D_i^-$ is no candidate | ≥ 1 |
//! | `gp_v`, `gp_omega` | see [`GpHyper`] | fixed GP hyperparameters per actuator | > 0 |
//! | `gp_max_points` | 300 | cap on the GP training set (evenly thinned beyond) | 1..=5000 |
//! | `gp_fit` | `"fixed"` | GP hyperparameters: `fixed` (`gp_v`, `gp_omega`, the paper's) or `ml2` (maximum marginal likelihood, [`GpFit`]) | `fixed`, `ml2` |
//! | `gp_mean` | `"prior"` | GP mean function: `prior` (the static prior's $\mathbf w_0^T\mathbf x$, the paper's), `zero` or `linear-fit` ([`GpMean`]) | `prior`, `zero`, `linear-fit` |
//! | `gp_restarts` | 4 | ML-II starts: the hand-set values, then fixed Halton points of the bounds | 1..=64 |
//! | `gp_fit_max_points` | 200 | cap on the ML-II fitting set (evenly thinned beyond; O(n³) per iteration) | 10..=5000 |
//! | `gp_uncertainty` | `"noise"` | how the GP's uncertainty reaches the controller's tube: `noise` (its predictive variance as white process noise) or `weights` (the posterior covariance of its gradient as weight covariance, like BLR's; [`GpUncertainty`]) | `noise`, `weights` |
//! | `gate_z` | 0 (off) | reject a live sample whose predictive z-score exceeds this ([`crate::learner`], *Data gate*) | 0 or ≥ 1 |
//! | `gate_run` | 3 | that many consecutive outliers are a change of the dynamics and are learnt | 1..=1000 |
//! | `prior_floor` | 0 (off) | fraction $\phi$ of the static prior's information fast adaptation always keeps ([`fastslow_blr::Nig::adapt_with_floor`]) | $[0, 1)$ |
//! | `upcoming_scale` | 1 | fraction of the horizon's vertices in the long-term fit's upcoming section ([`crate::variants`]) | [0, 10] |
//! | `selection_threshold` | `"fit-prior"` | model an accepted run must beat on $\mathcal D_n^-$: `fit-prior` (the fast model for `fastslow`) or `static` ([`crate::SelectionThreshold`]) | `fit-prior`, `static` |
//! | `past_run_weight` | 1 | factor on every accepted run's weight $l_i$ (trust of past runs against the live prior; 0: no long-term learning) | [0, 1000] |
//! | `horizon_models` | `"whole"` | long-term model(s) handed to the MPC: `whole` (one model from the whole upcoming section) or `per-stage` (one per horizon stage, from the vertices that stage visits; [`crate::HorizonModels`]) | `whole`, `per-stage` |
//! | `stage_window` | 1 | with `per-stage`: stage $k$'s section is $[v_k, \max(v_{k+1}, v_k + w))$, at least `stage_window` vertices from the stage's own | 1..=1000 |
//!
//! The defaults of the static prior are a nominal identification of the Grizzly on concrete
//! (first-order lags with gain $K$ and time constant $\tau$, discretised exactly at
//! $dt$ = 0.1 s: $\mathbf w = [(1-a)K/dt, -(1-a)/dt]$, $a = e^{-dt/\tau}$; the yaw gain 0.8 is
//! the 0.85 of the standing robot less the yaw slip at about 1.5 m/s). The noise variances
//! cover process noise plus the rate noise that differencing 10 Hz odometry adds
//! ($2\sigma_m^2/dt^2$: 0.02 (rad/s²)² for a 0.01 rad/s gyro, 0.08 (m/s²)² for 0.02 m/s
//! wheel odometry). The second moments are those of driving at 1–2 m/s with turn rates of
//! about 0.2 rad/s, strongly correlated between command and state. A user with another robot
//! sets all of them from a nominal identification.

use nalgebra::{Matrix2, Vector2};

use crate::LearnError;

/// Serde form of a 2-vector: `[a, b]`.
mod serde_vector2 {
    use nalgebra::Vector2;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &Vector2<f64>, s: S) -> Result<S::Ok, S::Error> {
        [v[0], v[1]].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vector2<f64>, D::Error> {
        let [a, b] = <[f64; 2]>::deserialize(d)?;
        Ok(Vector2::new(a, b))
    }
}

/// Serde form of a 2×2 matrix: rows, `[[a, b], [c, d]]`.
mod serde_matrix2 {
    use nalgebra::Matrix2;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(m: &Matrix2<f64>, s: S) -> Result<S::Ok, S::Error> {
        [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Matrix2<f64>, D::Error> {
        let [[a, b], [c, e]] = <[[f64; 2]; 2]>::deserialize(d)?;
        Ok(Matrix2::new(a, b, c, e))
    }
}

/// The static prior of one actuator, turned into a NIG by
/// [`fastslow_blr::Nig::from_strength`] with strength [`LearnerConfig::n0`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorConfig {
    /// Nominal weights $\mathbf w_0$.
    #[serde(with = "serde_vector2")]
    pub w0: Vector2<f64>,
    /// Prior noise variance $\sigma_0^2 = b_0/a_0$ of the rate $y$.
    pub noise_var: f64,
    /// Second moment $E[\mathbf x\mathbf x^T]$ of typical regressors: the prior's precision is
    /// that of $N_0$ such points, $V_0^{-1} = N_0 E[\mathbf x\mathbf x^T]$.
    #[serde(with = "serde_matrix2")]
    pub second_moment: Matrix2<f64>,
}

/// Fixed hyperparameters of the GP baseline for one actuator (squared-exponential ARD kernel
/// $k(\mathbf x, \mathbf x\') = \sigma_f^2 \exp(-\tfrac12\sum_d (x_d - x\'_d)^2/\ell_d^2)$ on
/// $\mathbf x = [u^{cmd}, \text{state}]$, plus i.i.d. noise $\sigma_n^2$ on $y$).
///
/// The GP models the residual of the static prior's nominal linear model (its mean function is
/// $\mathbf w_0^T\mathbf x$), as GP dynamics models of the authors' earlier work do: without
/// data it falls back to the nominal model.
///
/// Defaults and why (units of the Grizzly, rates at 10 Hz; the paper reused the
/// hyperparameters of the authors' earlier work, which are not published with it):
/// - `length_scales` $[0.3, 0.3]$ rad/s for $\omega$: at 1–2 m/s on paths with 7–10 m radii
///   the turn rate and its command stay within about ±0.3 rad/s, so one length scale spans the
///   operating range and the GP can bend between straights and turns while smoothing over gyro
///   noise; $[0.5, 0.5]$ m/s for $v$ (speeds of 0–3 m/s change slowly along a path);
/// - `signal_var` 0.1 (rad/s²)² and 0.1 (m/s²)² (a residual std of about 0.3): what the nominal
///   model misses under load (slower yaw: $\tau_\omega$ × 1.6), under- and oversteer (command
///   × 0.7, × 1.2) and on sand or gravel at these rates and through transients;
/// - `noise_var` equal to the static prior's noise variance (0.04 and 0.1), so GP and BLR
///   start from the same noise level.
///
/// With [`GpFit::Ml2`] these are the first start of the fit and the fallback when it fails.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GpHyper {
    /// ARD length scales $\ell$ of the two inputs $[u^{cmd}, \text{state}]$.
    pub length_scales: [f64; 2],
    /// Signal variance $\sigma_f^2$.
    pub signal_var: f64,
    /// Noise variance $\sigma_n^2$.
    pub noise_var: f64,
}

/// How the GP baseline sets its hyperparameters ([`LearnerConfig::gp_fit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpFit {
    /// The hand-set [`GpHyper`] of `gp_v` / `gp_omega` (the paper: the hyperparameters of the
    /// authors' earlier work, fixed).
    #[default]
    Fixed,
    /// Type-II maximum likelihood: the log marginal likelihood of the previous run's training
    /// data is maximised over log length scales, log signal and log noise variance within
    /// data-scaled bounds, from `gp_restarts` deterministic starts ([`crate::gp::ml2`]); the
    /// hand-set values are kept (and the fallback counted) when fitting fails.
    Ml2,
}

/// The GP baseline's mean function ([`LearnerConfig::gp_mean`]); the GP models the residual
/// $y - m(\mathbf x)$.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpMean {
    /// $m(\mathbf x) = \mathbf w_0^T\mathbf x$ with the static prior's nominal weights: the
    /// paper's reading (a GP learning term on top of the nominal model, Sec. II; Fig. 4).
    #[default]
    Prior,
    /// $m = 0$: the GP models the rate itself.
    Zero,
    /// $m(\mathbf x) = \hat{\mathbf w}^T\mathbf x$ with $\hat{\mathbf w}$ the BLR posterior
    /// mean of the GP's own training data under the static prior's mean and noise level at a
    /// strength of [`crate::gp::LINEAR_FIT_PRIOR_STRENGTH`] points (essentially least
    /// squares; the prior only regularises degenerate sets and is the answer without data).
    LinearFit,
}

/// How the GP's uncertainty reaches the controller ([`LearnerConfig::gp_uncertainty`]); see
/// [`crate::gp::Gp::local_model`] for the formulas. The multi-step evaluation (Fig. 4) is not
/// affected: it always runs the GP itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpUncertainty {
    /// The predictive variance $\sigma^2(\mathbf x_\*)$ at the operating point as the model's
    /// noise variance and no weight covariance: the tube treats the GP's model error as white
    /// noise, independent from stage to stage (the behaviour before this option existed).
    #[default]
    Noise,
    /// The posterior covariance of the GP's gradient $\nabla f(\mathbf x_\*)$ (the weights
    /// handed out) as the weight covariance and only the rest of the predictive variance as
    /// noise: the model error persists along the horizon and grows with the state, as BLR's
    /// weight uncertainty does in (20)-(22).
    Weights,
}

/// Everything the learners of this crate need; see the module docs for the table of defaults.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    /// Static prior of the translational actuator.
    pub prior_v: PriorConfig,
    /// Static prior of the rotational actuator.
    pub prior_omega: PriorConfig,
    /// Prior strength $N_0$ (effective points).
    pub n0: f64,
    /// $N_n$: number of recent live points used by run selection.
    pub n_recent: usize,
    /// Minimum number of live points before run selection is attempted.
    pub min_live_points: usize,
    /// Significance level $\alpha$ of the binomial test.
    pub alpha: f64,
    /// Half-width, in predictive standard deviations, of the band the binomial test counts
    /// excursions from.
    pub sigma_bound: f64,
    /// Strength (effective points) of the weak prior of each past run's local model.
    pub local_prior_strength: f64,
    /// Minimum number of a past run's points in the recent section for it to be a candidate.
    pub min_local_points: f64,
    /// GP hyperparameters of the translational actuator.
    pub gp_v: GpHyper,
    /// GP hyperparameters of the rotational actuator.
    pub gp_omega: GpHyper,
    /// Cap on the GP training set size.
    pub gp_max_points: usize,
    /// How the GP's hyperparameters are set.
    pub gp_fit: GpFit,
    /// The GP's mean function.
    pub gp_mean: GpMean,
    /// Number of ML-II starts (the first is the hand-set hyperparameters).
    pub gp_restarts: usize,
    /// Cap on the number of points the ML-II fit uses.
    pub gp_fit_max_points: usize,
    /// How the GP's uncertainty reaches the controller.
    #[serde(default)]
    pub gp_uncertainty: GpUncertainty,
    /// Outlier gate: a live sample with $|z| > $ `gate_z` under the current model is held back
    /// (0 = no gate, the paper's method). See the *Data gate* section of [`crate::learner`].
    /// (This and the fields below may be left out of a serialized config: configs written
    /// before they existed keep loading, with the defaults.)
    #[serde(default)]
    pub gate_z: f64,
    /// Consecutive outliers that are taken as a genuine change of the dynamics: the held-back
    /// samples and every further outlier of the streak are learnt.
    #[serde(default = "default_gate_run")]
    pub gate_run: usize,
    /// Prior floor $\phi$ of fast adaptation: the share of the static prior's information
    /// (14)-(15) may never forget (0 = none, the paper's method).
    #[serde(default)]
    pub prior_floor: f64,
    /// Fraction of the horizon's vertices in the upcoming section ([`crate::variants`]).
    #[serde(default = "one")]
    pub upcoming_scale: f64,
    /// The model an accepted past run must beat ([`crate::variants`]).
    #[serde(default)]
    pub selection_threshold: crate::SelectionThreshold,
    /// Factor on the accepted runs' weights ([`crate::variants`]).
    #[serde(default = "one")]
    pub past_run_weight: f64,
    /// One long-term model for the whole horizon, or one per stage ([`crate::HorizonModels`],
    /// [`crate::ActuatorLearner::stage_models`]).
    #[serde(default)]
    pub horizon_models: crate::HorizonModels,
    /// Smallest number of vertices in a stage's section with `horizon_models = "per-stage"`.
    #[serde(default = "one_vertex")]
    pub stage_window: u32,
}

fn one_vertex() -> u32 {
    1
}

fn default_gate_run() -> usize {
    3
}

fn one() -> f64 {
    1.0
}

impl Default for LearnerConfig {
    fn default() -> Self {
        Self {
            prior_v: PriorConfig {
                w0: zoh_weights(0.98, 0.5),
                noise_var: 0.1,
                second_moment: Matrix2::new(2.0, 1.9, 1.9, 2.0),
            },
            prior_omega: PriorConfig {
                w0: zoh_weights(0.8, 0.3),
                noise_var: 0.04,
                second_moment: Matrix2::new(0.04, 0.036, 0.036, 0.04),
            },
            n0: 100.0,
            n_recent: 30,
            min_live_points: 10,
            alpha: 0.05,
            sigma_bound: 2.0,
            local_prior_strength: 2.0,
            min_local_points: 10.0,
            gp_v: GpHyper {
                length_scales: [0.5, 0.5],
                signal_var: 0.1,
                noise_var: 0.1,
            },
            gp_omega: GpHyper {
                length_scales: [0.3, 0.3],
                signal_var: 0.1,
                noise_var: 0.04,
            },
            gp_max_points: 300,
            gp_fit: GpFit::Fixed,
            gp_mean: GpMean::Prior,
            gp_restarts: 4,
            gp_fit_max_points: 200,
            gp_uncertainty: GpUncertainty::Noise,
            gate_z: 0.0,
            gate_run: default_gate_run(),
            prior_floor: 0.0,
            upcoming_scale: 1.0,
            selection_threshold: crate::SelectionThreshold::FitPrior,
            past_run_weight: 1.0,
            horizon_models: crate::HorizonModels::Whole,
            stage_window: one_vertex(),
        }
    }
}

/// Weights of eq. (31) that reproduce a first-order lag with gain `gain` and time constant `tau`
/// exactly at the period [`fastslow_dynamics::DT`] (zero-order hold).
pub fn zoh_weights(gain: f64, tau: f64) -> Vector2<f64> {
    let one_minus_a = 1.0 - (-fastslow_dynamics::DT / tau).exp();
    Vector2::new(one_minus_a * gain, -one_minus_a) / fastslow_dynamics::DT
}

fn bad(field: &'static str, reason: impl Into<String>) -> LearnError {
    LearnError::InvalidConfig {
        field,
        reason: reason.into(),
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), LearnError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(field, format!("must be positive and finite, got {v}")))
    }
}

fn check_prior(
    p: &PriorConfig,
    w0: &'static str,
    nv: &'static str,
    m: &'static str,
) -> Result<(), LearnError> {
    if !p.w0.iter().all(|v| v.is_finite()) {
        return Err(bad(w0, "must be finite"));
    }
    positive(nv, p.noise_var)?;
    let s = &p.second_moment;
    let spd = s.iter().all(|v| v.is_finite())
        && (s[(0, 1)] - s[(1, 0)]).abs() <= 1e-12 * s.amax().max(1.0)
        && s[(0, 0)] > 0.0
        && s.determinant() > 1e-12 * s[(0, 0)] * s[(1, 1)];
    if !spd {
        return Err(bad(m, "must be symmetric positive definite"));
    }
    Ok(())
}

fn check_gp(
    g: &GpHyper,
    ls: &'static str,
    sv: &'static str,
    nv: &'static str,
) -> Result<(), LearnError> {
    for l in g.length_scales {
        positive(ls, l)?;
    }
    positive(sv, g.signal_var)?;
    positive(nv, g.noise_var)
}

impl LearnerConfig {
    /// Validates every field against the range in the module table.
    ///
    /// # Errors
    /// [`LearnError::InvalidConfig`] naming the first bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        check_prior(
            &self.prior_v,
            "prior_v.w0",
            "prior_v.noise_var",
            "prior_v.second_moment",
        )?;
        check_prior(
            &self.prior_omega,
            "prior_omega.w0",
            "prior_omega.noise_var",
            "prior_omega.second_moment",
        )?;
        positive("n0", self.n0)?;
        if !(1..=1000).contains(&self.n_recent) {
            return Err(bad(
                "n_recent",
                format!("must be in 1..=1000, got {}", self.n_recent),
            ));
        }
        if !(1..=self.n_recent).contains(&self.min_live_points) {
            return Err(bad(
                "min_live_points",
                format!("must be in 1..=n_recent, got {}", self.min_live_points),
            ));
        }
        if !(self.alpha > 0.0 && self.alpha < 0.5) {
            return Err(bad(
                "alpha",
                format!("must be in (0, 0.5), got {}", self.alpha),
            ));
        }
        positive("sigma_bound", self.sigma_bound)?;
        positive("local_prior_strength", self.local_prior_strength)?;
        if !(self.min_local_points.is_finite() && self.min_local_points >= 1.0) {
            return Err(bad(
                "min_local_points",
                format!("must be at least 1, got {}", self.min_local_points),
            ));
        }
        check_gp(
            &self.gp_v,
            "gp_v.length_scales",
            "gp_v.signal_var",
            "gp_v.noise_var",
        )?;
        check_gp(
            &self.gp_omega,
            "gp_omega.length_scales",
            "gp_omega.signal_var",
            "gp_omega.noise_var",
        )?;
        if !(1..=5000).contains(&self.gp_max_points) {
            return Err(bad(
                "gp_max_points",
                format!("must be in 1..=5000, got {}", self.gp_max_points),
            ));
        }
        if !(1..=64).contains(&self.gp_restarts) {
            return Err(bad(
                "gp_restarts",
                format!("must be in 1..=64, got {}", self.gp_restarts),
            ));
        }
        if !(10..=5000).contains(&self.gp_fit_max_points) {
            return Err(bad(
                "gp_fit_max_points",
                format!("must be in 10..=5000, got {}", self.gp_fit_max_points),
            ));
        }
        if !(self.gate_z == 0.0 || (self.gate_z.is_finite() && self.gate_z >= 1.0)) {
            return Err(bad(
                "gate_z",
                format!(
                    "must be 0 (off) or a finite z of at least 1, got {}",
                    self.gate_z
                ),
            ));
        }
        if !(1..=1000).contains(&self.gate_run) {
            return Err(bad(
                "gate_run",
                format!("must be in 1..=1000, got {}", self.gate_run),
            ));
        }
        if !(self.prior_floor >= 0.0 && self.prior_floor < 1.0) {
            return Err(bad(
                "prior_floor",
                format!("must be in [0, 1), got {}", self.prior_floor),
            ));
        }
        crate::variants::LongTermVariants::of(self).check()
    }

    /// The static prior of one actuator as a NIG.
    ///
    /// # Errors
    /// As [`fastslow_blr::Nig::from_strength`] (cannot fail after [`LearnerConfig::check`]).
    pub fn prior(&self, axis: crate::Axis) -> Result<fastslow_blr::Nig<2>, LearnError> {
        let p = match axis {
            crate::Axis::V => &self.prior_v,
            crate::Axis::Omega => &self.prior_omega,
        };
        Ok(fastslow_blr::Nig::from_strength(
            p.w0,
            p.noise_var,
            self.n0,
            p.second_moment,
        )?)
    }

    /// The GP hyperparameters of one actuator.
    pub fn gp(&self, axis: crate::Axis) -> &GpHyper {
        match axis {
            crate::Axis::V => &self.gp_v,
            crate::Axis::Omega => &self.gp_omega,
        }
    }

    /// The static prior's configuration of one actuator.
    pub fn prior_config(&self, axis: crate::Axis) -> &PriorConfig {
        match axis {
            crate::Axis::V => &self.prior_v,
            crate::Axis::Omega => &self.prior_omega,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_bad_fields_are_named() {
        LearnerConfig::default().check().unwrap();
        let c = LearnerConfig {
            alpha: 0.7,
            ..Default::default()
        };
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig { field: "alpha", .. })
        ));
        let mut c = LearnerConfig::default();
        c.prior_omega.second_moment = Matrix2::new(1.0, 2.0, 2.0, 1.0);
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig {
                field: "prior_omega.second_moment",
                ..
            })
        ));
        let mut c = LearnerConfig::default();
        c.gp_v.length_scales[1] = f64::NAN;
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig {
                field: "gp_v.length_scales",
                ..
            })
        ));
        let c = LearnerConfig {
            min_live_points: 31,
            ..Default::default()
        };
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig {
                field: "min_live_points",
                ..
            })
        ));
        let c = LearnerConfig {
            gp_restarts: 0,
            ..Default::default()
        };
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig {
                field: "gp_restarts",
                ..
            })
        ));
        let c = LearnerConfig {
            gp_fit_max_points: 9,
            ..Default::default()
        };
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig {
                field: "gp_fit_max_points",
                ..
            })
        ));
        let c = LearnerConfig {
            n0: 0.0,
            ..Default::default()
        };
        assert!(matches!(
            c.check(),
            Err(LearnError::InvalidConfig { field: "n0", .. })
        ));
        for (c, field) in [
            (
                LearnerConfig {
                    gate_z: 0.5,
                    ..Default::default()
                },
                "gate_z",
            ),
            (
                LearnerConfig {
                    gate_z: f64::NAN,
                    ..Default::default()
                },
                "gate_z",
            ),
            (
                LearnerConfig {
                    gate_z: f64::INFINITY,
                    ..Default::default()
                },
                "gate_z",
            ),
            (
                LearnerConfig {
                    gate_run: 0,
                    ..Default::default()
                },
                "gate_run",
            ),
            (
                LearnerConfig {
                    prior_floor: 1.0,
                    ..Default::default()
                },
                "prior_floor",
            ),
            (
                LearnerConfig {
                    prior_floor: -0.1,
                    ..Default::default()
                },
                "prior_floor",
            ),
            (
                LearnerConfig {
                    prior_floor: f64::NAN,
                    ..Default::default()
                },
                "prior_floor",
            ),
        ] {
            match c.check() {
                Err(LearnError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }
        LearnerConfig {
            gate_z: 6.0,
            gate_run: 1,
            prior_floor: 0.2,
            ..Default::default()
        }
        .check()
        .unwrap();
    }
}
