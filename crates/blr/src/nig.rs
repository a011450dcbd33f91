//! The Normal-Inverse-Gamma distribution: prior, posterior (8)-(11), recursive update,
//! re-weighting (14)-(15), and marginal likelihood.

use nalgebra::{Cholesky, SMatrix, SVector};

use crate::{BlrError, StudentT, SuffStats, ln_gamma};

/// $NIG(\mathbf w, \sigma^2 \mid \mathbf w_N, V_N, a_N, b_N)$: $\mathbf w \mid \sigma^2 \sim
/// \mathcal N(\mathbf w_N, \sigma^2 V_N)$, $\sigma^2 \sim IG(a_N, b_N)$.
///
/// Invariants (kept by every constructor and update): $\Lambda = V^{-1}$ symmetric positive
/// definite, $a > 0$, $b > 0$, everything finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nig<const D: usize> {
    w: SVector<f64, D>,
    precision: SMatrix<f64, D, D>,
    cov: SMatrix<f64, D, D>,
    a: f64,
    b: f64,
}

fn symmetric<const D: usize>(m: &SMatrix<f64, D, D>) -> bool {
    let scale = m.amax().max(1e-300);
    (m - m.transpose()).amax() <= 1e-10 * scale
}

/// Cholesky of a symmetric matrix, or an error naming it.
fn chol<const D: usize>(
    m: &SMatrix<f64, D, D>,
    what: &'static str,
) -> Result<Cholesky<f64, nalgebra::Const<D>>, BlrError> {
    if !m.iter().all(|v| v.is_finite()) {
        return Err(BlrError::NonFinite { what });
    }
    if !symmetric(m) {
        return Err(BlrError::NotPositiveDefinite { what });
    }
    let c = Cholesky::new(*m).ok_or(BlrError::NotPositiveDefinite { what })?;
    // Reject numerically singular matrices: a tiny pivot makes V meaningless.
    let l = c.l_dirty();
    let max_diag = (0..D).map(|i| l[(i, i)]).fold(0.0, f64::max);
    // `l[(i, i)]` is finite here (the input was checked), so `<=` also rejects a zero pivot.
    if (0..D).any(|i| l[(i, i)] <= 1e-12 * max_diag) {
        return Err(BlrError::NotPositiveDefinite { what });
    }
    Ok(c)
}

fn positive(name: &'static str, value: f64) -> Result<f64, BlrError> {
    if !value.is_finite() {
        return Err(BlrError::NonFinite { what: name });
    }
    if value <= 0.0 {
        return Err(BlrError::NonPositive { name, value });
    }
    Ok(value)
}

impl<const D: usize> Nig<D> {
    /// A NIG from its mean $\mathbf w_0$, covariance factor $V_0$ and shape/scale $a_0, b_0$.
    ///
    /// # Errors
    /// Non-finite entries, $V_0$ not symmetric positive definite, $a_0 \le 0$ or $b_0 \le 0$.
    pub fn new(
        w0: SVector<f64, D>,
        v0: SMatrix<f64, D, D>,
        a0: f64,
        b0: f64,
    ) -> Result<Self, BlrError> {
        if !w0.iter().all(|v| v.is_finite()) {
            return Err(BlrError::NonFinite {
                what: "prior mean w0",
            });
        }
        let c = chol(&v0, "V0")?;
        Self::from_parts(w0, c.inverse(), v0, a0, b0)
    }

    /// A NIG from its mean and precision $\Lambda = V^{-1}$.
    ///
    /// # Errors
    /// As [`Nig::new`], for $\Lambda$.
    pub fn from_precision(
        w: SVector<f64, D>,
        precision: SMatrix<f64, D, D>,
        a: f64,
        b: f64,
    ) -> Result<Self, BlrError> {
        if !w.iter().all(|v| v.is_finite()) {
            return Err(BlrError::NonFinite { what: "mean w" });
        }
        let c = chol(&precision, "precision")?;
        Self::from_parts(w, precision, c.inverse(), a, b)
    }

    fn from_parts(
        w: SVector<f64, D>,
        precision: SMatrix<f64, D, D>,
        cov: SMatrix<f64, D, D>,
        a: f64,
        b: f64,
    ) -> Result<Self, BlrError> {
        let a = positive("a", a)?;
        let b = positive("b", b)?;
        Ok(Self {
            w,
            precision: symmetrize(&precision),
            cov: symmetrize(&cov),
            a,
            b,
        })
    }

    /// The prior that counts as $N_0$ data points (SPEC §2): mean weights $\mathbf w_0$, prior
    /// noise variance $\sigma_0^2$, and the second moment $M = E[\mathbf x\mathbf x^T]$ of typical
    /// regressors, so that $V_0^{-1} = N_0 M$ (the precision $N_0$ such points would give),
    /// $a_0 = N_0/2$ and $b_0 = a_0\sigma_0^2$ (so $b_0/a_0 = \sigma_0^2$).
    ///
    /// # Errors
    /// $N_0 \le 0$, $\sigma_0^2 \le 0$, or $M$ not symmetric positive definite.
    pub fn from_strength(
        w0: SVector<f64, D>,
        sigma2: f64,
        n0: f64,
        second_moment: SMatrix<f64, D, D>,
    ) -> Result<Self, BlrError> {
        let n0 = positive("prior strength N0", n0)?;
        let sigma2 = positive("prior noise variance", sigma2)?;
        let a0 = n0 / 2.0;
        Self::from_precision(w0, second_moment * n0, a0, a0 * sigma2)
    }

    /// The posterior under a non-informative prior ($V_0^{-1} = 0$, $a_0 = b_0 = 0$): the NIG
    /// whose own statistics are `stats`. Proper only when $S_{xx}$ is positive definite and the
    /// result has $a, b > 0$.
    ///
    /// # Errors
    /// When the result would be improper.
    pub fn from_stats_noninformative(stats: &SuffStats<D>) -> Result<Self, BlrError> {
        let c = chol(&stats.xtlx, "X^T L X")?;
        let w = c.solve(&stats.xtly);
        let rss = stats.ytly - w.dot(&stats.xtly);
        Self::from_parts(w, stats.xtlx, c.inverse(), stats.sum_w / 2.0, rss / 2.0)
    }

    /// The pseudo-data this NIG is equivalent to under a non-informative prior:
    /// $S_{xx} = \Lambda$, $S_{xy} = \Lambda\mathbf w$, $S_{yy} = 2b + \mathbf w^T\Lambda\mathbf w$,
    /// $n = 2a$. Inverse of [`Nig::from_stats_noninformative`].
    pub fn as_pseudo_stats(&self) -> SuffStats<D> {
        let xtly = self.precision * self.w;
        SuffStats {
            xtlx: self.precision,
            xtly,
            ytly: 2.0 * self.b + self.w.dot(&xtly),
            sum_w: 2.0 * self.a,
        }
    }

    /// Mean weights $\mathbf w_N$.
    pub fn mean(&self) -> &SVector<f64, D> {
        &self.w
    }

    /// Covariance factor $V_N$ (the weights' covariance given $\sigma^2$ is $\sigma^2 V_N$).
    pub fn cov_factor(&self) -> &SMatrix<f64, D, D> {
        &self.cov
    }

    /// Precision $\Lambda_N = V_N^{-1}$.
    pub fn precision(&self) -> &SMatrix<f64, D, D> {
        &self.precision
    }

    /// Shape $a_N$.
    pub fn a(&self) -> f64 {
        self.a
    }

    /// Scale $b_N$.
    pub fn b(&self) -> f64 {
        self.b
    }

    /// Noise variance handed to the controller: $b_N/a_N$, the squared scale of the Student-t
    /// marginals (13). We use it rather than the posterior mean $b_N/(a_N - 1)$ of (12) because
    /// it is the quantity the weight covariance (13) is built on, it exists for every $a_N > 0$,
    /// and with $N_0 = 100$ ($a \ge 50$) the two differ by at most 2 %.
    pub fn noise_var(&self) -> f64 {
        self.b / self.a
    }

    /// Posterior mean of $\sigma^2$, $b_N/(a_N - 1)$, for $a_N > 1$ (eq. (12)).
    pub fn sigma2_mean(&self) -> Option<f64> {
        (self.a > 1.0).then(|| self.b / (self.a - 1.0))
    }

    /// Posterior variance of $\sigma^2$, $b_N^2/((a_N-1)^2(a_N-2))$, for $a_N > 2$.
    pub fn sigma2_variance(&self) -> Option<f64> {
        (self.a > 2.0).then(|| self.b * self.b / ((self.a - 1.0).powi(2) * (self.a - 2.0)))
    }

    /// Scale matrix of the weights' Student-t marginal (13), $\frac{b_N}{a_N} V_N$; the weight
    /// covariance handed to the controller.
    pub fn weight_cov(&self) -> SMatrix<f64, D, D> {
        self.cov * (self.b / self.a)
    }

    /// Degrees of freedom of the marginals, $2a_N$.
    pub fn dof(&self) -> f64 {
        2.0 * self.a
    }

    /// Posterior predictive of $y$ at `x`: $\mathcal T(\mathbf w_N^T\mathbf x,
    /// \frac{b_N}{a_N}(1 + \mathbf x^T V_N\mathbf x), 2a_N)$.
    pub fn predictive(&self, x: &SVector<f64, D>) -> StudentT {
        let quad = (x.transpose() * self.cov * x)[(0, 0)];
        StudentT {
            loc: self.w.dot(x),
            scale2: self.noise_var() * (1.0 + quad),
            dof: self.dof(),
        }
    }

    /// The posterior given weighted data with statistics `stats`, this NIG being the prior:
    /// eqs. (8)-(11),
    /// $\Lambda_N = \Lambda_0 + X^TLX$, $\mathbf w_N = \Lambda_N^{-1}(\Lambda_0\mathbf w_0 +
    /// X^TL\mathbf y)$, $a_N = a_0 + \mathrm{tr}L/2$, $b_N = b_0 + \tfrac12(\mathbf w_0^T\Lambda_0
    /// \mathbf w_0 + \mathbf y^TL\mathbf y - \mathbf w_N^T\Lambda_N\mathbf w_N)$.
    ///
    /// # Errors
    /// Non-finite statistics, or statistics no non-negatively weighted dataset can have.
    pub fn posterior(&self, stats: &SuffStats<D>) -> Result<Self, BlrError> {
        if !stats.is_finite() {
            return Err(BlrError::NonFinite {
                what: "sufficient statistics",
            });
        }
        let tol = 1e-9 * (1.0 + stats.sum_w.abs());
        if stats.sum_w < -tol {
            return Err(BlrError::InconsistentStats("negative sum of weights"));
        }
        let precision = self.precision + stats.xtlx;
        let c = chol(&precision, "posterior precision")?;
        let rhs = self.precision * self.w + stats.xtly;
        let w = c.solve(&rhs);
        // The quadratic form is a weighted residual sum of squares plus a prior term, both ≥ 0;
        // round-off can make it a hair negative when the data fit exactly.
        let prior_quad = self.w.dot(&(self.precision * self.w));
        let mut quad = prior_quad + stats.ytly - w.dot(&rhs);
        let scale = prior_quad.abs() + stats.ytly.abs() + 1.0;
        if quad < 0.0 {
            if quad < -1e-9 * scale {
                return Err(BlrError::InconsistentStats(
                    "negative residual sum of squares",
                ));
            }
            quad = 0.0;
        }
        let a = self.a + 0.5 * stats.sum_w.max(0.0);
        let b = self.b + 0.5 * quad;
        Self::from_parts(w, precision, c.inverse(), a, b)
    }

    /// Recursive one-point update with weight $l$: the same result as
    /// [`Nig::posterior`] of the one-point statistics, in rank-one form:
    /// $\Lambda\' = \Lambda + l\mathbf x\mathbf x^T$,
    /// $\mathbf w\' = \mathbf w + l V\'\mathbf x\\,r$, $a\' = a + l/2$,
    /// $b\' = b + \tfrac12\\, l r^2 / (1 + l\\,\mathbf x^TV\mathbf x)$, with $r = y - \mathbf w^T\mathbf x$.
    ///
    /// # Errors
    /// A non-finite point or a weight outside $[0, 1]$; the model is unchanged on error.
    pub fn update(&mut self, x: &SVector<f64, D>, y: f64, l: f64) -> Result<(), BlrError> {
        SuffStats::<D>::check_point(x, y, l)?;
        let vx = self.cov * x;
        let denom = 1.0 + l * x.dot(&vx);
        let r = y - self.w.dot(x);
        let precision = self.precision + (x * x.transpose()) * l;
        // V' by Sherman–Morrison (denominator ≥ 1, so this is well conditioned); Λ is updated
        // exactly, so the pair cannot drift apart by more than round-off per step.
        let cov = self.cov - (vx * vx.transpose()) * (l / denom);
        let w = self.w + vx * (l * r / denom);
        let b = self.b + 0.5 * l * r * r / denom;
        if !(w.iter().all(|v| v.is_finite()) && b.is_finite()) {
            return Err(BlrError::NonFinite {
                what: "updated posterior",
            });
        }
        self.w = w;
        self.precision = precision;
        // vx·vxᵀ is exactly symmetric in IEEE arithmetic (a·b = b·a), so V' stays symmetric.
        self.cov = cov;
        self.a += 0.5 * l;
        self.b = b;
        Ok(())
    }

    /// Re-weighting (14)-(15) that keeps the prior's strength at $N_0$ points:
    /// $V \leftarrow \frac{N_0+1}{N_0}V$, $a \leftarrow \frac{N_0}{N_0+1}a$,
    /// $b \leftarrow \frac{N_0}{N_0+1}b$, $\mathbf w$ unchanged — equivalent to rebuilding the
    /// model from its own statistics scaled by $N_0/(N_0+1)$ under a non-informative prior.
    ///
    /// # Errors
    /// $N_0 \le 0$ or non-finite.
    pub fn reweight(&mut self, n0: f64) -> Result<(), BlrError> {
        let n0 = positive("prior strength N0", n0)?;
        let c = n0 / (n0 + 1.0);
        self.cov /= c;
        self.precision *= c;
        self.a *= c;
        self.b *= c;
        Ok(())
    }

    /// One step of fast adaptation (Sec. IV-B.1): [`Nig::update`] with the newest live point at
    /// weight 1, then [`Nig::reweight`] with $N_0$, fused into one pass because it runs at every
    /// control step (the two-step form is what the proofs compare against).
    ///
    /// # Errors
    /// A non-finite point or $N_0 \le 0$; the model is unchanged on error.
    pub fn adapt(&mut self, x: &SVector<f64, D>, y: f64, n0: f64) -> Result<(), BlrError> {
        SuffStats::<D>::check_point(x, y, 1.0)?;
        let n0 = positive("prior strength N0", n0)?;
        let c = n0 / (n0 + 1.0);
        let vx = self.cov * x;
        let denom = 1.0 + x.dot(&vx);
        let r = y - self.w.dot(x);
        let gain = vx / denom;
        let w = self.w + gain * r;
        let b = (self.b + 0.5 * r * r / denom) * c;
        if !(w.iter().all(|v| v.is_finite()) && b.is_finite()) {
            return Err(BlrError::NonFinite {
                what: "adapted posterior",
            });
        }
        self.w = w;
        self.b = b;
        self.a = (self.a + 0.5) * c;
        self.precision = (self.precision + x * x.transpose()) * c;
        // vx·vxᵀ is exactly symmetric in IEEE arithmetic, so V stays symmetric.
        self.cov = (self.cov - vx * vx.transpose() / denom) / c;
        Ok(())
    }

    /// Fast adaptation with a *prior floor* $\phi \in [0, 1)$: [`Nig::adapt`], then, if the
    /// static prior's share of the model has fallen below $\phi$, as much of the prior added
    /// back as brings it to $\phi$.
    ///
    /// Why. Write the model as statistics $S_t = \alpha_t S_0 + D_t$: the static prior's
    /// pseudo-statistics $S_0$ ([`Nig::as_pseudo_stats`]) with share $\alpha_t$, plus the data
    /// $D_t$. Fast adaptation (14)-(15) is $S_{t+1} = c\,(S_t + s_t)$ with $c = N_0/(N_0+1)$ and
    /// $s_t$ the new point's statistics, so $\alpha_t = c^t$: the prior is forgotten like data.
    /// Along a direction of $\mathbf x$ that the data do not excite (a long straight: $\omega
    /// \approx \omega^{cmd} \approx 0$) nothing replaces it, and $V$ grows like $c^{-t}$
    /// (*prior windup*). The floor keeps
    /// $$\alpha_{t+1} = \max(c\,\alpha_t, \phi), \qquad S_{t+1} = c\,(S_t + s_t) +
    /// (\alpha_{t+1} - c\,\alpha_t)\,S_0,$$
    /// so $\Lambda_t \succeq \phi\Lambda_0$ and $V_t \preceq V_0/\phi$ whatever the data.
    /// It is a faithful variant: the data are weighted and forgotten exactly as in (14)-(15);
    /// while $c^t \ge \phi$ (the first $\ln\phi/\ln c$ steps of a run, 230 steps for
    /// $\phi = 0.1$, $N_0 = 100$) the result is bit for bit the paper's; afterwards the prior
    /// counts as $\phi N_0$ points next to the data's $N_0$, so under rich excitation the mean
    /// moves towards $\mathbf w_0$ by at most a share $\phi/(1+\phi)$ of its distance. The
    /// addition is (8)-(11) with the pseudo-data $\beta S_0$, $\beta = \alpha_{t+1} - c\,\alpha_t$.
    ///
    /// `prior` is the static prior, `share` its current share $\alpha_t$ (1 at the start of a
    /// run); returns $\alpha_{t+1}$. With $\phi = 0$ this is exactly [`Nig::adapt`].
    ///
    /// # Errors
    /// As [`Nig::adapt`], and $\phi$ outside $[0, 1)$; the model is unchanged on error.
    pub fn adapt_with_floor(
        &mut self,
        x: &SVector<f64, D>,
        y: f64,
        n0: f64,
        prior: &Self,
        floor: f64,
        share: f64,
    ) -> Result<f64, BlrError> {
        if !(0.0..1.0).contains(&floor) {
            return Err(BlrError::FloorOutOfRange(floor));
        }
        let mut next = *self;
        next.adapt(x, y, n0)?;
        let c = n0 / (n0 + 1.0);
        let decayed = share * c;
        if decayed >= floor {
            *self = next;
            return Ok(decayed);
        }
        let beta = floor - decayed;
        *self = next.posterior(&prior.as_pseudo_stats().scaled(beta))?;
        Ok(floor)
    }

    /// $\ln p(\mathcal D)$, the log marginal likelihood (evidence) of a weighted dataset under
    /// this NIG as the prior, with the weighted likelihood (4):
    /// $\ln\Gamma(a_N) - \ln\Gamma(a_0) + a_0\ln b_0 - a_N\ln b_N + \tfrac12(\ln|V_N| - \ln|V_0|) -
    /// \tfrac{\mathrm{tr}L}{2}\ln 2\pi$.
    ///
    /// # Errors
    /// As [`Nig::posterior`].
    pub fn log_marginal_likelihood(&self, stats: &SuffStats<D>) -> Result<f64, BlrError> {
        let post = self.posterior(stats)?;
        let ln_det = |m: &SMatrix<f64, D, D>| -> Result<f64, BlrError> {
            let c = chol(m, "precision")?;
            let l = c.l_dirty();
            Ok((0..D).map(|i| 2.0 * l[(i, i)].ln()).sum())
        };
        // ln|V| = −ln|Λ|.
        let half_ln_det_ratio = 0.5 * (ln_det(&self.precision)? - ln_det(&post.precision)?);
        // a_N − a_0 = tr L / 2, so the Gaussian normaliser (tr L / 2) ln 2π is (a_N − a_0) ln 2π.
        let normaliser = (post.a - self.a) * (2.0 * std::f64::consts::PI).ln();
        Ok(
            ln_gamma(post.a) - ln_gamma(self.a) + self.a * self.b.ln() - post.a * post.b.ln()
                + half_ln_det_ratio
                - normaliser,
        )
    }
}

fn symmetrize<const D: usize>(m: &SMatrix<f64, D, D>) -> SMatrix<f64, D, D> {
    (m + m.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    fn prior() -> Nig<2> {
        Nig::from_strength(
            Vector2::new(2.0, -2.0),
            0.04,
            100.0,
            Matrix2::new(1.0, 0.3, 0.3, 0.8),
        )
        .unwrap()
    }

    #[test]
    fn strength_prior_has_stated_parameters() {
        let p = prior();
        assert_eq!(p.a(), 50.0);
        assert!((p.noise_var() - 0.04).abs() < 1e-15);
        assert!((p.precision()[(0, 1)] - 30.0).abs() < 1e-12);
        assert!((p.cov_factor() * p.precision() - Matrix2::identity()).amax() < 1e-12);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let w = Vector2::new(0.0, 0.0);
        assert!(matches!(
            Nig::new(w, Matrix2::new(1.0, 2.0, 2.0, 1.0), 1.0, 1.0),
            Err(BlrError::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            Nig::new(w, Matrix2::identity(), 0.0, 1.0),
            Err(BlrError::NonPositive { .. })
        ));
        assert!(matches!(
            Nig::new(w, Matrix2::identity(), 1.0, -1.0),
            Err(BlrError::NonPositive { .. })
        ));
        assert!(matches!(
            Nig::new(Vector2::new(f64::NAN, 0.0), Matrix2::identity(), 1.0, 1.0),
            Err(BlrError::NonFinite { .. })
        ));
        let mut p = prior();
        let before = p;
        assert!(matches!(
            p.update(&Vector2::new(1.0, 0.0), 0.0, 1.5),
            Err(BlrError::WeightOutOfRange(_))
        ));
        assert!(matches!(
            p.update(&Vector2::new(1.0, f64::NAN), 0.0, 1.0),
            Err(BlrError::NonFinite { .. })
        ));
        assert_eq!(p, before);
    }

    #[test]
    fn evidence_of_one_point_is_the_predictive_density() {
        let p = prior();
        let x = Vector2::new(0.7, -0.2);
        let mut s = SuffStats::zero();
        s.add_point(&x, 1.3, 1.0).unwrap();
        let lml = p.log_marginal_likelihood(&s).unwrap();
        assert!((lml - p.predictive(&x).ln_pdf(1.3)).abs() < 1e-10, "{lml}");
    }

    /// Largest eigenvalue of a symmetric 2×2 matrix.
    fn lambda_max(m: &Matrix2<f64>) -> f64 {
        let (a, b, d) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
        0.5 * (a + d) + (0.25 * (a - d) * (a - d) + b * b).sqrt()
    }

    /// Zero excitation ($\mathbf x = 0$, only noise in $y$): without a floor the weight
    /// covariance factor grows like $(1 + 1/N_0)^t$; with floor $\phi$ it stays below
    /// $V_0/\phi$ at every step, and until $c^t < \phi$ the floored model is the paper's, bit
    /// for bit.
    #[test]
    fn prior_floor_bounds_the_covariance_under_zero_excitation() {
        let p = prior();
        for floor in [0.05f64, 0.2, 0.5] {
            let (mut plain, mut floored, mut share) = (p, p, 1.0);
            let t_star = floor.ln() / (100.0f64 / 101.0).ln();
            for t in 0..3000 {
                let y = 0.2 * ((t as f64) * 0.7).sin();
                plain.adapt(&Vector2::zeros(), y, 100.0).unwrap();
                share = floored
                    .adapt_with_floor(&Vector2::zeros(), y, 100.0, &p, floor, share)
                    .unwrap();
                // Λ ⪰ φΛ0 (the gap is positive semi-definite), i.e. V ⪯ V0/φ.
                let gap = floored.precision() - p.precision() * floor;
                let min_eig = 0.5 * (gap[(0, 0)] + gap[(1, 1)])
                    - (0.25 * (gap[(0, 0)] - gap[(1, 1)]).powi(2) + gap[(0, 1)].powi(2)).sqrt();
                assert!(
                    min_eig >= -1e-9 * lambda_max(p.precision()),
                    "t={t}: {gap:?}"
                );
                if (t as f64) + 1.0 < t_star {
                    assert_eq!(floored, plain, "t={t}");
                }
            }
            assert!(lambda_max(plain.cov_factor()) > 1e10 * lambda_max(p.cov_factor()));
            assert!(lambda_max(floored.cov_factor()) <= lambda_max(p.cov_factor()) / floor * 1.001);
            assert_eq!(share, floor);
        }
        let mut m = p;
        assert!(matches!(
            m.adapt_with_floor(&Vector2::zeros(), 0.0, 100.0, &p, 1.0, 1.0),
            Err(BlrError::FloorOutOfRange(_))
        ));
        assert_eq!(m, p);
    }

    /// Rich excitation: the floored mean differs from the paper's exactly by the prior's
    /// pull, $\mathbf w_f - \mathbf w_p = \Lambda_f^{-1}(\phi - c^t)\Lambda_0(\mathbf w_0 -
    /// \mathbf w_p)$ (both keep the same data statistics), which for $\phi = 0.05$ is under 2 %
    /// of the weights when the truth is 30 % away from the prior.
    #[test]
    fn prior_floor_leaves_a_richly_excited_estimate_nearly_unchanged() {
        let p = prior();
        let truth = p.mean() * 1.3;
        let floor = 0.05;
        let (mut plain, mut floored, mut share) = (p, p, 1.0);
        let c: f64 = 100.0 / 101.0;
        for t in 0..2000 {
            let tf = t as f64;
            let x = Vector2::new(
                (0.37 * tf).sin() + 0.5 * (1.3 * tf).cos(),
                (0.23 * tf).cos(),
            );
            let y = truth.dot(&x) + 0.2 * (2.9 * tf).sin();
            plain.adapt(&x, y, 100.0).unwrap();
            share = floored
                .adapt_with_floor(&x, y, 100.0, &p, floor, share)
                .unwrap();
        }
        let wp = *plain.mean();
        let wf = *floored.mean();
        let pull = floored.cov_factor() * p.precision() * (floor - c.powi(2000)) * (p.mean() - wp);
        assert!((wf - wp - pull).amax() < 1e-8, "{wf:?} {wp:?} {pull:?}");
        assert!((wf - wp).norm() < 0.02 * wp.norm(), "{wf:?} vs {wp:?}");
        assert!((wf - wp).norm() > 0.0);
    }
}
