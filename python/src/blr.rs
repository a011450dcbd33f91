//! Weighted Bayesian linear regression ([`fastslow_blr::Nig`]) for regressors of dimension
//! 1 to [`MAX_DIM`]: the posterior (8)-(11), the recursive update, the re-weighting (14)-(15),
//! the predictive and the evidence.
//!
//! Matrices cross this boundary as flat row-major lists; regressor sets as flat row-major
//! `n × d` lists.

use fastslow_blr::{Nig as RNig, SuffStats};
use nalgebra::{SMatrix, SVector};
use pyo3::prelude::*;

use crate::{detached, err};

/// Largest regressor dimension supported from Python.
pub const MAX_DIM: usize = 6;

/// A NIG of any supported dimension.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AnyNig {
    D1(RNig<1>),
    D2(RNig<2>),
    D3(RNig<3>),
    D4(RNig<4>),
    D5(RNig<5>),
    D6(RNig<6>),
}

/// Evaluates `$body` with `$n` bound to the inner `Nig<D>` of any dimension.
macro_rules! each {
    ($e:expr, $n:ident => $body:expr) => {
        match $e {
            AnyNig::D1($n) => $body,
            AnyNig::D2($n) => $body,
            AnyNig::D3($n) => $body,
            AnyNig::D4($n) => $body,
            AnyNig::D5($n) => $body,
            AnyNig::D6($n) => $body,
        }
    };
}

/// Evaluates `$body` with the constant `D` set to the run-time dimension `$d`.
macro_rules! with_dim {
    ($d:expr, $body:expr) => {
        match $d {
            1 => {
                const D: usize = 1;
                $body
            }
            2 => {
                const D: usize = 2;
                $body
            }
            3 => {
                const D: usize = 3;
                $body
            }
            4 => {
                const D: usize = 4;
                $body
            }
            5 => {
                const D: usize = 5;
                $body
            }
            6 => {
                const D: usize = 6;
                $body
            }
            d => Err(format!(
                "regressor dimension {d} is not supported (1 to {MAX_DIM})"
            )),
        }
    };
}

trait Wrap {
    fn wrap(self) -> AnyNig;
}

macro_rules! impl_wrap {
    ($($d:literal => $v:ident),*) => {
        $(impl Wrap for RNig<$d> {
            fn wrap(self) -> AnyNig {
                AnyNig::$v(self)
            }
        })*
    };
}
impl_wrap!(1 => D1, 2 => D2, 3 => D3, 4 => D4, 5 => D5, 6 => D6);

fn vector<const D: usize>(v: &[f64], what: &str) -> Result<SVector<f64, D>, String> {
    if v.len() != D {
        return Err(format!("{what} has {} entries, expected {D}", v.len()));
    }
    Ok(SVector::<f64, D>::from_column_slice(v))
}

fn matrix<const D: usize>(v: &[f64], what: &str) -> Result<SMatrix<f64, D, D>, String> {
    if v.len() != D * D {
        return Err(format!("{what} has {} entries, expected {D}x{D}", v.len()));
    }
    Ok(SMatrix::<f64, D, D>::from_row_slice(v))
}

fn flat<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> Vec<f64> {
    // Row-major, the numpy default.
    (0..R)
        .flat_map(|i| (0..C).map(move |j| m[(i, j)]))
        .collect()
}

/// Sufficient statistics of `n` points: `x` row-major `n × D`, targets `y`, weights `w` (1 when
/// `None`).
fn stats<const D: usize>(x: &[f64], y: &[f64], w: Option<&[f64]>) -> Result<SuffStats<D>, String> {
    let n = y.len();
    if x.len() != n * D {
        return Err(format!(
            "x has {} entries, expected {n} rows of {D} (one row per target)",
            x.len()
        ));
    }
    if let Some(w) = w
        && w.len() != n
    {
        return Err(format!("weights has {} entries, y has {n}", w.len()));
    }
    let mut s = SuffStats::<D>::zero();
    for i in 0..n {
        let xi = SVector::<f64, D>::from_column_slice(&x[i * D..(i + 1) * D]);
        let l = w.map_or(1.0, |w| w[i]);
        s.add_point(&xi, y[i], l)
            .map_err(|e| format!("point {i}: {e}"))?;
    }
    Ok(s)
}

/// A Normal-Inverse-Gamma distribution over the weights and noise variance of
/// `y = w^T x + noise` (prior or posterior). Low-level: use `fastslow.Nig`.
#[pyclass(name = "Nig", module = "fastslow._fastslow", frozen)]
#[derive(Debug)]
pub struct PyNig {
    inner: std::sync::Mutex<AnyNig>,
}

impl PyNig {
    fn new_inner(n: AnyNig) -> Self {
        Self {
            inner: std::sync::Mutex::new(n),
        }
    }

    fn get(&self) -> PyResult<AnyNig> {
        self.inner
            .lock()
            .map(|g| *g)
            .map_err(|_| err("Nig: state lost after an earlier internal error"))
    }

    fn set(&self, n: AnyNig) -> PyResult<()> {
        let mut g = self
            .inner
            .lock()
            .map_err(|_| err("Nig: state lost after an earlier internal error"))?;
        *g = n;
        Ok(())
    }
}

#[pymethods]
impl PyNig {
    /// NIG from the mean `w0`, the covariance factor `v0` (flat row-major), shape `a0` and
    /// scale `b0`.
    #[new]
    fn py_new(py: Python<'_>, w0: Vec<f64>, v0: Vec<f64>, a0: f64, b0: f64) -> PyResult<Self> {
        let d = w0.len();
        let n = detached(py, || {
            with_dim!(d, {
                RNig::<D>::new(vector::<D>(&w0, "w0")?, matrix::<D>(&v0, "V0")?, a0, b0)
                    .map(Wrap::wrap)
                    .map_err(|e| e.to_string())
            })
        })?;
        Ok(Self::new_inner(n))
    }

    /// NIG from its mean and precision (flat row-major).
    #[staticmethod]
    fn from_precision(
        py: Python<'_>,
        w: Vec<f64>,
        precision: Vec<f64>,
        a: f64,
        b: f64,
    ) -> PyResult<Self> {
        let d = w.len();
        let n = detached(py, || {
            with_dim!(d, {
                RNig::<D>::from_precision(
                    vector::<D>(&w, "w")?,
                    matrix::<D>(&precision, "precision")?,
                    a,
                    b,
                )
                .map(Wrap::wrap)
                .map_err(|e| e.to_string())
            })
        })?;
        Ok(Self::new_inner(n))
    }

    /// The prior worth `n0` points with noise variance `noise_var` and regressor second
    /// moment `second_moment` (flat row-major).
    #[staticmethod]
    fn from_strength(
        py: Python<'_>,
        w0: Vec<f64>,
        noise_var: f64,
        n0: f64,
        second_moment: Vec<f64>,
    ) -> PyResult<Self> {
        let d = w0.len();
        let n = detached(py, || {
            with_dim!(d, {
                RNig::<D>::from_strength(
                    vector::<D>(&w0, "w0")?,
                    noise_var,
                    n0,
                    matrix::<D>(&second_moment, "second_moment")?,
                )
                .map(Wrap::wrap)
                .map_err(|e| e.to_string())
            })
        })?;
        Ok(Self::new_inner(n))
    }

    /// The posterior of weighted data under the non-informative prior (`x` flat `n × d`).
    #[staticmethod]
    #[pyo3(signature = (d, x, y, w=None))]
    fn noninformative(
        py: Python<'_>,
        d: usize,
        x: Vec<f64>,
        y: Vec<f64>,
        w: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let n = detached(py, || {
            with_dim!(d, {
                let s = stats::<D>(&x, &y, w.as_deref())?;
                RNig::<D>::from_stats_noninformative(&s)
                    .map(Wrap::wrap)
                    .map_err(|e| format!("non-informative posterior: {e}"))
            })
        })?;
        Ok(Self::new_inner(n))
    }

    /// Regressor dimension.
    #[getter]
    fn dim(&self) -> PyResult<usize> {
        Ok(each!(self.get()?, n => n.mean().len()))
    }

    /// Mean weights.
    #[getter]
    fn mean(&self) -> PyResult<Vec<f64>> {
        Ok(each!(self.get()?, n => n.mean().iter().copied().collect()))
    }

    /// Covariance factor V (flat row-major).
    #[getter]
    fn cov_factor(&self) -> PyResult<Vec<f64>> {
        Ok(each!(self.get()?, n => flat(n.cov_factor())))
    }

    /// Precision V^-1 (flat row-major).
    #[getter]
    fn precision(&self) -> PyResult<Vec<f64>> {
        Ok(each!(self.get()?, n => flat(n.precision())))
    }

    /// Shape a.
    #[getter]
    fn a(&self) -> PyResult<f64> {
        Ok(each!(self.get()?, n => n.a()))
    }

    /// Scale b.
    #[getter]
    fn b(&self) -> PyResult<f64> {
        Ok(each!(self.get()?, n => n.b()))
    }

    /// b / a.
    #[getter]
    fn noise_var(&self) -> PyResult<f64> {
        Ok(each!(self.get()?, n => n.noise_var()))
    }

    /// (b / a) V (flat row-major).
    #[getter]
    fn weight_cov(&self) -> PyResult<Vec<f64>> {
        Ok(each!(self.get()?, n => flat(&n.weight_cov())))
    }

    /// 2a.
    #[getter]
    fn dof(&self) -> PyResult<f64> {
        Ok(each!(self.get()?, n => n.dof()))
    }

    /// The posterior of weighted data with this NIG as the prior (eqs. (8)-(11)).
    #[pyo3(signature = (x, y, w=None))]
    fn posterior(
        &self,
        py: Python<'_>,
        x: Vec<f64>,
        y: Vec<f64>,
        w: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let me = self.get()?;
        let n = detached(py, || {
            each!(me, n => {
                let s = stats(&x, &y, w.as_deref())?;
                n.posterior(&s).map(Wrap::wrap).map_err(|e| e.to_string())
            })
        })?;
        Ok(Self::new_inner(n))
    }

    /// Recursive one-point update with weight `l`, in place.
    fn update(&self, x: Vec<f64>, y: f64, l: f64) -> PyResult<()> {
        let mut me = self.get()?;
        crate::guard(|| {
            each!(&mut me, n => {
                let xv = vector(&x, "x")?;
                n.update(&xv, y, l).map_err(|e| e.to_string())
            })
        })
        .map_err(err)?;
        self.set(me)
    }

    /// Re-weighting (14)-(15) that keeps the strength at `n0` points, in place.
    fn reweight(&self, n0: f64) -> PyResult<()> {
        let mut me = self.get()?;
        each!(&mut me, n => n.reweight(n0)).map_err(err)?;
        self.set(me)
    }

    /// Fast adaptation: update with weight 1, then reweight with `n0`, in place.
    fn adapt(&self, x: Vec<f64>, y: f64, n0: f64) -> PyResult<()> {
        let mut me = self.get()?;
        crate::guard(|| {
            each!(&mut me, n => {
                let xv = vector(&x, "x")?;
                n.adapt(&xv, y, n0).map_err(|e| e.to_string())
            })
        })
        .map_err(err)?;
        self.set(me)
    }

    /// Posterior predictive Student-t at each row of `x` (flat `n × d`): `(loc, scale2, dof)`.
    fn predict(&self, x: Vec<f64>) -> PyResult<(Vec<f64>, Vec<f64>, f64)> {
        let me = self.get()?;
        crate::guard(|| {
            each!(me, n => {
                let d = n.mean().len();
                if !x.len().is_multiple_of(d) {
                    return Err(format!("x has {} entries, not a multiple of d = {d}", x.len()));
                }
                let (mut loc, mut scale2) = (Vec::new(), Vec::new());
                for row in x.chunks_exact(d) {
                    if !row.iter().all(|v| v.is_finite()) {
                        return Err("non-finite regressor".into());
                    }
                    let xv = vector(row, "x")?;
                    let t = n.predictive(&xv);
                    loc.push(t.loc);
                    scale2.push(t.scale2);
                }
                Ok((loc, scale2, n.dof()))
            })
        })
        .map_err(err)
    }

    /// Log marginal likelihood of weighted data with this NIG as the prior.
    #[pyo3(signature = (x, y, w=None))]
    fn log_marginal_likelihood(
        &self,
        py: Python<'_>,
        x: Vec<f64>,
        y: Vec<f64>,
        w: Option<Vec<f64>>,
    ) -> PyResult<f64> {
        let me = self.get()?;
        detached(py, || {
            each!(me, n => {
                let s = stats(&x, &y, w.as_deref())?;
                n.log_marginal_likelihood(&s).map_err(|e| e.to_string())
            })
        })
    }

    /// An independent copy.
    fn copy(&self) -> PyResult<Self> {
        Ok(Self::new_inner(self.get()?))
    }

    fn __repr__(&self) -> PyResult<String> {
        let me = self.get()?;
        Ok(each!(me, n => format!(
            "Nig(dim={}, mean={:?}, a={}, b={})",
            n.mean().len(),
            n.mean().iter().collect::<Vec<_>>(),
            n.a(),
            n.b()
        )))
    }
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyNig>()?;
    m.add("NIG_MAX_DIM", MAX_DIM)?;
    Ok(())
}
