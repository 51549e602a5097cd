//! Checkpoint files: the one seam between the campaign's worker pool and the storage
//! format.
//!
//! A checkpoint is an HDF5 stage-state file written by [`crate::io`] (layout in
//! docs/files.md; every file carries its own content hash, checked on every read).
//!
//! Writing: a temporary file `<name>.tmp-<pid>-<n>-<host>` in the same folder, `fsync`,
//! rename to `<name>`, `fsync` of the folder. A kill at any moment leaves either the old
//! state of the folder plus perhaps a `.tmp-` file (deleted on resume once its writer is
//! certainly gone, [`TmpWriter::orphaned`]) or the complete new file.
//!
//! Test hook: with `TURFSIM_CKPT_PAUSE_MS=n` the writer sleeps n ms between writing the
//! temporary file and renaming it, so a test can kill a process inside a checkpoint write.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::io;
use crate::sim::StageState;

/// Marker in the names of temporary files (`<name>.tmp-<pid>-<n>-<host>`).
pub const TMP_MARKER: &str = ".tmp-";

/// Files from another host are taken for orphans only when older than this (their writer's
/// liveness cannot be checked from here; no checkpoint write takes a day).
pub const FOREIGN_TMP_AGE: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

/// Who wrote a temporary file, read from its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TmpWriter {
    /// Process id.
    pub pid: u32,
    /// Host name (None in names written before session 6, which carried no host).
    pub host: Option<String>,
}

impl TmpWriter {
    /// Parse a file name `<name>.tmp-<pid>-<n>[-<host>]`; None when it is no temporary file
    /// or the part after the marker does not parse (such a file is left alone).
    pub fn of(file_name: &str) -> Option<TmpWriter> {
        let at = file_name.rfind(TMP_MARKER)?;
        let rest = &file_name[at + TMP_MARKER.len()..];
        let mut parts = rest.splitn(3, '-');
        let pid = parts.next()?.parse::<u32>().ok()?;
        parts.next()?.parse::<u64>().ok()?;
        let host = parts.next().filter(|h| !h.is_empty()).map(str::to_string);
        Some(TmpWriter { pid, host })
    }

    /// Whether the writer is certainly gone: a process of this host that no longer exists
    /// (a paused or still-running writer keeps its file, and renames or removes it
    /// itself), or, for another host's file, one older than [`FOREIGN_TMP_AGE`].
    pub fn orphaned(&self, age: Option<std::time::Duration>) -> bool {
        let here = super::host::host();
        match &self.host {
            Some(h) if *h != here => age.is_some_and(|a| a >= FOREIGN_TMP_AGE),
            _ => self.pid != std::process::id() && !super::host::pid_alive(self.pid),
        }
    }
}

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
    /// A write failed on a (nearly) full disk.
    #[error(
        "{path}: the disk is full ({free_bytes} bytes free): {cause}. Free some space, then \
         resume: the files written before this one are intact"
    )]
    DiskFull {
        /// File concerned.
        path: PathBuf,
        /// Bytes still available to this user on its file system.
        free_bytes: u64,
        /// The failure as reported (HDF5's own text about a short write, for one).
        cause: String,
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

/// Write a file atomically: `write` fills a temporary `<name>.tmp-<pid>-<n>-<host>` in the
/// same folder, which is fsynced, hashed and renamed to `path`, then the folder is fsynced.
/// Returns the blake3 hex of the file written. On failure the temporary file is removed.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<String, IoError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path.file_name().expect("path has a file name");
    let tmp = dir.join(format!(
        "{}{TMP_MARKER}{}-{}-{}",
        name.to_string_lossy(),
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed),
        super::host::host()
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
    result.map_err(|e| on_full_disk(dir, path, e))
}

/// Below this many free bytes a failed write is reported as a full disk.
pub const FULL_DISK_BYTES: u64 = 64 * 1024 * 1024;

/// A failed write into `dir` on a nearly full disk becomes [`IoError::DiskFull`], whatever
/// the layer below said (HDF5 reports a short write as "bytes actually written =
/// 18446744073709551615").
fn on_full_disk(dir: &Path, path: &Path, e: IoError) -> IoError {
    let full = match &e {
        IoError::Os { cause, .. } => cause.raw_os_error() == Some(libc::ENOSPC),
        _ => false,
    };
    match super::host::free_bytes(dir) {
        Some(free) if full || free < FULL_DISK_BYTES => IoError::DiskFull {
            path: path.to_path_buf(),
            free_bytes: free,
            cause: match e {
                IoError::Os { cause, .. } => cause.to_string(),
                IoError::Corrupt { why, .. } => why,
                IoError::DiskFull { cause, .. } => cause,
            },
        },
        _ => e,
    }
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

/// Write the folder `out` holding exactly `files` (name -> bytes) as one change: the files
/// go into a sibling temporary folder `<out>.tmp-<pid>-<n>-<host>`, each fsynced, which
/// then takes the place of `out` (on Linux by an atomic exchange, `renameat2`
/// RENAME_EXCHANGE; elsewhere by two renames, between which `out` is briefly absent but
/// never mixed). A failure at any point (a full disk) leaves the old folder as it was.
/// The old folder is deleted when it holds only files of the names in `files` (the
/// previous write of the same report); anything else in it (a sub-folder, a user's note,
/// a figure this write no longer makes) keeps it, renamed to `<out>.previous-<unix time>`,
/// which is returned. Temporary folders of earlier writers
/// that are certainly gone ([`TmpWriter::orphaned`]) are removed first.
pub fn write_folder_atomic(
    out: &Path,
    files: &std::collections::BTreeMap<String, Vec<u8>>,
) -> Result<Option<PathBuf>, IoError> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = out
        .file_name()
        .ok_or_else(|| IoError::Os {
            path: out.to_path_buf(),
            cause: std::io::Error::new(std::io::ErrorKind::InvalidInput, "no folder name"),
        })?
        .to_string_lossy()
        .into_owned();
    fs::create_dir_all(&parent).map_err(os(&parent))?;
    if let Ok(rd) = fs::read_dir(&parent) {
        for e in rd.flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if let Some(rest) = n.strip_prefix(&name)
                && rest.starts_with(TMP_MARKER)
                && let Some(w) = TmpWriter::of(&n)
            {
                let age = e
                    .metadata()
                    .ok()
                    .and_then(|m| m.modified().ok())
                    .and_then(|t| t.elapsed().ok());
                if w.orphaned(age) {
                    let _ = fs::remove_dir_all(e.path());
                }
            }
        }
    }
    let tmp = parent.join(format!(
        "{name}{TMP_MARKER}{}-{}-{}",
        std::process::id(),
        TMP_COUNTER.fetch_add(1, Ordering::Relaxed),
        super::host::host()
    ));
    let result = (|| {
        fs::create_dir(&tmp).map_err(os(&tmp))?;
        for (n, bytes) in files {
            let p = tmp.join(n);
            fs::write(&p, bytes).map_err(os(&p))?;
            fs::File::open(&p)
                .and_then(|f| f.sync_all())
                .map_err(os(&p))?;
        }
        fs::File::open(&tmp)
            .and_then(|d| d.sync_all())
            .map_err(os(&tmp))?;
        let names = files.keys().map(String::as_str).collect();
        swap_in(&tmp, out, &names)
    })();
    let kept = match result {
        Ok(k) => k,
        Err(e) => {
            let _ = fs::remove_dir_all(&tmp);
            return Err(on_full_disk(&parent, out, e));
        }
    };
    fs::File::open(&parent)
        .and_then(|d| d.sync_all())
        .map_err(os(&parent))?;
    Ok(kept)
}

/// Put the complete folder `tmp` in the place of `out`; what to do with the old one as
/// [`write_folder_atomic`] says.
fn swap_in(
    tmp: &Path,
    out: &Path,
    names: &std::collections::BTreeSet<&str>,
) -> Result<Option<PathBuf>, IoError> {
    match fs::symlink_metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            fs::rename(tmp, out).map_err(os(out))?;
            return Ok(None);
        }
        Err(e) => return Err(os(out)(e)),
        Ok(m) if !m.is_dir() => {
            return Err(IoError::Os {
                path: out.to_path_buf(),
                cause: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "exists and is not a folder",
                ),
            });
        }
        Ok(_) => {}
    }
    // After this, `tmp` names the old folder.
    if !exchange(tmp, out) {
        let aside = tmp.with_extension("old");
        fs::rename(out, &aside).map_err(os(out))?;
        if let Err(e) = fs::rename(tmp, out) {
            let _ = fs::rename(&aside, out);
            return Err(os(out)(e));
        }
        fs::rename(&aside, tmp).map_err(os(tmp))?;
    }
    let only_ours = fs::read_dir(tmp)
        .map(|rd| {
            rd.flatten().all(|e| {
                e.file_type().is_ok_and(|t| t.is_file())
                    && names.contains(e.file_name().to_string_lossy().as_ref())
            })
        })
        .unwrap_or(false);
    if only_ours {
        fs::remove_dir_all(tmp).map_err(os(tmp))?;
        return Ok(None);
    }
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut keep = PathBuf::from(format!("{}.previous-{secs}", out.display()));
    let mut k = 1;
    while keep.exists() {
        keep = PathBuf::from(format!("{}.previous-{secs}-{k}", out.display()));
        k += 1;
    }
    fs::rename(tmp, &keep).map_err(os(tmp))?;
    Ok(Some(keep))
}

/// Atomically exchange two paths (Linux renameat2 RENAME_EXCHANGE); false where the
/// system or file system cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let (Ok(ca), Ok(cb)) = (
        std::ffi::CString::new(a.as_os_str().as_bytes()),
        std::ffi::CString::new(b.as_os_str().as_bytes()),
    ) else {
        return false;
    };
    // SAFETY: two valid NUL-terminated paths relative to the working directory.
    let r = unsafe {
        libc::renameat2(
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    r == 0
}

#[cfg(not(target_os = "linux"))]
fn exchange(_a: &Path, _b: &Path) -> bool {
    false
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_say_who_wrote_them_and_only_gone_writers_are_orphans() {
        let w = TmpWriter::of("0-relax-0000000024.ckpt.tmp-4242-7-node-a1.cluster").unwrap();
        assert_eq!(w.pid, 4242);
        assert_eq!(w.host.as_deref(), Some("node-a1.cluster"));
        let old = TmpWriter::of("manifest.json.tmp-17-0").unwrap();
        assert_eq!((old.pid, old.host), (17, None));
        assert_eq!(TmpWriter::of("0-relax-0000000024.ckpt"), None);
        assert_eq!(TmpWriter::of("x.tmp-notapid-0"), None);
        let here = super::super::host::host();
        // This process is alive; a pid beyond the kernel's limit (2^22) cannot exist.
        let me = TmpWriter {
            pid: std::process::id(),
            host: Some(here.clone()),
        };
        assert!(!me.orphaned(None));
        let gone = TmpWriter {
            pid: 4_194_304 + 17,
            host: Some(here),
        };
        assert!(gone.orphaned(None));
        let foreign = TmpWriter {
            pid: 1,
            host: Some("elsewhere-not-this-host".into()),
        };
        assert!(!foreign.orphaned(Some(std::time::Duration::from_secs(3600))));
        assert!(foreign.orphaned(Some(FOREIGN_TMP_AGE)));
        assert!(!foreign.orphaned(None));
    }

    fn listing(dir: &Path) -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| {
                (
                    e.file_name().to_string_lossy().into_owned(),
                    fs::read(e.path()).unwrap_or_default(),
                )
            })
            .collect();
        v.sort();
        v
    }

    fn names(dir: &Path) -> Vec<String> {
        listing(dir).into_iter().map(|(n, _)| n).collect()
    }

    #[test]
    fn a_folder_is_replaced_whole_or_not_at_all() {
        use std::collections::BTreeMap;
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("report");
        let set = |tag: &str| -> BTreeMap<String, Vec<u8>> {
            ["a.csv", "b.svg", "report.md"]
                .iter()
                .map(|n| (n.to_string(), format!("{tag} {n}").into_bytes()))
                .collect()
        };
        assert_eq!(write_folder_atomic(&out, &set("one")).unwrap(), None);
        let first = listing(&out);
        assert_eq!(first.len(), 3);
        // A failure after some files are written (here: a name the folder cannot hold, as
        // a full disk would fail) leaves the old folder exactly as it was, and no temporary.
        let mut bad = set("two");
        bad.insert("zz/missing-folder".into(), b"x".to_vec());
        assert!(write_folder_atomic(&out, &bad).is_err());
        assert_eq!(listing(&out), first, "old report untouched");
        assert_eq!(names(d.path()), ["report"], "no temporary folder left");
        // The same names again: replaced in place, nothing kept.
        assert_eq!(write_folder_atomic(&out, &set("three")).unwrap(), None);
        assert_eq!(listing(&out)[0].1, b"three a.csv");
        assert_eq!(names(d.path()), ["report"]);
        // Something that is not this report's in the folder: the old folder is kept aside.
        fs::write(out.join("my-notes.txt"), b"mine").unwrap();
        let kept = write_folder_atomic(&out, &set("four")).unwrap().unwrap();
        assert!(names(&kept).contains(&"my-notes.txt".to_string()));
        assert_eq!(names(&out), ["a.csv", "b.svg", "report.md"]);
        assert_eq!(listing(&out)[2].1, b"four report.md");
        // A dead writer's temporary folder is cleared by the next write.
        let stale = d.path().join(format!(
            "report{TMP_MARKER}{}-0-{}",
            4_194_304 + 5,
            super::super::host::host()
        ));
        fs::create_dir(&stale).unwrap();
        write_folder_atomic(&out, &set("five")).unwrap();
        assert!(!stale.exists());
    }
}
