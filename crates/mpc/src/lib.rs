//! Tube MPCC path following with chance constraints (paper Sec. IV-C, IV-D, V-B).
//!
//! The controller follows a path with Model Predictive Contouring Control [Lam et al.]: the path
//! parameter $d$ is a state driven by a virtual progress-speed input, eq. (18) as
//! $d_{k+1} = d_k + dt\\,{}^d u_k$ (so the progress input's reference is the desired speed); the
//! cost (19) penalises lag, contouring and heading errors against the reference at $d$, speed and
//! turn-rate errors, the commands from their references and the input rates, with the paper's
//! weights ([`MpcWeights`]). The dynamics (31) use the learner's mean weights ([`RobotModel`])
//! and are linearised about the previous iterate; the problem is solved as a sequential QP
//! (`sqp_iterations` = 3 solves per control step, warm-started from the shifted previous plan).
//!
//! Uncertainty: the covariance of the state is propagated over the horizon under the tube's
//! ancillary feedback (32) by a [`fastslow_propagate::Propagator`]; the contouring constraint
//! $\lvert e^c\rvert \le e^{c,max}$ is tightened by $r^c\sqrt{\mathbf t^{\perp T}\Sigma\\,
//! \mathbf t^\perp}$ (24) on both sides, the input limits by $r\lvert K\rvert\sigma^e$ (26).
//! The contouring constraint has an exact-penalty slack, so the QP is always feasible.
//!
//! # Formulation choices (and where they differ from the paper)
//! | topic | choice | why |
//! |---|---|---|
//! | (18) | $d_{k+1} = d_k + dt\\,{}^d u_k$ | ${}^d u$ is a progress *speed*, so its reference is the desired speed |
//! | input rates | $u_k - u_{k-1}$ (not divided by $dt$), $u_{-1}$ = last applied command | the paper's weights 10/15/5 then act on per-step changes |
//! | command references | $v^{cmd,ref} = v^{ref}/\hat K_v$, $\omega^{cmd,ref} = v^{ref}\kappa/\hat K_\omega$ with the model's steady-state gain $\hat K = -w_0/w_1$ (clamped to $[0.2, 5]$) | the paper does not define them; this is the command that holds the reference in steady state under the learned model |
//! | speed reference | desired speed, capped at $0.9\\,\omega_{max}/\lvert\kappa\rvert$ (and optionally $\sqrt{a_{lat}/\lvert\kappa\rvert}$) | keeps the turn-rate reference $v^{ref}\kappa$ reachable |
//! | heading reference | path heading at $d$ on the branch nearest the predicted heading, linearised in $d$ with $d\varphi/dd = \sigma\kappa$ | no $2\pi$ jumps on multi-lap courses |
//! | cost (19) | squares of the errors linearised at the iterate (Gauss–Newton) | convex QP whose value and gradient match the true cost at the iterate (tested) |
//! | linearisation point | shifted previous inputs rolled out through (31) and (18) from the measured state, then each QP solution (full SQP steps, no line search) | a dynamically consistent first point even after a disturbance |
//! | contouring slack | one slack $\varsigma_k \ge 0$ per stage shared by both sides of (24), cost $10^4\varsigma + 50\varsigma^2$ | exact penalty: zero whenever the tightened constraint is feasible |
//! | input tightening (26) | $\lvert v^{cmd}\_k\rvert \le v_{max} - r^v\lvert K_v\rvert\sigma(e^v_k)$, same for $\omega^{cmd}$ with $\sigma(e^\theta_k)$, from the covariance of state $k$; relaxed only where it would make the rate-limited input chain infeasible | the inputs have no slack, so the QP must stay feasible |
//! | propagator | `fastslow_propagate` by name; default `ekf` keeps the state–weight cross-covariance (weights constant over the horizon); `ekf-no-cross` is the literal (22) | more faithful to one weight draw per horizon |
//! | progress $d_0$ | nearest point of the path, searched forward only in $[d_{prev}, d_{prev} + 5\\,\text{m}]$, never decreasing | a second lap of the circle never jumps back; lag error at stage 0 is ~0 |
//! | warm start | OSQP warm-starts from its last solution. Each step the QP is solved in translated variables $w = z - o$ with $o$ = (shifted previous plan) − (OSQP's last solution), so OSQP's warm start *is* the shifted plan (same $P$, $A$: still an in-place update; tested to give the same commands). SQP iterations 2–3 then start from the previous iterate. Clarabel has no warm start (no translation) | the backend trait cannot take a warm-start vector; this gets the shifted warm start anyway (first-iteration OSQP iterations 30 → 15) |
//! | input tightening relaxed | counted per step ([`ControlSummary::tightening_relaxed`]) and over the run ([`MpcStats::relaxed_steps`]), like the slack | the relaxation changes what (26) guarantees, so it must be visible |
//! | real-time iteration | `rti = true`: [`MpcController::prepare`] linearises and propagates about the shifted plan before the measurement, [`MpcController::feedback`] fixes the measured state in the stage-0 dynamics and solves one QP | acados' RTI; `step` = prepare + feedback |
//! | start of a run | [`MpcController::warm_up`] (optional, called by the driver before the first measurement) sets the solver up and makes the first plan | the first steps of a run were the tail of the step time |
//! | model per stage | [`HorizonModel`]: one [`RobotModel`] for the horizon (`&RobotModel`, the common case) or one per stage (`&[RobotModel]`): stage $k$ is rolled out, linearised and propagated with its own weights, covariance and noise, the weights one draw fully correlated along the horizon ($\mathbf w_k = \bar{\mathbf w}\_k + L_k\boldsymbol\xi$) | the paper's (1) indexes the weights by time step; a long-term model per stage built from the vertices the stage visits (all stages equal: the single model's plans, tested) |
//! | bad input | `input_faults = "error"` (default): a non-finite measurement or an invalid model is an error; `"fallback"`: the plan's prediction replaces a non-finite measurement for up to `max_predicted_steps` steps, the last valid model an invalid one, otherwise a stop at the rate limits ([`InputFaultPolicy`]) | a controller in the loop must not fail on one bad sample; the default keeps the caller in charge |
//! | failure | first input of the last usable SQP iterate; if none, the shifted previous plan; if no plan, both commands towards zero at their rate limits; always clamped to the limits | never a non-finite or out-of-limit command |
//!
//! ```
//! use fastslow_dynamics::{ActuatorModel, RobotModel, State, first_order_weights};
//! use fastslow_dynamics::path::Path;
//! use fastslow_mpc::{MpcConfig, MpcController};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = Path::from_polyline(&[[0.0, 0.0].into(), [50.0, 0.0].into()], 0.4)?;
//! let model = RobotModel {
//!     v: ActuatorModel::certain(first_order_weights(1.0, 0.4), 0.01),
//!     omega: ActuatorModel::certain(first_order_weights(1.0, 0.3), 0.01),
//! };
//! let mut mpc = MpcController::new(MpcConfig::default(), path)?;
//! let out = mpc.step(&State::zeros(), &model)?;
//! assert!(out.status.is_usable() && !out.fallback);
//! assert!(out.command[0] > 0.0 && out.command[0] <= 0.25 + 1e-12); // rate-limited start
//! # Ok(()) }
//! ```
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-mpc --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `mpc_getting_started` | one closed-loop run with a learner on the simulated Grizzly, RMS lateral error (`[learner] [backend]`) |
//! | `your_robot` | the loop of `docs/use-on-your-robot.md`: your path, prior, limits, real-time iteration, fallbacks, a log |
//! | `closed_loop_timing` | the tail of the step time over whole runs, with and without `warm_up` |
//! | `step_profile` | where the time of a control step goes, per backend |
//! | `rti_phases` | the two phases of a real-time-iteration step timed apart (and countable apart with callgrind) |

pub mod assembly;
pub mod closed_loop;
pub mod config;
pub mod controller;
pub mod error;
pub mod horizon_model;
pub mod path_ref;
mod start_memory;
pub mod uncertainty;

pub use closed_loop::{ClosedLoopPlant, ClosedLoopRun, LoopContext, StepRecord, run_closed_loop};
pub use config::{
    InputFaultPolicy, Limits, MAX_HORIZON, MAX_SQP_ITERATIONS, MpcConfig, MpcWeights, TubeGains,
};
pub use controller::{ControlOutput, ControlSummary, MpcController, MpcStats, StepTiming};
pub use error::MpcError;
pub use fastslow_dynamics::RobotModel;
pub use fastslow_dynamics::path::{PathGeometry, PathPoint, ProgressTracker};
pub use horizon_model::HorizonModel;
pub use path_ref::PathErrors;
