//! Checkpoint files: the one seam between the campaign's worker pool and the storage
//! format.
//!
//! A checkpoint is an HDF5 stage-state file written by [`crate::io`] (layout in
//! docs/files.md; every file carries its own content hash, checked on every read), by the
//! one atomic writer [`crate::io::write_atomic`]: a temporary file
//! `<name>.tmp-<pid>-<random>-<host>` in the same folder, `fsync`, rename to `<name>`,
//! `fsync` of the folder. A kill at any moment leaves either the old state of the folder
//! plus perhaps a `.tmp-` file (deleted on resume once its writer is certainly gone,
//! [`TmpWriter::orphaned`]) or the complete new file.

use std::path::Path;

use crate::io;
use crate::sim::StageState;

pub use crate::io::{
    FOREIGN_TMP_AGE, FULL_DISK_BYTES, IoError, TMP_MARKER, TmpWriter, file_blake3,
    state_content_hash, write_bytes_atomic, write_folder_atomic, write_state_atomic,
};

/// Read a checkpoint (the io layer checks format, version and the embedded content hash).
pub fn read_state(path: &Path) -> Result<StageState, IoError> {
    if !path.exists() {
        return Err(IoError::Fs {
            path: path.to_path_buf(),
            op: "open the checkpoint",
            cause: std::io::Error::new(std::io::ErrorKind::NotFound, "no such checkpoint"),
        });
    }
    io::read_state(path)
}
