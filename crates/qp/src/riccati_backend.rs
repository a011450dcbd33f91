//! The Riccati backend: a primal-dual interior-point method on an [`OcpQp`] whose Newton
//! systems are solved stage by stage with a Riccati recursion, as HPIPM does.
//!
//! # The method
//! Collect the inequalities of all stages (finite box bounds, finite general bounds, both sides
//! of each soft row and $\sigma \ge 0$) as $G z - h \ge 0$ and the dynamics as
//! $E z + e = 0$ ($A_k x_k + B_k u_k + b_k - x_{k+1} = 0$). With slacks $t \ge 0$ and
//! multipliers $\lambda \ge 0$, $\pi$ the KKT conditions are
//! $$
//! \begin{aligned}
//! r_d &= H z + f + E^T \pi - G^T \lambda = 0, &
//! r_e &= E z + e = 0, \\\\
//! r_g &= G z - h - t = 0, &
//! t \circ \lambda &= 0,\ t, \lambda \ge 0 .
//! \end{aligned}
//! $$
//! Each iteration (Mehrotra predictor–corrector) linearises them. Eliminating
//! $\Delta t = G \Delta z + r_g$ and $\Delta\lambda = -T^{-1}(r_c + \Lambda \Delta t)$ (with
//! $r_c = t \circ \lambda$ for the predictor and
//! $r_c = t\circ\lambda + \Delta t^{a}\circ\Delta\lambda^{a} - \tau$ for the corrector, with the
//! centring target $\tau$ below) leaves
//! $$
//! \begin{bmatrix} H + G^T D G & E^T \\\\ E & 0 \end{bmatrix}
//! \begin{bmatrix} \Delta z \\\\ \Delta\pi \end{bmatrix}
//! = -\begin{bmatrix} r_d + G^T T^{-1}(r_c + \Lambda r_g) \\\\ r_e \end{bmatrix},
//! \qquad D = \Lambda T^{-1},
//! $$
//! the KKT system of an equality-constrained QP with the stage structure of the original.
//! The condensed barrier Hessian $G^T D G$ adds to the stage cost blocks: a box row to a
//! diagonal entry, a general row $j$ the rank-one term $D_j [C_j\ D_j]^T [C_j\ D_j]$. A soft
//! row's slack $\sigma_j$ appears only in that row's three inequalities and its own cost, so it
//! is eliminated first (a scalar Schur complement): its row then adds
//! $\big(D^l_j + D^u_j - (D^l_j - D^u_j)^2 / (z^q_j + D^l_j + D^u_j + D^\sigma_j)\big)
//! [C^s_j\ D^s_j]^T [C^s_j\ D^s_j]$.
//!
//! # The Riccati recursion
//! With the condensed stage blocks $\tilde Q_k, \tilde S_k, \tilde R_k$, gradients
//! $\tilde q_k, \tilde r_k$ and the dynamics residual $\beta_k$ (so that
//! $\Delta x_{k+1} = A_k \Delta x_k + B_k \Delta u_k + \beta_k$), the cost-to-go
//! $V_k(\Delta x) = \tfrac12 \Delta x^T P_k \Delta x + p_k^T \Delta x$ runs backwards from
//! $P_N = \tilde Q_N$, $p_N = \tilde q_N$ (after minimising out $u_N$, if any):
//! $$
//! \begin{aligned}
//! R^e_k &= \tilde R_k + B_k^T P_{k+1} B_k, &
//! S^e_k &= \tilde S_k + B_k^T P_{k+1} A_k, &
//! Q^e_k &= \tilde Q_k + A_k^T P_{k+1} A_k, \\\\
//! K_k &= -(R^e_k)^{-1} S^e_k, &
//! P_k &= Q^e_k + (S^e_k)^T K_k, \\\\
//! k_k &= -(R^e_k)^{-1}\big(\tilde r_k + B_k^T (P_{k+1}\beta_k + p_{k+1})\big), &
//! p_k &= \tilde q_k + A_k^T (P_{k+1}\beta_k + p_{k+1}) + (S^e_k)^T k_k,
//! \end{aligned}
//! $$
//! and forwards $\Delta x_0 = -P_0^{-1} p_0$ (no-op for $n_{x,0} = 0$),
//! $\Delta u_k = K_k \Delta x_k + k_k$, $\Delta x_{k+1} = A_k\Delta x_k + B_k\Delta u_k + \beta_k$,
//! $\Delta\pi_{k+1} = P_{k+1}\Delta x_{k+1} + p_{k+1}$. The matrix part (one Cholesky
//! factorisation $L_k L_k^T = R^e_k$ per stage) is done once per iteration; the predictor and
//! the corrector share it and only repeat the vector part. The gain is kept in the square-root
//! form $W_k = L_k^{-1} S^e_k$: $P_k = Q^e_k - W_k^T W_k$, $k_k = -L_k^{-T} w_k$ with
//! $w_k = L_k^{-1} r^e_k$, $\Delta u_k = -L_k^{-T}(W_k \Delta x_k + w_k)$. The cost is
//! $O(N (n_x + n_u)^3)$ per iteration, linear in the horizon.
//!
//! The stage matrices $A_k, B_k, Q_k, S_k, R_k, C_k, D_k, C^s_k, D^s_k$ are read over their
//! nonzeros (reloaded at every solve, `block_csr.rs`): the MPC's $A_k$ has 11 of 81
//! entries, $B_k$ 6 of 27, its constraint rows 1 to 3 of 12, so $P_{k+1}A_k$,
//! $A_k^T P_{k+1} A_k$ and the residuals cost a fraction of their dense form.
//!
//! The per-stage work (residuals, condensing and factorisation, the two passes of a
//! direction, the linear residual, reloading the blocks) is written once against
//! `crate::dims::Dim` and compiled both for run-time dimensions and, for the stage shapes
//! of the MPC ($n_x = 9$, $n_u = 3$) and of `synthetic::mpc_like_ocp` ($6$, $3$), with
//! constant ones, where the loops unroll and the bounds checks go. The two give the same
//! bits (unit test). On `step_profile riccati x 100` this and the warm start below took the
//! solver from 952 M to 474 M instructions.
//!
//! $R^e_k$ and $P_0$ get a regularisation of $10^{-10}$ on the diagonal: it lets the recursion
//! run through problems that are only convex (and the unbounded ones, which are detected
//! below). The residuals are always computed exactly, so this only makes each Newton step
//! slightly inexact, not the answer.
//!
//! # Centring target and step
//! The corrector aims at $t_i\lambda_i = \tau$ with Mehrotra's $\tau = \sigma\mu$,
//! $\sigma = (\mu^{a}/\mu)^3$, but not below $\mu_{\min} = 10^{-2}\,\varepsilon_{abs}$ while
//! $\mu > \mu_{\min}$ (`TARGET_FLOOR`; the test for `Solved` needs no smaller products). The step
//! is $\alpha = \min(1, 0.995\,\alpha_{\max})$ with $\alpha_{\max}$ the largest step keeping
//! $t, \lambda \ge 0$ (computed up to $1/0.995$, so that $\alpha = 1$ when the boundary is at
//! least that far). Near the solution $\sigma\mu$ is tiny (below $10^{-15}$ in the MPC's warm
//! solves): aiming at it puts the Newton point of every inactive row's $\lambda$ and every
//! active row's $t$ on the boundary, $\alpha_{\max} \approx 1$, and the fraction to the boundary
//! cuts each step to 0.995, so that an iteration reduces the residuals only 200-fold. The MPC's
//! first SQP iteration starts at $10^3$ to $10^4$ times the primal tolerance (the new
//! measurement), and needed 2 iterations for that alone. Aiming at $\mu_{\min}$ instead leaves
//! the boundary beyond the full step: $\alpha = 1$, the linear residuals fall to rounding
//! ($10^{-10}$ of the tolerance) and the products to about $\mu_{\min}$. With the warm start
//! below the MPC's three SQP iterations take 1, 1, 0 interior-point iterations (`step_profile
//! riccati x 100`: 305 M → 262 M instructions and 361 → 270 interior-point iterations per
//! 100 steps) and the RTI feedback 1 instead of 2 (`rti_phases riccati 200`,
//! feedback only: 183 M → 88 M). Floors of $10^{-3}$ and $3 \cdot 10^{-2}$ of `eps_abs` gave
//! the same 262 M; without the floor, or at $10^{-1}$, 301 M (there the target exceeds the warm
//! start's $\mu \approx 8 \cdot 10^{-8}$, and the plain centred step, the safeguard in
//! `iterate` against a rising $\mu$, replaces almost every corrector).
//!
//! Once $\mu \le \varepsilon_{abs}$ the predictor is skipped: there $\sigma\mu$ is far below
//! $\mu_{\min}$, so the target is $\mu_{\min}$ whatever the predictor finds, and its
//! second-order term $\Delta t^a \circ \Delta\lambda^a$ is not worth a second pass over the
//! stages; the corrector is then a plain Newton step towards the central point at $\mu_{\min}$.
//! That costs a few more iterations (286 instead of 270 per 100 steps) and saves a direction in
//! most (87 predictors in the 286): 262 M → 249 M instructions per 100 steps, RTI feedback
//! 88 M → 74 M.
//!
//! Near the solution ($\mu \le \varepsilon_{abs}$) the step also goes closer to the boundary:
//! $\alpha = \min(1, \tau\,\alpha_{\max})$ with Ipopt's fraction to the boundary
//! $\tau = \max(\tau_{\min}, 1 - \mu)$, $\tau_{\min} = 0.995$, capped at $1 - 10^{-11}$ for a
//! $\mu$ at rounding (`step_fraction`; away from the solution $\tau = 0.995$, which the two
//! paragraphs above describe). A warm start is near the solution, but its active set can
//! change. In the MPC's start transient (the robot accelerating from rest, the plan changing
//! fast from step to step) a row of the speed bound leaves the active set with a multiplier of
//! about $10^{-2}$: the Newton step grows its slack 70-fold, and the linearised complementarity
//! sends the multiplier far below zero. The step is then cut to about $10^{-2}$, and with the
//! fraction 0.995 the multiplier fell only 200-fold per iteration, so that the same row blocked
//! the next two or three steps too. With $1 - \mu$ (about $1 - 10^{-7}$ there) it falls to near
//! zero in one short step, and the next step is full. Steps 1 to 9 of the circle from rest take
//! 44 instead of 58 interior-point iterations
//! (`the_start_transient_takes_few_interior_point_iterations` in
//! `crates/mpc/tests/riccati.rs`); from step 9 on every step of the 408-step run takes the same
//! iterations as before. Over 400 random problems (`iteration_totals_over_random_problems` in
//! `tests/riccati.rs`) warm solves at the default tolerances take 2193 instead of 2320
//! iterations; cold ones and those at tight tolerances (where $\mu$ falls below `eps_abs` only
//! at the end) 3392, 4059 and 4190 against 3392, 4059 and 4195. The rule for every $\mu$
//! (Ipopt's) saved more there (3370, 2186, 3709, 3480), but the first warm solve of a neighbour
//! after a cold solve then took 2 iterations instead of 1
//! (`warm_solves_of_neighbours_take_one_full_step`).
//!
//! # Iterative refinement
//! Near the solution the barrier weights span many orders of magnitude and the recursion
//! loses digits to cancellation, so a direction can miss its own linear system. Once
//! $\mu \le 10^{-4}$ a direction is checked (its residual in the KKT system, against a tenth
//! of the tolerances) and refined up to 3 times with the same factorisation, but only after a
//! step of the solve fell short of its Newton prediction: $r_d$ is linear in the step, so a
//! step of length $\alpha$ leaves at most $(1 - \alpha)\|r_d\|_\infty + \alpha\|e_d\|_\infty$ with
//! $e_d$ the direction's own dual residual, and more than that with $\|e_d\|$ at the check's
//! tolerance shows an inaccurate direction. (The primal residuals fall by $1 - \alpha$
//! whatever the direction's accuracy: the forward pass and $\Delta t$ satisfy the dynamics and
//! the rows exactly.) Checking every direction cost the MPC 5 % of its step and the RTI
//! feedback 17 %, and no direction of its closed loop ever needed refining; on the random
//! problems of the tests, solved to $10^{-10}$, refinement still runs (448 refinement steps
//! against 862 with every direction checked) and all agree with clarabel. `step_profile
//! riccati x 100`: 249 M → 237 M instructions, RTI feedback 74 M → 61 M.
//!
//! # Termination and status
//! - `Solved` when $\|r_e\|\_\infty, \|r_g\|\_\infty \le \varepsilon_{abs} + \varepsilon_{rel}
//!   \max(\|e\|\_\infty, \|h\|\_\infty, 1)$,
//!   $\|r_d\|\_\infty \le \varepsilon_{abs} + \varepsilon_{rel}\max(\|f\|\_\infty, 1)$ and
//!   $\max_i t_i \lambda_i \le \varepsilon_{abs}$ (with `eps_abs`, `eps_rel` from
//!   [`QpSettings`]).
//! - `AlmostSolved` when the iteration limit is hit, or the factorisation breaks down near the
//!   solution, with all three within $10^3$ times those tolerances.
//! - `PrimalInfeasible` when the dual step $(\Delta\pi, \Delta\lambda)$, normalised to
//!   $\|\cdot\|\_\infty = 1$, is a Farkas certificate: $\|E^T\Delta\pi - G^T\Delta\lambda\|\_\infty
//!   \le 10^{-7}$, $\Delta\lambda \ge -10^{-7}$ and $h^T\Delta\lambda + e^T\Delta\pi > 10^{-7}$
//!   (for a feasible $z$, $E^T\pi = G^T\lambda$ with $\lambda \ge 0$ would give
//!   $-e^T\pi = \lambda^T G z \ge \lambda^T h$).
//! - `DualInfeasible` when the primal step $\Delta z$, normalised, is an unbounded direction:
//!   $\|H \Delta z\|\_\infty$, $\|E\Delta z\|\_\infty \le 10^{-7}$, $G\Delta z \ge -10^{-7}$ and
//!   $f^T\Delta z < -10^{-7}$.
//! - `MaxIterations` after `max_iter` iterations; `TimeLimit` past `time_limit`;
//!   `NumericalError` when a factorisation fails (a non-convex stage) or an iterate stops being
//!   finite.
//!
//! # Warm start
//! An interior-point method cannot start *on* the previous solution: its active constraints
//! have $t = 0$, where the barrier is undefined. With [`QpSettings::warm_start`] on, a solve
//! of the same shape as the last usable one starts from all of that solve's iterate: the
//! primal point $z$, the costates $\pi$, and per row, with $s = G z - h$ the row's value at
//! $z$ in the new problem and $f = 10^{-7}$,
//! $$
//! \lambda \leftarrow \max\big(\lambda, f / \max(s, 1)\big), \qquad
//! t \leftarrow \max\big(s, f / \max(\lambda, 1)\big),
//! $$
//! so no row starts with $t \lambda$ above $f$ unless it ended the last solve there, and none
//! with a factor below $f / \max(\cdot, 1)$. The floor is on the product where a factor exceeds
//! 1: flooring each factor at $10^{-6}$ instead (as before 21 December 2026) started the MPC's
//! exact-penalty slacks ($\sigma = 0$ with the multiplier at the penalty weight $10^4$) at
//! $t\lambda = 10^{-2}$, and every warm solve then spent 2 iterations (each at most a factor
//! 200 with the step fraction 0.995) bringing that one product under `eps_abs`. Now a solve
//! whose start already meets the tolerances (the third SQP iteration, usually) returns it
//! after 0 iterations, and the MPC closed loop (`step_profile riccati x 100`) runs 2, 1, 0
//! iterations in its three SQP iterations instead of 2, 2, 2: 305 M instead of 437 M
//! instructions per 100 steps (floors of $10^{-6}$ to $10^{-8}$ on the product gave the same
//! iteration counts within 3 %). The warm start's complementarity is also the first iteration's
//! $\mu$, which is then below the refinement threshold: the corrector's accuracy check runs from
//! the first iteration on (it cost the RTI feedback, then of 2 iterations, 7 % more
//! instructions). With the centring target above, the iterations are 1, 1, 0.
//! On `synthetic::mpc_like_ocp(30)` alternating with a perturbed copy a warm solve takes 1
//! iteration (2 to 3 without the centring target, either floor) instead of 14 cold, and an
//! unchanged problem 0 (tested: `warm_solves_of_neighbours_take_one_full_step`). A guess from
//! [`RiccatiBackend::set_initial_guess`] is primal only: the slacks and multipliers start at
//! $t = \max(G z - h, 1)$, $\lambda = 1$. A cold start takes its primal point, slacks and
//! multipliers from one Newton solve of
//! $\min \tfrac12 z^T H z + f^T z + \tfrac12\|G z - h\|^2$ s.t. the dynamics, as CVXOPT's
//! `coneqp` does. None of this changes the answer (within the tolerances).
//! [`QpCapabilities::warm_start`] is reported `false`: the MPC's warm-start *translation*
//! (which moves the problem so that the previous solution stands for the new guess) is for
//! ADMM, where the iterate is the state of the method; this backend warm-starts itself, and
//! shifts its warm start in time itself (below).
//!
//! # Shifted warm start
//! Between control steps the MPC's problem moves one stage along the horizon. After
//! [`QpBackend::shift_warm_start`] ([`QpCapabilities::time_shift`]), which the controller calls
//! when it shifts its plan, the next solve starts stage $k$ from the last solution's stage
//! $k + 1$: state, input, slack and costate where the two stages have them alike, and the
//! multiplier of every row the two stages share (matched by what it bounds). The last stage
//! keeps its own values, except its state, which that solve's set-up rolls out through the new
//! problem's last dynamics, $x_N = A_{N-1} x_{N-1} + B_{N-1} u_{N-1} + b_{N-1}$, so that the
//! start's dynamics residual is the new measurement's alone (stage 0) and the linearisation
//! error. (It reads stage $N - 1$'s `b_vec`; with two stages that is stage 0's, which a
//! prepared solve may still change, so there the last state keeps its old value.) In the MPC
//! closed loop the unshifted start began the first SQP iteration at about $10^4$ times the
//! primal tolerance; shifted, `step_profile riccati x 100` takes 227 M → 208 M instructions and
//! the RTI feedback 61 M → 57 M (the answer is the solver's either way: tested against
//! clarabel on every SQP iteration of a closed loop, `crates/mpc/tests/riccati.rs`).
//!
//! # Saved warm starts
//! [`QpBackend::save_warm_start`] copies the last usable solve's iterate (its primal point,
//! and per stage its costates $\pi$ and the multipliers $\lambda$ of its rows) into numbers,
//! and [`QpBackend::load_warm_start`] makes such numbers the next start, which then goes
//! through the floors above as the backend's own warm start would: a solve after a load is
//! bit for bit the solve that would have followed the saving one (tested). The numbers begin
//! with a fingerprint of the workspace's shape (per stage its dimensions and its rows, by what
//! each bounds): a load into another shape, or of numbers of another length, is refused and
//! changes nothing (tested with a row moved between stages, the total length unchanged). The MPC
//! controller keeps those of a run's first steps for the same steps of the next run (its start
//! memory, `crates/mpc/src/controller.rs`): where the robot accelerates from rest the plan's
//! active set changes from step to step, so the shifted start of the last step is a poor
//! guess, while the same step of the last run solved nearly the same problem.
//!
//! # Real-time iteration
//! In the MPC's stage-wise form the measured initial state enters only stage 0's `b_vec`
//! ($n_{x,0} = 0$, $A_0 x_0$ folded into $b_0$). A warm or guessed start does not read it: the
//! starting point is the guess, the slacks $t = \max(G z - h, \cdot)$ and the multipliers are
//! the guess's and the last solve's, and the first factorisation depends only on them and the
//! stage matrices. So [`QpBackend::prepare_ocp`] validates and loads the problem, sets up the
//! start and factorises there before the measurement; [`QpBackend::solve_ocp_prepared`] checks
//! and reads only the new $b_0$ (which moves the dynamics residual of stage 0 and the primal
//! tolerance's scale) and iterates, the first iteration without its factorisation.
//!
//! The first direction's backward pass is prepared too, except for stage 0. Its right-hand
//! side is known before the measurement: $r_c = t \circ \lambda - \tau$ with the target
//! $\tau$ fixed by the start's $\mu$, and the residuals of every stage. The backward step of
//! stage $k$ reads only stage $k$'s data, factor and residuals and stage $k + 1$'s results,
//! so stages $N - 1$ down to 1 never see $b_0$. (Every factorisation does the first
//! direction's backward step of each stage right after the stage's factor, in the same
//! sweep; a preparation stops above stage 0.) The feedback then runs only stage 0's backward
//! step (whose dynamics residual $b_0$ moves) and the forward pass. (The forward pass does carry
//! $\Delta x_1$, and with it $b_0$, through every stage.) `rti_phases riccati 200`, feedback
//! phases only: 54.6 M → 46.2 M instructions.
//!
//! All of this is the full solve's sequence of operations on the same numbers, so the answer
//! is the full solve's, bit for bit (tested). A cold start's Newton solve reads the dynamics
//! residual: without a warm start nothing is prepared and the prepared solve is a full one.
//!
//! # Validation
//! A solve checks its problem as [`OcpQp::validate`] does and refuses an invalid one with
//! that error, leaving the warm start as it was. From a warm start or guess into the
//! workspace in place (every solve of the MPC's closed loop but its first), the finiteness of
//! the matrix and cost entries, most of `validate`'s work, is not checked entry by entry
//! before the start: the residuals at the start are computed anyway, and each entry reaches
//! one of them (every nonzero of a block through a product, a NaN being a nonzero, even the
//! general rows without a finite bound, whose weight 0 meets it in the scatter; $q$, $r$, $b$
//! and $z^l$ directly, $z^q$ through its product with $\sigma$), where a NaN or an infinity
//! makes that residual entry non-finite ($0 \cdot \infty$ is NaN, and neither can cancel). A
//! sum of $0 \cdot r_i$ over them (`ResidualNorms::probe`) tells; only when it is NaN does the
//! solve run `validate`, refuse with its error and put back what the set-up took from the
//! warm start (`refuse_after_set_up`). Tested for every position of every block, NaN and
//! $\pm\infty$, from every kind of start, on odd shapes; a debug build also cross-checks
//! every deferred solve against `validate`. A change to the residuals that stopped reading an
//! entry would break this: the exhaustive test is its guard. Everything else (dimensions,
//! symmetry, bounds, penalties) is checked before the set-up, and a solve that builds a new
//! workspace, a cold start and a preparation check everything first. `step_profile riccati
//! x 100`: 186.9 M → 176.7 M instructions.
//!
//! # Allocation
//! Everything is sized at the first solve of a given shape (stage dimensions and which bounds
//! are finite) and kept in a workspace; later solves of the same shape allocate nothing in
//! [`QpBackend::solve_ocp_into`] (tested with a counting allocator). A change of shape
//! rebuilds the workspace and counts as a rebuild in [`QpStats`].
//!
//! # Sparse input
//! [`QpBackend::solve`] with a generic [`QpProblem`] returns [`QpError::Unsupported`]: finding
//! the stage structure in an arbitrary sparse matrix is not this backend's job. Hand it the
//! [`OcpQp`] through [`QpBackend::solve_ocp`] ([`QpCapabilities::stage_structured`]).

// Index loops over small dense row-major blocks read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use std::time::Instant;

use crate::block_csr::BlockCsr;
use crate::dense::{
    axmy, axpy, cholesky, cholesky_solve, gemv_add, gemv_t_add, gemv_t_sub, larger, lower_solve,
    norm_inf, smaller, upper_solve_t,
};
use crate::dims::{Dim, Dyn, with_dims};
use crate::ocp::{OcpQp, OcpStage};
use crate::problem::{
    QpBackend, QpCapabilities, QpError, QpProblem, QpSettings, QpSolution, QpStats, QpStatus,
    is_infinite_bound,
};

/// [`StageWs::shift_from`] of a row the next stage does not have.
const NO_ROW: u32 = u32::MAX;
/// Diagonal regularisation of $R^e_k$ and $P_0$ (see the module docs).
const REG: f64 = 1e-10;
/// Tolerance of the infeasibility certificates on normalised directions.
const INF_TOL: f64 = 1e-7;
/// Factor on the tolerances for `AlmostSolved` (as clarabel's reduced tolerances).
const REDUCED: f64 = 1e3;
/// Iterative refinement runs once $\mu$ is below this.
const REFINE_BELOW_MU: f64 = 1e-4;
/// Most refinement steps per Newton solve.
const REFINE_STEPS: usize = 3;
/// Fraction of the step to the boundary that is taken away from the solution (see
/// [`step_fraction`]).
const STEP_FRACTION: f64 = 0.995;
/// Largest fraction of the step to the boundary, however small $\mu$ is: Ipopt's fraction
/// $1 - \mu$ stays below $1 - 10^{-11}$ because its barrier parameter stops at
/// $\mu_{\min} = 10^{-11}$, but this backend's $\mu$ (the mean product $t_i\lambda_i$) can fall
/// to rounding, or below zero in rounding, where $1 - \mu$ would put the blocking $t_i$ or
/// $\lambda_i$ on the boundary or past it (and $1 / t_i$ into the next factorisation).
const MAX_STEP_FRACTION: f64 = 1.0 - 1e-11;
/// The corrector's centring target is at least this times `eps_abs` (see the module docs,
/// "Centring target and step").
const TARGET_FLOOR: f64 = 1e-2;
/// Largest step bound computed: a boundary this far or farther leaves the full step
/// ($\text{STEP\_FRACTION} \cdot \text{STEP\_BOUND} = 1$, and every fraction that
/// [`step_fraction`] takes is at least `STEP_FRACTION`).
const STEP_BOUND: f64 = 1.0 / STEP_FRACTION;
/// Shortest step the backtracking of the centred step goes down to.
const MIN_STEP: f64 = 1e-8;
/// A warm start's slacks and multipliers start at least this far from zero, and their
/// product where one of them exceeds 1 (see the module docs, "Warm start").
const WARM_FLOOR: f64 = 1e-7;

/// What one inequality row constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// State component `idx`.
    X,
    /// Input component `idx`.
    U,
    /// General row `idx`: $C x + D u$.
    G,
    /// Soft row `idx`: $C^s x + D^s u$, plus its slack.
    Soft,
    /// The slack of soft row `idx` itself ($\sigma \ge 0$).
    Slack,
}

/// One inequality $\text{sign}\cdot a(z) + [\sigma] - h \ge 0$, in 16 bytes (every pass
/// over a stage's rows reads them; the sparse-form row of each is kept apart, in
/// [`StageWs::csc_rows`], for the duals).
#[derive(Debug, Clone, Copy)]
struct Row {
    /// +1 for a lower bound, −1 for an upper bound.
    sign: f64,
    /// The component, general row or soft row bounded (a stage has fewer than $2^{32}$).
    idx: u32,
    kind: Kind,
}

impl Row {
    /// A row of component `idx` (below $2^{32}$: [`fits_32_bit_indices`] is checked before a
    /// workspace is built).
    fn new(kind: Kind, idx: usize, sign: f64) -> Self {
        debug_assert!(u32::try_from(idx).is_ok());
        Self {
            sign,
            idx: idx as u32,
            kind,
        }
    }

    /// [`Row::idx`] as an index.
    #[inline(always)]
    fn i(&self) -> usize {
        self.idx as usize
    }

    /// The key of the order [`StageWs::new`] lays a stage's rows out in: state, input and
    /// general rows by component, lower before upper bound; then per soft row its upper side,
    /// its lower side and its slack. Two rows bound the same thing exactly when their keys
    /// are equal.
    fn order(&self) -> (u8, u32, u8) {
        let upper = self.sign < 0.0;
        let (group, side) = match self.kind {
            Kind::X => (0, u8::from(upper)),
            Kind::U => (1, u8::from(upper)),
            Kind::G => (2, u8::from(upper)),
            Kind::Soft => (3, u8::from(!upper)),
            Kind::Slack => (3, 2),
        };
        (group, self.idx, side)
    }
}

/// A stage's matrices over their nonzeros, reloaded at every solve (see [`BlockCsr`]).
#[derive(Debug, Clone)]
struct Blocks {
    a: BlockCsr,
    b: BlockCsr,
    q: BlockCsr,
    s: BlockCsr,
    r: BlockCsr,
    c: BlockCsr,
    d: BlockCsr,
    cs: BlockCsr,
    ds: BlockCsr,
}

impl Blocks {
    fn new(nx: usize, nu: usize, nx1: usize, ng: usize, ns: usize) -> Self {
        Self {
            a: BlockCsr::new(nx1, nx),
            b: BlockCsr::new(nx1, nu),
            q: BlockCsr::new(nx, nx),
            s: BlockCsr::new(nu, nx),
            r: BlockCsr::new(nu, nu),
            c: BlockCsr::new(ng, nx),
            d: BlockCsr::new(ng, nu),
            cs: BlockCsr::new(ns, nx),
            ds: BlockCsr::new(ns, nu),
        }
    }
}

/// Reloads every block from `st` (whose dimensions are `x`, `u`, `x1`).
#[inline(always)]
fn load_blocks<X: Dim, U: Dim, X1: Dim>(blk: &mut Blocks, st: &OcpStage, x: X, u: U, x1: X1) {
    let (g, s) = (Dyn(st.ng()), Dyn(st.ns()));
    blk.a.load_dims(&st.a, x1, x);
    blk.b.load_dims(&st.b, x1, u);
    blk.q.load_dims(&st.q_mat, x, x);
    blk.s.load_dims(&st.s_mat, u, x);
    blk.r.load_dims(&st.r_mat, u, u);
    blk.c.load_dims(&st.c, g, x);
    blk.d.load_dims(&st.d, g, u);
    blk.cs.load_dims(&st.cs, s, x);
    blk.ds.load_dims(&st.ds, s, u);
}

/// Working memory of one stage.
#[derive(Debug, Clone)]
struct StageWs {
    nx: usize,
    nu: usize,
    ng: usize,
    ns: usize,
    nx1: usize,
    rows: Box<[Row]>,
    /// Row of the sparse form each row belongs to (for the duals).
    csc_rows: Box<[usize]>,
    /// The row of the next stage that bounds what each row bounds (kind, index, side), or
    /// [`NO_ROW`]: where [`QpBackend::shift_warm_start`] moves a multiplier from. Set by
    /// [`Workspace::new`] (the shift runs at every control step; the rows are fixed per
    /// workspace).
    shift_from: Box<[u32]>,
    /// Where the state, input and general rows end in `rows` (they come in that order,
    /// then the soft rows): the per-row loops run one kind at a time, without a branch on
    /// the kind.
    seg: [usize; 3],
    /// Largest step in $[0, 1 / 0.995]$ (`STEP_BOUND`) keeping this stage's $t$, $\lambda$
    /// non-negative, for the direction of the last forward pass.
    max_step: f64,
    /// The stage's matrices over their nonzeros.
    blk: Blocks,
    /// $h$ of each row (refreshed every solve).
    h: Box<[f64]>,
    t: Box<[f64]>,
    /// $1 / t$ per row (refreshed at every factorisation).
    tinv: Box<[f64]>,
    lam: Box<[f64]>,
    /// The last usable solve's multipliers, which a warm start floors into `lam` against its
    /// own problem's rows (kept apart, so that an undone preparation or a shift leaves them
    /// as the solve ended).
    lam_warm: Box<[f64]>,
    dt: Box<[f64]>,
    dlam: Box<[f64]>,
    rg: Box<[f64]>,
    rc: Box<[f64]>,
    // Iterate and direction.
    x: Box<[f64]>,
    u: Box<[f64]>,
    sg: Box<[f64]>,
    /// Costate of $x_k$ (multiplier of the dynamics leading into stage $k$; unused for $k=0$).
    pi: Box<[f64]>,
    dx: Box<[f64]>,
    du: Box<[f64]>,
    dsg: Box<[f64]>,
    dpi: Box<[f64]>,
    // Residuals.
    rx: Box<[f64]>,
    ru: Box<[f64]>,
    rsg: Box<[f64]>,
    rdyn: Box<[f64]>,
    // Row values of the general and soft rows at the iterate / direction.
    gval: Box<[f64]>,
    sval: Box<[f64]>,
    // Condensed system (its matrices are built in `p`, `se`, `lr`).
    gx: Box<[f64]>,
    gu: Box<[f64]>,
    /// Per-row weights of the rank-one terms (general rows, then soft rows).
    wg: Box<[f64]>,
    ws: Box<[f64]>,
    hss: Box<[f64]>,
    beta: Box<[f64]>,
    gs: Box<[f64]>,
    /// Scratch per general / soft row.
    cg: Box<[f64]>,
    cs: Box<[f64]>,
    // Riccati.
    p: Box<[f64]>,
    pv: Box<[f64]>,
    se: Box<[f64]>,
    /// $W = L^{-1} S^e$ ($n_u \times n_x$) with $L L^T = R^e$: the gain is $K = -L^{-T} W$.
    w: Box<[f64]>,
    /// $L^{-1} r^e$ in the backward pass; the feedforward is $-L^{-T}$ of it.
    kff: Box<[f64]>,
    lr: Box<[f64]>,
    v: Box<[f64]>,
    // Iterative refinement: the linear system's residual, and the saved direction.
    ex: Box<[f64]>,
    eu: Box<[f64]>,
    esg: Box<[f64]>,
    edyn: Box<[f64]>,
    sdx: Box<[f64]>,
    sdu: Box<[f64]>,
    sdsg: Box<[f64]>,
    sdpi: Box<[f64]>,
    sdt: Box<[f64]>,
    sdlam: Box<[f64]>,
    srg: Box<[f64]>,
    src: Box<[f64]>,
}

impl StageWs {
    fn new(st: &OcpStage, row0: usize) -> Self {
        let (nx, nu, ng, ns, nx1) = (st.nx, st.nu, st.ng(), st.ns(), st.nx_next());
        let (mut rows, mut csc) = (Vec::new(), Vec::new());
        let mut r = row0 + nx1;
        let push_box = |rows: &mut Vec<Row>,
                        csc: &mut Vec<usize>,
                        kind,
                        lo: &[f64],
                        hi: &[f64],
                        r: &mut usize| {
            for i in 0..lo.len() {
                if !is_infinite_bound(lo[i]) {
                    rows.push(Row::new(kind, i, 1.0));
                    csc.push(*r + i);
                }
                if !is_infinite_bound(hi[i]) {
                    rows.push(Row::new(kind, i, -1.0));
                    csc.push(*r + i);
                }
            }
            *r += lo.len();
        };
        let mut seg = [0; 3];
        push_box(&mut rows, &mut csc, Kind::X, &st.lbx, &st.ubx, &mut r);
        seg[0] = rows.len();
        push_box(&mut rows, &mut csc, Kind::U, &st.lbu, &st.ubu, &mut r);
        seg[1] = rows.len();
        push_box(&mut rows, &mut csc, Kind::G, &st.lg, &st.ug, &mut r);
        seg[2] = rows.len();
        for j in 0..ns {
            // Sparse-form rows: a − σ ≤ us (r), a + σ ≥ ls (r + 1), σ ≥ 0 (r + 2).
            if !is_infinite_bound(st.us[j]) {
                rows.push(Row::new(Kind::Soft, j, -1.0));
                csc.push(r);
            }
            if !is_infinite_bound(st.ls[j]) {
                rows.push(Row::new(Kind::Soft, j, 1.0));
                csc.push(r + 1);
            }
            rows.push(Row::new(Kind::Slack, j, 1.0));
            csc.push(r + 2);
            r += 3;
        }
        let nr = rows.len();
        let z = |n: usize| vec![0.0; n].into_boxed_slice();
        Self {
            nx,
            nu,
            ng,
            ns,
            nx1,
            shift_from: vec![NO_ROW; nr].into_boxed_slice(),
            rows: rows.into_boxed_slice(),
            csc_rows: csc.into_boxed_slice(),
            seg,
            max_step: 1.0,
            blk: Blocks::new(nx, nu, nx1, ng, ns),
            h: z(nr),
            t: z(nr),
            tinv: z(nr),
            lam: z(nr),
            lam_warm: z(nr),
            dt: z(nr),
            dlam: z(nr),
            rg: z(nr),
            rc: z(nr),
            x: z(nx),
            u: z(nu),
            sg: z(ns),
            pi: z(nx),
            dx: z(nx),
            du: z(nu),
            dsg: z(ns),
            dpi: z(nx),
            rx: z(nx),
            ru: z(nu),
            rsg: z(ns),
            rdyn: z(nx1),
            gval: z(ng),
            sval: z(ns),
            gx: z(nx),
            gu: z(nu),
            wg: z(ng),
            ws: z(ns),
            hss: z(ns),
            beta: z(ns),
            gs: z(ns),
            cg: z(ng),
            cs: z(ns),
            p: z(nx * nx),
            pv: z(nx),
            se: z(nu * nx),
            w: z(nu * nx),
            kff: z(nu),
            lr: z(nu * nu),
            v: z(nx1),
            ex: z(nx),
            eu: z(nu),
            esg: z(ns),
            edyn: z(nx1),
            sdx: z(nx),
            sdu: z(nu),
            sdsg: z(ns),
            sdpi: z(nx),
            sdt: z(nr),
            sdlam: z(nr),
            srg: z(nr),
            src: z(nr),
        }
    }

    /// Does this workspace fit `st` (dimensions and which bounds are finite)?
    ///
    /// Every row bounds a distinct bound of the stage (kind, component, side) and every
    /// slack row is there by the dimensions; so the rows are exactly the finite bounds when
    /// there are as many finite bounds as bound rows and every row's bound is finite. That is
    /// one counting pass over the bounds (branch-free) and one over the rows, instead of
    /// matching the bounds one by one against the rows.
    fn fits(&self, st: &OcpStage) -> bool {
        self.dims_and_count_fit(st) && self.rows_bounds_finite(st)
    }

    /// [`StageWs::fits`] that also refreshes $h$ from `st` when the dimensions fit (one pass
    /// over the rows serves both: a row's bound is its $h$, up to the sign). With `false`
    /// the workspace is to be rebuilt, and its $h$ is not to be read.
    fn fits_loading_bounds(&mut self, st: &OcpStage) -> bool {
        if !self.dims_and_count_fit(st) {
            return false;
        }
        self.load_bounds(st);
        all_finite_bounds(&self.h[..self.rows.len()])
    }

    /// The dimensions are `st`'s and `st` has as many finite bounds as this stage has bound
    /// rows (all rows but the slacks' own).
    fn dims_and_count_fit(&self, st: &OcpStage) -> bool {
        if (self.nx, self.nu, self.ng, self.ns, self.nx1)
            != (st.nx, st.nu, st.ng(), st.ns(), st.nx_next())
        {
            return false;
        }
        // The bound vectors' own lengths too (`ng` and `ns` are those of `lg` and `ls`): the
        // rows index them, and a prepared solve meets its problem here before any validation.
        let (nx, nu) = (self.nx, self.nu);
        if (
            st.lbx.len(),
            st.ubx.len(),
            st.lbu.len(),
            st.ubu.len(),
            st.ug.len(),
            st.us.len(),
        ) != (nx, nx, nu, nu, self.ng, self.ns)
        {
            return false;
        }
        let bounds = [
            &st.lbx, &st.ubx, &st.lbu, &st.ubu, &st.lg, &st.ug, &st.ls, &st.us,
        ];
        let finite = bounds
            .iter()
            .flat_map(|b| b.iter())
            .fold(0, |n, &v| n + usize::from(!is_infinite_bound(v)));
        finite + self.ns == self.rows.len()
    }

    /// Is every row's bound in `st` finite (the dimensions fit)?
    fn rows_bounds_finite(&self, st: &OcpStage) -> bool {
        let (rows, seg) = (&self.rows[..], self.seg);
        let finite = |rows: &[Row], lo: &[f64], hi: &[f64]| {
            rows.iter().all(|r| !is_infinite_bound(row_h(r, lo, hi)))
        };
        finite(&rows[..seg[0]], &st.lbx, &st.ubx)
            && finite(&rows[seg[0]..seg[1]], &st.lbu, &st.ubu)
            && finite(&rows[seg[1]..seg[2]], &st.lg, &st.ug)
            && rows[seg[2]..]
                .iter()
                .all(|r| r.kind == Kind::Slack || !is_infinite_bound(row_h(r, &st.ls, &st.us)))
    }

    /// Refreshes $h$ from the stage's bounds (one row kind at a time, as [`StageWs::seg`]).
    fn load_bounds(&mut self, st: &OcpStage) {
        let seg = self.seg;
        let (rows, h) = (&self.rows[..], &mut self.h[..self.rows.len()]);
        for (r, h) in rows[..seg[0]].iter().zip(h.iter_mut()) {
            *h = row_h(r, &st.lbx, &st.ubx);
        }
        for (r, h) in rows[seg[0]..seg[1]].iter().zip(&mut h[seg[0]..]) {
            *h = row_h(r, &st.lbu, &st.ubu);
        }
        for (r, h) in rows[seg[1]..seg[2]].iter().zip(&mut h[seg[1]..]) {
            *h = row_h(r, &st.lg, &st.ug);
        }
        for (r, h) in rows[seg[2]..].iter().zip(&mut h[seg[2]..]) {
            // A slack's own row is σ ≥ 0.
            *h = if r.kind == Kind::Soft {
                row_h(r, &st.ls, &st.us)
            } else {
                0.0
            };
        }
    }
}

/// $h$ of a bound row from its component's bounds `lo`, `hi`: the lower bound of a lower row,
/// minus the upper bound of an upper row.
#[inline(always)]
fn row_h(r: &Row, lo: &[f64], hi: &[f64]) -> f64 {
    if r.sign > 0.0 { lo[r.i()] } else { -hi[r.i()] }
}

/// Are all of `h` finite bounds? (Branch-free, so that it vectorises.)
#[inline(always)]
fn all_finite_bounds(h: &[f64]) -> bool {
    h.iter().fold(true, |all, &v| all & !is_infinite_bound(v))
}

/// $\text{sign}\cdot a(z) + [\sigma]$ of a row, from the stage's values $a$ of the general and
/// soft rows.
#[inline(always)]
fn row_value(r: &Row, x: &[f64], u: &[f64], gval: &[f64], sval: &[f64], sg: &[f64]) -> f64 {
    match r.kind {
        Kind::X => r.sign * x[r.i()],
        Kind::U => r.sign * u[r.i()],
        Kind::G => r.sign * gval[r.i()],
        Kind::Soft => r.sign * sval[r.i()] + sg[r.i()],
        Kind::Slack => sg[r.i()],
    }
}

/// `gval = C x + D u`, `sval = Cs x + Ds u`.
#[inline(always)]
fn general_values(blk: &Blocks, x: &[f64], u: &[f64], gval: &mut [f64], sval: &mut [f64]) {
    for (j, g) in gval.iter_mut().enumerate() {
        *g = blk.c.row_dot(j, x) + blk.d.row_dot(j, u);
    }
    for (j, g) in sval.iter_mut().enumerate() {
        *g = blk.cs.row_dot(j, x) + blk.ds.row_dot(j, u);
    }
}

/// Adds $G^T v$ (one stage, `v` per row) to `(ox, ou, os)`; `cg`, `cs` are scratch. `seg`
/// as [`StageWs::seg`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn scatter_rows(
    blk: &Blocks,
    rows: &[Row],
    seg: [usize; 3],
    v: &[f64],
    ox: &mut [f64],
    ou: &mut [f64],
    os: &mut [f64],
    cg: &mut [f64],
    cs: &mut [f64],
) {
    cg.iter_mut().for_each(|c| *c = 0.0);
    cs.iter_mut().for_each(|c| *c = 0.0);
    let v = &v[..rows.len()];
    for (r, &vi) in rows[..seg[0]].iter().zip(v) {
        ox[r.i()] += r.sign * vi;
    }
    for (r, &vi) in rows[seg[0]..seg[1]].iter().zip(&v[seg[0]..]) {
        ou[r.i()] += r.sign * vi;
    }
    for (r, &vi) in rows[seg[1]..seg[2]].iter().zip(&v[seg[1]..]) {
        cg[r.i()] += r.sign * vi;
    }
    for (r, &vi) in rows[seg[2]..].iter().zip(&v[seg[2]..]) {
        if r.kind == Kind::Soft {
            cs[r.i()] += r.sign * vi;
        }
        os[r.i()] += vi;
    }
    blk.c.mul_t_add(cg, ox);
    blk.d.mul_t_add(cg, ou);
    blk.cs.mul_t_add(cs, ox);
    blk.ds.mul_t_add(cs, ou);
}

/// $\text{sign}\cdot a(z) + [\sigma]$ of every row into `out` (as [`row_value`], one kind
/// at a time; `seg` as [`StageWs::seg`]).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn row_values(
    rows: &[Row],
    seg: [usize; 3],
    x: &[f64],
    u: &[f64],
    gval: &[f64],
    sval: &[f64],
    sg: &[f64],
    out: &mut [f64],
) {
    let out = &mut out[..rows.len()];
    for (r, o) in rows[..seg[0]].iter().zip(out.iter_mut()) {
        *o = r.sign * x[r.i()];
    }
    for (r, o) in rows[seg[0]..seg[1]].iter().zip(&mut out[seg[0]..]) {
        *o = r.sign * u[r.i()];
    }
    for (r, o) in rows[seg[1]..seg[2]].iter().zip(&mut out[seg[1]..]) {
        *o = r.sign * gval[r.i()];
    }
    for (r, o) in rows[seg[2]..].iter().zip(&mut out[seg[2]..]) {
        *o = if r.kind == Kind::Soft {
            r.sign * sval[r.i()] + sg[r.i()]
        } else {
            sg[r.i()]
        };
    }
}

/// $r_{dyn} = A x + B u + b - x_{k+1}$ of one stage into `rdyn`; returns its max norm.
#[inline(always)]
fn dynamics_residual(
    blk: &Blocks,
    rdyn: &mut [f64],
    bv: &[f64],
    xv: &[f64],
    uv: &[f64],
    nxv: &[f64],
) -> f64 {
    for ((r, &b), &x1) in rdyn.iter_mut().zip(bv).zip(nxv) {
        *r = b - x1;
    }
    blk.a.mul_add(xv, rdyn);
    blk.b.mul_add(uv, rdyn);
    norm_inf(rdyn)
}

/// Loads stage `st` into `ws` and sets its start: the primal point from `guess` (the stage's
/// $x, u, \sigma$ in the sparse form's layout) or zero, the rows' values there into `rg` (as
/// [`residual_stage`] with `start` reads them), and the row slacks and multipliers (see
/// [`Workspace::initialise`]). Generic over the dimensions as [`residual_stage`].
#[inline(always)]
fn start_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    st: &OcpStage,
    guess: Option<&[f64]>,
    dual_floor: Option<f64>,
    x: X,
    u: U,
    x1: X1,
) {
    load_blocks(&mut ws.blk, st, x, u, x1);
    let (nx, nu) = (x.n(), u.n());
    // Cut to the dimensions first: with fixed ones the copies are inlined (no `memcpy`).
    let (wx, wu) = (&mut ws.x[..nx], &mut ws.u[..nu]);
    match guess {
        Some(g) => {
            wx.copy_from_slice(&g[..nx]);
            wu.copy_from_slice(&g[nx..nx + nu]);
            ws.sg.copy_from_slice(&g[nx + nu..]);
        }
        None => {
            wx.iter_mut().for_each(|v| *v = 0.0);
            wu.iter_mut().for_each(|v| *v = 0.0);
            ws.sg.iter_mut().for_each(|v| *v = 0.0);
        }
    }
    general_values(&ws.blk, &ws.x, &ws.u, &mut ws.gval, &mut ws.sval);
    // The rows' values at the start (then shifted by h and floored into t).
    row_values(
        &ws.rows, ws.seg, &ws.x, &ws.u, &ws.gval, &ws.sval, &ws.sg, &mut ws.rg,
    );
    let rows = ws.t.iter_mut().zip(&ws.rg).zip(&ws.h);
    if let Some(floor) = dual_floor {
        // The last solve's duals (still in the workspace), pushed off the boundary.
        // The floors are on the product t λ where a factor exceeds 1 (see the module
        // docs, "Warm start"): a row far from its bound gets λ = floor / t, a row with
        // a large multiplier t = floor / λ.
        let duals = ws.lam.iter_mut().zip(&ws.lam_warm);
        for (((t, &v), &h), (lam, &warm)) in rows.zip(duals) {
            let s = v - h;
            *lam = warm.max(floor / s.max(1.0));
            *t = s.max(floor / lam.max(1.0));
        }
        return;
    }
    ws.pi.iter_mut().for_each(|v| *v = 0.0);
    for (((t, &v), &h), lam) in rows.zip(ws.lam.iter_mut()) {
        *t = (v - h).max(1.0);
        *lam = 1.0;
    }
}

/// The scales of the primal and dual tolerances (see the module docs, "Termination"),
/// gathered stage by stage by [`Workspace::initialise`]: $\max(\|e\|_\infty, \|h\|_\infty,
/// 1)$, with stage 0's `b_vec` kept apart (a preparation leaves it out and the prepared solve
/// adds its own; a max does not depend on the order), and $\max(\|f\|_\infty, 1)$.
#[derive(Debug, Clone, Copy)]
struct Scales {
    /// $\max(\|e\|_\infty, \|h\|_\infty, 1)$ without stage 0's `b_vec`.
    primal_without_b0: f64,
    /// $\|b_0\|_\infty$.
    b0: f64,
    /// $\max(\|f\|_\infty, 1)$.
    dual: f64,
}

impl Default for Scales {
    fn default() -> Self {
        Self {
            primal_without_b0: 1.0,
            b0: 0.0,
            dual: 1.0,
        }
    }
}

impl Scales {
    /// Adds stage `k` (`st`, loaded into `w`).
    #[inline(always)]
    fn add(&mut self, k: usize, w: &StageWs, st: &OcpStage) {
        if k == 0 {
            self.b0 = norm_inf(&st.b_vec);
        } else {
            self.primal_without_b0 = larger(self.primal_without_b0, norm_inf(&st.b_vec));
        }
        self.primal_without_b0 = larger(self.primal_without_b0, norm_inf(&w.h));
        self.dual = larger(
            larger(larger(self.dual, norm_inf(&st.q_vec)), norm_inf(&st.r_vec)),
            norm_inf(&st.z_lin),
        );
    }

    /// The primal scale with stage 0's `b_vec`.
    fn primal(&self) -> f64 {
        larger(self.primal_without_b0, self.b0)
    }
}

/// Stage `ws`'s $x, u, \sigma$ into `to` (the sparse form's layout); generic over the
/// dimensions as [`residual_stage`], so that with fixed ones the copies are inlined.
#[inline(always)]
fn write_stage_primal<X: Dim, U: Dim, X1: Dim>(ws: &StageWs, to: &mut [f64], x: X, u: U, _: X1) {
    let (nx, nu) = (x.n(), u.n());
    to[..nx].copy_from_slice(&ws.x[..nx]);
    to[nx..nx + nu].copy_from_slice(&ws.u[..nu]);
    to[nx + nu..].copy_from_slice(&ws.sg);
}

/// Running norms of [`Workspace::residuals`].
#[derive(Debug, Default, Clone, Copy)]
struct ResidualNorms {
    /// $\|r_g\|_\infty$ and $\|r_e\|_\infty$ without stage 0's dynamics residual.
    rp: f64,
    /// $\|r_e\|_\infty$ of stage 0's dynamics (the part that depends on $b_0$).
    rp_dyn0: f64,
    rd: f64,
    cmax: f64,
    csum: f64,
    /// At a start ([`Workspace::initialise`]): the sum of $0 \cdot r_i$ over every residual
    /// entry, NaN exactly when one of them is not finite (the norms above skip a NaN, as
    /// `f64::max` does), and zero otherwise.
    probe: f64,
}

impl ResidualNorms {
    /// Were the residuals at the start all finite? (Without a start pass's probe: true.)
    fn finite_at_start(&self) -> bool {
        self.probe == 0.0
    }
}

/// $\sum_i 0 \cdot v_i$: $\pm 0$ when every entry is finite, NaN otherwise.
#[inline(always)]
fn zero_sum(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, &x| a + x * 0.0)
}

/// One stage of [`Workspace::residuals`]: `nw` is the next stage's $(\pi, x)$, `has_pi`
/// whether this stage has a costate ($k > 0$), `start` whether this is the start pass of
/// [`Workspace::initialise`]: `gval`, `sval` and `rg` then already hold the general and
/// soft rows' values and the rows' values at the iterate (as [`start_stage`] leaves them),
/// and the finiteness probe [`ResidualNorms::probe`] is summed. Generic over the dimensions (see
/// [`crate::dims`]); every slice is cut to its exact length first, so that with [`Fixed`]
/// dimensions the loops unroll and the bounds checks go.
///
/// [`Fixed`]: crate::dims::Fixed
// Three of the arguments are the dimensions (see `crate::dims`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn residual_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    nw: Option<(&[f64], &[f64])>,
    st: &OcpStage,
    has_pi: bool,
    start: bool,
    acc: &mut ResidualNorms,
    x: X,
    u: U,
    x1: X1,
) {
    let (nx, nu, nx1) = (x.n(), u.n(), x1.n());
    let blk = &ws.blk;
    let (xv, uv) = (&ws.x[..nx], &ws.u[..nu]);
    let rx = &mut ws.rx[..nx];
    let ru = &mut ws.ru[..nu];
    // r_x = Q x + S^T u + q − π_k + A^T π_{k+1} − (G^T λ)_x, and so on.
    rx.copy_from_slice(&st.q_vec[..nx]);
    blk.q.mul_add(xv, rx);
    blk.s.mul_t_add(uv, rx);
    ru.copy_from_slice(&st.r_vec[..nu]);
    blk.r.mul_add(uv, ru);
    blk.s.mul_add(xv, ru);
    for j in 0..ws.ns {
        ws.rsg[j] = st.z_quad[j] * ws.sg[j] + st.z_lin[j];
    }
    if has_pi {
        let pi = &ws.pi[..nx];
        for i in 0..nx {
            rx[i] -= pi[i];
        }
    }
    if let Some((npi, nxv)) = nw {
        let (npi, nxv) = (&npi[..nx1], &nxv[..nx1]);
        blk.a.mul_t_add(npi, rx);
        blk.b.mul_t_add(npi, ru);
        let e = dynamics_residual(blk, &mut ws.rdyn[..nx1], &st.b_vec[..nx1], xv, uv, nxv);
        // Stage 0's is kept apart: it is the one residual the measured initial state moves
        // (through b_0, see the module docs, "Real-time iteration").
        if has_pi {
            acc.rp = larger(acc.rp, e);
        } else {
            acc.rp_dyn0 = e;
        }
    }
    let nr = ws.rows.len();
    let (rows, h, t, lam) = (&ws.rows[..], &ws.h[..nr], &ws.t[..nr], &ws.lam[..nr]);
    let (rg, rc) = (&mut ws.rg[..nr], &mut ws.rc[..nr]);
    if !start {
        general_values(blk, xv, uv, &mut ws.gval, &mut ws.sval);
        row_values(rows, ws.seg, xv, uv, &ws.gval, &ws.sval, &ws.sg, rg);
    }
    for i in 0..nr {
        rg[i] = rg[i] - h[i] - t[i];
        // −λ for the scatter below (r_d has −G^T λ).
        rc[i] = -lam[i];
        let c = t[i] * lam[i];
        acc.cmax = larger(acc.cmax, c);
        acc.csum += c;
    }
    acc.rp = larger(acc.rp, norm_inf(rg));
    scatter_rows(
        blk,
        rows,
        ws.seg,
        rc,
        rx,
        ru,
        &mut ws.rsg,
        &mut ws.cg,
        &mut ws.cs,
    );
    acc.rd = larger(
        larger(larger(acc.rd, norm_inf(rx)), norm_inf(ru)),
        norm_inf(&ws.rsg),
    );
    if start {
        // Every matrix and cost entry of the stage reaches one of these (see the module docs,
        // "Validation").
        acc.probe += zero_sum(rx)
            + zero_sum(ru)
            + zero_sum(&ws.rsg)
            + zero_sum(rg)
            + zero_sum(&ws.rdyn[..nx1]);
    }
}

/// One stage of [`Workspace::linear_residual`]: `nw` is the next stage's
/// $(\Delta\pi, \Delta x)$, `has_pi` as in [`residual_stage`]; the stage's norm is
/// maxed into `e`. Generic over the dimensions as [`residual_stage`].
// Three of the arguments are the dimensions (see `crate::dims`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn linear_residual_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    nw: Option<(&[f64], &[f64])>,
    st: &OcpStage,
    has_pi: bool,
    e: &mut f64,
    x: X,
    u: U,
    x1: X1,
) {
    let (nx, nu, nx1) = (x.n(), u.n(), x1.n());
    let blk = &ws.blk;
    let (dx, du) = (&ws.dx[..nx], &ws.du[..nu]);
    let ex = &mut ws.ex[..nx];
    let eu = &mut ws.eu[..nu];
    ex.copy_from_slice(&ws.rx[..nx]);
    eu.copy_from_slice(&ws.ru[..nu]);
    ws.esg.copy_from_slice(&ws.rsg);
    blk.q.mul_add(dx, ex);
    blk.s.mul_t_add(du, ex);
    blk.r.mul_add(du, eu);
    blk.s.mul_add(dx, eu);
    for j in 0..ws.ns {
        ws.esg[j] += st.z_quad[j] * ws.dsg[j];
    }
    if has_pi {
        let dpi = &ws.dpi[..nx];
        for i in 0..nx {
            ex[i] -= dpi[i];
        }
    }
    if let Some((ndpi, ndx)) = nw {
        let (ndpi, ndx) = (&ndpi[..nx1], &ndx[..nx1]);
        blk.a.mul_t_add(ndpi, ex);
        blk.b.mul_t_add(ndpi, eu);
        let edyn = &mut ws.edyn[..nx1];
        let rdyn = &ws.rdyn[..nx1];
        for i in 0..nx1 {
            edyn[i] = rdyn[i] - ndx[i];
        }
        blk.a.mul_add(dx, edyn);
        blk.b.mul_add(du, edyn);
        *e = e.max(norm_inf(edyn));
    }
    for (s, d) in ws.src.iter_mut().zip(&ws.dlam) {
        *s = -d;
    }
    scatter_rows(
        blk,
        &ws.rows,
        ws.seg,
        &ws.src,
        ex,
        eu,
        &mut ws.esg,
        &mut ws.cg,
        &mut ws.cs,
    );
    *e = e.max(norm_inf(ex)).max(norm_inf(eu)).max(norm_inf(&ws.esg));
}

/// One stage of [`Workspace::factorise`]: the condensed blocks and the Riccati step from
/// the next stage's $P_{k+1}$ (`pnext`, empty on the last stage), with the shared `scratch`.
/// Generic over the dimensions as [`residual_stage`].
#[inline(always)]
fn factor_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    pnext: &[f64],
    st: &OcpStage,
    scratch: &mut FactorScratch,
    x: X,
    u: U,
    x1: X1,
) -> Result<(), FactorFailed> {
    let (nx, nu, nx1) = (x.n(), u.n(), x1.n());
    let ns = ws.ns;
    // The condensed blocks are built in place of Q^e (p), S^e (se) and R^e (lr).
    let p = &mut ws.p[..nx * nx];
    let se = &mut ws.se[..nu * nx];
    let lr = &mut ws.lr[..nu * nu];
    p.copy_from_slice(&st.q_mat[..nx * nx]);
    se.copy_from_slice(&st.s_mat[..nu * nx]);
    lr.copy_from_slice(&st.r_mat[..nu * nu]);
    ws.wg.iter_mut().for_each(|v| *v = 0.0);
    // Soft rows: D^l into beta, D^u into ws, z^q + D^σ into hss (for now).
    for j in 0..ns {
        ws.beta[j] = 0.0;
        ws.ws[j] = 0.0;
        ws.hss[j] = st.z_quad[j];
    }
    let nr = ws.rows.len();
    let (t, lam, tinv) = (&ws.t[..nr], &ws.lam[..nr], &mut ws.tinv[..nr]);
    for i in 0..nr {
        tinv[i] = 1.0 / t[i];
    }
    let (rows, seg) = (&ws.rows[..nr], ws.seg);
    for i in 0..seg[0] {
        let j = rows[i].i();
        p[j * nx + j] += lam[i] * tinv[i];
    }
    for i in seg[0]..seg[1] {
        let j = rows[i].i();
        lr[j * nu + j] += lam[i] * tinv[i];
    }
    for i in seg[1]..seg[2] {
        ws.wg[rows[i].i()] += lam[i] * tinv[i];
    }
    for i in seg[2]..nr {
        let (r, d) = (&rows[i], lam[i] * tinv[i]);
        match r.kind {
            Kind::Soft if r.sign > 0.0 => ws.beta[r.i()] += d,
            Kind::Soft => ws.ws[r.i()] += d,
            _ => ws.hss[r.i()] += d,
        }
    }
    for j in 0..ns {
        // With a = D^l, b = D^u, c = z^q + D^σ: H_σσ = a + b + c, β = a − b and the
        // row's weight a + b − β²/H_σσ = (4ab + c(a + b))/H_σσ. The second form has no
        // cancellation: near the solution a or b is huge and c tiny, and the first form
        // would lose every digit of the (small) true weight.
        let (a, b, c) = (ws.beta[j], ws.ws[j], ws.hss[j]);
        let h = a + b + c;
        ws.hss[j] = h;
        ws.beta[j] = a - b;
        ws.ws[j] = (4.0 * a * b + c * (a + b)) / h;
    }
    // Rank-one terms w_j c_j c_j^T with c_j = [C_j, D_j], over the row's nonzeros.
    let blk = &ws.blk;
    for (w, c, d) in [(&ws.wg, &blk.c, &blk.d), (&ws.ws, &blk.cs, &blk.ds)] {
        for (j, &wj) in w.iter().enumerate() {
            if wj == 0.0 {
                continue;
            }
            let (cx, cu) = (c.row(j), d.row(j));
            for ea in cx {
                let wa = wj * ea.val;
                let row = &mut p[ea.j() * nx..(ea.j() + 1) * nx];
                for eb in cx {
                    row[eb.j()] += wa * eb.val;
                }
            }
            for ea in cu {
                let wa = wj * ea.val;
                let row = &mut se[ea.j() * nx..(ea.j() + 1) * nx];
                for eb in cx {
                    row[eb.j()] += wa * eb.val;
                }
                let row = &mut lr[ea.j() * nu..(ea.j() + 1) * nu];
                for eb in cu {
                    row[eb.j()] += wa * eb.val;
                }
            }
        }
    }
    // Backward Riccati step (matrices): Q^e into p, S^e into se, R^e into lr.
    if nx1 > 0 {
        let pn = &pnext[..nx1 * nx1];
        // PA = P A and PB = P B over the nonzeros of A and B, built transposed:
        // row j of (PA)^T = A^T P gains A_qj times row q of P (contiguous), then
        // transposed into PA.
        let pat = &mut scratch.pat[..nx * nx1];
        let pbt = &mut scratch.pbt[..nu * nx1];
        pat.iter_mut().for_each(|v| *v = 0.0);
        pbt.iter_mut().for_each(|v| *v = 0.0);
        for e in blk.a.entries() {
            let (q, j) = (e.i(), e.j());
            axpy(
                &mut pat[j * nx1..(j + 1) * nx1],
                e.val,
                &pn[q * nx1..(q + 1) * nx1],
            );
        }
        for e in blk.b.entries() {
            let (q, j) = (e.i(), e.j());
            axpy(
                &mut pbt[j * nx1..(j + 1) * nx1],
                e.val,
                &pn[q * nx1..(q + 1) * nx1],
            );
        }
        let pa = &mut scratch.pa[..nx1 * nx];
        let pb = &mut scratch.pb[..nx1 * nu];
        for i in 0..nx1 {
            for j in 0..nx {
                pa[i * nx + j] = pat[j * nx1 + i];
            }
            for j in 0..nu {
                pb[i * nu + j] = pbt[j * nx1 + i];
            }
        }
        // Q^e += A^T (P A), S^e += B^T (P A), R^e += B^T (P B): row j of the
        // result gains M_qj times row q of P M.
        for e in blk.a.entries() {
            let (q, j) = (e.i(), e.j());
            axpy(
                &mut p[j * nx..(j + 1) * nx],
                e.val,
                &pa[q * nx..(q + 1) * nx],
            );
        }
        for e in blk.b.entries() {
            let (q, j) = (e.i(), e.j());
            axpy(
                &mut se[j * nx..(j + 1) * nx],
                e.val,
                &pa[q * nx..(q + 1) * nx],
            );
            axpy(
                &mut lr[j * nu..(j + 1) * nu],
                e.val,
                &pb[q * nu..(q + 1) * nu],
            );
        }
    }
    for i in 0..nu {
        lr[i * nu + i] += REG;
    }
    if !cholesky(lr, nu) {
        return Err(FactorFailed);
    }
    // W = L^{-1} S^e by forward substitution, row by row (W is nu × nx); then
    // P = Q^e − (S^e)^T (R^e)^{-1} S^e = Q^e − W^T W.
    if nx > 0 {
        let w = &mut ws.w[..nu * nx];
        for i in 0..nu {
            let (done, rest) = w.split_at_mut(i * nx);
            let wi = &mut rest[..nx];
            wi.copy_from_slice(&se[i * nx..(i + 1) * nx]);
            for m in 0..i {
                axmy(wi, lr[i * nu + m], &done[m * nx..(m + 1) * nx]);
            }
            let inv = 1.0 / lr[i * nu + i];
            for c in 0..nx {
                wi[c] *= inv;
            }
        }
        for i in 0..nu {
            // No test for a zero w_a: W = L^{-1} S^e is dense once P is, so the test
            // would only add a branch per entry.
            let wi = &w[i * nx..(i + 1) * nx];
            for (row, &wa) in p.chunks_exact_mut(nx).zip(wi) {
                axmy(row, wa, wi);
            }
        }
    }
    // Symmetrised (the products above are symmetric only up to rounding).
    for a in 0..nx {
        for b in 0..a {
            let m = 0.5 * (p[a * nx + b] + p[b * nx + a]);
            p[a * nx + b] = m;
            p[b * nx + a] = m;
        }
    }
    Ok(())
}

/// One stage of the backward pass of [`Workspace::direction`]: the reduced gradients and the
/// Riccati vectors from the next stage's $(P_{k+1}, p_{k+1})$ (`nw`). Generic over the
/// dimensions as [`residual_stage`].
#[inline(always)]
fn backward_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    nw: Option<(&[f64], &[f64])>,
    x: X,
    u: U,
    x1: X1,
) {
    let (nx, nu, nx1) = (x.n(), u.n(), x1.n());
    let nr = ws.rows.len();
    // ψ = (r_c + λ r_g) / t per row, into dt (scratch until the forward pass).
    {
        let (rc, lam, rg, tinv) = (&ws.rc[..nr], &ws.lam[..nr], &ws.rg[..nr], &ws.tinv[..nr]);
        let dt = &mut ws.dt[..nr];
        for i in 0..nr {
            dt[i] = (rc[i] + lam[i] * rg[i]) * tinv[i];
        }
    }
    let gx = &mut ws.gx[..nx];
    let gu = &mut ws.gu[..nu];
    gx.copy_from_slice(&ws.rx[..nx]);
    gu.copy_from_slice(&ws.ru[..nu]);
    ws.gs.copy_from_slice(&ws.rsg);
    scatter_rows(
        &ws.blk, &ws.rows, ws.seg, &ws.dt, gx, gu, &mut ws.gs, &mut ws.cg, &mut ws.cs,
    );
    // Eliminate the slacks: g_w −= c_j β_j g_σj / H_σσj.
    for j in 0..ws.ns {
        ws.cs[j] = -ws.beta[j] * ws.gs[j] / ws.hss[j];
    }
    ws.blk.cs.mul_t_add(&ws.cs, gx);
    ws.blk.ds.mul_t_add(&ws.cs, gu);
    // v = P_{k+1} β_k + p_{k+1}; q^e = g_x + A^T v; r^e = g_u + B^T v.
    let pv = &mut ws.pv[..nx];
    let kff = &mut ws.kff[..nu];
    pv.copy_from_slice(gx);
    kff.copy_from_slice(gu);
    if let Some((np, npv)) = nw {
        let v = &mut ws.v[..nx1];
        v.copy_from_slice(&npv[..nx1]);
        gemv_add(&np[..nx1 * nx1], nx1, nx1, &ws.rdyn[..nx1], v);
        ws.blk.a.mul_t_add(v, pv);
        ws.blk.b.mul_t_add(v, kff);
    }
    // w = L^{-1} r^e (the feedforward is k = −L^{-T} w); p = q^e + (S^e)^T k
    // = q^e − W^T w.
    lower_solve(&ws.lr[..nu * nu], nu, kff);
    gemv_t_sub(&ws.w[..nu * nx], nu, nx, kff, pv);
}

/// One stage of the forward pass of [`Workspace::direction`]: $\Delta u_k$, the next
/// stage's $\Delta x_{k+1}$ and $\Delta\pi_{k+1}$ (into `nw`), and this stage's slack, row
/// slack and multiplier steps. Generic over the dimensions as [`residual_stage`].
#[inline(always)]
fn forward_stage<X: Dim, U: Dim, X1: Dim>(
    ws: &mut StageWs,
    nw: Option<&mut StageWs>,
    x: X,
    u: U,
    x1: X1,
) {
    let (nx, nu, nx1) = (x.n(), u.n(), x1.n());
    let lr = &ws.lr[..nu * nu];
    let dx = &ws.dx[..nx];
    let du = &mut ws.du[..nu];
    // Δu = K Δx + k = −L^{-T} (W Δx + w).
    du.copy_from_slice(&ws.kff[..nu]);
    gemv_add(&ws.w[..nu * nx], nu, nx, dx, du);
    upper_solve_t(lr, nu, du);
    for v in du.iter_mut() {
        *v = -*v;
    }
    if let Some(nw) = nw {
        let ndx = &mut nw.dx[..nx1];
        ndx.copy_from_slice(&ws.rdyn[..nx1]);
        ws.blk.a.mul_add(dx, ndx);
        ws.blk.b.mul_add(du, ndx);
        let ndpi = &mut nw.dpi[..nx1];
        ndpi.copy_from_slice(&nw.pv[..nx1]);
        gemv_add(&nw.p[..nx1 * nx1], nx1, nx1, ndx, ndpi);
    }
    // Slacks: Δσ = (−g_σ − β c^T Δw) / H_σσ; then Δt, Δλ per row.
    general_values(&ws.blk, dx, du, &mut ws.gval, &mut ws.sval);
    for j in 0..ws.ns {
        ws.dsg[j] = (-ws.gs[j] - ws.beta[j] * ws.sval[j]) / ws.hss[j];
    }
    let nr = ws.rows.len();
    let (rg, rc, lam, tinv) = (&ws.rg[..nr], &ws.rc[..nr], &ws.lam[..nr], &ws.tinv[..nr]);
    let t = &ws.t[..nr];
    let (dt, dlam) = (&mut ws.dt[..nr], &mut ws.dlam[..nr]);
    row_values(&ws.rows, ws.seg, dx, du, &ws.gval, &ws.sval, &ws.dsg, dt);
    // The stage's bound on the step (as `Workspace::max_step`), while the row is at hand.
    let mut a = STEP_BOUND;
    for i in 0..nr {
        dt[i] += rg[i];
        dlam[i] = -(rc[i] + lam[i] * dt[i]) * tinv[i];
        if dt[i] < 0.0 {
            a = smaller(a, -t[i] / dt[i]);
        }
        if dlam[i] < 0.0 {
            a = smaller(a, -lam[i] / dlam[i]);
        }
    }
    ws.max_step = a;
}

/// Whether every stage of `ocp` fits the workspace's 32-bit indices: its dimensions (the
/// rows' component index, [`Row::idx`]) and the entries of each stage matrix ([`BlockCsr`]'s
/// indices and count) below $2^{32}$, and its rows fewer than $2^{32} - 1$
/// ([`StageWs::shift_from`]). A larger stage would need dense blocks of 32 GiB; it is
/// refused, not solved with wrapped indices.
///
/// # Errors
/// [`QpError::Dimension`] naming the first stage that does not fit.
fn fits_32_bit_indices(ocp: &OcpQp) -> Result<(), QpError> {
    const LIMIT: usize = 1 << 32;
    for (k, st) in ocp.stages.iter().enumerate() {
        let (nx, nu, ng, ns, nx1) = (st.nx, st.nu, st.ng(), st.ns(), st.nx_next());
        let dims = [nx, nu, ng, ns, nx1];
        let blocks = [
            (nx, nx),
            (nu, nx),
            (nu, nu),
            (nx1, nx),
            (nx1, nu),
            (ng, nx),
            (ng, nu),
            (ns, nx),
            (ns, nu),
        ];
        // At most two rows per state, input and general row, three per soft row: the row
        // indices of `StageWs::shift_from` stay below its `NO_ROW`.
        let rows = [nx, nu, ng, ns]
            .iter()
            .zip([2, 2, 2, 3])
            .try_fold(0usize, |sum, (&n, per)| {
                sum.checked_add(n.checked_mul(per)?)
            });
        let fits = dims.iter().all(|&n| n < LIMIT)
            && rows.is_some_and(|n| n < LIMIT - 1)
            && blocks
                .iter()
                .all(|&(r, c)| r.checked_mul(c).is_some_and(|n| n < LIMIT));
        if !fits {
            return Err(QpError::Dimension(format!(
                "stage {k} (nx {nx}, nu {nu}, ng {ng}, ns {ns}, next nx {nx1}) is too large for \
                 the riccati backend's 32-bit indices"
            )));
        }
    }
    Ok(())
}

/// The last stage's state in `guess` (sparse-form layout) from the one before it through
/// `ocp`'s last dynamics, $x_N = A_{N-1} x_{N-1} + B_{N-1} u_{N-1} + b_{N-1}$ (after a time
/// shift the state before it is the old last one). Does nothing for fewer than 3 stages: with
/// two, those dynamics are stage 0's, whose `b_vec` a prepared solve may still change (see the
/// module docs, "Real-time iteration"), and the last state keeps its old value.
fn roll_out_last_state(guess: &mut [f64], ocp: &OcpQp) {
    let len = ocp.stages.len();
    if len < 3 {
        return;
    }
    let (prev, last) = (&ocp.stages[len - 2], &ocp.stages[len - 1]);
    let (at_prev, at_last) = (ocp.var_offsets(len - 2), ocp.var_offsets(len - 1));
    let (head, tail) = guess.split_at_mut(at_last.x);
    let x = &head[at_prev.x..at_prev.u];
    let u = &head[at_prev.u..at_prev.s];
    let next = &mut tail[..last.nx];
    next.copy_from_slice(&prev.b_vec);
    gemv_add(&prev.a, last.nx, prev.nx, x, next);
    gemv_add(&prev.b, last.nx, prev.nu, u, next);
}

/// Why the Riccati factorisation failed.
#[derive(Debug, Clone, Copy)]
struct FactorFailed;

/// Scratch of [`factor_stage`], shared by the stages (sized for the largest): kept in one
/// place, it stays in cache from stage to stage, where per-stage copies made every
/// factorisation stream 1.7 kB more per MPC stage.
#[derive(Debug, Clone)]
struct FactorScratch {
    /// $P_{k+1} A_k$ and $P_{k+1} B_k$.
    pa: Box<[f64]>,
    pb: Box<[f64]>,
    /// $(P_{k+1} A_k)^T$ and $(P_{k+1} B_k)^T$, built first (row by row, contiguous) and then
    /// transposed into `pa`, `pb`.
    pat: Box<[f64]>,
    pbt: Box<[f64]>,
}

impl FactorScratch {
    fn new(ocp: &OcpQp) -> Self {
        let most = |f: fn(&OcpStage) -> usize| ocp.stages.iter().map(f).max().unwrap_or(0);
        let xx = most(|st| st.nx * st.nx_next());
        let xu = most(|st| st.nu * st.nx_next());
        let z = |n: usize| vec![0.0; n].into_boxed_slice();
        Self {
            pa: z(xx),
            pb: z(xu),
            pat: z(xx),
            pbt: z(xu),
        }
    }
}

/// The workspace for one problem shape.
#[derive(Debug, Clone)]
struct Workspace {
    stages: Vec<StageWs>,
    factor_scratch: FactorScratch,
    /// Cholesky factor of $P_0$ (when $n_{x,0} > 0$).
    lp0: Vec<f64>,
    nrows: usize,
    /// Run every stage kernel with run-time dimensions (see [`crate::dims`]); only the
    /// tests that compare the two instantiations set it.
    generic: bool,
    /// The next [`Workspace::direction`]'s backward pass is done for the stages from this one
    /// on, for the current `rc` ([`Workspace::factorise`] does it on its way; a preparation
    /// stops at stage 1, see the module docs, "Real-time iteration"), and that direction
    /// does only the stages below. The number of stages (none done) after every set-up,
    /// after that direction, and at the end of a solve that needed none.
    backward_done_from: usize,
    /// A fingerprint of the shape (per stage its dimensions and the rows, by what each
    /// bounds): what a saved warm start must match to be loaded.
    shape: u64,
}

/// FNV-1a over `words`: [`Workspace::shape`].
fn fingerprint(words: impl Iterator<Item = u64>) -> u64 {
    words.fold(0xcbf2_9ce4_8422_2325, |h, w| {
        (h ^ w).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl Workspace {
    fn new(ocp: &OcpQp) -> Self {
        let mut stages = Vec::with_capacity(ocp.len());
        let mut row0 = 0;
        for st in &ocp.stages {
            let mut ws = StageWs::new(st, row0);
            ws.load_bounds(st);
            stages.push(ws);
            row0 += st.nrow();
        }
        for k in 1..stages.len() {
            let (head, tail) = stages.split_at_mut(k);
            let (cur, next) = (&mut head[k - 1], &tail[0]);
            // Both stages' rows are in `Row::order`'s order (`StageWs::new`), each at most
            // once: one merge finds every match.
            let mut j = 0;
            for (r, from) in cur.rows.iter().zip(cur.shift_from.iter_mut()) {
                while j < next.rows.len() && next.rows[j].order() < r.order() {
                    j += 1;
                }
                if j < next.rows.len() && next.rows[j].order() == r.order() {
                    // Fewer than 2^32 − 1 rows per stage (`fits_32_bit_indices`).
                    *from = j as u32;
                }
            }
        }
        let nx0 = ocp.stages[0].nx;
        let nrows = stages.iter().map(|s| s.rows.len()).sum();
        let nstages = stages.len();
        let shape = fingerprint(stages.iter().flat_map(|w| {
            let dims = [w.nx, w.nu, w.nx1, w.ns, w.rows.len()].map(|d| d as u64);
            let rows = w.rows.iter().map(|r| {
                let (group, idx, side) = r.order();
                (u64::from(group) << 40) | (u64::from(side) << 32) | u64::from(idx)
            });
            dims.into_iter().chain(rows)
        }));
        Self {
            factor_scratch: FactorScratch::new(ocp),
            stages,
            lp0: vec![0.0; nx0 * nx0],
            nrows,
            generic: false,
            backward_done_from: nstages,
            shape,
        }
    }

    /// Primal variables of the problem it fits (the sparse form's `nvar`).
    fn nvar(&self) -> usize {
        self.stages.iter().map(|w| w.nx + w.nu + w.ns).sum()
    }

    fn fits(&self, ocp: &OcpQp) -> bool {
        self.stages.len() == ocp.len()
            && self.stages.iter().zip(&ocp.stages).all(|(w, s)| w.fits(s))
    }

    /// [`Workspace::fits`], refreshing every stage's $h$ from `ocp` on the way (see
    /// [`StageWs::fits_loading_bounds`]); with `false` the workspace is to be rebuilt.
    fn fits_loading_bounds(&mut self, ocp: &OcpQp) -> bool {
        self.stages.len() == ocp.len()
            && self
                .stages
                .iter_mut()
                .zip(&ocp.stages)
                .all(|(w, s)| w.fits_loading_bounds(s))
    }

    /// Loads `ocp`'s blocks (its bounds are in $h$ already: [`Workspace::new`] and
    /// [`Workspace::fits_loading_bounds`] load them) and starts from `guess` (the sparse
    /// form's primal point; with `dual_floor`, the last solve's multipliers floored as in the
    /// module docs, "Warm start") or, without one, from zero for [`Workspace::cold_start`];
    /// gathers the tolerances' scales on the way. From a guess the residuals at the start are
    /// computed in the same pass, stage $k$'s right after stage $k + 1$ is loaded (its residual
    /// reads that stage's $x$ and $\pi$), and returned: the pass then reads each stage's data
    /// once, and the rows' values computed for the start serve the residual too. (They are the
    /// residuals [`Workspace::residual_norms`] would give next, bit for bit: the same
    /// operations in the same order.)
    fn initialise(
        &mut self,
        ocp: &OcpQp,
        guess: Option<&[f64]>,
        dual_floor: Option<f64>,
    ) -> (Option<ResidualNorms>, Scales) {
        let n = self.stages.len();
        self.backward_done_from = n;
        let generic = self.generic;
        let mut scales = Scales::default();
        let mut at = 0;
        let mut start = |k: usize, ws: &mut StageWs, scales: &mut Scales| {
            let g = guess.map(|g| {
                let s = &g[at..at + ws.nx + ws.nu + ws.ns];
                at += ws.nx + ws.nu + ws.ns;
                s
            });
            with_dims!(
                generic,
                (ws.nx, ws.nu, ws.nx1),
                start_stage(ws, &ocp.stages[k], g, dual_floor)
            );
            scales.add(k, ws, &ocp.stages[k]);
        };
        if guess.is_none() {
            for (k, ws) in self.stages.iter_mut().enumerate() {
                start(k, ws, &mut scales);
            }
            return (None, scales);
        }
        let mut acc = ResidualNorms::default();
        if n > 0 {
            start(0, &mut self.stages[0], &mut scales);
        }
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            if let Some(nw) = next.first_mut() {
                start(k + 1, nw, &mut scales);
            }
            let ws = &mut cur[k];
            let nw = next.first().map(|nw| (&nw.pi[..], &nw.x[..]));
            with_dims!(
                generic,
                (ws.nx, ws.nu, ws.nx1),
                residual_stage(ws, nw, &ocp.stages[k], k > 0, true, &mut acc)
            );
        }
        (Some(acc), scales)
    }

    /// The cold start (as CVXOPT's `coneqp`): $z$ and $\pi$ from
    /// $\min \tfrac12 z^T H z + f^T z + \tfrac12 \|G z - h\|^2$ s.t. $E z + e = 0$ (one Newton
    /// solve from $z = 0$, $t = \lambda = 1$, $r_c = 2$), then $t = G z - h$ and
    /// $\lambda = h - G z$, each shifted by a constant into the positive orthant.
    fn cold_start(&mut self, ocp: &OcpQp) -> Result<(), FactorFailed> {
        for ws in &mut self.stages {
            ws.t.iter_mut().for_each(|v| *v = 1.0);
            ws.lam.iter_mut().for_each(|v| *v = 1.0);
        }
        self.residuals(ocp);
        self.factorise(ocp, self.stages.len())?;
        for ws in &mut self.stages {
            ws.rc.iter_mut().for_each(|v| *v = 2.0);
        }
        self.direction();
        self.take_step(1.0);
        let (mut tmin, mut lmin) = (f64::INFINITY, f64::INFINITY);
        for ws in &self.stages {
            tmin = ws.t.iter().fold(tmin, |a, &v| a.min(v));
            lmin = ws.lam.iter().fold(lmin, |a, &v| a.min(v));
        }
        let tshift = if tmin <= 0.0 { 1.0 - tmin } else { 0.0 };
        let lshift = if lmin <= 0.0 { 1.0 - lmin } else { 0.0 };
        for ws in &mut self.stages {
            ws.t.iter_mut().for_each(|v| *v += tshift);
            ws.lam.iter_mut().for_each(|v| *v += lshift);
        }
        Ok(())
    }

    /// Residuals at the iterate. Returns $(\|r_e, r_g\|\_\infty, \|r_d\|\_\infty,
    /// \max t_i\lambda_i, \mu)$.
    fn residuals(&mut self, ocp: &OcpQp) -> (f64, f64, f64, f64) {
        let acc = self.residual_norms(ocp);
        self.summary(&acc)
    }

    /// $(\|r_e, r_g\|_\infty, \|r_d\|_\infty, \max t_i\lambda_i, \mu)$ from the running norms.
    fn summary(&self, acc: &ResidualNorms) -> (f64, f64, f64, f64) {
        let mu = if self.nrows > 0 {
            acc.csum / self.nrows as f64
        } else {
            0.0
        };
        // A max does not depend on the order, so the split of `rp` gives the same bits.
        (acc.rp.max(acc.rp_dyn0), acc.rd, acc.cmax, mu)
    }

    /// [`Workspace::residuals`] after only stage 0's `b_vec` changed since `acc` was taken
    /// (by [`Workspace::residual_norms`] at the same iterate): only that stage's dynamics
    /// residual is computed again.
    fn residuals_with_new_b0(
        &mut self,
        ocp: &OcpQp,
        mut acc: ResidualNorms,
    ) -> (f64, f64, f64, f64) {
        let (first, next) = self.stages.split_at_mut(1);
        let ws = &mut first[0];
        if let Some(nw) = next.first() {
            let nx1 = ws.nx1;
            let (xv, uv) = (&ws.x[..ws.nx], &ws.u[..ws.nu]);
            acc.rp_dyn0 = dynamics_residual(
                &ws.blk,
                &mut ws.rdyn[..nx1],
                &ocp.stages[0].b_vec[..nx1],
                xv,
                uv,
                &nw.x[..nx1],
            );
        }
        self.summary(&acc)
    }

    /// The residuals at the iterate (as [`Workspace::residuals`]) and their running norms.
    fn residual_norms(&mut self, ocp: &OcpQp) -> ResidualNorms {
        let n = self.stages.len();
        let mut acc = ResidualNorms::default();
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let nw = next.first().map(|nw| (&nw.pi[..], &nw.x[..]));
            with_dims!(
                self.generic,
                (ws.nx, ws.nu, ws.nx1),
                residual_stage(ws, nw, &ocp.stages[k], k > 0, false, &mut acc)
            );
        }
        acc
    }

    /// The matrix part: condensed stage blocks and the backward Riccati recursion; with it,
    /// for the stages from `backward_from` on, the next direction's backward pass for the
    /// current `rc` (stage $k$'s backward step reads only its own factor and stage $k+1$'s
    /// results: done in the same sweep, the stage's data is read once; see
    /// [`Workspace::backward_done_from`]).
    fn factorise(&mut self, ocp: &OcpQp, backward_from: usize) -> Result<(), FactorFailed> {
        let n = self.stages.len();
        self.backward_done_from = n;
        for k in (0..n).rev() {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let pnext: &[f64] = next.first().map_or(&[], |nw| &nw.p[..]);
            with_dims!(
                self.generic,
                (ws.nx, ws.nu, ws.nx1),
                factor_stage(ws, pnext, &ocp.stages[k], &mut self.factor_scratch)
            )?;
            if k >= backward_from {
                let nw = next.first().map(|nw| (&nw.p[..], &nw.pv[..]));
                with_dims!(self.generic, (ws.nx, ws.nu, ws.nx1), backward_stage(ws, nw));
            }
        }
        let nx0 = self.stages[0].nx;
        if nx0 > 0 {
            self.lp0.copy_from_slice(&self.stages[0].p);
            for i in 0..nx0 {
                self.lp0[i * nx0 + i] += REG;
            }
            if !cholesky(&mut self.lp0, nx0) {
                return Err(FactorFailed);
            }
        }
        self.backward_done_from = backward_from.min(n);
        Ok(())
    }

    /// The vector part: the direction for the current `rc` (stored per row), of whose
    /// backward pass the factorisation may have done a part
    /// ([`Workspace::backward_done_from`]).
    fn direction(&mut self) {
        let n = self.stages.len();
        let upto = std::mem::replace(&mut self.backward_done_from, n);
        self.backward(0..upto);
        // Forward.
        {
            let ws = &mut self.stages[0];
            let nx0 = ws.nx;
            for i in 0..nx0 {
                ws.dx[i] = -ws.pv[i];
            }
            if nx0 > 0 {
                cholesky_solve(&self.lp0, nx0, &mut ws.dx);
            }
        }
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let nw = next.first_mut();
            with_dims!(self.generic, (ws.nx, ws.nu, ws.nx1), forward_stage(ws, nw));
        }
    }

    /// The backward pass (reduced gradients and the Riccati vectors) of `stages`, the last
    /// first.
    fn backward(&mut self, stages: std::ops::Range<usize>) {
        for k in stages.rev() {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let nw = next.first().map(|nw| (&nw.p[..], &nw.pv[..]));
            with_dims!(self.generic, (ws.nx, ws.nu, ws.nx1), backward_stage(ws, nw));
        }
    }

    /// $r_c = t \circ \lambda - \tau$ per row: the right-hand side of a direction towards the
    /// centring target $\tau$ (0 for the predictor).
    fn set_complementarity_rhs(&mut self, target: f64) {
        for w in &mut self.stages {
            for ((rc, &t), &lam) in w.rc.iter_mut().zip(&w.t).zip(&w.lam) {
                *rc = t * lam - target;
            }
        }
    }

    /// Residual of the linearised stationarity and dynamics at the current direction, into
    /// `ex, eu, esg, edyn`; returns its max norm. (The other two block rows hold exactly by
    /// construction of $\Delta t$ and $\Delta\lambda$.)
    fn linear_residual(&mut self, ocp: &OcpQp) -> f64 {
        let n = self.stages.len();
        let mut e = 0.0_f64;
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let nw = next.first().map(|nw| (&nw.dpi[..], &nw.dx[..]));
            with_dims!(
                self.generic,
                (ws.nx, ws.nu, ws.nx1),
                linear_residual_stage(ws, nw, &ocp.stages[k], k > 0, &mut e)
            );
        }
        e
    }

    /// One step of iterative refinement: solves the Newton system again (same factorisation)
    /// for its own residual and adds the correction. Needed because near the solution the
    /// barrier weights $D$ span many orders of magnitude and the Riccati recursion loses
    /// digits to cancellation; the refined step keeps the dual residual falling with $\mu$.
    fn refine(&mut self) {
        for ws in &mut self.stages {
            ws.sdx.copy_from_slice(&ws.dx);
            ws.sdu.copy_from_slice(&ws.du);
            ws.sdsg.copy_from_slice(&ws.dsg);
            ws.sdpi.copy_from_slice(&ws.dpi);
            ws.sdt.copy_from_slice(&ws.dt);
            ws.sdlam.copy_from_slice(&ws.dlam);
            std::mem::swap(&mut ws.rx, &mut ws.ex);
            std::mem::swap(&mut ws.ru, &mut ws.eu);
            std::mem::swap(&mut ws.rsg, &mut ws.esg);
            std::mem::swap(&mut ws.rdyn, &mut ws.edyn);
            std::mem::swap(&mut ws.rg, &mut ws.srg);
            std::mem::swap(&mut ws.rc, &mut ws.src);
            ws.rg.iter_mut().for_each(|v| *v = 0.0);
            ws.rc.iter_mut().for_each(|v| *v = 0.0);
        }
        self.direction();
        for ws in &mut self.stages {
            std::mem::swap(&mut ws.rx, &mut ws.ex);
            std::mem::swap(&mut ws.ru, &mut ws.eu);
            std::mem::swap(&mut ws.rsg, &mut ws.esg);
            std::mem::swap(&mut ws.rdyn, &mut ws.edyn);
            std::mem::swap(&mut ws.rg, &mut ws.srg);
            std::mem::swap(&mut ws.rc, &mut ws.src);
            let add = |d: &mut [f64], s: &[f64]| d.iter_mut().zip(s).for_each(|(a, b)| *a += b);
            add(&mut ws.dx, &ws.sdx);
            add(&mut ws.du, &ws.sdu);
            add(&mut ws.dsg, &ws.sdsg);
            add(&mut ws.dpi, &ws.sdpi);
            add(&mut ws.dt, &ws.sdt);
            add(&mut ws.dlam, &ws.sdlam);
        }
    }

    /// The direction for the current `rc`, without refinement; returns the largest step
    /// in $[0, 1 / 0.995]$ keeping $t$ and $\lambda$ non-negative.
    fn plain_direction(&mut self) -> f64 {
        self.direction();
        // The forward pass bounded the step stage by stage.
        self.stages
            .iter()
            .fold(STEP_BOUND, |a, w| a.min(w.max_step))
    }

    /// The direction for the current `rc`, with `check`, refined while its linear residual is
    /// above `tol` (at most [`REFINE_STEPS`] times). Returns the largest step in
    /// $[0, 1 / 0.995]$ keeping $t$ and $\lambda$ non-negative ([`Workspace::max_step`]) and
    /// whether it refined.
    fn refined_direction(&mut self, ocp: &OcpQp, tol: f64, mu: f64, check: bool) -> (f64, bool) {
        let unrefined = self.plain_direction();
        // Far from the solution the barrier weights are moderate and the step's own error is
        // far below the residuals it reduces: refine only once μ is small.
        let mut refined = false;
        if check && mu <= REFINE_BELOW_MU {
            for _ in 0..REFINE_STEPS {
                if self.linear_residual(ocp) <= tol {
                    break;
                }
                self.refine();
                refined = true;
            }
        }
        // A refined direction is no longer the one the forward pass bounded.
        let a = if refined { self.max_step() } else { unrefined };
        (a, refined)
    }

    /// Largest step in $[0, 1 / 0.995]$ (`STEP_BOUND`) keeping $t$ and $\lambda$ non-negative.
    fn max_step(&self) -> f64 {
        let mut a = STEP_BOUND;
        for ws in &self.stages {
            for i in 0..ws.rows.len() {
                if ws.dt[i] < 0.0 {
                    a = a.min(-ws.t[i] / ws.dt[i]);
                }
                if ws.dlam[i] < 0.0 {
                    a = a.min(-ws.lam[i] / ws.dlam[i]);
                }
            }
        }
        a
    }

    /// $\mu$ after a step of length `a`.
    fn mu_after(&self, a: f64) -> f64 {
        if self.nrows == 0 {
            return 0.0;
        }
        let mut s = 0.0;
        for ws in &self.stages {
            let dir = ws.dt.iter().zip(&ws.dlam);
            for ((&t, &lam), (&dt, &dlam)) in ws.t.iter().zip(&ws.lam).zip(dir) {
                s += (t + a * dt) * (lam + a * dlam);
            }
        }
        s / self.nrows as f64
    }

    /// Takes the step of length `a`; returns whether the new iterate is finite. (Each entry's
    /// `is_finite` is or-ed into one flag in the same pass: an integer or, where a running sum
    /// of $0 \cdot v$, as `ocp::all_finite` does, chains a floating-point add per entry through
    /// the whole iterate.)
    fn take_step(&mut self, a: f64) -> bool {
        let mut not_finite = false;
        let mut step = |v: &mut [f64], d: &[f64]| {
            for (v, d) in v.iter_mut().zip(d) {
                *v += a * d;
                not_finite |= !v.is_finite();
            }
        };
        for ws in &mut self.stages {
            step(&mut ws.x, &ws.dx);
            step(&mut ws.u, &ws.du);
            step(&mut ws.sg, &ws.dsg);
            step(&mut ws.pi, &ws.dpi);
            step(&mut ws.t, &ws.dt);
            step(&mut ws.lam, &ws.dlam);
        }
        !not_finite
    }

    /// Is the dual direction $(\Delta\pi, \Delta\lambda)$ a certificate of primal
    /// infeasibility: $E^T\Delta\pi - G^T\Delta\lambda \approx 0$, $\Delta\lambda \ge 0$,
    /// $h^T\Delta\lambda + e^T\Delta\pi > 0$ (see the module docs)?
    fn primal_infeasible(&mut self, ocp: &OcpQp) -> bool {
        let mut nrm = 0.0_f64;
        for ws in &self.stages {
            nrm = nrm.max(norm_inf(&ws.dlam)).max(norm_inf(&ws.dpi));
        }
        if !(nrm > 0.0 && nrm.is_finite()) {
            return false;
        }
        let n = self.stages.len();
        let (mut gap, mut res) = (0.0, 0.0_f64);
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let st = &ocp.stages[k];
            for i in 0..ws.rows.len() {
                if ws.dlam[i] < -INF_TOL * nrm {
                    return false;
                }
                gap += ws.h[i] * ws.dlam[i];
                ws.rc[i] = -ws.dlam[i];
            }
            // Reuse gx/gu/gs as scratch for E^T Δπ − G^T Δλ.
            ws.gx.iter_mut().for_each(|v| *v = 0.0);
            ws.gu.iter_mut().for_each(|v| *v = 0.0);
            ws.gs.iter_mut().for_each(|v| *v = 0.0);
            if k > 0 {
                for i in 0..ws.nx {
                    ws.gx[i] -= ws.dpi[i];
                }
            }
            if let Some(nw) = next.first() {
                gemv_t_add(&st.a, ws.nx1, ws.nx, &nw.dpi, &mut ws.gx);
                gemv_t_add(&st.b, ws.nx1, ws.nu, &nw.dpi, &mut ws.gu);
                for i in 0..ws.nx1 {
                    gap += st.b_vec[i] * nw.dpi[i];
                }
            }
            scatter_rows(
                &ws.blk, &ws.rows, ws.seg, &ws.rc, &mut ws.gx, &mut ws.gu, &mut ws.gs, &mut ws.cg,
                &mut ws.cs,
            );
            res = res
                .max(norm_inf(&ws.gx))
                .max(norm_inf(&ws.gu))
                .max(norm_inf(&ws.gs));
        }
        res <= INF_TOL * nrm && gap > INF_TOL * nrm
    }

    /// Is the primal direction $\Delta z$ an unbounded ray: $H\Delta z \approx 0$,
    /// $E\Delta z \approx 0$, $G\Delta z \ge 0$, $f^T\Delta z < 0$?
    fn dual_infeasible(&mut self, ocp: &OcpQp) -> bool {
        let mut nrm = 0.0_f64;
        for ws in &self.stages {
            nrm = nrm
                .max(norm_inf(&ws.dx))
                .max(norm_inf(&ws.du))
                .max(norm_inf(&ws.dsg));
        }
        if !(nrm > 0.0 && nrm.is_finite()) {
            return false;
        }
        let tol = INF_TOL * nrm;
        let n = self.stages.len();
        let mut slope = 0.0;
        for k in 0..n {
            let (cur, next) = self.stages.split_at_mut(k + 1);
            let ws = &mut cur[k];
            let st = &ocp.stages[k];
            let (nx, nu) = (ws.nx, ws.nu);
            // H Δz per stage, into gx/gu/gs.
            ws.gx.iter_mut().for_each(|v| *v = 0.0);
            ws.gu.iter_mut().for_each(|v| *v = 0.0);
            gemv_add(&st.q_mat, nx, nx, &ws.dx, &mut ws.gx);
            gemv_t_add(&st.s_mat, nu, nx, &ws.du, &mut ws.gx);
            gemv_add(&st.r_mat, nu, nu, &ws.du, &mut ws.gu);
            gemv_add(&st.s_mat, nu, nx, &ws.dx, &mut ws.gu);
            for j in 0..ws.ns {
                ws.gs[j] = st.z_quad[j] * ws.dsg[j];
            }
            if norm_inf(&ws.gx).max(norm_inf(&ws.gu)).max(norm_inf(&ws.gs)) > tol {
                return false;
            }
            for i in 0..nx {
                slope += st.q_vec[i] * ws.dx[i];
            }
            for i in 0..nu {
                slope += st.r_vec[i] * ws.du[i];
            }
            for j in 0..ws.ns {
                slope += st.z_lin[j] * ws.dsg[j];
            }
            if let Some(nw) = next.first() {
                ws.v.copy_from_slice(&nw.dx);
                ws.v.iter_mut().for_each(|v| *v = -*v);
                gemv_add(&st.a, ws.nx1, nx, &ws.dx, &mut ws.v);
                gemv_add(&st.b, ws.nx1, nu, &ws.du, &mut ws.v);
                if norm_inf(&ws.v) > tol {
                    return false;
                }
            }
            general_values(&ws.blk, &ws.dx, &ws.du, &mut ws.gval, &mut ws.sval);
            for r in &ws.rows {
                if row_value(r, &ws.dx, &ws.du, &ws.gval, &ws.sval, &ws.dsg) < -tol {
                    return false;
                }
            }
        }
        slope < -tol
    }

    /// The objective at the iterate: [`OcpQp::objective`] of the written solution (up to
    /// rounding), over the nonzeros of the cost blocks.
    fn objective(&self, ocp: &OcpQp) -> f64 {
        // Per stage, one partial sum per kind of term, added into the total once, so that
        // the MPC's 1,200 terms are not one chain of dependent adds. The terms are those of a
        // single running sum; the order of the additions differs, and so the objective moves
        // by rounding (up to 2e-13 relative where its terms cancel, in a review's 3,040 solves).
        let mut f = 0.0;
        for (ws, st) in self.stages.iter().zip(&ocp.stages) {
            let (x, u, blk) = (&ws.x, &ws.u, &ws.blk);
            let (mut quad_x, mut cross, mut quad_u, mut lin) = (0.0, 0.0, 0.0, 0.0);
            for e in blk.q.entries() {
                quad_x += e.val * x[e.i()] * x[e.j()];
            }
            for e in blk.s.entries() {
                cross += e.val * u[e.i()] * x[e.j()];
            }
            for e in blk.r.entries() {
                quad_u += e.val * u[e.i()] * u[e.j()];
            }
            for (q, xi) in st.q_vec.iter().zip(x) {
                lin += q * xi;
            }
            for (r, ui) in st.r_vec.iter().zip(u) {
                lin += r * ui;
            }
            for j in 0..ws.ns {
                lin += st.z_lin[j] * ws.sg[j] + 0.5 * st.z_quad[j] * ws.sg[j] * ws.sg[j];
            }
            f += 0.5 * (quad_x + quad_u) + cross + lin;
        }
        f
    }

    /// Writes the primal solution (sparse-form layout) into `x`.
    fn write_primal(&self, x: &mut [f64]) {
        let mut at = 0;
        for ws in &self.stages {
            let to = &mut x[at..at + ws.nx + ws.nu + ws.ns];
            with_dims!(
                self.generic,
                (ws.nx, ws.nu, ws.nx1),
                write_stage_primal(ws, to)
            );
            at += ws.nx + ws.nu + ws.ns;
        }
    }

    /// The multipliers in the sparse form's row layout (`row_offsets`: each stage's first
    /// row), OSQP's sign convention, into `y`.
    fn write_duals(&self, y: &mut [f64], row_offsets: &[usize]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for (k, ws) in self.stages.iter().enumerate() {
            // Dynamics rows x_{k+1} − A x − B u = b carry y = −π_{k+1}.
            if let Some(nw) = self.stages.get(k + 1) {
                let r0 = row_offsets[k];
                for i in 0..ws.nx1 {
                    y[r0 + i] = -nw.pi[i];
                }
            }
            for ((r, &l), &csc_row) in ws.rows.iter().zip(&ws.lam).zip(&ws.csc_rows) {
                // OSQP's convention P z + q + A^T y = 0: the sparse row's coefficient on the
                // row function is +1 except on σ-only / lower-soft rows, see to_qp_problem.
                let yi = match r.kind {
                    Kind::X | Kind::U | Kind::G => -r.sign * l,
                    Kind::Soft if r.sign < 0.0 => l,
                    Kind::Soft | Kind::Slack => -l,
                };
                y[csc_row] += yi;
            }
        }
    }
}

/// A solve set up by [`QpBackend::prepare_ocp`] up to what the measured initial state
/// changes (see the module docs, "Real-time iteration").
#[derive(Debug, Clone, Copy)]
struct Prepared {
    /// The workspace holds the factorisation at the starting point.
    factorised: bool,
    /// The residual norms at the starting point (with the predicted $b_0$).
    norms: ResidualNorms,
    /// The tolerance scales (without stage 0's `b_vec`, which the prepared solve adds).
    scales: Scales,
    /// The preparation's start took the last solve's duals: undoing it (a refused `b_vec`, an
    /// unused preparation) puts the warm start back as it was used, so that the next solve
    /// starts as it would have.
    dual_warm: bool,
    /// The preparation's set-up rolled out the last state of a shifted warm start (see
    /// [`QpBackend::shift_warm_start`]): undoing it asks for that again, through the dynamics
    /// of whichever problem is solved next.
    rolled_out: bool,
}

/// How [`RiccatiBackend::set_up`] started a solve.
#[derive(Debug, Clone, Copy)]
struct Start {
    /// The cold start's Newton solve failed.
    cold_failed: bool,
    /// The start took the last solve's duals (a warm start into an unchanged workspace).
    dual_warm: bool,
    /// The last stage's state of the guess was rolled out (after a shift).
    rolled_out: bool,
    /// The residual norms at the start, when [`Workspace::initialise`] computed them (from a
    /// guess; a cold start moves the point after it).
    norms: Option<ResidualNorms>,
    scales: Scales,
}

/// Where [`RiccatiBackend::iterate`]'s first residuals come from.
#[derive(Debug, Clone, Copy)]
enum FirstResiduals {
    /// Computed at the iterate.
    Compute,
    /// Already computed at the iterate (by the set-up).
    Ready(ResidualNorms),
    /// Computed at the iterate by a preparation, before stage 0's `b_vec` was set: only that
    /// stage's dynamics residual is redone.
    NewB0(ResidualNorms),
}

/// The centring target of an iteration's first direction at complementarity `mu`: near the
/// solution ($\mu_{\min} < \mu \le \varepsilon_{abs}$) $\mu_{\min}$, for a plain Newton step
/// without predictor (see the module docs, "Centring target and step"); otherwise `None`, and
/// the first direction is the predictor's (target 0).
fn plain_newton_target(mu: f64, eps_abs: f64) -> Option<f64> {
    let mu_min = TARGET_FLOOR * eps_abs;
    (mu <= eps_abs && mu > mu_min).then_some(mu_min)
}

/// The fraction of the step to the boundary taken at complementarity `mu`: [`STEP_FRACTION`],
/// and near the solution ($\mu \le \varepsilon_{abs}$) $1 - \mu$, as Ipopt's
/// $\tau = \max(\tau_{\min}, 1 - \mu)$, but at most [`MAX_STEP_FRACTION`] (see the module
/// docs, "Centring target and step").
fn step_fraction(mu: f64, eps_abs: f64) -> f64 {
    if mu <= eps_abs {
        (1.0 - mu).clamp(STEP_FRACTION, MAX_STEP_FRACTION)
    } else {
        STEP_FRACTION
    }
}

/// The Riccati interior-point backend. See the [module docs](self).
#[derive(Debug)]
pub struct RiccatiBackend {
    settings: QpSettings,
    ws: Option<Workspace>,
    row_offsets: Vec<usize>,
    stats: QpStats,
    /// Primal start for the next solve (sparse-form layout), when set.
    guess: Vec<f64>,
    has_guess: bool,
    /// The workspace holds the duals of the solve `guess` came from.
    dual_warm: bool,
    /// [`QpBackend::shift_warm_start`] moved the warm start: the last stage's state is still
    /// to be rolled out through the next problem's dynamics (in its set-up).
    roll_out_last: bool,
    /// The last stage's state of `guess` before the set-up's roll-out, put back when the
    /// solve is refused after it.
    rolled_out_from: Vec<f64>,
    /// What [`QpBackend::prepare_ocp`] left for the next [`QpBackend::solve_ocp_prepared`]
    /// (`None` when nothing was prepared, or since overwritten).
    prepared: Option<Prepared>,
    /// Solutions carry no duals and no objective ([`QpBackend::set_primal_only`]).
    primal_only: bool,
    /// Run the stage kernels with run-time dimensions only (see [`crate::dims`]): for the
    /// tests comparing them with the fixed-dimension ones.
    #[cfg(test)]
    force_generic_kernels: bool,
}

impl RiccatiBackend {
    /// A backend with the given settings; nothing is allocated until the first solve.
    ///
    /// # Errors
    /// [`QpError::Data`] when the settings are out of range (see [`QpSettings::validate`]).
    pub fn new(settings: QpSettings) -> Result<Self, QpError> {
        settings.validate()?;
        Ok(Self {
            settings,
            ws: None,
            row_offsets: Vec::new(),
            stats: QpStats::default(),
            guess: Vec::new(),
            has_guess: false,
            dual_warm: false,
            roll_out_last: false,
            rolled_out_from: Vec::new(),
            prepared: None,
            primal_only: false,
            #[cfg(test)]
            force_generic_kernels: false,
        })
    }

    /// Starts the next solve's primal iterate at `z` (sparse-form layout, length
    /// [`OcpQp::nvar`]); see the module docs on what warm start means here. A guess of the
    /// wrong length is ignored at the solve (cold start).
    pub fn set_initial_guess(&mut self, z: &[f64]) {
        // The guess replaces the warm start a preparation took (nothing to put back), and a
        // shifted one (nothing to roll out).
        self.prepared = None;
        self.roll_out_last = false;
        self.guess.clear();
        self.guess.extend_from_slice(z);
        self.has_guess = true;
        self.dual_warm = false;
    }

    /// Everything before the first residuals of a solve: the workspace (rebuilt when the
    /// shape changed), the blocks and bounds loaded, the starting point (warm, guessed or
    /// cold). Returns how the start went (see [`Start`]).
    ///
    /// # Errors
    /// Before anything of the warm start is touched: [`QpError::Dimension`] for a stage too
    /// large for the workspace's 32-bit indices (see [`fits_32_bit_indices`]); and, when the
    /// workspace is rebuilt and `finiteness_checked` is false, [`OcpQp::validate`]'s errors.
    fn set_up(&mut self, ocp: &OcpQp, finiteness_checked: bool) -> Result<Start, QpError> {
        // The bounds ($h$) are loaded here: by the check that the workspace fits, or with
        // the new workspace.
        let rebuild = !self.ws.as_mut().is_some_and(|w| w.fits_loading_bounds(ocp));
        if rebuild {
            // A new workspace replaces the old one and its duals: only for a problem known
            // to be valid.
            if !finiteness_checked {
                ocp.validate()?;
            }
            fits_32_bit_indices(ocp)?;
            self.ws = Some(Workspace::new(ocp));
            let most_states = ocp.stages.iter().map(|st| st.nx).max().unwrap_or(0);
            self.rolled_out_from.reserve(most_states);
            self.row_offsets.clear();
            self.row_offsets
                .extend((0..ocp.len()).map(|k| ocp.row_offset(k)));
            self.stats.rebuilds += 1;
        } else {
            self.stats.updates += 1;
        }
        #[cfg(test)]
        if let Some(ws) = self.ws.as_mut() {
            ws.generic = self.force_generic_kernels;
        }
        let n = ocp.nvar();
        let ws = self.ws.as_mut().expect("workspace set up above");
        let rolled_out =
            std::mem::take(&mut self.roll_out_last) && self.has_guess && self.guess.len() == n;
        if rolled_out {
            // Kept for a refusal after the start (see `refuse_after_set_up`). Its capacity is
            // the largest stage's state, reserved with the workspace: no allocation.
            let last = ocp.len() - 1;
            let at = ocp.var_offsets(last).x;
            self.rolled_out_from.clear();
            self.rolled_out_from
                .extend_from_slice(&self.guess[at..at + ocp.stages[last].nx]);
            roll_out_last_state(&mut self.guess, ocp);
        }
        let guess = (self.has_guess && self.guess.len() == n).then_some(&self.guess[..]);
        let dual_floor = (guess.is_some() && self.dual_warm && !rebuild).then_some(WARM_FLOOR);
        self.dual_warm = false;
        let (norms, scales) = ws.initialise(ocp, guess, dual_floor);
        let cold_failed = guess.is_none() && ws.cold_start(ocp).is_err();
        self.has_guess = false;
        Ok(Start {
            cold_failed,
            dual_warm: dual_floor.is_some(),
            rolled_out,
            norms,
            scales,
        })
    }

    /// Puts the warm start back as it was before a set-up whose problem turned out invalid
    /// (a non-finite entry, found from the residuals at the start; see the module docs,
    /// "Validation"), so that the refusal leaves the next solve as [`OcpQp::validate`]'s
    /// refusal before any set-up would: the guess (with the last state it had before the
    /// roll-out), the duals' warmth and the pending roll-out. The workspace itself is reloaded
    /// by every set-up. Its multipliers (`lam_warm`) were not touched; its costates were
    /// zeroed by a start without the duals' warmth, and only such a start reads them, after a
    /// completed solve has set them again.
    fn refuse_after_set_up(&mut self, ocp: &OcpQp, set: &Start, dual_warm: bool) {
        self.has_guess = true;
        self.dual_warm = dual_warm;
        if set.rolled_out {
            let last = ocp.len() - 1;
            let at = ocp.var_offsets(last).x;
            self.guess[at..at + self.rolled_out_from.len()].copy_from_slice(&self.rolled_out_from);
            self.roll_out_last = true;
        }
        self.stats.updates -= 1;
    }

    /// Drops an unused preparation and puts back the warm start it took: the workspace still
    /// holds that start's point and the last solve's multipliers (`lam_warm`, which the
    /// preparation floored into `lam` against its own rows; the next start floors them against
    /// its own), and a roll-out of the last state the preparation did is asked for again, so
    /// that the next solve of the prepared shape starts as it would have without it. (A
    /// preparation of another shape replaced the workspace, as a solve of that shape would
    /// have: the old shape's duals are gone either way.)
    fn undo_preparation(&mut self) {
        if let Some(prep) = self.prepared.take() {
            self.has_guess = true;
            self.dual_warm = prep.dual_warm;
            self.roll_out_last |= prep.rolled_out;
        }
    }

    /// Does the next solve start from a guess (warm or primal)? Such a start does not depend
    /// on stage 0's `b_vec` (see the module docs, "Real-time iteration"); a cold start does.
    fn starts_from_guess(&self, ocp: &OcpQp) -> bool {
        self.has_guess && self.guess.len() == ocp.nvar()
    }

    /// The interior-point iterations from the set-up point into `out`, and the warm start of
    /// the next solve. `factorised`: the workspace already holds the factorisation at the
    /// starting point (from [`QpBackend::prepare_ocp`]; the first iteration then skips it).
    // The arguments are the solve's state as `solve_ocp_into` and `solve_ocp_prepared` set it up.
    #[allow(clippy::too_many_arguments)]
    fn iterate(
        &mut self,
        ocp: &OcpQp,
        out: &mut QpSolution,
        start: Instant,
        cold_failed: bool,
        mut factorised: bool,
        mut first: FirstResiduals,
        scales: Scales,
    ) {
        let (n, m) = (ocp.nvar(), ocp.nrow());
        out.x.resize(n, 0.0);
        out.y.resize(if self.primal_only { 0 } else { m }, 0.0);
        let ws = self.ws.as_mut().expect("workspace set up before iterating");
        let s = &self.settings;
        let tol_p = s.eps_abs + s.eps_rel * scales.primal();
        let tol_d = s.eps_abs + s.eps_rel * scales.dual;

        let mut status = QpStatus::MaxIterations;
        let mut iterations = 0;
        let mut refine_predictor = false;
        let tol_lin = 0.1 * tol_p.min(tol_d);
        // Directions are checked for accuracy (and refined) only once a step fell short of
        // its Newton prediction (see the module docs, "Iterative refinement").
        let mut check_directions = false;
        let mut last_step: Option<(f64, f64)> = None;
        loop {
            if cold_failed {
                break;
            }
            // Only the first iteration's residuals can come from elsewhere.
            let (rp, rd, cmax, mu) = match std::mem::replace(&mut first, FirstResiduals::Compute) {
                FirstResiduals::Ready(norms) => ws.summary(&norms),
                FirstResiduals::NewB0(norms) => ws.residuals_with_new_b0(ocp, norms),
                FirstResiduals::Compute => ws.residuals(ocp),
            };
            if !(rp.is_finite() && rd.is_finite() && mu.is_finite()) {
                status = QpStatus::NumericalError;
                break;
            }
            if let Some((a, rd_before)) = last_step.take() {
                // r_d is linear in the step: a step of length a leaves (1 − a) r_d + a e_d,
                // e_d the direction's own dual residual. More than the bound below means
                // ‖e_d‖ > tol_lin: an inaccurate direction.
                check_directions |= rd > (1.0 - a) * rd_before + a * tol_lin;
            }
            // Complementarity in absolute terms: an active row's slack is then at most
            // eps_abs / λ_i, which is what bounds the solution's error. (Relative to the
            // objective, as a duality-gap test would be, it is loose for the MPC, whose
            // objective is dominated by a large linear progress reward.)
            let close = rp <= REDUCED * tol_p && rd <= REDUCED * tol_d;
            let tol_c = s.eps_abs;
            if rp <= tol_p && rd <= tol_d && cmax <= tol_c {
                status = QpStatus::Solved;
                break;
            }
            let almost = close && cmax <= REDUCED * tol_c;
            if iterations >= s.max_iter {
                if almost {
                    status = QpStatus::AlmostSolved;
                }
                break;
            }
            if let Some(limit) = s.time_limit
                && start.elapsed().as_secs_f64() > limit
            {
                status = QpStatus::TimeLimit;
                break;
            }
            iterations += 1;
            // Near the solution (μ ≤ eps_abs) the target is μ_min whatever the predictor says
            // (σ μ is far below it): a plain Newton step towards it, without the predictor's
            // second-order term (see the module docs, "Centring target and step"). Otherwise
            // the first direction is the predictor's, r_c = t ∘ λ. Set before the
            // factorisation, which does that direction's backward pass on its way (a prepared
            // one did it above stage 0 for the same r_c).
            let plain_target = plain_newton_target(mu, s.eps_abs);
            ws.set_complementarity_rhs(plain_target.unwrap_or(0.0));
            // Near the solution the barrier weights reach 1e15 and the recursion can lose
            // definiteness to rounding: the current iterate is then as good as it gets.
            if !std::mem::take(&mut factorised) && ws.factorise(ocp, 0).is_err() {
                status = if almost {
                    QpStatus::AlmostSolved
                } else {
                    QpStatus::NumericalError
                };
                break;
            }
            let mu_min = TARGET_FLOOR * s.eps_abs;
            let sigma;
            if let Some(target) = plain_target {
                sigma = target / mu;
            } else {
                // The predictor only sets σ and the corrector's second-order term; its accuracy
                // is checked (and refined) only once a corrector of this solve needed
                // refinement. On the MPC's closed loop none ever did, and the check cost 7 % of
                // the step; on problems solved to 1e-9 the refined predictor saves iterations.
                let a_aff = if refine_predictor {
                    ws.refined_direction(ocp, tol_lin, mu, check_directions).0
                } else {
                    ws.plain_direction()
                };
                let mu_aff = ws.mu_after(a_aff.min(1.0));
                sigma = if mu > 0.0 {
                    (mu_aff / mu).clamp(0.0, 1.0).powi(3)
                } else {
                    0.0
                };
                // Corrector: r_c = t ∘ λ + Δt^a ∘ Δλ^a − τ with the centring target
                // τ = max(σ μ, μ_min) while μ is above μ_min = TARGET_FLOOR · eps_abs (see the
                // module docs, "Centring target and step").
                let target = if mu > mu_min {
                    (sigma * mu).max(mu_min)
                } else {
                    sigma * mu
                };
                for w in &mut ws.stages {
                    // (Δt, Δλ) still hold the predictor's direction.
                    let aff = w.dt.iter().zip(&w.dlam);
                    for (((rc, &t), &lam), (&dt, &dlam)) in
                        w.rc.iter_mut().zip(&w.t).zip(&w.lam).zip(aff)
                    {
                        *rc = t * lam + dt * dlam - target;
                    }
                }
            }
            let (a_max, refined) = ws.refined_direction(ocp, tol_lin, mu, check_directions);
            refine_predictor |= refined;
            let fraction = step_fraction(mu, s.eps_abs);
            let mut a = (fraction * a_max).min(1.0);
            // Safeguard: Mehrotra's second-order term can point the step where complementarity
            // grows (seen from poor starting points: μ cycling by a factor of 10). Then take the
            // plain centred Newton step instead (σ below 1, so that it lowers μ to first order).
            if ws.mu_after(a) > mu {
                let sigma = sigma.clamp(0.5, 0.9);
                ws.set_complementarity_rhs(sigma * mu);
                let (a_max, refined) = ws.refined_direction(ocp, tol_lin, mu, check_directions);
                refine_predictor |= refined;
                a = (fraction * a_max).min(1.0);
                // The centred step still raises μ when its second-order term Δt∘Δλ outweighs
                // the first-order decrease (−(1 − σ)μ per unit step). Once the residuals are
                // below μ, μ is all that is left to reduce: shorten the step until it falls.
                // Without this a badly centred iterate can cycle, μ bouncing by a factor of 3
                // with the residuals at 1e-11 (random_ocp seed 6187464696536515630, 2 stages:
                // MaxIterations). With large residuals a rise of μ is fine (the residuals fall),
                // and backtracking there costs the MPC's cold start 3 more iterations.
                while rp.max(rd) <= mu && a > MIN_STEP && ws.mu_after(a) > mu {
                    a *= 0.5;
                }
            }
            // Certificates are read off the direction before it is scaled into the iterate.
            // Only on a short step: on an infeasible or unbounded problem the steps shrink
            // (the iterates run off along the certificate), and on a converging one the
            // checks would cost two residual evaluations per iteration for nothing.
            if iterations > 2 && a < 0.5 {
                if ws.dual_infeasible(ocp) {
                    status = QpStatus::DualInfeasible;
                    break;
                }
                if ws.primal_infeasible(ocp) {
                    status = QpStatus::PrimalInfeasible;
                    break;
                }
            }
            last_step = Some((a, rd));
            if !ws.take_step(a) {
                status = QpStatus::NumericalError;
                break;
            }
        }
        // A backward pass that no direction used (a prepared one, with a start that was
        // already the solution) belongs to this solve only.
        ws.backward_done_from = ws.stages.len();
        if cold_failed {
            status = QpStatus::NumericalError;
        }
        out.status = status;
        out.iterations = iterations;
        match status {
            QpStatus::PrimalInfeasible | QpStatus::DualInfeasible => {
                out.x.iter_mut().for_each(|v| *v = f64::NAN);
                out.y.iter_mut().for_each(|v| *v = f64::NAN);
                out.objective = if status == QpStatus::PrimalInfeasible {
                    f64::INFINITY
                } else {
                    f64::NEG_INFINITY
                };
            }
            _ => {
                ws.write_primal(&mut out.x);
                out.objective = if self.primal_only {
                    f64::NAN
                } else {
                    ws.write_duals(&mut out.y, &self.row_offsets);
                    ws.objective(ocp)
                };
            }
        }
        if self.settings.warm_start && status.is_usable() {
            self.guess.clear();
            self.guess.extend_from_slice(&out.x);
            self.has_guess = true;
            self.dual_warm = true;
            for w in &mut ws.stages {
                w.lam_warm.copy_from_slice(&w.lam);
            }
        }
    }
}

impl QpBackend for RiccatiBackend {
    fn name(&self) -> &'static str {
        "riccati"
    }

    /// Refuses: see the module docs ("Sparse input").
    fn solve(&mut self, _problem: &QpProblem) -> Result<QpSolution, QpError> {
        Err(QpError::Unsupported {
            backend: "riccati",
            what: "a generic sparse QpProblem (give it the OcpQp through solve_ocp)",
        })
    }

    fn solve_ocp(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        let mut out = QpSolution::unsolved();
        self.solve_ocp_into(ocp, &mut out)?;
        Ok(out)
    }

    /// Solves `ocp` into `out`, reusing `out`'s buffers: after the first solve of a shape,
    /// this allocates nothing (when `out` already has the right lengths; tested).
    ///
    /// # Errors
    /// [`QpError::Dimension`]/[`QpError::Data`] from [`OcpQp::validate`] (`out` untouched).
    /// A solve that runs returns `Ok` and sets `out.status`.
    fn solve_ocp_into(&mut self, ocp: &OcpQp, out: &mut QpSolution) -> Result<(), QpError> {
        self.undo_preparation();
        // From a warm start or guess the finiteness of the entries is read off the residuals
        // at the start (see the module docs, "Validation").
        let deferred = self.starts_from_guess(ocp) && self.ws.is_some();
        if deferred {
            ocp.validate_except_finiteness()?;
        } else {
            ocp.validate()?;
        }
        let start = Instant::now();
        let dual_warm = self.dual_warm;
        let set = self.set_up(ocp, !deferred)?;
        debug_assert!(
            !deferred || !set.norms.is_some_and(|n| n.finite_at_start()) || ocp.validate().is_ok(),
            "the finiteness probe missed a non-finite entry"
        );
        if deferred
            && !set.norms.is_none_or(|n| n.finite_at_start())
            && let Err(e) = ocp.validate()
        {
            self.refuse_after_set_up(ocp, &set, dual_warm);
            return Err(e);
        }
        let first = set
            .norms
            .map_or(FirstResiduals::Compute, FirstResiduals::Ready);
        self.iterate(ocp, out, start, set.cold_failed, false, first, set.scales);
        Ok(())
    }

    fn stats(&self) -> QpStats {
        self.stats
    }

    fn capabilities(&self) -> QpCapabilities {
        QpCapabilities {
            warm_start: false,
            reset_warm_start: true,
            stage_structured: true,
            sparse: false,
            time_shift: true,
            // See the module docs, "Warm start": a solve whose start meets the tolerances
            // returns it; from that solution the next start is the same point, multipliers and
            // slacks (the floors are idempotent).
            fixed_point_repeats: self.settings.warm_start,
        }
    }

    /// Sets up the next solve as far as it does not depend on stage 0's `b_vec` (see the
    /// module docs, "Real-time iteration"): validates `ocp`, loads it, starts from the warm
    /// start and factorises there. Without a warm start (or guess) there is nothing to set up
    /// ahead: the cold start's Newton solve reads the dynamics residual, so
    /// [`QpBackend::solve_ocp_prepared`] then solves in full.
    fn prepare_ocp(&mut self, ocp: &OcpQp) -> Result<(), QpError> {
        self.undo_preparation();
        ocp.validate()?;
        if !self.starts_from_guess(ocp) {
            return Ok(());
        }
        // With a guess the start cannot fail: only the cold start factorises.
        let rolled_out = self.roll_out_last;
        let set = self.set_up(ocp, true)?;
        debug_assert!(!set.cold_failed);
        let ws = self.ws.as_mut().expect("workspace set up above");
        // A start from a guess comes with its residuals.
        let norms = match set.norms {
            Some(norms) => norms,
            None => ws.residual_norms(ocp),
        };
        // The first direction's backward pass above stage 0 reads neither stage 0's `b_vec`
        // nor anything the measurement changes: done with the factorisation, for the `rc`
        // the solve's first iteration sets (see the module docs, "Real-time iteration"). A
        // failed factorisation is repeated by the solve (which then reports it as a full
        // solve would): only a successful one is kept.
        let (_, _, _, mu) = ws.summary(&norms);
        ws.set_complementarity_rhs(plain_newton_target(mu, self.settings.eps_abs).unwrap_or(0.0));
        let factorised = ws.factorise(ocp, 1).is_ok();
        self.prepared = Some(Prepared {
            factorised,
            norms,
            scales: set.scales,
            dual_warm: set.dual_warm,
            rolled_out,
        });
        Ok(())
    }

    /// Solves `ocp`, the problem of the last [`QpBackend::prepare_ocp`] with at most stage 0's
    /// `b_vec` changed, from the prepared set-up: only the shape and that `b_vec` are checked
    /// (a mis-sized `b_vec` is another shape, solved in full, which refuses it) and read. The
    /// result is the full solve's, bit for bit (tested). Without a preparation (none, a cold
    /// start, or since overwritten), or when `ocp`'s shape is not the prepared one, it is
    /// [`QpBackend::solve_ocp`]. A time limit counts from this call.
    fn solve_ocp_prepared(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        let mut out = QpSolution::unsolved();
        self.solve_ocp_prepared_into(ocp, &mut out)?;
        Ok(out)
    }

    /// [`QpBackend::solve_ocp_prepared`] into `out`, reusing its buffers as
    /// [`QpBackend::solve_ocp_into`] does (`out` untouched on an error).
    fn solve_ocp_prepared_into(
        &mut self,
        ocp: &OcpQp,
        out: &mut QpSolution,
    ) -> Result<(), QpError> {
        let Some(prep) = self.prepared else {
            return self.solve_ocp_into(ocp, out);
        };
        if !self.ws.as_ref().is_some_and(|w| w.fits(ocp)) {
            // Not the prepared problem: solved in full (from the warm start put back).
            return self.solve_ocp_into(ocp, out);
        }
        // `fits` compared stage 0's `b_vec` length with the next stage's state too.
        let b0 = &ocp.stages[0].b_vec;
        if let Some(i) = b0.iter().position(|v| !v.is_finite()) {
            // The warm start stays the next start, as after a full solve's refusal.
            let err = QpError::Data(format!("stage 0: b_vec[{i}] = {} is not finite", b0[i]));
            self.undo_preparation();
            return Err(err);
        }
        self.prepared = None;
        let start = Instant::now();
        let scales = Scales {
            b0: norm_inf(b0),
            ..prep.scales
        };
        self.iterate(
            ocp,
            out,
            start,
            false,
            prep.factorised,
            FirstResiduals::NewB0(prep.norms),
            scales,
        );
        Ok(())
    }

    /// Moves the warm start one stage earlier (see the module docs, "Shifted warm start"):
    /// stage $k$'s state, input, slack, costate and row multipliers from stage $k + 1$ where
    /// the two stages have them alike; the last stage keeps its own, and its state is rolled
    /// out through the next problem's last dynamics when that problem is set up. An unused
    /// preparation is undone first (it started from the unshifted point).
    fn shift_warm_start(&mut self) {
        // An unused preparation started from the unshifted point: put that start back first.
        self.undo_preparation();
        let Some(ws) = self.ws.as_mut() else {
            return;
        };
        let n = ws.nvar();
        if !self.has_guess || self.guess.len() != n {
            return;
        }
        let mut at = 0;
        for k in 0..ws.stages.len().saturating_sub(1) {
            let (head, tail) = ws.stages.split_at_mut(k + 1);
            let (cur, next) = (&mut head[k], &tail[0]);
            let next_at = at + cur.nx + cur.nu + cur.ns;
            let g = &mut self.guess;
            if cur.nx == next.nx {
                g.copy_within(next_at..next_at + next.nx, at);
                cur.pi.copy_from_slice(&next.pi);
            }
            if cur.nu == next.nu {
                let from = next_at + next.nx;
                g.copy_within(from..from + next.nu, at + cur.nx);
            }
            if cur.ns == next.ns {
                let from = next_at + next.nx + next.nu;
                g.copy_within(from..from + next.ns, at + cur.nx + cur.nu);
            }
            // Rows are matched by what they bound (kind, index, side; `shift_from`): stage 0
            // has no state rows, the last stage no input rows.
            for (lam, &j) in cur.lam_warm.iter_mut().zip(&cur.shift_from) {
                if j != NO_ROW {
                    *lam = next.lam_warm[j as usize];
                }
            }
            at = next_at;
        }
        self.roll_out_last = true;
    }

    fn set_primal_only(&mut self, primal_only: bool) {
        self.primal_only = primal_only;
    }

    /// The last usable solve's primal point, then per stage its costates and multipliers
    /// (see the module docs, "Saved warm starts").
    fn save_warm_start(&self, out: &mut Vec<f64>) -> bool {
        out.clear();
        let Some(ws) = self.ws.as_ref() else {
            return false;
        };
        // A shift, a preparation or a guess since the solve: not that solve's warm start.
        if !(self.has_guess && self.dual_warm) || self.roll_out_last {
            return false;
        }
        // The shape's fingerprint first, as bits (`load_warm_start` compares the bits).
        out.push(f64::from_bits(ws.shape));
        out.extend_from_slice(&self.guess);
        for w in &ws.stages {
            out.extend_from_slice(&w.pi);
            out.extend_from_slice(&w.lam_warm);
        }
        true
    }

    fn load_warm_start(&mut self, from: &[f64]) -> bool {
        let Some(ws) = self.ws.as_mut() else {
            return false;
        };
        let n = ws.nvar();
        let duals: usize = ws
            .stages
            .iter()
            .map(|w| w.pi.len() + w.lam_warm.len())
            .sum();
        let Some((shape, from)) = from.split_first() else {
            return false;
        };
        if shape.to_bits() != ws.shape || from.len() != n + duals {
            return false;
        }
        // A preparation took the backend's own warm start, which this one replaces.
        self.prepared = None;
        self.roll_out_last = false;
        self.guess.clear();
        self.guess.extend_from_slice(&from[..n]);
        let mut at = n;
        for w in &mut ws.stages {
            let (np, nl) = (w.pi.len(), w.lam_warm.len());
            w.pi.copy_from_slice(&from[at..at + np]);
            w.lam_warm.copy_from_slice(&from[at + np..at + np + nl]);
            at += np + nl;
        }
        self.has_guess = true;
        self.dual_warm = true;
        true
    }

    fn reset_warm_start(&mut self) {
        self.prepared = None;
        self.roll_out_last = false;
        self.has_guess = false;
        self.dual_warm = false;
        self.guess.clear();
    }
}

#[cfg(test)]
#[path = "riccati_backend_tests.rs"]
mod tests;
