//! Reading arbitrary numeric columns of a CSV or Parquet file (for `fastslow fit`).

use std::path::Path;

use crate::error::{IoError, Result};
use crate::raw::{Plan, RawColumn, RawTable, Spec};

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
    let (raw, cols) = read(path.as_ref(), columns)?;
    for (name, col) in columns.iter().zip(&cols) {
        if let Some(i) = col.iter().position(|x| x.is_nan()) {
            return Err(IoError::EmptyCell {
                at: raw.at(i, name),
            });
        }
    }
    Ok(cols)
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
    let (raw, mut cols) = read(path.as_ref(), columns)?;
    let keep: Vec<bool> = (0..raw.n_rows)
        .map(|i| cols.iter().all(|c| !c[i].is_nan()))
        .collect();
    let dropped = keep.iter().filter(|k| !**k).count();
    for c in &mut cols {
        let mut k = keep.iter();
        c.retain(|_| *k.next().unwrap_or(&true));
    }
    Ok((cols, dropped))
}

/// The requested columns as floats (NaN = empty cell), only those read and checked.
fn read(path: &Path, columns: &[&str]) -> Result<(RawTable, Vec<Vec<f64>>)> {
    let plan = |name: &str| {
        if columns.contains(&name) {
            Plan::Float
        } else {
            Plan::Skip
        }
    };
    let raw = RawTable::read(
        path,
        &Spec {
            plan: &plan,
            required: columns,
        },
    )?;
    if raw.n_rows == 0 {
        return Err(IoError::NoRows {
            path: raw.path.clone(),
        });
    }
    let cols = columns
        .iter()
        .map(|c| match raw.get(c) {
            Some(RawColumn::Floats(v)) => Ok(v.clone()),
            _ => Err(raw.missing(c)),
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((raw, cols))
}
