//! The clarabel (interior-point) backend.
//!
//! # Problem conversion
//! Clarabel solves $\min \tfrac12 z^T P z + q^T z$ s.t. $A\' z + s = b$, $s \in K$ with $K$ a
//! product of cones. Each row $l_i \le a_i^T z \le u_i$ of a [`QpProblem`] becomes
//!
//! | row | clarabel rows | cone |
//! |---|---|---|
//! | $l_i = u_i$ (finite) | $a_i^T z + s = l_i$ | zero cone ($s = 0$) |
//! | $u_i$ finite | $a_i^T z + s = u_i$ | nonnegative ($u_i - a_i^T z \ge 0$) |
//! | $l_i$ finite | $-a_i^T z + s = -l_i$ | nonnegative ($a_i^T z - l_i \ge 0$) |
//! | both infinite | dropped | — |
//!
//! (a row with both bounds finite and $l_i < u_i$ gives two nonnegative rows; "infinite" means
//! $|b| \ge$ [`INFINITE_BOUND`](crate::INFINITE_BOUND)). The rows are laid out as all equalities, then all upper rows,
//! then all lower rows, so the cone list is one `ZeroConeT` and one `NonnegativeConeT`.
//! The duals map back to OSQP's convention as $y_i = z^{eq}\_i$ for an equality and
//! $y_i = z^{u}\_i - z^{l}\_i$ otherwise.
//!
//! # Status mapping
//! | clarabel `SolverStatus` | [`QpStatus`] |
//! |---|---|
//! | `Solved` | `Solved` |
//! | `AlmostSolved` | `AlmostSolved` |
//! | `PrimalInfeasible`, `AlmostPrimalInfeasible` | `PrimalInfeasible` |
//! | `DualInfeasible`, `AlmostDualInfeasible` | `DualInfeasible` |
//! | `MaxIterations` | `MaxIterations` |
//! | `MaxTime` | `TimeLimit` |
//! | `NumericalError`, `InsufficientProgress`, `Unsolved`, `CallbackTerminated` | `NumericalError` |
//!
//! # Re-solving
//! **Clarabel has no warm start**: an interior-point method starts every solve from its own
//! central initial point, so [`QpSettings::warm_start`] is ignored here. What it can reuse is its
//! set-up (equilibration, KKT pattern, symbolic factorisation): when the sparsity patterns of $P$
//! and $A$ and the classification of every row (equality / upper / lower / both / free) match
//! the previous call, the values are overwritten in place with `update_P/q/A/b`; otherwise the
//! solver is rebuilt. Presolve is switched off so that `is_data_update_allowed()` stays true (it
//! would only remove rows with infinite bounds, which this conversion already drops).

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};

use crate::csc::CscMatrix;
use crate::problem::{
    QpBackend, QpCapabilities, QpError, QpProblem, QpSettings, QpSolution, QpStats, QpStatus,
    is_infinite_bound, objective_value,
};

/// Which sides of a row $l_i \le a_i^T z \le u_i$ are real constraints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RowKind {
    /// $l_i = u_i$, finite.
    Equality,
    /// Only $u_i$ finite.
    Upper,
    /// Only $l_i$ finite.
    Lower,
    /// Both finite, $l_i < u_i$.
    Both,
    /// Both infinite: dropped.
    Free,
}

impl RowKind {
    fn of(l: f64, u: f64) -> Self {
        match (is_infinite_bound(l), is_infinite_bound(u)) {
            (false, false) if l == u => RowKind::Equality,
            (false, false) => RowKind::Both,
            (true, false) => RowKind::Upper,
            (false, true) => RowKind::Lower,
            (true, true) => RowKind::Free,
        }
    }
}

/// The original problem's structure: everything that must match for an in-place update.
#[derive(Debug, Clone, PartialEq)]
struct Layout {
    n: usize,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_nrows: usize,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    kinds: Vec<RowKind>,
}

impl Layout {
    fn matches(&self, problem: &QpProblem) -> bool {
        self.n == problem.n()
            && self.p_colptr == problem.p.colptr
            && self.p_rowval == problem.p.rowval
            && self.a_nrows == problem.a.nrows
            && self.a_colptr == problem.a.colptr
            && self.a_rowval == problem.a.rowval
            && self.kinds.len() == problem.m()
            && self
                .kinds
                .iter()
                .zip(problem.l.iter().zip(&problem.u))
                .all(|(&k, (&l, &u))| k == RowKind::of(l, u))
    }
}

/// How the converted rows and the converted $A\'$ are built from the original data.
#[derive(Debug, Clone)]
struct Conversion {
    layout: Layout,
    /// Pattern of $A\'$.
    ap_colptr: Vec<usize>,
    ap_rowval: Vec<usize>,
    /// Row of $A\'$ for the equality / upper side of original row `i` (`usize::MAX`: none).
    row_eq_or_upper: Vec<usize>,
    /// Row of $A\'$ for the lower side of original row `i` (`usize::MAX`: none).
    row_lower: Vec<usize>,
    /// For each stored entry of $A\'$: the index of the original stored entry, and its sign.
    a_source: Vec<(usize, f64)>,
    /// Number of equality rows (the zero cone), then nonnegative rows.
    n_eq: usize,
    n_ineq: usize,
}

const NONE: usize = usize::MAX;

impl Conversion {
    fn new(problem: &QpProblem) -> Self {
        let m = problem.m();
        let kinds: Vec<RowKind> = (0..m)
            .map(|i| RowKind::of(problem.l[i], problem.u[i]))
            .collect();
        let mut row_eq_or_upper = vec![NONE; m];
        let mut row_lower = vec![NONE; m];
        let mut next = 0;
        for i in 0..m {
            if kinds[i] == RowKind::Equality {
                row_eq_or_upper[i] = next;
                next += 1;
            }
        }
        let n_eq = next;
        for i in 0..m {
            if matches!(kinds[i], RowKind::Upper | RowKind::Both) {
                row_eq_or_upper[i] = next;
                next += 1;
            }
        }
        for i in 0..m {
            if matches!(kinds[i], RowKind::Lower | RowKind::Both) {
                row_lower[i] = next;
                next += 1;
            }
        }
        let n_ineq = next - n_eq;

        // A' column by column: each original entry goes to up to two new rows.
        let a = &problem.a;
        let mut a_source = Vec::with_capacity(2 * a.nnz());
        let mut colptr = Vec::with_capacity(a.ncols + 1);
        let mut rowval = Vec::with_capacity(2 * a.nnz());
        colptr.push(0);
        let mut column: Vec<(usize, usize, f64)> = Vec::new();
        for c in 0..a.ncols {
            column.clear();
            for k in a.colptr[c]..a.colptr[c + 1] {
                let r = a.rowval[k];
                if row_eq_or_upper[r] != NONE {
                    column.push((row_eq_or_upper[r], k, 1.0));
                }
                if row_lower[r] != NONE {
                    column.push((row_lower[r], k, -1.0));
                }
            }
            column.sort_unstable_by_key(|&(row, _, _)| row);
            for &(row, k, sign) in &column {
                rowval.push(row);
                a_source.push((k, sign));
            }
            colptr.push(rowval.len());
        }
        Self {
            layout: Layout {
                n: problem.n(),
                p_colptr: problem.p.colptr.clone(),
                p_rowval: problem.p.rowval.clone(),
                a_nrows: a.nrows,
                a_colptr: a.colptr.clone(),
                a_rowval: a.rowval.clone(),
                kinds,
            },
            ap_colptr: colptr,
            ap_rowval: rowval,
            row_eq_or_upper,
            row_lower,
            a_source,
            n_eq,
            n_ineq,
        }
    }

    /// Values of $A\'$ in its stored order, written into `out` (reused between solves).
    fn fill_a_values(&self, a: &CscMatrix, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.a_source.iter().map(|&(k, s)| s * a.nzval[k]));
    }

    /// $A\'$ itself.
    fn a_matrix(&self, a: &CscMatrix) -> ClCsc<f64> {
        let mut values = Vec::new();
        self.fill_a_values(a, &mut values);
        ClCsc::new(
            self.n_eq + self.n_ineq,
            a.ncols,
            self.ap_colptr.clone(),
            self.ap_rowval.clone(),
            values,
        )
    }

    /// The right-hand side $b$, written into `b` (reused between solves). Every row of $A\'$
    /// is one side of one original row, so every entry is written.
    fn fill_b_values(&self, l: &[f64], u: &[f64], b: &mut Vec<f64>) {
        b.clear();
        b.resize(self.n_eq + self.n_ineq, 0.0);
        for i in 0..l.len() {
            let r = self.row_eq_or_upper[i];
            if r != NONE {
                // Equality rows take l (= u); upper rows take u.
                b[r] = if self.layout.kinds[i] == RowKind::Equality {
                    l[i]
                } else {
                    u[i]
                };
            }
            let r = self.row_lower[i];
            if r != NONE {
                b[r] = -l[i];
            }
        }
    }

    fn cones(&self) -> Vec<SupportedConeT<f64>> {
        let mut cones = Vec::with_capacity(2);
        if self.n_eq > 0 {
            cones.push(ZeroConeT(self.n_eq));
        }
        if self.n_ineq > 0 {
            cones.push(NonnegativeConeT(self.n_ineq));
        }
        cones
    }

    /// Clarabel's duals $z$ (length of $A\'$ rows) to OSQP-convention $y$ (original rows).
    fn duals(&self, z: &[f64]) -> Vec<f64> {
        (0..self.layout.kinds.len())
            .map(|i| {
                let up = match self.row_eq_or_upper[i] {
                    NONE => 0.0,
                    r => z[r],
                };
                let lo = match self.row_lower[i] {
                    NONE => 0.0,
                    r => z[r],
                };
                up - lo
            })
            .collect()
    }
}

/// The set-up solver together with the conversion it was built from.
struct Built {
    solver: DefaultSolver<f64>,
    conversion: Conversion,
    /// Scratch for the values of $A\'$ and $b$ on updates (no allocation after the first).
    a_buf: Vec<f64>,
    b_buf: Vec<f64>,
}

/// The clarabel interior-point backend. See the [module docs](self) for the conversion, the
/// status mapping and why there is no warm start.
pub struct ClarabelBackend {
    settings: QpSettings,
    built: Option<Built>,
    stats: QpStats,
}

impl std::fmt::Debug for ClarabelBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelBackend")
            .field("settings", &self.settings)
            .field("built", &self.built.is_some())
            .field("stats", &self.stats)
            .finish()
    }
}

impl ClarabelBackend {
    /// A backend with the given settings; nothing is set up until the first solve.
    ///
    /// # Errors
    /// [`QpError::Data`] when the settings are out of range (see [`QpSettings::validate`]).
    pub fn new(settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        Ok(Self {
            settings,
            built: None,
            stats: QpStats::default(),
        })
    }

    /// Solves that rebuilt the solver from scratch.
    pub fn rebuilds(&self) -> u64 {
        self.stats.rebuilds
    }

    /// Solves that updated the previous set-up in place.
    pub fn updates(&self) -> u64 {
        self.stats.updates
    }

    fn clarabel_settings(&self) -> DefaultSettings<f64> {
        let s = &self.settings;
        let defaults = DefaultSettings::<f64>::default();
        DefaultSettings {
            verbose: false,
            max_iter: s.max_iter,
            time_limit: s.time_limit.unwrap_or(f64::INFINITY),
            tol_gap_abs: s.eps_abs,
            tol_gap_rel: s.eps_rel,
            tol_feas: s.eps_abs.min(s.eps_rel),
            // Reduced ("almost solved") tolerances must stay looser than the full ones.
            reduced_tol_gap_abs: defaults.reduced_tol_gap_abs.max(s.eps_abs),
            reduced_tol_gap_rel: defaults.reduced_tol_gap_rel.max(s.eps_rel),
            reduced_tol_feas: defaults.reduced_tol_feas.max(s.eps_abs.min(s.eps_rel)),
            presolve_enable: false,
            input_sparse_dropzeros: false,
            ..defaults
        }
    }

    fn build(&self, problem: &QpProblem) -> Result<Built, QpError> {
        let conversion = Conversion::new(problem);
        let p = to_clarabel(&problem.p);
        let a = conversion.a_matrix(&problem.a);
        let mut b = Vec::new();
        conversion.fill_b_values(&problem.l, &problem.u, &mut b);
        let solver = DefaultSolver::new(
            &p,
            &problem.q,
            &a,
            &b,
            &conversion.cones(),
            self.clarabel_settings(),
        )
        .map_err(|e| QpError::Setup {
            backend: "clarabel",
            reason: e.to_string(),
        })?;
        Ok(Built {
            solver,
            conversion,
            a_buf: Vec::new(),
            b_buf: b,
        })
    }

    /// Overwrites the values of an existing set-up; `false` if clarabel refused.
    fn update_in_place(built: &mut Built, problem: &QpProblem) -> bool {
        if !built.solver.is_data_update_allowed() {
            return false;
        }
        let c = &built.conversion;
        c.fill_a_values(&problem.a, &mut built.a_buf);
        c.fill_b_values(&problem.l, &problem.u, &mut built.b_buf);
        let s = &mut built.solver;
        s.update_P(&problem.p.nzval).is_ok()
            && s.update_q(&problem.q).is_ok()
            && s.update_A(&built.a_buf).is_ok()
            && s.update_b(&built.b_buf).is_ok()
    }
}

impl QpBackend for ClarabelBackend {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        problem.validate()?;
        let updated = match self.built.as_mut() {
            Some(built) if built.conversion.layout.matches(problem) => {
                Self::update_in_place(built, problem)
            }
            _ => false,
        };
        if updated {
            self.stats.updates += 1;
        } else {
            self.built = Some(self.build(problem)?);
            self.stats.rebuilds += 1;
        }
        let built = self.built.as_mut().expect("built just above");
        built.solver.solve();
        let sol = &built.solver.solution;
        let status = map_status(sol.status);
        let iterations = sol.iterations;
        let (n, m) = (problem.n(), problem.m());
        let (x, y, objective) = match status {
            QpStatus::PrimalInfeasible => (vec![f64::NAN; n], vec![f64::NAN; m], f64::INFINITY),
            QpStatus::DualInfeasible => (vec![f64::NAN; n], vec![f64::NAN; m], f64::NEG_INFINITY),
            _ => {
                let x = sol.x.clone();
                let y = built.conversion.duals(&sol.z);
                let obj = objective_value(&problem.p, &problem.q, &x);
                (x, y, obj)
            }
        };
        Ok(QpSolution {
            status,
            x,
            y,
            objective,
            iterations,
        })
    }

    fn stats(&self) -> QpStats {
        self.stats
    }

    fn capabilities(&self) -> QpCapabilities {
        // No warm start (see the module docs): only generic sparse input.
        QpCapabilities {
            sparse: true,
            ..QpCapabilities::default()
        }
    }
}

/// See the status table in the [module docs](self).
fn map_status(s: SolverStatus) -> QpStatus {
    match s {
        SolverStatus::Solved => QpStatus::Solved,
        SolverStatus::AlmostSolved => QpStatus::AlmostSolved,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            QpStatus::PrimalInfeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
            QpStatus::DualInfeasible
        }
        SolverStatus::MaxIterations => QpStatus::MaxIterations,
        SolverStatus::MaxTime => QpStatus::TimeLimit,
        SolverStatus::NumericalError
        | SolverStatus::InsufficientProgress
        | SolverStatus::Unsolved
        | SolverStatus::CallbackTerminated => QpStatus::NumericalError,
    }
}

fn to_clarabel(m: &CscMatrix) -> ClCsc<f64> {
    ClCsc::new(
        m.nrows,
        m.ncols,
        m.colptr.clone(),
        m.rowval.clone(),
        m.nzval.clone(),
    )
}
