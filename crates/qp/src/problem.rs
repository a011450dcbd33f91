//! The QP description, the solve outcome, and the backend trait.

use crate::csc::CscMatrix;

/// Errors for malformed problems. A solver that runs and fails to converge is not an error:
/// see [`QpStatus`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum QpError {
    /// Inconsistent sizes or a broken CSC structure.
    #[error("bad QP dimensions: {0}")]
    Dimension(String),
    /// Non-finite data, or a lower bound above its upper bound.
    #[error("bad QP data: {0}")]
    Data(String),
    /// The backend could not be set up (it refused the problem before solving).
    #[error("QP backend {backend} could not be set up: {reason}")]
    Setup {
        /// Backend name.
        backend: &'static str,
        /// What the backend said.
        reason: String,
    },
    /// No backend has that name.
    #[error("unknown QP backend '{0}' (expected one of: clarabel, osqp)")]
    UnknownBackend(String),
}

/// $\min \tfrac12 z^T P z + q^T z$ s.t. $l \le A z \le u$. `P` holds the upper triangle only.
/// Infinite bounds ($\pm\infty$) mean "no bound"; $l_i = u_i$ is an equality.
#[derive(Debug, Clone, PartialEq)]
pub struct QpProblem {
    /// Upper triangle of the positive semi-definite Hessian, `n × n`.
    pub p: CscMatrix,
    /// Linear cost, length `n`.
    pub q: Vec<f64>,
    /// Constraint matrix, `m × n`.
    pub a: CscMatrix,
    /// Lower bounds, length `m` (may be `-inf`).
    pub l: Vec<f64>,
    /// Upper bounds, length `m` (may be `+inf`).
    pub u: Vec<f64>,
}

impl QpProblem {
    /// Number of variables.
    pub fn n(&self) -> usize {
        self.q.len()
    }

    /// Number of constraints.
    pub fn m(&self) -> usize {
        self.l.len()
    }

    /// Checks sizes, structure and data.
    ///
    /// # Errors
    /// [`QpError::Dimension`] or [`QpError::Data`] naming what is wrong.
    pub fn validate(&self) -> Result<(), QpError> {
        let (n, m) = (self.n(), self.m());
        self.p.check("P")?;
        self.a.check("A")?;
        if self.p.nrows != n || self.p.ncols != n {
            return Err(QpError::Dimension(format!(
                "P is {}x{} but q has length {n}",
                self.p.nrows, self.p.ncols
            )));
        }
        if !self.p.is_upper_triangular() {
            return Err(QpError::Dimension(
                "P must hold only its upper triangle".into(),
            ));
        }
        if self.a.ncols != n {
            return Err(QpError::Dimension(format!(
                "A has {} columns, expected {n}",
                self.a.ncols
            )));
        }
        if self.a.nrows != m || self.u.len() != m {
            return Err(QpError::Dimension(format!(
                "A has {} rows, l has {m} entries, u has {}",
                self.a.nrows,
                self.u.len()
            )));
        }
        if self.q.iter().any(|v| !v.is_finite()) {
            return Err(QpError::Data("q has a non-finite entry".into()));
        }
        for i in 0..m {
            let (l, u) = (self.l[i], self.u[i]);
            if l.is_nan() || u.is_nan() || l > u || l == f64::INFINITY || u == f64::NEG_INFINITY {
                return Err(QpError::Data(format!(
                    "constraint {i} has bounds [{l}, {u}]"
                )));
            }
        }
        Ok(())
    }
}

/// How a solve ended. Not an error: the caller decides what to do (the MPC falls back to its
/// shifted previous plan on anything but `Solved`/`AlmostSolved`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum QpStatus {
    /// Converged to the requested tolerances.
    Solved,
    /// Converged to reduced tolerances.
    AlmostSolved,
    /// Primal infeasible (no z satisfies the constraints).
    PrimalInfeasible,
    /// Dual infeasible (the objective is unbounded below).
    DualInfeasible,
    /// Hit the iteration limit.
    MaxIterations,
    /// Hit the time limit.
    TimeLimit,
    /// The solver broke down numerically.
    NumericalError,
}

impl QpStatus {
    /// True for `Solved` and `AlmostSolved`: the solution can be used.
    pub fn is_usable(self) -> bool {
        matches!(self, QpStatus::Solved | QpStatus::AlmostSolved)
    }

    /// A short lowercase name for tables (`solved`, `almost_solved`, …).
    pub fn name(self) -> &'static str {
        match self {
            QpStatus::Solved => "solved",
            QpStatus::AlmostSolved => "almost_solved",
            QpStatus::PrimalInfeasible => "primal_infeasible",
            QpStatus::DualInfeasible => "dual_infeasible",
            QpStatus::MaxIterations => "max_iterations",
            QpStatus::TimeLimit => "time_limit",
            QpStatus::NumericalError => "numerical_error",
        }
    }
}

/// The result of one solve.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// How the solve ended.
    pub status: QpStatus,
    /// Primal solution $z$ (length n; meaningful when `status.is_usable()`).
    pub x: Vec<f64>,
    /// Dual solution (length m).
    pub y: Vec<f64>,
    /// Objective value $\tfrac12 z^T P z + q^T z$.
    pub objective: f64,
    /// Iterations the solver took.
    pub iterations: u32,
}

/// Settings common to all backends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Absolute tolerance.
    pub eps_abs: f64,
    /// Relative tolerance.
    pub eps_rel: f64,
    /// Iteration limit.
    pub max_iter: u32,
    /// Wall-clock limit in seconds (`None`: no limit).
    pub time_limit: Option<f64>,
    /// Warm start from the previous solution where the backend supports it.
    pub warm_start: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            eps_abs: 1e-6,
            eps_rel: 1e-6,
            max_iter: 4000,
            time_limit: None,
            warm_start: true,
        }
    }
}

/// A QP solver that can be set up once and re-solved with new values.
pub trait QpBackend: Send {
    /// The backend's name (`"clarabel"`, `"osqp"`).
    fn name(&self) -> &'static str;

    /// Solves `problem`. A backend reuses its factorisation workspace and updates its matrices
    /// in place when the sparsity pattern matches the previous call's, and rebuilds otherwise.
    ///
    /// # Errors
    /// [`QpError`] only for malformed problems or a backend that refuses set-up; a solve that
    /// runs returns `Ok` with its [`QpStatus`].
    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError>;
}
