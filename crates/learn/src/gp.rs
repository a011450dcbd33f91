//! The GP baseline of Fig. 4: exact GP regression of the actuator rate on
//! $\mathbf x = [u^{cmd}, \text{state}]$ with a squared-exponential ARD kernel, trained on the
//! previous run's data over the upcoming section. Hyperparameters are fixed ([`GpHyper`], the
//! paper's choice) or fitted by ML-II ([`ml2`], [`GpFit::Ml2`]); the mean function is the static
//! prior's linear model (the paper's), zero, or a linear fit of the GP's own training data
//! ([`GpMean`]).
//!
//! Model: $y = \mathbf w_0^T\mathbf x + f(\mathbf x) + \varepsilon$, $f \sim \mathcal{GP}(0, k)$,
//! $k(\mathbf x, \mathbf x\') = \sigma_f^2\exp(-\tfrac12\sum_d (x_d - x_d\')^2/\ell_d^2)$,
//! $\varepsilon \sim \mathcal N(0, \sigma_n^2)$; the linear mean $\mathbf w_0^T\mathbf x$
//! (by default the static prior's) is what the GP falls back to away from data. With
//! $K_y = K + \sigma_n^2 I = LL^T$ (Cholesky) and $\boldsymbol\alpha = K_y^{-1}(\mathbf y -
//! X\mathbf w_0)$, the predictive of a new *noisy* output is
//! $\mu(\mathbf x) = \mathbf w_0^T\mathbf x + \mathbf k_\*^T\boldsymbol\alpha$,
//! $\sigma^2(\mathbf x) = \sigma_f^2 + \sigma_n^2 - \|L^{-1}\mathbf k_\*\|^2$.
//! Fit O(n³), predictive variance O(n²) per point: hence the training-set cap.

use fastslow_dynamics::{ActuatorModel, RobotModel};
use nalgebra::{DMatrix, DVector, Matrix2, Vector2};

pub mod ml2;
pub mod optim;

use crate::config::{GpFit, GpHyper, GpMean, GpUncertainty, PriorConfig};
use crate::learner::{ActuatorLearner, ActuatorSample, Axis, ModelQuery, Predictor};
use crate::store::Section;
use crate::{LearnError, LearnerConfig};

/// A fitted exact GP on 2-D inputs.
#[derive(Debug, Clone)]
pub struct Gp {
    hyper: GpHyper,
    mean_w: Vector2<f64>,
    inv_ls2: [f64; 2],
    x: Vec<Vector2<f64>>,
    alpha: DVector<f64>,
    /// Lower Cholesky factor of $K + \sigma_n^2 I$.
    l: DMatrix<f64>,
    /// How its uncertainty is handed on ([`Gp::local_model`], [`Gp::horizon_variances`]).
    uncertainty: GpUncertainty,
}

impl Gp {
    /// Fits the GP to `(x, y)` points with nominal mean weights `mean_w` (an empty set gives
    /// the prior GP).
    ///
    /// # Errors
    /// [`LearnError::NonFinite`] for a bad point, [`LearnError::GpNotPositiveDefinite`] if the
    /// Cholesky fails (cannot happen for $\sigma_n^2 > 0$ short of overflow).
    pub fn fit(
        hyper: &GpHyper,
        mean_w: Vector2<f64>,
        points: &[(Vector2<f64>, f64)],
    ) -> Result<Self, LearnError> {
        let n = points.len();
        if points
            .iter()
            .any(|(x, y)| !(x.iter().all(|v| v.is_finite()) && y.is_finite()))
        {
            return Err(LearnError::NonFinite {
                what: "GP training point",
            });
        }
        let inv_ls2 = [
            1.0 / (hyper.length_scales[0] * hyper.length_scales[0]),
            1.0 / (hyper.length_scales[1] * hyper.length_scales[1]),
        ];
        let mut k = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..=i {
                let kij = kernel(hyper.signal_var, &inv_ls2, &points[i].0, &points[j].0);
                k[(i, j)] = kij;
                k[(j, i)] = kij;
            }
            k[(i, i)] += hyper.noise_var;
        }
        let chol = nalgebra::Cholesky::new(k).ok_or(LearnError::GpNotPositiveDefinite { n })?;
        let r = DVector::from_iterator(n, points.iter().map(|(x, y)| y - mean_w.dot(x)));
        let alpha = chol.solve(&r);
        Ok(Self {
            hyper: *hyper,
            mean_w,
            inv_ls2,
            x: points.iter().map(|p| p.0).collect(),
            alpha,
            l: chol.unpack(),
            uncertainty: GpUncertainty::Noise,
        })
    }

    /// The same GP whose uncertainty is handed on per `mode` by the multi-step evaluation
    /// ([`crate::eval`]; default [`GpUncertainty::Noise`]).
    pub fn with_uncertainty(mut self, mode: GpUncertainty) -> Self {
        self.uncertainty = mode;
        self
    }

    /// How the multi-step evaluation propagates this GP's uncertainty.
    pub fn uncertainty(&self) -> GpUncertainty {
        self.uncertainty
    }

    /// The hyperparameters it was fitted with.
    pub fn hyper(&self) -> &GpHyper {
        &self.hyper
    }

    /// The weights $\mathbf w_0$ of its linear mean function.
    pub fn mean_weights(&self) -> &Vector2<f64> {
        &self.mean_w
    }

    /// Number of training points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True without training points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Predictive mean and variance of a new noisy output at `x`.
    pub fn predict(&self, x: &Vector2<f64>) -> (f64, f64) {
        let n = self.x.len();
        let mut kstar = Vec::with_capacity(n);
        let mut mean = self.mean_w.dot(x);
        for (i, xi) in self.x.iter().enumerate() {
            let k = kernel(self.hyper.signal_var, &self.inv_ls2, x, xi);
            mean += k * self.alpha[i];
            kstar.push(k);
        }
        // v = L⁻¹k* by forward substitution, in place; ‖v‖² is the variance reduction.
        let mut reduction = 0.0;
        for i in 0..n {
            let mut s = kstar[i];
            for (j, vj) in kstar[..i].iter().enumerate() {
                s -= self.l[(i, j)] * vj;
            }
            let vi = s / self.l[(i, i)];
            kstar[i] = vi;
            reduction += vi * vi;
        }
        // Round-off can push the latent variance a hair below zero far inside the data.
        let latent = (self.hyper.signal_var - reduction).max(0.0);
        (mean, latent + self.hyper.noise_var)
    }

    /// Gradient of the predictive mean, $\nabla\mu(\mathbf x) = \mathbf w_0 + \sum_i \alpha_i
    /// k(\mathbf x, \mathbf x_i)\\,\Lambda^{-1}(\mathbf x_i - \mathbf x)$, $\Lambda =
    /// \mathrm{diag}(\ell^2)$.
    pub fn mean_grad(&self, x: &Vector2<f64>) -> Vector2<f64> {
        let mut g = self.mean_w;
        for (i, xi) in self.x.iter().enumerate() {
            let k = kernel(self.hyper.signal_var, &self.inv_ls2, x, xi) * self.alpha[i];
            g[0] += k * (xi[0] - x[0]) * self.inv_ls2[0];
            g[1] += k * (xi[1] - x[1]) * self.inv_ls2[1];
        }
        g
    }

    /// Posterior covariance of the latent value and gradient at `x`: the latent variance
    /// $\mathrm{Var}[f(\mathbf x)]$ (without $\sigma_n^2$) and the 2×2 covariance of
    /// $\nabla f(\mathbf x)$.
    ///
    /// For the SE kernel the prior has $\mathrm{Var} f = \sigma_f^2$, $\mathrm{Cov}(f,
    /// \partial_d f) = 0$ and $\mathrm{Cov}(\partial_d f, \partial_e f) = \sigma_f^2
    /// \delta_{de}/\ell_d^2$; the cross-covariances with the training outputs are
    /// $\mathbf k_\*$ and $D_{id} = \partial k(\mathbf x, \mathbf x_i)/\partial x_d =
    /// k(\mathbf x, \mathbf x_i)(x_{i,d} - x_d)/\ell_d^2$. With $V = L^{-1}[\mathbf k_\*, D]$
    /// (n × 3) the posterior is the prior minus $V^TV$. Round-off is clipped so that both are
    /// positive semi-definite. O(n²).
    pub fn latent_value_and_grad_cov(&self, x: &Vector2<f64>) -> (f64, Matrix2<f64>) {
        let n = self.x.len();
        // Columns: k*, D·0, D·1, solved in place by forward substitution.
        let mut v: Vec<[f64; 3]> = Vec::with_capacity(n);
        for xi in &self.x {
            let k = kernel(self.hyper.signal_var, &self.inv_ls2, x, xi);
            v.push([
                k,
                k * (xi[0] - x[0]) * self.inv_ls2[0],
                k * (xi[1] - x[1]) * self.inv_ls2[1],
            ]);
        }
        let mut red = [[0.0; 3]; 3];
        for i in 0..n {
            let mut s = v[i];
            for (j, vj) in v[..i].iter().enumerate() {
                let lij = self.l[(i, j)];
                for (sc, vjc) in s.iter_mut().zip(vj) {
                    *sc -= lij * vjc;
                }
            }
            let lii = self.l[(i, i)];
            for c in &mut s {
                *c /= lii;
            }
            v[i] = s;
            for (a, ra) in red.iter_mut().enumerate() {
                for (b, rab) in ra.iter_mut().enumerate() {
                    *rab += s[a] * s[b];
                }
            }
        }
        let sf2 = self.hyper.signal_var;
        let latent = (sf2 - red[0][0]).max(0.0);
        let mut g = Matrix2::new(
            sf2 * self.inv_ls2[0] - red[1][1],
            -red[1][2],
            -red[2][1],
            sf2 * self.inv_ls2[1] - red[2][2],
        );
        g = 0.5 * (g + g.transpose());
        (latent, clip_psd(g))
    }

    /// The predictive mean alone, O(n).
    pub fn predict_mean(&self, x: &Vector2<f64>) -> f64 {
        let mut mean = self.mean_w.dot(x);
        for (i, xi) in self.x.iter().enumerate() {
            mean += kernel(self.hyper.signal_var, &self.inv_ls2, x, xi) * self.alpha[i];
        }
        mean
    }

    /// Variances of a multi-step prediction with **correlated** model error: the latent errors
    /// $\delta f_j$ at the horizon's regressors `xs` are jointly Gaussian with the GP's posterior
    /// covariance $C_{ij} = k(\mathbf x_i, \mathbf x_j) - \mathbf k_i^T K_y^{-1}\mathbf k_j$, the
    /// noise $\varepsilon_j \sim \mathcal N(0, \sigma_n^2)$ is white, and the output error
    /// follows the linearised recursion $e_{j+1} = a_j e_j + dt\,(\delta f_j + \varepsilon_j)$,
    /// $e_0 = 0$, with `a[j]` $= 1 + dt\,\partial\mu/\partial y$ at $\mathbf x_j$. Writes
    /// $\mathrm{Var}\,e_1, \dots, \mathrm{Var}\,e_H$ into `var`.
    ///
    /// This is how BLR's weight uncertainty is propagated (a model error that persists along
    /// the horizon, (20)-(22)), for a GP: where the horizon stays in one region its error
    /// there adds up coherently, O(H²) in the variance, instead of O(H) as white noise.
    /// Cost O(n²H + H²).
    ///
    /// # Panics
    /// If `a` is shorter than `xs` (a caller bug).
    pub fn horizon_variances(&self, xs: &[Vector2<f64>], a: &[f64], dt: f64, var: &mut Vec<f64>) {
        let (n, h) = (self.x.len(), xs.len());
        // V = L⁻¹ K(X, xs), n × h, column by column.
        let mut v = DMatrix::<f64>::zeros(n, h);
        for (c, x) in xs.iter().enumerate() {
            for (i, xi) in self.x.iter().enumerate() {
                v[(i, c)] = kernel(self.hyper.signal_var, &self.inv_ls2, x, xi);
            }
        }
        for c in 0..h {
            for i in 0..n {
                let mut s = v[(i, c)];
                for j in 0..i {
                    s -= self.l[(i, j)] * v[(j, c)];
                }
                v[(i, c)] = s / self.l[(i, i)];
            }
        }
        let cov = |i: usize, j: usize| -> f64 {
            kernel(self.hyper.signal_var, &self.inv_ls2, &xs[i], &xs[j])
                - v.column(i).dot(&v.column(j))
        };
        // s[i] = Cov(e_m, δf_i), p = Var(e_m).
        let mut s = vec![0.0; h];
        let mut p = 0.0;
        var.clear();
        for m in 0..h {
            let am = a[m];
            let cmm = cov(m, m).max(0.0);
            p = am * am * p + 2.0 * am * dt * s[m] + dt * dt * (cmm + self.hyper.noise_var);
            // Round-off cannot make a variance negative.
            p = p.max(0.0);
            for (i, si) in s.iter_mut().enumerate() {
                *si = am * *si + dt * if i == m { cmm } else { cov(m, i) };
            }
            var.push(p);
        }
    }

    /// The GP linearised at the operating point `x` for the controller: weights
    /// $\nabla\mu(\mathbf x)$ (the offset $\mu - \nabla\mu^T\mathbf x$ is dropped:
    /// [`ActuatorModel`] has none), and its uncertainty per `mode`:
    /// - [`GpUncertainty::Noise`]: no weight covariance, noise variance the predictive
    ///   $\sigma^2(\mathbf x) = \mathrm{Var} f(\mathbf x) + \sigma_n^2$.
    /// - [`GpUncertainty::Weights`]: weight covariance $\Sigma_{ww} =
    ///   \mathrm{Cov}[\nabla f(\mathbf x)]$ ([`Gp::latent_value_and_grad_cov`]) — the weights
    ///   *are* the gradient estimate, so this is their posterior covariance — and noise variance
    ///   $\sigma_n^2 + \max(0, \mathrm{Var} f(\mathbf x) - \mathbf x^T\Sigma_{ww}\mathbf x)$, so
    ///   the model's one-step predictive variance at $\mathbf x$,
    ///   $\mathbf x^T\Sigma_{ww}\mathbf x$ + noise, is never below the GP's and equals it
    ///   whenever the gradient's share does not exceed the latent variance. The propagation
    ///   then carries the GP's model error along the horizon as a persistent, state-dependent
    ///   error, exactly as it carries BLR's weight covariance, instead of as white noise.
    pub fn local_model(&self, x: &Vector2<f64>, mode: GpUncertainty) -> ActuatorModel {
        let w = self.mean_grad(x);
        match mode {
            GpUncertainty::Noise => ActuatorModel::certain(w, self.predict(x).1),
            GpUncertainty::Weights => {
                let (latent, w_cov) = self.latent_value_and_grad_cov(x);
                let explained = x.dot(&(w_cov * x));
                ActuatorModel {
                    w,
                    w_cov,
                    noise_var: self.hyper.noise_var + (latent - explained).max(0.0),
                }
            }
        }
    }
}

/// The nearest positive semi-definite matrix of a symmetric 2×2 one (negative eigenvalues,
/// which only round-off produces here, set to zero).
fn clip_psd(m: Matrix2<f64>) -> Matrix2<f64> {
    let e = m.symmetric_eigen();
    if e.eigenvalues.iter().all(|&l| l >= 0.0) {
        return m;
    }
    let d = Matrix2::from_diagonal(&e.eigenvalues.map(|l| l.max(0.0)));
    let out = e.eigenvectors * d * e.eigenvectors.transpose();
    0.5 * (out + out.transpose())
}

#[inline]
fn kernel(sf2: f64, inv_ls2: &[f64; 2], a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let d0 = a[0] - b[0];
    let d1 = a[1] - b[1];
    sf2 * (-0.5 * (d0 * d0 * inv_ls2[0] + d1 * d1 * inv_ls2[1])).exp()
}

#[derive(Debug, Clone, Copy)]
struct GpPoint {
    x: Vector2<f64>,
    y: f64,
    vertex: Option<u32>,
}

/// Strength (effective points) of the static prior in the [`GpMean::LinearFit`] mean: the
/// same weak prior as the local models of run selection, so the fit is essentially least
/// squares on the GP's training data and equals the prior's $\mathbf w_0$ without data.
pub const LINEAR_FIT_PRIOR_STRENGTH: f64 = 2.0;

/// The [`GpMean::LinearFit`] weights of `points`: the posterior mean of the static prior
/// `prior` at strength [`LINEAR_FIT_PRIOR_STRENGTH`] given the points (unit weights).
///
/// # Errors
/// [`LearnError::Blr`] for a non-finite point or a prior that is not proper.
pub fn linear_fit(
    prior: &PriorConfig,
    points: &[(Vector2<f64>, f64)],
) -> Result<Vector2<f64>, LearnError> {
    let nig = fastslow_blr::Nig::from_strength(
        prior.w0,
        prior.noise_var,
        LINEAR_FIT_PRIOR_STRENGTH,
        prior.second_moment,
    )?;
    let stats = fastslow_blr::SuffStats::from_points(points.iter().map(|(x, y)| (x, *y, 1.0)))?;
    Ok(*nig.posterior(&stats)?.mean())
}

/// The mean function's weights for `mean` on `points`.
fn mean_weights(
    mean: GpMean,
    prior: &PriorConfig,
    points: &[(Vector2<f64>, f64)],
) -> Result<Vector2<f64>, LearnError> {
    match mean {
        GpMean::Prior => Ok(prior.w0),
        GpMean::Zero => Ok(Vector2::zeros()),
        GpMean::LinearFit => linear_fit(prior, points),
    }
}

/// Counts of the ML-II fits of a [`GpLearner`] (all zero with [`GpFit::Fixed`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GpFitCounts {
    /// Fits that produced hyperparameters ([`ml2::Ml2Outcome::Fitted`]).
    pub fitted: usize,
    /// Fits skipped for too few training points (the hand-set values were used).
    pub too_few_points: usize,
    /// Fits that failed (the hand-set values were used).
    pub fallbacks: usize,
}

/// The `gp` learner: per actuator an exact GP ([`Gp`]) trained on the *previous* run's points
/// over the upcoming section (the paper's Fig. 4 baseline), at most `gp_max_points` of them
/// (evenly thinned in time order when there are more), refitted only when the section changes.
///
/// Mean function ([`GpMean`], `gp_mean`): the static prior's $\mathbf w_0$ (default), zero, or
/// [`linear_fit`] of the section's training points. Hyperparameters ([`GpFit`], `gp_fit`): the
/// hand-set `gp_v` / `gp_omega` (default), or ML-II ([`ml2::fit_ml2`]) fitted **once per run**
/// on all of the previous run's points of that actuator (thinned to `gp_fit_max_points`, the
/// mean function fitted on the same points) and used for every section of the run: a section
/// holds a few dozen points, too few to pin down four hyperparameters, and refitting at every
/// section change would cost O(n³) per iteration hundreds of times per run. Without vertices
/// the section is the whole run, so the two coincide. A fit that fails or has fewer than
/// [`ml2::MIN_FIT_POINTS`] points keeps the hand-set values and is counted
/// ([`GpLearner::fit_counts`]).
///
/// For the controller ([`ActuatorLearner::model`]) it returns a local linearisation at the
/// newest live regressor $\mathbf x_\*$ ([`Gp::local_model`]): weights $\nabla\mu(\mathbf
/// x_\*)$ (exact for the linear-mean part, first order for the GP part; the offset
/// $\mu(\mathbf x_\*) - \nabla\mu^T\mathbf x_\*$ is dropped because [`ActuatorModel`] has no
/// offset) with its uncertainty as white noise $\sigma^2(\mathbf x_\*)$ (`gp_uncertainty =
/// "noise"`, default) or as the gradient's posterior covariance (`"weights"`, like BLR's; see
/// [`GpUncertainty`]). The multi-step evaluation instead uses the GP itself
/// ([`ActuatorLearner::predictor`]).
#[derive(Debug, Clone)]
pub struct GpLearner {
    name: &'static str,
    hyper: [GpHyper; 2],
    prior: [PriorConfig; 2],
    fit: GpFit,
    mean: GpMean,
    restarts: usize,
    fit_max_points: usize,
    max_points: usize,
    uncertainty: GpUncertainty,
    prev: [Vec<GpPoint>; 2],
    live: [Vec<GpPoint>; 2],
    /// The hyperparameters fitted on `prev` (ML-II), once per run.
    fitted: [Option<ml2::Ml2Fit>; 2],
    counts: GpFitCounts,
    cache: [Option<(Section, Gp)>; 2],
}

impl GpLearner {
    /// A GP learner with the hyperparameters, mean function and nominal means of `cfg`.
    ///
    /// # Errors
    /// The config's [`LearnerConfig::check`] error.
    pub fn new(cfg: &LearnerConfig) -> Result<Self, LearnError> {
        cfg.check()?;
        Ok(Self {
            name: "gp",
            hyper: [cfg.gp_v, cfg.gp_omega],
            prior: [cfg.prior_v, cfg.prior_omega],
            fit: cfg.gp_fit,
            mean: cfg.gp_mean,
            restarts: cfg.gp_restarts,
            fit_max_points: cfg.gp_fit_max_points,
            max_points: cfg.gp_max_points,
            uncertainty: cfg.gp_uncertainty,
            prev: [Vec::new(), Vec::new()],
            live: [Vec::new(), Vec::new()],
            fitted: [None, None],
            counts: GpFitCounts::default(),
            cache: [None, None],
        })
    }

    /// The same learner reporting `name` from [`ActuatorLearner::name`] (default `gp`), for a
    /// registry that offers a configured variant under its own name (e.g. `gp-ml2`).
    pub fn with_name(mut self, name: &'static str) -> Self {
        self.name = name;
        self
    }

    /// How many ML-II fits succeeded, were skipped or fell back so far.
    pub fn fit_counts(&self) -> GpFitCounts {
        self.counts
    }

    /// The ML-II fit of one actuator for the current run, if one was made.
    pub fn ml2_fit(&self, axis: Axis) -> Option<&ml2::Ml2Fit> {
        self.fitted[axis.index()].as_ref()
    }

    /// The hyperparameters of one actuator for the current run (fitting them first with
    /// [`GpFit::Ml2`]).
    ///
    /// # Errors
    /// As [`linear_fit`].
    pub fn hyper(&mut self, axis: Axis) -> Result<GpHyper, LearnError> {
        let i = axis.index();
        if self.fit == GpFit::Fixed {
            return Ok(self.hyper[i]);
        }
        if self.fitted[i].is_none() {
            let all: Vec<(Vector2<f64>, f64)> = self.prev[i].iter().map(|p| (p.x, p.y)).collect();
            let train = thin(all, self.fit_max_points);
            let w = mean_weights(self.mean, &self.prior[i], &train)?;
            let resid: Vec<(Vector2<f64>, f64)> =
                train.iter().map(|(x, y)| (*x, y - w.dot(x))).collect();
            let fit = match ml2::Ml2Bounds::for_data(&resid) {
                Some(b) => ml2::fit_ml2(
                    &self.hyper[i],
                    &resid,
                    &b,
                    self.restarts,
                    &ml2::default_settings(),
                ),
                // Only for an empty set: the points were checked when observed.
                None => ml2::Ml2Fit::kept(&self.hyper[i], ml2::Ml2Outcome::TooFewPoints),
            };
            match fit.outcome {
                ml2::Ml2Outcome::Fitted => self.counts.fitted += 1,
                ml2::Ml2Outcome::TooFewPoints => self.counts.too_few_points += 1,
                ml2::Ml2Outcome::Failed => self.counts.fallbacks += 1,
            }
            self.fitted[i] = Some(fit);
        }
        Ok(self.fitted[i].map_or(self.hyper[i], |f| f.hyper))
    }

    /// The GP of one actuator for the section of `query` (fitted or from the cache).
    ///
    /// # Errors
    /// As [`Gp::fit`] and [`linear_fit`].
    pub fn gp(&mut self, query: &ModelQuery, axis: Axis) -> Result<&Gp, LearnError> {
        let i = axis.index();
        let section = query.section();
        let hit = matches!(&self.cache[i], Some((s, _)) if *s == section);
        if !hit {
            let hyper = self.hyper(axis)?;
            let prev = &self.prev[i];
            let has_vertices = prev.iter().any(|p| p.vertex.is_some());
            let selected: Vec<(Vector2<f64>, f64)> = match section {
                Section::Vertices(v0, v1) if has_vertices => prev
                    .iter()
                    .filter(|p| p.vertex.is_some_and(|v| v0 <= v && v < v1))
                    .map(|p| (p.x, p.y))
                    .collect(),
                _ => prev.iter().map(|p| (p.x, p.y)).collect(),
            };
            let train = thin(selected, self.max_points);
            let w = mean_weights(self.mean, &self.prior[i], &train)?;
            let gp = Gp::fit(&hyper, w, &train)?.with_uncertainty(self.uncertainty);
            self.cache[i] = Some((section, gp));
        }
        match &self.cache[i] {
            Some((_, gp)) => Ok(gp),
            None => unreachable!("cache filled above"),
        }
    }
}

/// At most `max` points, evenly spaced in the original order.
fn thin(points: Vec<(Vector2<f64>, f64)>, max: usize) -> Vec<(Vector2<f64>, f64)> {
    let n = points.len();
    if n <= max {
        return points;
    }
    (0..max).map(|j| points[j * n / max]).collect()
}

impl ActuatorLearner for GpLearner {
    fn name(&self) -> &'static str {
        self.name
    }

    fn start_run(&mut self) {
        for l in &mut self.live {
            l.clear();
        }
    }

    fn observe(&mut self, sample: &ActuatorSample) -> Result<(), LearnError> {
        for (x, y) in [sample.v, sample.omega].into_iter().flatten() {
            if !(x.iter().all(|v| v.is_finite()) && y.is_finite()) {
                return Err(LearnError::NonFinite {
                    what: "live sample",
                });
            }
        }
        for axis in Axis::BOTH {
            if let Some((x, y)) = sample.axis(axis) {
                self.live[axis.index()].push(GpPoint {
                    x,
                    y,
                    vertex: sample.vertex,
                });
            }
        }
        Ok(())
    }

    fn model(&mut self, query: &ModelQuery) -> Result<RobotModel, LearnError> {
        let mut out = [ActuatorModel::certain(Vector2::zeros(), 0.0); 2];
        for axis in Axis::BOTH {
            let i = axis.index();
            let xstar = self.live[i].last().map_or_else(Vector2::zeros, |p| p.x);
            let mode = self.uncertainty;
            out[i] = self.gp(query, axis)?.local_model(&xstar, mode);
        }
        Ok(RobotModel {
            v: out[0],
            omega: out[1],
        })
    }

    fn finish_run(&mut self) {
        for i in 0..2 {
            self.prev[i] = std::mem::take(&mut self.live[i]);
            self.cache[i] = None;
            self.fitted[i] = None;
        }
    }

    fn predictor(&mut self, query: &ModelQuery, axis: Axis) -> Result<Predictor<'_>, LearnError> {
        Ok(Predictor::Gp(self.gp(query, axis)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hyper(l0: f64, l1: f64) -> GpHyper {
        GpHyper {
            length_scales: [l0, l1],
            signal_var: 1.0,
            noise_var: 0.1,
        }
    }

    /// Two training points, everything by hand: $K_y = [[1.1, c], [c, 1.1]]$ with
    /// $c = e^{-1/2}$; at $x_\* = [0.5, 0]$, $k_\* = e^{-1/8}[1, 1]$, so
    /// $\mu = e^{-1/8}(3.3 - 3c)/(1.21 - c^2)$ for $y = [1, 2]$ and
    /// $\sigma^2 = 1.1 - 2e^{-1/4}/(1.1 + c)$.
    #[test]
    fn two_point_known_answer() {
        let pts = [(Vector2::new(0.0, 0.0), 1.0), (Vector2::new(1.0, 0.0), 2.0)];
        let gp = Gp::fit(&hyper(1.0, 1.0), Vector2::zeros(), &pts).unwrap();
        let c = (-0.5f64).exp();
        let (m, v) = gp.predict(&Vector2::new(0.5, 0.0));
        let m_hand = (-0.125f64).exp() * (3.3 - 3.0 * c) / (1.21 - c * c);
        let v_hand = 1.1 - 2.0 * (-0.25f64).exp() / (1.1 + c);
        assert!((m - m_hand).abs() < 1e-14, "{m} vs {m_hand}");
        assert!((v - v_hand).abs() < 1e-14, "{v} vs {v_hand}");
        // Far from data: the prior (mean function 0, variance σf² + σn²).
        let (m, v) = gp.predict(&Vector2::new(50.0, 0.0));
        assert!(m.abs() < 1e-12 && (v - 1.1).abs() < 1e-12);
    }

    /// Three points with ARD length scales [1, 2] and a nominal mean: solved by Cramer's rule
    /// written out here.
    #[test]
    fn three_point_ard_with_mean_known_answer() {
        let w0 = Vector2::new(2.0, -1.0);
        let xs = [
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(0.0, 2.0),
        ];
        let ys = [0.5, 2.5, -1.0];
        let pts: Vec<_> = xs.iter().zip(ys).map(|(x, y)| (*x, y)).collect();
        let gp = Gp::fit(&hyper(1.0, 2.0), w0, &pts).unwrap();
        // k between points: d² = Δx0²/1 + Δx1²/4.
        let k = |a: &Vector2<f64>, b: &Vector2<f64>| {
            (-0.5 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) / 4.0)).exp()
        };
        let mut ky = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                ky[i][j] = k(&xs[i], &xs[j]) + if i == j { 0.1 } else { 0.0 };
            }
        }
        let det3 = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let solve = |b: [f64; 3]| {
            let d = det3(&ky);
            let mut out = [0.0; 3];
            for (c, o) in out.iter_mut().enumerate() {
                let mut m = ky;
                for r in 0..3 {
                    m[r][c] = b[r];
                }
                *o = det3(&m) / d;
            }
            out
        };
        let resid = [
            ys[0] - w0.dot(&xs[0]),
            ys[1] - w0.dot(&xs[1]),
            ys[2] - w0.dot(&xs[2]),
        ];
        let alpha = solve(resid);
        let xstar = Vector2::new(0.4, 0.7);
        let ks = [k(&xstar, &xs[0]), k(&xstar, &xs[1]), k(&xstar, &xs[2])];
        let m_hand = w0.dot(&xstar) + (0..3).map(|i| ks[i] * alpha[i]).sum::<f64>();
        let kinv_ks = solve(ks);
        let v_hand = 1.0 + 0.1 - (0..3).map(|i| ks[i] * kinv_ks[i]).sum::<f64>();
        let (m, v) = gp.predict(&xstar);
        assert!((m - m_hand).abs() < 1e-12, "{m} vs {m_hand}");
        assert!((v - v_hand).abs() < 1e-12, "{v} vs {v_hand}");
        // The mean gradient against central differences.
        let g = gp.mean_grad(&xstar);
        let h = 1e-6;
        for d in 0..2 {
            let mut e = Vector2::zeros();
            e[d] = h;
            let fd = (gp.predict(&(xstar + e)).0 - gp.predict(&(xstar - e)).0) / (2.0 * h);
            assert!((g[d] - fd).abs() < 1e-8, "d={d}: {} vs {fd}", g[d]);
        }
    }

    /// Training points on a curve in the plane, for the covariance tests.
    fn curve_points(n: usize) -> Vec<(Vector2<f64>, f64)> {
        (0..n)
            .map(|i| {
                let t = i as f64 / n as f64;
                let x = Vector2::new(0.6 * (4.0 * t).sin(), 0.3 * (7.0 * t).cos() + 0.1 * t);
                (x, 1.5 * x[0] - 2.0 * x[1] + 0.2 * (3.0 * x[0]).sin())
            })
            .collect()
    }

    /// An independent dense reference for the GP posterior: $K_y^{-1}$ by matrix inversion,
    /// with the hyperparameters of the uncertainty tests.
    struct DenseReference {
        pts: Vec<(Vector2<f64>, f64)>,
        inv_ls2: [f64; 2],
        kinv: DMatrix<f64>,
    }

    impl DenseReference {
        fn k(&self, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
            kernel(0.3, &self.inv_ls2, a, b)
        }

        /// The posterior covariance of the latent $f$ between `a` and `b`.
        fn posterior_cov(&self, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
            let n = self.pts.len();
            let ka = DVector::from_iterator(n, self.pts.iter().map(|p| self.k(a, &p.0)));
            let kb = DVector::from_iterator(n, self.pts.iter().map(|p| self.k(b, &p.0)));
            self.k(a, b) - ka.dot(&(&self.kinv * kb))
        }
    }

    /// The GP fitted on `n` curve points and its dense reference.
    fn dense_reference(n: usize) -> (Gp, DenseReference) {
        let hyp = GpHyper {
            length_scales: [0.4, 0.25],
            signal_var: 0.3,
            noise_var: 0.02,
        };
        let pts = curve_points(n);
        let gp = Gp::fit(&hyp, Vector2::new(1.0, -1.0), &pts).unwrap();
        let inv_ls2 = [1.0 / 0.16, 1.0 / 0.0625];
        let mut ky = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                ky[(i, j)] =
                    kernel(0.3, &inv_ls2, &pts[i].0, &pts[j].0) + if i == j { 0.02 } else { 0.0 };
            }
        }
        let kinv = ky.try_inverse().unwrap();
        (gp, DenseReference { pts, inv_ls2, kinv })
    }

    /// The latent value and gradient covariance against an independent dense computation:
    /// the joint posterior covariance of $f$ at $\mathbf x \pm h\mathbf e_d$ with $K_y^{-1}$ by
    /// matrix inversion, turned into the covariance of central differences (error O(h²)).
    #[test]
    fn gradient_covariance_matches_dense_finite_differences() {
        let (gp, dense) = dense_reference(25);
        let inv_ls2 = dense.inv_ls2;
        let post = |a: &Vector2<f64>, b: &Vector2<f64>| dense.posterior_cov(a, b);
        let h = 1e-4;
        for x in [
            Vector2::new(0.1, 0.2),
            Vector2::new(0.5, -0.2),
            Vector2::new(2.0, 1.0),
        ] {
            let (latent, g) = gp.latent_value_and_grad_cov(&x);
            assert!((latent - post(&x, &x)).abs() < 1e-10, "{latent}");
            let e = [Vector2::new(h, 0.0), Vector2::new(0.0, h)];
            for d in 0..2 {
                for f in 0..2 {
                    let fd = (post(&(x + e[d]), &(x + e[f]))
                        - post(&(x + e[d]), &(x - e[f]))
                        - post(&(x - e[d]), &(x + e[f]))
                        + post(&(x - e[d]), &(x - e[f])))
                        / (4.0 * h * h);
                    let scale = g.amax().max(1e-3);
                    assert!(
                        (g[(d, f)] - fd).abs() < 1e-4 * scale,
                        "x={x:?} ({d},{f}): {} vs {fd}",
                        g[(d, f)]
                    );
                }
            }
        }
        // Far from data: the prior, σf² Λ⁻¹.
        let (latent, g) = gp.latent_value_and_grad_cov(&Vector2::new(40.0, 40.0));
        assert!((latent - 0.3).abs() < 1e-12);
        assert!((g - Matrix2::new(0.3 * inv_ls2[0], 0.0, 0.0, 0.3 * inv_ls2[1])).amax() < 1e-12);
    }

    /// The correlated horizon variances against the closed form $\mathrm{Var}\,e_m = dt^2
    /// (\mathbf g^T C\mathbf g + \sigma_n^2\|\mathbf g\|^2)$, $g_i = \prod_{i<l<m} a_l$, with
    /// $C$ from a dense inverse; and, for regressors far apart (no correlation), the white-noise
    /// recursion of `noise`.
    #[test]
    fn horizon_variances_match_the_closed_form() {
        let (gp, dense) = dense_reference(20);
        let post = |a: &Vector2<f64>, b: &Vector2<f64>| dense.posterior_cov(a, b);
        let dt = 0.1;
        let xs: Vec<_> = (0..12)
            .map(|j| Vector2::new(0.2 + 0.03 * j as f64, 0.1 - 0.02 * j as f64))
            .collect();
        let a: Vec<_> = (0..12).map(|j| 0.8 + 0.01 * j as f64).collect();
        let mut var = Vec::new();
        gp.horizon_variances(&xs, &a, dt, &mut var);
        assert_eq!(var.len(), 12);
        for m in 1..=12 {
            let g: Vec<f64> = (0..m).map(|i| a[i + 1..m].iter().product()).collect();
            let mut want = 0.0;
            for i in 0..m {
                for j in 0..m {
                    want += g[i] * g[j] * post(&xs[i], &xs[j]);
                }
                want += g[i] * g[i] * 0.02;
            }
            want *= dt * dt;
            assert!(
                (var[m - 1] - want).abs() < 1e-10 * want.max(1e-6),
                "m={m}: {} vs {want}",
                var[m - 1]
            );
        }
        // Correlation makes a horizon in one region more uncertain than white noise would.
        let mut white = 0.0;
        for (x, am) in xs.iter().zip(&a) {
            white = am * am * white + dt * dt * gp.predict(x).1;
        }
        assert!(var[11] > white, "{} vs {white}", var[11]);
        // Regressors 50 length scales apart: no correlation, the white-noise recursion.
        let far: Vec<_> = (0..5)
            .map(|j| Vector2::new(20.0 * j as f64, -20.0 * j as f64))
            .collect();
        gp.horizon_variances(&far, &a, dt, &mut var);
        let mut p = 0.0;
        for (m, x) in far.iter().enumerate() {
            p = a[m] * a[m] * p + dt * dt * gp.predict(x).1;
            assert!((var[m] - p).abs() < 1e-14, "{m}: {} vs {p}", var[m]);
        }
    }

    /// `noise` is the white-noise model of before; `weights` hands out the gradient's covariance
    /// and keeps the one-step predictive variance at the operating point at least the GP's,
    /// equal to it where the latent variance covers the gradient's share.
    #[test]
    fn local_model_in_both_modes() {
        let hyp = GpHyper {
            length_scales: [0.4, 0.25],
            signal_var: 0.3,
            noise_var: 0.02,
        };
        let gp = Gp::fit(&hyp, Vector2::new(1.0, -1.0), &curve_points(40)).unwrap();
        let mut equal = 0;
        for x in [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.05, 0.02),
            Vector2::new(0.3, 0.25),
            Vector2::new(0.6, -0.3),
            Vector2::new(1.5, 0.5),
        ] {
            let (mu_var, grad) = (gp.predict(&x).1, gp.mean_grad(&x));
            let a = gp.local_model(&x, GpUncertainty::Noise);
            assert_eq!(a, ActuatorModel::certain(grad, mu_var));
            let b = gp.local_model(&x, GpUncertainty::Weights);
            assert!(b.is_valid(), "{b:?}");
            assert_eq!(b.w, grad);
            assert_eq!(b.w_cov, gp.latent_value_and_grad_cov(&x).1);
            assert!(b.noise_var >= hyp.noise_var);
            let one_step = x.dot(&(b.w_cov * x)) + b.noise_var;
            assert!(one_step >= mu_var - 1e-12, "{x:?}: {one_step} < {mu_var}");
            if (one_step - mu_var).abs() < 1e-12 {
                equal += 1;
            }
        }
        // At the origin the gradient explains nothing, so there at least the two agree.
        assert!(equal >= 1);
    }

    #[test]
    fn learner_trains_on_previous_run_section_only() {
        let cfg = LearnerConfig::default();
        let mut l = GpLearner::new(&cfg).unwrap();
        l.start_run();
        for k in 0..20u32 {
            let s = ActuatorSample {
                vertex: Some(k),
                v: None,
                omega: Some((Vector2::new(0.1 * k as f64, 0.0), 1.0)),
            };
            l.observe(&s).unwrap();
        }
        // Live data are not used in the same run.
        let q = ModelQuery {
            vertex: Some(5),
            upcoming: 4,
        };
        assert_eq!(l.gp(&q, Axis::Omega).unwrap().len(), 0);
        l.finish_run();
        l.start_run();
        assert_eq!(l.gp(&q, Axis::Omega).unwrap().len(), 5);
        assert_eq!(l.gp(&q, Axis::V).unwrap().len(), 0);
        let m = l.model(&q).unwrap();
        assert!(m.omega.is_valid() && m.omega.noise_var >= cfg.gp_omega.noise_var);
        assert_eq!(
            thin((0..10).map(|i| (Vector2::zeros(), i as f64)).collect(), 4)
                .iter()
                .map(|p| p.1)
                .collect::<Vec<_>>(),
            vec![0.0, 2.0, 5.0, 7.0]
        );
    }

    /// `gp_uncertainty = "weights"` reaches the model handed to the controller: a weight
    /// covariance where `noise` has none, the same weights.
    #[test]
    fn learner_hands_out_weight_covariance_with_weights_mode() {
        let mut models = Vec::new();
        for mode in [GpUncertainty::Noise, GpUncertainty::Weights] {
            let cfg = LearnerConfig {
                gp_uncertainty: mode,
                ..LearnerConfig::default()
            };
            let mut l = GpLearner::new(&cfg).unwrap();
            l.start_run();
            for k in 0..40u32 {
                let x = Vector2::new(0.3 + 0.05 * (0.3 * k as f64).sin(), 0.25);
                let s = ActuatorSample {
                    vertex: Some(k),
                    v: None,
                    omega: Some((x, cfg.prior_omega.w0.dot(&x) * 0.7)),
                };
                l.observe(&s).unwrap();
            }
            l.finish_run();
            l.start_run();
            l.observe(&ActuatorSample {
                vertex: Some(5),
                v: None,
                omega: Some((Vector2::new(0.3, 0.25), 0.0)),
            })
            .unwrap();
            let q = ModelQuery {
                vertex: Some(5),
                upcoming: 20,
            };
            models.push(l.model(&q).unwrap().omega);
        }
        assert_eq!(models[0].w, models[1].w);
        assert_eq!(models[0].w_cov, Matrix2::zeros());
        assert!(models[1].w_cov.trace() > 0.0 && models[1].is_valid());
        assert!(models[1].noise_var <= models[0].noise_var);
    }

    /// Each mean option on data from an exact linear model far from the prior: `linear-fit`
    /// recovers the model's weights (up to the 2-point prior's pull), `zero` and `prior` keep
    /// their weights; ML-II fits once per run (counted) and `fixed` never does.
    #[test]
    fn mean_options_and_ml2_in_the_learner() {
        let w_true = Vector2::new(0.5, -4.0);
        let mut run = Vec::new();
        for k in 0..60u32 {
            let x = Vector2::new((0.3 * k as f64).sin(), 0.4 * (0.17 * k as f64).cos());
            run.push(ActuatorSample {
                vertex: Some(k),
                v: None,
                omega: Some((x, w_true.dot(&x))),
            });
        }
        let q = ModelQuery {
            vertex: Some(10),
            upcoming: 30,
        };
        let mut weights = Vec::new();
        for (fit, mean) in [
            (GpFit::Fixed, GpMean::Prior),
            (GpFit::Fixed, GpMean::Zero),
            (GpFit::Fixed, GpMean::LinearFit),
            (GpFit::Ml2, GpMean::LinearFit),
        ] {
            let cfg = LearnerConfig {
                gp_fit: fit,
                gp_mean: mean,
                ..LearnerConfig::default()
            };
            let mut l = GpLearner::new(&cfg).unwrap().with_name("gp-variant");
            assert_eq!(l.name(), "gp-variant");
            l.start_run();
            for s in &run {
                l.observe(s).unwrap();
            }
            l.finish_run();
            l.start_run();
            let gp = l.gp(&q, Axis::Omega).unwrap();
            assert_eq!(gp.len(), 31);
            weights.push(*gp.mean_weights());
            let hyper = *gp.hyper();
            let counts = l.fit_counts();
            match fit {
                GpFit::Fixed => {
                    assert_eq!(counts, GpFitCounts::default());
                    assert_eq!(hyper, cfg.gp_omega);
                }
                GpFit::Ml2 => {
                    // ω fitted on 60 points; v has no points (too few, counted).
                    assert_eq!(counts.fitted, 1);
                    let f = l.ml2_fit(Axis::Omega).unwrap();
                    assert!(f.lml >= f.lml_hand_set, "{f:?}");
                    assert_eq!(hyper, f.hyper);
                    l.gp(&q, Axis::V).unwrap();
                    assert_eq!(l.fit_counts().too_few_points, 1);
                }
            }
        }
        assert_eq!(weights[0], LearnerConfig::default().prior_omega.w0);
        assert_eq!(weights[1], Vector2::zeros());
        // Ridge towards w0 with Λ0 = 2 E[xxᵀ], on the 31 section points (unit weights).
        let p = LearnerConfig::default().prior_omega;
        let (mut xtx, mut xty) = (
            p.second_moment * LINEAR_FIT_PRIOR_STRENGTH,
            Vector2::zeros(),
        );
        xty += xtx * p.w0;
        for s in &run[10..41] {
            let (x, y) = s.omega.unwrap();
            xtx += x * x.transpose();
            xty += x * y;
        }
        let ridge = xtx.try_inverse().unwrap() * xty;
        assert!(
            (weights[2] - ridge).norm() < 1e-12,
            "{} vs {ridge}",
            weights[2]
        );
        assert!((weights[2] - w_true).norm() < 0.1, "{}", weights[2]);
        assert_eq!(weights[2], weights[3]);
    }
}
