//! The one error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading scenarios, running units or drawing figures.
///
/// Every variant names the file, field, flag or figure at fault so that the `fastslow` command can
/// print it as one clear sentence.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// A file or directory could not be read, written or renamed.
    #[error("{action} `{}`: {source}", path.display())]
    Io {
        /// What was being done ("cannot read", "cannot rename", ...).
        action: &'static str,
        /// The file or directory concerned.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// A scenario file is not valid TOML or does not match the schema.
    #[error("scenario `{}` cannot be parsed: {message}", file.display())]
    ScenarioParse {
        /// The scenario file (or `<inline>` for text parsed from memory).
        file: PathBuf,
        /// The TOML parser's message, which names the offending key and line.
        message: String,
    },
    /// A scenario parsed but one of its fields has an invalid value.
    #[error("scenario `{}`: field `{field}` {message}", file.display())]
    ScenarioInvalid {
        /// The scenario file (or `<inline>`).
        file: PathBuf,
        /// Dotted path of the field, e.g. `disturbance.factor` or `configurations[2].name`.
        field: String,
        /// What is wrong with its value.
        message: String,
    },
    /// A `--shard K/N` value could not be understood.
    #[error("invalid --shard `{value}`: {message}")]
    Shard {
        /// The text given on the command line.
        value: String,
        /// What is wrong with it.
        message: String,
    },
    /// A value could not be serialised to (or parsed from) JSON.
    #[error("JSON for `{}`: {message}", path.display())]
    Json {
        /// The file being written or read.
        path: PathBuf,
        /// The serde_json message.
        message: String,
    },
    /// A work unit's function returned an error.
    #[error("unit `{unit}` failed: {message}")]
    Unit {
        /// The unit's id.
        unit: String,
        /// The error the unit reported.
        message: String,
    },
    /// Two units share one id, so their result files would overwrite each other.
    #[error("duplicate unit id `{0}`: every unit needs its own result file")]
    DuplicateUnit(String),
    /// The `--jobs` value or thread pool is unusable.
    #[error("cannot start {jobs} worker threads: {message}")]
    ThreadPool {
        /// The requested number of threads.
        jobs: usize,
        /// Why the pool could not be built.
        message: String,
    },
    /// Figure input data is unusable (empty, non-finite, inconsistent).
    #[error("figure `{figure}`: {message}")]
    FigureData {
        /// The figure's file name stem.
        figure: String,
        /// What is wrong with the data.
        message: String,
    },
    /// Shard folders cannot be merged.
    #[error("cannot merge: {message}")]
    Merge {
        /// What is wrong (names the folders, experiment or units).
        message: String,
    },
    /// The simulator refused a setting or a run did not finish.
    #[error("simulation: {0}")]
    Sim(#[from] fastslow_sim::SimError),
    /// A learner or the predictive evaluation failed.
    #[error("learner: {0}")]
    Learn(#[from] fastslow_learn::LearnError),
    /// A results table could not be written or read.
    #[error(transparent)]
    Table(#[from] fastslow_io::IoError),
    /// A closed-loop run could not be set up or driven (course, plant, controller, learner).
    #[error("closed loop: {what}: {message}")]
    Run {
        /// What failed.
        what: String,
        /// Its message.
        message: String,
    },
    /// A unit's persistent experience (`--experience DIR`) cannot be used: unreadable,
    /// corrupt, of another format version, or made under other settings.
    #[error("experience `{}`: {message}", path.display())]
    Experience {
        /// The memory file or folder concerned.
        path: PathBuf,
        /// What is wrong, and what to do about it.
        message: String,
    },
    /// The drawing library failed while rendering a figure.
    #[error("figure `{figure}` could not be drawn: {message}")]
    Plot {
        /// The figure's file name stem.
        figure: String,
        /// The drawing library's message.
        message: String,
    },
}

/// Shorthand for results of this crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;

impl ExperimentError {
    /// Wraps an I/O error with the action and path it happened on.
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
