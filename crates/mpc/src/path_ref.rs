//! What the controller needs from a path: position, heading and curvature at arc length $d$.
//!
//! [`PathReference`] is the controller's view of a path. The lag/contouring decomposition, its
//! derivatives in $d$ and the forward-only progress projection are computed here from those three
//! quantities, so any path type (the simulator's polyline, an analytic curve in a test) works.

use crate::error::MpcError;

/// The reference at one arc length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathSample {
    /// Position $x$ (m).
    pub x: f64,
    /// Position $y$ (m).
    pub y: f64,
    /// Heading $\varphi$ of the tangent (rad; any branch, the controller unwraps it).
    pub heading: f64,
    /// Signed curvature $\kappa$ (1/m, positive turning left).
    pub curvature: f64,
    /// Parameter speed $\sigma = \lVert d\mathbf p^{ref}/dd\rVert$ (1 for an exact arc-length
    /// parametrisation).
    pub speed: f64,
}

/// A path parametrised by arc length $d \in [0, L]$.
pub trait PathReference {
    /// Total arc length $L$ (m).
    fn length(&self) -> f64;

    /// The reference at arc length `d`, for $d \in [0, L]$ (callers clamp).
    fn sample(&self, d: f64) -> PathSample;
}

/// Lag and contouring errors of a position against the reference at $d$, and their derivatives.
///
/// With tangent $\mathbf t = [\cos\varphi, \sin\varphi]$, left normal
/// $\mathbf n = [-\sin\varphi, \cos\varphi]$ and $\Delta = \mathbf p - \mathbf p^{ref}(d)$:
/// $e^l = \mathbf t^T\Delta$, $e^c = \mathbf n^T\Delta$ (positive left of the path), and, from
/// $d\mathbf t/dd = \sigma\kappa\mathbf n$, $d\mathbf n/dd = -\sigma\kappa\mathbf t$,
/// $d\mathbf p^{ref}/dd = \sigma\mathbf t$ (parameter speed $\sigma$):
/// $\partial e^l/\partial d = \sigma(\kappa e^c - 1)$,
/// $\partial e^c/\partial d = -\sigma\kappa e^l$.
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
    /// The reference used.
    pub reference: PathSample,
}

/// Reference at any $d$: inside $[0, L]$ the path's own sample, beyond the ends the straight
/// extension along the end tangents (zero curvature), so a horizon that runs past the end of the
/// path stays well defined.
pub fn sample_extended<P: PathReference + ?Sized>(path: &P, d: f64) -> PathSample {
    let l = path.length();
    if d > l {
        let end = path.sample(l);
        let ext = d - l;
        PathSample {
            x: end.x + ext * end.heading.cos(),
            y: end.y + ext * end.heading.sin(),
            heading: end.heading,
            curvature: 0.0,
            speed: 1.0,
        }
    } else if d < 0.0 {
        let start = path.sample(0.0);
        PathSample {
            x: start.x + d * start.heading.cos(),
            y: start.y + d * start.heading.sin(),
            heading: start.heading,
            curvature: 0.0,
            speed: 1.0,
        }
    } else {
        path.sample(d)
    }
}

/// Lag/contouring errors of position $(x, y)$ against the (extended) reference at `d`.
pub fn path_errors<P: PathReference + ?Sized>(path: &P, x: f64, y: f64, d: f64) -> PathErrors {
    let r = sample_extended(path, d);
    let (s, c) = r.heading.sin_cos();
    let (dx, dy) = (x - r.x, y - r.y);
    let lag = c * dx + s * dy;
    let contouring = -s * dx + c * dy;
    PathErrors {
        lag,
        contouring,
        d_lag: [c, s, r.speed * (r.curvature * contouring - 1.0)],
        d_contouring: [-s, c, -r.speed * r.curvature * lag],
        reference: r,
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
pub fn check_path<P: PathReference + ?Sized>(path: &P) -> Result<(), MpcError> {
    let l = path.length();
    if !(l.is_finite() && l > 0.0) {
        return Err(MpcError::Path(format!(
            "length must be positive and finite, got {l}"
        )));
    }
    for d in [0.0, 0.5 * l, l] {
        let s = path.sample(d);
        if ![s.x, s.y, s.heading, s.curvature, s.speed]
            .iter()
            .all(|v| v.is_finite())
        {
            return Err(MpcError::Path(format!("non-finite sample at d = {d}")));
        }
    }
    Ok(())
}

/// Forward-only progress tracker: the arc length of the point of the path nearest to the robot,
/// searched only in $[d_{prev}, d_{prev} + \text{window}]$, so progress never jumps back (the
/// second lap of a closed course is never confused with the first).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProgressTracker {
    d: Option<f64>,
    window: f64,
}

impl ProgressTracker {
    /// A tracker that searches `window` metres ahead of its last progress.
    pub fn new(window: f64) -> Self {
        Self { d: None, window }
    }

    /// Forgets the progress (next update searches the whole path).
    pub fn reset(&mut self) {
        self.d = None;
    }

    /// The last progress, if any.
    pub fn progress(&self) -> Option<f64> {
        self.d
    }

    /// Updates and returns the progress for position $(x, y)$. The first call searches the
    /// whole path (coarse scan, then refinement); later calls search forward only.
    pub fn update<P: PathReference + ?Sized>(&mut self, path: &P, x: f64, y: f64) -> f64 {
        let l = path.length();
        let (lo, hi) = match self.d {
            Some(d) => (d, (d + self.window).min(l)),
            None => (0.0, l),
        };
        let found = nearest_in(path, x, y, lo, hi);
        let d = match self.d {
            Some(prev) => found.max(prev),
            None => found,
        };
        self.d = Some(d);
        d
    }
}

/// Arc length in $[lo, hi]$ nearest to $(x, y)$: a scan at 0.25 m spacing, then a local
/// golden-section refinement around the best scan point.
fn nearest_in<P: PathReference + ?Sized>(path: &P, x: f64, y: f64, lo: f64, hi: f64) -> f64 {
    let dist2 = |d: f64| {
        let s = path.sample(d);
        (s.x - x).powi(2) + (s.y - y).powi(2)
    };
    if hi <= lo {
        return lo;
    }
    let h = 0.25;
    let n = ((hi - lo) / h).ceil().max(1.0) as usize;
    let step = (hi - lo) / n as f64;
    let (mut best, mut best_d2) = (lo, dist2(lo));
    for i in 1..=n {
        let d = lo + step * i as f64;
        let v = dist2(d);
        // Prefer the earliest minimum: on a path that crosses itself, progress stays behind.
        if v < best_d2 - 1e-12 {
            best = d;
            best_d2 = v;
        }
    }
    let (mut a, mut b) = ((best - step).max(lo), (best + step).min(hi));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut e) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fe) = (dist2(c), dist2(e));
    for _ in 0..30 {
        if fc < fe {
            b = e;
            e = c;
            fe = fc;
            c = b - g * (b - a);
            fc = dist2(c);
        } else {
            a = c;
            c = e;
            fc = fe;
            e = a + g * (b - a);
            fe = dist2(e);
        }
    }
    let mid = 0.5 * (a + b);
    if dist2(mid) <= best_d2 { mid } else { best }
}

/// The simulator's spline path: its own sample at `d` (already extended beyond the ends).
impl PathReference for fastslow_dynamics::path::Path {
    fn length(&self) -> f64 {
        fastslow_dynamics::path::Path::length(self)
    }

    fn sample(&self, d: f64) -> PathSample {
        let p = self.point(d);
        PathSample {
            x: p.position.x,
            y: p.position.y,
            heading: p.heading,
            curvature: p.curvature,
            speed: p.speed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Counter-clockwise circle of radius `r` centred at the origin, starting at $(r, 0)$.
    struct Circle {
        r: f64,
        laps: f64,
    }

    impl PathReference for Circle {
        fn length(&self) -> f64 {
            std::f64::consts::TAU * self.r * self.laps
        }
        fn sample(&self, d: f64) -> PathSample {
            let a = d / self.r;
            PathSample {
                x: self.r * a.cos(),
                y: self.r * a.sin(),
                heading: a + std::f64::consts::FRAC_PI_2,
                curvature: 1.0 / self.r,
                speed: 1.0,
            }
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

    /// On the second lap of a circle the tracker keeps counting up instead of jumping back to
    /// the first lap's arc length.
    #[test]
    fn tracker_is_forward_only_across_laps() {
        let c = Circle { r: 5.0, laps: 2.0 };
        let lap = std::f64::consts::TAU * 5.0;
        let mut t = ProgressTracker::new(3.0);
        assert!(t.update(&c, 5.0, 0.0).abs() < 1e-6);
        let mut d = 0.0;
        for i in 1..=120 {
            let a = i as f64 * 0.1;
            let nd = t.update(&c, 5.1 * a.cos(), 5.1 * a.sin());
            assert!(nd >= d - 1e-12);
            d = nd;
        }
        // 12 rad of travel: well into the second lap (one lap is 2π ≈ 6.28 rad).
        assert!(
            d > lap && (d - 12.0 * 5.0).abs() < 1e-3,
            "d = {d}, lap = {lap}"
        );
    }

    #[test]
    fn unwrap_near_picks_the_nearest_branch() {
        assert!((unwrap_near(0.1, 6.3) - (0.1 + std::f64::consts::TAU)).abs() < 1e-12);
        assert!((unwrap_near(-3.0, 3.0) - (std::f64::consts::TAU - 3.0)).abs() < 1e-12);
        assert!((unwrap_near(1.0, 1.2) - 1.0).abs() < 1e-12);
    }
}
