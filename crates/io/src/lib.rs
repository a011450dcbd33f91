//! # fastslow-io
//!
//! Data in and out of fastslow, kept apart from the numerical crates because it depends on
//! polars (built with only its `csv` and `parquet` features).
//!
//! - [`Log`]: the robot log of SPEC §6 (one row per sample: `run`, `t`, `v_cmd`, `omega_cmd`,
//!   `v`, `omega`, optional `segment`, `vertex`, `x`, `y`, `theta`, text labels), loaded from
//!   CSV or Parquet with validation that names file, data row and column; missing values are
//!   NaN and counted ([`MissingCounts`]); [`Log::blocks`] gives the contiguous row ranges.
//! - [`read_numeric_table`]: arbitrary numeric columns of a file (for `fastslow fit`).
//! - [`Table`]: ordered named `f64`/`i64`/`String` columns for results, written as Parquet or
//!   CSV, read back from Parquet, stacked ([`Table::vstack`]) and printed as Markdown.
//! - [`write_atomic`]: every file this crate writes goes through a unique temporary file, an
//!   `fsync` and a rename; [`ensure_writable_dir`] checks an output folder before work starts.
//! - [`ExperienceFile`]: a learner's experience store as plain columns in one versioned Parquet
//!   file (format version [`EXPERIENCE_FORMAT_VERSION`]).
//! - [`PriorSpec::parse`]: the JSON prior file of `fastslow fit`.
//!
//! Row numbers in messages are 1-based **data rows** (the header is not counted; for CSV the
//! line number is printed too).
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-io --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `inspect_log` | loads logs and prints what the loader found, or the one-line error (`-- FILE...`) |

mod atomic;
mod error;
mod experience;
mod group;
mod log;
mod numeric;
mod parquet_pages;
mod prior;
mod raw;
mod table;

pub use atomic::{TEMP_SUFFIX, ensure_writable_dir, write_atomic};
pub use error::{CellLocation, IoError, Result};
pub use experience::{
    EXPERIENCE_FORMAT_VERSION, ExperienceFile, ExperienceRuns, RawPoints, STAT_COLUMNS,
    StatColumns, VertexStats,
};
pub use log::{
    Block, Blocks, Log, LogColumns, MAX_SAMPLE_PERIOD, MIN_SAMPLE_PERIOD, MissingCounts,
    OPTIONAL_COLUMNS, PERIOD_TOLERANCE, REQUIRED_COLUMNS, ReadOptions,
};
pub use numeric::{read_numeric_table, read_numeric_table_skip_missing};
pub use prior::PriorSpec;
pub use raw::Format;
pub use table::{Column, ColumnType, Table, Value, format_number};
