//! Small fixed-size linear algebra the propagators need and nalgebra does not offer for
//! semi-definite matrices.

use nalgebra::SMatrix;

/// Relative tolerance of [`psd_cholesky`]: pivots above $-\text{tol}\cdot\max_i A_{ii}$ count
/// as zero, not as negative. Round-off in a covariance built from sums of outer products is of
/// order $10^{-16}\max_i A_{ii}$, so $10^{-9}$ leaves a wide margin without hiding real
/// indefiniteness.
pub(crate) const PSD_REL_TOL: f64 = 1e-9;

/// Why [`psd_cholesky`] failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NotPsd {
    /// Column at which the factorisation failed.
    pub index: usize,
    /// The pivot (or, for a zero pivot with coupling, the coupling residual's negated size).
    pub pivot: f64,
}

/// Lower-triangular $L$ with $L L^T = A$ for a symmetric positive **semi**-definite $A$.
///
/// nalgebra's Cholesky refuses singular matrices, but singular covariances are normal here (a
/// known initial heading, an actuator with certain weights), so a pivot within the tolerance of
/// zero gives a zero column instead of a failure. A zero pivot whose column still couples to
/// later rows means a negative $2\times2$ minor: that is reported as not PSD. Only the lower
/// triangle of `a` is read. No allocation.
pub(crate) fn psd_cholesky<const N: usize>(
    a: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, NotPsd> {
    let scale = (0..N).map(|i| a[(i, i)]).fold(0.0_f64, f64::max);
    let tol = PSD_REL_TOL * scale;
    let mut l = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if d > tol {
            let root = d.sqrt();
            l[(j, j)] = root;
            for i in (j + 1)..N {
                let mut r = a[(i, j)];
                for k in 0..j {
                    r -= l[(i, k)] * l[(j, k)];
                }
                l[(i, j)] = r / root;
            }
        } else if d >= -tol {
            // Zero pivot: the column must be (numerically) zero below it too, since for a PSD
            // matrix |r_ij|^2 <= d_j * d_i.
            for i in (j + 1)..N {
                let mut r = a[(i, j)];
                for k in 0..j {
                    r -= l[(i, k)] * l[(j, k)];
                }
                let bound = (tol * a[(i, i)].abs().max(tol)).sqrt() + tol;
                if r.abs() > bound {
                    return Err(NotPsd {
                        index: j,
                        pivot: -r.abs(),
                    });
                }
            }
        } else {
            return Err(NotPsd { index: j, pivot: d });
        }
    }
    Ok(l)
}

/// $(A + A^T)/2$ in place: keeps propagated covariances exactly symmetric so round-off cannot
/// accumulate into an asymmetric (and eventually indefinite) matrix over the horizon.
pub(crate) fn symmetrize<const N: usize>(a: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let m = 0.5 * (a[(i, j)] + a[(j, i)]);
            a[(i, j)] = m;
            a[(j, i)] = m;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Matrix4};

    #[test]
    fn factor_of_positive_definite_matches_product() {
        let b = Matrix3::new(1.0, 0.2, -0.3, 0.0, 2.0, 0.5, 0.4, -0.1, 0.7);
        let a = b * b.transpose();
        let l = psd_cholesky(&a).unwrap();
        assert!((l * l.transpose() - a).norm() < 1e-12);
        assert_eq!(l[(0, 1)], 0.0);
    }

    #[test]
    fn singular_psd_gives_zero_columns() {
        // Rank 2 in 4 dimensions, with a zero variance in the middle.
        let v1 = nalgebra::Vector4::new(1.0, 0.0, 2.0, 0.5);
        let v2 = nalgebra::Vector4::new(0.0, 0.0, 1.0, -1.0);
        let a: Matrix4<f64> = v1 * v1.transpose() + v2 * v2.transpose();
        let l = psd_cholesky(&a).unwrap();
        assert!((l * l.transpose() - a).norm() < 1e-12);
        assert_eq!(l.column(1).norm(), 0.0);
    }

    #[test]
    fn indefinite_is_refused() {
        let a = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1e-3, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(psd_cholesky(&a).unwrap_err().index, 1);
        // Zero diagonal with a coupling: a negative 2x2 minor hidden behind a zero pivot.
        let b = nalgebra::Matrix2::new(0.0, 1.0, 1.0, 0.0);
        assert!(psd_cholesky(&b).is_err());
    }
}
