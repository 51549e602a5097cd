//! Atomic file replacement: write `<path>.tmp`, fsync it, rename it over `path`, fsync the
//! directory. A kill at any moment leaves either the old file or the new one under `path`
//! (plus, at worst, a stale `.tmp` that the next write replaces), never a torn file.

use std::ffi::OsString;
use std::fs::File;
use std::path::{Path, PathBuf};

use crate::model::Scene;
use crate::sim::StageState;

use super::{IoError, file_blake3, layout};

/// `<path>.tmp` (the suffix appended to the whole file name).
pub fn tmp_path(path: &Path) -> PathBuf {
    let mut s = OsString::from(path.as_os_str());
    s.push(".tmp");
    PathBuf::from(s)
}

fn fs_err(path: &Path, op: &'static str) -> impl FnOnce(std::io::Error) -> IoError {
    let path = path.to_path_buf();
    move |cause| IoError::Fs { path, op, cause }
}

/// Write with `write` to the temporary name, make it durable and move it into place.
fn atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<String, IoError> {
    let tmp = tmp_path(path);
    let result = (|| {
        write(&tmp)?;
        // HDF5 has flushed and closed the file; make its bytes durable.
        File::open(&tmp)
            .map_err(fs_err(&tmp, "open the file to fsync it"))?
            .sync_all()
            .map_err(fs_err(&tmp, "fsync the file"))?;
        // The hash of the bytes that will sit under `path` (rename does not change them).
        let hash = file_blake3(&tmp)?;
        std::fs::rename(&tmp, path).map_err(fs_err(path, "rename the temporary file over"))?;
        sync_parent_dir(path)?;
        Ok(hash)
    })();
    if result.is_err() {
        // Best effort: do not leave a partial temporary behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// fsync the directory holding `path`, so the rename itself survives a crash.
fn sync_parent_dir(path: &Path) -> Result<(), IoError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    #[cfg(unix)]
    {
        File::open(dir)
            .map_err(fs_err(dir, "open the directory to fsync it"))?
            .sync_all()
            .map_err(fs_err(dir, "fsync the directory"))?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Atomic: write to `<path>.tmp`, flush + fsync the file, rename to `path`, fsync the
/// directory. Returns the blake3 hex of the final file's bytes.
pub fn write_state_atomic(path: &Path, state: &StageState) -> Result<String, IoError> {
    atomically(path, |tmp| layout::write_state(tmp, state))
}

/// Atomic scene write, as [`write_state_atomic`]. Returns the blake3 hex of the file.
pub fn write_scene_atomic(path: &Path, scene: &Scene) -> Result<String, IoError> {
    atomically(path, |tmp| layout::write_scene(tmp, scene))
}

/// Atomic write of bytes (text outputs: VTK files, tables), as [`write_state_atomic`].
/// Returns the blake3 hex of the file.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<String, IoError> {
    atomically(path, |tmp| {
        std::fs::write(tmp, bytes).map_err(fs_err(tmp, "write the file"))
    })
}
