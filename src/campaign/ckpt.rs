//! Checkpoint files: the one seam between the campaign engine and the storage format.
//!
//! TEMPORARY implementation until the HDF5 `io` module lands; it has exactly that module's
//! signatures so the swap touches only this file. Format: the magic line
//! `turfsim-state/postcard/1\n`, then the [`StageState`] in postcard (exact f64 bits, NaN
//! kept), then the 32-byte blake3 of the postcard payload, so a truncated or altered file is
//! recognised even without the ledger's hash.
//!
//! Writing: a temporary file `<name>.tmp-<pid>-<n>` in the same folder, `fsync`, rename to
//! `<name>`, `fsync` of the folder. A kill at any moment leaves either the old state of the
//! folder plus perhaps a `.tmp-` file (deleted on resume) or the complete new file.
//!
//! Test hook: with `TURFSIM_CKPT_PAUSE_MS=n` the writer sleeps n ms between writing the
//! temporary file and renaming it, so a test can kill a process inside a checkpoint write.
//! (The HDF5 replacement must keep this hook.)

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::sim::StageState;

const MAGIC: &[u8] = b"turfsim-state/postcard/1\n";

/// Marker in the names of temporary files (anything containing it is an orphan after a kill).
pub const TMP_MARKER: &str = ".tmp-";

/// Checkpoint read/write failures.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// Operating-system failure.
    #[error("{path}: {source}")]
    Os {
        /// File concerned.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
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
    move |source| IoError::Os {
        path: path.to_path_buf(),
        source,
    }
}

fn encode(state: &StageState) -> Vec<u8> {
    postcard::to_stdvec(state).expect("StageState serialises")
}

/// blake3 hex of a state's content, independent of the file format.
pub fn state_content_hash(state: &StageState) -> String {
    blake3::hash(&encode(state)).to_hex().to_string()
}

/// blake3 hex of a file's bytes.
pub fn file_blake3(path: &Path) -> Result<String, IoError> {
    let mut h = blake3::Hasher::new();
    let mut f = fs::File::open(path).map_err(os(path))?;
    std::io::copy(&mut f, &mut h).map_err(os(path))?;
    Ok(h.finalize().to_hex().to_string())
}

static TMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// Write `state` to `path` atomically (tmp, fsync, rename, fsync folder); returns the blake3
/// hex of the file written.
pub fn write_state_atomic(path: &Path, state: &StageState) -> Result<String, IoError> {
    let payload = encode(state);
    let mut bytes = Vec::with_capacity(MAGIC.len() + payload.len() + 32);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&payload);
    bytes.extend_from_slice(blake3::hash(&payload).as_bytes());
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().expect("checkpoint path has a file name");
    let tmp = dir.join(format!(
        "{}{TMP_MARKER}{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    {
        let mut f = fs::File::create(&tmp).map_err(os(&tmp))?;
        f.write_all(&bytes).map_err(os(&tmp))?;
        f.sync_all().map_err(os(&tmp))?;
    }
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
    Ok(blake3::hash(&bytes).to_hex().to_string())
}

/// Read a checkpoint, checking its framing and internal checksum.
pub fn read_state(path: &Path) -> Result<StageState, IoError> {
    let bytes = fs::read(path).map_err(os(path))?;
    let corrupt = |why: String| IoError::Corrupt {
        path: path.to_path_buf(),
        why,
    };
    if bytes.len() < MAGIC.len() + 32 || !bytes.starts_with(MAGIC) {
        return Err(corrupt(format!(
            "not a turfsim checkpoint or truncated ({} bytes)",
            bytes.len()
        )));
    }
    let (payload, sum) = bytes[MAGIC.len()..].split_at(bytes.len() - MAGIC.len() - 32);
    if blake3::hash(payload).as_bytes() != sum {
        return Err(corrupt(
            "internal checksum mismatch (truncated or altered)".into(),
        ));
    }
    postcard::from_bytes(payload).map_err(|e| corrupt(format!("cannot decode state: {e}")))
}
