//! Run directories and the files in them: one writer per directory, new directories that never
//! overwrite a run, atomic writes, and JSON-lines reading.

use std::fs::{File, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The file in a run or experiment directory that its writer holds locked.
pub const LOCK_FILE: &str = ".lock";

/// A directory held by this process, for as long as the value lives: an exclusive OS lock
/// (`flock`) on `<dir>/.lock`, which holds the holder's process id. The kernel releases the lock
/// when the process ends, `kill -9` included, so a lock is never left behind; the file stays, and
/// means nothing once no process holds it.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

/// Takes the lock of `dir` (creating the directory if need be), or says which process holds
/// it. Two processes never write into one run or experiment directory at once.
pub fn lock_dir(dir: &Path) -> Result<DirLock> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    lock_file(&dir.join(LOCK_FILE), &dir.display().to_string())
}

/// Takes the lock `path` (a file, created if need be) of what `held` names, or says which
/// process holds it.
pub fn lock_file(path: &Path, held: &str) -> Result<DirLock> {
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| Error::io(path, e))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            return Err(Error::Busy {
                what: held.to_string(),
                holder: holder.trim().parse().ok(),
            });
        }
        // A file system without locks (some cluster file systems): the run goes on, unguarded,
        // rather than not at all.
        Err(TryLockError::Error(e)) => {
            eprintln!(
                "warning: cannot lock {} ({e}); a second process on {held} would not be refused",
                path.display()
            );
            return Ok(DirLock { _file: file });
        }
    }
    file.set_len(0).map_err(|e| Error::io(path, e))?;
    file.rewind().map_err(|e| Error::io(path, e))?;
    write!(file, "{}", std::process::id()).map_err(|e| Error::io(path, e))?;
    file.flush().map_err(|e| Error::io(path, e))?;
    Ok(DirLock { _file: file })
}

/// [`lock_file`], waiting up to `patience` for a holder that is ending: a job started again at
/// once after its parent was killed finds the job it replaces still releasing its lock.
pub fn lock_file_waiting(
    path: &Path,
    held: &str,
    patience: std::time::Duration,
) -> Result<DirLock> {
    let start = std::time::Instant::now();
    loop {
        match lock_file(path, held) {
            Err(Error::Busy { .. }) if start.elapsed() < patience => {
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            other => return other,
        }
    }
}

/// Whether `dir` holds nothing but its lock file.
fn holds_nothing(dir: &Path) -> Result<bool> {
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        if entry.file_name() != LOCK_FILE {
            return Ok(false);
        }
    }
    Ok(true)
}

/// Creates `dir` for a new run, refusing one that already holds files (its lock file aside).
/// A directory that holds a run's `config.toml` but neither its `summary.json` nor a resume
/// point is an unfinished run that cannot continue, and is named as one.
pub fn create_run_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !holds_nothing(dir)? {
        if dir.join("config.toml").is_file() && !dir.join("summary.json").exists() {
            return Err(Error::UnfinishedRun(dir.to_path_buf()));
        }
        return Err(Error::RunDirExists(dir.to_path_buf()));
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// A run directory under `root` that does not exist yet: `root/<base>`, else `root/<base>-2`, ...
pub fn fresh_run_dir(root: &Path, base: &str) -> PathBuf {
    let mut candidate = root.join(base);
    let mut k = 2;
    while candidate.exists() {
        candidate = root.join(format!("{base}-{k}"));
        k += 1;
    }
    candidate
}

/// Writes `bytes` to `path` through a uniquely named temporary file in the same directory and
/// a rename, so a reader (or a run killed half-way) sees the old file or the new one, never a
/// part of either.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| Error::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| Error::io(tmp.path(), e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Reads a JSON-lines file, one `T` per line.
pub fn read_jsonl<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    text.lines()
        .map(|l| {
            serde_json::from_str(l).map_err(|e| Error::Serde {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })
        })
        .collect()
}
