//! Run directories and the files in them: new directories that never overwrite a run, atomic
//! writes, and JSON-lines reading.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Creates `dir` for a new run, refusing one that already holds files.
pub fn create_run_dir(dir: &Path) -> Result<()> {
    if dir.exists() {
        let mut entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        if entries.next().is_some() {
            return Err(Error::RunDirExists(dir.to_path_buf()));
        }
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
