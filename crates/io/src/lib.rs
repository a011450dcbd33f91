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
//! - [`write_atomic`]: every file this crate writes goes through a temporary file and a rename.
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
mod group;
mod log;
mod numeric;
mod raw;
mod table;

pub use atomic::write_atomic;
pub use error::{CellLocation, IoError, Result};
pub use log::{
    Block, Blocks, Log, LogColumns, MissingCounts, OPTIONAL_COLUMNS, PERIOD_TOLERANCE,
    REQUIRED_COLUMNS,
};
pub use numeric::{read_numeric_table, read_numeric_table_skip_missing};
pub use raw::Format;
pub use table::{Column, ColumnType, Table, Value, format_number};
