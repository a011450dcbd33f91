//! An experiment's output folder, and merging the folders of a sharded sweep.
//!
//! Layout of `OUT/<name>/` (SPEC §7):
//!
//! | file | written by |
//! |---|---|
//! | `units/<unit-id>.json` | [`run_units`](crate::run_units), one per finished unit |
//! | `table.parquet`, `table.csv` | [`write_experiment`] |
//! | `summary.md` | [`write_experiment`]: description, figures embedded, the table |
//! | `fig*.png`, `fig*.svg` | the [`plot`](crate::plot) functions |
//! | `manifest.json` | [`write_experiment`] ([`Manifest`]) |
//!
//! A shard (`--shard K/N`) writes the same layout with only its units and rows. [`merge`] unions
//! the shards' folders: it checks that they ran the same scenario, copies every unit file, stacks
//! the tables in unit order (so a merged table equals the one of an unsharded run) and checks
//! that every unit of the scenario is present. Figures and the summary depend on the experiment,
//! so the caller redraws them from the merged table.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use fastslow_io::{Column, Table};

use crate::atomic::write_atomic;
use crate::error::{ExperimentError, Result};
use crate::harness::Shard;
use crate::manifest::Manifest;
use crate::plot::FigureFiles;

/// Name of the column that holds the unit id of a row; when present, [`merge`] orders rows by it.
pub const UNIT_COLUMN: &str = "unit";

/// The files [`write_experiment`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExperimentFiles {
    /// `table.parquet`.
    pub parquet: PathBuf,
    /// `table.csv`.
    pub csv: PathBuf,
    /// `summary.md`.
    pub summary: PathBuf,
    /// `manifest.json`.
    pub manifest: PathBuf,
}

/// Writes the table (Parquet and CSV), `summary.md` and `manifest.json` of one experiment into
/// `dir`, each atomically.
///
/// The summary has the scenario's description, `notes` (free Markdown, e.g. whether the paper's
/// claims hold), every figure embedded by relative path (PNG, with a link to the SVG), the table
/// and how to reproduce it.
///
/// # Errors
/// [`ExperimentError::Table`] when the table cannot be written, [`ExperimentError::Io`] /
/// [`ExperimentError::Json`] for the other files.
pub fn write_experiment(
    dir: &Path,
    table: &Table,
    figures: &[FigureFiles],
    manifest: &Manifest,
    notes: &str,
) -> Result<ExperimentFiles> {
    std::fs::create_dir_all(dir)
        .map_err(|e| ExperimentError::io("cannot create directory", dir, e))?;
    let parquet = dir.join("table.parquet");
    let csv = dir.join("table.csv");
    table.write_parquet(&parquet)?;
    table.write_csv(&csv)?;
    let summary = dir.join("summary.md");
    write_atomic(
        &summary,
        summary_markdown(table, figures, manifest, notes).as_bytes(),
    )?;
    let manifest = manifest.write(dir)?;
    Ok(ExperimentFiles {
        parquet,
        csv,
        summary,
        manifest,
    })
}

/// The text of `summary.md` (see [`write_experiment`]).
pub fn summary_markdown(
    table: &Table,
    figures: &[FigureFiles],
    manifest: &Manifest,
    notes: &str,
) -> String {
    let mut md = format!("# {}: {}\n\n", manifest.name, manifest.description);
    if manifest.quick {
        md.push_str(
            "> **Quick mode**: reduced runs/learners (`--quick`); not the full experiment.\n\n",
        );
    }
    if !notes.trim().is_empty() {
        md.push_str(notes.trim_end());
        md.push_str("\n\n");
    }
    for f in figures {
        let name = |p: &Path| {
            p.file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        };
        let png = name(&f.png);
        let stem = png.trim_end_matches(".png");
        md.push_str(&format!(
            "![{stem}]({png})\n\n([SVG]({}))\n\n",
            name(&f.svg)
        ));
    }
    md.push_str(&table.to_markdown());
    md.push_str(&format!(
        "\nReproduce: `{}` (base seed {}; crate {}, revision {}).\n",
        manifest.reproduce,
        manifest.base_seed,
        manifest.crate_version,
        manifest.git_revision.as_deref().unwrap_or("unknown"),
    ));
    md
}

/// One merged experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedExperiment {
    /// Experiment (scenario) name.
    pub name: String,
    /// Its merged folder, `out/<name>`.
    pub dir: PathBuf,
    /// The merged manifest (shard `1/1`).
    pub manifest: Manifest,
    /// The stacked table, rows in unit order when it has a [`UNIT_COLUMN`].
    pub table: Table,
    /// Number of unit result files merged.
    pub units: usize,
}

/// Merges the result folders of a sharded sweep into `out`.
///
/// Each of `dirs` is either one experiment's folder (it holds `manifest.json`) or a folder of
/// experiment folders (a shard's `--out`). For every experiment found: the manifests must agree
/// (same scenario document and overrides), every unit file must carry the fingerprint the
/// scenario gives that unit (the same unit twice must have identical content), every unit of the
/// scenario must be present, and the `table.parquet` parts are stacked and ordered by unit.
/// Everything is read and checked **before anything is written**, so a refused merge leaves
/// `out` as it was. Then unit files, `table.parquet`, `table.csv` and `manifest.json` are written
/// to `out/<name>/`; the caller redraws figures and summaries (see `crate::report`).
///
/// `out/<name>` must not already hold results unless `force` is set (a merge must not silently
/// replace a finished folder).
///
/// # Errors
/// [`ExperimentError::Merge`] for no experiment found, disagreeing manifests, stale, conflicting
/// or missing units (naming them), or a non-empty target without `force`;
/// [`ExperimentError::Table`] / [`ExperimentError::Io`] / [`ExperimentError::Json`] when a file
/// cannot be read or written.
pub fn merge(dirs: &[PathBuf], out: &Path, force: bool) -> Result<Vec<MergedExperiment>> {
    let merge_err = |message: String| ExperimentError::Merge { message };
    // name -> part folders
    let mut parts: BTreeMap<String, Vec<PathBuf>> = BTreeMap::new();
    for d in dirs {
        let mut found = Vec::new();
        if Manifest::path(d).is_file() {
            found.push(d.clone());
        } else {
            let entries = std::fs::read_dir(d)
                .map_err(|e| ExperimentError::io("cannot read directory", d, e))?;
            for e in entries {
                let e = e.map_err(|e| ExperimentError::io("cannot read directory", d, e))?;
                if Manifest::path(&e.path()).is_file() {
                    found.push(e.path());
                }
            }
        }
        if found.is_empty() {
            return Err(merge_err(format!(
                "`{}` holds no experiment results (no manifest.json in it or its subfolders)",
                d.display()
            )));
        }
        for f in found {
            let m = Manifest::read(&f)?;
            parts.entry(m.name.clone()).or_default().push(f);
        }
    }

    // Pass 1: read and check everything.
    struct Plan {
        name: String,
        dir: PathBuf,
        manifest: Manifest,
        table: Table,
        files: BTreeMap<String, Vec<u8>>,
    }
    let mut plans = Vec::new();
    for (name, folders) in parts {
        let manifests: Vec<Manifest> = folders
            .iter()
            .map(|f| Manifest::read(f))
            .collect::<Result<_>>()?;
        let first = &manifests[0];
        for (m, f) in manifests.iter().zip(&folders).skip(1) {
            if m.document != first.document || m.overrides != first.overrides {
                return Err(merge_err(format!(
                    "`{}` and `{}` ran different versions of scenario `{name}` (scenario, flags or --quick differ)",
                    folders[0].display(),
                    f.display()
                )));
            }
        }
        let scenario = first.scenario()?;
        let expected: HashMap<String, crate::scenario::UnitSpec> = scenario
            .units()
            .into_iter()
            .map(|u| (u.id.clone(), u))
            .collect();
        let dir = out.join(&name);
        if !force && Manifest::path(&dir).is_file() && !folders.iter().any(|f| same_dir(f, &dir)) {
            return Err(merge_err(format!(
                "`{}` already holds results; merge into an empty folder or pass --force to replace them",
                dir.display()
            )));
        }
        let mut files: BTreeMap<String, Vec<u8>> = BTreeMap::new();
        let mut tables = Vec::new();
        for f in &folders {
            let src = f.join("units");
            if src.is_dir() {
                let entries = std::fs::read_dir(&src)
                    .map_err(|e| ExperimentError::io("cannot read directory", &src, e))?;
                for e in entries {
                    let e = e.map_err(|e| ExperimentError::io("cannot read directory", &src, e))?;
                    let file = e.file_name().to_string_lossy().into_owned();
                    let Some(id) = file.strip_suffix(".json") else {
                        continue; // temporary files of an interrupted writer, foreign files
                    };
                    if file.starts_with('.') {
                        continue;
                    }
                    let Some(unit) = expected.get(id) else {
                        continue; // a unit of another version of the scenario: not ours
                    };
                    let bytes = std::fs::read(e.path())
                        .map_err(|err| ExperimentError::io("cannot read", e.path(), err))?;
                    if let crate::harness::Stored::Stale { found } =
                        crate::harness::stored_unit::<serde_json::Value>(f, id, &unit.fingerprint)
                    {
                        return Err(merge_err(format!(
                            "unit `{id}` in `{}` was made under other settings (fingerprint {found}, the scenario gives {}); rerun that shard",
                            e.path().display(),
                            unit.fingerprint
                        )));
                    }
                    match files.get(id) {
                        Some(prev) if *prev != bytes => {
                            return Err(merge_err(format!(
                                "unit `{id}` of `{name}` has different results in two shards (`{}` differs)",
                                e.path().display()
                            )));
                        }
                        Some(_) => {}
                        None => {
                            files.insert(id.to_string(), bytes);
                        }
                    }
                }
            }
            let t = f.join("table.parquet");
            if t.is_file() {
                let table = Table::read_parquet(&t)?;
                if table.n_columns() > 0 {
                    tables.push(table);
                }
            }
        }
        let mut missing: Vec<&str> = expected
            .keys()
            .filter(|id| !files.contains_key(id.as_str()))
            .map(String::as_str)
            .collect();
        missing.sort_unstable();
        if !missing.is_empty() {
            return Err(merge_err(format!(
                "experiment `{name}` is incomplete: {} of {} units missing ({}); merge every shard, or rerun the missing ones",
                missing.len(),
                expected.len(),
                missing.join(", ")
            )));
        }
        let table = order_by_unit(Table::vstack(&tables)?, &scenario)?;
        let mut manifest = Manifest::new(&scenario, Shard::ALL, &scenario.units());
        manifest.git_revision = first.git_revision.clone();
        plans.push(Plan {
            name,
            dir,
            manifest,
            table,
            files,
        });
    }

    // Pass 2: write.
    let mut merged = Vec::new();
    for p in plans {
        let units_dir = p.dir.join("units");
        std::fs::create_dir_all(&units_dir)
            .map_err(|e| ExperimentError::io("cannot create directory", &units_dir, e))?;
        for (id, bytes) in &p.files {
            write_atomic(&units_dir.join(format!("{id}.json")), bytes)?;
        }
        p.table.write_parquet(p.dir.join("table.parquet"))?;
        p.table.write_csv(p.dir.join("table.csv"))?;
        p.manifest.write(&p.dir)?;
        merged.push(MergedExperiment {
            name: p.name,
            dir: p.dir,
            manifest: p.manifest,
            table: p.table,
            units: p.files.len(),
        });
    }
    Ok(merged)
}

/// Whether two paths name the same existing folder.
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Reorders rows by the position of their [`UNIT_COLUMN`] value in the scenario's unit list
/// (stable, so rows of one unit keep their order); a table without that column is returned as is.
fn order_by_unit(table: Table, scenario: &crate::scenario::Scenario) -> Result<Table> {
    let Some(ids) = table.str(UNIT_COLUMN) else {
        return Ok(table);
    };
    let position: HashMap<String, usize> = scenario
        .units()
        .into_iter()
        .enumerate()
        .map(|(i, u)| (u.id, i))
        .collect();
    let mut perm: Vec<usize> = (0..ids.len()).collect();
    perm.sort_by_key(|&r| position.get(&ids[r]).copied().unwrap_or(usize::MAX));
    let mut out = Table::new();
    for name in table.names() {
        let col = match table.column(name) {
            Some(Column::F64(v)) => Column::F64(perm.iter().map(|&r| v[r]).collect()),
            Some(Column::I64(v)) => Column::I64(perm.iter().map(|&r| v[r]).collect()),
            Some(Column::Str(v)) => Column::Str(perm.iter().map(|&r| v[r].clone()).collect()),
            None => continue, // cannot happen: `name` comes from the table itself
        };
        out.push_column(name, col)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
