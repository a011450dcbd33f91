//! Tube MPCC path following with chance constraints (paper Sec. IV-C, IV-D, V-B).
//!
//! The controller follows a path with Model Predictive Contouring Control [Lam et al.]: the path
//! parameter $d$ is a state driven by a virtual progress-speed input, eq. (18) as
//! $d_{k+1} = d_k + dt\,{}^d u_k$ (so the progress input's reference is the desired speed); the
//! cost (19) penalises lag, contouring and heading errors against the reference at $d$, speed and
//! turn-rate errors, the commands from their references and the input rates, with the paper's
//! weights ([`MpcWeights`]). The dynamics (31) use the learner's mean weights ([`RobotModel`])
//! and are linearised about the previous iterate; the problem is solved as a sequential QP
//! (`sqp_iterations` = 3 solves per control step, warm-started from the shifted previous plan).
//!
//! Uncertainty: the covariance of the state is propagated over the horizon under the tube's
//! ancillary feedback (32) by a [`fastslow_propagate::Propagator`]; the contouring constraint
//! $\lvert e^c\rvert \le e^{c,max}$ is tightened by $r^c\sqrt{\mathbf t^{\perp T}\Sigma\,
//! \mathbf t^\perp}$ (24) on both sides, the input limits by $r\lvert K\rvert\sigma^e$ (26).
//! The contouring constraint has an exact-penalty slack, so the QP is always feasible.
//!
//! ```no_run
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
//! println!("command {:?}, status {}", out.command, out.status.name());
//! # Ok(()) }
//! ```

pub mod assembly;
pub mod closed_loop;
pub mod config;
pub mod controller;
pub mod error;
pub mod path_ref;
pub mod uncertainty;

pub use closed_loop::{ClosedLoopPlant, ClosedLoopRun, StepRecord, run_closed_loop};
pub use config::{Limits, MpcConfig, MpcWeights, TubeGains};
pub use controller::{ControlOutput, MpcController, MpcStats, StepTiming};
pub use error::MpcError;
pub use fastslow_dynamics::RobotModel;
pub use path_ref::{PathErrors, PathReference, PathSample, ProgressTracker};
