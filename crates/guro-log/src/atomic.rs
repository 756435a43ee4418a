//! Files that are either untouched or complete: written to a temporary sibling and renamed.
//!
//! Every file GuRO-rs writes (logs, checkpoints, configs, CSV, plots) goes through these, so a
//! crash or a full disk never leaves a half-written file at the target path.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::error::{Context, ContextError};

/// Opens `path` for writing through a temporary sibling file, so that bad paths fail before any
/// work starts. Returns the temporary path and the open file.
///
/// # Errors
/// When the directory does not exist or cannot be written; the message names `path`.
pub fn open_atomic(path: &Path) -> Result<(PathBuf, File), ContextError> {
    let name = path
        .file_name()
        .with_context(|| format!("'{}' is not a file path", path.display()))?
        .to_string_lossy()
        .to_string();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if path.is_dir() {
        crate::bail!("cannot write '{}': it is a directory", path.display());
    }
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let file = File::create(&tmp).with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok((tmp, file))
}

/// Removes the temporary files that [`open_atomic`] left in `dir` for processes that are no
/// longer running (a writer killed before its rename); returns how many. Files of a live
/// process are kept. Where the system has no `/proc` to ask, nothing is removed.
///
/// ```
/// let dir = tempfile::tempdir()?;
/// let (tmp, _) = guro_log::open_atomic(&dir.path().join("metrics.csv"))?;
/// assert_eq!(guro_log::atomic::remove_stale(dir.path()), 0); // this process is alive
/// assert!(tmp.exists());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[must_use = "the count says whether anything was cleaned up"]
pub fn remove_stale(dir: &Path) -> usize {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return 0;
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        // `.{name}.{pid}.tmp`
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.strip_suffix(".tmp"))
            .and_then(|n| n.rsplit_once('.'))
            .and_then(|(_, pid)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if !proc.join(pid.to_string()).exists() && std::fs::remove_file(entry.path()).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Renames a finished temporary file onto its target.
///
/// # Errors
/// When the rename fails; the message names both paths.
pub fn commit_atomic(tmp: &Path, path: &Path) -> Result<(), ContextError> {
    std::fs::rename(tmp, path).with_context(|| format!("cannot move '{}' to '{}'", tmp.display(), path.display()))
}

/// Writes `bytes` to `path` through [`open_atomic`] and [`commit_atomic`]: the target is
/// either untouched or complete.
///
/// # Errors
/// When the file cannot be written or moved into place; the message names `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ContextError> {
    use std::io::Write;
    let (tmp, mut file) = open_atomic(path)?;
    let written = file.write_all(bytes).and_then(|()| file.sync_all());
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(e).with_context(|| format!("cannot write '{}'", path.display()));
    }
    commit_atomic(&tmp, path)
}
