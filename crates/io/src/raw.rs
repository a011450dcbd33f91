//! Reading a CSV or Parquet file into typed columns, with exact error locations and bounded
//! memory.
//!
//! The caller says per column what it needs ([`Plan`]): a float, an integer, "find out"
//! ([`Plan::Auto`]: a number column or a text label), or nothing ([`Plan::Skip`]: not read,
//! not checked). Cells are parsed straight into `f64`/`i64` vectors.
//!
//! CSV is parsed here, streaming, by a small RFC 4180 reader (quotes, `""` escapes, CRLF,
//! blank lines, a UTF-8 BOM): the file is never held in memory as a whole nor as text cells,
//! so the peak memory of reading a log is about the size of its parsed columns (8 bytes per
//! numeric cell), well below the file size for typical logs. Parsing ourselves also gives exact
//! line numbers, rejects ragged records (polars pads them with nulls, i.e. silently "missing")
//! and duplicate header names (polars renames the second `x` to `x_duplicated_0`). A label
//! column ([`Plan::Auto`] that turns out not to be numeric) is collected by a second pass over
//! the file, so number columns never keep their text. Parquet columns are read by polars (only
//! the planned ones) and converted one at a time, each polars column dropped once converted.

use std::io::{BufRead, BufReader, Read};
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

/// What to make of one column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Plan {
    /// Finite floats; an empty cell (Parquet null) becomes NaN; NaN/inf text or values and
    /// non-numbers are errors.
    Float,
    /// Integers (`3.0` accepted); an empty cell, a fraction or an out-of-range value is an
    /// error.
    Int,
    /// Numbers if every non-empty cell is a finite number (and one is non-empty), stored like
    /// [`Plan::Float`] but never failing (a non-finite Parquet value becomes NaN); text otherwise.
    Auto,
    /// Not read.
    Skip,
}

/// One column as read.
#[derive(Clone, Debug)]
pub(crate) enum RawColumn {
    /// Floats; NaN = empty cell (every other value is finite for [`Plan::Float`]).
    Floats(Vec<f64>),
    /// Integers, every cell present.
    Ints(Vec<i64>),
    /// Text (empty cells are `""`).
    Text(Vec<String>),
}

/// What to read: the plan per column name and the columns that must exist.
pub(crate) struct Spec<'a> {
    pub plan: &'a dyn Fn(&str) -> Plan,
    pub required: &'a [&'a str],
}

/// Start line of every data row of a CSV file, stored compactly: the rows where the line is
/// not the previous row's line + 1 (after a blank line or a quoted newline).
#[derive(Clone, Debug, Default)]
pub(crate) struct LineMap {
    /// `(row, line)`: from `row` on, row `r` starts on line `line + (r - row)`.
    breaks: Vec<(usize, usize)>,
}

impl LineMap {
    fn push(&mut self, row: usize, line: usize) {
        match self.breaks.last() {
            Some(&(r, l)) if l + (row - r) == line => {}
            _ => self.breaks.push((row, line)),
        }
    }

    /// The line of 0-based data row `row`.
    pub fn line(&self, row: usize) -> Option<usize> {
        let k = self.breaks.partition_point(|&(r, _)| r <= row);
        let (r, l) = *self.breaks.get(k.checked_sub(1)?)?;
        Some(l + (row - r))
    }
}

/// A file read into named columns, before the log's own validation.
#[derive(Clone, Debug)]
pub(crate) struct RawTable {
    pub path: PathBuf,
    pub n_rows: usize,
    /// The planned (not skipped) columns, in file order.
    pub columns: Vec<(String, RawColumn)>,
    /// Every column name of the file, for messages.
    pub all_names: Vec<String>,
    /// CSV only: the line on which each data row starts.
    pub lines: Option<LineMap>,
}

impl RawTable {
    /// Reads `path` (format by extension) as `spec` says.
    pub fn read(path: &Path, spec: &Spec<'_>) -> Result<RawTable> {
        match Format::from_path(path)? {
            Format::Csv => read_csv(path, spec),
            Format::Parquet => read_parquet(path, spec),
        }
    }

    /// The column called `name`, if it was read.
    pub fn get(&self, name: &str) -> Option<&RawColumn> {
        self.columns.iter().find(|(n, _)| n == name).map(|(_, c)| c)
    }

    /// Removes and returns the column called `name`, if it was read.
    pub fn take(&mut self, name: &str) -> Option<RawColumn> {
        let j = self.columns.iter().position(|(n, _)| n == name)?;
        Some(self.columns.remove(j).1)
    }

    /// [`IoError::MissingColumn`] for `name`.
    pub fn missing(&self, name: &str) -> IoError {
        missing_column(&self.path, name, &self.all_names)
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

    /// CSV line number of 0-based row `i`, when known.
    pub fn line(&self, i: usize) -> Option<usize> {
        self.lines.as_ref().and_then(|l| l.line(i))
    }
}

fn missing_column(path: &Path, name: &str, names: &[String]) -> IoError {
    IoError::MissingColumn {
        path: path.to_path_buf(),
        column: name.to_owned(),
        found: names.join(", "),
    }
}

fn check_header(path: &Path, names: &[String], required: &[&str]) -> Result<()> {
    for (j, n) in names.iter().enumerate() {
        if names[..j].contains(n) {
            return Err(IoError::DuplicateColumn {
                path: path.to_path_buf(),
                column: n.clone(),
            });
        }
    }
    for r in required {
        if !names.iter().any(|n| n == r) {
            return Err(missing_column(path, r, names));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Cell parsing (CSV text and Parquet string columns).

/// Where a cell is, lazily (only built for an error).
struct Loc<'a> {
    path: &'a Path,
    row: usize,
    line: Option<usize>,
    column: &'a str,
}

impl Loc<'_> {
    fn at(&self) -> CellLocation {
        CellLocation {
            path: self.path.to_path_buf(),
            row: self.row + 1,
            column: self.column.to_owned(),
            line: self.line,
        }
    }
}

/// Text as shown in a one-line message: control characters escaped, at most 60 characters.
pub(crate) fn shown(s: &str) -> String {
    let e: String = s.escape_debug().collect();
    if e.chars().count() > 60 {
        format!("{}...", e.chars().take(57).collect::<String>())
    } else {
        e
    }
}

/// A float cell: `Ok(NaN)` for an empty one.
fn parse_float(text: &str, loc: &Loc<'_>) -> Result<f64> {
    let s = text.trim();
    if s.is_empty() {
        return Ok(f64::NAN);
    }
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(_) => Err(IoError::NotFinite {
            at: loc.at(),
            text: shown(s),
        }),
        Err(_) => Err(IoError::NotANumber {
            at: loc.at(),
            text: shown(s),
        }),
    }
}

/// An integer cell; empty is an error. `3.0` is accepted (pandas writes integer ids as floats).
fn parse_int(text: &str, loc: &Loc<'_>) -> Result<i64> {
    let s = text.trim();
    if s.is_empty() {
        return Err(IoError::EmptyCell { at: loc.at() });
    }
    if let Ok(k) = s.parse::<i64>() {
        return Ok(k);
    }
    // Digits only (with a sign) that did not fit: out of range, not "not an integer".
    let digits = s.strip_prefix(['-', '+']).unwrap_or(s);
    if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(out_of_range(loc.at(), s));
    }
    match s.parse::<f64>() {
        Ok(x) => float_to_int(x, loc.at(), s),
        Err(_) => Err(IoError::NotAnInteger {
            at: loc.at(),
            text: shown(s),
        }),
    }
}

fn out_of_range(at: CellLocation, text: &str) -> IoError {
    IoError::IntegerOutOfRange {
        at,
        text: shown(text),
        min: i64::MIN,
        max: i64::MAX,
    }
}

/// `x` as an integer if it is one exactly and fits in `i64`.
fn float_to_int(x: f64, at: CellLocation, text: &str) -> Result<i64> {
    if !x.is_finite() || x.fract() != 0.0 {
        return Err(IoError::NotAnInteger {
            at,
            text: text.to_owned(),
        });
    }
    // 2^63 is exactly representable; the open upper bound keeps the cast exact.
    if x >= -(2f64.powi(63)) && x < 2f64.powi(63) {
        Ok(x as i64)
    } else {
        Err(out_of_range(at, text))
    }
}

/// Whether a cell of an [`Plan::Auto`] column is compatible with a number column.
fn auto_numeric(text: &str) -> Option<f64> {
    let s = text.trim();
    if s.is_empty() {
        return Some(f64::NAN);
    }
    s.parse::<f64>().ok().filter(|x| x.is_finite())
}

// ---------------------------------------------------------------------------------------------
// CSV.

/// One CSV record: its fields' bytes, concatenated, and their end offsets.
#[derive(Default)]
struct RecordBuf {
    bytes: Vec<u8>,
    ends: Vec<usize>,
    /// A quote was seen (so even an empty single field is a record, not a blank line).
    quoted: bool,
}

impl RecordBuf {
    fn len(&self) -> usize {
        self.ends.len()
    }
    fn field(&self, j: usize) -> &[u8] {
        let start = if j == 0 { 0 } else { self.ends[j - 1] };
        &self.bytes[start..self.ends[j]]
    }
    fn is_blank(&self) -> bool {
        self.ends.len() == 1 && self.bytes.is_empty() && !self.quoted
    }
    fn clear(&mut self) {
        self.bytes.clear();
        self.ends.clear();
        self.quoted = false;
    }
}

/// Streams the records of a CSV file: `on_record(line, record)` for every non-blank record
/// (the header included), in order. The reader's state machine handles RFC 4180 quoting
/// (a quote opens a quoted part only at the start of a field; `""` inside is a quote), drops
/// `\r` outside quotes, and strips a leading UTF-8 BOM.
fn stream_records(
    path: &Path,
    mut on_record: impl FnMut(usize, &RecordBuf) -> Result<()>,
) -> Result<()> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        FieldStart,
        Unquoted,
        Quoted,
        /// A quote inside a quoted part: either the first of `""` or its end.
        QuoteInQuoted,
    }
    let file = std::fs::File::open(path).map_err(|e| IoError::Io {
        path: path.to_path_buf(),
        action: "opening".into(),
        error: e,
    })?;
    let read_err = |e| IoError::Io {
        path: path.to_path_buf(),
        action: "reading".into(),
        error: e,
    };
    let mut reader = BufReader::with_capacity(1 << 20, file);
    let mut rec = RecordBuf::default();
    let (mut state, mut line, mut start_line) = (State::FieldStart, 1usize, 1usize);
    let mut first = true;
    loop {
        let buf = reader.fill_buf().map_err(read_err)?;
        if buf.is_empty() {
            break;
        }
        let mut bytes = buf;
        if first {
            first = false;
            if let Some(rest) = bytes.strip_prefix(b"\xef\xbb\xbf".as_slice()) {
                bytes = rest;
            }
        }
        let n_consumed = buf.len();
        for &b in bytes {
            if state == State::QuoteInQuoted {
                if b == b'"' {
                    rec.bytes.push(b'"');
                    state = State::Quoted;
                    continue;
                }
                state = State::Unquoted;
            }
            match state {
                State::Quoted => {
                    if b == b'"' {
                        state = State::QuoteInQuoted;
                    } else {
                        if b == b'\n' {
                            line += 1;
                        }
                        rec.bytes.push(b);
                    }
                }
                _ => match b {
                    b'"' if state == State::FieldStart => {
                        rec.quoted = true;
                        state = State::Quoted;
                    }
                    b',' => {
                        rec.ends.push(rec.bytes.len());
                        state = State::FieldStart;
                    }
                    b'\n' => {
                        rec.ends.push(rec.bytes.len());
                        if !rec.is_blank() {
                            on_record(start_line, &rec)?;
                        }
                        rec.clear();
                        line += 1;
                        start_line = line;
                        state = State::FieldStart;
                    }
                    b'\r' => {}
                    _ => {
                        rec.bytes.push(b);
                        state = State::Unquoted;
                    }
                },
            }
        }
        reader.consume(n_consumed);
    }
    // A last record without a final newline (an unterminated quote ends with the file).
    if !(rec.bytes.is_empty() && rec.ends.is_empty() && !rec.quoted) {
        rec.ends.push(rec.bytes.len());
        if !rec.is_blank() {
            on_record(start_line, &rec)?;
        }
    }
    Ok(())
}

/// A column being filled by the first pass.
enum Builder {
    Floats(Vec<f64>),
    Ints(Vec<i64>),
    /// [`Plan::Auto`] so far numeric; `any` = a non-empty cell was seen.
    Auto {
        values: Vec<f64>,
        any: bool,
    },
    /// [`Plan::Auto`] that met text: collected by the second pass.
    Text,
    Skip,
}

fn read_csv(path: &Path, spec: &Spec<'_>) -> Result<RawTable> {
    let mut names: Option<Vec<String>> = None;
    let mut builders: Vec<Builder> = Vec::new();
    let mut lines = LineMap::default();
    let mut n_rows = 0usize;
    stream_records(path, |line, rec| {
        if names.is_none() {
            // Names are shown in messages: control characters (a quoted newline) are escaped.
            let header: Vec<String> = (0..rec.len())
                .map(|j| {
                    let name = String::from_utf8_lossy(rec.field(j));
                    if name.chars().any(char::is_control) {
                        name.escape_debug().collect()
                    } else {
                        name.into_owned()
                    }
                })
                .collect();
            check_header(path, &header, spec.required)?;
            builders = header
                .iter()
                .map(|n| match (spec.plan)(n) {
                    Plan::Float => Builder::Floats(Vec::new()),
                    Plan::Int => Builder::Ints(Vec::new()),
                    Plan::Auto => Builder::Auto {
                        values: Vec::new(),
                        any: false,
                    },
                    Plan::Skip => Builder::Skip,
                })
                .collect();
            names = Some(header);
            return Ok(());
        }
        let Some(names) = names.as_ref() else {
            return Ok(());
        };
        if rec.len() != names.len() {
            return Err(IoError::RaggedLine {
                path: path.to_path_buf(),
                row: n_rows + 1,
                line,
                found: rec.len(),
                expected: names.len(),
            });
        }
        for (j, b) in builders.iter_mut().enumerate() {
            if matches!(b, Builder::Skip | Builder::Text) {
                continue;
            }
            let raw = rec.field(j);
            let text = String::from_utf8_lossy(raw);
            let loc = Loc {
                path,
                row: n_rows,
                line: Some(line),
                column: &names[j],
            };
            match b {
                Builder::Floats(v) => v.push(parse_float(&text, &loc)?),
                Builder::Ints(v) => v.push(parse_int(&text, &loc)?),
                Builder::Auto { values, any } => match auto_numeric(&text) {
                    Some(x) => {
                        *any |= !x.is_nan();
                        values.push(x);
                    }
                    None => *b = Builder::Text,
                },
                Builder::Text | Builder::Skip => {}
            }
        }
        lines.push(n_rows, line);
        n_rows += 1;
        Ok(())
    })?;
    let Some(names) = names else {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message: "the file is empty (no header line)".into(),
        });
    };
    // Second pass: the text of label columns only.
    let text_cols: Vec<usize> = builders
        .iter()
        .enumerate()
        .filter(|(_, b)| matches!(b, Builder::Text))
        .map(|(j, _)| j)
        .collect();
    let mut texts: Vec<Vec<String>> = vec![Vec::new(); text_cols.len()];
    if !text_cols.is_empty() {
        let mut header = true;
        stream_records(path, |_, rec| {
            if std::mem::take(&mut header) {
                return Ok(());
            }
            for (k, &j) in text_cols.iter().enumerate() {
                if let Some(raw) = (j < rec.len()).then(|| rec.field(j)) {
                    texts[k].push(String::from_utf8_lossy(raw).into_owned());
                }
            }
            Ok(())
        })?;
        if texts.iter().any(|t| t.len() != n_rows) {
            return Err(IoError::Format {
                path: path.to_path_buf(),
                action: "reading".into(),
                message: "the file changed while it was read".into(),
            });
        }
    }
    let mut texts = texts.into_iter();
    let mut columns = Vec::new();
    for (name, b) in names.iter().zip(builders) {
        let col = match b {
            Builder::Floats(v) => RawColumn::Floats(v),
            Builder::Ints(v) => RawColumn::Ints(v),
            Builder::Auto { values, any: true } => RawColumn::Floats(values),
            // No number in it at all: a label of empty strings.
            Builder::Auto { any: false, .. } => RawColumn::Text(vec![String::new(); n_rows]),
            Builder::Text => RawColumn::Text(texts.next().unwrap_or_default()),
            Builder::Skip => continue,
        };
        columns.push((name.clone(), col));
    }
    Ok(RawTable {
        path: path.to_path_buf(),
        n_rows,
        columns,
        all_names: names,
        lines: Some(lines),
    })
}

// ---------------------------------------------------------------------------------------------
// Parquet.

/// The first line of a polars message (later lines are hints about options we do not expose).
pub(crate) fn first_line(msg: &str) -> String {
    msg.lines()
        .find(|l| !l.trim().is_empty())
        .unwrap_or(msg)
        .trim()
        .to_owned()
}

/// Runs a polars call on untrusted bytes, turning a panic inside polars (a corrupt file can
/// trigger one) into an error.
pub(crate) fn guarded<T>(f: impl FnOnce() -> PolarsResult<T>) -> std::result::Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(first_line(&e.to_string())),
        Err(_) => Err("the file is corrupt (the Parquet decoder gave up)".into()),
    }
}

/// Reads a whole Parquet file, projected on `columns` when given.
pub(crate) fn read_parquet_frame(path: &Path, columns: Option<Vec<String>>) -> Result<DataFrame> {
    let bytes = std::fs::read(path).map_err(|e| IoError::Io {
        path: path.to_path_buf(),
        action: "reading".into(),
        error: e,
    })?;
    let bytes = polars_buffer::Buffer::from(bytes);
    // Guarded too: the header parser is polars' own.
    guarded(|| Ok(crate::parquet_pages::check(&bytes)))
        .and_then(|checked| checked)
        .map_err(|message| IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message,
        })?;
    let reader = std::io::Cursor::new(bytes);
    let df = guarded(move || ParquetReader::new(reader).with_columns(columns).finish()).map_err(
        |message| IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message,
        },
    )?;
    // Polars does not check that the decoded columns agree in length: a corrupt page can
    // decode to fewer values than the row count of its row group (seen in fuzzing: an empty
    // `run` column in a 5-row table). Every reader indexes columns by row, so refuse it here.
    let n_rows = df.height();
    if let Some(col) = df.columns().iter().find(|c| c.len() != n_rows) {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message: format!(
                "the file is corrupt (column `{}` has {} values for {n_rows} rows)",
                col.name(),
                col.len()
            ),
        });
    }
    Ok(df)
}

/// The column names of a Parquet file (from its footer).
pub(crate) fn parquet_names(path: &Path) -> Result<Vec<String>> {
    let mut file = std::fs::File::open(path).map_err(|e| IoError::Io {
        path: path.to_path_buf(),
        action: "opening".into(),
        error: e,
    })?;
    // Reading the footer only; a file too short to have one is not Parquet.
    let mut magic = [0u8; 4];
    if file.read_exact(&mut magic).is_err() || &magic != b"PAR1" {
        return Err(IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message: "not a Parquet file (no `PAR1` magic at its start)".into(),
        });
    }
    let file = std::fs::File::open(path).map_err(|e| IoError::Io {
        path: path.to_path_buf(),
        action: "opening".into(),
        error: e,
    })?;
    let schema =
        guarded(move || ParquetReader::new(file).schema()).map_err(|message| IoError::Format {
            path: path.to_path_buf(),
            action: "reading".into(),
            message,
        })?;
    Ok(schema.iter_names().map(|n| n.to_string()).collect())
}

fn read_parquet(path: &Path, spec: &Spec<'_>) -> Result<RawTable> {
    let names = parquet_names(path)?;
    check_header(path, &names, spec.required)?;
    let wanted: Vec<String> = names
        .iter()
        .filter(|n| (spec.plan)(n) != Plan::Skip)
        .cloned()
        .collect();
    let df = read_parquet_frame(path, Some(wanted))?;
    let n_rows = df.height();
    let cols = df.into_columns();
    let mut columns = Vec::with_capacity(cols.len());
    for col in cols {
        let name = col.name().to_string();
        let converted = convert(path, &name, (spec.plan)(&name), col)?;
        columns.push((name, converted));
    }
    Ok(RawTable {
        path: path.to_path_buf(),
        n_rows,
        columns,
        all_names: names,
        lines: None,
    })
}

type PlColumn = polars::prelude::Column;

/// Converts one polars column according to its plan; the polars column is dropped on return.
fn convert(path: &Path, name: &str, plan: Plan, col: PlColumn) -> Result<RawColumn> {
    let fail = |e: PolarsError| IoError::Format {
        path: path.to_path_buf(),
        action: format!("reading column `{name}`"),
        message: first_line(&e.to_string()),
    };
    let loc = |row: usize| Loc {
        path,
        row,
        line: None,
        column: name,
    };
    let dtype = col.dtype().clone();
    match plan {
        Plan::Skip => Ok(RawColumn::Floats(Vec::new())),
        Plan::Float | Plan::Auto if dtype.is_float() => {
            let c = col.cast(&DataType::Float64).map_err(fail)?;
            let mut out = Vec::with_capacity(c.len());
            for (i, x) in c.f64().map_err(fail)?.iter().enumerate() {
                out.push(match x {
                    None => f64::NAN,
                    Some(x) if x.is_finite() => x,
                    Some(_) if plan == Plan::Auto => f64::NAN,
                    Some(x) => {
                        return Err(IoError::NotFinite {
                            at: loc(i).at(),
                            text: x.to_string(),
                        });
                    }
                });
            }
            Ok(RawColumn::Floats(out))
        }
        Plan::Float | Plan::Auto if dtype.is_integer() => {
            let c = col.cast(&DataType::Float64).map_err(fail)?;
            Ok(RawColumn::Floats(
                c.f64()
                    .map_err(fail)?
                    .iter()
                    .map(|x| x.unwrap_or(f64::NAN))
                    .collect(),
            ))
        }
        Plan::Int if dtype.is_integer() => {
            let c = col
                .strict_cast(&DataType::Int64)
                .map_err(|_| out_of_range(loc(0).at(), &format!("a value of type {dtype}")))?;
            c.i64()
                .map_err(fail)?
                .iter()
                .enumerate()
                .map(|(i, x)| x.ok_or_else(|| IoError::EmptyCell { at: loc(i).at() }))
                .collect::<Result<Vec<_>>>()
                .map(RawColumn::Ints)
        }
        Plan::Int if dtype.is_float() => {
            let c = col.cast(&DataType::Float64).map_err(fail)?;
            c.f64()
                .map_err(fail)?
                .iter()
                .enumerate()
                .map(|(i, x)| match x {
                    None => Err(IoError::EmptyCell { at: loc(i).at() }),
                    Some(x) => float_to_int(x, loc(i).at(), &x.to_string()),
                })
                .collect::<Result<Vec<_>>>()
                .map(RawColumn::Ints)
        }
        _ => {
            let c = col.cast(&DataType::String).map_err(fail)?;
            let s = c.str().map_err(fail)?;
            match plan {
                Plan::Float => s
                    .iter()
                    .enumerate()
                    .map(|(i, t)| parse_float(t.unwrap_or(""), &loc(i)))
                    .collect::<Result<Vec<_>>>()
                    .map(RawColumn::Floats),
                Plan::Int => s
                    .iter()
                    .enumerate()
                    .map(|(i, t)| parse_int(t.unwrap_or(""), &loc(i)))
                    .collect::<Result<Vec<_>>>()
                    .map(RawColumn::Ints),
                _ => {
                    let nums: Option<Vec<f64>> =
                        s.iter().map(|t| auto_numeric(t.unwrap_or(""))).collect();
                    match nums {
                        Some(v) if v.iter().any(|x| !x.is_nan()) => Ok(RawColumn::Floats(v)),
                        _ => Ok(RawColumn::Text(
                            s.iter().map(|t| t.unwrap_or("").to_owned()).collect(),
                        )),
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_map_follows_breaks() {
        let mut m = LineMap::default();
        for (row, line) in [(0, 2), (1, 3), (2, 5), (3, 6), (4, 9)] {
            m.push(row, line);
        }
        let got: Vec<_> = (0..5).map(|r| m.line(r).unwrap()).collect();
        assert_eq!(got, vec![2, 3, 5, 6, 9]);
        assert_eq!(m.breaks.len(), 3);
    }

    #[test]
    fn integers_out_of_range_are_called_so() {
        let loc = Loc {
            path: Path::new("f.csv"),
            row: 0,
            line: Some(2),
            column: "run",
        };
        for s in ["99999999999999999999", "-99999999999999999999", "1e30"] {
            let e = parse_int(s, &loc).unwrap_err();
            assert!(matches!(e, IoError::IntegerOutOfRange { .. }), "{s}: {e:?}");
            assert!(e.to_string().contains("out of range"), "{e}");
        }
        assert!(matches!(
            parse_int("2.5", &loc).unwrap_err(),
            IoError::NotAnInteger { .. }
        ));
        assert_eq!(parse_int(" 3.0 ", &loc).unwrap(), 3);
        assert_eq!(parse_int("-9223372036854775808", &loc).unwrap(), i64::MIN);
    }
}
