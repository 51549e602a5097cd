//! The error type of the storage layer (scene, stage-state and checkpoint files, atomic
//! writes): every variant names the file and the problem.

use std::path::PathBuf;

use hdf5_metno as hdf5;

/// Why reading or writing a scene, stage-state (checkpoint) or output file failed.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// A file-system operation (create, open, read, fsync, rename, remove) failed.
    // The cause is in the message, not the `source` (it printed twice under `{:#}`).
    #[error("{}: cannot {op}: {cause}", path.display())]
    Fs {
        /// The file or directory concerned.
        path: PathBuf,
        /// What was being done, e.g. "fsync the file".
        op: &'static str,
        /// The operating-system error.
        cause: std::io::Error,
    },
    /// A write failed on a (nearly) full disk.
    #[error(
        "{}: the disk is full ({free_bytes} bytes free): {cause}. Free some space, then \
         resume: the files written before this one are intact",
        path.display()
    )]
    DiskFull {
        /// File concerned.
        path: PathBuf,
        /// Bytes still available to this user on its file system.
        free_bytes: u64,
        /// The failure as reported (HDF5's own text about a short write, for one).
        cause: String,
    },
    /// The HDF5 library refused an operation (unreadable, truncated or damaged file,
    /// missing object, wrong type).
    #[error("{}: HDF5 error while {what}: {cause} (file missing, truncated or corrupt?)", path.display())]
    Hdf5 {
        /// The file concerned.
        path: PathBuf,
        /// What was being read or written, e.g. "reading dataset `tubes/positions_um`".
        what: String,
        /// The library's error (in the message, so not the error's `source`).
        cause: hdf5::Error,
    },
    /// The file is HDF5 but not the kind of turfsim file asked for.
    #[error("{}: not a {expected:?} file: root attribute `format` is {found}", path.display())]
    WrongFormat {
        /// The file concerned.
        path: PathBuf,
        /// What was found (quoted value, or a description such as "missing").
        found: String,
        /// The `format` value expected.
        expected: String,
    },
    /// The file's `format_version` is not one this build can read.
    #[error(
        "{}: {format} format_version {found} is not supported: this build reads version {supported}{}",
        path.display(),
        if *found > *supported as i64 {
            " (the file was written by a newer turfsim; upgrade)"
        } else {
            " (the file was written by an older turfsim, whose results this build does not reproduce; regenerate it, or read it with that version)"
        }
    )]
    UnsupportedVersion {
        /// The file concerned.
        path: PathBuf,
        /// The file's `format` attribute.
        format: String,
        /// The version found in the file.
        found: i64,
        /// The newest version this build reads.
        supported: u32,
    },
    /// The file decodes but its contents are inconsistent (bad offsets, shapes, codes).
    #[error("{}: corrupt or inconsistent file: {what}", path.display())]
    Corrupt {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong.
        what: String,
    },
    /// The content hash recomputed from the decoded data differs from the one stored at
    /// write time: the file was damaged (or edited by another tool).
    #[error(
        "{}: content hash mismatch (file damaged or edited outside turfsim): stored {stored}, recomputed {computed}",
        path.display()
    )]
    HashMismatch {
        /// The file concerned.
        path: PathBuf,
        /// Hash stored in the root attribute `content_blake3`.
        stored: String,
        /// Hash of what was read.
        computed: String,
    },
    /// The in-memory data cannot be written as it is (e.g. a tube with an odd number of
    /// coordinate blocks, a label containing a NUL byte).
    #[error("{}: refusing to write: {what}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong with the data.
        what: String,
    },
}
