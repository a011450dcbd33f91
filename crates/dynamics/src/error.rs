//! The one error type of `fastslow-dynamics`.

use thiserror::Error;

/// Everything that can go wrong when building or querying the robot model and path geometry.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum DynamicsError {
    /// A path needs at least `min` vertices.
    #[error("a path needs at least {min} vertices, got {got}")]
    TooFewVertices {
        /// Number of vertices given.
        got: usize,
        /// Minimum number required.
        min: usize,
    },
    /// A vertex (or sampled curve point) has a NaN or infinite coordinate.
    #[error("path vertex {index} is not finite: ({x}, {y})")]
    NonFinite {
        /// Index of the offending vertex.
        index: usize,
        /// Its x coordinate.
        x: f64,
        /// Its y coordinate.
        y: f64,
    },
    /// Two consecutive vertices coincide (a zero-length segment has no tangent).
    #[error(
        "path vertices {} and {index} coincide (distance {distance:e} m); remove duplicate points",
        index - 1
    )]
    DuplicatePoint {
        /// Index of the second of the two coincident vertices.
        index: usize,
        /// Their distance, metres.
        distance: f64,
    },
    /// A numeric parameter is out of its valid range.
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
}
