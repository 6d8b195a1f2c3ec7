//! Atomic file output: write to a temporary file beside the target, then rename,
//! so a crash or an error never leaves a half-written image behind.

use crate::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// A fresh temporary path beside `path` (same folder, so the rename is atomic). The name holds
/// the process id, a counter and the clock's nanoseconds, so two writers never pick the same one
/// and a name cannot be planted ahead; it is created with `create_new`, so an existing file or
/// link there is never written through.
fn temp_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // Keep the temporary's name within the usual 255-byte limit of a file name.
    let name: String = name.chars().take(160).collect();
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    let k = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = format!(".{name}.{}.{k}.{nanos:09}.tmp", std::process::id());
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.join(tmp),
        _ => PathBuf::from(tmp),
    }
}

/// Checks that the folder that will hold `path` exists.
pub(crate) fn check_parent(path: &Path) -> Result<()> {
    if let Some(parent) = path.parent() {
        if !parent.as_os_str().is_empty() && !parent.is_dir() {
            return Err(Error::format(path, format!("output folder {} does not exist", parent.display())));
        }
    }
    Ok(())
}

fn create_temp(path: &Path, tmp: &Path) -> Result<std::fs::File> {
    std::fs::OpenOptions::new().write(true).create_new(true).open(tmp).map_err(|e| Error::io(path, e))
}

/// Checks, before any work, that `path` can be written the way `write_atomic` will write it:
/// its folder exists and a temporary file can be created beside it (the temporary is removed
/// again at once). A render that would fail only when it saves its image fails here instead,
/// in well under a second. [`crate::image::io::check_output`] also refuses a folder.
pub fn check_writable(path: &Path) -> Result<()> {
    check_parent(path)?;
    let tmp = temp_path(path);
    create_temp(path, &tmp).map_err(|e| match e {
        Error::Io { err, .. } => {
            let folder = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            Error::format(path, format!("cannot create a file in {}: {err}", folder.display()))
        }
        e => e,
    })?;
    std::fs::remove_file(&tmp).map_err(|e| Error::io(&tmp, e))
}

/// Writes a file atomically: `write` fills a temporary file, which is renamed to `path`
/// only once `write` succeeded and the data is flushed. On failure the temporary file
/// is removed and `path` is untouched.
pub(crate) fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut std::io::BufWriter<std::fs::File>) -> Result<()>,
) -> Result<()> {
    check_parent(path)?;
    let tmp = temp_path(path);
    let file = create_temp(path, &tmp)?;
    let result = (|| {
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        w.flush().map_err(|e| Error::io(path, e))?;
        let file = w.into_inner().map_err(|e| Error::io(path, e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(path, e))?;
        std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes bytes atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(|e| Error::io(path, e)))
}
