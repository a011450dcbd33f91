//! A small box-constrained quasi-Newton minimiser (projected L-BFGS, in the spirit of
//! L-BFGS-B) for the few hyperparameters of the GP.
//!
//! Iteration, for $\min f(\boldsymbol\theta)$ s.t. $\mathbf l \le \boldsymbol\theta \le
//! \mathbf u$:
//! 1. the *active set*: coordinates at a bound whose gradient points out of the box
//!    ($\theta_i = l_i, g_i > 0$ or $\theta_i = u_i, g_i < 0$); the projected gradient
//!    $\mathbf g^P$ is $\mathbf g$ with those entries zeroed. Stop when
//!    $\|\mathbf g^P\|\_\infty \le$ `gtol`;
//! 2. direction $\mathbf d = -H\mathbf g$ on the free coordinates by the L-BFGS two-loop recursion
//!    over the last `memory` pairs $(\mathbf s, \mathbf y)$ restricted to them (initial scaling
//!    $\mathbf s^T\mathbf y/\mathbf y^T\mathbf y$), zero on the active ones; steepest descent
//!    $-\mathbf g^P$ if that is not a descent direction;
//! 3. backtracking (halving) along the projected path $P(\boldsymbol\theta + t\mathbf d)$ until
//!    the Armijo condition $f_{new} \le f + 10^{-4}\\,\mathbf g^T(\boldsymbol\theta_{new} -
//!    \boldsymbol\theta)$ holds; if it fails, the memory is dropped and steepest descent tried
//!    once before giving up;
//! 4. a pair is stored only if $\mathbf s^T\mathbf y > 10^{-12}\|\mathbf s\|\|\mathbf y\|$ (keeps $H$
//!    positive definite); stop when the relative decrease of $f$ is below `ftol`.
//!
//! Every accepted step decreases $f$, so the result is never worse than the start.

/// Stopping rules of [`minimize_box`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxLbfgsSettings {
    /// Maximum number of iterations.
    pub max_iter: usize,
    /// Stop when $\|\mathbf g^P\|\_\infty \le$ `gtol`.
    pub gtol: f64,
    /// Stop when $(f_k - f_{k+1}) \le$ `ftol` $\cdot \max(|f_k|, |f_{k+1}|, 1)$.
    pub ftol: f64,
    /// Number of stored $(\mathbf s, \mathbf y)$ pairs.
    pub memory: usize,
}

impl Default for BoxLbfgsSettings {
    fn default() -> Self {
        Self {
            max_iter: 200,
            gtol: 1e-6,
            ftol: 1e-11,
            memory: 8,
        }
    }
}

/// Why [`minimize_box`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxLbfgsStatus {
    /// Projected gradient below `gtol`.
    GradientTolerance,
    /// Relative decrease below `ftol`.
    FunctionTolerance,
    /// No step decreased $f$ (at a point where the model is no longer useful).
    LineSearchFailed,
    /// `max_iter` reached.
    MaxIterations,
}

/// Result of [`minimize_box`].
#[derive(Debug, Clone, PartialEq)]
pub struct BoxLbfgsResult {
    /// The best point found (inside the bounds).
    pub x: Vec<f64>,
    /// $f$ there.
    pub f: f64,
    /// The gradient there.
    pub g: Vec<f64>,
    /// Iterations taken.
    pub iterations: usize,
    /// Number of evaluations of $f$.
    pub evaluations: usize,
    /// Why it stopped.
    pub status: BoxLbfgsStatus,
}

/// Minimises `f` (returning the value and writing the gradient, or `None` where it cannot be
/// evaluated) over the box `lo ≤ x ≤ hi` from `x0` (clamped into the box). A point where `f`
/// is `None` or not finite is treated as an infinitely bad trial step.
///
/// Returns `None` if `f` cannot be evaluated at the (clamped) start, or the dimensions of
/// `x0`, `lo` and `hi` differ, or a bound is not finite or `lo > hi`.
pub fn minimize_box<F>(
    mut f: F,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    settings: &BoxLbfgsSettings,
) -> Option<BoxLbfgsResult>
where
    F: FnMut(&[f64], &mut [f64]) -> Option<f64>,
{
    let n = x0.len();
    if lo.len() != n
        || hi.len() != n
        || lo
            .iter()
            .zip(hi)
            .any(|(l, h)| !(l.is_finite() && h.is_finite() && l <= h))
    {
        return None;
    }
    let clamp = |x: &mut [f64]| {
        for i in 0..n {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
    };
    let mut x: Vec<f64> = x0.to_vec();
    if x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    clamp(&mut x);
    let mut g = vec![0.0; n];
    let mut fx = f(&x, &mut g).filter(|v| v.is_finite())?;
    if g.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut evaluations = 1;
    let mut mem: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    let (mut xn, mut gn, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut status = BoxLbfgsStatus::MaxIterations;
    let mut iterations = 0;
    while iterations < settings.max_iter {
        // 1. Active set and projected gradient.
        let active: Vec<bool> = (0..n)
            .map(|i| (x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0))
            .collect();
        let pg_inf = (0..n)
            .filter(|&i| !active[i])
            .map(|i| g[i].abs())
            .fold(0.0, f64::max);
        if pg_inf <= settings.gtol {
            status = BoxLbfgsStatus::GradientTolerance;
            break;
        }
        iterations += 1;
        let mut steepest = mem.is_empty();
        let mut accepted = false;
        let mut f_trial = fx;
        for _attempt in 0..2 {
            // 2. Direction.
            if steepest {
                for i in 0..n {
                    d[i] = if active[i] { 0.0 } else { -g[i] };
                }
            } else {
                two_loop(&mem, &g, &active, &mut d);
                let slope: f64 = (0..n).map(|i| d[i] * g[i]).sum();
                if slope.is_nan() || slope >= 0.0 {
                    steepest = true;
                    for i in 0..n {
                        d[i] = if active[i] { 0.0 } else { -g[i] };
                    }
                }
            }
            // First steepest step: at most a unit move in the largest coordinate.
            let dmax = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let mut t = if steepest {
                1.0f64.min(1.0 / dmax)
            } else {
                1.0
            };
            // 3. Backtracking along the projected path.
            for _ in 0..40 {
                for i in 0..n {
                    xn[i] = x[i] + t * d[i];
                }
                clamp(&mut xn);
                let dec: f64 = (0..n).map(|i| g[i] * (xn[i] - x[i])).sum();
                let moved = (0..n).any(|i| xn[i] != x[i]);
                if !moved {
                    break;
                }
                evaluations += 1;
                if let Some(fv) = f(&xn, &mut gn)
                    && fv.is_finite()
                    && gn.iter().all(|v| v.is_finite())
                    && fv <= fx + 1e-4 * dec
                    && dec < 0.0
                {
                    f_trial = fv;
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if accepted || steepest {
                break;
            }
            mem.clear();
            steepest = true;
        }
        if !accepted {
            status = BoxLbfgsStatus::LineSearchFailed;
            break;
        }
        // 4. Memory update and function tolerance.
        let s: Vec<f64> = (0..n).map(|i| xn[i] - x[i]).collect();
        let y: Vec<f64> = (0..n).map(|i| gn[i] - g[i]).collect();
        let sy: f64 = s.iter().zip(&y).map(|(a, b)| a * b).sum();
        let ns = s.iter().map(|v| v * v).sum::<f64>().sqrt();
        let ny = y.iter().map(|v| v * v).sum::<f64>().sqrt();
        if sy > 1e-12 * ns * ny {
            if mem.len() == settings.memory.max(1) {
                mem.remove(0);
            }
            mem.push((s, y));
        }
        let fv_old = fx;
        x.copy_from_slice(&xn);
        g.copy_from_slice(&gn);
        fx = f_trial;
        if fv_old - fx <= settings.ftol * fv_old.abs().max(fx.abs()).max(1.0) {
            status = BoxLbfgsStatus::FunctionTolerance;
            break;
        }
    }
    Some(BoxLbfgsResult {
        x,
        f: fx,
        g,
        iterations,
        evaluations,
        status,
    })
}

/// $\mathbf d = -H\mathbf g$ on the free coordinates (L-BFGS two-loop recursion with the pairs
/// restricted to them), 0 on the active ones.
fn two_loop(mem: &[(Vec<f64>, Vec<f64>)], g: &[f64], active: &[bool], d: &mut [f64]) {
    let n = g.len();
    let dot =
        |a: &[f64], b: &[f64]| -> f64 { (0..n).filter(|&i| !active[i]).map(|i| a[i] * b[i]).sum() };
    let mut q: Vec<f64> = (0..n).map(|i| if active[i] { 0.0 } else { g[i] }).collect();
    let mut alphas = vec![0.0; mem.len()];
    for (k, (s, y)) in mem.iter().enumerate().rev() {
        let sy = dot(s, y);
        if sy <= 0.0 {
            continue;
        }
        let a = dot(s, &q) / sy;
        alphas[k] = a;
        for i in 0..n {
            if !active[i] {
                q[i] -= a * y[i];
            }
        }
    }
    let gamma = mem
        .last()
        .map(|(s, y)| {
            let yy = dot(y, y);
            if yy > 0.0 { dot(s, y) / yy } else { 1.0 }
        })
        .filter(|v| *v > 0.0 && v.is_finite())
        .unwrap_or(1.0);
    for v in q.iter_mut() {
        *v *= gamma;
    }
    for (k, (s, y)) in mem.iter().enumerate() {
        let sy = dot(s, y);
        if sy <= 0.0 {
            continue;
        }
        let b = dot(y, &q) / sy;
        for i in 0..n {
            if !active[i] {
                q[i] += (alphas[k] - b) * s[i];
            }
        }
    }
    for i in 0..n {
        d[i] = if active[i] { 0.0 } else { -q[i] };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock in the box [-2, 2] × [-2, 2]: unconstrained minimum (1, 1) inside.
    #[test]
    fn rosenbrock_inside_the_box() {
        let f = |x: &[f64], g: &mut [f64]| {
            let (a, b) = (x[0], x[1]);
            g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
            g[1] = 200.0 * (b - a * a);
            Some((1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2))
        };
        let s = BoxLbfgsSettings {
            max_iter: 500,
            gtol: 1e-9,
            ftol: 0.0,
            ..Default::default()
        };
        let r = minimize_box(f, &[-1.2, 1.0], &[-2.0, -2.0], &[2.0, 2.0], &s).unwrap();
        assert!(
            (r.x[0] - 1.0).abs() < 1e-6 && (r.x[1] - 1.0).abs() < 1e-6,
            "{r:?}"
        );
    }

    /// A quadratic whose minimum (3, -3) lies outside the box [-1, 1]²: the answer is the
    /// corner (1, -1), where both bounds are active.
    #[test]
    fn bound_constrained_quadratic() {
        let f = |x: &[f64], g: &mut [f64]| {
            g[0] = 2.0 * (x[0] - 3.0) + 0.5 * (x[1] + 3.0);
            g[1] = 2.0 * (x[1] + 3.0) + 0.5 * (x[0] - 3.0);
            let (u, v) = (x[0] - 3.0, x[1] + 3.0);
            Some(u * u + v * v + 0.5 * u * v)
        };
        let r = minimize_box(
            f,
            &[0.0, 0.0],
            &[-1.0, -1.0],
            &[1.0, 1.0],
            &BoxLbfgsSettings::default(),
        )
        .unwrap();
        assert_eq!(r.x, vec![1.0, -1.0]);
        assert_eq!(r.status, BoxLbfgsStatus::GradientTolerance);
    }

    #[test]
    fn bad_input_is_none_not_a_panic() {
        let f = |_: &[f64], _: &mut [f64]| Some(0.0);
        let s = BoxLbfgsSettings::default();
        assert!(minimize_box(f, &[0.0], &[1.0], &[0.0], &s).is_none());
        assert!(minimize_box(f, &[0.0, 1.0], &[0.0], &[1.0], &s).is_none());
        assert!(minimize_box(f, &[f64::NAN], &[0.0], &[1.0], &s).is_none());
        let never = |_: &[f64], _: &mut [f64]| None;
        assert!(minimize_box(never, &[0.5], &[0.0], &[1.0], &s).is_none());
    }
}
