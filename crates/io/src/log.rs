//! The robot log of SPEC §6: one row per sample, validated on load (format: see [`Log`]).

use std::collections::{BTreeMap, HashSet};
use std::ops::Range;
use std::path::{Path, PathBuf};

use polars::prelude::{Column as PlColumn, DataFrame};

use crate::atomic::write_frame;
use crate::error::{IoError, Result};
use crate::raw::{Format, LineMap, Plan, RawColumn, RawTable, Spec};

/// Relative tolerance of each within-block time step around the inferred sample period
/// (0.25: a 0.05 s log accepts steps in [0.0375, 0.0625] s). Real timestamps jitter by a few
/// percent (DRIVE rawlog files: 0.0477–0.0520 s around 0.05 s); a skipped sample doubles the step.
pub const PERIOD_TOLERANCE: f64 = 0.25;

/// Largest plausible sample period (s). A robot log sampled more slowly than this cannot be
/// used for multi-step prediction of actuator dynamics; a median step above it almost always
/// means `t` is in milliseconds (a 10 Hz log in ms has a step of 100).
pub const MAX_SAMPLE_PERIOD: f64 = 10.0;

/// Smallest plausible sample period (s): 10 kHz. Below it, `t` is likely in minutes or hours.
pub const MIN_SAMPLE_PERIOD: f64 = 1e-4;

/// Options of [`Log::read_with`].
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Columns to leave out (not stored, not checked). Required columns are always read.
    pub skip: Vec<String>,
}

/// [`IoError::ImplausiblePeriod`] unless `period` lies in
/// [[`MIN_SAMPLE_PERIOD`], [`MAX_SAMPLE_PERIOD`]], with the likely cause.
fn check_plausible_period(path: &Path, period: f64) -> Result<()> {
    let hint = if period > MAX_SAMPLE_PERIOD {
        if (20.0..=1000.0).contains(&period) {
            "is `t` in milliseconds? `t` must be in seconds"
        } else if period > 1000.0 {
            "is `t` in microseconds or nanoseconds? `t` must be in seconds"
        } else {
            "a log this sparse cannot show actuator dynamics; is `t` in seconds?"
        }
    } else if period < MIN_SAMPLE_PERIOD {
        "is `t` in minutes or hours? `t` must be in seconds"
    } else {
        return Ok(());
    };
    Err(IoError::ImplausiblePeriod {
        path: path.to_path_buf(),
        period: round_sig(period),
        hint: hint.to_owned(),
    })
}

/// The required columns, in file order.
pub const REQUIRED_COLUMNS: [&str; 6] = ["run", "t", "v_cmd", "omega_cmd", "v", "omega"];

/// Optional columns with a fixed meaning.
pub const OPTIONAL_COLUMNS: [&str; 5] = ["segment", "vertex", "x", "y", "theta"];

/// Number of missing (empty) values per numeric column.
///
/// Every numeric column of the log has an entry (zero when complete), so a report can list
/// them all; `Display` prints only the non-zero ones.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MissingCounts(pub BTreeMap<String, usize>);

impl MissingCounts {
    /// Missing values in `column` (0 if the column is complete or absent).
    pub fn get(&self, column: &str) -> usize {
        self.0.get(column).copied().unwrap_or(0)
    }

    /// Total over all columns.
    pub fn total(&self) -> usize {
        self.0.values().sum()
    }

    /// `(column, count)` pairs in name order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, usize)> {
        self.0.iter().map(|(k, v)| (k.as_str(), *v))
    }
}

impl std::fmt::Display for MissingCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self
            .iter()
            .filter(|(_, n)| *n > 0)
            .map(|(k, n)| format!("{k}: {n}"))
            .collect();
        if parts.is_empty() {
            write!(f, "none")
        } else {
            write!(f, "{}", parts.join(", "))
        }
    }
}

/// A maximal range of rows whose samples are contiguous in time (one run, one segment).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Block {
    /// The run.
    pub run: i64,
    /// The segment, when the log has a `segment` column.
    pub segment: Option<i64>,
    /// Row indices (0-based, half-open) into every column of the log.
    pub rows: Range<usize>,
}

impl Block {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the block has no sample (never true for blocks of a [`Log`]).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// This block's part of a column of the log: `block.slice(&log.omega)`.
    ///
    /// # Panics
    /// If `column` is shorter than the block's end (a column of another log).
    pub fn slice<'a, T>(&self, column: &'a [T]) -> &'a [T] {
        &column[self.rows.clone()]
    }
}

/// The columns of a log before validation: build one in memory (e.g. from a simulation) and turn
/// it into a [`Log`] with [`Log::from_columns`].
#[derive(Clone, Debug, Default)]
pub struct LogColumns {
    /// Run id per sample.
    pub run: Vec<i64>,
    /// Time (s).
    pub t: Vec<f64>,
    /// Speed command (m/s).
    pub v_cmd: Vec<f64>,
    /// Turn-rate command (rad/s).
    pub omega_cmd: Vec<f64>,
    /// Measured speed (m/s); NaN = missing.
    pub v: Vec<f64>,
    /// Measured turn rate (rad/s); NaN = missing.
    pub omega: Vec<f64>,
    /// Segment id per sample.
    pub segment: Option<Vec<i64>>,
    /// Path vertex per sample.
    pub vertex: Option<Vec<i64>>,
    /// Position x (m).
    pub x: Option<Vec<f64>>,
    /// Position y (m).
    pub y: Option<Vec<f64>>,
    /// Heading (rad).
    pub theta: Option<Vec<f64>>,
    /// Text label columns (never read by learners).
    pub labels: BTreeMap<String, Vec<String>>,
    /// Other numeric columns, kept as they are.
    pub extras: BTreeMap<String, Vec<f64>>,
}

/// A validated robot log of SPEC §6: one row per sample.
///
/// # Columns
///
/// | column | type | required | empty cell |
/// |---|---|---|---|
/// | `run` | integer | yes | error |
/// | `t` (s) | number | yes | error |
/// | `v_cmd`, `omega_cmd` (m/s, rad/s) | number | yes | missing (NaN), counted |
/// | `v`, `omega` (m/s, rad/s) | number | yes | missing (NaN), counted |
/// | `segment` | integer | no | error |
/// | `vertex` | integer | no | error |
/// | `x`, `y` (m), `theta` (rad) | number | no | missing (NaN), counted |
/// | any other column | number → [`Log::extras`], else text → [`Log::labels`] | no | NaN / `""` |
///
/// An unlisted column is numeric (an *extra*) when every non-empty cell is a finite number
/// (Parquet: when its type is numeric); otherwise it is a *label* (e.g. `terrain`, `config`,
/// `source_file`), kept as text and never read by learners. Extras are kept so that a written log
/// loses nothing; they are never validated beyond that and never cause an error.
///
/// # Missing values
///
/// A missing value is stored as `f64::NAN` so that downstream numerical code works on plain
/// `&[f64]` slices; [`Log::missing`] counts them per column and [`Log::present_mask`] tells which
/// samples a computation may use. NaN *text* (or a NaN stored in Parquet) is bad input and an
/// error: only an empty cell (a Parquet null) means "missing".
///
/// # Blocks and sample period
///
/// Samples are contiguous only within one run (and one segment, when the `segment` column
/// exists); [`Log::blocks`] yields those contiguous index ranges. The rows of one run, and of one
/// (run, segment) pair, must be adjacent in the file. Within a block `t` must increase. The sample
/// period $\Delta t$ is the median of all within-block time steps, and every within-block step
/// must lie within $\Delta t \pm$ [`PERIOD_TOLERANCE`]$\cdot\Delta t$. Steps across a block boundary
/// are not checked: the DRIVE windows files skip or overlap a sample or two there.
///
/// Fields are public for direct slice access. If you change them, re-check with
/// [`Log::validate`], which also recomputes [`Log::sample_period`] and [`Log::missing`].
#[derive(Clone, Debug)]
pub struct Log {
    /// The file it was read from, if any.
    pub path: Option<PathBuf>,
    /// Inferred sample period $\Delta t$ (s): the median within-block time step.
    pub sample_period: f64,
    /// Run id per sample.
    pub run: Vec<i64>,
    /// Time (s).
    pub t: Vec<f64>,
    /// Speed command (m/s); NaN = missing.
    pub v_cmd: Vec<f64>,
    /// Turn-rate command (rad/s); NaN = missing.
    pub omega_cmd: Vec<f64>,
    /// Measured speed (m/s); NaN = missing.
    pub v: Vec<f64>,
    /// Measured turn rate (rad/s); NaN = missing.
    pub omega: Vec<f64>,
    /// Segment id per sample (samples are contiguous only within one run and segment).
    pub segment: Option<Vec<i64>>,
    /// Path vertex per sample.
    pub vertex: Option<Vec<i64>>,
    /// Position x (m); NaN = missing.
    pub x: Option<Vec<f64>>,
    /// Position y (m); NaN = missing.
    pub y: Option<Vec<f64>>,
    /// Heading (rad); NaN = missing.
    pub theta: Option<Vec<f64>>,
    /// Text label columns such as `terrain` or `config` (learners never read them).
    pub labels: BTreeMap<String, Vec<String>>,
    /// Other numeric columns (kept for round trips and reports; NaN = missing).
    pub extras: BTreeMap<String, Vec<f64>>,
    /// Missing values per numeric column.
    pub missing: MissingCounts,
}

const MEMORY: &str = "<memory>";

impl Log {
    /// Reads and validates a log from a `.csv` or `.parquet` file.
    ///
    /// # Errors
    /// One [`IoError`] naming the file, the data row (1-based, header not counted) and the column:
    /// a missing or repeated column, text that is not a number, NaN/inf, a non-integer, out-of-range
    /// or empty `run`/`segment`/`vertex`, an empty `t`, time not increasing or a non-uniform
    /// sample period within a block, an implausible sample period (`t` not in seconds), or rows
    /// of one run that are not contiguous.
    pub fn read(path: impl AsRef<Path>) -> Result<Log> {
        Self::read_with(path, &ReadOptions::default())
    }

    /// [`Log::read`] with options, e.g. to leave out columns a caller does not need (which are
    /// then neither stored nor checked).
    ///
    /// # Errors
    /// As [`Log::read`].
    pub fn read_with(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Log> {
        let plan = |name: &str| {
            if REQUIRED_COLUMNS.contains(&name) {
                match name {
                    "run" => Plan::Int,
                    _ => Plan::Float,
                }
            } else if options.skip.iter().any(|s| s == name) {
                Plan::Skip
            } else {
                match name {
                    "segment" | "vertex" => Plan::Int,
                    "x" | "y" | "theta" => Plan::Float,
                    _ => Plan::Auto,
                }
            }
        };
        let raw = RawTable::read(
            path.as_ref(),
            &Spec {
                plan: &plan,
                required: &REQUIRED_COLUMNS,
            },
        )?;
        Self::from_raw(raw)
    }

    fn from_raw(mut raw: RawTable) -> Result<Log> {
        if raw.n_rows == 0 {
            return Err(IoError::NoRows {
                path: raw.path.clone(),
            });
        }
        let mut missing = BTreeMap::new();
        let mut floats = |raw: &mut RawTable, name: &str| -> Option<Vec<f64>> {
            match raw.take(name) {
                Some(RawColumn::Floats(v)) => {
                    missing.insert(name.to_owned(), v.iter().filter(|x| x.is_nan()).count());
                    Some(v)
                }
                _ => None,
            }
        };
        let mut required =
            |raw: &mut RawTable, name: &str| floats(raw, name).ok_or_else(|| raw.missing(name));
        let v_cmd = required(&mut raw, "v_cmd")?;
        let omega_cmd = required(&mut raw, "omega_cmd")?;
        let v = required(&mut raw, "v")?;
        let omega = required(&mut raw, "omega")?;
        let x = floats(&mut raw, "x");
        let y = floats(&mut raw, "y");
        let theta = floats(&mut raw, "theta");
        let t = match raw.take("t") {
            Some(RawColumn::Floats(v)) => v,
            _ => return Err(raw.missing("t")),
        };
        if let Some(i) = t.iter().position(|x| x.is_nan()) {
            return Err(IoError::EmptyCell { at: raw.at(i, "t") });
        }
        let ints = |raw: &mut RawTable, name: &str| match raw.take(name) {
            Some(RawColumn::Ints(v)) => Some(v),
            _ => None,
        };
        let run = ints(&mut raw, "run").ok_or_else(|| raw.missing("run"))?;
        let segment = ints(&mut raw, "segment");
        let vertex = ints(&mut raw, "vertex");

        let mut labels = BTreeMap::new();
        let mut extras = BTreeMap::new();
        for (name, col) in std::mem::take(&mut raw.columns) {
            match col {
                RawColumn::Floats(v) => {
                    missing.insert(name.clone(), v.iter().filter(|x| x.is_nan()).count());
                    extras.insert(name, v);
                }
                RawColumn::Text(v) => {
                    labels.insert(name, v);
                }
                RawColumn::Ints(v) => {
                    extras.insert(name, v.into_iter().map(|k| k as f64).collect());
                }
            }
        }
        let mut log = Log {
            path: Some(raw.path.clone()),
            sample_period: f64::NAN,
            run,
            t,
            v_cmd,
            omega_cmd,
            v,
            omega,
            segment,
            vertex,
            x,
            y,
            theta,
            labels,
            extras,
            missing: MissingCounts(missing),
        };
        log.sample_period = log.check_time(raw.lines.as_ref())?;
        Ok(log)
    }

    /// Validates in-memory columns (same rules as [`Log::read`]; NaN means missing in the value
    /// columns, `t` must be finite everywhere) and infers the sample period.
    ///
    /// # Errors
    /// [`IoError::LengthMismatch`] for columns of different lengths, and the timing errors of
    /// [`Log::read`] (reported against the file name `<memory>`).
    pub fn from_columns(cols: LogColumns) -> Result<Log> {
        let mut log = Log {
            path: None,
            sample_period: f64::NAN,
            run: cols.run,
            t: cols.t,
            v_cmd: cols.v_cmd,
            omega_cmd: cols.omega_cmd,
            v: cols.v,
            omega: cols.omega,
            segment: cols.segment,
            vertex: cols.vertex,
            x: cols.x,
            y: cols.y,
            theta: cols.theta,
            labels: cols.labels,
            extras: cols.extras,
            missing: MissingCounts::default(),
        };
        log.validate()?;
        Ok(log)
    }

    /// Re-checks an in-memory log after its fields were changed: column lengths, finite `t`,
    /// contiguity and sample period; recomputes [`Log::sample_period`] and [`Log::missing`].
    /// Infinite values in numeric columns are rejected (NaN means missing).
    ///
    /// # Errors
    /// As [`Log::from_columns`].
    pub fn validate(&mut self) -> Result<()> {
        let n = self.run.len();
        if n == 0 {
            return Err(IoError::NoRows {
                path: self.source(),
            });
        }
        let check = |name: &str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(IoError::LengthMismatch {
                    column: name.to_owned(),
                    expected: n,
                    found: len,
                })
            }
        };
        for (name, col) in self.numeric_columns() {
            check(name, col.len())?;
            if let Some(i) = col.iter().position(|x| x.is_infinite()) {
                return Err(self.not_finite(i, name, col[i]));
            }
        }
        if let Some(i) = self.t.iter().position(|x| !x.is_finite()) {
            return Err(if self.t[i].is_nan() {
                IoError::EmptyCell {
                    at: self.at(i, "t"),
                }
            } else {
                self.not_finite(i, "t", self.t[i])
            });
        }
        for (name, col) in [("segment", &self.segment), ("vertex", &self.vertex)] {
            if let Some(c) = col {
                check(name, c.len())?;
            }
        }
        for (name, col) in &self.labels {
            check(name, col.len())?;
        }
        let mut missing = BTreeMap::new();
        for (name, col) in self.numeric_columns() {
            if name != "t" {
                missing.insert(name.to_owned(), col.iter().filter(|x| x.is_nan()).count());
            }
        }
        self.missing = MissingCounts(missing);
        self.sample_period = self.check_time(None)?;
        Ok(())
    }

    fn source(&self) -> PathBuf {
        self.path.clone().unwrap_or_else(|| PathBuf::from(MEMORY))
    }

    fn at(&self, i: usize, column: &str) -> crate::error::CellLocation {
        crate::error::CellLocation {
            path: self.source(),
            row: i + 1,
            column: column.to_owned(),
            line: None,
        }
    }

    fn not_finite(&self, i: usize, column: &str, x: f64) -> IoError {
        IoError::NotFinite {
            at: self.at(i, column),
            text: x.to_string(),
        }
    }

    /// Checks contiguity and time steps; returns the inferred sample period.
    fn check_time(&self, lines: Option<&LineMap>) -> Result<f64> {
        let line = |i: usize| lines.and_then(|l| l.line(i));
        let path = self.source();
        // Contiguity: a run, or a (run, segment) pair, may not reappear after it ended.
        let mut finished_runs = HashSet::new();
        let mut finished_segments = HashSet::new();
        for w in 1..self.len() {
            let (prev, cur) = (self.key(w - 1), self.key(w));
            if prev == cur {
                continue;
            }
            finished_segments.insert(prev);
            if prev.0 != cur.0 {
                finished_runs.insert(prev.0);
            }
            let seen = if prev.0 != cur.0 {
                finished_runs.contains(&cur.0)
            } else {
                finished_segments.contains(&cur)
            };
            if seen {
                let segment = if prev.0 != cur.0 { None } else { cur.1 };
                return Err(IoError::NotContiguous {
                    path,
                    run: cur.0,
                    segment,
                    row: w + 1,
                    line: line(w),
                });
            }
        }
        // Time steps within blocks.
        let mut steps = Vec::with_capacity(self.len());
        for b in self.blocks() {
            for i in b.rows.start + 1..b.rows.end {
                let dt = self.t[i] - self.t[i - 1];
                if dt <= 0.0 {
                    return Err(IoError::TimeNotIncreasing {
                        path,
                        run: b.run,
                        segment: b.segment,
                        row: i + 1,
                        line: line(i),
                        prev: self.t[i - 1],
                        t: self.t[i],
                    });
                }
                steps.push(dt);
            }
        }
        if steps.is_empty() {
            return Err(IoError::NoPeriod {
                path,
                segmented: self.segment.is_some(),
            });
        }
        let mut sorted = steps.clone();
        sorted.sort_by(f64::total_cmp);
        let m = sorted.len();
        let median = if m % 2 == 1 {
            sorted[m / 2]
        } else {
            0.5 * (sorted[m / 2 - 1] + sorted[m / 2])
        };
        check_plausible_period(&path, median)?;
        let tol = PERIOD_TOLERANCE * median;
        for b in self.blocks() {
            for i in b.rows.start + 1..b.rows.end {
                let dt = self.t[i] - self.t[i - 1];
                if (dt - median).abs() > tol {
                    return Err(IoError::NonUniformPeriod {
                        path,
                        run: b.run,
                        segment: b.segment,
                        row: i + 1,
                        line: line(i),
                        observed: round_sig(dt),
                        expected: round_sig(median),
                        tolerance: round_sig(tol),
                    });
                }
            }
        }
        Ok(median)
    }

    fn key(&self, i: usize) -> (i64, Option<i64>) {
        (self.run[i], self.segment.as_ref().map(|s| s[i]))
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.run.len()
    }

    /// Whether the log has no sample (never true for a validated log).
    pub fn is_empty(&self) -> bool {
        self.run.is_empty()
    }

    /// The contiguous blocks (one per run, or per (run, segment) when `segment` exists), in row
    /// order. Allocation-free; O(rows).
    pub fn blocks(&self) -> Blocks<'_> {
        Blocks { log: self, next: 0 }
    }

    /// Each run with its row range, in row order (a run's rows are contiguous).
    pub fn runs(&self) -> Vec<(i64, Range<usize>)> {
        let mut out: Vec<(i64, Range<usize>)> = Vec::new();
        for (i, &r) in self.run.iter().enumerate() {
            match out.last_mut() {
                Some((run, rows)) if *run == r => rows.end = i + 1,
                _ => out.push((r, i..i + 1)),
            }
        }
        out
    }

    /// The row range of run `run`, if present.
    pub fn run_rows(&self, run: i64) -> Option<Range<usize>> {
        self.runs()
            .into_iter()
            .find(|(r, _)| *r == run)
            .map(|(_, rows)| rows)
    }

    /// A numeric column by name: `t`, `v_cmd`, `omega_cmd`, `v`, `omega`, `x`, `y`, `theta`, or an
    /// extra. (Integer columns are the fields `run`, `segment`, `vertex`.)
    pub fn numeric(&self, name: &str) -> Option<&[f64]> {
        self.numeric_columns()
            .into_iter()
            .find(|(n, _)| *n == name)
            .map(|(_, c)| c)
    }

    /// All numeric columns with their names, fixed columns first, then extras by name.
    pub fn numeric_columns(&self) -> Vec<(&str, &[f64])> {
        let mut out: Vec<(&str, &[f64])> = vec![
            ("t", &self.t),
            ("v_cmd", &self.v_cmd),
            ("omega_cmd", &self.omega_cmd),
            ("v", &self.v),
            ("omega", &self.omega),
        ];
        for (name, col) in [("x", &self.x), ("y", &self.y), ("theta", &self.theta)] {
            if let Some(c) = col {
                out.push((name, c));
            }
        }
        out.extend(self.extras.iter().map(|(k, v)| (k.as_str(), v.as_slice())));
        out
    }

    /// `mask[i]` is true when every one of `columns` has a value (is not missing) at row `i`:
    /// the samples a computation that reads those columns may use. Count the `false`s to report
    /// the drops.
    ///
    /// # Errors
    /// [`IoError::UnknownColumn`] for a name that is not a numeric column of the log.
    pub fn present_mask(&self, columns: &[&str]) -> Result<Vec<bool>> {
        let mut mask = vec![true; self.len()];
        for name in columns {
            let col = self.numeric(name).ok_or_else(|| IoError::UnknownColumn {
                column: (*name).to_owned(),
                found: self
                    .numeric_columns()
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
            for (m, x) in mask.iter_mut().zip(col) {
                *m &= !x.is_nan();
            }
        }
        Ok(mask)
    }

    /// Equality of the data (not the path), with NaN equal to NaN (missing equals missing).
    pub fn data_eq(&self, other: &Log) -> bool {
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len()
                && a.iter()
                    .zip(b)
                    .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()))
        };
        let a = self.numeric_columns();
        let b = other.numeric_columns();
        self.run == other.run
            && self.segment == other.segment
            && self.vertex == other.vertex
            && self.labels == other.labels
            && self.missing == other.missing
            && a.len() == b.len()
            && a.iter()
                .zip(&b)
                .all(|((na, ca), (nb, cb))| na == nb && same(ca, cb))
    }

    /// Writes the log to a `.csv` or `.parquet` file atomically (see
    /// [`write_atomic`](crate::write_atomic)). Column order: `run`, `segment`, `t`, `v_cmd`,
    /// `omega_cmd`, `v`, `omega`, `vertex`, `x`, `y`, `theta`, extras, labels (present ones only).
    /// Missing values are written as empty cells (Parquet nulls), never as NaN.
    ///
    /// # Errors
    /// [`IoError::UnsupportedExtension`], the validation errors of [`Log::validate`] (a log that
    /// would not load again is not written), or an I/O error.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        let format = Format::from_path(path)?;
        let mut checked = self.clone();
        checked.validate()?;
        let mut df = self.to_frame().map_err(|e| IoError::Format {
            path: path.to_path_buf(),
            action: "building the table".into(),
            message: e.to_string(),
        })?;
        write_frame(path, format, &mut df)
    }

    fn to_frame(&self) -> polars::prelude::PolarsResult<DataFrame> {
        let opt = |v: &[f64]| -> Vec<Option<f64>> {
            v.iter().map(|x| (!x.is_nan()).then_some(*x)).collect()
        };
        let mut cols = vec![PlColumn::new("run".into(), &self.run)];
        if let Some(s) = &self.segment {
            cols.push(PlColumn::new("segment".into(), s));
        }
        cols.push(PlColumn::new("t".into(), &self.t));
        for (name, c) in [
            ("v_cmd", &self.v_cmd),
            ("omega_cmd", &self.omega_cmd),
            ("v", &self.v),
            ("omega", &self.omega),
        ] {
            cols.push(PlColumn::new(name.into(), opt(c)));
        }
        if let Some(s) = &self.vertex {
            cols.push(PlColumn::new("vertex".into(), s));
        }
        for (name, c) in [("x", &self.x), ("y", &self.y), ("theta", &self.theta)] {
            if let Some(c) = c {
                cols.push(PlColumn::new(name.into(), opt(c)));
            }
        }
        for (name, c) in &self.extras {
            cols.push(PlColumn::new(name.as_str().into(), opt(c)));
        }
        for (name, c) in &self.labels {
            cols.push(PlColumn::new(name.as_str().into(), c));
        }
        DataFrame::new(self.len(), cols)
    }
}

/// Iterator over the contiguous [`Block`]s of a [`Log`].
#[derive(Clone, Debug)]
pub struct Blocks<'a> {
    log: &'a Log,
    next: usize,
}

impl Iterator for Blocks<'_> {
    type Item = Block;

    fn next(&mut self) -> Option<Block> {
        let start = self.next;
        if start >= self.log.len() {
            return None;
        }
        let key = self.log.key(start);
        let mut end = start + 1;
        while end < self.log.len() && self.log.key(end) == key {
            end += 1;
        }
        self.next = end;
        Some(Block {
            run: key.0,
            segment: key.1,
            rows: start..end,
        })
    }
}

/// Rounds to 6 significant digits for readable error messages (0.05000000000000071 → 0.05).
fn round_sig(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}
