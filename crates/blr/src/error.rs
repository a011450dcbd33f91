//! Errors of the BLR core.

/// What can be wrong with the data or the parameters given to the BLR core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BlrError {
    /// A regressor, target or weight was NaN or infinite.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
    },
    /// A data weight outside $[0, 1]$.
    #[error("data weight {0} is outside [0, 1]")]
    WeightOutOfRange(f64),
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what} is not symmetric positive definite")]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
    },
    /// A parameter that must be positive is not.
    #[error("{name} must be positive, got {value}")]
    NonPositive {
        /// Parameter name.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A prior floor outside $[0, 1)$ ([`crate::Nig::adapt_with_floor`]).
    #[error("prior floor {0} is outside [0, 1)")]
    FloorOutOfRange(f64),
    /// Sufficient statistics that no weighted dataset can have (e.g. a negative weight sum after
    /// subtracting prefix sums, or a residual sum of squares far below zero).
    #[error("inconsistent sufficient statistics: {0}")]
    InconsistentStats(&'static str),
}
