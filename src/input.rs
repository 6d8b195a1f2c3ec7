//! Reading input files: regular files only, bounded by their size.
//!
//! A FIFO would block the open (or the read) until another process writes to it, and a device
//! such as `/dev/zero` never ends, so each input is checked to be a regular file before it is
//! opened, and read no further than the size the file system reports (a file that grows
//! meanwhile is cut there).

use crate::{Error, Result};
use std::io::Read;
use std::path::Path;

/// The largest input file read: 4 GiB (an EXR at the default pixel cap is below 2 GiB).
pub const MAX_INPUT_BYTES: u64 = 4 << 30;

/// The bytes of the regular file at `path` (symlinks followed).
pub fn read_input(path: &Path) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    let kind = meta.file_type();
    if !kind.is_file() {
        let what = if kind.is_dir() { "a folder" } else { "not a regular file (a pipe, a socket or a device)" };
        return Err(Error::format(path, format!("is {what}: give a file")));
    }
    let len = meta.len();
    if len > MAX_INPUT_BYTES {
        return Err(Error::Limit {
            path: path.to_path_buf(),
            msg: format!("the file has {len} bytes"),
            limit: MAX_INPUT_BYTES,
            flag: "nothing: split or recompress the file",
        });
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(len).read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}
