//! First-order actuator identification: the least-squares fit of eq. (31)'s regression used to
//! derive the Warthog's parameters from the DRIVE logs (`docs/warthog.md`), and to check that
//! the simulated Warthog gives them back.
//!
//! For an actuator $y$ with command $u$, sampled every $dt$, the fit over lag $m$ is
//! $$\frac{y_{k+m} - y_k}{m\\,dt} = w_1 u_k + w_2 y_k + r_k,$$
//! by ordinary least squares over every pair $(k, k+m)$ inside one contiguous segment whose
//! command is held over the lag ($u_k = u_{k+1} = … = u_{k+m-1}$; never across a segment
//! boundary; pairs with a non-finite value or a command change are skipped and counted). With
//! $m = 1$ these are exactly the BLR regressors $[u_k, y_k]$. For a first-order lag held over
//! the $m$ steps, $y_{k+m} = a^m y_k + (1 - a^m) K u_k$, so
//! $$a^m = 1 + m\\,dt\\,w_2, \qquad K = \frac{w_1}{-w_2}, \qquad \tau = \frac{-dt}{\ln a}.$$
//! A lag $m > 1$ is for signals that are held between updates (the DRIVE speed, from 4–10 Hz
//! lidar odometry, is a step signal at 20 Hz).

use crate::error::SimError;

/// Result of [`fit_first_order`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrderFit {
    /// The regression weights $[w_1, w_2]$.
    pub w: [f64; 2],
    /// Steady-state gain $K = w_1 / (-w_2)$.
    pub gain: f64,
    /// Time constant $\tau$, s.
    pub tau: f64,
    /// Standard deviation of the residual $r_k$ (units of $y$ per s).
    pub residual_std: f64,
    /// Pairs used.
    pub samples: usize,
    /// Pairs skipped for a non-finite value.
    pub skipped: usize,
    /// Pairs skipped because the command changed within the lag (always 0 at lag 1).
    pub unheld: usize,
}

/// Fit the first-order model to `segments` of (command, response) samples taken every `dt`
/// seconds, with lag `lag` (see the [module docs](self)).
///
/// # Errors
/// [`SimError::InvalidSetting`] for a bad `dt` or `lag`, or a segment whose command and response
/// lengths differ; [`SimError::Identification`] when fewer than 10 pairs remain, the normal
/// equations are singular, or the fitted lag is not a stable first-order response
/// ($0 < a^m < 1$).
pub fn fit_first_order(
    segments: &[(&[f64], &[f64])],
    dt: f64,
    lag: usize,
) -> Result<FirstOrderFit, SimError> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(SimError::InvalidSetting {
            name: "dt",
            value: dt,
            reason: "must be positive and finite",
        });
    }
    if lag == 0 {
        return Err(SimError::InvalidSetting {
            name: "lag",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    let h = lag as f64 * dt;
    let pairs = || {
        segments.iter().flat_map(move |(u, y)| {
            (0..y.len().saturating_sub(lag)).map(move |k| {
                let held = u[k..k + lag].iter().all(|&x| x == u[k]);
                (held, u[k], y[k], (y[k + lag] - y[k]) / h)
            })
        })
    };
    for (u, y) in segments {
        if u.len() != y.len() {
            return Err(SimError::InvalidSetting {
                name: "segments",
                value: u.len() as f64,
                reason: "command and response must have the same length",
            });
        }
    }
    // Normal equations accumulated in one pass (two regressors).
    let (mut suu, mut suy, mut syy, mut su_t, mut sy_t, mut stt) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut n, mut skipped, mut unheld) = (0usize, 0usize, 0usize);
    for (held, u, y, t) in pairs() {
        if !(u.is_finite() && y.is_finite() && t.is_finite()) {
            skipped += 1;
            continue;
        }
        if !held {
            unheld += 1;
            continue;
        }
        suu += u * u;
        suy += u * y;
        syy += y * y;
        su_t += u * t;
        sy_t += y * t;
        stt += t * t;
        n += 1;
    }
    if n < 10 {
        return Err(SimError::Identification {
            reason: "fewer than 10 usable sample pairs",
        });
    }
    let det = suu * syy - suy * suy;
    let tolerance = 1e-12 * (suu * syy).max(f64::MIN_POSITIVE);
    if !det.is_finite() || det.abs() <= tolerance {
        return Err(SimError::Identification {
            reason: "command and response are collinear (singular normal equations)",
        });
    }
    let w1 = (syy * su_t - suy * sy_t) / det;
    let w2 = (suu * sy_t - suy * su_t) / det;
    let a_m = 1.0 + h * w2;
    if !(a_m > 0.0 && a_m < 1.0) {
        return Err(SimError::Identification {
            reason: "the fit is not a stable first-order lag (a outside (0, 1))",
        });
    }
    // Residual sum of squares from the same sums: Σr² = Σt² − w·Xᵀt.
    let rss = (stt - w1 * su_t - w2 * sy_t).max(0.0);
    let a = a_m.powf(1.0 / lag as f64);
    Ok(FirstOrderFit {
        w: [w1, w2],
        gain: w1 / -w2,
        tau: -dt / a.ln(),
        residual_std: (rss / (n - 2) as f64).sqrt(),
        samples: n,
        skipped,
        unheld,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noise-free first-order lag is recovered exactly, at lag 1 and with a held lag.
    #[test]
    fn exact_lag_is_recovered() {
        let (dt, k, tau): (f64, f64, f64) = (0.05, 0.4, 1.3);
        let a = (-dt / tau).exp();
        let mut u = Vec::new();
        let mut y = vec![0.0];
        for i in 0..400 {
            let cmd = if (i / 60) % 2 == 0 {
                1.0
            } else {
                -0.5 + 0.001 * i as f64
            };
            u.push(cmd);
            let next = a * y[i] + (1.0 - a) * k * cmd;
            y.push(next);
        }
        u.push(0.0);
        let fit = fit_first_order(&[(&u, &y)], dt, 1).unwrap();
        assert!(
            (fit.gain - k).abs() < 1e-9 && (fit.tau - tau).abs() < 1e-9,
            "{fit:?}"
        );
        assert!(fit.residual_std < 1e-6);
        // Lag 10 is exact only while the command is held over the 10 steps: close, not exact.
        let fit = fit_first_order(&[(&u, &y)], dt, 10).unwrap();
        assert!(
            (fit.gain - k).abs() < 0.02 && (fit.tau - tau).abs() < 0.1,
            "{fit:?}"
        );
    }

    #[test]
    fn bad_input_is_an_error() {
        let u = [1.0; 5];
        let y = [0.0, 0.1, 0.2, 0.3, 0.4];
        assert!(matches!(
            fit_first_order(&[(&u, &y)], 0.1, 1),
            Err(SimError::Identification { .. })
        ));
        assert!(fit_first_order(&[(&u, &y[..4])], 0.1, 1).is_err());
        assert!(fit_first_order(&[(&u, &y)], 0.0, 1).is_err());
        assert!(fit_first_order(&[(&u, &y)], 0.1, 0).is_err());
        let nan = [f64::NAN; 40];
        assert!(fit_first_order(&[(&nan, &nan)], 0.1, 1).is_err());
    }
}
