//! Errors of the learners, the experience store and the predictive evaluation.

use fastslow_blr::BlrError;

/// What can go wrong when building, feeding or evaluating a learner.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LearnError {
    /// [`crate::learner_by_name`] was given a name it does not know.
    #[error("unknown learner `{0}` (known: static, fast, longterm, fastslow, gp)")]
    UnknownLearner(String),
    /// A [`crate::LearnerConfig`] field is out of its range.
    #[error("invalid learner config: `{field}` {reason}")]
    InvalidConfig {
        /// The offending field (dotted path, e.g. `prior_omega.noise_var`).
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A live sample or evaluation input held NaN or infinity where a number is needed.
    #[error("non-finite {what}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
    },
    /// The BLR core refused (e.g. inconsistent statistics).
    #[error("BLR: {0}")]
    Blr(#[from] BlrError),
    /// The GP's kernel matrix could not be factorised.
    #[error("GP kernel matrix of {n} points is not positive definite")]
    GpNotPositiveDefinite {
        /// Number of training points.
        n: usize,
    },
    /// An evaluation block is malformed.
    #[error("evaluation block {index} (run {run}, segment {segment}): {reason}")]
    InvalidBlock {
        /// Position of the block in the input slice.
        index: usize,
        /// Its run id.
        run: i64,
        /// Its segment id.
        segment: i64,
        /// What is wrong.
        reason: String,
    },
    /// Imported experience ([`crate::store::StoreExport`], [`crate::ExperienceExport`]) is
    /// malformed or of another schema version.
    #[error("invalid experience{}: {reason}", run.map(|r| format!(" (run {r})")).unwrap_or_default())]
    InvalidExperience {
        /// The run id concerned, if one.
        run: Option<u64>,
        /// What is wrong.
        reason: String,
    },
    /// The learner keeps no experience that could be exported or imported.
    #[error("learner `{0}` has no experience store to export or import")]
    NoExperience(&'static str),
    /// A bad argument to the evaluation (horizon, dt, empty quantile input...).
    #[error("invalid argument `{name}`: {reason}")]
    InvalidArgument {
        /// Argument name.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
}
