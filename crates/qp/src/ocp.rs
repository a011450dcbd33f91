//! A stage-wise optimal-control QP ([`OcpQp`]) and its sparse form.
//!
//! # The problem
//! Stages $k = 0 \dots N$ (there are `stages.len()` $= N + 1$ of them), each with a state
//! $x_k \in \mathbb R^{n_{x,k}}$, an input $u_k \in \mathbb R^{n_{u,k}}$ and one slack
//! $\sigma_{k,j} \ge 0$ per soft row $j$ (dimensions may differ between stages; $n_{x,0} = 0$
//! is how a measured, fixed initial state is written, with $A_0 x_0$ folded into $b_0$):
//!
//! $$
//! \min \sum_{k=0}^{N} \Big( \tfrac12 x_k^T Q_k x_k + u_k^T S_k x_k + \tfrac12 u_k^T R_k u_k +
//!   q_k^T x_k + r_k^T u_k + \sum_j \big( z^{l}\_{k,j}\sigma_{k,j} +
//!   \tfrac12 z^{q}\_{k,j}\sigma_{k,j}^2 \big) \Big)
//! $$
//! subject to, for every stage,
//! $$
//! \begin{aligned}
//! x_{k+1} &= A_k x_k + B_k u_k + b_k \quad (k < N) \\\\
//! \underline x_k \le x_k &\le \overline x_k, \qquad \underline u_k \le u_k \le \overline u_k \\\\
//! \underline g_k \le C_k x_k &+ D_k u_k \le \overline g_k \\\\
//! \underline s_k - \sigma_k \le C^s_k x_k &+ D^s_k u_k \le \overline s_k + \sigma_k,
//!   \qquad \sigma_k \ge 0 .
//! \end{aligned}
//! $$
//!
//! The last family is a *soft* constraint with one slack per row shared by both sides: with
//! $z^l$ larger than the row's multiplier it is an exact penalty (the constraint holds whenever
//! it can), and $z^q > 0$ keeps the slack's cost strictly convex. This is the MPC's contouring
//! slack.
//!
//! # Storage
//! Dense blocks, row-major, in plain `Vec<f64>`: the stages of this project are tiny
//! ($n_x \le 9$, $n_u = 3$), and a Riccati method works on dense stage blocks anyway. Infinite
//! bounds ($|b| \ge$ [`INFINITE_BOUND`]) mean "no bound".
//!
//! # The sparse form ([`OcpQp::to_qp_problem`])
//! Variables, stage after stage: $[x_k, u_k, \sigma_k]$ (see [`OcpQp::var_offsets`]). Rows,
//! stage after stage:
//!
//! | rows | meaning | bounds |
//! |---|---|---|
//! | $n_{x,k+1}$ | $x_{k+1} - A_k x_k - B_k u_k$ | $= b_k$ (not on the last stage) |
//! | $n_{x,k}$ | $x_k$ | $[\underline x_k, \overline x_k]$ |
//! | $n_{u,k}$ | $u_k$ | $[\underline u_k, \overline u_k]$ |
//! | $n_{g,k}$ | $C_k x_k + D_k u_k$ | $[\underline g_k, \overline g_k]$ |
//! | $3 n_{s,k}$ | per soft row: $a - \sigma \le \overline s$, $a + \sigma \ge \underline s$, $\sigma \ge 0$ | |
//!
//! Every entry of every dense block is stored, zero or not, so the sparsity pattern depends on
//! the dimensions only and a backend can update its matrices in place when values change.

// Index loops over small dense row-major blocks read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use crate::csc::CscMatrix;
use crate::problem::{INFINITE_BOUND, QpError, QpProblem};

/// One stage of an [`OcpQp`]. Matrices are row-major; see the [module docs](self) for the
/// problem each field belongs to. Dimensions are taken from the vectors: $n_x$ = `nx`,
/// $n_u$ = `nu`, $n_g$ = `lg.len()`, $n_s$ = `ls.len()`, and the next stage's $n_x$ is
/// `b_vec.len()` (0 on the last stage).
#[derive(Debug, Clone, PartialEq)]
pub struct OcpStage {
    /// State dimension $n_x$.
    pub nx: usize,
    /// Input dimension $n_u$.
    pub nu: usize,
    /// $Q_k$, $n_x \times n_x$, symmetric (both triangles stored).
    pub q_mat: Vec<f64>,
    /// $S_k$, $n_u \times n_x$ (the cost has $u^T S x$ once).
    pub s_mat: Vec<f64>,
    /// $R_k$, $n_u \times n_u$, symmetric.
    pub r_mat: Vec<f64>,
    /// $q_k$, length $n_x$.
    pub q_vec: Vec<f64>,
    /// $r_k$, length $n_u$.
    pub r_vec: Vec<f64>,
    /// $A_k$, $n_{x,k+1} \times n_x$ (empty on the last stage).
    pub a: Vec<f64>,
    /// $B_k$, $n_{x,k+1} \times n_u$ (empty on the last stage).
    pub b: Vec<f64>,
    /// $b_k$, length $n_{x,k+1}$ (empty on the last stage).
    pub b_vec: Vec<f64>,
    /// Lower state bound $\underline x_k$.
    pub lbx: Vec<f64>,
    /// Upper state bound $\overline x_k$.
    pub ubx: Vec<f64>,
    /// Lower input bound $\underline u_k$.
    pub lbu: Vec<f64>,
    /// Upper input bound $\overline u_k$.
    pub ubu: Vec<f64>,
    /// $C_k$, $n_g \times n_x$.
    pub c: Vec<f64>,
    /// $D_k$, $n_g \times n_u$.
    pub d: Vec<f64>,
    /// $\underline g_k$, length $n_g$.
    pub lg: Vec<f64>,
    /// $\overline g_k$, length $n_g$.
    pub ug: Vec<f64>,
    /// $C^s_k$, $n_s \times n_x$.
    pub cs: Vec<f64>,
    /// $D^s_k$, $n_s \times n_u$.
    pub ds: Vec<f64>,
    /// $\underline s_k$, length $n_s$.
    pub ls: Vec<f64>,
    /// $\overline s_k$, length $n_s$.
    pub us: Vec<f64>,
    /// Linear slack penalty $z^l_k \ge 0$, length $n_s$.
    pub z_lin: Vec<f64>,
    /// Quadratic slack penalty $z^q_k \ge 0$, length $n_s$.
    pub z_quad: Vec<f64>,
}

impl OcpStage {
    /// A stage with the given dimensions: zero cost and dynamics, every bound infinite, zero
    /// slack penalties. `nx_next` is the next stage's state dimension (0 for the last stage).
    pub fn new(nx: usize, nu: usize, nx_next: usize, ng: usize, ns: usize) -> Self {
        let inf = f64::INFINITY;
        Self {
            nx,
            nu,
            q_mat: vec![0.0; nx * nx],
            s_mat: vec![0.0; nu * nx],
            r_mat: vec![0.0; nu * nu],
            q_vec: vec![0.0; nx],
            r_vec: vec![0.0; nu],
            a: vec![0.0; nx_next * nx],
            b: vec![0.0; nx_next * nu],
            b_vec: vec![0.0; nx_next],
            lbx: vec![-inf; nx],
            ubx: vec![inf; nx],
            lbu: vec![-inf; nu],
            ubu: vec![inf; nu],
            c: vec![0.0; ng * nx],
            d: vec![0.0; ng * nu],
            lg: vec![-inf; ng],
            ug: vec![inf; ng],
            cs: vec![0.0; ns * nx],
            ds: vec![0.0; ns * nu],
            ls: vec![-inf; ns],
            us: vec![inf; ns],
            z_lin: vec![0.0; ns],
            z_quad: vec![0.0; ns],
        }
    }

    /// Number of general constraints $n_g$.
    pub fn ng(&self) -> usize {
        self.lg.len()
    }

    /// Number of soft constraints (and slacks) $n_s$.
    pub fn ns(&self) -> usize {
        self.ls.len()
    }

    /// State dimension of the next stage (0 on the last stage).
    pub fn nx_next(&self) -> usize {
        self.b_vec.len()
    }

    /// Variables this stage owns in the sparse form: $n_x + n_u + n_s$.
    pub fn nvar(&self) -> usize {
        self.nx + self.nu + self.ns()
    }

    /// Rows this stage owns in the sparse form (see the [module docs](self)).
    pub fn nrow(&self) -> usize {
        self.nx_next() + self.nx + self.nu + self.ng() + 3 * self.ns()
    }

    /// The stage's cost at $(x, u, \sigma)$.
    pub fn cost(&self, x: &[f64], u: &[f64], sigma: &[f64]) -> f64 {
        let (nx, nu) = (self.nx, self.nu);
        let mut f = 0.0;
        for i in 0..nx {
            let mut qx = 0.0;
            for j in 0..nx {
                qx += self.q_mat[i * nx + j] * x[j];
            }
            f += 0.5 * x[i] * qx + self.q_vec[i] * x[i];
        }
        for i in 0..nu {
            let mut ru = 0.0;
            for j in 0..nu {
                ru += self.r_mat[i * nu + j] * u[j];
            }
            let mut sx = 0.0;
            for j in 0..nx {
                sx += self.s_mat[i * nx + j] * x[j];
            }
            f += 0.5 * u[i] * ru + u[i] * sx + self.r_vec[i] * u[i];
        }
        for j in 0..self.ns() {
            f += self.z_lin[j] * sigma[j] + 0.5 * self.z_quad[j] * sigma[j] * sigma[j];
        }
        f
    }
}

/// A stage-wise optimal-control QP. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct OcpQp {
    /// Stages $0 \dots N$.
    pub stages: Vec<OcpStage>,
}

/// Where a stage's row blocks start in the sparse form (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageRows {
    /// Dynamics rows $x_{k+1} - A_k x_k - B_k u_k = b_k$.
    pub dynamics: usize,
    /// State box rows.
    pub box_x: usize,
    /// Input box rows.
    pub box_u: usize,
    /// General rows.
    pub general: usize,
    /// Soft rows, three per soft constraint: $a - \sigma \le \overline s$,
    /// $a + \sigma \ge \underline s$, $\sigma \ge 0$.
    pub soft: usize,
}

/// Where a stage's variables sit in the sparse form's variable vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageOffsets {
    /// First index of $x_k$.
    pub x: usize,
    /// First index of $u_k$.
    pub u: usize,
    /// First index of $\sigma_k$.
    pub s: usize,
}

impl OcpQp {
    /// Number of stages ($N + 1$).
    pub fn len(&self) -> usize {
        self.stages.len()
    }

    /// True when there are no stages.
    pub fn is_empty(&self) -> bool {
        self.stages.is_empty()
    }

    /// Number of variables of the sparse form.
    pub fn nvar(&self) -> usize {
        self.stages.iter().map(OcpStage::nvar).sum()
    }

    /// Number of rows of the sparse form.
    pub fn nrow(&self) -> usize {
        self.stages.iter().map(OcpStage::nrow).sum()
    }

    /// Offsets of stage `k`'s variables in the sparse form ($[x_k, u_k, \sigma_k]$, stage after
    /// stage). `k` may equal [`OcpQp::len`], giving the total as every offset.
    pub fn var_offsets(&self, k: usize) -> StageOffsets {
        let start: usize = self.stages[..k.min(self.len())]
            .iter()
            .map(OcpStage::nvar)
            .sum();
        match self.stages.get(k) {
            Some(st) => StageOffsets {
                x: start,
                u: start + st.nx,
                s: start + st.nx + st.nu,
            },
            None => StageOffsets {
                x: start,
                u: start,
                s: start,
            },
        }
    }

    /// First row of stage `k` in the sparse form.
    pub fn row_offset(&self, k: usize) -> usize {
        self.stages[..k.min(self.len())]
            .iter()
            .map(OcpStage::nrow)
            .sum()
    }

    /// Where stage `k`'s row blocks start in the sparse form.
    ///
    /// # Panics
    /// If `k` is not a stage.
    pub fn row_blocks(&self, k: usize) -> StageRows {
        let st = &self.stages[k];
        let dynamics = self.row_offset(k);
        let box_x = dynamics + st.nx_next();
        let box_u = box_x + st.nx;
        let general = box_u + st.nu;
        StageRows {
            dynamics,
            box_x,
            box_u,
            general,
            soft: general + st.ng(),
        }
    }

    /// Checks dimensions and data.
    ///
    /// # Errors
    /// - [`QpError::Dimension`]: no stages, a block whose length does not match the stage's
    ///   dimensions, a dynamics block that does not lead to the next stage's $n_x$, dynamics on
    ///   the last stage.
    /// - [`QpError::Data`]: a non-finite matrix or cost entry, an asymmetric $Q_k$ or $R_k$, a
    ///   NaN bound, a lower bound above its upper bound (or at $+\infty$), a negative slack
    ///   penalty.
    pub fn validate(&self) -> Result<(), QpError> {
        self.validate_checking_finiteness(true)
    }

    /// [`OcpQp::validate`] but for the finiteness of the matrix and cost entries, which it
    /// checks only when something else fails (it then returns [`OcpQp::validate`]'s error).
    /// For a caller that notices any non-finite entry by other means and then asks
    /// [`OcpQp::validate`] (the Riccati backend: from the residuals at its warm start, which
    /// every entry reaches).
    pub(crate) fn validate_except_finiteness(&self) -> Result<(), QpError> {
        self.validate_checking_finiteness(false)
    }

    fn validate_checking_finiteness(&self, finite: bool) -> Result<(), QpError> {
        // The usual case, every stage valid, in one branch-light pass; the checks below,
        // which say what is wrong, run only when it fails (they accept a superset: an
        // asymmetry within rounding).
        let last = self.stages.len().wrapping_sub(1);
        let certainly_valid = !self.stages.is_empty()
            && self.stages.iter().enumerate().all(|(k, st)| {
                let nx1 = if k < last { self.stages[k + 1].nx } else { 0 };
                stage_certainly_valid(st, nx1, finite)
            });
        if certainly_valid {
            return Ok(());
        }
        self.validate_in_detail()
    }

    /// [`OcpQp::validate`]'s checks one by one, with the error of the first that fails.
    fn validate_in_detail(&self) -> Result<(), QpError> {
        if self.stages.is_empty() {
            return Err(QpError::Dimension(
                "an OcpQp needs at least one stage".into(),
            ));
        }
        let last = self.stages.len() - 1;
        for (k, st) in self.stages.iter().enumerate() {
            let (nx, nu, ng, ns) = (st.nx, st.nu, st.ng(), st.ns());
            let nx1 = if k < last { self.stages[k + 1].nx } else { 0 };
            let dims = block_lengths(st, nx1);
            for (name, got, want) in dims {
                if got != want {
                    return Err(QpError::Dimension(format!(
                        "stage {k}: {name} has length {got}, expected {want} \
                         (nx {nx}, nu {nu}, ng {ng}, ns {ns}, next nx {nx1})"
                    )));
                }
            }
            let finite = finite_blocks(st);
            for (name, v) in finite {
                // The position is looked for only when something is not finite.
                if all_finite(v) {
                    continue;
                }
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(QpError::Data(format!(
                        "stage {k}: {name}[{i}] = {} is not finite",
                        v[i]
                    )));
                }
            }
            for (name, m, n) in [("q_mat", &st.q_mat, nx), ("r_mat", &st.r_mat, nu)] {
                for i in 0..n {
                    for j in 0..i {
                        let (a, b) = (m[i * n + j], m[j * n + i]);
                        // (Exactly equal, the usual case, is symmetric: one comparison.)
                        if a != b && (a - b).abs() > 1e-12 * (1.0 + a.abs().max(b.abs())) {
                            return Err(QpError::Data(format!(
                                "stage {k}: {name} is not symmetric at ({i}, {j}): {a} vs {b}"
                            )));
                        }
                    }
                }
            }
            for (name, lo, hi) in [
                ("x", &st.lbx, &st.ubx),
                ("u", &st.lbu, &st.ubu),
                ("g", &st.lg, &st.ug),
                ("s", &st.ls, &st.us),
            ] {
                for i in 0..lo.len() {
                    let (l, u) = (lo[i], hi[i]);
                    if l.is_nan()
                        || u.is_nan()
                        || l > u
                        || l >= INFINITE_BOUND
                        || u <= -INFINITE_BOUND
                    {
                        return Err(QpError::Data(format!(
                            "stage {k}: bound {name}[{i}] is [{l}, {u}]"
                        )));
                    }
                }
            }
            for j in 0..ns {
                if st.z_lin[j] < 0.0 || st.z_quad[j] < 0.0 {
                    return Err(QpError::Data(format!(
                        "stage {k}: slack penalty {j} is (linear {}, quadratic {}), both must be \
                         non-negative",
                        st.z_lin[j], st.z_quad[j]
                    )));
                }
            }
        }
        Ok(())
    }

    /// The objective at the sparse form's variable vector `z` (length [`OcpQp::nvar`]):
    /// the same number as [`crate::objective_value`] of [`OcpQp::to_qp_problem`] at `z`.
    ///
    /// # Panics
    /// If `z` is shorter than [`OcpQp::nvar`].
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut f = 0.0;
        let mut at = 0;
        for st in &self.stages {
            let (x, rest) = z[at..].split_at(st.nx);
            let (u, rest) = rest.split_at(st.nu);
            f += st.cost(x, u, &rest[..st.ns()]);
            at += st.nvar();
        }
        f
    }

    /// The same problem as a sparse [`QpProblem`] (layout in the [module docs](self)), so that
    /// a generic backend solves exactly what a structure-exploiting one does.
    ///
    /// # Errors
    /// As [`OcpQp::validate`].
    pub fn to_qp_problem(&self) -> Result<QpProblem, QpError> {
        self.validate()?;
        let (n, m) = (self.nvar(), self.nrow());
        let mut pt: Vec<(usize, usize, f64)> = Vec::new();
        let mut at: Vec<(usize, usize, f64)> = Vec::new();
        let mut q = vec![0.0; n];
        let mut l = Vec::with_capacity(m);
        let mut u = Vec::with_capacity(m);
        let last = self.stages.len() - 1;
        let mut row = 0;
        for (k, st) in self.stages.iter().enumerate() {
            let o = self.var_offsets(k);
            let (nx, nu, ng, ns) = (st.nx, st.nu, st.ng(), st.ns());
            // Cost: upper triangle of [[Q, S^T], [S, R]] on (x, u), then the slacks.
            for i in 0..nx {
                for j in i..nx {
                    pt.push((o.x + i, o.x + j, st.q_mat[i * nx + j]));
                }
                q[o.x + i] = st.q_vec[i];
            }
            for i in 0..nu {
                for j in 0..nx {
                    pt.push((o.x + j, o.u + i, st.s_mat[i * nx + j]));
                }
                for j in i..nu {
                    pt.push((o.u + i, o.u + j, st.r_mat[i * nu + j]));
                }
                q[o.u + i] = st.r_vec[i];
            }
            for j in 0..ns {
                pt.push((o.s + j, o.s + j, st.z_quad[j]));
                q[o.s + j] = st.z_lin[j];
            }
            // Dynamics rows x_{k+1} − A x − B u = b.
            if k < last {
                let nx1 = st.nx_next();
                let o1 = self.var_offsets(k + 1);
                for i in 0..nx1 {
                    at.push((row + i, o1.x + i, 1.0));
                    for j in 0..nx {
                        at.push((row + i, o.x + j, -st.a[i * nx + j]));
                    }
                    for j in 0..nu {
                        at.push((row + i, o.u + j, -st.b[i * nu + j]));
                    }
                    l.push(st.b_vec[i]);
                    u.push(st.b_vec[i]);
                }
                row += nx1;
            }
            for i in 0..nx {
                at.push((row + i, o.x + i, 1.0));
                l.push(st.lbx[i]);
                u.push(st.ubx[i]);
            }
            row += nx;
            for i in 0..nu {
                at.push((row + i, o.u + i, 1.0));
                l.push(st.lbu[i]);
                u.push(st.ubu[i]);
            }
            row += nu;
            for i in 0..ng {
                for j in 0..nx {
                    at.push((row + i, o.x + j, st.c[i * nx + j]));
                }
                for j in 0..nu {
                    at.push((row + i, o.u + j, st.d[i * nu + j]));
                }
                l.push(st.lg[i]);
                u.push(st.ug[i]);
            }
            row += ng;
            let inf = f64::INFINITY;
            for i in 0..ns {
                for (sign, lo, hi) in [(-1.0, -inf, st.us[i]), (1.0, st.ls[i], inf)] {
                    for j in 0..nx {
                        at.push((row, o.x + j, st.cs[i * nx + j]));
                    }
                    for j in 0..nu {
                        at.push((row, o.u + j, st.ds[i * nu + j]));
                    }
                    at.push((row, o.s + i, sign));
                    l.push(lo);
                    u.push(hi);
                    row += 1;
                }
                at.push((row, o.s + i, 1.0));
                l.push(0.0);
                u.push(inf);
                row += 1;
            }
        }
        debug_assert_eq!(row, m);
        Ok(QpProblem {
            p: CscMatrix::from_triplets(n, n, &pt)?,
            q,
            a: CscMatrix::from_triplets(m, n, &at)?,
            l,
            u,
        })
    }
}

/// Each block of `st` (whose next stage has `nx1` states): its name, length and the length
/// its stage's dimensions give it.
#[inline(always)]
fn block_lengths(st: &OcpStage, nx1: usize) -> [(&'static str, usize, usize); 22] {
    let (nx, nu, ng, ns) = (st.nx, st.nu, st.ng(), st.ns());
    [
        ("q_mat", st.q_mat.len(), nx * nx),
        ("s_mat", st.s_mat.len(), nu * nx),
        ("r_mat", st.r_mat.len(), nu * nu),
        ("q_vec", st.q_vec.len(), nx),
        ("r_vec", st.r_vec.len(), nu),
        ("a", st.a.len(), nx1 * nx),
        ("b", st.b.len(), nx1 * nu),
        ("b_vec", st.b_vec.len(), nx1),
        ("lbx", st.lbx.len(), nx),
        ("ubx", st.ubx.len(), nx),
        ("lbu", st.lbu.len(), nu),
        ("ubu", st.ubu.len(), nu),
        ("c", st.c.len(), ng * nx),
        ("d", st.d.len(), ng * nu),
        ("lg", st.lg.len(), ng),
        ("ug", st.ug.len(), ng),
        ("cs", st.cs.len(), ns * nx),
        ("ds", st.ds.len(), ns * nu),
        ("ls", st.ls.len(), ns),
        ("us", st.us.len(), ns),
        ("z_lin", st.z_lin.len(), ns),
        ("z_quad", st.z_quad.len(), ns),
    ]
}

/// The blocks of `st` that must be finite (all but the bounds), with their names.
#[inline(always)]
fn finite_blocks(st: &OcpStage) -> [(&'static str, &[f64]); 14] {
    [
        ("q_mat", &st.q_mat),
        ("s_mat", &st.s_mat),
        ("r_mat", &st.r_mat),
        ("q_vec", &st.q_vec),
        ("r_vec", &st.r_vec),
        ("a", &st.a),
        ("b", &st.b),
        ("b_vec", &st.b_vec),
        ("c", &st.c),
        ("d", &st.d),
        ("cs", &st.cs),
        ("ds", &st.ds),
        ("z_lin", &st.z_lin),
        ("z_quad", &st.z_quad),
    ]
}

/// Whether the `N × N` row-major `m` equals its transpose ([`exactly_symmetric_dyn`] with a
/// constant size: the loops unroll and the index checks go).
fn exactly_symmetric<const N: usize>(m: &[f64]) -> bool {
    exactly_symmetric_dyn(&m[..N * N], N)
}

/// Whether the `n × n` row-major `m` equals its transpose.
#[inline(always)]
fn exactly_symmetric_dyn(m: &[f64], n: usize) -> bool {
    let mut same = true;
    for i in 0..n {
        for j in 0..i {
            same &= m[i * n + j] == m[j * n + i];
        }
    }
    same
}

/// Whether `st` (whose next stage has `nx1` states) passes every check of
/// [`OcpQp::validate`] with an exactly symmetric $Q$ and $R$ (the finiteness of its matrix and
/// cost entries only with `finite`): all in one pass whose checks are folded into a few flags
/// (no early exit, no error text), so that it vectorises.
fn stage_certainly_valid(st: &OcpStage, nx1: usize, finite: bool) -> bool {
    let (nx, nu) = (st.nx, st.nu);
    let dims = block_lengths(st, nx1)
        .iter()
        .fold(true, |ok, &(_, got, want)| ok & (got == want));
    if !dims {
        return false;
    }
    let finite = !finite || finite_blocks(st).iter().all(|(_, v)| all_finite(v));
    let symmetric = |m: &[f64], n: usize| match n {
        // The MPC's sizes with constant dimensions: the loops unroll and the index checks go.
        3 => exactly_symmetric::<3>(m),
        9 => exactly_symmetric::<9>(m),
        _ => exactly_symmetric_dyn(m, n),
    };
    let bounds = |lo: &[f64], hi: &[f64]| {
        lo.iter().zip(hi).fold(true, |ok, (&l, &u)| {
            // `l <= u` is false for a NaN on either side.
            ok & (l <= u) & (l < INFINITE_BOUND) & (u > -INFINITE_BOUND)
        })
    };
    let penalties = st
        .z_lin
        .iter()
        .zip(&st.z_quad)
        .fold(true, |ok, (&l, &q)| ok & (l >= 0.0) & (q >= 0.0));
    finite
        && symmetric(&st.q_mat, nx)
        && symmetric(&st.r_mat, nu)
        && bounds(&st.lbx, &st.ubx)
        && bounds(&st.lbu, &st.ubu)
        && bounds(&st.lg, &st.ug)
        && bounds(&st.ls, &st.us)
        && penalties
}

/// Are all entries finite? $0 \cdot x$ is $\pm 0$ for a finite $x$ and NaN otherwise, and a NaN
/// survives the sums: one branch-free pass over four independent sums, which the compiler
/// vectorises (`validate` runs at every solve, and this is most of its work).
fn all_finite(v: &[f64]) -> bool {
    let mut acc = [0.0_f64; 4];
    let mut chunks = v.chunks_exact(4);
    for c in &mut chunks {
        for i in 0..4 {
            acc[i] += c[i] * 0.0;
        }
    }
    let rest: f64 = chunks.remainder().iter().map(|&x| x * 0.0).sum();
    acc.iter().sum::<f64>() + rest == 0.0
}

#[cfg(test)]
mod tests {
    use super::{OcpQp, all_finite};

    /// `validate`'s one-pass check and its detailed checks give the same answer (and the same
    /// error) on valid problems and on each kind of defect, including an asymmetry within
    /// rounding, which only the detailed checks accept.
    #[test]
    fn validate_agrees_with_its_detailed_checks() {
        let base = crate::synthetic::mpc_like_ocp(4);
        type Defect = fn(&mut OcpQp);
        let defects: [(&str, Defect); 14] = [
            ("none", |_| {}),
            ("nan in q_mat", |o| o.stages[2].q_mat[3] = f64::NAN),
            ("inf in a", |o| o.stages[1].a[0] = f64::INFINITY),
            ("nan in b_vec", |o| o.stages[0].b_vec[1] = f64::NAN),
            ("nan in z_lin", |o| o.stages[3].z_lin[0] = f64::NAN),
            ("asymmetric q", |o| {
                let n = o.stages[2].nx;
                o.stages[2].q_mat[n] += 0.1;
            }),
            ("asymmetric within rounding", |o| {
                let n = o.stages[2].nx;
                o.stages[2].q_mat[n] += 1e-15;
            }),
            ("crossed bounds", |o| {
                o.stages[1].lbu[0] = 2.0;
                o.stages[1].ubu[0] = 1.0;
            }),
            ("nan bound", |o| o.stages[1].ubx[0] = f64::NAN),
            ("lower bound at +inf", |o| {
                o.stages[1].lbx[0] = f64::INFINITY
            }),
            ("upper bound at -inf", |o| {
                o.stages[1].ubx[0] = f64::NEG_INFINITY
            }),
            ("negative penalty", |o| o.stages[2].z_quad[0] = -1.0),
            ("short r_vec", |o| {
                o.stages[1].r_vec.pop();
            }),
            ("no stages", |o| o.stages.clear()),
        ];
        for (what, defect) in defects {
            let mut ocp = base.clone();
            defect(&mut ocp);
            let (fast, detailed) = (ocp.validate(), ocp.validate_in_detail());
            assert_eq!(
                format!("{fast:?}"),
                format!("{detailed:?}"),
                "{what}: validate and its detailed checks differ"
            );
            let expect_ok = matches!(what, "none" | "asymmetric within rounding");
            assert_eq!(fast.is_ok(), expect_ok, "{what}: {fast:?}");
        }
    }

    #[test]
    fn all_finite_finds_any_nan_or_infinity() {
        assert!(all_finite(&[]));
        assert!(all_finite(&[f64::MAX, -f64::MAX, 0.0, 1e-300, 3.0]));
        for n in 1..10 {
            for at in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = vec![1.5; n];
                    v[at] = bad;
                    assert!(!all_finite(&v), "n {n}, at {at}, {bad}");
                }
            }
        }
    }
}
