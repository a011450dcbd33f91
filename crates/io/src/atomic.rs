//! Atomic file writes, the output-folder check, and writing a polars frame as CSV or Parquet.
//!
//! A reader (or a crashed sweep) never sees a half-written file: bytes go to a temporary file
//! `FILE.<pid>.<random>.tmp` in the same directory (same file system, so the rename is atomic
//! on POSIX), are flushed to disk, and the temporary file is renamed over `FILE`. The name is
//! unique per call, so any number of threads and processes may write into one folder, even to
//! the same `FILE`: each rename is atomic, and the last one wins with a complete file.
//!
//! # Durability (fsync)
//!
//! 1. The temporary file is `fsync`ed **before** the rename. Without it, a crash shortly after
//!    the rename can leave `FILE` empty or truncated on file systems that reorder metadata and
//!    data (ext4 with `delalloc`, XFS, btrfs): the very failure atomic writes exist to prevent.
//!    An error here is an error of the write.
//! 2. The directory is `fsync`ed **after** the rename (Unix only), so the new name itself
//!    survives a power loss; otherwise `FILE` may revert to its old content after a crash. This
//!    is best effort: the data are already complete and visible, and some file systems (network
//!    and FUSE mounts) reject `fsync` on a directory, so a failure there is ignored.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use polars::prelude::*;

use crate::error::{IoError, Result};
use crate::raw::Format;

/// Writes `bytes` to `path` atomically: to a unique temporary file `path.<pid>.<random>.tmp` in
/// the same directory, `fsync`ed, then renamed over `path` (see the module docs on durability).
/// Missing parent directories are created.
///
/// Safe to call concurrently from several threads or processes, also for the same `path`: every
/// call has its own temporary file, and `path` always holds one complete write.
///
/// # Errors
/// [`IoError::Io`] naming the file and the step that failed; the temporary file is removed.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let io = |action: String, error| IoError::Io {
        path: path.to_path_buf(),
        action,
        error,
    };
    let dir = parent_dir(path);
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir).map_err(|e| io("creating its directory".into(), e))?;
    }
    let tmp = tmp_path(path);
    let result = (|| {
        // `create_new`: never reuse (and clobber) a file of that name, however unlikely.
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(format!("writing {}", tmp.display()), e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(format!("renaming {} to it", tmp.display()), e)
    })?;
    sync_dir(dir.unwrap_or(Path::new(".")));
    Ok(())
}

/// Creates the directory `dir` (and its parents) if needed and proves that files can be
/// written there, by writing, reading back and removing a small probe file through the same
/// path as [`write_atomic`]. Call it on an `--out` folder **before** any work starts, so that
/// an unwritable folder is reported at once rather than after hours of computing.
///
/// # Errors
/// [`IoError::NotADirectory`] if `dir` exists and is not a directory; [`IoError::Io`] naming
/// `dir` if it cannot be created or a file cannot be written, read back or removed there
/// (permissions, a read-only or full file system).
pub fn ensure_writable_dir(dir: impl AsRef<Path>) -> Result<()> {
    let dir = dir.as_ref();
    let io = |action: &str, error| IoError::Io {
        path: dir.to_path_buf(),
        action: action.to_owned(),
        error,
    };
    if dir.exists() && !dir.is_dir() {
        return Err(IoError::NotADirectory {
            path: dir.to_path_buf(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| io("creating the directory", e))?;
    let probe = tmp_path(&dir.join(".fastslow-write-test"));
    let content = b"fastslow write test\n";
    let result = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&probe)?;
        f.write_all(content)?;
        f.sync_all()?;
        drop(f);
        if std::fs::read(&probe)? != content {
            return Err(std::io::Error::other(
                "the probe file read back differently",
            ));
        }
        std::fs::remove_file(&probe)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&probe);
        return Err(io("test-writing a file in it", e));
    }
    Ok(())
}

/// The directory of `path`, `None` for a bare file name.
fn parent_dir(path: &Path) -> Option<&Path> {
    path.parent().filter(|d| !d.as_os_str().is_empty())
}

/// Makes a rename in `dir` durable (Unix); best effort, see the module docs.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Suffix of every temporary file this crate writes (`FILE.<pid>.<random>.tmp`).
pub const TEMP_SUFFIX: &str = ".tmp";

/// `dir/name.ext` → `dir/name.ext.<pid>.<random>.tmp`, unique per call: the process id
/// separates processes, and the random part (a per-process random key hashed with a counter
/// and the clock) separates calls, threads, and processes that reuse a pid.
pub(crate) fn tmp_path(path: &Path) -> PathBuf {
    use std::hash::{BuildHasher, Hasher};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    static KEY: std::sync::OnceLock<std::collections::hash_map::RandomState> =
        std::sync::OnceLock::new();
    let mut h = KEY
        .get_or_init(std::collections::hash_map::RandomState::new)
        .build_hasher();
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    h.write_u128(nanos);
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(format!(
        ".{}.{:016x}{TEMP_SUFFIX}",
        std::process::id(),
        h.finish()
    ));
    path.with_file_name(name)
}

/// Encodes `df` in `format` and writes it atomically to `path`.
pub(crate) fn write_frame(path: &Path, format: Format, df: &mut DataFrame) -> Result<()> {
    let mut buf: Vec<u8> = Vec::new();
    let encoded = match format {
        // Floats are written in their shortest round-trip form; nulls as empty cells.
        Format::Csv => CsvWriter::new(&mut buf).include_header(true).finish(df),
        Format::Parquet => ParquetWriter::new(&mut buf)
            .with_compression(ParquetCompression::Zstd(None))
            .finish(df)
            .map(|_| ()),
    };
    encoded.map_err(|e| IoError::Format {
        path: path.to_path_buf(),
        action: "encoding".into(),
        message: e.to_string(),
    })?;
    write_atomic(path, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_are_unique_and_beside_the_target() {
        let a = tmp_path(Path::new("/x/y/table.csv"));
        let b = tmp_path(Path::new("/x/y/table.csv"));
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("/x/y")));
        let name = a.file_name().unwrap().to_string_lossy().into_owned();
        let pid = format!("table.csv.{}.", std::process::id());
        assert!(name.starts_with(&pid) && name.ends_with(".tmp"), "{name}");
    }
}
