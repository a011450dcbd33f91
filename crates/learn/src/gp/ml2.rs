//! Type-II maximum likelihood (ML-II) for the GP's hyperparameters.
//!
//! Parameters in log space, $\boldsymbol\theta = [\ln\ell_0, \ln\ell_1, \ln\sigma_f^2,
//! \ln\sigma_n^2]$ ([`theta_of`], [`hyper_of`]). For targets $\mathbf r$ (the outputs less the
//! mean function) and $K_y = K + \sigma_n^2 I = LL^T$, $\boldsymbol\alpha = K_y^{-1}\mathbf r$
//! (Rasmussen & Williams 2006, eqs. 5.8-5.9):
//! $$\ln p(\mathbf r\mid X,\boldsymbol\theta) = -\tfrac12\mathbf r^T\boldsymbol\alpha -
//! \textstyle\sum_i \ln L_{ii} - \tfrac n2\ln 2\pi,\qquad
//! \frac{\partial \ln p}{\partial\theta_j} = \tfrac12\\,\mathrm{tr}\big((\boldsymbol\alpha
//! \boldsymbol\alpha^T - K_y^{-1})\\,\partial K_y/\partial\theta_j\big),$$
//! with $\partial K_y/\partial\ln\sigma_f^2 = K$, $\partial K_y/\partial\ln\sigma_n^2 =
//! \sigma_n^2 I$ and $(\partial K_y/\partial\ln\ell_d)\_{ik} = K_{ik}(x_{id} - x_{kd})^2/\ell_d^2$.
//!
//! **Bounds** ([`Ml2Bounds::for_data`]), scaled by the data so that they hold in any units:
//! with $s_d$ the standard deviation of input $d$ (at least $10^{-3}$) and $v$ the mean square
//! of the targets (at least $10^{-12}$),
//! $\ell_d \in [0.05\\,s_d,\ 20\\,s_d]$ (from wiggles between neighbouring points to a function
//! that is linear across the data), $\sigma_f^2 \in [10^{-4}v,\ 10\\,v]$ and
//! $\sigma_n^2 \in [10^{-4}v,\ 10\\,v]$; the noise floor keeps the condition number of $K_y$
//! below about $n\cdot 10^5$.
//!
//! **Starts** ([`start`]): the hand-set hyperparameters (clamped into the bounds), then the
//! Halton points (bases 2, 3, 5, 7) $1, 2, \dots$ of the box in $\boldsymbol\theta$: a fixed,
//! deterministic grid. Each start is minimised by [`minimize_box`] on $-\ln p$; the best
//! optimum wins. When no start can be evaluated (a Cholesky failure at every start) the fit
//! reports [`Ml2Outcome::Failed`] and the caller keeps the hand-set values.

use nalgebra::{DMatrix, DVector, Vector2};

use super::optim::{BoxLbfgsSettings, BoxLbfgsStatus, minimize_box};
use crate::config::GpHyper;

/// Fewer training points than this: no fit (the hand-set values are kept).
pub const MIN_FIT_POINTS: usize = 10;

/// Log-space parameters $[\ln\ell_0, \ln\ell_1, \ln\sigma_f^2, \ln\sigma_n^2]$ of `h`.
pub fn theta_of(h: &GpHyper) -> [f64; 4] {
    [
        h.length_scales[0].ln(),
        h.length_scales[1].ln(),
        h.signal_var.ln(),
        h.noise_var.ln(),
    ]
}

/// The hyperparameters of log-space parameters `theta` (inverse of [`theta_of`]).
pub fn hyper_of(theta: &[f64; 4]) -> GpHyper {
    GpHyper {
        length_scales: [theta[0].exp(), theta[1].exp()],
        signal_var: theta[2].exp(),
        noise_var: theta[3].exp(),
    }
}

/// The log marginal likelihood and its gradient with respect to [`theta_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogMarginal {
    /// $\ln p(\mathbf r\mid X, \boldsymbol\theta)$.
    pub value: f64,
    /// $\partial\ln p/\partial\boldsymbol\theta$.
    pub grad: [f64; 4],
}

/// $\ln p(\mathbf r\mid X,\boldsymbol\theta)$ and its gradient (module docs) of the zero-mean
/// GP with hyperparameters `hyper` on `points` $(\mathbf x_i, r_i)$; the caller subtracts the
/// mean function first.
///
/// Returns `None` if a point or a hyperparameter is not finite (or not positive) or the
/// Cholesky of $K_y$ fails. An empty set gives 0 (the empty product).
pub fn log_marginal_likelihood(
    hyper: &GpHyper,
    points: &[(Vector2<f64>, f64)],
) -> Option<LogMarginal> {
    let ok = |v: f64| v.is_finite() && v > 0.0;
    if !(ok(hyper.length_scales[0])
        && ok(hyper.length_scales[1])
        && ok(hyper.signal_var)
        && ok(hyper.noise_var))
    {
        return None;
    }
    if points
        .iter()
        .any(|(x, y)| !(x.iter().all(|v| v.is_finite()) && y.is_finite()))
    {
        return None;
    }
    let n = points.len();
    let inv_ls2 = [
        1.0 / (hyper.length_scales[0] * hyper.length_scales[0]),
        1.0 / (hyper.length_scales[1] * hyper.length_scales[1]),
    ];
    let sf2 = hyper.signal_var;
    let sn2 = hyper.noise_var;
    let mut ky = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for j in 0..i {
            let (a, b) = (&points[i].0, &points[j].0);
            let (d0, d1) = (a[0] - b[0], a[1] - b[1]);
            let k = sf2 * (-0.5 * (d0 * d0 * inv_ls2[0] + d1 * d1 * inv_ls2[1])).exp();
            ky[(i, j)] = k;
            ky[(j, i)] = k;
        }
        ky[(i, i)] = sf2 + sn2;
    }
    let chol = nalgebra::Cholesky::new(ky.clone())?;
    let r = DVector::from_iterator(n, points.iter().map(|p| p.1));
    let alpha = chol.solve(&r);
    let l = chol.l_dirty();
    let log_det_half: f64 = (0..n).map(|i| l[(i, i)].ln()).sum();
    let value =
        -0.5 * r.dot(&alpha) - log_det_half - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    let kinv = chol.inverse();
    // W = ααᵀ − K_y⁻¹; ∂ln p/∂θ_j = ½ Σ_ik W_ik (∂K_y/∂θ_j)_ik, over the symmetric pairs.
    let mut g = [0.0; 4];
    for i in 0..n {
        let wii = alpha[i] * alpha[i] - kinv[(i, i)];
        g[2] += wii * sf2;
        g[3] += wii * sn2;
        for j in 0..i {
            let w = 2.0 * (alpha[i] * alpha[j] - kinv[(i, j)]);
            let k = ky[(i, j)];
            let (a, b) = (&points[i].0, &points[j].0);
            let (d0, d1) = (a[0] - b[0], a[1] - b[1]);
            g[0] += w * k * d0 * d0 * inv_ls2[0];
            g[1] += w * k * d1 * d1 * inv_ls2[1];
            g[2] += w * k;
        }
    }
    for v in &mut g {
        *v *= 0.5;
    }
    if !(value.is_finite() && g.iter().all(|v| v.is_finite())) {
        return None;
    }
    Some(LogMarginal { value, grad: g })
}

/// Box bounds on [`theta_of`] (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ml2Bounds {
    /// Lower bounds of $\boldsymbol\theta$.
    pub lo: [f64; 4],
    /// Upper bounds of $\boldsymbol\theta$.
    pub hi: [f64; 4],
}

impl Ml2Bounds {
    /// The data-scaled bounds of the module docs for targets `points` $(\mathbf x_i, r_i)$.
    /// Returns `None` for an empty set or a non-finite point.
    pub fn for_data(points: &[(Vector2<f64>, f64)]) -> Option<Self> {
        let n = points.len();
        if n == 0
            || points
                .iter()
                .any(|(x, y)| !(x.iter().all(|v| v.is_finite()) && y.is_finite()))
        {
            return None;
        }
        let nf = n as f64;
        let mut s = [0.0; 2];
        for (d, sd) in s.iter_mut().enumerate() {
            let mean = points.iter().map(|p| p.0[d]).sum::<f64>() / nf;
            let var = points.iter().map(|p| (p.0[d] - mean).powi(2)).sum::<f64>() / nf;
            *sd = var.sqrt().max(1e-3);
        }
        let v = (points.iter().map(|p| p.1 * p.1).sum::<f64>() / nf).max(1e-12);
        Some(Self {
            lo: [
                (0.05 * s[0]).ln(),
                (0.05 * s[1]).ln(),
                (1e-4 * v).ln(),
                (1e-4 * v).ln(),
            ],
            hi: [
                (20.0 * s[0]).ln(),
                (20.0 * s[1]).ln(),
                (10.0 * v).ln(),
                (10.0 * v).ln(),
            ],
        })
    }

    /// True if `theta` lies in the box.
    pub fn contains(&self, theta: &[f64; 4]) -> bool {
        (0..4).all(|i| self.lo[i] <= theta[i] && theta[i] <= self.hi[i])
    }
}

/// Start `j` of the fixed grid: `j = 0` is `hand_set` clamped into `bounds`, `j ≥ 1` the
/// Halton point $j$ (bases 2, 3, 5, 7) of the box.
pub fn start(j: usize, hand_set: &GpHyper, bounds: &Ml2Bounds) -> [f64; 4] {
    let mut t = theta_of(hand_set);
    if j == 0 {
        for (i, ti) in t.iter_mut().enumerate() {
            *ti = ti.clamp(bounds.lo[i], bounds.hi[i]);
        }
        return t;
    }
    for (i, base) in [2usize, 3, 5, 7].into_iter().enumerate() {
        t[i] = bounds.lo[i] + radical_inverse(j, base) * (bounds.hi[i] - bounds.lo[i]);
    }
    t
}

/// The van der Corput radical inverse of `j` in `base` (in $[0, 1)$).
fn radical_inverse(mut j: usize, base: usize) -> f64 {
    let (mut inv, mut f) = (0.0, 1.0 / base as f64);
    while j > 0 {
        inv += f * (j % base) as f64;
        j /= base;
        f /= base as f64;
    }
    inv
}

/// How an ML-II fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ml2Outcome {
    /// At least one start converged or improved; `hyper` is the best optimum.
    Fitted,
    /// Fewer than [`MIN_FIT_POINTS`] points: the hand-set values are kept.
    TooFewPoints,
    /// No start could be evaluated (or the data are not finite): the hand-set values are kept.
    Failed,
}

/// The result of [`fit_ml2`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ml2Fit {
    /// The hyperparameters to use (the hand-set ones unless [`Ml2Outcome::Fitted`]).
    pub hyper: GpHyper,
    /// Its log marginal likelihood (NaN if it could not be evaluated).
    pub lml: f64,
    /// The log marginal likelihood of the hand-set values (NaN if it could not be evaluated).
    pub lml_hand_set: f64,
    /// How it ended.
    pub outcome: Ml2Outcome,
    /// Starts whose optimisation could be run.
    pub starts_ok: usize,
    /// Starts that stopped at a tolerance (gradient or function), not at the iteration limit
    /// or a failed line search.
    pub starts_converged: usize,
}

impl Ml2Fit {
    /// The hand-set values kept, with `outcome` (log marginal likelihoods not evaluated: NaN).
    pub fn kept(hand_set: &GpHyper, outcome: Ml2Outcome) -> Self {
        Self {
            hyper: *hand_set,
            lml: f64::NAN,
            lml_hand_set: f64::NAN,
            outcome,
            starts_ok: 0,
            starts_converged: 0,
        }
    }
}

/// Settings of the optimiser used by [`fit_ml2`]: at most 100 iterations per start, projected
/// gradient $\le 10^{-5}$ (in units of $\ln p$ per unit of $\ln$ parameter), relative
/// decrease $\le 10^{-10}$.
pub fn default_settings() -> BoxLbfgsSettings {
    BoxLbfgsSettings {
        max_iter: 100,
        gtol: 1e-5,
        ftol: 1e-10,
        memory: 8,
    }
}

/// Maximises the log marginal likelihood of `points` $(\mathbf x_i, r_i)$ (mean already
/// subtracted) over `bounds` from `restarts` starts ([`start`]), with `settings`.
/// Never panics: bad data or a fit that fails everywhere give the hand-set values with
/// [`Ml2Outcome::Failed`].
pub fn fit_ml2(
    hand_set: &GpHyper,
    points: &[(Vector2<f64>, f64)],
    bounds: &Ml2Bounds,
    restarts: usize,
    settings: &BoxLbfgsSettings,
) -> Ml2Fit {
    let lml_hand_set = log_marginal_likelihood(hand_set, points).map_or(f64::NAN, |l| l.value);
    let keep = |outcome| Ml2Fit {
        lml: lml_hand_set,
        lml_hand_set,
        ..Ml2Fit::kept(hand_set, outcome)
    };
    if points.len() < MIN_FIT_POINTS {
        return keep(Ml2Outcome::TooFewPoints);
    }
    let neg = |t: &[f64], g: &mut [f64]| -> Option<f64> {
        let theta = [t[0], t[1], t[2], t[3]];
        let l = log_marginal_likelihood(&hyper_of(&theta), points)?;
        for (gi, li) in g.iter_mut().zip(l.grad) {
            *gi = -li;
        }
        Some(-l.value)
    };
    let mut best: Option<(f64, [f64; 4])> = None;
    let (mut ok, mut converged) = (0, 0);
    for j in 0..restarts.max(1) {
        let t0 = start(j, hand_set, bounds);
        let Some(r) = minimize_box(neg, &t0, &bounds.lo, &bounds.hi, settings) else {
            continue;
        };
        ok += 1;
        if matches!(
            r.status,
            BoxLbfgsStatus::GradientTolerance | BoxLbfgsStatus::FunctionTolerance
        ) {
            converged += 1;
        }
        let theta = [r.x[0], r.x[1], r.x[2], r.x[3]];
        if best.is_none_or(|(f, _)| r.f < f) {
            best = Some((r.f, theta));
        }
    }
    match best {
        Some((f, theta)) if f.is_finite() => Ml2Fit {
            hyper: hyper_of(&theta),
            lml: -f,
            lml_hand_set,
            outcome: Ml2Outcome::Fitted,
            starts_ok: ok,
            starts_converged: converged,
        },
        _ => keep(Ml2Outcome::Failed),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn halton_starts_are_inside_and_distinct() {
        let b = Ml2Bounds {
            lo: [-1.0, -2.0, -3.0, -4.0],
            hi: [1.0, 2.0, 3.0, 4.0],
        };
        let h = GpHyper {
            length_scales: [100.0, 0.5],
            signal_var: 1.0,
            noise_var: 1e-9,
        };
        let s0 = start(0, &h, &b);
        assert_eq!(s0, [1.0, 0.5f64.ln(), 0.0, -4.0]);
        assert_eq!(
            start(1, &h, &b),
            [0.0, -2.0 + 4.0 / 3.0, -3.0 + 6.0 * 0.2, -4.0 + 8.0 / 7.0]
        );
        for j in 1..20 {
            assert!(b.contains(&start(j, &h, &b)));
            assert_ne!(start(j, &h, &b), start(j + 1, &h, &b));
        }
    }

    #[test]
    fn bad_input_keeps_the_hand_set_values() {
        let h = GpHyper {
            length_scales: [0.3, 0.3],
            signal_var: 0.1,
            noise_var: 0.04,
        };
        let few: Vec<_> = (0..5).map(|i| (Vector2::new(i as f64, 0.0), 1.0)).collect();
        let b = Ml2Bounds::for_data(&few).unwrap();
        let f = fit_ml2(&h, &few, &b, 3, &default_settings());
        assert_eq!((f.outcome, f.hyper), (Ml2Outcome::TooFewPoints, h));
        let mut bad: Vec<_> = (0..20)
            .map(|i| (Vector2::new(i as f64, 0.0), 1.0))
            .collect();
        bad[3].1 = f64::NAN;
        assert!(Ml2Bounds::for_data(&bad).is_none());
        let f = fit_ml2(&h, &bad, &b, 3, &default_settings());
        assert_eq!((f.outcome, f.hyper), (Ml2Outcome::Failed, h));
        assert!(log_marginal_likelihood(&h, &bad).is_none());
    }
}
