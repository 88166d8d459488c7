//! One writer per output folder.
//!
//! Every command that writes into a folder (a frame cache, a mesh folder, a study) first takes an
//! exclusive advisory lock on `DIR/.rankine.lock` (`flock` through `std::fs::File::try_lock`).
//! The operating system releases it when the process ends in any way, `kill -9` included, so a
//! stale lock file on disk never blocks anybody: only a live holder does. The file records who
//! holds it (pid, start time, command line) so that a second writer can say whom it waits for.
//! Readers (`rankine mesh` reading a cache that is being simulated, `farm status`) take no lock;
//! they see only complete frames because every file is written atomically.
//!
//! Meshing a frame range (`rankine mesh --frames A..B`, the farm's array tasks) may share a mesh
//! folder with other ranges: it holds the folder's lock *shared* and an exclusive lock on
//! `DIR/.rankine-frames-A-B.lock`, and refuses when a live writer holds a range that overlaps
//! its own. A run over the whole folder holds the folder lock exclusively, so it excludes every
//! ranged run and the other way round.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// Name of the folder lock file.
pub const LOCK_FILE: &str = ".rankine.lock";

/// Another process is writing the folder.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// The folder (or an overlapping frame range of it) is locked by a live process.
    #[error("{} is being written by {holder}; nothing was changed. Fix: wait for it to finish, stop it, or choose another output folder", dir.display())]
    Busy {
        /// The folder.
        dir: PathBuf,
        /// Who holds the lock, as recorded in its lock file ("pid N (started ..., rankine ...)").
        holder: String,
    },
    /// The lock file cannot be created or locked.
    #[error("{}: cannot lock the output folder: {source}. Fix: check that the folder is writable", path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
}

/// A held lock; dropping it (or the process ending) releases it.
#[derive(Debug)]
pub struct OutputLock {
    _folder: File,
    _range: Option<File>,
}

impl OutputLock {
    /// Takes the exclusive lock on `dir` (created if missing).
    pub fn exclusive(dir: &Path) -> Result<Self, LockError> {
        let folder = open(dir, LOCK_FILE)?;
        try_lock(&folder, dir, LOCK_FILE, false)?;
        record(&folder, dir, LOCK_FILE)?;
        Ok(Self {
            _folder: folder,
            _range: None,
        })
    }

    /// Takes the folder lock of `dir` shared and frames `a..=b` exclusively; refuses when a live
    /// writer holds the whole folder or a range that overlaps `a..=b`.
    pub fn frames(dir: &Path, a: u64, b: u64) -> Result<Self, LockError> {
        let folder = open(dir, LOCK_FILE)?;
        try_lock(&folder, dir, LOCK_FILE, true)?;
        let name = range_file(a, b);
        let range = open(dir, &name)?;
        try_lock(&range, dir, &name, false)?;
        record(&range, dir, &name)?;
        for (other, (c, d)) in range_files(dir)? {
            if other == name || d < a || c > b {
                continue;
            }
            let f = open(dir, &other)?;
            try_lock(&f, dir, &other, true)?;
        }
        Ok(Self {
            _folder: folder,
            _range: Some(range),
        })
    }
}

fn range_file(a: u64, b: u64) -> String {
    format!(".rankine-frames-{a}-{b}.lock")
}

/// A frame-range lock file: its name and inclusive range.
type RangeFile = (String, (u64, u64));

/// The frame-range lock files in `dir` with their ranges.
fn range_files(dir: &Path) -> Result<Vec<RangeFile>, LockError> {
    let io = |source| LockError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(io)? {
        let name = e.map_err(io)?.file_name().to_string_lossy().into_owned();
        let range = name
            .strip_prefix(".rankine-frames-")
            .and_then(|s| s.strip_suffix(".lock"))
            .and_then(|s| s.split_once('-'))
            .and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?)));
        if let Some(r) = range {
            out.push((name, r));
        }
    }
    Ok(out)
}

fn open(dir: &Path, name: &str) -> Result<File, LockError> {
    let path = dir.join(name);
    let io = |source| LockError::Io {
        path: path.clone(),
        source,
    };
    std::fs::create_dir_all(dir).map_err(io)?;
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io)
}

fn try_lock(f: &File, dir: &Path, name: &str, shared: bool) -> Result<(), LockError> {
    let got = if shared {
        f.try_lock_shared()
    } else {
        f.try_lock()
    };
    match got {
        Ok(()) => Ok(()),
        Err(TryLockError::WouldBlock) => Err(LockError::Busy {
            dir: dir.to_path_buf(),
            holder: holder(dir, name),
        }),
        Err(TryLockError::Error(source)) => Err(LockError::Io {
            path: dir.join(name),
            source,
        }),
    }
}

/// Who holds `dir/name`, from what the holder wrote into it. Ranged meshing holds the folder
/// lock shared and records itself in its range file, so a live range holder is named first.
fn holder(dir: &Path, name: &str) -> String {
    let read = |name: &str| {
        let mut text = String::new();
        File::open(dir.join(name))
            .and_then(|mut f| f.read_to_string(&mut text))
            .ok()
            .map(|_| text.trim().to_string())
            .filter(|t| !t.is_empty())
    };
    let live_range = || {
        range_files(dir)
            .unwrap_or_default()
            .into_iter()
            .find_map(|(other, _)| {
                let f = File::open(dir.join(&other)).ok()?;
                match f.try_lock_shared() {
                    Err(TryLockError::WouldBlock) => read(&other),
                    _ => None,
                }
            })
    };
    let text = if name == LOCK_FILE {
        live_range().or_else(|| read(name))
    } else {
        read(name)
    };
    text.unwrap_or_else(|| "another process (it recorded nothing)".into())
}

/// Writes who holds the lock into the (locked) file: "pid N (started TIME, COMMAND)".
fn record(mut f: &File, dir: &Path, name: &str) -> Result<(), LockError> {
    let command: Vec<String> = std::env::args().collect();
    let text = format!(
        "pid {} (started {}, {})\n",
        std::process::id(),
        humantime::format_rfc3339_seconds(std::time::SystemTime::now()),
        command.join(" ")
    );
    let io = |source| LockError::Io {
        path: dir.join(name),
        source,
    };
    f.set_len(0).map_err(io)?;
    f.rewind().map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)?;
    f.flush().map_err(io)
}
