//! The OSQP (ADMM, operator splitting) backend, OSQP 0.6.3.
//!
//! OSQP takes $l \le A z \le u$ directly; bounds with $|b| \ge$ [`INFINITE_BOUND`](crate::INFINITE_BOUND) are passed as
//! $\pm$`OSQP_INFTY` ($10^{30}$), which OSQP treats as "no bound".
//!
//! # Status mapping
//! | OSQP `Status` | [`QpStatus`] |
//! |---|---|
//! | `Solved` | `Solved` |
//! | `SolvedInaccurate` | `AlmostSolved` |
//! | `PrimalInfeasible`, `PrimalInfeasibleInaccurate` | `PrimalInfeasible` |
//! | `DualInfeasible`, `DualInfeasibleInaccurate` | `DualInfeasible` |
//! | `MaxIterationsReached` | `MaxIterations` |
//! | `TimeLimitReached` | `TimeLimit` |
//! | `NonConvex`, any other, or a failure inside `osqp_solve` | `NumericalError` |
//!
//! # Re-solving
//! - **In place** when the shape and the sparsity patterns of $P$ and $A$ match the previous
//!   call: `update_lin_cost` and `update_bounds` always, `update_P_A` only when a value of $P$ or
//!   $A$ changed (it refactorises the KKT matrix, the expensive part). Otherwise the solver is
//!   rebuilt with `Problem::new`.
//! - **Warm start** (when [`QpSettings::warm_start`] is on): every solve starts from the last
//!   *usable* solution $(x, y)$ of the same shape, passed explicitly through `warm_start(x, y)`.
//!   Explicitly, because `update_P_A` rescales the data, so OSQP's internally kept (scaled)
//!   iterate no longer matches the scaled problem, and because a rebuilt solver keeps nothing.
//!   After an infeasible or failed solve the next one starts from the last good solution, not
//!   from the failed iterate; with none, from zero (a cold start).
//! - **Prepared** ([`QpBackend::prepare`] then [`QpBackend::solve_prepared`], the real-time
//!   iteration's split): `prepare` does all of the above but the ADMM iterations — validation,
//!   the in-place update with its refactorisation, the warm start — and `solve_prepared`
//!   overwrites only the bounds of the given rows (`update_bounds` on the kept bound vectors)
//!   and iterates. OSQP's scaling depends on $P$, $A$ and $q$ only, and `update_bounds` leaves
//!   the iterate alone, so the solver state and the answer are those of [`QpBackend::solve`] on
//!   the same problem (tested bit for bit), as long as no row changes between equality and
//!   inequality (then `update_bounds` refactorises, as a solve would).
//!
//! # Settings chosen here, and why
//! - **Polishing off** by default ([`OsqpBackend::set_polish`] turns it on). Polishing solves one
//!   extra reduced KKT system per solve, built and factorised from scratch each time: that costs
//!   about one set-up per solve, defeating the point of updating in place, and on the degenerate
//!   problems slack variables create it often fails and falls back to the ADMM answer anyway. At
//!   the default $10^{-6}$ tolerances the ADMM answer is far more accurate than the MPC's model.
//! - **Termination checked every 5 iterations** (OSQP's default is 25). A warm-started MPC
//!   re-solve often converges in fewer than 25 iterations; checking every 25 would run up to 24
//!   needless iterations (each a KKT solve) and hide the effect of the warm start. A check costs
//!   a few sparse products, cheaper than an iteration.
//! - **Adaptive $\rho$ every 25 iterations**, fixed. OSQP's default derives the interval from the
//!   measured set-up time, which makes the iteration count (and the answer's last digits) depend
//!   on machine load; a fixed interval keeps runs reproducible.
//! - Verbose off; `eps_abs`, `eps_rel`, `max_iter`, `time_limit` from [`QpSettings`].

use std::borrow::Cow;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Duration;

use osqp::{Problem, Settings, Status};

use crate::csc::CscMatrix;
use crate::problem::{
    QpBackend, QpCapabilities, QpError, QpProblem, QpSettings, QpSolution, QpStats, QpStatus,
    is_infinite_bound, objective_value,
};

/// OSQP's infinity (`OSQP_INFTY` in its `constants.h`).
const OSQP_INFTY: f64 = 1e30;

/// How many iterations between termination checks (see the module docs).
const CHECK_TERMINATION: u32 = 5;

/// How many iterations between adaptive-$\rho$ updates (see the module docs).
const ADAPTIVE_RHO_INTERVAL: u32 = 25;

/// The set-up solver and the data it currently holds.
struct Built {
    problem: Problem,
    p: CscMatrix,
    a: CscMatrix,
}

/// The OSQP backend. See the [module docs](self) for the status mapping, the warm start and the
/// chosen settings.
pub struct OsqpBackend {
    settings: QpSettings,
    polish: bool,
    built: Option<Built>,
    /// Last usable $(x, y)$: the warm start for the next solve.
    last_good: Option<(Vec<f64>, Vec<f64>)>,
    stats: QpStats,
    /// Scratch for the bounds in OSQP's form (no allocation after the first solve). After a
    /// [`QpBackend::prepare`] they hold the prepared problem's bounds, which
    /// [`QpBackend::solve_prepared`] overwrites row by row.
    l_buf: Vec<f64>,
    u_buf: Vec<f64>,
    /// A preparation not yet solved (see [`QpBackend::prepare`]).
    prepared: Option<Prepared>,
}

/// What [`QpBackend::prepare`] left for the solve: the shape it loaded and whether it set the
/// solver up from scratch (counted when the solve runs, so that each solve counts once).
#[derive(Debug, Clone, Copy)]
struct Prepared {
    n: usize,
    m: usize,
    rebuilt: bool,
}

impl std::fmt::Debug for OsqpBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OsqpBackend")
            .field("settings", &self.settings)
            .field("polish", &self.polish)
            .field("built", &self.built.is_some())
            .field("stats", &self.stats)
            .finish()
    }
}

impl OsqpBackend {
    /// A backend with the given settings (polishing off); nothing is set up until the first
    /// solve.
    ///
    /// # Errors
    /// [`QpError::Data`] when the settings are out of range (see [`QpSettings::validate`]).
    pub fn new(settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        Ok(Self {
            settings,
            polish: false,
            built: None,
            last_good: None,
            stats: QpStats::default(),
            l_buf: Vec::new(),
            u_buf: Vec::new(),
            prepared: None,
        })
    }

    /// Turns OSQP's solution polishing on or off (off by default: see the module docs). Takes
    /// effect at the next solve, which rebuilds the solver.
    pub fn set_polish(&mut self, polish: bool) {
        if polish != self.polish {
            self.polish = polish;
            self.built = None;
            self.prepared = None;
        }
    }

    /// Forgets the warm start: the next solve starts from zero, as a fresh solver would (a
    /// pending preparation, warm-started already, is dropped: its solve runs in full).
    pub fn reset_warm_start(&mut self) {
        self.last_good = None;
        self.prepared = None;
    }

    /// Solves that rebuilt the solver from scratch.
    pub fn rebuilds(&self) -> u64 {
        self.stats.rebuilds
    }

    /// Solves that updated the previous set-up in place.
    pub fn updates(&self) -> u64 {
        self.stats.updates
    }

    fn osqp_settings(&self) -> Settings {
        let s = &self.settings;
        let time_limit = s
            .time_limit
            .and_then(|t| Duration::try_from_secs_f64(t).ok());
        Settings::default()
            .verbose(false)
            .eps_abs(s.eps_abs)
            .eps_rel(s.eps_rel)
            .max_iter(s.max_iter)
            .time_limit(time_limit)
            .warm_start(s.warm_start)
            .polish(self.polish)
            .check_termination(Some(CHECK_TERMINATION))
            .adaptive_rho_interval(Some(ADAPTIVE_RHO_INTERVAL))
    }

    fn build(&self, problem: &QpProblem, l: &[f64], u: &[f64]) -> Result<Built, QpError> {
        let osqp_problem = Problem::new(
            borrow(&problem.p),
            &problem.q,
            borrow(&problem.a),
            l,
            u,
            &self.osqp_settings(),
        )
        .map_err(|e| QpError::Setup {
            backend: "osqp",
            reason: e.to_string(),
        })?;
        Ok(Built {
            problem: osqp_problem,
            p: problem.p.clone(),
            a: problem.a.clone(),
        })
    }

    /// Overwrites the values of an existing set-up; `false` if OSQP failed (then rebuild).
    fn update_in_place(built: &mut Built, problem: &QpProblem, l: &[f64], u: &[f64]) -> bool {
        let matrices_changed = built.p.nzval != problem.p.nzval || built.a.nzval != problem.a.nzval;
        // The osqp crate panics when an update's C call reports an error (e.g. a zero pivot in
        // the refactorisation); treat that as "cannot update" and rebuild, which reports errors
        // as values.
        let ok = catch_unwind(AssertUnwindSafe(|| {
            if matrices_changed {
                built
                    .problem
                    .update_P_A(borrow(&problem.p), borrow(&problem.a));
            }
            built.problem.update_lin_cost(&problem.q);
            built.problem.update_bounds(l, u);
        }))
        .is_ok();
        if ok && matrices_changed {
            built.p.nzval.clone_from(&problem.p.nzval);
            built.a.nzval.clone_from(&problem.a.nzval);
        }
        ok
    }
}

impl QpBackend for OsqpBackend {
    fn name(&self) -> &'static str {
        "osqp"
    }

    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        problem.validate()?;
        let (l, u) = self.osqp_bounds(problem);
        let result = self.solve_with_bounds(problem, &l, &u);
        (self.l_buf, self.u_buf) = (l, u);
        result
    }

    /// Validates `problem`, loads it into the solver (updating in place, and refactorising
    /// when $P$ or $A$ changed, as a solve would) and warm-starts it: everything of a solve but
    /// the ADMM iterations. The solve's count as a rebuild or an update waits for the solve.
    fn prepare(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        self.prepared = None;
        problem.validate()?;
        let (l, u) = self.osqp_bounds(problem);
        let loaded = self.load(problem, &l, &u);
        (self.l_buf, self.u_buf) = (l, u);
        let rebuilt = loaded?;
        self.warm_start(problem.n(), problem.m());
        self.prepared = Some(Prepared {
            n: problem.n(),
            m: problem.m(),
            rebuilt,
        });
        Ok(())
    }

    /// After a [`QpBackend::prepare`]: overwrites the bounds of `rows` only (OSQP's
    /// `update_bounds`, which rescales the bound vectors and refactorises only if a row
    /// changes between equality and inequality) and runs the ADMM iterations. Without a
    /// pending preparation of this shape: [`QpBackend::solve`].
    fn solve_prepared(
        &mut self,
        problem: &QpProblem,
        rows: std::ops::Range<usize>,
    ) -> Result<QpSolution, QpError> {
        let prep = match self.prepared.take() {
            Some(p) if p.n == problem.n() && p.m == problem.m() && self.built.is_some() => p,
            other => {
                self.prepared = other;
                return self.solve(problem);
            }
        };
        problem.validate_bounds(rows.clone())?;
        for i in rows {
            self.l_buf[i] = osqp_lower(problem.l[i]);
            self.u_buf[i] = osqp_upper(problem.u[i]);
        }
        let (l, u) = (&self.l_buf, &self.u_buf);
        let built = self.built.as_mut().expect("checked above");
        if catch_unwind(AssertUnwindSafe(|| built.problem.update_bounds(l, u))).is_err() {
            // As for a failed in-place update: set up from scratch, which reports errors as
            // values.
            self.built = None;
            return self.solve(problem);
        }
        if prep.rebuilt {
            self.stats.rebuilds += 1;
        } else {
            self.stats.updates += 1;
        }
        Ok(self.run(problem))
    }

    fn stats(&self) -> QpStats {
        self.stats
    }

    fn capabilities(&self) -> QpCapabilities {
        QpCapabilities {
            warm_start: self.settings.warm_start,
            reset_warm_start: true,
            stage_structured: false,
            sparse: true,
            time_shift: false,
            // ADMM iterates at least once per solve: it never returns its start unchanged.
            fixed_point_repeats: false,
        }
    }

    fn reset_warm_start(&mut self) {
        OsqpBackend::reset_warm_start(self);
    }
}

impl OsqpBackend {
    /// `problem`'s bounds in OSQP's form, in the reused buffers (taken out of `self`; put them
    /// back).
    fn osqp_bounds(&mut self, problem: &QpProblem) -> (Vec<f64>, Vec<f64>) {
        let (mut l, mut u) = (
            std::mem::take(&mut self.l_buf),
            std::mem::take(&mut self.u_buf),
        );
        l.clear();
        l.extend(problem.l.iter().map(|&b| osqp_lower(b)));
        u.clear();
        u.extend(problem.u.iter().map(|&b| osqp_upper(b)));
        (l, u)
    }

    /// [`QpBackend::solve`] after validation, with the bounds already in OSQP's form.
    fn solve_with_bounds(
        &mut self,
        problem: &QpProblem,
        l: &[f64],
        u: &[f64],
    ) -> Result<QpSolution, QpError> {
        // A preparation that set the solver up and was not solved counts as this solve's.
        let prepared_rebuild = self.prepared.take().is_some_and(|p| p.rebuilt);
        if self.load(problem, l, u)? || prepared_rebuild {
            self.stats.rebuilds += 1;
        } else {
            self.stats.updates += 1;
        }
        self.warm_start(problem.n(), problem.m());
        Ok(self.run(problem))
    }

    /// Puts `problem` into the solver: in place when the shape and patterns match the set-up
    /// (`update_P_A` only when a value of $P$ or $A$ changed), from scratch otherwise. Returns
    /// whether it set up from scratch.
    fn load(&mut self, problem: &QpProblem, l: &[f64], u: &[f64]) -> Result<bool, QpError> {
        let updated = match self.built.as_mut() {
            Some(built) if built.p.same_pattern(&problem.p) && built.a.same_pattern(&problem.a) => {
                Self::update_in_place(built, problem, l, u)
            }
            _ => false,
        };
        if !updated {
            // Drop the old workspace first: never two alive at once.
            self.built = None;
            self.built = Some(self.build(problem, l, u)?);
        }
        Ok(!updated)
    }

    /// Starts the next solve from the last usable solution of shape `(n, m)`, or from zero
    /// (when [`QpSettings::warm_start`] is on; otherwise OSQP starts cold by itself).
    fn warm_start(&mut self, n: usize, m: usize) {
        let Some(built) = self.built.as_mut() else {
            return;
        };
        if self.settings.warm_start {
            let start = self
                .last_good
                .as_ref()
                .filter(|(x, y)| x.len() == n && y.len() == m);
            let zeros;
            let (x0, y0) = match start {
                Some((x, y)) => (x.as_slice(), y.as_slice()),
                None => {
                    zeros = (vec![0.0; n], vec![0.0; m]);
                    (zeros.0.as_slice(), zeros.1.as_slice())
                }
            };
            built.problem.warm_start(x0, y0);
        }
    }

    /// Runs OSQP on the loaded, warm-started problem and maps its outcome.
    fn run(&mut self, problem: &QpProblem) -> QpSolution {
        let (n, m) = (problem.n(), problem.m());
        let built = self.built.as_mut().expect("loaded before running");
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let status = built.problem.solve();
            let iterations = status.iter();
            let (qp_status, point) = match &status {
                Status::Solved(s) => (QpStatus::Solved, Some(s.clone())),
                Status::SolvedInaccurate(s) => (QpStatus::AlmostSolved, Some(s.clone())),
                Status::MaxIterationsReached(s) => (QpStatus::MaxIterations, Some(s.clone())),
                Status::TimeLimitReached(s) => (QpStatus::TimeLimit, Some(s.clone())),
                Status::PrimalInfeasible(_) | Status::PrimalInfeasibleInaccurate(_) => {
                    (QpStatus::PrimalInfeasible, None)
                }
                Status::DualInfeasible(_) | Status::DualInfeasibleInaccurate(_) => {
                    (QpStatus::DualInfeasible, None)
                }
                _ => (QpStatus::NumericalError, None),
            };
            let point = point.map(|s| (s.x().to_vec(), s.y().to_vec()));
            (qp_status, iterations, point)
        }));
        let (status, iterations, point) = match outcome {
            Ok(o) => o,
            Err(_) => {
                // The workspace may be half-updated: do not reuse it.
                self.built = None;
                (QpStatus::NumericalError, 0, None)
            }
        };

        let (x, y, objective) = match point {
            Some((x, y)) => {
                let obj = objective_value(&problem.p, &problem.q, &x);
                (x, y, obj)
            }
            None => {
                let obj = match status {
                    QpStatus::PrimalInfeasible => f64::INFINITY,
                    QpStatus::DualInfeasible => f64::NEG_INFINITY,
                    _ => f64::NAN,
                };
                (vec![f64::NAN; n], vec![f64::NAN; m], obj)
            }
        };
        if status.is_usable() {
            // clone_from reuses the previous allocation.
            match &mut self.last_good {
                Some((lx, ly)) => {
                    lx.clone_from(&x);
                    ly.clone_from(&y);
                }
                None => self.last_good = Some((x.clone(), y.clone())),
            }
        }
        QpSolution {
            status,
            x,
            y,
            objective,
            iterations,
        }
    }
}

/// A lower bound in OSQP's form (see [`INFINITE_BOUND`](crate::INFINITE_BOUND)).
fn osqp_lower(b: f64) -> f64 {
    if is_infinite_bound(b) { -OSQP_INFTY } else { b }
}

/// An upper bound in OSQP's form.
fn osqp_upper(b: f64) -> f64 {
    if is_infinite_bound(b) { OSQP_INFTY } else { b }
}

/// A borrowed view of `m` in the osqp crate's CSC type (no copy).
fn borrow(m: &CscMatrix) -> osqp::CscMatrix<'_> {
    osqp::CscMatrix {
        nrows: m.nrows,
        ncols: m.ncols,
        indptr: Cow::Borrowed(&m.colptr),
        indices: Cow::Borrowed(&m.rowval),
        data: Cow::Borrowed(&m.nzval),
    }
}
