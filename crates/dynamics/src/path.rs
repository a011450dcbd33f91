//! Path geometry for teach-and-repeat path following: vertices, arc length, a smooth reference
//! $r(d)$ with its tangent, normal, heading and curvature, a forward-only nearest-vertex tracker,
//! and the lag/contouring decomposition of a position error with its derivatives.
//!
//! # Representation
//! A [`Path`] is a list of vertices, as a teach-and-repeat map stores them. The vertex spacing is
//! chosen by the constructor; [`DEFAULT_VERTEX_SPACING`] = 0.4 m is used by the simulated courses
//! (teach-and-repeat maps use 0.25–0.5 m; 0.4 m makes a 100-vertex lap of the paper's circle
//! 40 m long, radius 6.37 m). The resampling constructors [`Path::from_curve`] and
//! [`Path::from_polyline`] place vertices at uniform arc length, with the actual spacing
//! $L / \mathrm{round}(L / \text{spacing})$ so that both ends are vertices.
//!
//! Between vertices the reference is a $C^2$ cubic spline (not-a-knot end conditions, so a
//! circle's curvature is right up to its ends) whose knots are the cumulative **arc length of the
//! spline itself** (found by a fixed-point iteration with 5-point Gauss–Legendre quadrature). So
//! the path parameter $d$ is the arc length at every vertex, and between vertices the parameter
//! speed $\|r\'(d)\|$ differs from 1 only by the spline's tiny departure from an arc-length
//! parametrisation; [`PathPoint::speed`] reports it and the derivatives below use it, so they are
//! exact derivatives of the reference the controller sees. Position, tangent, normal, heading and
//! curvature are continuous in $d$; curvature is continuous because the spline is $C^2$.
//!
//! Outside $[0, L]$ the path is extended along its end tangents (straight, curvature 0), so a
//! prediction horizon that runs past the end still has a reference.
//!
//! # Lag and contouring error (sign convention)
//! With unit tangent $t(d)$ and **left** normal $n(d) = [-t_y, t_x]$ (the tangent rotated by
//! $+90°$), the position error of $p$ with respect to $r(d)$ splits into
//! $$ e^{lag} = t^T (p - r(d)), \qquad e^{c} = n^T (p - r(d)). $$
//! $e^{lag} > 0$: the robot is ahead of $r(d)$; $e^c > 0$: the robot is to the **left** of the path
//! (counter-clockwise side). Curvature is signed the same way: $\kappa > 0$ turns left.
//!
//! With the parameter speed $\sigma = \|r\'(d)\|$, $t\' = \sigma\kappa n$ and $n\' = -\sigma\kappa t$,
//! so
//! $$ \frac{\partial e^{lag}}{\partial p} = t,\quad \frac{\partial e^{c}}{\partial p} = n,\quad
//! \frac{\partial e^{lag}}{\partial d} = \sigma(\kappa e^c - 1),\quad
//! \frac{\partial e^{c}}{\partial d} = -\sigma\kappa e^{lag}. $$

use nalgebra::Vector2;

use crate::error::DynamicsError;

/// Vertex spacing used by the simulated courses, metres (teach-and-repeat maps use 0.25–0.5 m).
pub const DEFAULT_VERTEX_SPACING: f64 = 0.4;

/// Consecutive vertices closer than this (metres) are duplicates.
const DUPLICATE_DISTANCE: f64 = 1e-6;

/// Nodes and weights of 5-point Gauss–Legendre quadrature on $[-1, 1]$.
const GAUSS_NODES: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683,
    0.0,
    0.538_469_310_105_683,
    0.906_179_845_938_664,
];
const GAUSS_WEIGHTS: [f64; 5] = [
    0.236_926_885_056_189,
    0.478_628_670_499_366,
    0.568_888_888_888_889,
    0.478_628_670_499_366,
    0.236_926_885_056_189,
];

/// Wrap an angle to $(-\pi, \pi]$.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let x = a + std::f64::consts::PI;
    // `x.rem_euclid(two_pi)`, without its `fmod` call in the common case |x| < 2π, where
    // `fmod` returns x exactly (the same bits: `wrap_angle_matches_rem_euclid`).
    let m = if x.abs() < two_pi { x } else { x % two_pi };
    let r = (if m < 0.0 { m + two_pi } else { m }) - std::f64::consts::PI;
    if r <= -std::f64::consts::PI {
        r + two_pi
    } else {
        r
    }
}

/// A planar cubic spline $r(u)$ through points at knots $u_i$, segment $i$ being
/// $a + b\tau + c\tau^2 + e\tau^3$ with $\tau = u - u_i$ (per coordinate).
#[derive(Debug, Clone, PartialEq)]
struct Spline2 {
    knots: Vec<f64>,
    /// Per segment, `[a, b, c, e]` for x and for y.
    coef: Vec<[[f64; 4]; 2]>,
}

/// Second derivatives $M_i$ of the not-a-knot cubic spline through `(u_i, y_i)`
/// (natural line for 2 knots, the interpolating parabola for 3).
fn second_derivatives(u: &[f64], y: &[f64]) -> Vec<f64> {
    let n = u.len();
    let h: Vec<f64> = u.windows(2).map(|w| w[1] - w[0]).collect();
    let delta: Vec<f64> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
    match n {
        2 => return vec![0.0; 2],
        3 => {
            let m = 2.0 * (delta[1] - delta[0]) / (h[0] + h[1]);
            return vec![m; 3];
        }
        _ => {}
    }
    // Unknowns M_1..M_{n-2}; M_0 and M_{n-1} eliminated with the not-a-knot conditions
    // (third derivative continuous at u_1 and u_{n-2}).
    let m = n - 2;
    let mut sub = vec![0.0; m];
    let mut diag = vec![0.0; m];
    let mut sup = vec![0.0; m];
    let mut rhs = vec![0.0; m];
    for r in 0..m {
        let i = r + 1;
        sub[r] = h[i - 1];
        diag[r] = 2.0 * (h[i - 1] + h[i]);
        sup[r] = h[i];
        rhs[r] = 6.0 * (delta[i] - delta[i - 1]);
    }
    let (h0, h1) = (h[0], h[1]);
    diag[0] = 3.0 * h0 + 2.0 * h1 + h0 * h0 / h1;
    sup[0] = h1 - h0 * h0 / h1;
    sub[0] = 0.0;
    let (ha, hb) = (h[n - 3], h[n - 2]);
    sub[m - 1] = ha - hb * hb / ha;
    diag[m - 1] = 2.0 * ha + 3.0 * hb + hb * hb / ha;
    sup[m - 1] = 0.0;
    // Thomas algorithm; the system is diagonally dominant for any positive spacing.
    for r in 1..m {
        let f = sub[r] / diag[r - 1];
        diag[r] -= f * sup[r - 1];
        rhs[r] -= f * rhs[r - 1];
    }
    let mut inner = vec![0.0; m];
    inner[m - 1] = rhs[m - 1] / diag[m - 1];
    for r in (0..m - 1).rev() {
        inner[r] = (rhs[r] - sup[r] * inner[r + 1]) / diag[r];
    }
    let mut out = Vec::with_capacity(n);
    out.push(inner[0] * (1.0 + h0 / h1) - (h0 / h1) * inner[1]);
    out.extend_from_slice(&inner);
    let (last, prev) = (inner[m - 1], inner[m.saturating_sub(2)]);
    out.push(last * (1.0 + hb / ha) - (hb / ha) * prev);
    out
}

/// $a + b\tau + c\tau^2 + e\tau^3$ in Horner form: one segment's coordinate (one function, so
/// that the position alone and with its derivatives are the same bits).
#[inline]
fn cubic(c: &[f64; 4], tau: f64) -> f64 {
    c[0] + tau * (c[1] + tau * (c[2] + tau * c[3]))
}

impl Spline2 {
    fn new(knots: Vec<f64>, pts: &[Vector2<f64>]) -> Self {
        let xs: Vec<f64> = pts.iter().map(|p| p.x).collect();
        let ys: Vec<f64> = pts.iter().map(|p| p.y).collect();
        let mx = second_derivatives(&knots, &xs);
        let my = second_derivatives(&knots, &ys);
        let coef = (0..knots.len() - 1)
            .map(|i| {
                let h = knots[i + 1] - knots[i];
                let c = |y: &[f64], m: &[f64]| {
                    [
                        y[i],
                        (y[i + 1] - y[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0,
                        m[i] / 2.0,
                        (m[i + 1] - m[i]) / (6.0 * h),
                    ]
                };
                [c(&xs, &mx), c(&ys, &my)]
            })
            .collect();
        Self { knots, coef }
    }

    fn segments(&self) -> usize {
        self.coef.len()
    }

    /// Segment containing parameter `u` (clamped to the first/last segment).
    fn segment(&self, u: f64) -> usize {
        let i = self.knots.partition_point(|&k| k <= u);
        i.saturating_sub(1).min(self.segments() - 1)
    }

    /// $r$ at local parameter `tau` of segment `i`: the first of [`Spline2::eval_local`].
    fn position_local(&self, i: usize, tau: f64) -> Vector2<f64> {
        let [cx, cy] = &self.coef[i];
        Vector2::new(cubic(cx, tau), cubic(cy, tau))
    }

    /// $(r, r\', r\'\')$ at local parameter `tau` of segment `i`.
    fn eval_local(&self, i: usize, tau: f64) -> [Vector2<f64>; 3] {
        let [cx, cy] = &self.coef[i];
        let p = |c: &[f64; 4]| cubic(c, tau);
        let d1 = |c: &[f64; 4]| c[1] + tau * (2.0 * c[2] + 3.0 * tau * c[3]);
        let d2 = |c: &[f64; 4]| 2.0 * c[2] + 6.0 * tau * c[3];
        [
            Vector2::new(p(cx), p(cy)),
            Vector2::new(d1(cx), d1(cy)),
            Vector2::new(d2(cx), d2(cy)),
        ]
    }

    fn eval(&self, u: f64) -> [Vector2<f64>; 3] {
        let i = self.segment(u);
        self.eval_local(i, u - self.knots[i])
    }

    /// Arc length of segment `i` by 5-point Gauss–Legendre quadrature.
    fn segment_length(&self, i: usize) -> f64 {
        let h = self.knots[i + 1] - self.knots[i];
        GAUSS_NODES
            .iter()
            .zip(GAUSS_WEIGHTS)
            .map(|(x, w)| w * self.eval_local(i, 0.5 * h * (x + 1.0))[1].norm())
            .sum::<f64>()
            * 0.5
            * h
    }
}

/// Check that points are finite, enough, and without consecutive duplicates.
fn validate_points(pts: &[Vector2<f64>], min: usize) -> Result<(), DynamicsError> {
    if pts.len() < min {
        return Err(DynamicsError::TooFewVertices {
            got: pts.len(),
            min,
        });
    }
    for (index, p) in pts.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(DynamicsError::NonFinite {
                index,
                x: p.x,
                y: p.y,
            });
        }
        if index > 0 {
            let distance = (p - pts[index - 1]).norm();
            if distance < DUPLICATE_DISTANCE {
                return Err(DynamicsError::DuplicatePoint { index, distance });
            }
        }
    }
    Ok(())
}

/// Most vertices a path resampled by [`Path::from_curve`] may have (10 million: 1000 km at
/// 0.1 m); a spacing that would give more is an error, not an allocation failure.
pub const MAX_VERTICES: usize = 10_000_000;

fn check_spacing(spacing: f64) -> Result<(), DynamicsError> {
    if spacing.is_finite() && spacing > 0.0 {
        Ok(())
    } else {
        Err(DynamicsError::InvalidParameter {
            name: "spacing",
            value: spacing,
            reason: "vertex spacing must be a positive finite number of metres",
        })
    }
}

/// Everything about the reference at one path parameter $d$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint {
    /// The path parameter (arc length), metres.
    pub d: f64,
    /// Reference position $r(d)$.
    pub position: Vector2<f64>,
    /// Unit tangent $t(d)$ (direction of travel).
    pub tangent: Vector2<f64>,
    /// Unit left normal $n(d) = [-t_y, t_x]$.
    pub normal: Vector2<f64>,
    /// Heading of the tangent, radians, unwrapped continuously along the path (a second lap of
    /// a counter-clockwise circle has headings $2\pi$ larger than the first).
    pub heading: f64,
    /// Signed curvature $\kappa$, 1/m ($> 0$ turns left).
    pub curvature: f64,
    /// Parameter speed $\sigma = \|r\'(d)\|$ (1 for an exact arc-length parametrisation).
    pub speed: f64,
}

/// Lag and contouring errors of a position at a path parameter $d$, with the derivatives the
/// MPC needs to linearise them (see the [module docs](self) for the formulas and signs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagContouring {
    /// $e^{lag} = t^T(p - r(d))$, metres (positive: ahead of the reference).
    pub e_lag: f64,
    /// $e^{c} = n^T(p - r(d))$, metres (positive: left of the path).
    pub e_c: f64,
    /// $\partial e^{lag} / \partial [x, y] = t$.
    pub dlag_dp: Vector2<f64>,
    /// $\partial e^{c} / \partial [x, y] = n$.
    pub dc_dp: Vector2<f64>,
    /// $\partial e^{lag} / \partial d = \sigma(\kappa e^c - 1)$.
    pub dlag_dd: f64,
    /// $\partial e^{c} / \partial d = -\sigma\kappa e^{lag}$.
    pub dc_dd: f64,
}

/// A path of vertices with a smooth arc-length reference between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    vertices: Vec<Vector2<f64>>,
    /// Cumulative arc length at each vertex; also the spline's knots.
    arc: Vec<f64>,
    /// Unwrapped tangent heading at each vertex.
    headings: Vec<f64>,
    spline: Spline2,
}

impl Path {
    /// A path through exactly these vertices, in driving order.
    ///
    /// The vertices should be roughly uniformly spaced (as a teach-and-repeat map is); use
    /// [`Path::from_polyline`] or [`Path::from_curve`] to resample coarse or analytic input.
    ///
    /// # Errors
    /// [`DynamicsError::TooFewVertices`] for fewer than 2 vertices,
    /// [`DynamicsError::NonFinite`] for a NaN/infinite coordinate,
    /// [`DynamicsError::DuplicatePoint`] when two consecutive vertices coincide (closer than
    /// 1 µm). Non-consecutive vertices may coincide (a second lap, a crossing).
    pub fn from_vertices(vertices: Vec<Vector2<f64>>) -> Result<Self, DynamicsError> {
        validate_points(&vertices, 2)?;
        let chord = cumulative_chord(&vertices);
        let mut knots = chord;
        // Fixed point: knots equal to the spline's own cumulative arc length. Converges in a
        // few iterations because each re-knotting perturbs the curve only at O(h^4).
        let mut spline = Spline2::new(knots.clone(), &vertices);
        for _ in 0..8 {
            let mut next = Vec::with_capacity(knots.len());
            next.push(0.0);
            for i in 0..spline.segments() {
                next.push(next[i] + spline.segment_length(i));
            }
            let change = next
                .iter()
                .zip(&knots)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            knots = next;
            spline = Spline2::new(knots.clone(), &vertices);
            if change <= 1e-12 * knots[knots.len() - 1].max(1.0) {
                break;
            }
        }
        let mut headings = Vec::with_capacity(vertices.len());
        for &k in &knots {
            let d1 = spline.eval(k)[1];
            let raw = d1.y.atan2(d1.x);
            let h = match headings.last() {
                Some(&prev) => prev + wrap_angle(raw - prev),
                None => raw,
            };
            headings.push(h);
        }
        Ok(Self {
            vertices,
            arc: knots,
            headings,
            spline,
        })
    }

    /// A path along an analytic curve $f(t)$, $t \in [t_0, t_1]$, with vertices at uniform arc
    /// length about `spacing` metres apart (exactly $L/\mathrm{round}(L/\text{spacing})$), each
    /// vertex a point $f(t)$ of the curve. Arc length is measured on a dense sampling (at least
    /// 32 samples per vertex spacing), so `f` should be smooth at that scale.
    ///
    /// # Errors
    /// [`DynamicsError::InvalidParameter`] for a bad range or spacing, and the errors of
    /// [`Path::from_vertices`] (e.g. a curve that does not move).
    pub fn from_curve(
        f: impl Fn(f64) -> Vector2<f64>,
        t0: f64,
        t1: f64,
        spacing: f64,
    ) -> Result<Self, DynamicsError> {
        check_spacing(spacing)?;
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return Err(DynamicsError::InvalidParameter {
                name: "t1 - t0",
                value: t1 - t0,
                reason: "the curve's parameter range must be finite and increasing",
            });
        }
        let sample = |n: usize| -> Result<(Vec<f64>, Vec<f64>), DynamicsError> {
            let ts: Vec<f64> = (0..=n)
                .map(|j| t0 + (t1 - t0) * j as f64 / n as f64)
                .collect();
            let pts: Vec<Vector2<f64>> = ts.iter().map(|&t| f(t)).collect();
            if let Some((index, p)) = pts
                .iter()
                .enumerate()
                .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
            {
                return Err(DynamicsError::NonFinite {
                    index,
                    x: p.x,
                    y: p.y,
                });
            }
            Ok((ts, cumulative_chord(&pts)))
        };
        let (_, rough) = sample(2048)?;
        let rough_len = rough[rough.len() - 1];
        let dense = ((32.0 * rough_len / spacing).ceil() as usize).clamp(2048, 4_000_000);
        let (ts, arc) = sample(dense)?;
        let length = arc[arc.len() - 1];
        if length < DUPLICATE_DISTANCE {
            return Err(DynamicsError::TooFewVertices { got: 1, min: 2 });
        }
        let segments = (length / spacing).round();
        if segments > MAX_VERTICES as f64 {
            // The vertex list is sized by it: refuse before allocating.
            return Err(DynamicsError::InvalidParameter {
                name: "spacing",
                value: spacing,
                reason: "the path would have more than MAX_VERTICES (10 million) vertices",
            });
        }
        let segments = (segments as usize).max(1);
        let mut vertices = Vec::with_capacity(segments + 1);
        let mut k = 0;
        for j in 0..=segments {
            let s = length * j as f64 / segments as f64;
            let t = if j == segments {
                t1
            } else {
                while k + 1 < arc.len() - 1 && arc[k + 1] < s {
                    k += 1;
                }
                let span = arc[k + 1] - arc[k];
                let frac = if span > 0.0 {
                    ((s - arc[k]) / span).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                ts[k] + frac * (ts[k + 1] - ts[k])
            };
            vertices.push(f(t));
        }
        Self::from_vertices(vertices)
    }

    /// A smooth path through coarse control points (a hand-drawn route, a few metres apart),
    /// resampled to vertices about `spacing` metres apart. The points are interpolated by a
    /// chord-length $C^2$ cubic spline (not-a-knot ends), so the path passes through each
    /// control point; corners are rounded by the spline, so space the points so that the
    /// intended turning radii are a few times their spacing.
    ///
    /// # Errors
    /// As [`Path::from_vertices`] for the control points, plus a bad `spacing`.
    pub fn from_polyline(coarse: &[Vector2<f64>], spacing: f64) -> Result<Self, DynamicsError> {
        validate_points(coarse, 2)?;
        check_spacing(spacing)?;
        let knots = cumulative_chord(coarse);
        let end = knots[knots.len() - 1];
        let spline = Spline2::new(knots, coarse);
        Self::from_curve(|u| spline.eval(u)[0], 0.0, end, spacing)
    }

    /// Number of vertices.
    pub fn num_vertices(&self) -> usize {
        self.vertices.len()
    }

    /// Total arc length $L$, metres.
    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// Mean vertex spacing $L / (\text{vertices} - 1)$, metres.
    pub fn mean_spacing(&self) -> f64 {
        self.length() / (self.vertices.len() - 1) as f64
    }

    /// The vertices.
    pub fn vertices(&self) -> &[Vector2<f64>] {
        &self.vertices
    }

    /// Cumulative arc length at each vertex (`[0, …, L]`).
    pub fn arc_lengths(&self) -> &[f64] {
        &self.arc
    }

    /// Arc length of vertex `i` (clamped to the last vertex).
    pub fn arc_length_at(&self, i: usize) -> f64 {
        self.arc[i.min(self.arc.len() - 1)]
    }

    /// Index of the segment $[d_i, d_{i+1})$ containing `d` (clamped to the first/last segment).
    pub fn segment_at(&self, d: f64) -> usize {
        self.spline.segment(d)
    }

    /// Index of the vertex nearest in arc length to `d` (clamped to the path).
    pub fn vertex_at(&self, d: f64) -> usize {
        let i = self.segment_at(d);
        if d - self.arc[i] > self.arc[i + 1] - d {
            i + 1
        } else {
            i
        }
    }

    /// Everything about the reference at parameter `d` (extended straight beyond the ends, by
    /// [`PathGeometry::point_at`], the one end extension of the workspace).
    pub fn point(&self, d: f64) -> PathPoint {
        PathGeometry::point_at(self, d)
    }

    /// Reference position $r(d)$.
    pub fn position(&self, d: f64) -> Vector2<f64> {
        self.point(d).position
    }

    /// Unit tangent $t(d)$.
    pub fn tangent(&self, d: f64) -> Vector2<f64> {
        self.point(d).tangent
    }

    /// Unit left normal $n(d)$.
    pub fn normal(&self, d: f64) -> Vector2<f64> {
        self.point(d).normal
    }

    /// Unwrapped heading of the tangent at `d`, radians.
    pub fn heading(&self, d: f64) -> f64 {
        self.point(d).heading
    }

    /// Signed curvature at `d`, 1/m.
    pub fn curvature(&self, d: f64) -> f64 {
        self.point(d).curvature
    }

    /// Lag/contouring decomposition of position `p` with respect to $r(d)$, with derivatives.
    pub fn lag_contouring(&self, p: &Vector2<f64>, d: f64) -> LagContouring {
        lag_contouring_at(&self.point(d), p)
    }

    /// The parameter of the point of the path closest to `p` near `d_guess`: Newton's method on
    /// $e^{lag}(d) = 0$ started at `d_guess`, each step limited to one vertex spacing so that it
    /// stays on the local piece of the path (use a [`VertexTracker`] vertex as the guess on paths
    /// that pass near themselves). Beyond the ends the straight extension is used, so the result
    /// can be $< 0$ or $> L$.
    pub fn project(&self, p: &Vector2<f64>, d_guess: f64) -> f64 {
        let max_step = self.mean_spacing();
        let mut d = d_guess;
        for _ in 0..20 {
            let lc = self.lag_contouring(p, d);
            // dlag_dd = σ(κ e_c − 1) is ≈ −1 unless the point is near the centre of curvature;
            // there the problem is ill-posed and a plain gradient step is the safe choice.
            let slope = lc.dlag_dd.min(-0.2);
            let step = (-lc.e_lag / slope).clamp(-max_step, max_step);
            d += step;
            if step.abs() < 1e-10 {
                break;
            }
        }
        d
    }
}

/// A path parametrised by arc length $d \in [0, L]$: the one description of path geometry that
/// the controller (`fastslow-mpc`) and the simulator (`fastslow-sim`) share. An implementor
/// gives the length and the reference inside $[0, L]$; the end extension
/// ([`PathGeometry::point_at`]), the lag/contouring decomposition ([`lag_contouring`]) and the
/// forward-only progress ([`ProgressTracker`]) are computed from those for every implementor
/// alike, so the error the controller constrains and the error an experiment reports come from
/// the same functions.
pub trait PathGeometry {
    /// Total arc length $L$ (m).
    fn length(&self) -> f64;

    /// The reference at `d` for $d \in [0, L]$ (callers clamp; use [`PathGeometry::point_at`]
    /// for any $d$). [`PathPoint::d`] is `d`.
    fn point_within(&self, d: f64) -> PathPoint;

    /// The reference position alone for $d \in [0, L]$: [`PathPoint::position`] of
    /// [`PathGeometry::point_within`] (the default). An implementor may compute it without the
    /// rest (it must be the same value): the progress search ([`ProgressTracker`]) needs only
    /// positions, dozens per control step.
    fn position_within(&self, d: f64) -> Vector2<f64> {
        self.point_within(d).position
    }

    /// The reference at any `d`: inside $[0, L]$ [`PathGeometry::point_within`], beyond the
    /// ends the straight extension along the end tangent ([`PathPoint::extended_to`]: zero
    /// curvature, unit parameter speed), so a horizon that runs past the end of the path stays
    /// well defined.
    fn point_at(&self, d: f64) -> PathPoint {
        let length = self.length();
        if d < 0.0 {
            self.point_within(0.0).extended_to(d)
        } else if d > length {
            self.point_within(length).extended_to(d)
        } else {
            self.point_within(d)
        }
    }
}

impl PathGeometry for Path {
    fn length(&self) -> f64 {
        Path::length(self)
    }

    fn position_within(&self, d: f64) -> Vector2<f64> {
        let i = self.spline.segment(d);
        self.spline.position_local(i, d - self.arc[i])
    }

    fn point_within(&self, d: f64) -> PathPoint {
        let i = self.spline.segment(d);
        let [r, r1, r2] = self.spline.eval_local(i, d - self.arc[i]);
        let speed = r1.norm();
        let tangent = r1 / speed;
        let normal = Vector2::new(-tangent.y, tangent.x);
        let raw = tangent.y.atan2(tangent.x);
        let heading = self.headings[i] + wrap_angle(raw - self.headings[i]);
        let curvature = (r1.x * r2.y - r1.y * r2.x) / (speed * speed * speed);
        PathPoint {
            d,
            position: r,
            tangent,
            normal,
            heading,
            curvature,
            speed,
        }
    }
}

impl PathPoint {
    /// A reference point from its heading (tangent $[\cos\varphi, \sin\varphi]$, left normal
    /// $[-\sin\varphi, \cos\varphi]$): how an analytic curve implements
    /// [`PathGeometry::point_within`].
    pub fn from_heading(d: f64, x: f64, y: f64, heading: f64, curvature: f64, speed: f64) -> Self {
        let (s, c) = heading.sin_cos();
        Self {
            d,
            position: Vector2::new(x, y),
            tangent: Vector2::new(c, s),
            normal: Vector2::new(-s, c),
            heading,
            curvature,
            speed,
        }
    }

    /// The straight continuation of the path beyond this (end) point to parameter `d`: position
    /// $r + (d - d_{end})\\,t$, same tangent, normal and heading, curvature 0, parameter speed 1.
    pub fn extended_to(&self, d: f64) -> Self {
        Self {
            d,
            position: self.position + (d - self.d) * self.tangent,
            curvature: 0.0,
            speed: 1.0,
            ..*self
        }
    }
}

/// Lag/contouring decomposition of position `p` against the (extended) reference of `path` at
/// `d`, with its derivatives: [`lag_contouring_at`] of [`PathGeometry::point_at`], the function
/// both the simulator's lateral error and the controller's linearisation use. Also returns the
/// reference point.
pub fn lag_contouring<G: PathGeometry + ?Sized>(
    path: &G,
    p: &Vector2<f64>,
    d: f64,
) -> (LagContouring, PathPoint) {
    let pt = path.point_at(d);
    (lag_contouring_at(&pt, p), pt)
}

/// [`LagContouring`] of `p` at an already evaluated reference point.
pub fn lag_contouring_at(pt: &PathPoint, p: &Vector2<f64>) -> LagContouring {
    let e = p - pt.position;
    let e_lag = pt.tangent.dot(&e);
    let e_c = pt.normal.dot(&e);
    LagContouring {
        e_lag,
        e_c,
        dlag_dp: pt.tangent,
        dc_dp: pt.normal,
        dlag_dd: pt.speed * (pt.curvature * e_c - 1.0),
        dc_dd: -pt.speed * pt.curvature * e_lag,
    }
}

fn cumulative_chord(pts: &[Vector2<f64>]) -> Vec<f64> {
    let mut s = Vec::with_capacity(pts.len());
    s.push(0.0);
    for w in pts.windows(2) {
        let last = s[s.len() - 1];
        s.push(last + (w[1] - w[0]).norm());
    }
    s
}

/// Forward-only progress along any [`PathGeometry`]: the arc length of the point of the path
/// nearest to the robot, searched only in $[d_{prev}, \min(d_{prev} + \text{window}, L)]$, so
/// progress never decreases and never jumps to a later lap (the second lap of a closed course is
/// never confused with the first). The first update searches the whole path. This is the
/// controller's $d_0$; the simulator's continuous [`Path::project`] (Newton on $e^{lag} = 0$ from
/// the previous progress) agrees with it to the refinement's tolerance (tested on every course in
/// `fastslow-mpc`).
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

    /// Updates and returns the progress for position $(x, y)$: a scan at 0.25 m spacing of the
    /// search interval (the whole path on the first call), then a golden-section refinement
    /// around the best scan point; never below the last progress.
    pub fn update<G: PathGeometry + ?Sized>(&mut self, path: &G, x: f64, y: f64) -> f64 {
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

/// Arc length in $[lo, hi] \subseteq [0, L]$ nearest to $(x, y)$: a scan at 0.25 m spacing, then
/// a local golden-section refinement around the best scan point.
fn nearest_in<G: PathGeometry + ?Sized>(path: &G, x: f64, y: f64, lo: f64, hi: f64) -> f64 {
    let dist2 = |d: f64| {
        let s = path.position_within(d);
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

/// Nearest-vertex localisation along a path that only moves forward, within a window.
///
/// Each [`VertexTracker::update`] picks the vertex nearest to the position among the current
/// vertex and the next `window` vertices; it never moves backwards and never jumps more than
/// `window` vertices. A loop that passes near itself, or the second lap of a circle whose
/// vertices coincide with the first lap's, therefore cannot make it jump, as long as `window`
/// vertices of travel are shorter than the distance along the path to the next close approach.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VertexTracker {
    vertex: usize,
    window: usize,
}

impl VertexTracker {
    /// Default look-ahead window in vertices (4 m at 0.4 m spacing: a step at 3 m/s and 10 Hz
    /// moves 0.75 vertex, so this tolerates many missed updates).
    pub const DEFAULT_WINDOW: usize = 10;

    /// A tracker at vertex 0 with the given window (at least 1).
    pub fn new(window: usize) -> Self {
        Self::starting_at(0, window)
    }

    /// A tracker at `vertex` with the given window (at least 1).
    pub fn starting_at(vertex: usize, window: usize) -> Self {
        Self {
            vertex,
            window: window.max(1),
        }
    }

    /// The current vertex.
    pub fn vertex(&self) -> usize {
        self.vertex
    }

    /// The window, in vertices.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Back to vertex 0.
    pub fn reset(&mut self) {
        self.vertex = 0;
    }

    /// Move to the vertex nearest `p` among vertices `current ..= current + window` (ties go to
    /// the earlier vertex) and return it.
    pub fn update(&mut self, path: &Path, p: &Vector2<f64>) -> usize {
        let v = path.vertices();
        let start = self.vertex.min(v.len() - 1);
        let end = (start + self.window).min(v.len() - 1);
        let mut best = start;
        let mut best_d2 = (v[start] - p).norm_squared();
        for (j, q) in v.iter().enumerate().take(end + 1).skip(start + 1) {
            let d2 = (q - p).norm_squared();
            if d2 < best_d2 {
                best = j;
                best_d2 = d2;
            }
        }
        self.vertex = best;
        best
    }
}

impl Default for VertexTracker {
    fn default() -> Self {
        Self::new(Self::DEFAULT_WINDOW)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn circle(radius: f64, per_lap: usize, laps: usize, ccw: bool) -> Path {
        let sign = if ccw { 1.0 } else { -1.0 };
        let pts = (0..=per_lap * laps)
            .map(|i| {
                let phi = sign * 2.0 * PI * i as f64 / per_lap as f64 - PI / 2.0 * sign;
                Vector2::new(radius * phi.cos(), radius * phi.sin())
            })
            .collect();
        Path::from_vertices(pts).unwrap()
    }

    /// Analytic counter-clockwise circle of radius `r` centred at the origin, from $(r, 0)$.
    struct Circle {
        r: f64,
        laps: f64,
    }

    impl PathGeometry for Circle {
        fn length(&self) -> f64 {
            2.0 * PI * self.r * self.laps
        }
        fn point_within(&self, d: f64) -> PathPoint {
            let a = d / self.r;
            PathPoint::from_heading(
                d,
                self.r * a.cos(),
                self.r * a.sin(),
                a + PI / 2.0,
                1.0 / self.r,
                1.0,
            )
        }
    }

    /// On the second lap of a circle the tracker keeps counting up instead of jumping back to
    /// the first lap's arc length.
    #[test]
    fn tracker_is_forward_only_across_laps() {
        let c = Circle { r: 5.0, laps: 2.0 };
        let lap = 2.0 * PI * 5.0;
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
        t.reset();
        assert_eq!(t.progress(), None);
    }

    /// The spline path's reference is the pre-`PathGeometry` evaluation, bit for bit, inside and
    /// beyond the ends (the simulator's numbers stay identical), and the generic extension and
    /// lag/contouring give the same bits as `Path`'s own methods.
    #[test]
    fn spline_reference_is_unchanged_bit_for_bit() {
        /// `Path::point` as it was before the trait (frozen copy).
        fn old_point(path: &Path, d: f64) -> PathPoint {
            let length = path.length();
            let (edge, ext) = if d < 0.0 {
                (0.0, d)
            } else if d > length {
                (length, d - length)
            } else {
                (d, 0.0)
            };
            let i = path.spline.segment(edge);
            let [r, r1, r2] = path.spline.eval_local(i, edge - path.arc[i]);
            let speed = r1.norm();
            let tangent = r1 / speed;
            let normal = Vector2::new(-tangent.y, tangent.x);
            let raw = tangent.y.atan2(tangent.x);
            let heading = path.headings[i] + wrap_angle(raw - path.headings[i]);
            if ext != 0.0 {
                return PathPoint {
                    d,
                    position: r + ext * tangent,
                    tangent,
                    normal,
                    heading,
                    curvature: 0.0,
                    speed: 1.0,
                };
            }
            let curvature = (r1.x * r2.y - r1.y * r2.x) / (speed * speed * speed);
            PathPoint {
                d,
                position: r,
                tangent,
                normal,
                heading,
                curvature,
                speed,
            }
        }
        let bits = |p: &PathPoint| {
            [
                p.d,
                p.position.x,
                p.position.y,
                p.tangent.x,
                p.tangent.y,
                p.normal.x,
                p.normal.y,
                p.heading,
                p.curvature,
                p.speed,
            ]
            .map(f64::to_bits)
        };
        let path = Path::from_curve(
            |t| Vector2::new(t, 2.0 * (0.4 * t).sin() + 0.5 * (1.1 * t).cos()),
            0.0,
            30.0,
            0.35,
        )
        .unwrap();
        let l = path.length();
        let q = Vector2::new(3.0, -1.0);
        for k in 0..=4000 {
            let d = -7.0 + (l + 14.0) * k as f64 / 4000.0;
            for d in [d, 0.0, l, l + 1e-9, -1e-9] {
                assert_eq!(bits(&path.point(d)), bits(&old_point(&path, d)), "d = {d}");
                let (lc, pt) = lag_contouring(&path, &q, d);
                assert_eq!(lc, path.lag_contouring(&q, d));
                assert_eq!(bits(&pt), bits(&path.point(d)));
            }
        }
    }

    /// An analytic curve gets the same straight extension as the spline path.
    #[test]
    fn generic_extension_is_straight() {
        let c = Circle { r: 4.0, laps: 1.0 };
        let end = c.point_within(c.length());
        let beyond = c.point_at(c.length() + 2.0);
        assert!((beyond.position - (end.position + 2.0 * end.tangent)).norm() < 1e-12);
        assert_eq!(beyond.curvature, 0.0);
        assert_eq!(beyond.speed, 1.0);
        assert_eq!(beyond.tangent, end.tangent);
        let before = c.point_at(-1.5);
        assert!((before.position - Vector2::new(4.0, -1.5)).norm() < 1e-12);
        let (lc, _) = lag_contouring(&c, &Vector2::new(0.0, 0.0), 1.0);
        assert!((lc.e_c - 4.0).abs() < 1e-12 && lc.e_lag.abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }

    /// The `fmod`-free wrap is `rem_euclid` bit for bit, inside and outside $|a + \pi| < 2\pi$,
    /// at the boundaries and for non-finite input.
    #[test]
    fn wrap_angle_matches_rem_euclid() {
        let reference = |a: f64| {
            let r = (a + PI).rem_euclid(2.0 * PI) - PI;
            if r <= -PI { r + 2.0 * PI } else { r }
        };
        let mut cases = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            3.0 * PI,
            -3.0 * PI,
            PI.next_up(),
            (-PI).next_down(),
            (-3.0 * PI).next_up(),
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            f64::MIN_POSITIVE,
        ];
        // A dense sweep over ±5 turns (steps that are not multiples of π).
        cases.extend((-200_000..=200_000).map(|i| i as f64 * 1.570_796_327e-4));
        for a in cases {
            assert_eq!(wrap_angle(a).to_bits(), reference(a).to_bits(), "a = {a:e}");
        }
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    /// The position alone is the position of the full reference point, bit for bit.
    #[test]
    fn position_within_is_the_point_position() {
        let path = circle(5.0, 37, 2, true);
        let l = path.length();
        for i in 0..=1000 {
            let d = l * i as f64 / 1000.0;
            let p = path.position_within(d);
            let q = PathGeometry::point_within(&path, d).position;
            assert_eq!(
                (p.x.to_bits(), p.y.to_bits()),
                (q.x.to_bits(), q.y.to_bits())
            );
        }
    }

    /// A straight line: every quantity has a closed form.
    #[test]
    fn straight_line_geometry() {
        let start = Vector2::new(1.0, 2.0);
        let dir = Vector2::new(1.0, 1.0).normalize();
        let pts = (0..=20).map(|i| start + dir * (0.5 * i as f64)).collect();
        let path = Path::from_vertices(pts).unwrap();
        assert!((path.length() - 10.0).abs() < 1e-12);
        for &d in &[0.0, 0.3, 3.7, 9.99, 10.0] {
            let pt = path.point(d);
            assert!((pt.position - (start + dir * d)).norm() < 1e-12, "d = {d}");
            assert!((pt.tangent - dir).norm() < 1e-12);
            assert!((pt.normal - Vector2::new(-dir.y, dir.x)).norm() < 1e-12);
            assert!((pt.heading - PI / 4.0).abs() < 1e-12);
            assert!(pt.curvature.abs() < 1e-9);
            assert!((pt.speed - 1.0).abs() < 1e-12);
        }
        // Beyond the ends the line continues.
        assert!((path.position(12.0) - (start + dir * 12.0)).norm() < 1e-12);
        assert!((path.position(-1.0) - (start - dir)).norm() < 1e-12);
        // A point 0.7 ahead of and 0.4 to the right of r(3).
        let n = Vector2::new(-dir.y, dir.x);
        let p = start + dir * 3.7 - n * 0.4;
        let lc = path.lag_contouring(&p, 3.0);
        assert!((lc.e_lag - 0.7).abs() < 1e-12);
        assert!((lc.e_c + 0.4).abs() < 1e-12);
        assert!((path.project(&p, 2.0) - 3.7).abs() < 1e-9);
    }

    /// Two laps of a counter-clockwise circle through exact vertices.
    #[test]
    fn circle_geometry() {
        let r = 5.0;
        let path = circle(r, 100, 2, true);
        let lap = 2.0 * PI * r;
        // The spline's arc length of a 100-gon-interpolating circle is the circle's to ~1e-7.
        assert!(
            (path.length() - 2.0 * lap).abs() < 1e-5,
            "{}",
            path.length()
        );
        // Interpolating a circle by a cubic spline through vertices h apart leaves position
        // errors O(h^4) and curvature errors ~(κh)²/12 relative (3e-4 here), up to ~1e-3 in the
        // two end segments where not-a-knot extrapolates.
        for k in 0..=400 {
            let d = path.length() * k as f64 / 400.0;
            let phi = d / r - PI / 2.0;
            let pt = path.point(d);
            let exact = Vector2::new(r * phi.cos(), r * phi.sin());
            assert!((pt.position - exact).norm() < 1e-5, "position at d = {d}");
            let t = Vector2::new(-phi.sin(), phi.cos());
            assert!((pt.tangent - t).norm() < 1e-4, "tangent at d = {d}");
            // Left normal of a CCW circle points at the centre.
            assert!((pt.normal + exact / r).norm() < 1e-4);
            let interior = d > 2.0 && d < path.length() - 2.0;
            let tol = if interior { 5e-4 } else { 4e-3 };
            assert!(
                (pt.curvature * r - 1.0).abs() < tol,
                "curvature {} at d = {d}",
                pt.curvature
            );
            // Heading unwrapped: starts at 0 (bottom of the circle, moving +x), grows by 2π a lap.
            assert!((pt.heading - d / r).abs() < 1e-4, "heading at d = {d}");
            assert!((pt.speed - 1.0).abs() < 1e-5);
        }
        // The centre is at contouring error +r (to the left) and zero lag, everywhere.
        let lc = path.lag_contouring(&Vector2::zeros(), 7.3);
        assert!((lc.e_c - r).abs() < 1e-5 && lc.e_lag.abs() < 1e-5);
        // Vertex 100 is the start of lap 2, at the same place as vertex 0.
        assert!((path.arc_length_at(100) - lap).abs() < 1e-5);
        assert!((path.vertices()[100] - path.vertices()[0]).norm() < 1e-12);
    }

    #[test]
    fn clockwise_circle_has_negative_curvature() {
        let r = 4.0;
        let path = circle(r, 100, 1, false);
        for k in 0..50 {
            let d = path.length() * k as f64 / 50.0;
            let pt = path.point(d);
            assert!(
                (pt.curvature * r + 1.0).abs() < 4e-3,
                "curvature {}",
                pt.curvature
            );
            assert!((pt.heading + d / r).abs() < 1e-4);
        }
    }

    /// The analytic derivatives of the lag/contouring errors agree with central differences.
    #[test]
    fn lag_contouring_derivatives_match_finite_differences() {
        let path = Path::from_curve(
            |t| Vector2::new(t, 2.0 * (0.4 * t).sin() + 0.5 * (1.1 * t).cos()),
            0.0,
            30.0,
            0.35,
        )
        .unwrap();
        let h = 1e-6;
        for (k, &(dx, dy)) in [(0.3, -0.8), (-1.2, 0.4), (0.05, 1.7), (2.0, -1.5)]
            .iter()
            .enumerate()
        {
            for &d in &[1.0, 7.77, 15.2, 23.9 + k as f64] {
                let p = path.position(d + 0.4) + Vector2::new(dx, dy);
                let lc = path.lag_contouring(&p, d);
                let fd = |f: &dyn Fn(&LagContouring) -> f64, pp: Vector2<f64>, dd: f64| {
                    let (lp, lm) = (
                        path.lag_contouring(&(p + pp), d + dd),
                        path.lag_contouring(&(p - pp), d - dd),
                    );
                    (f(&lp) - f(&lm)) / (2.0 * h)
                };
                let lag = |l: &LagContouring| l.e_lag;
                let con = |l: &LagContouring| l.e_c;
                let ex = Vector2::new(h, 0.0);
                let ey = Vector2::new(0.0, h);
                let z = Vector2::zeros();
                assert!((fd(&lag, z, h) - lc.dlag_dd).abs() < 1e-6, "dlag/dd");
                assert!((fd(&con, z, h) - lc.dc_dd).abs() < 1e-6, "dc/dd");
                assert!((fd(&lag, ex, 0.0) - lc.dlag_dp.x).abs() < 1e-7);
                assert!((fd(&lag, ey, 0.0) - lc.dlag_dp.y).abs() < 1e-7);
                assert!((fd(&con, ex, 0.0) - lc.dc_dp.x).abs() < 1e-7);
                assert!((fd(&con, ey, 0.0) - lc.dc_dp.y).abs() < 1e-7);
                // Heading and tangent are consistent with the position's derivative.
                let pt = path.point(d);
                let dr = (path.position(d + h) - path.position(d - h)) / (2.0 * h);
                assert!((dr - pt.speed * pt.tangent).norm() < 1e-7);
                let dpsi = (path.heading(d + h) - path.heading(d - h)) / (2.0 * h);
                assert!((dpsi - pt.speed * pt.curvature).abs() < 1e-5);
            }
        }
    }

    /// Resampled curves have uniform spacing and vertices on the curve.
    #[test]
    fn resampling_is_uniform() {
        let r = 6.0;
        let path = Path::from_curve(
            |a| Vector2::new(r * a.cos(), r * a.sin()),
            0.0,
            1.5 * PI,
            0.4,
        )
        .unwrap();
        let expect = 1.5 * PI * r / (1.5 * PI * r / 0.4).round();
        for w in path.arc_lengths().windows(2) {
            assert!(((w[1] - w[0]) - expect).abs() < 1e-6);
        }
        for v in path.vertices() {
            assert!((v.norm() - r).abs() < 1e-12);
        }
        // A coarse polyline: the spline passes through every control point.
        let coarse = [
            Vector2::new(0.0, 0.0),
            Vector2::new(5.0, 1.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(14.0, 4.0),
            Vector2::new(14.0, 10.0),
        ];
        let path = Path::from_polyline(&coarse, 0.3).unwrap();
        let spacing = path.mean_spacing();
        assert!((spacing - 0.3).abs() < 0.01);
        for w in path.arc_lengths().windows(2) {
            assert!(((w[1] - w[0]) - spacing).abs() < 1e-3 * spacing);
        }
        for c in &coarse {
            let mut t = VertexTracker::new(usize::MAX / 2);
            let v = t.update(&path, c);
            let d = path.project(c, path.arc_length_at(v));
            assert!((path.position(d) - c).norm() < 1e-3, "control point {c:?}");
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        assert_eq!(
            Path::from_vertices(vec![Vector2::new(0.0, 0.0)]),
            Err(DynamicsError::TooFewVertices { got: 1, min: 2 })
        );
        let nan = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(f64::NAN, 1.0),
            Vector2::new(2.0, 0.0),
        ];
        assert!(matches!(
            Path::from_vertices(nan),
            Err(DynamicsError::NonFinite { index: 1, .. })
        ));
        let dup = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(1.0, 0.0),
            Vector2::new(2.0, 0.0),
        ];
        assert!(matches!(
            Path::from_vertices(dup),
            Err(DynamicsError::DuplicatePoint { index: 2, .. })
        ));
        assert!(matches!(
            Path::from_polyline(&[Vector2::zeros(), Vector2::new(1.0, 0.0)], 0.0),
            Err(DynamicsError::InvalidParameter { .. })
        ));
        assert!(matches!(
            Path::from_curve(|t| Vector2::new(t, 0.0), 1.0, 1.0, 0.4),
            Err(DynamicsError::InvalidParameter { .. })
        ));
        assert!(matches!(
            Path::from_curve(|_| Vector2::new(1.0, 0.0), 0.0, 1.0, 0.4),
            Err(DynamicsError::TooFewVertices { .. })
        ));
        let msg = DynamicsError::DuplicatePoint {
            index: 2,
            distance: 0.0,
        }
        .to_string();
        assert!(msg.contains("vertices 1 and 2"), "{msg}");
    }

    /// Walk along `path` with a lateral offset and check the tracker follows the true vertex.
    fn walk(path: &Path, offset: f64, step: f64) {
        let mut tracker = VertexTracker::default();
        let mut last = 0;
        let mut d = 0.0;
        while d <= path.length() {
            let pt = path.point(d);
            let p = pt.position + offset * pt.normal * (0.7 * d).sin();
            let v = tracker.update(path, &p);
            assert!(v >= last, "tracker moved backwards at d = {d}");
            assert!(
                v - last <= 2,
                "tracker jumped from {last} to {v} at d = {d}"
            );
            let expect = path.vertex_at(d) as i64;
            assert!(
                (v as i64 - expect).abs() <= 1,
                "at d = {d}: vertex {v}, expected {expect}"
            );
            last = v;
            d += step;
        }
        assert!(last + 1 >= path.num_vertices() - 1);
    }

    /// A position far ahead moves the tracker by at most its window, a position behind does
    /// not move it back, and on a circle the projection from a nearby guess finds the exact
    /// closest point on the right lap.
    #[test]
    fn tracker_window_and_projection() {
        let line =
            Path::from_vertices((0..50).map(|i| Vector2::new(0.4 * i as f64, 0.0)).collect())
                .unwrap();
        let mut t = VertexTracker::starting_at(3, 10);
        assert_eq!(t.update(&line, &line.vertices()[40]), 13);
        assert_eq!(t.update(&line, &line.vertices()[5]), 13);
        assert_eq!(t.update(&line, &Vector2::new(5.85, 2.0)), 15);
        let path = circle(6.0, 100, 2, true);
        // At the end of lap 1 the start of lap 2 is chosen, not vertex 0 at the same place.
        let mut t = VertexTracker::starting_at(97, 10);
        assert_eq!(t.update(&path, &path.vertices()[0]), 100);
        // A point 0.5 m outside the circle at angle 1.3 rad past the start of lap 2.
        let lap = 2.0 * PI * 6.0;
        let phi = 1.3 - PI / 2.0;
        let p = Vector2::new(6.5 * phi.cos(), 6.5 * phi.sin());
        let d = path.project(&p, lap + 1.3 * 6.0 - 0.9);
        assert!((d - (lap + 1.3 * 6.0)).abs() < 1e-4, "{d}");
        assert!((path.lag_contouring(&p, d).e_c + 0.5).abs() < 1e-5);
    }

    #[test]
    fn tracker_does_not_jump_on_second_lap() {
        let path = circle(6.0, 100, 2, true);
        walk(&path, 0.0, 0.2);
        walk(&path, 0.3, 0.3);
    }

    /// A figure-eight (lemniscate of Gerono) crosses itself at the origin; an Archimedean spiral
    /// of 1.8 turns runs 0.6 m beside itself for most of its second turn.
    #[test]
    fn tracker_does_not_jump_on_self_approaching_loops() {
        let eight = Path::from_curve(
            |t| Vector2::new(12.0 * t.sin(), 12.0 * t.sin() * t.cos()),
            0.0,
            2.0 * PI,
            0.4,
        )
        .unwrap();
        walk(&eight, 0.2, 0.25);
        let pinch = Path::from_curve(
            |t| {
                let r = 5.0 + 0.6 * t / (2.0 * PI);
                Vector2::new(r * t.sin(), 5.0 - r * t.cos())
            },
            0.0,
            1.8 * 2.0 * PI,
            0.4,
        )
        .unwrap();
        walk(&pinch, 0.25, 0.3);
    }
}
