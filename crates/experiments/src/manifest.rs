//! `manifest.json`: what produced a result folder (scenario, seeds, backends, versions).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::error::{ExperimentError, Result};
use crate::harness::Shard;
use crate::scenario::Scenario;

/// Contents of `OUT/<name>/manifest.json`.
///
/// It holds no time stamp on purpose: the same command on the same revision writes the same
/// manifest, so result folders can be compared byte for byte.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The scenario exactly as run (after `--quick` reductions).
    pub scenario: Scenario,
    /// Whether `--quick` reductions were applied.
    pub quick: bool,
    /// The shard this process ran (`"K/N"`), `"1/1"` for a whole sweep.
    pub shard: String,
    /// Base seed of the scenario.
    pub base_seed: u64,
    /// Seed of every unit of the scenario (all shards), by unit id.
    pub unit_seeds: BTreeMap<String, u64>,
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
    /// The manifest of running `scenario` (already reduced if `quick`) on `shard`.
    pub fn new(scenario: &Scenario, quick: bool, shard: Shard) -> Manifest {
        Manifest {
            scenario: scenario.clone(),
            quick,
            shard: shard.to_string(),
            base_seed: scenario.seeds.base,
            unit_seeds: scenario
                .units()
                .into_iter()
                .map(|u| (u.id, u.seed))
                .collect(),
            backends: scenario.backends.clone(),
            propagators: scenario.propagators.clone(),
            crate_version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: git_revision(),
        }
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
    fn manifest_round_trips_and_lists_every_unit_seed() {
        let s = Scenario::builtin("timing").unwrap();
        let m = Manifest::new(&s, false, Shard::parse("2/3").unwrap());
        assert_eq!(m.shard, "2/3");
        assert_eq!(m.unit_seeds.len(), 4 * 2 * 2);
        assert_eq!(m.crate_version, env!("CARGO_PKG_VERSION"));
        if let Some(rev) = &m.git_revision {
            assert_eq!(rev.len(), 40);
        }
        let dir = crate::testutil::scratch_dir("manifest");
        let path = m.write(&dir).unwrap();
        assert!(path.ends_with("manifest.json"));
        assert_eq!(Manifest::read(&dir).unwrap(), m);
    }
}
