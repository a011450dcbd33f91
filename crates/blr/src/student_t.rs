//! The (location-scale) Student-t distribution of BLR predictions.

use crate::special::ln_gamma;

/// A location-scale Student-t distribution $\mathcal T(\mu, s^2, \nu)$: $y = \mu + s\\,t_\nu$.
///
/// The BLR posterior predictive of a new output at $\mathbf x$ is
/// $\mathcal T\bigl(\mathbf w_N^T\mathbf x,\\; \tfrac{b_N}{a_N}(1 + \mathbf x^T V_N \mathbf x),\\;
/// 2a_N\bigr)$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StudentT {
    /// Location $\mu$ (the mean when $\nu > 1$).
    pub loc: f64,
    /// Squared scale $s^2$.
    pub scale2: f64,
    /// Degrees of freedom $\nu$.
    pub dof: f64,
}

impl StudentT {
    /// Variance $s^2\\,\nu/(\nu - 2)$; infinite for $\nu \le 2$.
    pub fn variance(&self) -> f64 {
        if self.dof > 2.0 {
            self.scale2 * self.dof / (self.dof - 2.0)
        } else {
            f64::INFINITY
        }
    }

    /// Standard deviation, the square root of [`StudentT::variance`].
    pub fn std_dev(&self) -> f64 {
        self.variance().sqrt()
    }

    /// $\ln p(y)$.
    pub fn ln_pdf(&self, y: f64) -> f64 {
        let nu = self.dof;
        let z2 = (y - self.loc).powi(2) / self.scale2;
        ln_gamma(0.5 * (nu + 1.0))
            - ln_gamma(0.5 * nu)
            - 0.5 * (nu * std::f64::consts::PI * self.scale2).ln()
            - 0.5 * (nu + 1.0) * (z2 / nu).ln_1p()
    }
}

#[cfg(test)]
mod tests {
    use super::StudentT;

    /// For large ν the density tends to the Gaussian with variance s²; for ν = 1 it is Cauchy.
    #[test]
    fn limits_are_gaussian_and_cauchy() {
        let t = StudentT {
            loc: 0.3,
            scale2: 2.0,
            dof: 1e7,
        };
        let g =
            |y: f64| -0.5 * (2.0 * std::f64::consts::PI * 2.0).ln() - (y - 0.3f64).powi(2) / 4.0;
        for y in [-2.0, 0.0, 0.3, 1.7] {
            assert!((t.ln_pdf(y) - g(y)).abs() < 1e-6, "y={y}");
        }
        let c = StudentT {
            loc: 0.0,
            scale2: 1.0,
            dof: 1.0,
        };
        let cauchy = |y: f64| -(std::f64::consts::PI * (1.0 + y * y)).ln();
        assert!((c.ln_pdf(0.7) - cauchy(0.7)).abs() < 1e-12);
        assert!(c.variance().is_infinite());
    }
}
