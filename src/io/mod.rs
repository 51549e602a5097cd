//! Storage and output: HDF5 scene and stage-state (checkpoint) files, atomic writes,
//! hashes, and deterministic SVG figures.
//!
//! The file layout is documented in `docs/files.md` and is readable with h5py alone.
//! Every file carries the content hash of what it holds (root attribute
//! `content_blake3`); readers recompute it and refuse a file whose data do not match, so a
//! damaged checkpoint is an error, never a silently different state.
//!
//! - [`write_scene`], [`read_scene`], [`write_state`], [`read_state`]: plain writes/reads.
//! - [`write_scene_atomic`], [`write_state_atomic`], [`write_bytes_atomic`],
//!   [`write_folder_atomic`]: temporary name, fsync, rename, fsync of the directory; the
//!   file writes return the blake3 of the file's bytes (for the ledger).
//! - [`scene_content_hash`], [`state_content_hash`]: hashes of the content, independent
//!   of HDF5 encoding details; the reference for "bit-identical results".
//! - [`file_blake3`]: hash of a file's bytes (to verify a checkpoint before resuming).

mod atomic;
mod error;
pub mod figures;
mod hash;
pub mod host;
mod layout;
mod schema;
pub mod stdout;
pub mod svg;
pub mod vtk;

pub use atomic::{
    FOREIGN_TMP_AGE, FULL_DISK_BYTES, TMP_MARKER, TmpWriter, write_atomic, write_bytes_atomic,
    write_folder_atomic, write_scene_atomic, write_state_atomic,
};
pub use error::IoError;
pub use hash::{CONTENT_HASH_TAG, file_blake3, scene_content_hash, state_content_hash};
pub use layout::{
    FORMAT_VERSION, SCENE_FORMAT, STATE_FORMAT, read_scene, read_state, write_scene, write_state,
};
