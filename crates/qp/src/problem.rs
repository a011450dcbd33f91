//! The QP description, the solve outcome, and the backend trait.

use crate::csc::CscMatrix;
use crate::ocp::OcpQp;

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
    #[error("unknown QP backend '{0}' (expected one of: clarabel, osqp, riccati)")]
    UnknownBackend(String),
    /// The backend cannot take this form of the problem (e.g. the Riccati backend given a
    /// generic sparse [`QpProblem`]; see [`QpCapabilities`]).
    #[error("QP backend {backend} does not support {what}")]
    Unsupported {
        /// Backend name.
        backend: &'static str,
        /// What it was asked to do.
        what: &'static str,
    },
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
        self.validate_bounds(0..m)
    }

    /// Checks the bounds of the rows in `rows` (the part of [`QpProblem::validate`] that a
    /// change of those bounds alone can break).
    ///
    /// # Errors
    /// [`QpError::Dimension`] when `rows` reaches beyond the rows of `l` or `u`,
    /// [`QpError::Data`] naming the first row with bad bounds.
    pub fn validate_bounds(&self, rows: std::ops::Range<usize>) -> Result<(), QpError> {
        if rows.end > self.l.len().min(self.u.len()) {
            return Err(QpError::Dimension(format!(
                "rows {rows:?} beyond the {} constraints",
                self.l.len().min(self.u.len())
            )));
        }
        for i in rows {
            let (l, u) = (self.l[i], self.u[i]);
            // A lower bound at +infinity (or an upper one at -infinity) is no bound at all but
            // an empty constraint: reject it rather than guess. See `INFINITE_BOUND`.
            if l.is_nan() || u.is_nan() || l > u || l >= INFINITE_BOUND || u <= -INFINITE_BOUND {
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
///
/// Both backends fill it the same way:
/// - `Solved`, `AlmostSolved`: the solution.
/// - `MaxIterations`, `TimeLimit`, `NumericalError`: the solver's last iterate (not a solution;
///   may be inaccurate), or NaN where the solver gives no iterate (OSQP's non-convex detection,
///   a failure inside OSQP).
/// - `PrimalInfeasible`, `DualInfeasible`: no point exists, so `x` and `y` are filled with NaN
///   (keeping their lengths) and `objective` is $+\infty$ (primal infeasible: the minimum over
///   an empty set) or $-\infty$ (dual infeasible: unbounded below).
///
/// Check [`QpStatus::is_usable`] before using `x`.
///
/// A backend told that its caller reads only the primal solution
/// ([`QpBackend::set_primal_only`]) may leave `y` empty and, for a status other than the two
/// infeasible ones, `objective` NaN (riccati does; osqp and clarabel fill both anyway).
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// How the solve ended.
    pub status: QpStatus,
    /// Primal solution $z$ (length n; meaningful when `status.is_usable()`).
    pub x: Vec<f64>,
    /// Dual solution (length m, or empty after [`QpBackend::set_primal_only`]), OSQP's sign
    /// convention for both backends: the multiplier of $l \le A z \le u$ with
    /// $P z + q + A^T y = 0$ at the optimum, $y_i > 0$ when the upper bound $u_i$ is active and
    /// $y_i < 0$ when the lower bound $l_i$ is.
    pub y: Vec<f64>,
    /// Objective value $\tfrac12 z^T P z + q^T z$, computed from `x` and the problem data (the
    /// same formula for both backends).
    pub objective: f64,
    /// Iterations the solver took.
    pub iterations: u32,
}

impl QpSolution {
    /// An empty solution for a solve to fill ([`QpBackend::solve_ocp_into`]): no vectors yet,
    /// and until a solve fills it the status `NumericalError` and a NaN objective.
    pub fn unsolved() -> Self {
        Self {
            status: QpStatus::NumericalError,
            x: Vec::new(),
            y: Vec::new(),
            objective: f64::NAN,
            iterations: 0,
        }
    }
}

/// Settings common to all backends.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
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

impl QpSettings {
    /// Checks that the tolerances are positive and finite, the iteration limit is at least 1
    /// and the time limit (if any) is positive.
    ///
    /// # Errors
    /// [`QpError::Data`] naming the bad setting.
    pub fn validate(&self) -> Result<(), QpError> {
        for (name, v) in [("eps_abs", self.eps_abs), ("eps_rel", self.eps_rel)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(QpError::Data(format!(
                    "setting {name} = {v} must be positive and finite"
                )));
            }
        }
        if self.max_iter == 0 {
            return Err(QpError::Data("setting max_iter must be at least 1".into()));
        }
        if let Some(t) = self.time_limit
            && (t.is_nan() || t <= 0.0)
        {
            return Err(QpError::Data(format!(
                "setting time_limit = {t} must be positive (use None for no limit)"
            )));
        }
        Ok(())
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

    /// How often this backend was set up from scratch versus updated in place. Backends that
    /// do not count return all zeros.
    fn stats(&self) -> QpStats {
        QpStats::default()
    }

    /// What this backend supports, so that callers never test its name. The default: a generic
    /// sparse solver without warm start.
    fn capabilities(&self) -> QpCapabilities {
        QpCapabilities::default()
    }

    /// Forgets the warm start (the next solve starts cold), keeping the set-up. The default
    /// does nothing, which is right for a backend without warm start.
    fn reset_warm_start(&mut self) {}

    /// Tells the backend whether its caller reads only the primal part of the solutions of
    /// later solves (status, `x`, iterations), as the MPC controller does: a backend that
    /// has to work for the rest may then leave [`QpSolution::y`] empty and
    /// [`QpSolution::objective`] NaN (riccati does: writing its multipliers in the sparse
    /// form's row layout and its objective were 6 % of the instructions of the MPC's steps).
    /// `false` (every backend's start) asks for the whole solution again. The default ignores it: a backend whose duals and
    /// objective come with its solution (osqp, clarabel) writes them anyway.
    fn set_primal_only(&mut self, primal_only: bool) {
        let _ = primal_only;
    }

    /// The next solve is of the next control step's problem, one stage later in time: a
    /// backend that warm-starts a stage-structured problem moves its warm start one stage
    /// earlier (stage $k$ starts from the last solution's stage $k + 1$), as acados shifts its
    /// initialisation ([`QpCapabilities::time_shift`]). The default does nothing.
    fn shift_warm_start(&mut self) {}

    /// Copies the warm start the last usable solve left (what the next solve of the same
    /// shape would start from, before any [`QpBackend::shift_warm_start`]) into `out`, as
    /// numbers that [`QpBackend::load_warm_start`] takes back, so that a caller can keep it for
    /// a later solve: the MPC controller keeps the warm starts of a run's first steps for the
    /// same steps of the next run (its start memory). Returns `false`, with `out` empty, when
    /// there is none (no usable solve yet, a shift or a preparation since) or the backend
    /// cannot. Reuses `out`'s capacity. The default cannot.
    fn save_warm_start(&self, out: &mut Vec<f64>) -> bool {
        out.clear();
        false
    }

    /// Makes a warm start saved by [`QpBackend::save_warm_start`] the start of the next solve,
    /// in place of the backend's own (and of a preparation, which is dropped). Returns `false`
    /// and changes nothing when `from` was saved from a problem of another shape than the
    /// backend's last solve (riccati: its stage dimensions and which bounds are finite), or
    /// the backend cannot (the default). A warm start only moves where the iterations begin:
    /// the solution is the solver's, within its tolerances, from any start.
    fn load_warm_start(&mut self, from: &[f64]) -> bool {
        let _ = from;
        false
    }

    /// Sets the backend up for `problem` ahead of its solve, when everything but the bounds of
    /// a few rows is known before they are (the preparation phase of a real-time iteration):
    /// a backend may validate the problem, load its matrices and vectors, factorise and
    /// warm-start here, so that the following [`QpBackend::solve_prepared`] only overwrites
    /// those rows' bounds and iterates. The default does nothing (the solve does everything).
    ///
    /// # Errors
    /// As [`QpBackend::solve`] for a malformed problem or a refused set-up (the caller may
    /// then solve the problem in full, which reports the same error).
    fn prepare(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        let _ = problem;
        Ok(())
    }

    /// Solves `problem`, which must be the problem last given to [`QpBackend::prepare`] with
    /// at most the bounds $l_i$, $u_i$ of the rows in `rows` changed. A backend that prepared
    /// may read only those rows of `problem`'s bounds (and its `p`, `q` for the objective);
    /// without a preparation to build on (none, or since invalidated) it solves `problem` in
    /// full. The default solves `problem` with [`QpBackend::solve`], which is right for every
    /// backend whose `prepare` does nothing.
    ///
    /// # Errors
    /// As [`QpBackend::solve`]. A backend that reads only `rows` reports a bad bound there as
    /// [`QpError::Data`] and `rows` beyond the problem's rows as [`QpError::Dimension`].
    fn solve_prepared(
        &mut self,
        problem: &QpProblem,
        rows: std::ops::Range<usize>,
    ) -> Result<QpSolution, QpError> {
        let _ = rows;
        self.solve(problem)
    }

    /// Solves a stage-structured problem. The solution's `x` and `y` are laid out as in
    /// [`OcpQp::to_qp_problem`], whichever backend solves it.
    ///
    /// The default converts with [`OcpQp::to_qp_problem`] (allocating) and calls
    /// [`QpBackend::solve`]; a backend with [`QpCapabilities::stage_structured`] works on the
    /// stages directly.
    ///
    /// # Errors
    /// As [`QpBackend::solve`]; [`QpError::Dimension`]/[`QpError::Data`] from
    /// [`OcpQp::validate`].
    fn solve_ocp(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        self.solve(&ocp.to_qp_problem()?)
    }

    /// [`QpBackend::prepare`] for a stage-structured problem: sets the backend up for `ocp`
    /// ahead of a [`QpBackend::solve_ocp_prepared`] in which only the initial-state data of
    /// stage 0 (its `b_vec`) may have changed. The default does nothing.
    ///
    /// # Errors
    /// As [`QpBackend::solve_ocp`] for a malformed problem.
    fn prepare_ocp(&mut self, ocp: &OcpQp) -> Result<(), QpError> {
        let _ = ocp;
        Ok(())
    }

    /// Solves `ocp`, which must be the problem last given to [`QpBackend::prepare_ocp`] with at
    /// most `b_vec` of stage 0 changed (the data the measured initial state enters when it is
    /// eliminated, as in the MPC's stage-wise form). The default is [`QpBackend::solve_ocp`].
    ///
    /// # Errors
    /// As [`QpBackend::solve_ocp`].
    fn solve_ocp_prepared(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        self.solve_ocp(ocp)
    }

    /// [`QpBackend::solve_ocp`] into the caller's `out`, whose vectors are reused: a backend
    /// that solves in place (the Riccati backend) allocates nothing once `out` has held a
    /// solution of this size, so that a control loop keeping one `out` allocates nothing per
    /// solve. On an error `out` is left as it was. The default moves
    /// [`QpBackend::solve_ocp`]'s (owned) solution into `out`.
    ///
    /// # Errors
    /// As [`QpBackend::solve_ocp`].
    fn solve_ocp_into(&mut self, ocp: &OcpQp, out: &mut QpSolution) -> Result<(), QpError> {
        *out = self.solve_ocp(ocp)?;
        Ok(())
    }

    /// [`QpBackend::solve_ocp_prepared`] into `out`, as [`QpBackend::solve_ocp_into`] is to
    /// [`QpBackend::solve_ocp`]. The default moves [`QpBackend::solve_ocp_prepared`]'s
    /// solution into `out`.
    ///
    /// # Errors
    /// As [`QpBackend::solve_ocp_prepared`].
    fn solve_ocp_prepared_into(
        &mut self,
        ocp: &OcpQp,
        out: &mut QpSolution,
    ) -> Result<(), QpError> {
        *out = self.solve_ocp_prepared(ocp)?;
        Ok(())
    }
}

/// What a [`QpBackend`] supports ([`QpBackend::capabilities`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct QpCapabilities {
    /// Each solve starts from the backend's last usable solution (when
    /// [`QpSettings::warm_start`] is on): a caller may translate the variables so that this
    /// point stands for its own initial guess (the MPC's warm-start shift).
    pub warm_start: bool,
    /// [`QpBackend::reset_warm_start`] does something.
    pub reset_warm_start: bool,
    /// [`QpBackend::solve_ocp`] exploits the stage structure (and [`QpBackend::solve`] may
    /// refuse a generic problem with [`QpError::Unsupported`]): callers with an [`OcpQp`]
    /// should hand it over rather than its sparse form.
    pub stage_structured: bool,
    /// [`QpBackend::solve`] accepts any valid sparse [`QpProblem`].
    pub sparse: bool,
    /// [`QpBackend::shift_warm_start`] moves the warm start of a stage-structured problem one
    /// stage earlier.
    pub time_shift: bool,
    /// A solve that starts from the backend's last solution and returns it unchanged
    /// (`Solved` in 0 iterations) is a fixed point: solving the same problem again right after
    /// returns the same solution, again in 0 iterations, and leaves the warm start as it was
    /// (only [`QpStats`] counts the solve). An SQP whose iterate such a solve leaves unchanged
    /// may stop there: every further iteration would linearise at the same point and repeat
    /// that solve (the MPC's controller does).
    pub fixed_point_repeats: bool,
}

/// Counters of a backend's set-up work: evidence for the controller's "allocate once" claim.
///
/// Every successful [`QpBackend::solve`] counts exactly once, as a rebuild or as an update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct QpStats {
    /// Solves that set the solver up from scratch (first solve, or the sparsity pattern,
    /// the shape or, for clarabel, the equality/inequality/free classification of a row changed).
    pub rebuilds: u64,
    /// Solves that reused the previous set-up and overwrote values in place.
    pub updates: u64,
}

impl QpStats {
    /// Total solves counted.
    pub fn solves(&self) -> u64 {
        self.rebuilds + self.updates
    }
}

/// Bounds with $|b| \ge$ this value are treated as infinite (no bound) by every backend, so
/// that both see the same problem: clarabel would otherwise keep a $10^{25}$ bound as a badly
/// scaled finite row, and OSQP treats anything above about $10^{26}$ as infinite.
pub const INFINITE_BOUND: f64 = 1e20;

/// True when `b` counts as "no bound" (see [`INFINITE_BOUND`]).
pub fn is_infinite_bound(b: f64) -> bool {
    b.abs() >= INFINITE_BOUND
}

/// $\tfrac12 z^T P z + q^T z$ with `p` holding the upper triangle of $P$ (off-diagonal entries
/// stand for both $P_{ij}$ and $P_{ji}$).
pub fn objective_value(p: &CscMatrix, q: &[f64], z: &[f64]) -> f64 {
    let mut quad = 0.0;
    for c in 0..p.ncols {
        for k in p.colptr[c]..p.colptr[c + 1] {
            let r = p.rowval[k];
            let w = if r == c { 0.5 } else { 1.0 };
            quad += w * p.nzval[k] * z[r] * z[c];
        }
    }
    quad + q.iter().zip(z).map(|(a, b)| a * b).sum::<f64>()
}
