//! Weighted sufficient statistics of a linear-Gaussian dataset.

use nalgebra::{SMatrix, SVector};
use std::ops::{Add, AddAssign, Sub};

use crate::BlrError;

/// The sufficient statistics of a weighted dataset $\\{\mathbf x_i, y_i, l_i\\}$ for the model
/// $y = \mathbf w^T\mathbf x + \eta$:
/// $S_{xx} = X^T L X$, $S_{xy} = X^T L \mathbf y$, $S_{yy} = \mathbf y^T L \mathbf y$ and
/// $n = \mathrm{tr}\\,L = \sum_i l_i$ (the effective number of points).
///
/// They form a commutative monoid under `+` (merging datasets), so per-vertex statistics can be
/// kept as prefix sums and any window is one subtraction. Memory: $D^2 + D + 2$ doubles
/// (64 bytes for $D = 2$), whatever the number of points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuffStats<const D: usize> {
    /// $X^T L X$.
    pub xtlx: SMatrix<f64, D, D>,
    /// $X^T L \mathbf y$.
    pub xtly: SVector<f64, D>,
    /// $\mathbf y^T L \mathbf y$.
    pub ytly: f64,
    /// $\mathrm{tr}\\,L$, the sum of the weights.
    pub sum_w: f64,
}

impl<const D: usize> Default for SuffStats<D> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<const D: usize> SuffStats<D> {
    /// The statistics of the empty dataset.
    pub fn zero() -> Self {
        Self {
            xtlx: SMatrix::zeros(),
            xtly: SVector::zeros(),
            ytly: 0.0,
            sum_w: 0.0,
        }
    }

    /// Checks a data point: finite $\mathbf x$ and $y$, weight in $[0, 1]$.
    ///
    /// # Errors
    /// [`BlrError::NonFinite`] or [`BlrError::WeightOutOfRange`].
    pub fn check_point(x: &SVector<f64, D>, y: f64, l: f64) -> Result<(), BlrError> {
        if !x.iter().all(|v| v.is_finite()) {
            return Err(BlrError::NonFinite {
                what: "regressor x",
            });
        }
        if !y.is_finite() {
            return Err(BlrError::NonFinite { what: "target y" });
        }
        if !(0.0..=1.0).contains(&l) {
            // NaN fails `contains` too.
            return Err(BlrError::WeightOutOfRange(l));
        }
        Ok(())
    }

    /// Adds one point with weight $l \in [0, 1]$.
    ///
    /// # Errors
    /// As [`SuffStats::check_point`]; on error the statistics are unchanged.
    pub fn add_point(&mut self, x: &SVector<f64, D>, y: f64, l: f64) -> Result<(), BlrError> {
        Self::check_point(x, y, l)?;
        self.add_point_unchecked(x, y, l);
        Ok(())
    }

    /// Adds one point without checking it; for hot loops whose data were checked already.
    #[inline]
    pub fn add_point_unchecked(&mut self, x: &SVector<f64, D>, y: f64, l: f64) {
        let lx = x * l;
        self.xtlx += lx * x.transpose();
        self.xtly += lx * y;
        self.ytly += l * y * y;
        self.sum_w += l;
    }

    /// The statistics of a dataset given as (x, y, l) triples.
    ///
    /// # Errors
    /// The first bad point's error.
    pub fn from_points<'a, I>(points: I) -> Result<Self, BlrError>
    where
        I: IntoIterator<Item = (&'a SVector<f64, D>, f64, f64)>,
    {
        let mut s = Self::zero();
        for (x, y, l) in points {
            s.add_point(x, y, l)?;
        }
        Ok(s)
    }

    /// Every weight multiplied by `c` (e.g. the run weight of long-term learning, or
    /// $N_0/(N_0+1)$ of the re-weighting).
    pub fn scaled(&self, c: f64) -> Self {
        Self {
            xtlx: self.xtlx * c,
            xtly: self.xtly * c,
            ytly: self.ytly * c,
            sum_w: self.sum_w * c,
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.xtlx
            .iter()
            .chain(self.xtly.iter())
            .all(|v| v.is_finite())
            && self.ytly.is_finite()
            && self.sum_w.is_finite()
    }
}

impl<const D: usize> Add for SuffStats<D> {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self {
            xtlx: self.xtlx + o.xtlx,
            xtly: self.xtly + o.xtly,
            ytly: self.ytly + o.ytly,
            sum_w: self.sum_w + o.sum_w,
        }
    }
}

impl<const D: usize> AddAssign for SuffStats<D> {
    fn add_assign(&mut self, o: Self) {
        self.xtlx += o.xtlx;
        self.xtly += o.xtly;
        self.ytly += o.ytly;
        self.sum_w += o.sum_w;
    }
}

/// Difference of statistics: the dataset of a prefix-sum window `prefix[b] - prefix[a]`.
impl<const D: usize> Sub for SuffStats<D> {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self {
            xtlx: self.xtlx - o.xtlx,
            xtly: self.xtly - o.xtly,
            ytly: self.ytly - o.ytly,
            sum_w: self.sum_w - o.sum_w,
        }
    }
}
