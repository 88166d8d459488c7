//! Atomic file writes: write a temporary file beside the target, flush it to disk, rename it over
//! the target. A reader (or a run killed at any moment) sees either the old file or the new one,
//! never a torn one.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically with the bytes that `fill` produces.
pub fn write<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> io::Result<()>,
{
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
    // Unique across processes and hosts writing one shared folder (farm chunks may copy the same
    // file side by side, and two nodes can share a pid): pid and the clock's nanoseconds.
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let tmp = dir.join(format!(
        ".{}.tmp-{}-{nanos:09}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut w = BufWriter::with_capacity(1 << 20, File::create(&tmp)?);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&tmp, path)?;
        // Make the rename itself durable.
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Whether `name` is one of [`write()`]'s temporary file names: `.NAME.tmp-PID-NNNNNNNNN`.
pub fn is_temporary(name: &str) -> bool {
    let Some((head, tail)) = name.rsplit_once(".tmp-") else {
        return false;
    };
    let Some((pid, nanos)) = tail.split_once('-') else {
        return false;
    };
    head.len() > 1
        && head.starts_with('.')
        && !pid.is_empty()
        && pid.bytes().all(|b| b.is_ascii_digit())
        && nanos.len() == 9
        && nanos.bytes().all(|b| b.is_ascii_digit())
}

/// Deletes the temporary files that writers killed before their rename left in `dir` (a frame
/// or checkpoint can be hundreds of MB) and returns how many. Only for a folder whose writer
/// holds its lock: another writer's temporary file would be deleted under it.
pub fn remove_temporaries(dir: &Path) -> io::Result<usize> {
    if !dir.is_dir() {
        return Ok(0);
    }
    let mut removed = 0;
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        if entry.file_type()?.is_file() && is_temporary(&entry.file_name().to_string_lossy()) {
            fs::remove_file(entry.path())?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write(path, |w| w.write_all(bytes))
}

/// What [`write_if_changed`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Replaced {
    /// The file already held these bytes; nothing was written.
    Same,
    /// The file was missing or ours and different, and now holds the bytes.
    Written,
    /// The file holds other bytes and `ours` does not recognise it: left untouched.
    Foreign,
}

/// Writes `bytes` to `path` atomically unless the file already holds them, and never over a
/// different file that `ours` does not recognise (for files several processes may copy side
/// by side, such as farm chunks writing the solids of one shot).
pub fn write_if_changed(
    path: &Path,
    bytes: &[u8],
    ours: impl Fn(&Path) -> bool,
) -> io::Result<Replaced> {
    match fs::read(path) {
        Ok(old) if old == bytes => return Ok(Replaced::Same),
        Ok(_) if !ours(path) => return Ok(Replaced::Foreign),
        _ => {}
    }
    write(path, |w| w.write_all(bytes))?;
    Ok(Replaced::Written)
}
