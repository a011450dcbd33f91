//! Reading arbitrary numeric columns of a CSV or Parquet file (for `fastslow fit`).

use std::path::Path;

use crate::error::{IoError, Result};
use crate::raw::{Cell, RawTable};

/// Reads the named columns of a `.csv` or `.parquet` file as finite floats, one `Vec` per
/// requested column, in the order asked (`out[j][i]` = column `columns[j]`, data row `i + 1`).
///
/// Every cell must hold a value: a fit needs all of them, so an **empty cell is an error** here
/// (use [`read_numeric_table_skip_missing`] to drop such rows instead). Other columns of the file
/// are not read or checked.
///
/// # Errors
/// One [`IoError`] naming the file, the 1-based data row and the column: a missing column, text
/// that is not a number, NaN/inf, or an empty cell; or a file with no data rows.
pub fn read_numeric_table(path: impl AsRef<Path>, columns: &[&str]) -> Result<Vec<Vec<f64>>> {
    let raw = RawTable::read(path.as_ref())?;
    if raw.n_rows == 0 {
        return Err(IoError::NoRows {
            path: raw.path.clone(),
        });
    }
    let cols = columns
        .iter()
        .map(|c| raw.require(c))
        .collect::<Result<Vec<_>>>()?;
    columns
        .iter()
        .zip(cols)
        .map(|(name, col)| raw.floats_required(name, col))
        .collect()
}

/// Like [`read_numeric_table`], but a row with an empty cell in any requested column is dropped
/// (all its requested values). Returns the columns and the number of rows dropped.
///
/// # Errors
/// As [`read_numeric_table`], except that empty cells are not errors; a file where every row is
/// dropped still succeeds with empty columns (the caller decides whether that is enough data).
pub fn read_numeric_table_skip_missing(
    path: impl AsRef<Path>,
    columns: &[&str],
) -> Result<(Vec<Vec<f64>>, usize)> {
    let raw = RawTable::read(path.as_ref())?;
    if raw.n_rows == 0 {
        return Err(IoError::NoRows {
            path: raw.path.clone(),
        });
    }
    let cols = columns
        .iter()
        .map(|c| raw.require(c))
        .collect::<Result<Vec<_>>>()?;
    let mut out = vec![Vec::with_capacity(raw.n_rows); columns.len()];
    let mut dropped = 0;
    let mut row = Vec::with_capacity(columns.len());
    for i in 0..raw.n_rows {
        row.clear();
        for (name, col) in columns.iter().zip(&cols) {
            if let Cell::Value(x) = raw.float_cell(name, col, i)? {
                row.push(x);
            }
        }
        if row.len() == columns.len() {
            for (o, x) in out.iter_mut().zip(&row) {
                o.push(*x);
            }
        } else {
            dropped += 1;
        }
    }
    Ok((out, dropped))
}
