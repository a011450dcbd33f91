//! Stage dimensions as types, so that one stage kernel compiles both for the dimensions it
//! is used with most (known at compile time) and for any others (known at run time).
//!
//! The Riccati backend's stage blocks are tiny ($9 \times 9$ for the MPC) and its per-stage
//! loops are dominated by loop control and bounds checks when the trip counts are only known
//! at run time. Written against [`Dim`], a kernel instantiated with [`Fixed`] has constant
//! trip counts and slice lengths: the compiler unrolls the loops and removes the checks. The
//! same kernel with [`Dyn`] serves every other shape. Both run the same floating-point
//! operations in the same order, so they give the same bits (tested in the backend).

/// A dimension: a compile-time constant ([`Fixed`]) or a run-time value ([`Dyn`]).
pub(crate) trait Dim: Copy {
    /// The dimension's value.
    fn n(self) -> usize;
}

/// A dimension known at compile time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fixed<const N: usize>;

impl<const N: usize> Dim for Fixed<N> {
    #[inline(always)]
    fn n(self) -> usize {
        N
    }
}

/// A dimension known at run time.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dyn(pub(crate) usize);

impl Dim for Dyn {
    #[inline(always)]
    fn n(self) -> usize {
        self.0
    }
}

/// Calls `$f($args..., x, u, x1)` with the stage dimensions `(nx, nu, nx1)` as [`Fixed`] for
/// the shapes listed (the MPC's stages, and those of `synthetic::mpc_like_ocp`, as first,
/// middle and last stage) and as [`Dyn`] otherwise; `$generic` forces [`Dyn`] (for the tests
/// that compare the two).
macro_rules! with_dims {
    ($generic:expr, ($nx:expr, $nu:expr, $nx1:expr), $f:ident($($arg:expr),* $(,)?)) => {{
        #[allow(unused_imports)]
        use $crate::dims::{Dyn, Fixed};
        let (nx, nu, nx1): (usize, usize, usize) = ($nx, $nu, $nx1);
        match (nx, nu, nx1) {
            _ if $generic => $f($($arg,)* Dyn(nx), Dyn(nu), Dyn(nx1)),
            (9, 3, 9) => $f($($arg,)* Fixed::<9>, Fixed::<3>, Fixed::<9>),
            (0, 3, 9) => $f($($arg,)* Fixed::<0>, Fixed::<3>, Fixed::<9>),
            (9, 0, 0) => $f($($arg,)* Fixed::<9>, Fixed::<0>, Fixed::<0>),
            (6, 3, 6) => $f($($arg,)* Fixed::<6>, Fixed::<3>, Fixed::<6>),
            (0, 3, 6) => $f($($arg,)* Fixed::<0>, Fixed::<3>, Fixed::<6>),
            (6, 0, 0) => $f($($arg,)* Fixed::<6>, Fixed::<0>, Fixed::<0>),
            _ => $f($($arg,)* Dyn(nx), Dyn(nu), Dyn(nx1)),
        }
    }};
}
pub(crate) use with_dims;
