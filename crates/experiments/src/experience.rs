//! Persistent experience of closed-loop units (`fastslow run --experience DIR`): a robot that
//! learns across days and restarts.
//!
//! # Semantics
//! - **One memory per unit.** A unit (one learner × propagator × backend × setting × replicate
//!   of a scenario) keeps its memory in `DIR/<unit-id>/`; memories of different units are never
//!   mixed. The memory records [`Scenario::memory_fingerprint`] of the unit's settings and the
//!   configuration of every run it holds; a unit whose settings differ, or whose scenario drives
//!   other configurations on those runs, is refused with an error naming the memory.
//! - **The sequence continues.** A unit whose memory holds runs `1..=n` drives runs
//!   `n + 1 ..= K` (`K`: `--until-run`, default the scenario's `runs`), with the seeds and
//!   configurations those runs have in the scenario, so the plant sees exactly the runs of an
//!   uninterrupted sequence and the tables of the continued runs equal that sequence's rows.
//!   A memory that already holds run `K` or more is an error (nothing left to drive).
//! - **Saved after every run.** After each finished run the learner's stores are written
//!   ([`fastslow_io::ExperienceFile`], atomic) and then `memory.json`, the commit record naming
//!   them (atomic rename), so a crash mid-run loses at most that run: the memory then holds the
//!   runs before it and the next invocation drives the lost run again.
//! - **Learners without a store** (`static`, `fast`, `gp`, which carry nothing from one run to
//!   the next) keep a memory without store files: it records how far the sequence went.
//!
//! # Folder layout (memory format [`MEMORY_FORMAT_VERSION`])
//!
//! | file | contents |
//! |---|---|
//! | `DIR/<unit-id>/memory.json` | [`MemoryRecord`]: format name and version, unit id, settings fingerprint, learner, runs held and their configurations, the store file of each actuator |
//! | `DIR/<unit-id>/v.<run>.parquet`, `omega.<run>.parquet` | each actuator's store after run `<run>` (files no record names are left-overs of a crash, removed at the next save) |
//!
//! # Store ↔ experience file mapping
//! One [`fastslow_io::ExperienceFile`] per actuator. Each stored run ([`RunExport`]) is one `run`
//! row (its id, `valid = true`: invalid runs never enter a store, and `run` rows marked invalid
//! are skipped on import; its total statistics) and, for a run with vertices, one `vertex` row
//! per vertex of its span `first_vertex + j` holding the store's **prefix sum** `prefix[j + 1]`
//! (the statistics of the run's points at vertices `first_vertex ..= first_vertex + j`, not of
//! that vertex alone: the store keeps prefix sums, and storing them as they are makes the round
//! trip bit-exact, which differences would not be). `prefix[0]` is zero and not stored. The
//! statistics' eight numbers map onto the file's columns by name: `sum_w` = `n`, `xtlx_ij` =
//! `xtx_ij`, `xtly_i` = `xty_i`, `ytly` = `yty`. The live run is never stored (a run becomes
//! experience when it finishes); the id the next run gets is in `memory.json`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fastslow_io::ExperienceFile;
use fastslow_learn::{
    ActuatorLearner, EXPERIENCE_SCHEMA_VERSION, ExperienceExport, RunExport, StoreExport,
};
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};
use crate::scenario::{Scenario, UnitSpec};

/// Version of the memory folder layout ([`MemoryRecord`]) written and read by this build.
pub const MEMORY_FORMAT_VERSION: u32 = 1;

/// Name of the commit record in a unit's memory folder.
pub const RECORD_FILE: &str = "memory.json";

const FORMAT_NAME: &str = "fastslow-memory";

/// `memory.json`: what a unit's memory holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MemoryRecord {
    /// Always `"fastslow-memory"`.
    pub format: String,
    /// [`MEMORY_FORMAT_VERSION`] of the writer.
    pub version: u32,
    /// Id of the unit the memory belongs to.
    pub unit: String,
    /// [`Scenario::memory_fingerprint`] of the unit's settings.
    pub fingerprint: String,
    /// Learner name.
    pub learner: String,
    /// Runs held (`1..=runs` have been driven); the next run is `runs + 1`.
    pub runs: u32,
    /// Configuration of each run held (`configurations[i]` is run `i + 1`).
    pub configurations: Vec<String>,
    /// Store file of each actuator (`v`, `omega`) in the memory folder; empty for learners
    /// without a store.
    pub stores: BTreeMap<String, StoreFile>,
    /// Crate version of the writer (for the record; not checked).
    pub crate_version: String,
}

/// One actuator's store file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StoreFile {
    /// File name inside the unit's memory folder.
    pub file: String,
    /// Id the next finished run gets in that store.
    pub next_id: u64,
}

/// A unit's memory folder: opened (and checked against the unit) before its first run.
#[derive(Debug, Clone)]
pub struct Memory {
    dir: PathBuf,
    record: MemoryRecord,
}

fn bad(path: &Path, message: impl Into<String>) -> ExperimentError {
    ExperimentError::Experience {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The memory folder of `unit` in `root`.
pub fn unit_dir(root: &Path, unit: &UnitSpec) -> PathBuf {
    root.join(&unit.id)
}

impl Memory {
    /// Opens `unit`'s memory in `root` (an empty one when the unit has none yet) and checks it:
    /// format and version, unit, settings fingerprint, and that the scenario drives the same
    /// configurations on the runs it holds. The store files are read and checked too, so a
    /// corrupt memory is found before anything runs.
    ///
    /// # Errors
    /// [`ExperimentError::Experience`] naming the file and what is wrong.
    pub fn open(root: &Path, scenario: &Scenario, unit: &UnitSpec) -> Result<Memory> {
        let planned = scenario.configuration_per_run()?;
        Memory::open_in(
            unit_dir(root, unit),
            &unit.id,
            &unit.learner,
            &scenario.memory_fingerprint(unit),
            Some(&planned),
        )
    }

    /// Opens the memory in folder `dir` of the memory `id` of a learner `learner` made under
    /// settings with `fingerprint` (an empty one when `dir` holds none). With `planned`, the
    /// label (configuration) of each run it holds must equal `planned[run - 1]`, and it may hold
    /// at most `planned.len()` runs. Checked and read as [`Memory::open`].
    ///
    /// # Errors
    /// As [`Memory::open`].
    pub fn open_in(
        dir: PathBuf,
        id: &str,
        learner: &str,
        fingerprint: &str,
        planned: Option<&[String]>,
    ) -> Result<Memory> {
        let path = dir.join(RECORD_FILE);
        if learner == "gp" {
            // The GP keeps the previous run's raw points, which no store exports: a continued
            // sequence would not be the uninterrupted one.
            return Err(bad(
                &dir,
                "learner `gp` carries the previous run's points, which are not saved: persistent experience supports static, fast, longterm and fastslow",
            ));
        }
        let record = match std::fs::read_to_string(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => MemoryRecord {
                format: FORMAT_NAME.into(),
                version: MEMORY_FORMAT_VERSION,
                unit: id.to_string(),
                fingerprint: fingerprint.to_string(),
                learner: learner.to_string(),
                runs: 0,
                configurations: Vec::new(),
                stores: BTreeMap::new(),
                crate_version: env!("CARGO_PKG_VERSION").into(),
            },
            Err(e) => return Err(bad(&path, format!("cannot read: {e}"))),
            Ok(text) => read_record(&path, &text)?,
        };
        if record.unit != id || record.learner != learner {
            return Err(bad(
                &path,
                format!(
                    "belongs to `{}` (learner `{}`), not `{id}` (learner `{learner}`): memories are never mixed",
                    record.unit, record.learner
                ),
            ));
        }
        if record.fingerprint != fingerprint {
            return Err(bad(
                &path,
                format!(
                    "was made under other settings (fingerprint {} ≠ {fingerprint} of `{id}`): the learner, controller, plant, course, seeds or sample period differ; use another --experience folder for these settings",
                    record.fingerprint
                ),
            ));
        }
        if record.configurations.len() != record.runs as usize {
            return Err(bad(
                &path,
                format!(
                    "says it holds {} runs but lists {} configurations",
                    record.runs,
                    record.configurations.len()
                ),
            ));
        }
        if let Some(planned) = planned {
            if record.runs as usize > planned.len() {
                return Err(bad(
                    &path,
                    format!(
                        "holds {} runs, more than the scenario's sequence of {}",
                        record.runs,
                        planned.len()
                    ),
                ));
            }
            if let Some(i) =
                (0..record.runs as usize).find(|&i| record.configurations[i] != planned[i])
            {
                return Err(bad(
                    &path,
                    format!(
                        "run {} was driven in configuration `{}`, the scenario drives `{}` on it",
                        i + 1,
                        record.configurations[i],
                        planned[i]
                    ),
                ));
            }
        }
        let memory = Memory { dir, record };
        memory.load_stores()?;
        Ok(memory)
    }

    /// Runs held (`1..=runs` driven).
    pub fn runs(&self) -> u32 {
        self.record.runs
    }

    /// The commit record.
    pub fn record(&self) -> &MemoryRecord {
        &self.record
    }

    /// The stores as the learner imports them (`None` without store files).
    fn load_stores(&self) -> Result<Option<ExperienceExport>> {
        if self.record.stores.is_empty() {
            return Ok(None);
        }
        let get = |axis: &str| -> Result<StoreExport> {
            let f = self.record.stores.get(axis).ok_or_else(|| {
                bad(
                    &self.dir.join(RECORD_FILE),
                    format!("names no store file for actuator `{axis}`"),
                )
            })?;
            if f.file.contains(['/', '\\']) || f.file.starts_with('.') {
                return Err(bad(
                    &self.dir.join(RECORD_FILE),
                    format!("store file `{}` is not a plain file name", f.file),
                ));
            }
            let path = self.dir.join(&f.file);
            let file = ExperienceFile::read(&path)?;
            if file.store_version != EXPERIENCE_SCHEMA_VERSION {
                // Checked here too (the learner does on import), so it is found up front.
                return Err(bad(
                    &path,
                    format!(
                        "store schema version {} (this build reads version {EXPERIENCE_SCHEMA_VERSION})",
                        file.store_version
                    ),
                ));
            }
            to_export(&path, &file, f.next_id)
        };
        Ok(Some(ExperienceExport {
            schema_version: EXPERIENCE_SCHEMA_VERSION,
            v: get("v")?,
            omega: get("omega")?,
        }))
    }

    /// Gives `learner` the memory's experience (nothing for an empty memory).
    ///
    /// # Errors
    /// [`ExperimentError::Experience`] when the memory has stores and the learner keeps none, or
    /// the other way round (after runs), or the learner refuses them (another schema version,
    /// malformed statistics).
    pub fn restore(&self, learner: &mut dyn ActuatorLearner) -> Result<()> {
        let path = self.dir.join(RECORD_FILE);
        match self.load_stores()? {
            Some(e) => learner
                .import_experience(&e)
                .map_err(|err| bad(&path, format!("the learner refuses it: {err}"))),
            None if self.record.runs > 0 && learner.export_experience().is_some() => Err(bad(
                &path,
                format!(
                    "holds {} runs but no store files, and learner `{}` keeps a store",
                    self.record.runs,
                    learner.name()
                ),
            )),
            None => Ok(()),
        }
    }

    /// Records that run `run` (in `config`) finished: writes the learner's stores (if it keeps
    /// any), then the commit record, then removes store files no record names.
    ///
    /// # Errors
    /// [`ExperimentError::Experience`] when `run` does not follow the runs held; an I/O error
    /// naming the file.
    pub fn save(&mut self, learner: &dyn ActuatorLearner, run: u32, config: &str) -> Result<()> {
        let path = self.dir.join(RECORD_FILE);
        if run != self.record.runs + 1 {
            return Err(bad(
                &path,
                format!(
                    "run {run} finished, but the memory holds runs 1..={}",
                    self.record.runs
                ),
            ));
        }
        std::fs::create_dir_all(&self.dir)
            .map_err(|e| ExperimentError::io("cannot create", &self.dir, e))?;
        let mut record = self.record.clone();
        record.stores.clear();
        if let Some(e) = learner.export_experience() {
            for (axis, store) in [("v", &e.v), ("omega", &e.omega)] {
                let file = format!("{axis}.{run}.parquet");
                from_export(store).write(self.dir.join(&file))?;
                record.stores.insert(
                    axis.into(),
                    StoreFile {
                        file,
                        next_id: store.next_id,
                    },
                );
            }
        }
        record.runs = run;
        record.configurations.push(config.to_string());
        record.crate_version = env!("CARGO_PKG_VERSION").into();
        let text = serde_json::to_string_pretty(&record).map_err(|e| ExperimentError::Json {
            path: path.clone(),
            message: e.to_string(),
        })?;
        fastslow_io::write_atomic(&path, text.as_bytes())?;
        self.record = record;
        // Left-overs: earlier runs' store files and those of a crash before the record.
        if let Ok(entries) = std::fs::read_dir(&self.dir) {
            for entry in entries.flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                let named = self.record.stores.values().any(|f| f.file == name);
                if name.ends_with(".parquet") && !named {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        Ok(())
    }
}

/// A fingerprint (16 hex digits) of any serialisable description of settings, for memories
/// outside scenarios (`fastslow eval --experience`): stable across runs and machines.
pub fn settings_fingerprint(settings: &impl Serialize) -> String {
    let text = serde_json::to_string(settings).unwrap_or_default();
    format!(
        "{:016x}",
        crate::scenario::derive_seed(crate::scenario::fnv1a64(text.as_bytes()), &["memory"], &[])
    )
}

fn read_record(path: &Path, text: &str) -> Result<MemoryRecord> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| bad(path, format!("not a memory record (invalid JSON: {e})")))?;
    if value.get("format").and_then(|f| f.as_str()) != Some(FORMAT_NAME) {
        return Err(bad(
            path,
            format!("not a memory record (no \"format\": \"{FORMAT_NAME}\")"),
        ));
    }
    match value.get("version").and_then(|v| v.as_u64()) {
        Some(v) if v == u64::from(MEMORY_FORMAT_VERSION) => {}
        other => {
            return Err(bad(
                path,
                format!(
                    "memory format version {} (this build reads version {MEMORY_FORMAT_VERSION})",
                    other.map_or("none".to_string(), |v| v.to_string())
                ),
            ));
        }
    }
    serde_json::from_value(value).map_err(|e| bad(path, format!("malformed memory record: {e}")))
}

/// The store's eight numbers ([`fastslow_learn::STATS_FIELDS`] order: `xtx_00, xtx_01, xtx_10,
/// xtx_11, xty_0, xty_1, yty, n`) in the file's column order ([`fastslow_io::STAT_COLUMNS`]:
/// `sum_w, xtlx_00, …, ytly`).
fn to_columns(a: &[f64; 8]) -> [f64; 8] {
    [a[7], a[0], a[1], a[2], a[3], a[4], a[5], a[6]]
}

/// Inverse of [`to_columns`].
fn from_columns(c: &[f64; 8]) -> [f64; 8] {
    [c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[0]]
}

/// One actuator's store as an experience file (see the module docs, *mapping*).
pub fn from_export(e: &StoreExport) -> ExperienceFile {
    let mut f = ExperienceFile {
        store_version: e.schema_version,
        ..ExperienceFile::default()
    };
    for r in &e.runs {
        let id = i64::try_from(r.id).unwrap_or(i64::MAX);
        f.runs.run.push(id);
        f.runs.valid.push(true);
        f.runs.total.push(to_columns(&r.total));
        for (j, p) in r.prefix.iter().enumerate().skip(1) {
            f.vertices.run.push(id);
            // A span past u32::MAX is refused by the store's own checks; saturate here.
            f.vertices
                .vertex
                .push(u32::try_from(u64::from(r.first_vertex) + j as u64 - 1).unwrap_or(u32::MAX));
            f.vertices.stats.push(to_columns(p));
        }
    }
    f
}

/// An experience file as one actuator's store (see the module docs, *mapping*); `next_id` from
/// the commit record.
///
/// # Errors
/// [`ExperimentError::Experience`] naming `path` for a negative run id or vertex rows of a run
/// that are not consecutive vertices in order.
pub fn to_export(path: &Path, f: &ExperienceFile, next_id: u64) -> Result<StoreExport> {
    let mut by_run: BTreeMap<i64, Vec<(u32, [f64; 8])>> = BTreeMap::new();
    for i in 0..f.vertices.run.len() {
        let (Some(v), Some(s)) = (f.vertices.vertex.get(i), f.vertices.stats.get(i)) else {
            break; // lengths were checked by the reader
        };
        by_run
            .entry(f.vertices.run[i])
            .or_default()
            .push((*v, from_columns(&s)));
    }
    let mut runs = Vec::with_capacity(f.runs.run.len());
    for (i, &id) in f.runs.run.iter().enumerate() {
        if !f.runs.valid.get(i).copied().unwrap_or(false) {
            continue;
        }
        let Some(total) = f.runs.total.get(i) else {
            break;
        };
        let uid = u64::try_from(id).map_err(|_| bad(path, format!("run id {id} is negative")))?;
        let rows = by_run.remove(&id).unwrap_or_default();
        let first_vertex = rows.first().map_or(0, |r| r.0);
        let mut prefix = Vec::with_capacity(if rows.is_empty() { 0 } else { rows.len() + 1 });
        if !rows.is_empty() {
            prefix.push([0.0; 8]);
        }
        for (j, (v, s)) in rows.iter().enumerate() {
            if u64::from(*v) != u64::from(first_vertex) + j as u64 {
                return Err(bad(
                    path,
                    format!(
                        "run {id}: its vertex rows are not consecutive vertices from {first_vertex} (row {} has vertex {v})",
                        j + 1
                    ),
                ));
            }
            prefix.push(*s);
        }
        runs.push(RunExport {
            id: uid,
            first_vertex,
            prefix,
            total: from_columns(&total),
        });
    }
    Ok(StoreExport {
        schema_version: f.store_version,
        next_id,
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastslow_learn::{ActuatorSample, LearnerConfig, ModelQuery, learner_by_name};

    fn drive(l: &mut dyn ActuatorLearner, run: u32) {
        l.start_run();
        for k in 0..60u32 {
            let t = f64::from(k) * 0.1 + f64::from(run);
            let s = ActuatorSample::from_measurements(
                Some(10 + k / 3),
                1.0 + t.sin() / 3.0,
                0.9 + (t / 7.0).cos() / 5.0,
                0.95 + (t / 5.0).sin() / 4.0,
                0.3 * t.cos(),
                0.25 * (t * 1.3).sin(),
                0.2 * (t / 3.0).sin(),
                0.1,
            );
            l.observe(&s).unwrap();
            l.model(&ModelQuery {
                vertex: Some(10 + k / 3),
                upcoming: 5,
            })
            .unwrap();
        }
        l.finish_run();
    }

    /// Store → file → store is bit-exact, and a learner fed the file's experience builds the
    /// models of the learner that drove the runs.
    #[test]
    fn store_file_round_trip_is_bit_exact() {
        let cfg = LearnerConfig::default();
        let mut a = learner_by_name("fastslow", &cfg).unwrap();
        for run in 1..=3 {
            drive(a.as_mut(), run);
        }
        let e = a.export_experience().unwrap();
        let dir = crate::testutil::scratch_dir("experience-map");
        for store in [&e.v, &e.omega] {
            let p = dir.join("s.parquet");
            from_export(store).write(&p).unwrap();
            let back = to_export(&p, &ExperienceFile::read(&p).unwrap(), store.next_id).unwrap();
            assert_eq!(&back, store);
        }
        let mut b = learner_by_name("fastslow", &cfg).unwrap();
        b.import_experience(&e).unwrap();
        // Both at the start of run 4 (import starts a live run), then through it.
        a.start_run();
        b.start_run();
        let q = ModelQuery {
            vertex: Some(14),
            upcoming: 6,
        };
        assert_eq!(a.model(&q).unwrap(), b.model(&q).unwrap());
        drive(a.as_mut(), 4);
        drive(b.as_mut(), 4);
        assert_eq!(a.export_experience(), b.export_experience());
    }

    #[test]
    fn non_consecutive_vertex_rows_are_refused() {
        let cfg = LearnerConfig::default();
        let mut a = learner_by_name("longterm", &cfg).unwrap();
        drive(a.as_mut(), 1);
        let mut f = from_export(&a.export_experience().unwrap().omega);
        f.vertices.vertex[1] += 1;
        let e = to_export(Path::new("m.parquet"), &f, 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not consecutive"), "{e}");
    }
}
