//! The work-unit harness: sharding, resumable parallel execution, progress.
//!
//! A *unit* is the smallest independent piece of an experiment (for the paper's experiments: one
//! learner's whole run sequence for one replicate, since later runs of a sequence learn from
//! earlier ones; see [`Scenario::units`](crate::scenario::Scenario::units)). Parallelism is across
//! units only, so results never depend on `--jobs`.
//!
//! [`run_units`] runs a list of units on a local thread pool and writes each result to
//! `OUT_DIR/units/<unit-id>.json` atomically; a restarted sweep skips every unit whose file exists
//! and parses, so killing a job loses at most the units in flight. [`Shard`] splits a unit list
//! deterministically for batch schedulers (`--shard K/N`).

use std::collections::HashSet;
use std::fmt::Display;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::error::{ExperimentError, Result};

/// Something the harness can run: a stable, unique, file-name-safe id and a fingerprint of
/// what determines its result.
pub trait WorkUnit: Sync {
    /// Unique id within a sweep; names the unit's result file, so it must be stable across
    /// restarts and machines and contain no path separator.
    fn id(&self) -> &str;

    /// Fingerprint of everything that determines the unit's result (settings, seeds, version):
    /// a result file is reused only when its recorded fingerprint equals this one.
    fn fingerprint(&self) -> &str;
}

/// `--shard K/N`: this process runs the units whose 0-based index `i` has `i mod N == K - 1`.
///
/// Round-robin rather than contiguous blocks so that each shard gets a mix of cheap and expensive
/// units (units are ordered by replicate, learner, propagator, backend).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, 1-based.
    pub index: usize,
    /// N ≥ 1.
    pub count: usize,
}

impl Shard {
    /// The whole sweep (`1/1`).
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Parses `"K/N"` with `1 <= K <= N`.
    ///
    /// # Errors
    /// [`ExperimentError::Shard`] saying what is wrong: no `/`, a part that is not a whole number,
    /// `N = 0`, `K = 0` or `K > N`.
    pub fn parse(text: &str) -> Result<Shard> {
        let err = |message: &str| ExperimentError::Shard {
            value: text.to_string(),
            message: message.to_string(),
        };
        let (k, n) = text
            .split_once('/')
            .ok_or_else(|| err("expected K/N, e.g. 3/8 for the third of eight shards"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| err("K (before the /) is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| err("N (after the /) is not a whole number"))?;
        if n == 0 {
            return Err(err("N must be at least 1"));
        }
        if k == 0 {
            return Err(err("K is 1-based: the first shard is 1/N"));
        }
        if k > n {
            return Err(err("K must not exceed N"));
        }
        Ok(Shard { index: k, count: n })
    }

    /// Whether the unit at 0-based position `unit_index` belongs to this shard.
    pub fn contains(&self, unit_index: usize) -> bool {
        unit_index % self.count == self.index - 1
    }

    /// This shard's items of `items`, in their original order.
    pub fn select<T>(&self, items: impl IntoIterator<Item = T>) -> Vec<T> {
        items
            .into_iter()
            .enumerate()
            .filter(|(i, _)| self.contains(*i))
            .map(|(_, t)| t)
            .collect()
    }
}

impl FromStr for Shard {
    type Err = ExperimentError;
    fn from_str(s: &str) -> Result<Shard> {
        Shard::parse(s)
    }
}

impl Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// This shard's units of a multi-scenario sweep (`reproduce all --shard K/N`).
///
/// The units of all `scenarios` are concatenated in the given scenario order (each in
/// [`Scenario::units`](crate::scenario::Scenario::units) order) and sharded round-robin over that
/// global list, so the N shards partition the whole sweep and balance it across scenarios.
/// Returns, per scenario, the units this shard runs (possibly none).
pub fn shard_plan(
    scenarios: &[crate::scenario::Scenario],
    shard: Shard,
) -> Vec<(&crate::scenario::Scenario, Vec<crate::scenario::UnitSpec>)> {
    let mut index = 0;
    scenarios
        .iter()
        .map(|s| {
            let mine = s
                .units()
                .into_iter()
                .filter(|_| {
                    let keep = shard.contains(index);
                    index += 1;
                    keep
                })
                .collect();
            (s, mine)
        })
        .collect()
}

/// What a result file holds: the unit id and fingerprint (both checked on resume) and the
/// result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnitRecord<R> {
    /// Id of the unit that produced the result.
    pub unit: String,
    /// [`WorkUnit::fingerprint`] of the unit that produced it (empty in files written before
    /// fingerprints existed, which therefore never match).
    #[serde(default)]
    pub fingerprint: String,
    /// The result.
    pub result: R,
}

/// What a unit's result file says about a unit.
#[derive(Debug, Clone, PartialEq)]
pub enum Stored<R> {
    /// No readable file: the unit has not run.
    Missing,
    /// A file for this id made under other settings (or by another version): stale.
    Stale {
        /// The fingerprint recorded in the file.
        found: String,
    },
    /// The unit's own result.
    Fresh(R),
}

/// One unit's result as returned by [`run_units`].
#[derive(Debug, Clone, PartialEq)]
pub struct UnitOutcome<R> {
    /// The unit's id.
    pub id: String,
    /// Its result, computed now or read back from its file.
    pub result: R,
    /// `true` when the result was read from an existing file instead of computed.
    pub resumed: bool,
}

/// Path of a unit's result file: `out_dir/units/<id>.json`.
pub fn unit_path(out_dir: &Path, id: &str) -> PathBuf {
    out_dir.join("units").join(format!("{id}.json"))
}

/// Reads a finished unit's result when it was made by exactly this unit (same id and
/// fingerprint); `None` when the file is missing, unreadable, does not parse as `R`, belongs to
/// another unit or is stale (all of which mean: run it again).
pub fn read_unit<R: DeserializeOwned>(out_dir: &Path, id: &str, fingerprint: &str) -> Option<R> {
    match stored_unit(out_dir, id, fingerprint) {
        Stored::Fresh(r) => Some(r),
        _ => None,
    }
}

/// What `out_dir` holds for the unit `id` with `fingerprint` (see [`Stored`]).
pub fn stored_unit<R: DeserializeOwned>(out_dir: &Path, id: &str, fingerprint: &str) -> Stored<R> {
    let Ok(text) = std::fs::read_to_string(unit_path(out_dir, id)) else {
        return Stored::Missing;
    };
    let Ok(rec) = serde_json::from_str::<UnitRecord<R>>(&text) else {
        return Stored::Stale {
            found: "unreadable".into(),
        };
    };
    if rec.unit != id || rec.fingerprint != fingerprint {
        return Stored::Stale {
            found: rec.fingerprint,
        };
    }
    Stored::Fresh(rec.result)
}

/// Runs `units` on a pool of `jobs` threads (`0` = one per core), writing each result to
/// [`unit_path`] atomically and skipping units whose result file already exists and parses.
///
/// Results are returned in the order of `units`, whatever order they finished in. A failing unit
/// does not stop the others (their results are kept for the next resume); the error then lists
/// every failed unit. A progress bar is drawn on standard error only when it is a terminal and
/// the `CI` variable is unset, so logs stay clean.
///
/// # Errors
/// [`ExperimentError::DuplicateUnit`] when two units share an id (before anything runs);
/// [`ExperimentError::ThreadPool`] when the pool cannot start; [`ExperimentError::Unit`] naming
/// the failed unit(s) and their messages; [`ExperimentError::Io`] / [`ExperimentError::Json`] when
/// a result cannot be written.
pub fn run_units<U, R, E, F>(
    units: &[U],
    jobs: usize,
    out_dir: &Path,
    f: F,
) -> Result<Vec<UnitOutcome<R>>>
where
    U: WorkUnit,
    R: Serialize + DeserializeOwned + Send,
    E: Display,
    F: Fn(&U) -> std::result::Result<R, E> + Sync,
{
    run_units_cached(units, jobs, out_dir, None, f)
}

/// Path of the result with `fingerprint` in a fingerprint cache folder.
pub fn cache_path(cache_dir: &Path, fingerprint: &str) -> PathBuf {
    cache_dir.join(format!("{fingerprint}.json"))
}

/// As [`run_units`], with a cache of results by fingerprint shared by the experiments of one
/// output folder: a unit whose fingerprint is in `cache` takes that result instead of
/// computing it (the fingerprint covers everything that determines a result and not the unit's
/// name, so two scenarios that drive the same runs — `fig5` and `fig6` — compute them once), and
/// every computed result is added to the cache (a hard link to the unit file where possible).
///
/// # Errors
/// As [`run_units`].
pub fn run_units_cached<U, R, E, F>(
    units: &[U],
    jobs: usize,
    out_dir: &Path,
    cache: Option<&Path>,
    f: F,
) -> Result<Vec<UnitOutcome<R>>>
where
    U: WorkUnit,
    R: Serialize + DeserializeOwned + Send,
    E: Display,
    F: Fn(&U) -> std::result::Result<R, E> + Sync,
{
    let from_cache = |u: &U| -> Option<R> {
        let dir = cache?;
        let text = std::fs::read_to_string(cache_path(dir, u.fingerprint())).ok()?;
        let rec: UnitRecord<R> = serde_json::from_str(&text).ok()?;
        (rec.fingerprint == u.fingerprint()).then_some(rec.result)
    };
    let to_cache = |u: &U| {
        if let Some(dir) = cache
            && std::fs::create_dir_all(dir).is_ok()
        {
            let target = cache_path(dir, u.fingerprint());
            let _ = std::fs::remove_file(&target);
            if std::fs::hard_link(unit_path(out_dir, u.id()), &target).is_err() {
                let _ = std::fs::copy(unit_path(out_dir, u.id()), &target);
            }
        }
    };
    let mut seen = HashSet::new();
    for u in units {
        let id = u.id();
        if id.is_empty() || id.contains(['/', '\\']) || id.starts_with('.') {
            return Err(ExperimentError::Unit {
                unit: id.to_string(),
                message: "a unit id must be a non-empty file name (no `/`, `\\` or leading `.`)"
                    .into(),
            });
        }
        if !seen.insert(id) {
            return Err(ExperimentError::DuplicateUnit(id.to_string()));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .thread_name(|i| format!("fastslow-unit-{i}"))
        .build()
        .map_err(|e| ExperimentError::ThreadPool {
            jobs,
            message: e.to_string(),
        })?;

    let progress = Progress::new(units.len());
    let resumed_count = AtomicUsize::new(0);
    let results: Vec<Result<UnitOutcome<R>>> = pool.install(|| {
        units
            .par_iter()
            .map(|u| {
                let id = u.id();
                let stored = stored_unit::<R>(out_dir, id, u.fingerprint());
                if let Stored::Stale { found } = &stored {
                    progress.println(&format!(
                        "unit {id}: the result in {} was made under other settings or by another version (fingerprint {} ≠ {}); recomputing it",
                        unit_path(out_dir, id).display(),
                        if found.is_empty() { "none" } else { found },
                        u.fingerprint()
                    ));
                }
                let out = if let Stored::Fresh(result) = stored {
                    resumed_count.fetch_add(1, Ordering::Relaxed);
                    Ok(UnitOutcome {
                        id: id.to_string(),
                        result,
                        resumed: true,
                    })
                } else if let Some(result) = from_cache(u) {
                    resumed_count.fetch_add(1, Ordering::Relaxed);
                    write_unit(out_dir, id, u.fingerprint(), &result).map(|()| UnitOutcome {
                        id: id.to_string(),
                        result,
                        resumed: true,
                    })
                } else {
                    match f(u) {
                        Ok(result) => write_unit(out_dir, id, u.fingerprint(), &result).map(|()| {
                            to_cache(u);
                            UnitOutcome {
                                id: id.to_string(),
                                result,
                                resumed: false,
                            }
                        }),
                        Err(e) => Err(ExperimentError::Unit {
                            unit: id.to_string(),
                            message: e.to_string(),
                        }),
                    }
                };
                progress.inc();
                out
            })
            .collect()
    });
    progress.finish();

    let mut ok = Vec::with_capacity(results.len());
    let mut failed: Vec<ExperimentError> = Vec::new();
    for r in results {
        match r {
            Ok(o) => ok.push(o),
            Err(e) => failed.push(e),
        }
    }
    match failed.len() {
        0 => Ok(ok),
        1 => Err(failed.remove(0)),
        n => {
            let first = failed.remove(0);
            let rest: Vec<String> = failed.iter().map(|e| e.to_string()).collect();
            Err(ExperimentError::Unit {
                unit: match &first {
                    ExperimentError::Unit { unit, .. } => unit.clone(),
                    _ => String::from("?"),
                },
                message: format!(
                    "{first}; and {} more unit(s) failed: {}",
                    n - 1,
                    rest.join("; ")
                ),
            })
        }
    }
}

/// Writes one unit's result record atomically.
fn write_unit<R: Serialize>(out_dir: &Path, id: &str, fingerprint: &str, result: &R) -> Result<()> {
    let path = unit_path(out_dir, id);
    let rec = UnitRecord {
        unit: id.to_string(),
        fingerprint: fingerprint.to_string(),
        result,
    };
    let text = serde_json::to_string_pretty(&rec).map_err(|e| ExperimentError::Json {
        path: path.clone(),
        message: e.to_string(),
    })?;
    write_atomic(&path, text.as_bytes())
}

/// Whether progress should be drawn: standard error is a terminal and this is not CI.
pub fn progress_enabled() -> bool {
    std::io::stderr().is_terminal() && std::env::var_os("CI").is_none()
}

/// Progress of a sweep on standard error: a bar on a terminal ([`progress_enabled`]), otherwise
/// a line at most every [`PROGRESS_PERIOD_S`] seconds (and at the end), so long runs in batch
/// logs show signs of life without flooding them.
struct Progress {
    bar: indicatif::ProgressBar,
    total: usize,
    done: AtomicUsize,
    start: std::time::Instant,
    last_line: std::sync::Mutex<std::time::Instant>,
}

/// Seconds between two progress lines when standard error is not a terminal.
pub const PROGRESS_PERIOD_S: f64 = 30.0;

impl Progress {
    fn new(total: usize) -> Self {
        let bar = if progress_enabled() {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] {pos}/{len} units, eta {eta}",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar
        } else {
            indicatif::ProgressBar::hidden()
        };
        let now = std::time::Instant::now();
        Progress {
            bar,
            total,
            done: AtomicUsize::new(0),
            start: now,
            last_line: std::sync::Mutex::new(now),
        }
    }

    fn println(&self, line: &str) {
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    fn inc(&self) {
        self.bar.inc(1);
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if self.bar.is_hidden() && done < self.total {
            let Ok(mut last) = self.last_line.lock() else {
                return;
            };
            if last.elapsed().as_secs_f64() >= PROGRESS_PERIOD_S {
                *last = std::time::Instant::now();
                eprintln!(
                    "progress: {done}/{} units after {:.0} s",
                    self.total,
                    self.start.elapsed().as_secs_f64()
                );
            }
        }
    }

    fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests;
