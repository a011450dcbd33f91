//! The persistent experience file: a learner's experience store as plain columns in one
//! versioned Parquet file, written atomically.
//!
//! This crate does not know the learner: [`ExperienceFile`] holds plain columns (run table,
//! per-(run, vertex) sufficient statistics, raw points) that the learner's store exports and
//! imports. One file holds one store (one actuator); keep one file per actuator, e.g.
//! `DIR/omega.parquet` and `DIR/v.parquet`.
//!
//! # File layout (format version [`EXPERIENCE_FORMAT_VERSION`])
//!
//! One Parquet table, one row per record, the record's `kind` saying which columns it uses
//! (the others are null):
//!
//! | column | type | `meta` | `run` | `vertex` | `point` |
//! |---|---|---|---|---|---|
//! | `kind` | string | `"meta"` (exactly one, the first row) | `"run"` | `"vertex"` | `"point"` |
//! | `format_version` | int64 | this file's format version | same | same | same |
//! | `store_version` | int64 | the store's own schema version | same | same | same |
//! | `run` | int64 | – | run id (unique) | run id (of a `run` row) | run id |
//! | `valid` | bool | – | run may be used | – | – |
//! | `vertex` | int64 | – | – | vertex (0 to 2³²−1) | vertex or null |
//! | `sum_w`, `xtlx_00`, `xtlx_01`, `xtlx_10`, `xtlx_11`, `xtly_0`, `xtly_1`, `ytly` | float64 | – | the run's total statistics | statistics at that vertex, as the producer defines them (the experiments' persistent memory stores the run's cumulative statistics from its first vertex up to and including this one, which round-trips its prefix sums bit for bit: `fastslow_experiments::experience`) | – |
//! | `x0`, `x1`, `y` | float64 | – | – | – | regressor and target |
//!
//! Every value a row uses must be present and finite. A reader of another format version
//! refuses the file ([`IoError::WrongVersion`]) rather than guess; `store_version` is stored
//! verbatim for the learner to check.

use std::collections::HashSet;
use std::path::Path;

use polars::prelude::{Column as PlColumn, DataFrame, DataType};

use crate::atomic::write_frame;
use crate::error::{IoError, Result};
use crate::raw::{Format, read_parquet_frame};

/// Format version of experience files written (and the only one read) by this build.
pub const EXPERIENCE_FORMAT_VERSION: i64 = 1;

/// Names of the sufficient-statistic columns, in [`StatColumns::columns`] order.
pub const STAT_COLUMNS: [&str; 8] = [
    "sum_w", "xtlx_00", "xtlx_01", "xtlx_10", "xtlx_11", "xtly_0", "xtly_1", "ytly",
];

/// Sufficient statistics of a two-dimensional weighted BLR, one row per entry: $\sum l$,
/// $X^\top L X$ (row-major), $X^\top L y$, $y^\top L y$.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StatColumns {
    /// $\sum_i l_i$.
    pub sum_w: Vec<f64>,
    /// $(X^\top L X)_{00}$.
    pub xtlx_00: Vec<f64>,
    /// $(X^\top L X)_{01}$.
    pub xtlx_01: Vec<f64>,
    /// $(X^\top L X)_{10}$.
    pub xtlx_10: Vec<f64>,
    /// $(X^\top L X)_{11}$.
    pub xtlx_11: Vec<f64>,
    /// $(X^\top L y)_0$.
    pub xtly_0: Vec<f64>,
    /// $(X^\top L y)_1$.
    pub xtly_1: Vec<f64>,
    /// $y^\top L y$.
    pub ytly: Vec<f64>,
}

impl StatColumns {
    /// The eight columns in [`STAT_COLUMNS`] order.
    pub fn columns(&self) -> [&Vec<f64>; 8] {
        [
            &self.sum_w,
            &self.xtlx_00,
            &self.xtlx_01,
            &self.xtlx_10,
            &self.xtlx_11,
            &self.xtly_0,
            &self.xtly_1,
            &self.ytly,
        ]
    }

    fn columns_mut(&mut self) -> [&mut Vec<f64>; 8] {
        [
            &mut self.sum_w,
            &mut self.xtlx_00,
            &mut self.xtlx_01,
            &mut self.xtlx_10,
            &mut self.xtlx_11,
            &mut self.xtly_0,
            &mut self.xtly_1,
            &mut self.ytly,
        ]
    }

    /// Appends one entry, in [`STAT_COLUMNS`] order.
    pub fn push(&mut self, values: [f64; 8]) {
        for (c, x) in self.columns_mut().into_iter().zip(values) {
            c.push(x);
        }
    }

    /// Entry `i` in [`STAT_COLUMNS`] order, if it exists.
    pub fn get(&self, i: usize) -> Option<[f64; 8]> {
        let cols = self.columns();
        (i < self.len() && cols.iter().all(|c| i < c.len())).then(|| cols.map(|c| c[i]))
    }

    /// Number of entries (of the `sum_w` column).
    pub fn len(&self) -> usize {
        self.sum_w.len()
    }

    /// Whether it has no entry.
    pub fn is_empty(&self) -> bool {
        self.sum_w.is_empty()
    }
}

/// The run table: one entry per stored run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExperienceRuns {
    /// Run id (unique).
    pub run: Vec<i64>,
    /// Whether the run may be used as experience (`false`: marked invalid, kept for the record).
    pub valid: Vec<bool>,
    /// Statistics of all of the run's points (with or without a vertex).
    pub total: StatColumns,
}

/// Per-(run, vertex) statistics.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexStats {
    /// Run id (must be in [`ExperienceRuns::run`]).
    pub run: Vec<i64>,
    /// Path vertex.
    pub vertex: Vec<u32>,
    /// Statistics of the run's points at that vertex.
    pub stats: StatColumns,
}

/// Raw data points (e.g. the live run's recent points).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawPoints {
    /// Run id.
    pub run: Vec<i64>,
    /// Path vertex, if known.
    pub vertex: Vec<Option<u32>>,
    /// Regressor, first component.
    pub x0: Vec<f64>,
    /// Regressor, second component.
    pub x1: Vec<f64>,
    /// Target.
    pub y: Vec<f64>,
}

/// A learner's experience store as plain columns, for [`ExperienceFile::write`] and
/// [`ExperienceFile::read`] (file layout: see the [module docs](self)).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExperienceFile {
    /// The store's own schema version, stored verbatim (the learner checks it on import).
    pub store_version: u32,
    /// One entry per run.
    pub runs: ExperienceRuns,
    /// Per-(run, vertex) statistics.
    pub vertices: VertexStats,
    /// Raw points.
    pub points: RawPoints,
}

const KINDS: [&str; 4] = ["meta", "run", "vertex", "point"];

impl ExperienceFile {
    /// Checks the columns: equal lengths within each table, finite values, unique run ids,
    /// and vertex statistics only of known runs.
    ///
    /// # Errors
    /// [`IoError::Invalid`] (against the file name `<memory>`) naming the table, column and
    /// entry.
    pub fn validate(&self) -> Result<()> {
        self.check(Path::new("<memory>"), &|_, i| format!("entry {}", i + 1))
    }

    /// `row(table, i)` describes entry `i` of `table` in messages.
    fn check(&self, path: &Path, row: &dyn Fn(&str, usize) -> String) -> Result<()> {
        let bad = |message: String| IoError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let len = |table: &str, name: &str, n: usize, expected: usize| {
            if n == expected {
                Ok(())
            } else {
                Err(bad(format!(
                    "{table} column `{name}` has {n} entries, `run` has {expected}"
                )))
            }
        };
        let finite =
            |table: &str, name: &str, v: &[f64]| match v.iter().position(|x| !x.is_finite()) {
                None => Ok(()),
                Some(i) => Err(bad(format!(
                    "{}, column `{name}`: {} is not a finite number",
                    row(table, i),
                    v[i]
                ))),
            };
        let stats = |table: &str, s: &StatColumns, n: usize| -> Result<()> {
            for (name, c) in STAT_COLUMNS.iter().zip(s.columns()) {
                len(table, name, c.len(), n)?;
                finite(table, name, c)?;
            }
            Ok(())
        };
        let n = self.runs.run.len();
        len("run", "valid", self.runs.valid.len(), n)?;
        stats("run", &self.runs.total, n)?;
        let mut ids = HashSet::new();
        for (i, r) in self.runs.run.iter().enumerate() {
            if !ids.insert(*r) {
                return Err(bad(format!(
                    "{}, column `run`: run {r} occurs more than once",
                    row("run", i)
                )));
            }
        }
        let n = self.vertices.run.len();
        len("vertex", "vertex", self.vertices.vertex.len(), n)?;
        stats("vertex", &self.vertices.stats, n)?;
        if let Some(i) = self.vertices.run.iter().position(|r| !ids.contains(r)) {
            return Err(bad(format!(
                "{}, column `run`: run {} has no `run` record",
                row("vertex", i),
                self.vertices.run[i]
            )));
        }
        let p = &self.points;
        let n = p.run.len();
        len("point", "vertex", p.vertex.len(), n)?;
        for (name, c) in [("x0", &p.x0), ("x1", &p.x1), ("y", &p.y)] {
            len("point", name, c.len(), n)?;
            finite("point", name, c)?;
        }
        Ok(())
    }

    /// Writes the file as Parquet (whatever the extension), atomically (see
    /// [`write_atomic`](crate::write_atomic)): a crash leaves the previous file or the new one,
    /// never a mix.
    ///
    /// # Errors
    /// [`IoError::Invalid`] if [`ExperienceFile::validate`] fails (nothing is written), or an
    /// I/O or encoding error naming the file.
    pub fn write(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        self.check(path, &|table, i| format!("{table} entry {}", i + 1))?;
        let mut df = self.to_frame().map_err(|e| IoError::Format {
            path: path.to_path_buf(),
            action: "building the experience table".into(),
            message: e.to_string(),
        })?;
        write_frame(path, Format::Parquet, &mut df)
    }

    fn to_frame(&self) -> polars::prelude::PolarsResult<DataFrame> {
        let (nr, nv, np) = (
            self.runs.run.len(),
            self.vertices.run.len(),
            self.points.run.len(),
        );
        let n = 1 + nr + nv + np;
        let mut kind: Vec<&str> = Vec::with_capacity(n);
        kind.push("meta");
        kind.extend(std::iter::repeat_n("run", nr));
        kind.extend(std::iter::repeat_n("vertex", nv));
        kind.extend(std::iter::repeat_n("point", np));
        fn none<T: Clone>(k: usize) -> std::iter::RepeatN<Option<T>> {
            std::iter::repeat_n(None, k)
        }
        let run: Vec<Option<i64>> = none(1)
            .chain(self.runs.run.iter().map(|r| Some(*r)))
            .chain(self.vertices.run.iter().map(|r| Some(*r)))
            .chain(self.points.run.iter().map(|r| Some(*r)))
            .collect();
        let valid: Vec<Option<bool>> = none(1)
            .chain(self.runs.valid.iter().map(|v| Some(*v)))
            .chain(none(nv + np))
            .collect();
        let vertex: Vec<Option<i64>> = none(1 + nr)
            .chain(self.vertices.vertex.iter().map(|v| Some(i64::from(*v))))
            .chain(self.points.vertex.iter().map(|v| v.map(i64::from)))
            .collect();
        let mut cols = vec![
            PlColumn::new("kind".into(), kind),
            PlColumn::new("format_version".into(), vec![EXPERIENCE_FORMAT_VERSION; n]),
            PlColumn::new(
                "store_version".into(),
                vec![i64::from(self.store_version); n],
            ),
            PlColumn::new("run".into(), run),
            PlColumn::new("valid".into(), valid),
            PlColumn::new("vertex".into(), vertex),
        ];
        let runs = self.runs.total.columns();
        let verts = self.vertices.stats.columns();
        for (j, name) in STAT_COLUMNS.iter().enumerate() {
            let c: Vec<Option<f64>> = none(1)
                .chain(runs[j].iter().map(|x| Some(*x)))
                .chain(verts[j].iter().map(|x| Some(*x)))
                .chain(none(np))
                .collect();
            cols.push(PlColumn::new((*name).into(), c));
        }
        for (name, v) in [
            ("x0", &self.points.x0),
            ("x1", &self.points.x1),
            ("y", &self.points.y),
        ] {
            let c: Vec<Option<f64>> = none(1 + nr + nv)
                .chain(v.iter().map(|x| Some(*x)))
                .collect();
            cols.push(PlColumn::new(name.into(), c));
        }
        DataFrame::new(n, cols)
    }

    /// Reads a file written by [`ExperienceFile::write`].
    ///
    /// # Errors
    /// One error naming the file and what is wrong: [`IoError::Io`] (missing, unreadable),
    /// [`IoError::Format`] (not Parquet, corrupt or truncated), [`IoError::WrongVersion`]
    /// (another format version), [`IoError::MissingColumn`] / [`IoError::WrongType`] (a column
    /// of the layout is absent or of another type), [`IoError::Invalid`] (a row that breaks the
    /// layout: unknown kind, a missing or non-finite value, a vertex out of range, a duplicate
    /// or unknown run; named by data row and column).
    pub fn read(path: impl AsRef<Path>) -> Result<ExperienceFile> {
        let path = path.as_ref();
        let df = read_parquet_frame(path, None)?;
        let cols = Cols { path, df: &df };
        let bad = |message: String| IoError::Invalid {
            path: path.to_path_buf(),
            message,
        };
        let row = |i: usize, column: &str| format!("data row {}, column `{column}`", i + 1);
        // The version first: a file of another version may have any other columns.
        if df.column("format_version").is_err() {
            return Err(bad(format!(
                "not an experience file: no column `format_version` (columns: {})",
                cols.names()
            )));
        }
        let version = cols.i64("format_version")?;
        match version.first() {
            None => return Err(bad("the file has no rows (not even its `meta` row)".into())),
            Some(None) => return Err(bad(format!("{}: empty", row(0, "format_version")))),
            Some(Some(v)) if *v != EXPERIENCE_FORMAT_VERSION => {
                return Err(IoError::WrongVersion {
                    path: path.to_path_buf(),
                    what: "experience file".into(),
                    found: *v,
                    expected: EXPERIENCE_FORMAT_VERSION,
                });
            }
            Some(Some(_)) => {}
        }
        let kind = cols.str("kind")?;
        let store_version = cols.i64("store_version")?;
        let run = cols.i64("run")?;
        let valid = cols.bool("valid")?;
        let vertex = cols.i64("vertex")?;
        let stats: Vec<Vec<Option<f64>>> = STAT_COLUMNS
            .iter()
            .map(|c| cols.f64(c))
            .collect::<Result<_>>()?;
        let point: Vec<Vec<Option<f64>>> = ["x0", "x1", "y"]
            .iter()
            .map(|c| cols.f64(c))
            .collect::<Result<_>>()?;
        let need = |v: Option<i64>, i: usize, column: &str| {
            v.ok_or_else(|| {
                bad(format!(
                    "{}: empty, but a `{}` row needs a value",
                    row(i, column),
                    kind[i].as_deref().unwrap_or("?")
                ))
            })
        };
        let mut out = ExperienceFile {
            store_version: 0,
            ..ExperienceFile::default()
        };
        for i in 0..df.height() {
            if version[i] != Some(EXPERIENCE_FORMAT_VERSION) {
                return Err(bad(format!(
                    "{}: {:?}, but the first row says {EXPERIENCE_FORMAT_VERSION}",
                    row(i, "format_version"),
                    version[i]
                )));
            }
            if store_version[i] != store_version[0] {
                return Err(bad(format!(
                    "{}: differs from the first row's",
                    row(i, "store_version")
                )));
            }
            let k = kind[i].as_deref().unwrap_or("");
            if !KINDS.contains(&k) || (k == "meta") != (i == 0) {
                return Err(bad(format!(
                    "{}: '{}' (expected `meta` in the first row only, then `run`, `vertex` or `point`)",
                    row(i, "kind"),
                    crate::raw::shown(k)
                )));
            }
            let stat = |i: usize| -> Result<[f64; 8]> {
                let mut s = [0.0; 8];
                for (j, name) in STAT_COLUMNS.iter().enumerate() {
                    s[j] = stats[j][i].ok_or_else(|| {
                        bad(format!(
                            "{}: empty, but a `{k}` row needs a value",
                            row(i, name)
                        ))
                    })?;
                }
                Ok(s)
            };
            let vertex_u32 = |v: i64| {
                u32::try_from(v).map_err(|_| {
                    bad(format!(
                        "{}: {v} is out of range (vertices are 0 to {})",
                        row(i, "vertex"),
                        u32::MAX
                    ))
                })
            };
            match k {
                "meta" => {
                    let v = need(store_version[0], 0, "store_version")?;
                    out.store_version = u32::try_from(v).map_err(|_| {
                        bad(format!(
                            "{}: {v} is out of range (0 to {})",
                            row(0, "store_version"),
                            u32::MAX
                        ))
                    })?;
                }
                "run" => {
                    out.runs.run.push(need(run[i], i, "run")?);
                    out.runs.valid.push(valid[i].ok_or_else(|| {
                        bad(format!(
                            "{}: empty, but a `run` row needs a value",
                            row(i, "valid")
                        ))
                    })?);
                    out.runs.total.push(stat(i)?);
                }
                "vertex" => {
                    out.vertices.run.push(need(run[i], i, "run")?);
                    out.vertices
                        .vertex
                        .push(vertex_u32(need(vertex[i], i, "vertex")?)?);
                    out.vertices.stats.push(stat(i)?);
                }
                _ => {
                    out.points.run.push(need(run[i], i, "run")?);
                    out.points
                        .vertex
                        .push(vertex[i].map(vertex_u32).transpose()?);
                    let mut xs = [0.0; 3];
                    for (j, name) in ["x0", "x1", "y"].iter().enumerate() {
                        xs[j] = point[j][i].ok_or_else(|| {
                            bad(format!(
                                "{}: empty, but a `point` row needs a value",
                                row(i, name)
                            ))
                        })?;
                    }
                    out.points.x0.push(xs[0]);
                    out.points.x1.push(xs[1]);
                    out.points.y.push(xs[2]);
                }
            }
        }
        // Row numbers of each table's entries, for messages of the cross-row checks.
        let first = |kind_name: &str| match kind_name {
            "run" => 1,
            "vertex" => 1 + out.runs.run.len(),
            _ => 1 + out.runs.run.len() + out.vertices.run.len(),
        };
        out.check(path, &|table, i| {
            format!("data row {} (a `{table}` row)", first(table) + i + 1)
        })?;
        Ok(out)
    }
}

/// Typed access to the columns of a read frame, with errors naming file and column.
struct Cols<'a> {
    path: &'a Path,
    df: &'a DataFrame,
}

impl Cols<'_> {
    fn names(&self) -> String {
        self.df
            .columns()
            .iter()
            .map(|c| c.name().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn get(&self, name: &str, ok: fn(&DataType) -> bool, expected: &str) -> Result<&PlColumn> {
        let col = self.df.column(name).map_err(|_| IoError::MissingColumn {
            path: self.path.to_path_buf(),
            column: name.to_owned(),
            found: self.names(),
        })?;
        if ok(col.dtype()) {
            Ok(col)
        } else {
            Err(IoError::WrongType {
                path: self.path.to_path_buf(),
                column: name.to_owned(),
                dtype: col.dtype().to_string(),
                expected: expected.to_owned(),
            })
        }
    }

    fn fail(&self, name: &str, e: polars::prelude::PolarsError) -> IoError {
        IoError::Format {
            path: self.path.to_path_buf(),
            action: format!("reading column `{name}`"),
            message: e.to_string(),
        }
    }

    fn i64(&self, name: &str) -> Result<Vec<Option<i64>>> {
        let c = self.get(name, DataType::is_integer, "an integer column")?;
        let c = c
            .strict_cast(&DataType::Int64)
            .map_err(|e| self.fail(name, e))?;
        Ok(c.i64().map_err(|e| self.fail(name, e))?.iter().collect())
    }

    fn f64(&self, name: &str) -> Result<Vec<Option<f64>>> {
        let c = self.get(name, DataType::is_float, "a float column")?;
        let c = c.cast(&DataType::Float64).map_err(|e| self.fail(name, e))?;
        Ok(c.f64().map_err(|e| self.fail(name, e))?.iter().collect())
    }

    fn bool(&self, name: &str) -> Result<Vec<Option<bool>>> {
        let c = self.get(name, |d| *d == DataType::Boolean, "a boolean column")?;
        Ok(c.bool().map_err(|e| self.fail(name, e))?.iter().collect())
    }

    fn str(&self, name: &str) -> Result<Vec<Option<String>>> {
        let c = self.get(name, |d| *d == DataType::String, "a string column")?;
        Ok(c.str()
            .map_err(|e| self.fail(name, e))?
            .iter()
            .map(|s| s.map(str::to_owned))
            .collect())
    }
}
