//! A tiny results table: ordered, named columns of `f64`, `i64` or `String`, in plain Rust.
//!
//! Experiments build [`Table`]s without touching polars; this module converts them to Parquet or
//! CSV (atomic writes), reads Parquet shards back, stacks shards, and prints Markdown.

use std::path::Path;

use polars::prelude::{Column as PlColumn, DataFrame, DataType, PolarsError};

use crate::atomic::write_frame;
use crate::error::{IoError, Result};
use crate::raw::Format;

/// One column of a [`Table`].
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Floating-point values (NaN allowed: e.g. an undefined metric).
    F64(Vec<f64>),
    /// Integers.
    I64(Vec<i64>),
    /// Text.
    Str(Vec<String>),
}

/// The type of a [`Column`] or [`Value`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnType {
    /// `f64`.
    F64,
    /// `i64`.
    I64,
    /// `String`.
    Str,
}

impl std::fmt::Display for ColumnType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ColumnType::F64 => "f64",
            ColumnType::I64 => "i64",
            ColumnType::Str => "string",
        })
    }
}

/// One cell, for building a table row by row with [`Table::push_row`].
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A float.
    F64(f64),
    /// An integer.
    I64(i64),
    /// Text.
    Str(String),
}

impl Value {
    /// Its type.
    pub fn column_type(&self) -> ColumnType {
        match self {
            Value::F64(_) => ColumnType::F64,
            Value::I64(_) => ColumnType::I64,
            Value::Str(_) => ColumnType::Str,
        }
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Self {
        Value::F64(x)
    }
}
impl From<i64> for Value {
    fn from(x: i64) -> Self {
        Value::I64(x)
    }
}
impl From<usize> for Value {
    fn from(x: usize) -> Self {
        Value::I64(i64::try_from(x).unwrap_or(i64::MAX))
    }
}
impl From<&str> for Value {
    fn from(x: &str) -> Self {
        Value::Str(x.to_owned())
    }
}
impl From<String> for Value {
    fn from(x: String) -> Self {
        Value::Str(x)
    }
}

impl From<Vec<f64>> for Column {
    fn from(v: Vec<f64>) -> Self {
        Column::F64(v)
    }
}
impl From<Vec<i64>> for Column {
    fn from(v: Vec<i64>) -> Self {
        Column::I64(v)
    }
}
impl From<Vec<String>> for Column {
    fn from(v: Vec<String>) -> Self {
        Column::Str(v)
    }
}
impl From<Vec<&str>> for Column {
    fn from(v: Vec<&str>) -> Self {
        Column::Str(v.into_iter().map(str::to_owned).collect())
    }
}

impl Column {
    /// Number of rows.
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::I64(v) => v.len(),
            Column::Str(v) => v.len(),
        }
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Its type.
    pub fn column_type(&self) -> ColumnType {
        match self {
            Column::F64(_) => ColumnType::F64,
            Column::I64(_) => ColumnType::I64,
            Column::Str(_) => ColumnType::Str,
        }
    }

    fn empty(ty: ColumnType) -> Column {
        match ty {
            ColumnType::F64 => Column::F64(Vec::new()),
            ColumnType::I64 => Column::I64(Vec::new()),
            ColumnType::Str => Column::Str(Vec::new()),
        }
    }

    fn cell(&self, i: usize) -> String {
        match self {
            Column::F64(v) => format_number(v[i]),
            Column::I64(v) => v[i].to_string(),
            Column::Str(v) => v[i].replace('|', "\\|").replace(['\n', '\r'], " "),
        }
    }

    /// Appends `other` (same type, checked by the caller).
    fn extend(&mut self, other: &Column) {
        match (self, other) {
            (Column::F64(a), Column::F64(b)) => a.extend_from_slice(b),
            (Column::I64(a), Column::I64(b)) => a.extend_from_slice(b),
            (Column::Str(a), Column::Str(b)) => a.extend_from_slice(b),
            _ => unreachable!("column types are checked before extending"),
        }
    }
}

/// Ordered named columns of equal length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    names: Vec<String>,
    columns: Vec<Column>,
}

impl Table {
    /// An empty table with no columns.
    pub fn new() -> Table {
        Table::default()
    }

    /// An empty table (no rows) with the given column names and types, to fill with
    /// [`Table::push_row`].
    ///
    /// # Errors
    /// [`IoError::DuplicateColumn`] if a name repeats.
    pub fn with_schema(schema: &[(&str, ColumnType)]) -> Result<Table> {
        let mut t = Table::new();
        for (name, ty) in schema {
            t.push_column(name, Column::empty(*ty))?;
        }
        Ok(t)
    }

    /// Adds a column (builder style).
    ///
    /// # Errors
    /// As [`Table::push_column`].
    pub fn with_column(mut self, name: &str, column: impl Into<Column>) -> Result<Table> {
        self.push_column(name, column)?;
        Ok(self)
    }

    /// Appends a column.
    ///
    /// # Errors
    /// [`IoError::DuplicateColumn`] if the name exists, [`IoError::LengthMismatch`] if the length
    /// differs from the table's row count.
    pub fn push_column(&mut self, name: &str, column: impl Into<Column>) -> Result<()> {
        let column = column.into();
        if self.names.iter().any(|n| n == name) {
            return Err(IoError::DuplicateColumn {
                path: "<table>".into(),
                column: name.to_owned(),
            });
        }
        if let Some(first) = self.columns.first()
            && first.len() != column.len()
        {
            return Err(IoError::LengthMismatch {
                column: name.to_owned(),
                expected: first.len(),
                found: column.len(),
            });
        }
        self.names.push(name.to_owned());
        self.columns.push(column);
        Ok(())
    }

    /// Appends one row; `row[j]` goes to column `j` and must have its type.
    ///
    /// # Errors
    /// [`IoError::Schema`] for a wrong number of cells or a wrong type.
    pub fn push_row(&mut self, row: &[Value]) -> Result<()> {
        if row.len() != self.columns.len() {
            return Err(IoError::Schema {
                message: format!(
                    "row has {} cells, the table has {} columns",
                    row.len(),
                    self.columns.len()
                ),
            });
        }
        for (j, (v, c)) in row.iter().zip(&self.columns).enumerate() {
            if v.column_type() != c.column_type() {
                return Err(IoError::Schema {
                    message: format!(
                        "column `{}` is {}, the row gives {}",
                        self.names[j],
                        c.column_type(),
                        v.column_type()
                    ),
                });
            }
        }
        for (v, c) in row.iter().zip(&mut self.columns) {
            match (c, v) {
                (Column::F64(a), Value::F64(x)) => a.push(*x),
                (Column::I64(a), Value::I64(x)) => a.push(*x),
                (Column::Str(a), Value::Str(x)) => a.push(x.clone()),
                _ => unreachable!("types checked above"),
            }
        }
        Ok(())
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.columns.first().map_or(0, Column::len)
    }

    /// Number of columns.
    pub fn n_columns(&self) -> usize {
        self.columns.len()
    }

    /// Column names in order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// `(name, type)` of every column.
    pub fn schema(&self) -> Vec<(&str, ColumnType)> {
        self.names
            .iter()
            .map(String::as_str)
            .zip(self.columns.iter().map(Column::column_type))
            .collect()
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|j| &self.columns[j])
    }

    /// A float column's values.
    pub fn f64(&self, name: &str) -> Option<&[f64]> {
        match self.column(name) {
            Some(Column::F64(v)) => Some(v),
            _ => None,
        }
    }

    /// An integer column's values.
    pub fn i64(&self, name: &str) -> Option<&[i64]> {
        match self.column(name) {
            Some(Column::I64(v)) => Some(v),
            _ => None,
        }
    }

    /// A text column's values.
    pub fn str(&self, name: &str) -> Option<&[String]> {
        match self.column(name) {
            Some(Column::Str(v)) => Some(v),
            _ => None,
        }
    }

    /// Stacks tables with identical schemas (same names, order and types) row-wise, e.g. the
    /// shards of a sweep. An empty slice gives an empty table.
    ///
    /// # Errors
    /// [`IoError::Schema`] naming the first table and column that differ.
    pub fn vstack(tables: &[Table]) -> Result<Table> {
        let Some(first) = tables.first() else {
            return Ok(Table::new());
        };
        let mut out = first.clone();
        for (k, t) in tables.iter().enumerate().skip(1) {
            if t.schema() != first.schema() {
                let show = |t: &Table| {
                    t.schema()
                        .iter()
                        .map(|(n, ty)| format!("{n}: {ty}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                return Err(IoError::Schema {
                    message: format!(
                        "table {} has columns [{}], table 1 has [{}]",
                        k + 1,
                        show(t),
                        show(first)
                    ),
                });
            }
            for (a, b) in out.columns.iter_mut().zip(&t.columns) {
                a.extend(b);
            }
        }
        Ok(out)
    }

    /// A GitHub-flavoured Markdown table. Numbers are right-aligned; floats have 4 significant
    /// digits (scientific notation outside $[10^{-3}, 10^{5})$), NaN prints as `NaN`.
    pub fn to_markdown(&self) -> String {
        let mut cells: Vec<Vec<String>> =
            vec![self.names.iter().map(|n| n.replace('|', "\\|")).collect()];
        for i in 0..self.n_rows() {
            cells.push(self.columns.iter().map(|c| c.cell(i)).collect());
        }
        let widths: Vec<usize> = (0..self.n_columns())
            .map(|j| {
                cells
                    .iter()
                    .map(|r| r[j].chars().count())
                    .max()
                    .unwrap_or(0)
                    .max(3)
            })
            .collect();
        let numeric: Vec<bool> = self
            .columns
            .iter()
            .map(|c| c.column_type() != ColumnType::Str)
            .collect();
        let mut out = String::new();
        let line = |out: &mut String, row: &[String]| {
            out.push('|');
            for (j, cell) in row.iter().enumerate() {
                let pad = widths[j] - cell.chars().count();
                if numeric[j] {
                    out.push_str(&format!(" {}{} |", " ".repeat(pad), cell));
                } else {
                    out.push_str(&format!(" {}{} |", cell, " ".repeat(pad)));
                }
            }
            out.push('\n');
        };
        line(&mut out, &cells[0]);
        out.push('|');
        for j in 0..self.n_columns() {
            let dashes = "-".repeat(widths[j] - 1);
            out.push_str(&if numeric[j] {
                format!(" {dashes}: |")
            } else {
                format!(" {dashes}- |")
            });
        }
        out.push('\n');
        for row in &cells[1..] {
            line(&mut out, row);
        }
        out
    }

    /// Writes by extension (`.csv` or `.parquet`), atomically.
    ///
    /// # Errors
    /// [`IoError::UnsupportedExtension`] or an I/O / encoding error.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.write_as(path, Format::from_path(path)?)
    }

    /// Writes a Parquet file atomically (any extension).
    ///
    /// # Errors
    /// An I/O or encoding error naming the file.
    pub fn write_parquet(&self, path: impl AsRef<Path>) -> Result<()> {
        self.write_as(path.as_ref(), Format::Parquet)
    }

    /// Writes a CSV file atomically (any extension). NaN is written as `NaN`.
    ///
    /// # Errors
    /// An I/O or encoding error naming the file.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<()> {
        self.write_as(path.as_ref(), Format::Csv)
    }

    fn write_as(&self, path: &Path, format: Format) -> Result<()> {
        let cols = self
            .names
            .iter()
            .zip(&self.columns)
            .map(|(n, c)| match c {
                Column::F64(v) => PlColumn::new(n.as_str().into(), v),
                Column::I64(v) => PlColumn::new(n.as_str().into(), v),
                Column::Str(v) => PlColumn::new(n.as_str().into(), v),
            })
            .collect();
        let mut df = DataFrame::new(self.n_rows(), cols).map_err(|e| IoError::Format {
            path: path.to_path_buf(),
            action: "building the table".into(),
            message: e.to_string(),
        })?;
        write_frame(path, format, &mut df)
    }

    /// Reads a Parquet file written by [`Table::write_parquet`] (or any Parquet file whose
    /// columns are floats, integers or strings: floats become `F64`, integers `I64`, everything
    /// else is cast to text). A float null reads as NaN, a string null as `""`.
    ///
    /// # Errors
    /// An I/O or format error naming the file; [`IoError::WrongType`] for an integer column with
    /// nulls.
    pub fn read_parquet(path: impl AsRef<Path>) -> Result<Table> {
        let path = path.as_ref();
        let fail = |action: &str, e: PolarsError| IoError::Format {
            path: path.to_path_buf(),
            action: action.to_owned(),
            message: e.to_string(),
        };
        let df = crate::raw::read_parquet_frame(path, None)?;
        let mut t = Table::new();
        for col in df.columns() {
            let name = col.name().to_string();
            let fail = |e| fail(&format!("reading column `{name}`"), e);
            let dtype = col.dtype().clone();
            let c = if dtype.is_float() {
                let c = col.cast(&DataType::Float64).map_err(fail)?;
                Column::F64(
                    c.f64()
                        .map_err(fail)?
                        .iter()
                        .map(|x| x.unwrap_or(f64::NAN))
                        .collect(),
                )
            } else if dtype.is_integer() {
                let c = col.cast(&DataType::Int64).map_err(fail)?;
                let v: Option<Vec<i64>> = c.i64().map_err(fail)?.iter().collect();
                Column::I64(v.ok_or_else(|| IoError::WrongType {
                    path: path.to_path_buf(),
                    column: name.clone(),
                    dtype: "integer with nulls".into(),
                    expected: "integers without nulls".into(),
                })?)
            } else {
                let c = col.cast(&DataType::String).map_err(fail)?;
                Column::Str(
                    c.str()
                        .map_err(fail)?
                        .iter()
                        .map(|s| s.unwrap_or_default().to_owned())
                        .collect(),
                )
            };
            t.push_column(&name, c).map_err(|e| match e {
                IoError::DuplicateColumn { column, .. } => IoError::DuplicateColumn {
                    path: path.to_path_buf(),
                    column,
                },
                other => other,
            })?;
        }
        Ok(t)
    }
}

/// Formats a float with 4 significant digits, trailing zeros trimmed (`0.25`, `1.235`, `1235`),
/// scientific notation for magnitudes below $10^{-3}$ or from $10^5$ (`1.5e-4`), `NaN`, `inf`.
pub fn format_number(x: f64) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    // Round to 4 significant digits first so that e.g. 99999.6 is judged after rounding.
    let exp = a.log10().floor() as i32;
    if !(1e-3..1e5).contains(&a) || exp >= 5 {
        let s = format!("{x:.3e}");
        // "1.500e-4" -> "1.5e-4"
        return match s.split_once('e') {
            Some((m, e)) => {
                let m = if m.contains('.') {
                    m.trim_end_matches('0').trim_end_matches('.')
                } else {
                    m
                };
                format!("{m}e{e}")
            }
            None => s,
        };
    }
    let decimals = (3 - exp).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}
