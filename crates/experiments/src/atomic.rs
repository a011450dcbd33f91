//! Atomic file writes: write a temporary file in the target's directory, then rename it.
//!
//! A reader (or a restarted sweep) therefore sees either no file or the complete file, never a
//! half-written one; this is what makes resume safe after a killed job.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{ExperimentError, Result};

/// Counter that makes temporary names unique between threads of one process.
static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Marker that every temporary file name contains (used by tests and cleanup).
pub const TEMP_MARKER: &str = ".fastslow-tmp";

/// A temporary path beside `target` that keeps `target`'s extension.
///
/// The extension is kept because some writers (the PNG encoder) pick the format from it. The name
/// starts with a dot and contains the process id and a counter so that concurrent writers, in
/// threads or in other processes of a sharded sweep, never collide.
pub fn temp_path_for(target: &Path) -> PathBuf {
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let stem = target
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = target
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let name = format!(".{stem}{TEMP_MARKER}-{}-{n}{ext}", std::process::id());
    target.with_file_name(name)
}

/// Moves a finished temporary file onto `target`, removing the temporary file on failure.
pub fn commit_temp(temp: &Path, target: &Path) -> Result<()> {
    std::fs::rename(temp, target).map_err(|e| {
        let _ = std::fs::remove_file(temp);
        ExperimentError::io("cannot rename temporary file onto", target, e)
    })
}

/// Writes `bytes` to `path` atomically: [`fastslow_io::write_atomic`] (a unique temporary file
/// in the same folder, fsynced, renamed over the target, the folder fsynced), creating the
/// folder first.
///
/// # Errors
/// [`ExperimentError::Table`] with io's error naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| ExperimentError::io("cannot create directory", dir, e))?;
    }
    Ok(fastslow_io::write_atomic(path, bytes)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_path_keeps_extension_and_directory() {
        let t = temp_path_for(Path::new("/a/b/fig4.png"));
        assert_eq!(t.parent(), Some(Path::new("/a/b")));
        assert_eq!(t.extension().and_then(|e| e.to_str()), Some("png"));
        assert!(t.to_string_lossy().contains(TEMP_MARKER));
        assert_ne!(t, temp_path_for(Path::new("/a/b/fig4.png")));
    }

    #[test]
    fn write_atomic_leaves_only_the_target() {
        let dir = crate::testutil::scratch_dir("atomic");
        let target = dir.join("sub").join("x.json");
        write_atomic(&target, b"{\"a\":1}").unwrap();
        write_atomic(&target, b"{\"a\":2}").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "{\"a\":2}");
        let names: Vec<_> = std::fs::read_dir(target.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, vec!["x.json".to_string()]);
    }

    #[test]
    fn write_atomic_into_a_file_path_fails_naming_it() {
        let dir = crate::testutil::scratch_dir("atomic-bad");
        let blocker = dir.join("plain-file");
        std::fs::write(&blocker, b"x").unwrap();
        let err = write_atomic(&blocker.join("y.json"), b"1").unwrap_err();
        assert!(err.to_string().contains("plain-file"), "{err}");
    }
}
