//! Helpers shared by the end-to-end tests of the `fastslow` command.
// Each test file uses a subset of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs `fastslow ARGS` from the repository root (quiet: `CI` set, so no progress bar).
pub fn fastslow(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fastslow"))
        .args(args)
        .current_dir(repo())
        .env("CI", "true")
        .output()
        .unwrap()
}

/// An empty scratch directory unique to this test process, test file and name.
pub fn scratch(file: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("fastslow-{file}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}
