//! Helpers shared by this crate's unit tests.

use std::path::PathBuf;

/// A fresh, empty directory for one test (removed and recreated on each call).
pub(crate) fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join("fastslow-experiments-tests")
        .join(format!("{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}
