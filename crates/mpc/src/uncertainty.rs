//! Reading the propagated covariance for the tightening of eqs. (24) and (26).
//!
//! The propagation itself is a [`fastslow_propagate::Propagator`] (EKF (20)-(22), sigma-point or
//! Monte Carlo) run under the ancillary feedback (32); see `MpcController::step`.

use fastslow_propagate::Matrix5;

/// $\sqrt{\mathbf n^T \Sigma_{pos} \mathbf n}$: standard deviation of the position along unit
/// direction `n` (the path normal $\mathbf t^\perp$ of (24)). Non-finite gives $+\infty$.
pub fn sigma_along(cov: &Matrix5, n: [f64; 2]) -> f64 {
    let v = n[0] * n[0] * cov[(0, 0)] + 2.0 * n[0] * n[1] * cov[(0, 1)] + n[1] * n[1] * cov[(1, 1)];
    if v.is_finite() {
        v.max(0.0).sqrt()
    } else {
        f64::INFINITY
    }
}

/// The one-sided violation probability $\epsilon = 1 - \Phi(r)$ that a constraint tightened by
/// $r\sigma$ allows for a Gaussian error (eqs. (23)-(26)).
pub fn violation_probability(r: f64) -> f64 {
    0.5 * erfc(r / std::f64::consts::SQRT_2)
}

/// Complementary error function: the Chebyshev fit `erfcc` of Numerical Recipes (fractional
/// error below $1.2\cdot10^{-7}$ everywhere).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07
                                + t * (-1.135_203_98
                                    + t * (1.488_515_87
                                        + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 { r } else { 2.0 - r }
}
