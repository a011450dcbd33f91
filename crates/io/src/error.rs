//! The one error type of this crate.
//!
//! Every message is one sentence that names the file and, where it applies, the data row and the
//! column. Rows are **1-based data rows**: the first row after the CSV header is data row 1 (so a
//! CSV file's line number is the data row + 1); Parquet rows are counted the same way.

use std::path::PathBuf;

/// Where a cell lives, for error messages: `"<file>: data row 17 (line 18), column `omega`"`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CellLocation {
    /// The file (or `<memory>` for data built in memory).
    pub path: PathBuf,
    /// 1-based data row (header not counted).
    pub row: usize,
    /// Column name.
    pub column: String,
    /// The CSV line number of that row (1-based, header = line 1), when known.
    pub line: Option<usize>,
}

impl std::fmt::Display for CellLocation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {}, column `{}`",
            self.path.display(),
            row_desc(self.row, self.line),
            self.column
        )
    }
}

/// `"data row 17 (line 18)"` when the line is known (CSV), `"data row 17"` otherwise.
pub(crate) fn row_desc(row: usize, line: Option<usize>) -> String {
    match line {
        Some(line) => format!("data row {row} (line {line})"),
        None => format!("data row {row}"),
    }
}

/// Errors of `fastslow-io`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// Reading, writing or renaming a file failed at the operating-system level.
    ///
    /// The OS error is part of the message and deliberately not a `source()`, so that a
    /// printer of the whole error chain (`anyhow`'s `{:#}`) shows it once.
    #[error("{}: {action} failed: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was attempted ("reading", "writing", "renaming to ...").
        action: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// A path that must be a directory (an output folder) is a file.
    #[error("{}: exists and is not a directory", path.display())]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// An integer that does not fit the column's type.
    #[error("{at}: '{text}' is out of range (this column holds integers from {min} to {max})")]
    IntegerOutOfRange {
        /// The cell.
        at: CellLocation,
        /// The offending text (or the value as printed).
        text: String,
        /// Smallest allowed value.
        min: i64,
        /// Largest allowed value.
        max: i64,
    },
    /// The inferred sample period is outside what a robot log can have, which almost always
    /// means that `t` is not in seconds.
    #[error(
        "{}: implausible sample period {period} s (the median time step; expected {} s to {} s): {hint}",
        path.display(),
        crate::log::MIN_SAMPLE_PERIOD,
        crate::log::MAX_SAMPLE_PERIOD
    )]
    ImplausiblePeriod {
        /// The file.
        path: PathBuf,
        /// The inferred period (s).
        period: f64,
        /// The likely cause, e.g. "is `t` in milliseconds? `t` must be in seconds".
        hint: String,
    },
    /// A file of a versioned format (an experience file) has another format version.
    #[error(
        "{}: {what} format version {found}, but this build reads version {expected}; write it again with a matching fastslow or convert it",
        path.display()
    )]
    WrongVersion {
        /// The file.
        path: PathBuf,
        /// Which format ("experience file").
        what: String,
        /// Version found in the file.
        found: i64,
        /// Version this build reads.
        expected: i64,
    },
    /// A file has the right container format but content that breaks its schema's rules
    /// (an experience file whose rows do not fit together, a prior with wrong shapes, ...).
    #[error("{}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming row and column where they apply.
        message: String,
    },
    /// Polars could not parse or write the file (malformed CSV, corrupt Parquet, ...).
    #[error("{}: {action} failed: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was attempted.
        action: String,
        /// Polars' message.
        message: String,
    },
    /// The file name does not end in `.csv` or `.parquet`.
    #[error("{}: unsupported file type (expected a `.csv` or `.parquet` extension)", path.display())]
    UnsupportedExtension {
        /// The file.
        path: PathBuf,
    },
    /// The file has a header (or schema) but no data rows.
    #[error("{}: the file has no data rows", path.display())]
    NoRows {
        /// The file.
        path: PathBuf,
    },
    /// A required column is absent.
    #[error("{}: missing required column `{column}` (columns found: {found})", path.display())]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// Comma-separated list of the columns that are there.
        found: String,
    },
    /// A CSV record has a different number of fields than the header.
    #[error("{}: {}: {found} fields, but the header has {expected} columns", path.display(), row_desc(*row, Some(*line)))]
    RaggedLine {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// 1-based line number where the record starts.
        line: usize,
        /// Fields found.
        found: usize,
        /// Columns in the header.
        expected: usize,
    },
    /// A column name occurs twice.
    #[error("{}: column `{column}` occurs more than once", path.display())]
    DuplicateColumn {
        /// The file (or `<memory>`).
        path: PathBuf,
        /// The repeated name.
        column: String,
    },
    /// Text in a numeric column that is not a number.
    #[error("{at}: '{text}' is not a number")]
    NotANumber {
        /// The cell.
        at: CellLocation,
        /// The offending text.
        text: String,
    },
    /// NaN or infinity in a numeric column (leave the cell empty for a missing value).
    #[error(
        "{at}: '{text}' is not a finite number (NaN/inf are not valid data; leave the cell empty to mark a missing value)"
    )]
    NotFinite {
        /// The cell.
        at: CellLocation,
        /// The offending text (or the value as printed).
        text: String,
    },
    /// A non-integer value in an integer column (`run`, `segment`, `vertex`).
    #[error("{at}: '{text}' is not an integer")]
    NotAnInteger {
        /// The cell.
        at: CellLocation,
        /// The offending text (or the value as printed).
        text: String,
    },
    /// An empty cell where a value is required (`run`, `t`, `segment`, `vertex`, or any column of
    /// [`read_numeric_table`](crate::read_numeric_table)).
    #[error("{at}: the cell is empty but this column needs a value in every row")]
    EmptyCell {
        /// The cell.
        at: CellLocation,
    },
    /// A Parquet column has a type that this column cannot hold.
    #[error("{}: column `{column}` has type {dtype}, expected {expected}", path.display())]
    WrongType {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
        /// The type found.
        dtype: String,
        /// What was expected.
        expected: String,
    },
    /// Time does not increase from one row to the next inside one contiguous block.
    #[error(
        "{}: run {run}{}, {}: time goes from {prev} s to {t} s; `t` must increase within a run{}",
        path.display(),
        seg_desc(*segment),
        row_desc(*row, *line),
        if segment.is_some() { " and segment" } else { "" }
    )]
    TimeNotIncreasing {
        /// The file.
        path: PathBuf,
        /// The run.
        run: i64,
        /// The segment, when the log has one.
        segment: Option<i64>,
        /// 1-based data row of the later sample.
        row: usize,
        /// CSV line number of that row, when known.
        line: Option<usize>,
        /// Time of the previous row.
        prev: f64,
        /// Time of this row.
        t: f64,
    },
    /// The time step between two samples of a block is too far from the inferred sample period.
    #[error(
        "{}: non-uniform sample period: run {run}{}, {}: time step {observed} s from the previous row, expected {expected} s ± {tolerance} s (the median of all time steps within blocks; tolerance {} % of it)",
        path.display(),
        seg_desc(*segment),
        row_desc(*row, *line),
        crate::log::PERIOD_TOLERANCE * 100.0
    )]
    NonUniformPeriod {
        /// The file.
        path: PathBuf,
        /// The run.
        run: i64,
        /// The segment, when the log has one.
        segment: Option<i64>,
        /// 1-based data row of the later sample.
        row: usize,
        /// CSV line number of that row, when known.
        line: Option<usize>,
        /// Observed time step (s).
        observed: f64,
        /// Inferred sample period (s).
        expected: f64,
        /// Allowed absolute deviation (s).
        tolerance: f64,
    },
    /// No block has two samples, so no sample period can be inferred.
    #[error("{}: cannot infer the sample period: no run{} has two or more samples", path.display(), if *segmented { " segment" } else { "" })]
    NoPeriod {
        /// The file.
        path: PathBuf,
        /// Whether the log has a `segment` column.
        segmented: bool,
    },
    /// Rows of one run (or one run and segment) are not contiguous in the file.
    #[error(
        "{}: {}: run {run}{} starts again after other rows; the rows of one run{} must be contiguous",
        path.display(),
        row_desc(*row, *line),
        seg_desc(*segment),
        if segment.is_some() { " and segment" } else { "" }
    )]
    NotContiguous {
        /// The file.
        path: PathBuf,
        /// The run.
        run: i64,
        /// The segment, when the repeated key is a (run, segment) pair.
        segment: Option<i64>,
        /// 1-based data row where it reappears.
        row: usize,
        /// CSV line number of that row, when known.
        line: Option<usize>,
    },
    /// Columns of an in-memory log or table have different lengths.
    #[error("column `{column}` has {found} rows, expected {expected}")]
    LengthMismatch {
        /// The column.
        column: String,
        /// The expected number of rows.
        expected: usize,
        /// The number found.
        found: usize,
    },
    /// A column was asked for that the log or table does not have.
    #[error("no column `{column}` (columns: {found})")]
    UnknownColumn {
        /// The name asked for.
        column: String,
        /// The columns that exist.
        found: String,
    },
    /// Tables (or a row and a table) do not have the same columns and types.
    #[error("schema mismatch: {message}")]
    Schema {
        /// What differs.
        message: String,
    },
}

fn seg_desc(segment: Option<i64>) -> String {
    match segment {
        Some(s) => format!(" segment {s}"),
        None => String::new(),
    }
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, IoError>;
