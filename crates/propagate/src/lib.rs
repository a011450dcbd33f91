//! Uncertainty propagation over the MPC horizon (paper IV-C.3, IV-C.4, V-B).
//!
//! Given the belief $\mathcal N(\bar s_0, \Sigma^{ss}\_0)$ over the robot state, the learned
//! actuator models (mean weights $\bar{\mathbf w}$, weight covariance $\Sigma^{ww}$, noise
//! variance), the feed-forward commands $u_0..u_{N-1}$ and the ancillary feedback (32), a
//! [`Propagator`] returns the means and covariances $\bar s_k, \Sigma^{ss}\_k$, $k = 0..N$, and
//! the standard deviations of the feedback errors needed by the input tightening (26).
//!
//! | propagator | what | median, 30 steps |
//! |---|---|---|
//! | [`Ekf`] | EKF prediction (20)-(22) on $[s; \mathbf w]$, cross-covariance carried | 10.7 µs |
//! | [`SigmaPoint`] | unscented transform on $[s; \mathbf w]$, 19 points per step | 64 µs |
//! | [`MonteCarlo`] | seeded sampling of $s_0$, $\mathbf w$ and the noise; the reference | 2.8 ms (1,000 samples) |
//!
//! (criterion bench `propagate`, with the paper's feedback, measured on a 2-core machine under
//! a load average of 13, where the bench process got about a third of a core: expect roughly
//! three times faster on an idle core.)
//!
//! Agreement with a 50,000-sample Monte Carlo on a 3 s weaving manoeuvre (relative Frobenius
//! error of the final position covariance; tests `unicycle_agreement`): 0.6 % (EKF and
//! sigma-point) at 5 % weight uncertainty, 1.2-1.9 % at 10 %, 3-11 % at 20 % with a 0.2 rad
//! heading spread. The sigma-point propagator pays off only for large heading spreads
//! (0.5 rad: 12 % against the EKF's 28 %). The ancillary feedback with $K = -5$ cuts the growth
//! of the lateral variance over the horizon by a factor of about 140 (tests `feedback`).
//!
//! All three take the same [`PropagationInput`] and write into a preallocated [`Trajectory`]:
//! the MPC allocates one trajectory and one propagator and calls
//! [`Propagator::propagate`] at every SQP iteration without allocating.
//!
//! ```
//! use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State, first_order_weights};
//! use fastslow_propagate::{Ekf, Feedback, Matrix5, PropagationInput, Propagator, Trajectory};
//! use nalgebra::Matrix2;
//!
//! let actuator = ActuatorModel {
//!     w: first_order_weights(1.0, 0.5),
//!     w_cov: Matrix2::from_diagonal(&nalgebra::Vector2::new(0.01, 0.01)),
//!     noise_var: 0.01,
//! };
//! let model = RobotModel { v: actuator, omega: actuator };
//! let commands = vec![Input::new(1.0, 0.2); 30];
//! let input = PropagationInput::new(State::zeros(), Matrix5::zeros(), model, &commands)
//!     .with_feedback(Feedback::PAPER);
//! let mut out = Trajectory::new(30);
//! Ekf::new().propagate(&input, &mut out).unwrap();
//! assert_eq!(out.covs().len(), 31);
//! assert!(out.covs()[30][(1, 1)] > 0.0);
//! ```
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-propagate --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `compare_propagators` | EKF vs sigma-point vs Monte Carlo propagation of one command sequence |

#![warn(missing_docs)]

pub mod ekf;
pub mod error;
mod linalg;
pub mod monte_carlo;
pub mod propagator;
pub mod sigma_point;

pub use ekf::Ekf;
pub use error::PropagateError;
pub use monte_carlo::MonteCarlo;
pub use propagator::{
    Feedback, Matrix5, PropagationInput, Propagator, Trajectory, closed_loop_jacobian_state,
    closed_loop_step,
};
pub use sigma_point::{SIGMA_POINTS, STACKED_DIM, SigmaPoint, SigmaPointParams};

/// Number of samples of the Monte Carlo propagator made by [`propagator_by_name`].
pub const DEFAULT_MC_SAMPLES: usize = 1000;

/// The names [`propagator_by_name`] accepts.
pub const PROPAGATOR_NAMES: [&str; 4] = ["ekf", "ekf-no-cross", "sigma-point", "monte-carlo"];

/// A propagator chosen by name, for configuration files and command-line flags: `ekf`,
/// `ekf-no-cross` (the literal (22), an ablation), `sigma-point`, or `monte-carlo`
/// ([`DEFAULT_MC_SAMPLES`] samples seeded by `seed`; `seed` is unused by the others).
///
/// # Errors
/// [`PropagateError::UnknownPropagator`] for any other name.
pub fn propagator_by_name(
    name: &str,
    seed: u64,
) -> Result<Box<dyn Propagator + Send>, PropagateError> {
    Ok(match name {
        "ekf" => Box::new(Ekf::new()),
        "ekf-no-cross" => Box::new(Ekf::without_cross_covariance()),
        "sigma-point" => Box::new(SigmaPoint::default()),
        "monte-carlo" => Box::new(MonteCarlo::new(DEFAULT_MC_SAMPLES, seed)?),
        other => return Err(PropagateError::UnknownPropagator(other.to_string())),
    })
}
