//! The one error type of the crate.

/// Why a propagation (or the construction of a propagator) was refused.
///
/// Every variant names what is wrong; no propagator panics on bad input, and none passes a NaN
/// on silently: a non-finite intermediate result is reported as
/// [`PropagateError::NonFiniteResult`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PropagateError {
    /// A component of the initial mean is NaN or infinite.
    #[error("initial state mean component {index} is not finite ({value})")]
    NonFiniteMean {
        /// Index in $[x, y, \theta, v, \omega]$.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// An entry of the initial covariance is NaN or infinite.
    #[error("initial state covariance entry ({row}, {col}) is not finite ({value})")]
    NonFiniteCovariance {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The offending value.
        value: f64,
    },
    /// The initial covariance differs from its transpose beyond round-off.
    #[error(
        "initial state covariance is not symmetric: ({row}, {col}) = {upper} but ({col}, {row}) = {lower}"
    )]
    AsymmetricCovariance {
        /// Row of the upper entry.
        row: usize,
        /// Column of the upper entry.
        col: usize,
        /// Value at `(row, col)`.
        upper: f64,
        /// Value at `(col, row)`.
        lower: f64,
    },
    /// The initial covariance has a negative direction (a Cholesky pivot below $-10^{-9}$ times
    /// the largest diagonal entry, or a zero pivot with a non-zero coupling).
    #[error(
        "initial state covariance is not positive semi-definite (Cholesky fails at index {index}, pivot {pivot})"
    )]
    NotPositiveSemiDefinite {
        /// Index at which the semi-definite Cholesky factorisation failed.
        index: usize,
        /// The pivot found there.
        pivot: f64,
    },
    /// An actuator model has non-finite numbers, a weight covariance that is not symmetric
    /// positive semi-definite, or a negative noise variance.
    #[error(
        "the {actuator} actuator model is invalid: weights and covariance must be finite, the weight covariance symmetric positive semi-definite and the noise variance non-negative"
    )]
    InvalidModel {
        /// `"v"` or `"omega"`.
        actuator: &'static str,
    },
    /// A command of the sequence is NaN or infinite.
    #[error("command {step} of the sequence is not finite")]
    NonFiniteCommand {
        /// Index of the command.
        step: usize,
    },
    /// A feedback gain is NaN or infinite.
    #[error("ancillary feedback gains must be finite (k_v = {k_v}, k_theta = {k_theta})")]
    NonFiniteGain {
        /// Speed gain.
        k_v: f64,
        /// Heading gain.
        k_theta: f64,
    },
    /// The time step is not a finite positive number.
    #[error("time step must be finite and positive, got {0}")]
    InvalidTimeStep(f64),
    /// The output trajectory was allocated for another horizon than the command sequence.
    #[error(
        "output trajectory holds a horizon of {trajectory} steps but {commands} commands were given"
    )]
    HorizonMismatch {
        /// Horizon of the [`crate::Trajectory`].
        trajectory: usize,
        /// Length of the command sequence.
        commands: usize,
    },
    /// The per-stage models are not one per command.
    #[error("{models} stage models were given for {commands} commands")]
    StageModelsMismatch {
        /// Number of stage models.
        models: usize,
        /// Length of the command sequence.
        commands: usize,
    },
    /// A per-stage model is invalid (as [`PropagateError::InvalidModel`]).
    #[error(
        "the {actuator} actuator model of stage {stage} is invalid: weights and covariance must be finite, the weight covariance symmetric positive semi-definite and the noise variance non-negative"
    )]
    InvalidStageModel {
        /// The stage (step) index.
        stage: usize,
        /// `"v"`, `"omega"` or `"v or omega"`.
        actuator: &'static str,
    },
    /// The propagation produced a NaN or infinity (e.g. an unstable closed loop overflowed).
    #[error("propagation produced a non-finite value at step {step}")]
    NonFiniteResult {
        /// First step whose mean or covariance is not finite.
        step: usize,
    },
    /// The stacked covariance lost positive semi-definiteness during the propagation.
    #[error("the stacked state/weight covariance is not positive semi-definite at step {step}")]
    LostPositiveDefiniteness {
        /// Step at which the square root failed.
        step: usize,
    },
    /// Sigma-point parameters outside their valid range.
    #[error("invalid sigma-point parameters: {0}")]
    InvalidSigmaPointParams(&'static str),
    /// A Monte Carlo propagator needs at least two samples for a sample covariance.
    #[error("Monte Carlo propagation needs at least 2 samples, got {0}")]
    TooFewSamples(usize),
    /// [`crate::propagator_by_name`] was given a name it does not know.
    #[error("unknown propagator `{0}` (known: ekf, ekf-no-cross, sigma-point, monte-carlo)")]
    UnknownPropagator(String),
}
