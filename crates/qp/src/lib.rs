//! Sparse convex quadratic programs
//!
//! $$ \min_z \tfrac12 z^T P z + q^T z \quad \text{s.t.} \quad l \le A z \le u $$
//!
//! behind one [`QpBackend`] trait, so that the controller can switch solvers at run time.
//! A solver's outcome (solved, infeasible, out of iterations, …) is a [`QpStatus`], not an
//! error; [`QpError`] is for malformed problems only.

pub mod csc;
pub mod problem;

pub use csc::CscMatrix;
pub use problem::{QpBackend, QpError, QpProblem, QpSettings, QpSolution, QpStatus};
