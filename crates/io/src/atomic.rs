//! Atomic file writes, and writing a polars frame as CSV or Parquet through them.
//!
//! A reader (or a crashed sweep) never sees a half-written file: bytes go to `FILE.tmp` in the
//! same directory (same file system, so the rename is atomic on POSIX), are flushed to disk, and
//! the temporary file is renamed over `FILE`.

use std::io::Write;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::error::{IoError, Result};
use crate::raw::Format;

/// Writes `bytes` to `path` atomically: to `path` + `.tmp` first, then renamed over `path`.
/// Missing parent directories are created.
///
/// Two processes writing the same `path` at once share the temporary name; give each shard its
/// own output file.
///
/// # Errors
/// [`IoError::Io`] naming the file and the step that failed; the temporary file is removed.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let io = |action: &str, source| IoError::Io {
        path: path.to_path_buf(),
        action: action.to_owned(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| io("creating its directory", e))?;
    }
    let tmp = tmp_path(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(&format!("writing {}", tmp.display()), e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(&format!("renaming {} to it", tmp.display()), e)
    })
}

/// `dir/name.ext` → `dir/name.ext.tmp`.
fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    name.push(".tmp");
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
