//! The QP of one SQP iteration: variable layout, row layout, and in-place assembly.
//!
//! # Variables
//! Stage $k = 0 \dots N-1$ owns 10 consecutive variables
//! $[v^{cmd}\_k, \omega^{cmd}\_k, {}^d u_k,\\; x_{k+1}, y_{k+1}, \theta_{k+1}, v_{k+1}, \omega_{k+1},
//! d_{k+1},\\; \varsigma_k]$: the inputs of step $k$, the state they lead to (with the path
//! parameter $d$), and the contouring slack $\varsigma_k \ge 0$ of that state. $s_0$, $d_0$ are
//! fixed (measured). This is the decision vector $\xi_H$ of (27) plus $d$ and the slacks.
//!
//! # Rows (14 per stage)
//! | offset | row | bounds |
//! |---|---|---|
//! | 0-4 | linearised (31): $s_{k+1} - A_k s_k - B_k u_k$ | $= f(\bar s_k,\bar u_k) - A_k\bar s_k - B_k\bar u_k$ |
//! | 5 | (18): $d_{k+1} - d_k - dt\\,{}^d u_k$ | $= 0$ ($= d_0$ for $k = 0$) |
//! | 6-8 | inputs $v^{cmd}\_k, \omega^{cmd}\_k, {}^d u_k$ | tightened box (26), $[0, u^d_{max}]$ |
//! | 9-10 | input rates $u_k - u_{k-1}$ ($u_{-1}$ = last command) | $\pm dt\cdot$ rate limit |
//! | 11 | $e^c_{lin} - \varsigma_k$ | $\le e^{c,max} - r^c\sigma^c_{k+1}$ (24) |
//! | 12 | $e^c_{lin} + \varsigma_k$ | $\ge -e^{c,max} + r^c\sigma^c_{k+1}$ |
//! | 13 | $\varsigma_k$ | $\ge 0$ |
//!
//! # The stage-wise form (for the Riccati backend)
//! The same QP is also written as an [`OcpQp`] with stages $j = 0 \dots N$, so that a
//! structure-exploiting backend ([`QpCapabilities::stage_structured`](fastslow_qp::QpCapabilities))
//! gets its stages and every backend solves one problem:
//!
//! | stage | state $\tilde x_j$ | input | general rows | soft rows |
//! |---|---|---|---|---|
//! | $0$ | none ($s_0$, $d_0$ are data) | $u_0$ | rates $u_0$ against the last command | — |
//! | $1 \dots N-1$ | $[s_j, d_j, u_{j-1}]$ (9) | $u_j$ | rates $u_j - u_{j-1}$ | contouring of $s_j$ |
//! | $N$ | $[s_N, d_N, u_{N-1}]$ (9) | none | — | contouring of $s_N$ |
//!
//! **The rate terms.** The rate cost and the rate rows couple $u_j$ with $u_{j-1}$, which a
//! stage-wise QP (and so a Riccati recursion) cannot express between inputs of different
//! stages. As in acados and HPIPM the state is augmented with the previous input: the dynamics
//! carry $\tilde x_{j+1}[6..9] = u_j$, the rate cost becomes the stage cost
//! $\tfrac12 w (u_j - \tilde x_j[6+i])^2$ (with a cross term $S_j$) and the rate rows general
//! rows $u_j - \tilde x_j[6+i]$. The cost per Riccati step grows from $(6+3)^3$ to
//! $(9+3)^3$, but the recursion stays exact and linear in $N$. The alternative, inputs in
//! increments, would move the box bounds on $u$ into general rows on the state.
//!
//! **The slack.** The contouring rows 11-13 are the soft row of stage $j = k+1$: one slack per
//! row shared by both sides, $z^l$ = `slack_linear`, $z^q$ = `slack_quadratic`, exactly rows
//! 11-13.
//!
//! **Why two forms.** The sparse form above keeps its own layout (three fewer variables and
//! rows per stage than [`OcpQp::to_qp_problem`] would give, since the copies $u_{j-1}$ are not
//! variables there) so that OSQP and clarabel solve exactly the problem they solved before; it
//! is filled by `walk`, the stage-wise form by [`fill_ocp`] from the same
//! [`Linearisation`], and a test checks that both describe one problem (same solution). A
//! solution of the stage-wise form is mapped back onto the sparse layout (variables and row
//! duals) by [`QpAssembly::solve_into`], so the controller reads one layout.
//!
//! # Assembly
//! One function walks every cost and constraint term and hands each matrix entry to a sink. At
//! construction a pattern sink records the positions (values may be zero); afterwards a value
//! sink scatters the values into the fixed CSC arrays through a precomputed index map, so the
//! sparsity pattern never changes and a backend can update its matrices in place.
//!
//! # What the measurement changes
//! Of everything in the QP, only the data of the initial state depend on the measured $s_0$
//! and $d_0$ once the linearisation point is fixed: $s_0$ enters only through the stage-0
//! dynamics offset $f(\bar s_0, \bar u_0) + A_0 (s_0 - \bar s_0) - B_0 \bar u_0$ and $d_0$
//! only through the progress row. That is [`INITIAL_ROWS`], the six equalities (rows 0-5, $l = u$)
//! of stage 0 in the sparse form (minus their share of the translation $A o$ when the QP is
//! translated), and `b_vec` of stage 0 in the stage-wise form. $P$, $q$, $A$, every other bound
//! and the translation do not: the cost is linearised about the iterate, not about $s_0$, and
//! no row couples $s_0$ with a variable (it is data). The last command $u_{-1}$ (first rate
//! term and rows 9-10) is known before the measurement. So after [`QpAssembly::update`] (and
//! [`QpAssembly::translate`]) at a predicted initial state, [`QpAssembly::update_initial`]
//! rewrites exactly those entries for the measured one, and a backend that was given the
//! predicted problem ([`QpAssembly::prepare_backend`]) is told that only those rows changed
//! ([`QpAssembly::solve_prepared_into`]; for a stage-structured backend
//! [`QpBackend::prepare_ocp`] and [`QpBackend::solve_ocp_prepared_into`]: the riccati backend
//! validates, loads, warm-starts and factorises in the preparation; the defaults do nothing
//! and solve in full). The result is the problem `update` would assemble from the measured
//! state, bit for bit (tested in the controller).

use fastslow_dynamics::State;
use fastslow_qp::{CscMatrix, OcpQp, OcpStage, QpBackend, QpError, QpProblem, QpSolution};
use nalgebra::{SMatrix, Vector5};

/// Inputs per stage: $[v^{cmd}, \omega^{cmd}, {}^d u]$.
pub const NU: usize = 3;
/// Augmented state per stage: $[x, y, \theta, v, \omega, d]$.
pub const NX: usize = 6;
/// Variables per stage (inputs, state, slack).
pub const NZ: usize = NU + NX + 1;
/// Rows per stage.
pub const NR: usize = 14;

/// Nonzero pattern of $A_s$ of eq. (31) (row, column).
const A_PATTERN: [(usize, usize); 10] = [
    (0, 0),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 4),
    (3, 3),
    (4, 4),
];
/// Nonzero pattern of $B$ of eq. (31).
const B_PATTERN: [(usize, usize); 2] = [(3, 0), (4, 1)];

/// The rows of the sparse form that depend on the measured state (see the module docs):
/// the stage-0 dynamics (31) and progress (18) equalities.
pub const INITIAL_ROWS: std::ops::Range<usize> = 0..NX;

/// Index of input `i` of stage `k`.
pub fn iu(k: usize, i: usize) -> usize {
    NZ * k + i
}
/// Index of component `j` of the augmented state $s_{k+1}$ produced by stage `k`.
pub fn is(k: usize, j: usize) -> usize {
    NZ * k + NU + j
}
/// Index of the slack of stage `k`.
pub fn islack(k: usize) -> usize {
    NZ * k + NU + NX
}
/// First row of stage `k`.
pub fn row(k: usize) -> usize {
    NR * k
}

/// Everything stage $k$ contributes, computed by the controller at the linearisation point.
/// Quantities "of the state" refer to $s_{k+1}$.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageData {
    /// $A_k = \partial f/\partial s$ at $(\bar s_k, \bar u_k)$.
    pub a: SMatrix<f64, 5, 5>,
    /// $B_k = \partial f/\partial u$.
    pub b: SMatrix<f64, 5, 2>,
    /// $f(\bar s_k, \bar u_k)$.
    pub f: Vector5<f64>,
    /// Lag error at $\bar s_{k+1}$ and its gradient in $(x, y, d)$.
    pub lag: f64,
    /// Gradient of the lag error.
    pub d_lag: [f64; 3],
    /// Contouring error at $\bar s_{k+1}$.
    pub contouring: f64,
    /// Gradient of the contouring error.
    pub d_contouring: [f64; 3],
    /// Path heading at $\bar d_{k+1}$, on the branch nearest $\bar\theta_{k+1}$.
    pub heading_ref: f64,
    /// Curvature at $\bar d_{k+1}$.
    pub curvature: f64,
    /// Speed reference $v^{ref}$ (also the progress-speed reference).
    pub v_ref: f64,
    /// Turn-rate reference $v^{ref}\kappa$.
    pub omega_ref: f64,
    /// Reference of the speed command.
    pub v_cmd_ref: f64,
    /// Reference of the turn-rate command.
    pub omega_cmd_ref: f64,
    /// Contouring tightening $r^c\sigma^c_{k+1}$ (m).
    pub contour_tightening: f64,
    /// Tightened bound on $\lvert v^{cmd}_k\rvert$.
    pub v_bound: f64,
    /// Tightened bound on $\lvert\omega^{cmd}_k\rvert$.
    pub omega_bound: f64,
}

impl StageData {
    /// A placeholder with every field zero (used to build the pattern).
    pub fn zero() -> Self {
        Self {
            a: SMatrix::zeros(),
            b: SMatrix::zeros(),
            f: Vector5::zeros(),
            lag: 0.0,
            d_lag: [0.0; 3],
            contouring: 0.0,
            d_contouring: [0.0; 3],
            heading_ref: 0.0,
            curvature: 0.0,
            v_ref: 0.0,
            omega_ref: 0.0,
            v_cmd_ref: 0.0,
            omega_cmd_ref: 0.0,
            contour_tightening: 0.0,
            v_bound: 0.0,
            omega_bound: 0.0,
        }
    }
}

/// The linearisation point and everything derived from it: the data of one QP.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// Measured state $s_0$.
    pub s0: State,
    /// Progress $d_0$.
    pub d0: f64,
    /// Last applied input $[v^{cmd}, \omega^{cmd}, {}^d u]$ (for the first rate term and row).
    pub u_prev: [f64; NU],
    /// Nominal states $\bar s_1 \dots \bar s_N$ with progress, `[x, y, θ, v, ω, d]`.
    pub z_state: Vec<[f64; NX]>,
    /// Nominal inputs $\bar u_0 \dots \bar u_{N-1}$.
    pub z_input: Vec<[f64; NU]>,
    /// Per-stage data.
    pub stages: Vec<StageData>,
}

impl Linearisation {
    /// All zeros over `horizon` stages (the vectors' lengths are the horizon's).
    pub fn zeros(horizon: usize) -> Self {
        Self {
            s0: State::zeros(),
            d0: 0.0,
            u_prev: [0.0; NU],
            z_state: vec![[0.0; NX]; horizon],
            z_input: vec![[0.0; NU]; horizon],
            stages: vec![StageData::zero(); horizon],
        }
    }

    /// Copies `other` into `self` in place, without allocating (a derived `clone_from`
    /// would allocate anew). Both are the controller's, of its horizon (the slices' copies
    /// would panic on different lengths).
    pub(crate) fn copy_from(&mut self, other: &Self) {
        // Destructured, so that a field added later must be copied here too.
        let Self {
            s0,
            d0,
            u_prev,
            z_state,
            z_input,
            stages,
        } = other;
        (self.s0, self.d0, self.u_prev) = (*s0, *d0, *u_prev);
        self.z_state.copy_from_slice(z_state);
        self.z_input.copy_from_slice(z_input);
        self.stages.copy_from_slice(stages);
    }
}

/// Scalar settings the assembly needs (copied from the configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssemblySettings {
    /// Step length.
    pub dt: f64,
    /// Cost weights.
    pub weights: crate::config::MpcWeights,
    /// Contouring limit.
    pub e_c_max: f64,
    /// Rate limit per step of $v^{cmd}$.
    pub dv_max: f64,
    /// Rate limit per step of $\omega^{cmd}$.
    pub domega_max: f64,
    /// Largest progress speed.
    pub progress_max: f64,
    /// Linear slack penalty.
    pub slack_linear: f64,
    /// Quadratic slack penalty.
    pub slack_quadratic: f64,
}

trait Sink {
    fn p(&mut self, i: usize, j: usize, v: f64);
    fn a(&mut self, r: usize, c: usize, v: f64);
}

struct PatternSink {
    p: Vec<(usize, usize, f64)>,
    a: Vec<(usize, usize, f64)>,
}

impl Sink for PatternSink {
    fn p(&mut self, i: usize, j: usize, _v: f64) {
        self.p.push((i.min(j), i.max(j), 0.0));
    }
    fn a(&mut self, r: usize, c: usize, _v: f64) {
        self.a.push((r, c, 0.0));
    }
}

struct ValueSink<'a> {
    p_nz: &'a mut [f64],
    p_map: &'a [usize],
    p_at: usize,
    a_nz: &'a mut [f64],
    a_map: &'a [usize],
    a_at: usize,
}

impl Sink for ValueSink<'_> {
    #[inline]
    fn p(&mut self, _i: usize, _j: usize, v: f64) {
        self.p_nz[self.p_map[self.p_at]] += v;
        self.p_at += 1;
    }
    #[inline]
    fn a(&mut self, _r: usize, _c: usize, v: f64) {
        self.a_nz[self.a_map[self.a_at]] += v;
        self.a_at += 1;
    }
}

/// The QP of the controller with its fixed sparsity pattern.
#[derive(Debug, Clone)]
pub struct QpAssembly {
    horizon: usize,
    problem: QpProblem,
    p_map: Vec<usize>,
    a_map: Vec<usize>,
    /// The stage-wise form (see the module docs).
    ocp: OcpQp,
    /// Keep `ocp` up to date in [`QpAssembly::update`] (only a stage-structured backend reads
    /// it; the others do not pay for filling it).
    fill_stagewise: bool,
    /// Sparse-layout variable $i$ is stage-wise variable `x_map[i]`.
    x_map: Vec<usize>,
    /// Sparse-layout row $i$ is stage-wise row `y_map[i]`.
    y_map: Vec<usize>,
    /// $(A o)_i$ of the rows [`INITIAL_ROWS`] from the last [`QpAssembly::translate`] (`None`
    /// when the QP is not translated), for [`QpAssembly::update_initial`].
    initial_shift: Option<[f64; NX]>,
    /// A stage-structured backend's solution in the stage-wise layout, kept so that a solve
    /// reuses its vectors ([`QpAssembly::solve_into`]).
    stage_solution: QpSolution,
}

impl QpAssembly {
    /// Allocates the QP for `horizon` stages and records its sparsity pattern.
    ///
    /// # Errors
    /// [`QpError`] if the pattern cannot be built (cannot happen for a positive horizon).
    pub fn new(horizon: usize, settings: &AssemblySettings) -> Result<Self, QpError> {
        let n = NZ * horizon;
        let m = NR * horizon;
        let lin = Linearisation::zeros(horizon);
        let mut sink = PatternSink {
            p: Vec::new(),
            a: Vec::new(),
        };
        let (mut q, mut l, mut u) = (vec![0.0; n], vec![0.0; m], vec![0.0; m]);
        walk(horizon, settings, &lin, &mut sink, &mut q, &mut l, &mut u);
        let p = CscMatrix::from_triplets(n, n, &sink.p)?;
        let a = CscMatrix::from_triplets(m, n, &sink.a)?;
        let locate = |mat: &CscMatrix, r: usize, c: usize| -> usize {
            let (s, e) = (mat.colptr[c], mat.colptr[c + 1]);
            s + mat.rowval[s..e]
                .binary_search(&r)
                .expect("every recorded entry is in the pattern")
        };
        let p_map = sink.p.iter().map(|&(r, c, _)| locate(&p, r, c)).collect();
        let a_map = sink.a.iter().map(|&(r, c, _)| locate(&a, r, c)).collect();
        let ocp = ocp_shape(horizon);
        let (x_map, y_map) = layout_maps(&ocp, horizon);
        let mut assembly = Self {
            horizon,
            problem: QpProblem { p, q, a, l, u },
            p_map,
            a_map,
            ocp,
            fill_stagewise: false,
            x_map,
            y_map,
            initial_shift: None,
            stage_solution: QpSolution::unsolved(),
        };
        fill_ocp(&mut assembly.ocp, settings, &lin);
        Ok(assembly)
    }

    /// The current QP in stage-wise form (filled by [`QpAssembly::update`] when
    /// [`QpAssembly::set_stagewise`] is on; in the untranslated variables $z$).
    pub fn ocp(&self) -> &OcpQp {
        &self.ocp
    }

    /// Whether [`QpAssembly::update`] also fills the stage-wise form (off by default: only a
    /// stage-structured backend needs it).
    pub fn set_stagewise(&mut self, on: bool) {
        self.fill_stagewise = on;
    }

    /// Whether [`QpAssembly::update`] fills the stage-wise form ([`QpAssembly::set_stagewise`]).
    pub fn stagewise(&self) -> bool {
        self.fill_stagewise
    }

    /// Sparse-layout variable `i` as an index into the stage-wise form's variables
    /// ([`OcpQp::var_offsets`] layout).
    pub fn stagewise_index(&self, i: usize) -> usize {
        self.x_map[i]
    }

    /// Solves the current QP with `backend` into `out`: the stage-wise form through
    /// [`QpBackend::solve_ocp_into`] for a stage-structured backend (the solution mapped back
    /// onto the sparse layout: `x` in [`iu`]/[`is`]/[`islack`] order, `y` per sparse row), the
    /// sparse form through [`QpBackend::solve`] otherwise. With a backend that solves in place
    /// (the Riccati backend) this allocates nothing once `out` has held a solution: the
    /// stage-wise solution goes into a buffer of the assembly's and is copied into `out`'s
    /// vectors. (A sparse backend's [`QpBackend::solve`] returns an owned solution, which is
    /// moved into `out`.) On an error `out` is left as it was.
    ///
    /// # Errors
    /// As the backend's solve.
    pub fn solve_into(
        &mut self,
        backend: &mut dyn QpBackend,
        out: &mut QpSolution,
    ) -> Result<(), QpError> {
        if !backend.capabilities().stage_structured {
            *out = backend.solve(&self.problem)?;
            return Ok(());
        }
        backend.solve_ocp_into(&self.ocp, &mut self.stage_solution)?;
        self.to_sparse_layout(out);
        Ok(())
    }

    /// Sets `backend` up for the current QP ahead of a [`QpAssembly::solve_prepared_into`]
    /// (see the module docs): [`QpBackend::prepare`] with the sparse form, or
    /// [`QpBackend::prepare_ocp`] with the stage-wise form for a stage-structured backend.
    ///
    /// # Errors
    /// As the backend's preparation.
    pub fn prepare_backend(&self, backend: &mut dyn QpBackend) -> Result<(), QpError> {
        if backend.capabilities().stage_structured {
            return backend.prepare_ocp(&self.ocp);
        }
        backend.prepare(&self.problem)
    }

    /// [`QpAssembly::solve_into`] after a [`QpAssembly::prepare_backend`] and a
    /// [`QpAssembly::update_initial`]: the sparse form through [`QpBackend::solve_prepared`]
    /// with [`INITIAL_ROWS`] as the changed rows, or the stage-wise form (of which only stage
    /// 0's `b_vec` changed) through [`QpBackend::solve_ocp_prepared_into`], mapped back as in
    /// `solve_into`.
    ///
    /// # Errors
    /// As the backend's solve.
    pub fn solve_prepared_into(
        &mut self,
        backend: &mut dyn QpBackend,
        out: &mut QpSolution,
    ) -> Result<(), QpError> {
        if !backend.capabilities().stage_structured {
            *out = backend.solve_prepared(&self.problem, INITIAL_ROWS)?;
            return Ok(());
        }
        backend.solve_ocp_prepared_into(&self.ocp, &mut self.stage_solution)?;
        self.to_sparse_layout(out);
        Ok(())
    }

    /// The stage-wise solution in `stage_solution` on the sparse layout (variables and row
    /// duals), into `out`'s vectors. A solution without duals (a backend asked for the primal
    /// solution only, [`QpBackend::set_primal_only`]) gives one without duals.
    fn to_sparse_layout(&self, out: &mut QpSolution) {
        let sol = &self.stage_solution;
        out.x.clear();
        out.x.extend(self.x_map.iter().map(|&j| sol.x[j]));
        out.y.clear();
        if sol.y.len() == self.ocp.nrow() {
            out.y.extend(self.y_map.iter().map(|&j| sol.y[j]));
        }
        out.status = sol.status;
        out.objective = sol.objective;
        out.iterations = sol.iterations;
    }

    /// Rewrites the entries that depend on the measured state (see the module docs) from
    /// `lin`: the bounds of [`INITIAL_ROWS`] (translated as the last
    /// [`QpAssembly::translate`] did) and, when filled, `b_vec` of stage 0 of the stage-wise
    /// form. `lin` must be the linearisation of the last [`QpAssembly::update`] with at most
    /// `d0` and `stages[0].f` changed; everything else is left as that update wrote it.
    pub fn update_initial(&mut self, lin: &Linearisation) {
        let rhs = dynamics_offset(&lin.stages[0], &lin.z_input[0]);
        let values = [rhs[0], rhs[1], rhs[2], rhs[3], rhs[4], lin.d0];
        let pr = &mut self.problem;
        for (i, &v) in INITIAL_ROWS.zip(values.iter()) {
            // As `translate`: a finite bound moves by (A o)_i.
            let v = match &self.initial_shift {
                Some(ao) if v.is_finite() => v - ao[i],
                _ => v,
            };
            pr.l[i] = v;
            pr.u[i] = v;
        }
        if self.fill_stagewise {
            let b = &mut self.ocp.stages[0].b_vec;
            b[..5].copy_from_slice(rhs.as_slice());
            b[5] = lin.d0;
        }
    }

    /// The current QP.
    pub fn problem(&self) -> &QpProblem {
        &self.problem
    }

    /// Number of stages.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Overwrites every value of the QP from `lin`, keeping the pattern: the sparse form
    /// ([`QpAssembly::update_sparse`]) and, when [`QpAssembly::set_stagewise`] is on, the
    /// stage-wise form ([`QpAssembly::update_stagewise`]).
    pub fn update(&mut self, settings: &AssemblySettings, lin: &Linearisation) {
        self.update_sparse(settings, lin);
        if self.fill_stagewise {
            self.update_stagewise(settings, lin);
        }
    }

    /// Overwrites the stage-wise form from `lin` (whether or not [`QpAssembly::set_stagewise`]
    /// is on), leaving the sparse form as it is: for a stage-structured backend, which solves
    /// only this form, when the sparse form is written only for the QP that is kept (see
    /// [`QpAssembly::update_sparse`]).
    pub fn update_stagewise(&mut self, settings: &AssemblySettings, lin: &Linearisation) {
        fill_ocp(&mut self.ocp, settings, lin);
    }

    /// Overwrites every value of the sparse form from `lin`, keeping the pattern (untranslated:
    /// [`QpAssembly::translate`] after it if needed). Everything but a stage-structured backend
    /// solves this form; with one, [`QpAssembly::problem`] still shows it.
    pub fn update_sparse(&mut self, settings: &AssemblySettings, lin: &Linearisation) {
        let pr = &mut self.problem;
        pr.p.nzval.iter_mut().for_each(|v| *v = 0.0);
        pr.a.nzval.iter_mut().for_each(|v| *v = 0.0);
        pr.q.iter_mut().for_each(|v| *v = 0.0);
        let mut sink = ValueSink {
            p_nz: &mut pr.p.nzval,
            p_map: &self.p_map,
            p_at: 0,
            a_nz: &mut pr.a.nzval,
            a_map: &self.a_map,
            a_at: 0,
        };
        walk(
            self.horizon,
            settings,
            lin,
            &mut sink,
            &mut pr.q,
            &mut pr.l,
            &mut pr.u,
        );
        debug_assert_eq!(sink.p_at, self.p_map.len());
        debug_assert_eq!(sink.a_at, self.a_map.len());
        self.initial_shift = None;
    }
}

impl QpAssembly {
    /// Rewrites the QP in the translated variable $w = z - o$: $q \leftarrow q + P o$,
    /// $l \leftarrow l - A o$, $u \leftarrow u - A o$ (infinite bounds stay infinite). $P$ and
    /// $A$ are unchanged, so the backend still updates in place; a solution $w^\*$ gives
    /// $z^\* = w^\* + o$. `scratch` must have length $m$.
    pub fn translate(&mut self, o: &[f64], scratch: &mut [f64]) {
        let pr = &mut self.problem;
        // q += P o with P symmetric, stored as its upper triangle.
        for c in 0..pr.p.ncols {
            for t in pr.p.colptr[c]..pr.p.colptr[c + 1] {
                let r = pr.p.rowval[t];
                let v = pr.p.nzval[t];
                pr.q[r] += v * o[c];
                if r != c {
                    pr.q[c] += v * o[r];
                }
            }
        }
        scratch.iter_mut().for_each(|v| *v = 0.0);
        for (c, oc) in o.iter().enumerate().take(pr.a.ncols) {
            for t in pr.a.colptr[c]..pr.a.colptr[c + 1] {
                scratch[pr.a.rowval[t]] += pr.a.nzval[t] * oc;
            }
        }
        for (i, ao) in scratch.iter().enumerate() {
            if pr.l[i].is_finite() {
                pr.l[i] -= ao;
            }
            if pr.u[i].is_finite() {
                pr.u[i] -= ao;
            }
        }
        let mut shift = [0.0; NX];
        shift.copy_from_slice(&scratch[INITIAL_ROWS]);
        self.initial_shift = Some(shift);
    }
}

/// Adds $\tfrac12 w (\mathbf c^T z_{idx} + c_0)^2$ to the cost.
#[inline]
fn quad<S: Sink>(sink: &mut S, q: &mut [f64], w: f64, idx: &[usize], coef: &[f64], c0: f64) {
    for a in 0..idx.len() {
        for b in a..idx.len() {
            sink.p(idx[a], idx[b], w * coef[a] * coef[b]);
        }
        q[idx[a]] += w * c0 * coef[a];
    }
}

/// Walks every cost term and constraint row in a fixed order (see the module docs).
fn walk<S: Sink>(
    horizon: usize,
    st: &AssemblySettings,
    lin: &Linearisation,
    sink: &mut S,
    q: &mut [f64],
    l: &mut [f64],
    u: &mut [f64],
) {
    let w = &st.weights;
    let inf = f64::INFINITY;
    for k in 0..horizon {
        let sd = &lin.stages[k];
        let zs = &lin.z_state[k];
        let r0 = row(k);
        let (ix, iy, ith, iv, iom, id) =
            (is(k, 0), is(k, 1), is(k, 2), is(k, 3), is(k, 4), is(k, 5));
        let xyd = [ix, iy, id];
        let pbar = [zs[0], zs[1], zs[5]];

        // ---- cost on s_{k+1} (19) ----
        let c_lag = sd.lag - dot3(&sd.d_lag, &pbar);
        quad(sink, q, w.lag, &xyd, &sd.d_lag, c_lag);
        let c_con = sd.contouring - dot3(&sd.d_contouring, &pbar);
        quad(sink, q, w.contouring, &xyd, &sd.d_contouring, c_con);
        // e^θ ≈ θ − (φ̄ + κ (d − d̄)).
        let c_head = -(sd.heading_ref - sd.curvature * zs[5]);
        quad(
            sink,
            q,
            w.heading,
            &[ith, id],
            &[1.0, -sd.curvature],
            c_head,
        );
        quad(sink, q, w.speed, &[iv], &[1.0], -sd.v_ref);
        quad(sink, q, w.turn_rate, &[iom], &[1.0], -sd.omega_ref);

        // ---- cost on u_k: from references, rates ----
        let refs = [sd.v_cmd_ref, sd.omega_cmd_ref, sd.v_ref];
        let wref = [w.v_cmd, w.omega_cmd, w.progress];
        let wrate = [w.v_cmd_rate, w.omega_cmd_rate, w.progress_rate];
        for i in 0..NU {
            quad(sink, q, wref[i], &[iu(k, i)], &[1.0], -refs[i]);
            if k == 0 {
                quad(sink, q, wrate[i], &[iu(0, i)], &[1.0], -lin.u_prev[i]);
            } else {
                quad(
                    sink,
                    q,
                    wrate[i],
                    &[iu(k - 1, i), iu(k, i)],
                    &[-1.0, 1.0],
                    0.0,
                );
            }
        }
        // ---- slack: exact L1 penalty plus a small quadratic ----
        sink.p(islack(k), islack(k), st.slack_quadratic);
        q[islack(k)] += st.slack_linear;

        // ---- rows 0-4: linearised dynamics (31) ----
        let mut rhs = dynamics_offset(sd, &lin.z_input[k]);
        for j in 0..5 {
            sink.a(r0 + j, is(k, j), 1.0);
        }
        if k > 0 {
            let prev = &lin.z_state[k - 1];
            for &(j, i) in &A_PATTERN {
                sink.a(r0 + j, is(k - 1, i), -sd.a[(j, i)]);
                rhs[j] -= sd.a[(j, i)] * prev[i];
            }
        }
        // With s_0 fixed, A_0 (s_0 − s̄_0) vanishes: s̄_0 = s_0.
        for &(j, i) in &B_PATTERN {
            sink.a(r0 + j, iu(k, i), -sd.b[(j, i)]);
        }
        for j in 0..5 {
            l[r0 + j] = rhs[j];
            u[r0 + j] = rhs[j];
        }
        // ---- row 5: progress (18) ----
        sink.a(r0 + 5, id, 1.0);
        sink.a(r0 + 5, iu(k, 2), -st.dt);
        if k > 0 {
            sink.a(r0 + 5, is(k - 1, 5), -1.0);
            l[r0 + 5] = 0.0;
            u[r0 + 5] = 0.0;
        } else {
            l[r0 + 5] = lin.d0;
            u[r0 + 5] = lin.d0;
        }
        // ---- rows 6-8: (tightened) input box ----
        for i in 0..NU {
            sink.a(r0 + 6 + i, iu(k, i), 1.0);
        }
        l[r0 + 6] = -sd.v_bound;
        u[r0 + 6] = sd.v_bound;
        l[r0 + 7] = -sd.omega_bound;
        u[r0 + 7] = sd.omega_bound;
        l[r0 + 8] = 0.0;
        u[r0 + 8] = st.progress_max;
        // ---- rows 9-10: input rates ----
        let dmax = [st.dv_max, st.domega_max];
        for i in 0..2 {
            sink.a(r0 + 9 + i, iu(k, i), 1.0);
            if k > 0 {
                sink.a(r0 + 9 + i, iu(k - 1, i), -1.0);
                l[r0 + 9 + i] = -dmax[i];
                u[r0 + 9 + i] = dmax[i];
            } else {
                l[r0 + 9 + i] = lin.u_prev[i] - dmax[i];
                u[r0 + 9 + i] = lin.u_prev[i] + dmax[i];
            }
        }
        // ---- rows 11-13: contouring chance constraint (24) with slack ----
        for (t, &c) in xyd.iter().enumerate() {
            sink.a(r0 + 11, c, sd.d_contouring[t]);
        }
        sink.a(r0 + 11, islack(k), -1.0);
        for (t, &c) in xyd.iter().enumerate() {
            sink.a(r0 + 12, c, sd.d_contouring[t]);
        }
        sink.a(r0 + 12, islack(k), 1.0);
        sink.a(r0 + 13, islack(k), 1.0);
        l[r0 + 11] = -inf;
        u[r0 + 11] = st.e_c_max - sd.contour_tightening - c_con;
        l[r0 + 12] = -st.e_c_max + sd.contour_tightening - c_con;
        u[r0 + 12] = inf;
        l[r0 + 13] = 0.0;
        u[r0 + 13] = inf;
    }
}

/// $f(\bar s_k, \bar u_k) - B_k \bar u_k$ over the pattern of $B$: the offset of the
/// linearised dynamics (31) of stage $k$ before its $-A_k \bar s_k$ part (none for $k = 0$,
/// where $s_0$ is data). One function for both forms and [`QpAssembly::update_initial`], so
/// that they compute it in the same order (the same bits).
#[inline]
fn dynamics_offset(sd: &StageData, ubar: &[f64; NU]) -> Vector5<f64> {
    let mut rhs = sd.f;
    rhs[3] -= sd.b[(3, 0)] * ubar[0];
    rhs[4] -= sd.b[(4, 1)] * ubar[1];
    rhs
}

#[inline]
fn dot3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Augmented state of stages $1 \dots N$: $[s, d, u_{prev}]$.
const NXA: usize = NX + NU;

/// The stage-wise form's dimensions (values zero; see the module docs).
fn ocp_shape(horizon: usize) -> OcpQp {
    let mut stages = Vec::with_capacity(horizon + 1);
    for j in 0..=horizon {
        let nx = if j == 0 { 0 } else { NXA };
        let (nu, nx_next, ng) = if j < horizon { (NU, NXA, 2) } else { (0, 0, 0) };
        let ns = usize::from(j > 0);
        let mut st = OcpStage::new(nx, nu, nx_next, ng, ns);
        if j < horizon {
            // The copies u_prev ← u, the progress row, the rate rows' ±1: fixed structure.
            for i in 0..NU {
                st.b[(NX + i) * NU + i] = 1.0;
            }
            for i in 0..2 {
                st.d[i * NU + i] = 1.0;
                if j > 0 {
                    st.c[i * nx + NX + i] = -1.0;
                }
            }
            if j > 0 {
                st.a[5 * nx + 5] = 1.0;
            }
        }
        stages.push(st);
    }
    OcpQp { stages }
}

/// Maps from the sparse layout onto the stage-wise one: variables and rows.
fn layout_maps(ocp: &OcpQp, horizon: usize) -> (Vec<usize>, Vec<usize>) {
    let mut x_map = vec![0; NZ * horizon];
    let mut y_map = vec![0; NR * horizon];
    for k in 0..horizon {
        let (o, o1) = (ocp.var_offsets(k), ocp.var_offsets(k + 1));
        let (r, r1) = (ocp.row_blocks(k), ocp.row_blocks(k + 1));
        for i in 0..NU {
            x_map[iu(k, i)] = o.u + i;
            y_map[row(k) + 6 + i] = r.box_u + i;
        }
        for j in 0..NX {
            x_map[is(k, j)] = o1.x + j;
            y_map[row(k) + j] = r.dynamics + j;
        }
        x_map[islack(k)] = o1.s;
        for i in 0..2 {
            y_map[row(k) + 9 + i] = r.general + i;
        }
        for t in 0..3 {
            y_map[row(k) + 11 + t] = r1.soft + t;
        }
    }
    (x_map, y_map)
}

/// The cost arrays of one stage ($Q$, $S$, $R$, $q$, $r$) as slices of their exact lengths for
/// a stage of `NXS` states and `NUS` inputs, taken once per stage: with the dimensions
/// constants, every index of the cost terms below is checked at compile time instead of per
/// entry (most of the cost of `fill_ocp` when they were indexed through the stage's vectors).
struct StageCost<'a, const NXS: usize, const NUS: usize> {
    q_mat: &'a mut [f64],
    s_mat: &'a mut [f64],
    r_mat: &'a mut [f64],
    q_vec: &'a mut [f64],
    r_vec: &'a mut [f64],
}

impl<'a, const NXS: usize, const NUS: usize> StageCost<'a, NXS, NUS> {
    #[inline(always)]
    fn of(st: &'a mut OcpStage) -> Self {
        debug_assert_eq!((st.nx, st.nu), (NXS, NUS));
        Self {
            q_mat: &mut st.q_mat[..NXS * NXS],
            s_mat: &mut st.s_mat[..NUS * NXS],
            r_mat: &mut st.r_mat[..NUS * NUS],
            q_vec: &mut st.q_vec[..NXS],
            r_vec: &mut st.r_vec[..NUS],
        }
    }

    /// Adds $v$ at $H_{ab}$ (and $H_{ba}$) of the stage's Hessian over $w = [x, u]$, routed to
    /// $Q$, $S$ or $R$.
    // Always inlined: the indices are constants at every call, so the routing and the offsets
    // resolve at compile time.
    #[inline(always)]
    fn add_h(&mut self, a: usize, b: usize, v: f64) {
        match (a < NXS, b < NXS) {
            (true, true) => {
                self.q_mat[a * NXS + b] += v;
                if a != b {
                    self.q_mat[b * NXS + a] += v;
                }
            }
            (false, true) => self.s_mat[(a - NXS) * NXS + b] += v,
            (true, false) => self.s_mat[(b - NXS) * NXS + a] += v,
            (false, false) => {
                let (i, j) = (a - NXS, b - NXS);
                self.r_mat[i * NUS + j] += v;
                if i != j {
                    self.r_mat[j * NUS + i] += v;
                }
            }
        }
    }

    /// Adds $\tfrac12 w (\mathbf c^T w_{idx} + c_0)^2$ ($w = [x, u]$ local indices).
    #[inline(always)]
    fn quad(&mut self, w: f64, idx: &[usize], coef: &[f64], c0: f64) {
        for a in 0..idx.len() {
            for b in a..idx.len() {
                self.add_h(idx[a], idx[b], w * coef[a] * coef[b]);
            }
            let g = w * c0 * coef[a];
            if idx[a] < NXS {
                self.q_vec[idx[a]] += g;
            } else {
                self.r_vec[idx[a] - NXS] += g;
            }
        }
    }

    /// Sets every cost entry to zero.
    #[inline(always)]
    fn zero(&mut self) {
        self.q_mat.fill(0.0);
        self.s_mat.fill(0.0);
        self.r_mat.fill(0.0);
        self.q_vec.fill(0.0);
        self.r_vec.fill(0.0);
    }
}

/// The costs on the state $s_{k+1}$ of stage $k + 1$ from stage $k$'s data (19); `c_lag` and
/// `c_con` are the constant parts of the linearised lag and contouring errors.
#[inline(always)]
fn state_cost<const NUS: usize>(
    sj: &mut OcpStage,
    w: &crate::config::MpcWeights,
    sd: &StageData,
    zs: &[f64; NX],
    c_lag: f64,
    c_con: f64,
) {
    let mut c = StageCost::<NXA, NUS>::of(sj);
    let xyd = [0, 1, 5];
    c.quad(w.lag, &xyd, &sd.d_lag, c_lag);
    c.quad(w.contouring, &xyd, &sd.d_contouring, c_con);
    let c_head = -(sd.heading_ref - sd.curvature * zs[5]);
    c.quad(w.heading, &[2, 5], &[1.0, -sd.curvature], c_head);
    c.quad(w.speed, &[3], &[1.0], -sd.v_ref);
    c.quad(w.turn_rate, &[4], &[1.0], -sd.omega_ref);
}

/// The input costs of stage `k` (references, rates against $u_{k-1}$, a state from stage 1
/// on) into its stage `sk` of state dimension `NXS` (0 for stage 0, [`NXA`] after).
#[inline(always)]
fn input_cost<const NXS: usize>(
    sk: &mut OcpStage,
    w: &crate::config::MpcWeights,
    sd: &StageData,
    u_prev: &[f64; NU],
) {
    let mut c = StageCost::<NXS, NU>::of(sk);
    let refs = [sd.v_cmd_ref, sd.omega_cmd_ref, sd.v_ref];
    let wref = [w.v_cmd, w.omega_cmd, w.progress];
    let wrate = [w.v_cmd_rate, w.omega_cmd_rate, w.progress_rate];
    for i in 0..NU {
        c.quad(wref[i], &[NXS + i], &[1.0], -refs[i]);
        if NXS == 0 {
            c.quad(wrate[i], &[NXS + i], &[1.0], -u_prev[i]);
        } else {
            c.quad(wrate[i], &[NX + i, NXS + i], &[-1.0, 1.0], 0.0);
        }
    }
}

/// Writes the values of the stage-wise form from `lin`: the same terms as the sparse form's `walk`, on the
/// stages of the module docs.
pub fn fill_ocp(ocp: &mut OcpQp, st: &AssemblySettings, lin: &Linearisation) {
    let horizon = ocp.len() - 1;
    let w = &st.weights;
    for (j, s) in ocp.stages.iter_mut().enumerate() {
        match (j == 0, j == horizon) {
            (true, _) => StageCost::<0, NU>::of(s).zero(),
            (false, false) => StageCost::<NXA, NU>::of(s).zero(),
            (false, true) => StageCost::<NXA, 0>::of(s).zero(),
        }
    }
    for k in 0..horizon {
        let sd = &lin.stages[k];
        let zs = &lin.z_state[k];
        let pbar = [zs[0], zs[1], zs[5]];
        let c_lag = sd.lag - dot3(&sd.d_lag, &pbar);
        let c_con = sd.contouring - dot3(&sd.d_contouring, &pbar);
        {
            // ---- cost on s_{k+1}, the state of stage k + 1 ----
            let sj = &mut ocp.stages[k + 1];
            if k + 1 == horizon {
                state_cost::<0>(sj, w, sd, zs, c_lag, c_con);
            } else {
                state_cost::<NU>(sj, w, sd, zs, c_lag, c_con);
            }
            // ---- the contouring soft row on s_{k+1} (rows 11-13) ----
            let xyd = [0, 1, 5];
            let nx = sj.nx;
            sj.cs.iter_mut().for_each(|v| *v = 0.0);
            for (t, &c) in xyd.iter().enumerate() {
                sj.cs[c] = sd.d_contouring[t];
            }
            debug_assert_eq!(sj.cs.len(), nx);
            sj.us[0] = st.e_c_max - sd.contour_tightening - c_con;
            sj.ls[0] = -st.e_c_max + sd.contour_tightening - c_con;
            sj.z_lin[0] = st.slack_linear;
            sj.z_quad[0] = st.slack_quadratic;
        }
        let sk = &mut ocp.stages[k];
        // ---- cost on u_k: references, rates against u_{k-1} (a state from stage 1 on) ----
        if k == 0 {
            input_cost::<0>(sk, w, sd, &lin.u_prev);
        } else {
            input_cost::<NXA>(sk, w, sd, &lin.u_prev);
        }
        // ---- dynamics k → k + 1: (31), (18) and the input copies ----
        let mut rhs = dynamics_offset(sd, &lin.z_input[k]);
        if k > 0 {
            let prev = &lin.z_state[k - 1];
            let a = &mut sk.a[..NXA * NXA];
            for &(j, i) in &A_PATTERN {
                a[j * NXA + i] = sd.a[(j, i)];
                rhs[j] -= sd.a[(j, i)] * prev[i];
            }
        }
        for &(j, i) in &B_PATTERN {
            sk.b[j * NU + i] = sd.b[(j, i)];
        }
        sk.b_vec[..5].copy_from_slice(rhs.as_slice());
        sk.b[5 * NU + 2] = st.dt;
        sk.b_vec[5] = if k == 0 { lin.d0 } else { 0.0 };
        // ---- input box (rows 6-8) and rates (rows 9-10) ----
        sk.lbu.copy_from_slice(&[-sd.v_bound, -sd.omega_bound, 0.0]);
        sk.ubu
            .copy_from_slice(&[sd.v_bound, sd.omega_bound, st.progress_max]);
        let dmax = [st.dv_max, st.domega_max];
        for (i, dm) in dmax.iter().enumerate() {
            let centre = if k == 0 { lin.u_prev[i] } else { 0.0 };
            sk.lg[i] = centre - dm;
            sk.ug[i] = centre + dm;
        }
    }
}
