//! The robot model of fastslow: a unicycle with first-order actuator dynamics (paper eq. (31)),
//! its analytic Jacobians, the actuator model type that learners hand to the controller, and the
//! path geometry the controller and the simulator share.
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-dynamics --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `path_errors` | a path from waypoints, its reference, lag/contouring errors, one step of (31) |

pub mod error;
pub mod model;
pub mod path;

pub use error::DynamicsError;
pub use model::{
    ActuatorModel, ActuatorWeights, DT, INPUT_DIM, Input, RobotModel, STATE_DIM, State, WEIGHT_DIM,
    first_order_weights, jacobian_input, jacobian_state, jacobian_weights, step,
};
pub use path::{
    DEFAULT_VERTEX_SPACING, LagContouring, MAX_VERTICES, Path, PathGeometry, PathPoint,
    ProgressTracker, VertexTracker, lag_contouring, lag_contouring_at, wrap_angle,
};
