//! Checkpoint files: the one seam between the campaign engine and the storage format.
//!
//! A checkpoint is an HDF5 stage-state file written by [`crate::io`] (layout in
//! docs/files.md; every file carries its own content hash, checked on every read).
//!
//! Writing: a temporary file `<name>.tmp-<pid>-<n>` in the same folder, `fsync`, rename to
//! `<name>`, `fsync` of the folder. A kill at any moment leaves either the old state of the
//! folder plus perhaps a `.tmp-` file (deleted on resume) or the complete new file.
//!
//! Test hook: with `TURFSIM_CKPT_PAUSE_MS=n` the writer sleeps n ms between writing the
//! temporary file and renaming it, so a test can kill a process inside a checkpoint write.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::io;
use crate::sim::StageState;

/// Marker in the names of temporary files (anything containing it is an orphan after a kill).
pub const TMP_MARKER: &str = ".tmp-";

/// Checkpoint read/write failures.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Operating-system failure.
    #[error("{path}: {cause}")]
    Os {
        /// File concerned.
        path: PathBuf,
        /// Cause (in the message, so not the error's `source`).
        cause: std::io::Error,
    },
    /// The file is not a complete, intact checkpoint.
    #[error("{path}: {why}")]
    Corrupt {
        /// File concerned.
        path: PathBuf,
        /// What is wrong (truncated, checksum mismatch, undecodable).
        why: String,
    },
}

fn os(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |cause| IoError::Os {
        path: path.to_path_buf(),
        cause,
    }
}

fn from_io(path: &Path, e: io::IoError) -> IoError {
    IoError::Corrupt {
        path: path.to_path_buf(),
        why: e.to_string(),
    }
}

/// blake3 hex of a state's content, independent of the file format.
pub fn state_content_hash(state: &StageState) -> String {
    io::state_content_hash(state)
}

/// blake3 hex of a file's bytes.
pub fn file_blake3(path: &Path) -> Result<String, IoError> {
    let mut h = blake3::Hasher::new();
    let mut f = fs::File::open(path).map_err(os(path))?;
    std::io::copy(&mut f, &mut h).map_err(os(path))?;
    Ok(h.finalize().to_hex().to_string())
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write a file atomically: `write` fills a temporary `<name>.tmp-<pid>-<n>` in the same
/// folder, which is fsynced, hashed and renamed to `path`, then the folder is fsynced.
/// Returns the blake3 hex of the file written. On failure the temporary file is removed.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<String, IoError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().expect("path has a file name");
    let tmp = dir.join(format!(
        "{}{TMP_MARKER}{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    let result = (|| {
        write(&tmp)?;
        fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .map_err(os(&tmp))?;
        let hash = file_blake3(&tmp)?;
        if let Some(ms) = std::env::var("TURFSIM_CKPT_PAUSE_MS")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        fs::rename(&tmp, path).map_err(os(path))?;
        fs::File::open(dir)
            .and_then(|d| d.sync_all())
            .map_err(os(dir))?;
        Ok(hash)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Write `state` to `path` atomically ([`write_atomic`]); returns the blake3 hex of the
/// file written.
pub fn write_state_atomic(path: &Path, state: &StageState) -> Result<String, IoError> {
    write_atomic(path, |tmp| {
        io::write_state(tmp, state).map_err(|e| from_io(tmp, e))
    })
}

/// Write `bytes` to `path` atomically ([`write_atomic`]); returns their blake3 hex.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<String, IoError> {
    write_atomic(path, |tmp| fs::write(tmp, bytes).map_err(os(tmp)))
}

/// Read a checkpoint (the io layer checks format, version and the embedded content hash).
pub fn read_state(path: &Path) -> Result<StageState, IoError> {
    if !path.exists() {
        return Err(IoError::Os {
            path: path.to_path_buf(),
            cause: std::io::Error::new(std::io::ErrorKind::NotFound, "no such checkpoint"),
        });
    }
    io::read_state(path).map_err(|e| from_io(path, e))
}
