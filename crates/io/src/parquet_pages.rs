//! A check of a Parquet file's page headers before polars decodes it.
//!
//! Polars trusts the value counts in the page headers: a data page claiming a negative count
//! (`num_values` is an `i32` cast to `usize`) makes the decoder reserve ~2⁶¹ bytes, and a failed
//! allocation aborts the process — no `catch_unwind` can turn that into an error. A single
//! flipped byte in a page header is enough (found by sweeping one-byte edits of a log file).
//! So every reader walks the pages first, with polars' own header parser, and refuses counts
//! that cannot belong to the row group. This reads headers only (no decompression, no
//! decoding): O(pages), small next to the decode.

use std::io::Cursor;

use polars_buffer::Buffer;
use polars_parquet::parquet::page::CompressedPage;
use polars_parquet::parquet::read::{PageReader, read_metadata};

/// Why a file's pages cannot be decoded safely (one line, for [`crate::IoError::Format`]).
pub(crate) fn check(buffer: &Buffer<u8>) -> Result<(), String> {
    let file_len = buffer.len();
    let meta = read_metadata(&mut Cursor::new(buffer.as_ref()))
        .map_err(|e| crate::raw::first_line(&e.to_string()))?;
    for (g, group) in meta.row_groups.iter().enumerate() {
        let rows = group.num_rows();
        for column in group.parquet_columns() {
            let corrupt = |what: String| {
                let path = &column.descriptor().path_in_schema;
                let name = path
                    .iter()
                    .map(|p| p.as_str())
                    .collect::<Vec<_>>()
                    .join(".");
                format!("the file is corrupt (row group {g}, column `{name}`: {what})")
            };
            let range = column.byte_range();
            if range.start > range.end || range.end > file_len as u64 {
                return Err(corrupt(format!(
                    "its bytes {}..{} lie outside the file of {file_len} bytes",
                    range.start, range.end
                )));
            }
            let declared = column.num_values();
            if declared < 0 || declared as u64 > rows as u64 {
                return Err(corrupt(format!("{declared} values for {rows} rows")));
            }
            let mut reader = Cursor::new(buffer.clone());
            reader.set_position(range.start);
            let mut seen = 0usize;
            // `max_page_size` bounds the allocation for one page: no page is larger than the file.
            for page in PageReader::new(reader, column, Vec::new(), file_len) {
                let page = page.map_err(|e| corrupt(crate::raw::first_line(&e.to_string())))?;
                if let CompressedPage::Data(data) = page {
                    let n = data.num_values();
                    // `seen <= rows` holds: every page is checked before it is counted.
                    if n > rows - seen {
                        return Err(corrupt(
                            // `n` is the header's `i32` sign-extended: `as i32` shows what the file says.
                            format!("a page of {} values after {seen} of {rows} rows", n as i32),
                        ));
                    }
                    seen += n;
                }
            }
        }
    }
    Ok(())
}
