//! Sparse convex quadratic programs
//!
//! $$ \min_z \tfrac12 z^T P z + q^T z \quad \text{s.t.} \quad l \le A z \le u $$
//!
//! behind one [`QpBackend`] trait, so that the controller can switch solvers at run time.
//! A solver's outcome (solved, infeasible, out of iterations, …) is a [`QpStatus`], not an
//! error; [`QpError`] is for malformed problems only.
//!
//! Stage-structured optimal-control QPs have their own description, [`OcpQp`], which derives
//! the sparse form ([`OcpQp::to_qp_problem`]) so that every backend solves the same problem.
//!
//! Three backends, one file each:
//! - [`ClarabelBackend`]: interior point, accurate, **no warm start** (every solve starts from
//!   its own central point); reuses its set-up in place when the pattern is unchanged.
//! - [`OsqpBackend`]: ADMM (OSQP 0.6.3), warm-started from the previous solution, matrices
//!   updated in place when the pattern is unchanged.
//! - [`RiccatiBackend`]: interior point (Mehrotra) on an [`OcpQp`], Newton systems by a
//!   Riccati recursion over the stages; takes only stage-structured input
//!   ([`QpBackend::solve_ocp`]).
//!
//! A backend says what it supports through [`QpBackend::capabilities`] (warm start, reset of
//! the warm start, stage-structured input), so callers never test its name.
//!
//! A solve can be split for a real-time iteration: [`QpBackend::prepare`] (or
//! [`QpBackend::prepare_ocp`]) with the problem known before the measurement, then
//! [`QpBackend::solve_prepared`] (or [`QpBackend::solve_ocp_prepared`]) once the few entries
//! that depend on it are written. The defaults solve in full; OSQP moves its validation,
//! matrix update, refactorisation and warm start into the preparation (same answer, bit for
//! bit).
//!
//! Both validate the problem ([`QpProblem::validate`]) before touching the solver, report the
//! duals in one sign convention (see [`QpSolution::y`]) and count set-ups versus in-place
//! updates ([`QpBackend::stats`]).
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-qp --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `qp_getting_started` | one small optimal-control QP on every backend of `BACKEND_NAMES`, then an in-place re-solve |

mod block_csr;
pub mod clarabel_backend;
pub mod csc;
mod dense;
mod dims;
pub mod ocp;
pub mod osqp_backend;
pub mod problem;
pub mod riccati_backend;
pub mod synthetic;

pub use clarabel_backend::ClarabelBackend;
pub use csc::CscMatrix;
pub use ocp::{OcpQp, OcpStage, StageOffsets, StageRows};
pub use osqp_backend::OsqpBackend;
pub use problem::{
    INFINITE_BOUND, QpBackend, QpCapabilities, QpError, QpProblem, QpSettings, QpSolution, QpStats,
    QpStatus, is_infinite_bound, objective_value,
};
pub use riccati_backend::RiccatiBackend;

/// The names [`backend_by_name`] accepts.
pub const BACKEND_NAMES: [&str; 3] = ["clarabel", "osqp", "riccati"];

/// Builds a backend from its name: `"clarabel"`, `"osqp"` or `"riccati"` (see
/// [`BACKEND_NAMES`]).
///
/// # Errors
/// [`QpError::UnknownBackend`] for any other name; [`QpError::Data`] for out-of-range settings.
pub fn backend_by_name(name: &str, settings: QpSettings) -> Result<Box<dyn QpBackend>, QpError> {
    match name {
        "clarabel" => Ok(Box::new(ClarabelBackend::new(settings)?)),
        "osqp" => Ok(Box::new(OsqpBackend::new(settings)?)),
        "riccati" => Ok(Box::new(RiccatiBackend::new(settings)?)),
        other => Err(QpError::UnknownBackend(other.to_string())),
    }
}
