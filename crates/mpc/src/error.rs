//! The crate's error type. A QP that fails to solve is not an error (the controller falls back and
//! reports it in [`crate::ControlOutput`]); errors are bad configuration or bad inputs.

/// Errors of the controller.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MpcError {
    /// A configuration field is out of range.
    #[error("bad MPC configuration: {0}")]
    Config(String),
    /// The path cannot be followed (too short, non-finite geometry).
    #[error("bad path: {0}")]
    Path(String),
    /// The measured state or the model handed to `step` is not usable.
    #[error("bad controller input: {0}")]
    Input(String),
    /// The QP backend could not be created or refused the problem structure.
    #[error(transparent)]
    Qp(#[from] fastslow_qp::QpError),
}
