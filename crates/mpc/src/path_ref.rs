//! What the controller needs from a path, read through the one geometry of the workspace.
//!
//! Paths are [`PathGeometry`] (`fastslow_dynamics::path`): the simulator's spline [`Path`] or an
//! analytic curve in a test. The end extension ([`PathGeometry::point_at`]), the lag/contouring
//! decomposition with its derivatives ([`lag_contouring`]) and the forward-only progress
//! ([`ProgressTracker`]) are the functions the simulator reports its lateral error with; this
//! module only rearranges their output into the form the QP assembly reads ([`PathErrors`]) and
//! adds the heading unwrapping and the path check the controller needs.

#[cfg(doc)]
use fastslow_dynamics::path::{Path, ProgressTracker};
use fastslow_dynamics::path::{PathGeometry, PathPoint, lag_contouring};
use nalgebra::Vector2;

use crate::error::MpcError;

/// Lag and contouring errors of a position against the reference at $d$, and their derivatives,
/// as the QP assembly reads them: [`fastslow_dynamics::LagContouring`] with the gradients in
/// $(x, y, d)$ gathered into arrays.
///
/// With tangent $\mathbf t$, left normal $\mathbf n$ and $\Delta = \mathbf p - \mathbf p^{ref}(d)$:
/// $e^l = \mathbf t^T\Delta$, $e^c = \mathbf n^T\Delta$ (positive left of the path),
/// $\partial e^l/\partial d = \sigma(\kappa e^c - 1)$,
/// $\partial e^c/\partial d = -\sigma\kappa e^l$ (parameter speed $\sigma$).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathErrors {
    /// Lag error $e^l$ (m).
    pub lag: f64,
    /// Contouring error $e^c$ (m).
    pub contouring: f64,
    /// $[\partial e^l/\partial x, \partial e^l/\partial y, \partial e^l/\partial d]$.
    pub d_lag: [f64; 3],
    /// $[\partial e^c/\partial x, \partial e^c/\partial y, \partial e^c/\partial d]$.
    pub d_contouring: [f64; 3],
    /// The (extended) reference used.
    pub reference: PathPoint,
}

/// Lag/contouring errors of position $(x, y)$ against the (extended) reference at `d`:
/// [`fastslow_dynamics::path::lag_contouring`], the function the simulator reports with.
pub fn path_errors<P: PathGeometry + ?Sized>(path: &P, x: f64, y: f64, d: f64) -> PathErrors {
    let (lc, reference) = lag_contouring(path, &Vector2::new(x, y), d);
    PathErrors {
        lag: lc.e_lag,
        contouring: lc.e_c,
        d_lag: [lc.dlag_dp.x, lc.dlag_dp.y, lc.dlag_dd],
        d_contouring: [lc.dc_dp.x, lc.dc_dp.y, lc.dc_dd],
        reference,
    }
}

/// Wraps `angle` onto the branch nearest to `target`: the result differs from `target` by at
/// most $\pi$.
pub fn unwrap_near(angle: f64, target: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    angle - two_pi * ((angle - target) / two_pi).round()
}

/// Checks that a path can be followed: positive finite length, finite samples at both ends.
///
/// # Errors
/// [`MpcError::Path`] naming the problem.
pub fn check_path<P: PathGeometry + ?Sized>(path: &P) -> Result<(), MpcError> {
    let l = path.length();
    if !(l.is_finite() && l > 0.0) {
        return Err(MpcError::Path(format!(
            "length must be positive and finite, got {l}"
        )));
    }
    for d in [0.0, 0.5 * l, l] {
        let s = path.point_within(d);
        if ![
            s.position.x,
            s.position.y,
            s.tangent.x,
            s.tangent.y,
            s.heading,
            s.curvature,
            s.speed,
        ]
        .iter()
        .all(|v| v.is_finite())
        {
            return Err(MpcError::Path(format!("non-finite sample at d = {d}")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counter-clockwise circle of radius `r` centred at the origin, starting at $(r, 0)$.
    struct Circle {
        r: f64,
        laps: f64,
    }

    impl PathGeometry for Circle {
        fn length(&self) -> f64 {
            std::f64::consts::TAU * self.r * self.laps
        }
        fn point_within(&self, d: f64) -> PathPoint {
            let a = d / self.r;
            PathPoint::from_heading(
                d,
                self.r * a.cos(),
                self.r * a.sin(),
                a + std::f64::consts::FRAC_PI_2,
                1.0 / self.r,
                1.0,
            )
        }
    }

    /// The analytic derivatives in d match central finite differences.
    #[test]
    fn error_derivatives_match_finite_differences() {
        let c = Circle { r: 7.0, laps: 2.0 };
        let (x, y, d) = (6.2, 2.9, 3.1);
        let e = path_errors(&c, x, y, d);
        let h = 1e-6;
        let fd = |dx: f64, dy: f64, dd: f64| {
            let p = path_errors(&c, x + dx, y + dy, d + dd);
            let m = path_errors(&c, x - dx, y - dy, d - dd);
            (
                (p.lag - m.lag) / (2.0 * h),
                (p.contouring - m.contouring) / (2.0 * h),
            )
        };
        let cols = [fd(h, 0.0, 0.0), fd(0.0, h, 0.0), fd(0.0, 0.0, h)];
        for (i, (l, ct)) in cols.iter().enumerate() {
            assert!((l - e.d_lag[i]).abs() < 1e-7, "lag column {i}");
            assert!(
                (ct - e.d_contouring[i]).abs() < 1e-7,
                "contouring column {i}"
            );
        }
        // Outside the circle (r > 7) and to the right of a counter-clockwise path: negative.
        let out = path_errors(&c, 8.0, 0.0, 0.0);
        assert!((out.contouring + 1.0).abs() < 1e-12 && out.lag.abs() < 1e-12);
    }

    #[test]
    fn unwrap_near_picks_the_nearest_branch() {
        assert!((unwrap_near(0.1, 6.3) - (0.1 + std::f64::consts::TAU)).abs() < 1e-12);
        assert!((unwrap_near(-3.0, 3.0) - (std::f64::consts::TAU - 3.0)).abs() < 1e-12);
        assert!((unwrap_near(1.0, 1.2) - 1.0).abs() < 1e-12);
    }
}
