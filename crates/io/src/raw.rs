//! Reading a CSV or Parquet file into plain columns, and parsing cells with exact error locations.
//!
//! CSV files are read by polars with **every column as text** (no type inference), and cells are
//! parsed here. This is deliberate: polars' typed CSV reading either fails on the first bad cell
//! without a usable row number or (with `ignore_errors`) turns bad text silently into null, and a
//! null must mean "the cell was empty", nothing else. Parquet columns keep their stored types.

use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::{CellLocation, IoError, Result};

/// File format, chosen by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Comma-separated text with a header line (`.csv`).
    Csv,
    /// Apache Parquet (`.parquet`).
    Parquet,
}

impl Format {
    /// The format of `path` from its extension (case-insensitive `.csv` or `.parquet`).
    ///
    /// # Errors
    /// [`IoError::UnsupportedExtension`] for any other extension.
    pub fn from_path(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("csv") => Ok(Format::Csv),
            Some("parquet") => Ok(Format::Parquet),
            _ => Err(IoError::UnsupportedExtension {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// One column as read from a file.
#[derive(Clone, Debug)]
pub(crate) enum RawColumn {
    /// Text cells (all CSV columns; Parquet string and other non-numeric columns).
    /// `None` is an empty cell.
    Text(Vec<Option<String>>),
    /// A Parquet floating-point column. `None` is a null.
    Float(Vec<Option<f64>>),
    /// A Parquet integer column. `None` is a null.
    Int(Vec<Option<i64>>),
}

impl RawColumn {
    fn retain(&mut self, keep: &[bool]) {
        fn go<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        }
        match self {
            RawColumn::Text(v) => go(v, keep),
            RawColumn::Float(v) => go(v, keep),
            RawColumn::Int(v) => go(v, keep),
        }
    }
}

/// One CSV record after the header, as found by [`scan_csv`].
#[derive(Clone, Copy, Debug)]
struct Record {
    /// 1-based line on which it starts.
    line: usize,
    /// An empty line (no field, no character other than `\r`).
    blank: bool,
}

/// A file read into named columns, before any validation.
#[derive(Clone, Debug)]
pub(crate) struct RawTable {
    pub path: PathBuf,
    pub n_rows: usize,
    pub columns: Vec<(String, RawColumn)>,
    /// CSV only: the 1-based line on which each data row starts.
    pub lines: Option<Vec<usize>>,
}

/// What a numeric cell held.
pub(crate) enum Cell {
    Empty,
    Value(f64),
}

impl RawTable {
    /// Reads `path` (format by extension).
    pub fn read(path: &Path) -> Result<RawTable> {
        let format = Format::from_path(path)?;
        let fail = |e: PolarsError| IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message: first_line(&e.to_string()),
        };
        match format {
            Format::Csv => {
                let bytes = std::fs::read(path).map_err(|e| IoError::Io {
                    path: path.to_path_buf(),
                    action: "reading".into(),
                    source: e,
                })?;
                // Our own record scan gives exact line numbers and rejects ragged records,
                // which polars would otherwise pad with nulls (= silently "missing").
                let records = scan_csv(path, &bytes)?;
                let df = CsvReadOptions::default()
                    .with_has_header(true)
                    // No inference: every column is read as text and parsed by us.
                    .with_infer_schema_length(Some(0))
                    .into_reader_with_file_handle(std::io::Cursor::new(bytes))
                    .finish()
                    .map_err(fail)?;
                let mut raw = Self::from_frame(path, &df)?;
                raw.apply_scan(&records);
                Ok(raw)
            }
            Format::Parquet => {
                let file = std::fs::File::open(path).map_err(|e| IoError::Io {
                    path: path.to_path_buf(),
                    action: "opening".into(),
                    source: e,
                })?;
                let df = ParquetReader::new(file).finish().map_err(fail)?;
                Self::from_frame(path, &df)
            }
        }
    }

    fn from_frame(path: &Path, df: &DataFrame) -> Result<RawTable> {
        let mut columns = Vec::with_capacity(df.width());
        for col in df.columns() {
            let name = col.name().to_string();
            if columns
                .iter()
                .any(|(n, _): &(String, RawColumn)| *n == name)
            {
                return Err(IoError::DuplicateColumn {
                    path: path.to_path_buf(),
                    column: name,
                });
            }
            let fail = |e: PolarsError| IoError::Format {
                path: path.to_path_buf(),
                action: format!("reading column `{name}`"),
                message: e.to_string(),
            };
            let dtype = col.dtype().clone();
            let raw = if dtype.is_float() {
                let c = col.cast(&DataType::Float64).map_err(fail)?;
                RawColumn::Float(c.f64().map_err(fail)?.iter().collect())
            } else if dtype.is_integer() {
                let c = col.cast(&DataType::Int64).map_err(fail)?;
                RawColumn::Int(c.i64().map_err(fail)?.iter().collect())
            } else {
                let c = col.cast(&DataType::String).map_err(fail)?;
                RawColumn::Text(
                    c.str()
                        .map_err(fail)?
                        .iter()
                        .map(|s| s.map(str::to_owned))
                        .collect(),
                )
            };
            columns.push((name, raw));
        }
        Ok(RawTable {
            path: path.to_path_buf(),
            n_rows: df.height(),
            columns,
            lines: None,
        })
    }

    /// Names of all columns, comma-separated (for error messages).
    pub fn names(&self) -> String {
        self.columns
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The column called `name`, if present.
    pub fn get(&self, name: &str) -> Option<&RawColumn> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// The column called `name`, or [`IoError::MissingColumn`].
    pub fn require(&self, name: &str) -> Result<&RawColumn> {
        self.get(name).ok_or_else(|| IoError::MissingColumn {
            path: self.path.clone(),
            column: name.to_owned(),
            found: self.names(),
        })
    }

    /// Location of 0-based row `i` of column `column` (printed 1-based).
    pub fn at(&self, i: usize, column: &str) -> CellLocation {
        CellLocation {
            path: self.path.clone(),
            row: i + 1,
            column: column.to_owned(),
            line: self.line(i),
        }
    }

    /// Matches polars' rows with our scanned records: drops the all-null rows that polars makes
    /// of blank lines (a trailing empty line is common and is not data), and keeps the line map
    /// only when both agree on the records.
    fn apply_scan(&mut self, records: &[Record]) {
        if records.len() == self.n_rows {
            let keep: Vec<bool> = records.iter().map(|r| !r.blank).collect();
            if keep.iter().any(|k| !k) {
                for (_, col) in &mut self.columns {
                    col.retain(&keep);
                }
            }
            self.lines = Some(
                records
                    .iter()
                    .filter(|r| !r.blank)
                    .map(|r| r.line)
                    .collect(),
            );
            self.n_rows = self.lines.as_ref().map_or(0, Vec::len);
        } else if records.iter().filter(|r| !r.blank).count() == self.n_rows {
            self.lines = Some(
                records
                    .iter()
                    .filter(|r| !r.blank)
                    .map(|r| r.line)
                    .collect(),
            );
        }
    }

    /// CSV line number of 0-based row `i`, when known.
    pub fn line(&self, i: usize) -> Option<usize> {
        self.lines.as_ref().and_then(|l| l.get(i).copied())
    }

    /// Parses column `name` as finite floats: an empty cell becomes NaN and is counted.
    /// Returns the values and the number of empty cells.
    pub fn floats(&self, name: &str, col: &RawColumn) -> Result<(Vec<f64>, usize)> {
        let mut missing = 0;
        let mut out = Vec::with_capacity(self.n_rows);
        for i in 0..self.n_rows {
            match self.float_cell(name, col, i)? {
                Cell::Empty => {
                    missing += 1;
                    out.push(f64::NAN);
                }
                Cell::Value(x) => out.push(x),
            }
        }
        Ok((out, missing))
    }

    /// Parses column `name` as finite floats with no empty cell allowed.
    pub fn floats_required(&self, name: &str, col: &RawColumn) -> Result<Vec<f64>> {
        (0..self.n_rows)
            .map(|i| match self.float_cell(name, col, i)? {
                Cell::Empty => Err(IoError::EmptyCell {
                    at: self.at(i, name),
                }),
                Cell::Value(x) => Ok(x),
            })
            .collect()
    }

    /// One float cell: empty, or a finite value; anything else is an error naming the cell.
    pub fn float_cell(&self, name: &str, col: &RawColumn, i: usize) -> Result<Cell> {
        match col {
            RawColumn::Text(v) => match v[i].as_deref().map(str::trim) {
                None | Some("") => Ok(Cell::Empty),
                Some(s) => match s.parse::<f64>() {
                    Ok(x) if x.is_finite() => Ok(Cell::Value(x)),
                    Ok(_) => Err(IoError::NotFinite {
                        at: self.at(i, name),
                        text: s.to_owned(),
                    }),
                    Err(_) => Err(IoError::NotANumber {
                        at: self.at(i, name),
                        text: s.to_owned(),
                    }),
                },
            },
            RawColumn::Float(v) => match v[i] {
                None => Ok(Cell::Empty),
                Some(x) if x.is_finite() => Ok(Cell::Value(x)),
                Some(x) => Err(IoError::NotFinite {
                    at: self.at(i, name),
                    text: x.to_string(),
                }),
            },
            RawColumn::Int(v) => Ok(v[i].map_or(Cell::Empty, |x| Cell::Value(x as f64))),
        }
    }

    /// Parses column `name` as integers with no empty cell allowed. Text such as `3.0` is
    /// accepted (files written from pandas often store integer ids as floats); `3.5` is not.
    pub fn ints_required(&self, name: &str, col: &RawColumn) -> Result<Vec<i64>> {
        let mut out = Vec::with_capacity(self.n_rows);
        for i in 0..self.n_rows {
            let not_int = |text: String| IoError::NotAnInteger {
                at: self.at(i, name),
                text,
            };
            let value = match col {
                RawColumn::Int(v) => v[i],
                RawColumn::Float(v) => match v[i] {
                    None => None,
                    Some(x) => Some(float_to_int(x).ok_or_else(|| not_int(x.to_string()))?),
                },
                RawColumn::Text(v) => match v[i].as_deref().map(str::trim) {
                    None | Some("") => None,
                    Some(s) => Some(match s.parse::<i64>() {
                        Ok(k) => k,
                        Err(_) => s
                            .parse::<f64>()
                            .ok()
                            .and_then(float_to_int)
                            .ok_or_else(|| not_int(s.to_owned()))?,
                    }),
                },
            };
            out.push(value.ok_or_else(|| IoError::EmptyCell {
                at: self.at(i, name),
            })?);
        }
        Ok(out)
    }

    /// Whether an unlisted column holds numbers: a numeric Parquet column, or a text column
    /// whose non-empty cells all parse as finite numbers (and at least one is non-empty).
    pub fn is_numeric(col: &RawColumn) -> bool {
        match col {
            RawColumn::Float(_) | RawColumn::Int(_) => true,
            RawColumn::Text(v) => {
                let mut any = false;
                for s in v.iter().flatten() {
                    let s = s.trim();
                    if s.is_empty() {
                        continue;
                    }
                    match s.parse::<f64>() {
                        Ok(x) if x.is_finite() => any = true,
                        _ => return false,
                    }
                }
                any
            }
        }
    }

    /// Any column as floats, never failing: empty, unparsable or non-finite cells become NaN.
    /// Used for extra columns only, which no computation reads.
    pub fn floats_lenient(&self, col: &RawColumn) -> Vec<f64> {
        let finite = |x: f64| if x.is_finite() { x } else { f64::NAN };
        match col {
            RawColumn::Text(v) => v
                .iter()
                .map(|s| {
                    s.as_deref()
                        .and_then(|s| s.trim().parse::<f64>().ok())
                        .map_or(f64::NAN, finite)
                })
                .collect(),
            RawColumn::Float(v) => v.iter().map(|x| x.map_or(f64::NAN, finite)).collect(),
            RawColumn::Int(v) => v.iter().map(|x| x.map_or(f64::NAN, |k| k as f64)).collect(),
        }
    }

    /// Text of every cell of a column (empty cells become `""`; numbers are printed).
    pub fn texts(col: &RawColumn) -> Vec<String> {
        match col {
            RawColumn::Text(v) => v.iter().map(|s| s.clone().unwrap_or_default()).collect(),
            RawColumn::Float(v) => v
                .iter()
                .map(|x| x.map(|x| x.to_string()).unwrap_or_default())
                .collect(),
            RawColumn::Int(v) => v
                .iter()
                .map(|x| x.map(|x| x.to_string()).unwrap_or_default())
                .collect(),
        }
    }
}

/// `x` as an integer if it is one exactly and fits in `i64`.
fn float_to_int(x: f64) -> Option<i64> {
    // 2^63 is exactly representable; the open upper bound keeps the cast exact.
    (x.is_finite() && x.fract() == 0.0 && x >= -(2f64.powi(63)) && x < 2f64.powi(63))
        .then_some(x as i64)
}

/// The first line of a polars message (later lines are hints about options we do not expose).
fn first_line(msg: &str) -> String {
    msg.lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or(msg)
        .trim()
        .to_owned()
}

/// Scans CSV records (RFC 4180 quoting, `,` separator, blank lines skipped, optional UTF-8 BOM)
/// and returns every record after the header (blank ones flagged), with its start line.
///
/// # Errors
/// [`IoError::RaggedLine`] for a record whose field count differs from the header's.
fn scan_csv(path: &Path, bytes: &[u8]) -> Result<Vec<Record>> {
    let bytes = bytes
        .strip_prefix(b"\xef\xbb\xbf".as_slice())
        .unwrap_or(bytes);
    let mut starts = Vec::new();
    let mut header_fields: Option<usize> = None;
    let (mut line, mut start_line) = (1usize, 1usize);
    let (mut fields, mut in_quotes, mut at_field_start, mut blank) = (1usize, false, true, true);
    let mut i = 0;
    let mut finish = |fields: usize, blank: bool, start_line: usize| -> Result<()> {
        match header_fields {
            // Blank lines before the header are not records.
            None if blank => {}
            None => header_fields = Some(fields),
            Some(_) if blank => starts.push(Record {
                line: start_line,
                blank: true,
            }),
            Some(expected) if fields != expected => {
                return Err(IoError::RaggedLine {
                    path: path.to_path_buf(),
                    row: starts.iter().filter(|r| !r.blank).count() + 1,
                    line: start_line,
                    found: fields,
                    expected,
                });
            }
            Some(_) => starts.push(Record {
                line: start_line,
                blank: false,
            }),
        }
        Ok(())
    };
    while i < bytes.len() {
        let b = bytes[i];
        if in_quotes {
            if b == b'"' {
                if bytes.get(i + 1) == Some(&b'"') {
                    i += 1;
                } else {
                    in_quotes = false;
                }
            } else if b == b'\n' {
                line += 1;
            }
        } else {
            match b {
                b'"' if at_field_start => in_quotes = true,
                b',' => {
                    fields += 1;
                    at_field_start = true;
                    blank = false;
                    i += 1;
                    continue;
                }
                b'\n' => {
                    finish(fields, blank, start_line)?;
                    line += 1;
                    start_line = line;
                    (fields, at_field_start, blank) = (1, true, true);
                    i += 1;
                    continue;
                }
                b'\r' => {}
                _ => {}
            }
            if b != b'\r' {
                blank = false;
            }
        }
        at_field_start = false;
        i += 1;
    }
    // The empty "record" after a final newline is no record at all.
    if !blank {
        finish(fields, blank, start_line)?;
    }
    Ok(starts)
}
