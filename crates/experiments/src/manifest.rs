//! `manifest.json`: what produced a result folder (scenario, seeds, backends, versions).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::error::{ExperimentError, Result};
use crate::harness::Shard;
use crate::scenario::{Origin, Overrides, Scenario, UnitSpec};

/// One unit of a result folder, as the manifest lists it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestUnit {
    /// The unit's seed.
    pub seed: u64,
    /// Its fingerprint ([`Scenario::fingerprint`]).
    pub fingerprint: String,
}

/// Contents of `OUT/<name>/manifest.json`.
///
/// It holds no time stamp on purpose: the same command on the same revision writes the same
/// manifest, so result folders can be compared byte for byte. It lists the units **actually in
/// the folder's table**, each with its fingerprint, so a folder cannot claim settings its
/// results were not made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Scenario name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// Where the scenario came from.
    pub origin: Origin,
    /// Command-line overrides applied to it.
    pub overrides: Overrides,
    /// The command that reproduces the folder ([`Scenario::reproduce_command`]).
    pub reproduce: String,
    /// The scenario document exactly as run (after overrides and `--quick`); rebuild the
    /// scenario with [`Manifest::scenario`].
    pub document: toml::Table,
    /// Whether `--quick` reductions were applied.
    pub quick: bool,
    /// The shard this process ran (`"K/N"`), `"1/1"` for a whole sweep.
    pub shard: String,
    /// Base seed of the scenario.
    pub base_seed: u64,
    /// Swept keys (the table has one column per key).
    pub swept: Vec<String>,
    /// The units whose results the table holds, by id.
    pub units: BTreeMap<String, ManifestUnit>,
    /// QP backends used.
    pub backends: Vec<String>,
    /// Uncertainty propagators used.
    pub propagators: Vec<String>,
    /// Version of this crate (the workspace version).
    pub crate_version: String,
    /// `git rev-parse HEAD` of the source tree the binary was built from, `None` when unknown.
    pub git_revision: Option<String>,
}

impl Manifest {
    /// The manifest of running `units` of `scenario` (already reduced if quick) on `shard`.
    pub fn new(scenario: &Scenario, shard: Shard, units: &[UnitSpec]) -> Manifest {
        Manifest {
            name: scenario.name.clone(),
            description: scenario.description.clone(),
            origin: scenario.origin.clone(),
            overrides: scenario.overrides.clone(),
            reproduce: scenario.reproduce_command(),
            document: scenario.document.clone(),
            quick: scenario.is_quick(),
            shard: shard.to_string(),
            base_seed: scenario.seeds.base,
            swept: scenario
                .sweep
                .keys()
                .iter()
                .map(|k| k.to_string())
                .collect(),
            units: units
                .iter()
                .map(|u| {
                    (
                        u.id.clone(),
                        ManifestUnit {
                            seed: u.seed,
                            fingerprint: u.fingerprint.clone(),
                        },
                    )
                })
                .collect(),
            backends: scenario.backends.clone(),
            propagators: scenario.propagators.clone(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: git_revision(),
        }
    }

    /// The scenario this manifest records, checked again from its document.
    ///
    /// # Errors
    /// As [`Scenario::from_document`] (a manifest from another version may no longer check).
    pub fn scenario(&self) -> Result<Scenario> {
        Scenario::from_document(
            self.document.clone(),
            self.origin.clone(),
            self.overrides.clone(),
        )
    }

    /// Path of the manifest in a result folder.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("manifest.json")
    }

    /// Writes `dir/manifest.json` atomically (pretty-printed JSON).
    ///
    /// # Errors
    /// [`ExperimentError::Io`] / [`ExperimentError::Json`] naming the file.
    pub fn write(&self, dir: &Path) -> Result<PathBuf> {
        let path = Self::path(dir);
        let text = serde_json::to_string_pretty(self).map_err(|e| ExperimentError::Json {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write_atomic(&path, text.as_bytes())?;
        Ok(path)
    }

    /// Reads `dir/manifest.json`.
    ///
    /// # Errors
    /// [`ExperimentError::Io`] when it cannot be read, [`ExperimentError::Json`] when it does not
    /// parse.
    pub fn read(dir: &Path) -> Result<Manifest> {
        let path = Self::path(dir);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ExperimentError::io("cannot read manifest", &path, e))?;
        serde_json::from_str(&text).map_err(|e| ExperimentError::Json {
            path,
            message: e.to_string(),
        })
    }
}

/// The git revision of the source tree this crate was compiled from, if `git` and that tree are
/// available at run time (`None` for an installed binary whose sources are gone, or without git).
///
/// Asked of the build's source directory rather than the current directory so that running the
/// command from inside some other repository does not record that repository's revision. It is
/// the tree's current `HEAD`, which differs from the build's if commits were made since.
pub fn git_revision() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["-C", env!("CARGO_MANIFEST_DIR"), "rev-parse", "HEAD"])
        .stderr(std::process::Stdio::null())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let rev = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (rev.len() >= 40 && rev.chars().all(|c| c.is_ascii_hexdigit())).then_some(rev)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifest_round_trips_and_lists_its_units() {
        let s = Scenario::builtin("timing").unwrap();
        let units = s.units();
        let mine = Shard::parse("2/3").unwrap().select(units.iter().cloned());
        let m = Manifest::new(&s, Shard::parse("2/3").unwrap(), &mine);
        assert_eq!(m.shard, "2/3");
        assert_eq!(m.units.len(), mine.len());
        assert!(m.units.len() < units.len());
        assert_eq!(m.crate_version, env!("CARGO_PKG_VERSION"));
        if let Some(rev) = &m.git_revision {
            assert_eq!(rev.len(), 40);
        }
        let dir = crate::testutil::scratch_dir("manifest");
        let path = m.write(&dir).unwrap();
        assert!(path.ends_with("manifest.json"));
        let back = Manifest::read(&dir).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.scenario().unwrap(), s);
    }
}
