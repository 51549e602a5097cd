//! Atomic replacement of files and folders: the one writer of every file turfsim keeps
//! (scenes, checkpoints, manifests, scripts, VTK files, reports).
//!
//! A file: a temporary file `<name>.tmp-<pid>-<random>-<host>` in the same folder
//! ([`tempfile`], which creates it exclusively and removes it when the write fails), filled,
//! fsynced and hashed, renamed to `<name>` (`persist`), then the folder is fsynced. A kill at
//! any moment leaves either the old file or the new one under `<name>`, never a torn one,
//! plus at worst a temporary whose name says who wrote it: the campaign's resume deletes it
//! once its writer is certainly gone ([`TmpWriter::orphaned`]).
//!
//! A folder ([`write_folder_atomic`]): the same, one level up.
//!
//! Test hook: with `TURFSIM_CKPT_PAUSE_MS=n` a file write sleeps n ms between writing the
//! temporary file and renaming it, so a test can kill a process inside a checkpoint write.
//!
//! Fault injection (tests; tmpfs and bind mounts need privileges a test does not have):
//! `TURFSIM_FAULT_WRITES=KIND@N[,KIND@M-,...]` fails the N-th file write of the process
//! (counted from 1; `M-`: the M-th and every later one) after its temporary file is
//! written, as the operating system would: KIND is `enospc` (a full disk), `eio` (an I/O
//! error) or `eacces` (no permission). See [`injected_fault`].

use std::collections::{BTreeMap, BTreeSet};
use std::ffi::OsStr;
use std::fs::{self, File};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};

use crate::model::Scene;
use crate::sim::StageState;

use super::{IoError, file_blake3, host, layout};

/// Marker in the names of temporary files and folders (`<name>.tmp-<pid>-<random>-<host>`).
pub const TMP_MARKER: &str = ".tmp-";

/// Files from another host are taken for orphans only when older than this (their writer's
/// liveness cannot be checked from here; no checkpoint write takes a day).
pub const FOREIGN_TMP_AGE: std::time::Duration = std::time::Duration::from_secs(24 * 3600);

/// Below this many free bytes a failed write is reported as a full disk.
pub const FULL_DISK_BYTES: u64 = 64 * 1024 * 1024;

/// Who wrote a temporary file, read from its name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TmpWriter {
    /// Process id.
    pub pid: u32,
    /// Host name (None in names written before session 6, which carried no host).
    pub host: Option<String>,
}

impl TmpWriter {
    /// Parse a file name `<name>.tmp-<pid>-<n>[-<host>]` (`<n>`: letters and digits, a
    /// counter in names written before the writer used [`tempfile`]); None when it is no
    /// temporary file or the part after the marker does not parse (such a file is left
    /// alone).
    pub fn of(file_name: &str) -> Option<TmpWriter> {
        let at = file_name.rfind(TMP_MARKER)?;
        let rest = &file_name[at + TMP_MARKER.len()..];
        let mut parts = rest.splitn(3, '-');
        let pid = parts.next()?.parse::<u32>().ok()?;
        let n = parts.next()?;
        if n.is_empty() || !n.bytes().all(|b| b.is_ascii_alphanumeric()) {
            return None;
        }
        let host = parts.next().filter(|h| !h.is_empty()).map(str::to_string);
        Some(TmpWriter { pid, host })
    }

    /// Whether the writer is certainly gone: a process of this host that no longer exists
    /// (a paused or still-running writer keeps its file, and renames or removes it
    /// itself), or, for another host's file, one older than [`FOREIGN_TMP_AGE`].
    pub fn orphaned(&self, age: Option<std::time::Duration>) -> bool {
        let here = host::host();
        match &self.host {
            Some(h) if *h != here => age.is_some_and(|a| a >= FOREIGN_TMP_AGE),
            _ => self.pid != std::process::id() && !host::pid_alive(self.pid),
        }
    }
}

fn fs_err(path: &Path, op: &'static str) -> impl FnOnce(std::io::Error) -> IoError {
    let path = path.to_path_buf();
    move |cause| IoError::Fs { path, op, cause }
}

/// The folder holding `path` (`.` for a bare name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The temporary-name builder for `name`: `<name>.tmp-<pid>-` + random + `-<host>`, with
/// the permissions a plain create would give (the umask applies), not tempfile's 0600.
fn temporary<T>(
    name: &OsStr,
    mode: u32,
    make: impl FnOnce(&tempfile::Builder) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let prefix = format!(
        "{}{TMP_MARKER}{}-",
        name.to_string_lossy(),
        std::process::id()
    );
    let suffix = format!("-{}", host::host());
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix)
        .suffix(&suffix)
        .permissions(fs::Permissions::from_mode(mode));
    make(&b)
}

fn no_name(path: &Path) -> IoError {
    IoError::Invalid {
        path: path.to_path_buf(),
        what: "the path has no file name".into(),
    }
}

/// fsync a directory, so a rename into it survives a crash.
fn sync_dir(dir: &Path) -> Result<(), IoError> {
    File::open(dir)
        .map_err(fs_err(dir, "open the directory to fsync it"))?
        .sync_all()
        .map_err(fs_err(dir, "fsync the directory"))
}

/// Write a file atomically: `write` fills a temporary file in the same folder (see the
/// module documentation), which is fsynced, hashed and renamed to `path`; then the folder
/// is fsynced. Returns the blake3 hex of the file's bytes. On failure the temporary file
/// is removed, and a failure on a (nearly) full disk is reported as [`IoError::DiskFull`].
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), IoError>,
) -> Result<String, IoError> {
    let dir = parent_dir(path);
    let name = path.file_name().ok_or_else(|| no_name(path))?;
    let result = (|| {
        let tmp = temporary(name, 0o666, |b| b.tempfile_in(dir))
            .map_err(fs_err(dir, "create a temporary file in"))?
            .into_temp_path();
        write(&tmp)?;
        if let Some(cause) = injected_fault() {
            return Err(IoError::Fs {
                path: tmp.to_path_buf(),
                op: "write the file",
                cause,
            });
        }
        // The writer (HDF5, for one) has closed the file; make its bytes durable.
        File::open(&tmp)
            .map_err(fs_err(&tmp, "open the file to fsync it"))?
            .sync_all()
            .map_err(fs_err(&tmp, "fsync the file"))?;
        // The hash of the bytes that will sit under `path` (rename does not change them).
        let hash = file_blake3(&tmp)?;
        if let Some(ms) = std::env::var("TURFSIM_CKPT_PAUSE_MS")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
        {
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        tmp.persist(path).map_err(|e| IoError::Fs {
            path: path.to_path_buf(),
            op: "rename the temporary file over",
            cause: e.error,
        })?;
        sync_dir(dir)?;
        Ok(hash)
    })();
    result.map_err(|e| on_full_disk(dir, path, e))
}

/// The fault `TURFSIM_FAULT_WRITES` injects into this file write of the process, if any
/// (module documentation). An item that does not parse injects nothing.
pub fn injected_fault() -> Option<std::io::Error> {
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let spec = std::env::var("TURFSIM_FAULT_WRITES").ok()?;
    let n = WRITES.fetch_add(1, Ordering::SeqCst) + 1;
    spec.split(',').find_map(|item| {
        let (kind, at) = item.trim().split_once('@')?;
        let (from, onwards) = match at.strip_suffix('-') {
            Some(a) => (a, true),
            None => (at, false),
        };
        let from: u64 = from.parse().ok()?;
        let errno = match kind {
            "enospc" => libc::ENOSPC,
            "eio" => libc::EIO,
            "eacces" => libc::EACCES,
            _ => return None,
        };
        (n == from || (onwards && n > from)).then(|| std::io::Error::from_raw_os_error(errno))
    })
}

/// A failed write into `dir` on a nearly full disk becomes [`IoError::DiskFull`], whatever
/// the layer below said (HDF5 reports a short write as "bytes actually written =
/// 18446744073709551615").
fn on_full_disk(dir: &Path, path: &Path, e: IoError) -> IoError {
    let full = match &e {
        IoError::Fs { cause, .. } => cause.raw_os_error() == Some(libc::ENOSPC),
        _ => false,
    };
    match host::free_bytes(dir) {
        Some(free) if full || free < FULL_DISK_BYTES => IoError::DiskFull {
            path: path.to_path_buf(),
            free_bytes: free,
            cause: match e {
                IoError::Fs { cause, .. } => cause.to_string(),
                IoError::DiskFull { cause, .. } => cause,
                other => other.to_string(),
            },
        },
        _ => e,
    }
}

/// Write a stage state atomically ([`write_atomic`]). Returns the blake3 hex of the file.
pub fn write_state_atomic(path: &Path, state: &StageState) -> Result<String, IoError> {
    write_atomic(path, |tmp| layout::write_state(tmp, state))
}

/// Write a scene atomically ([`write_atomic`]). Returns the blake3 hex of the file.
pub fn write_scene_atomic(path: &Path, scene: &Scene) -> Result<String, IoError> {
    write_atomic(path, |tmp| layout::write_scene(tmp, scene))
}

/// Write bytes atomically ([`write_atomic`]; text outputs: VTK files, manifests, tables).
/// Returns their blake3 hex.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<String, IoError> {
    write_atomic(path, |tmp| {
        fs::write(tmp, bytes).map_err(fs_err(tmp, "write the file"))
    })
}

/// Remove the temporary folders `<name>.tmp-…` in `parent` whose writers are certainly
/// gone ([`TmpWriter::orphaned`]).
fn remove_orphaned_folders(parent: &Path, name: &str) {
    let Ok(rd) = fs::read_dir(parent) else {
        return;
    };
    for e in rd.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        if let Some(rest) = n.strip_prefix(name)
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

/// Write the folder `out` holding exactly `files` (name -> bytes) as one change: the files
/// go into a sibling temporary folder `<out>.tmp-<pid>-<random>-<host>`, each fsynced,
/// which then takes the place of `out` (on Linux by an atomic exchange, `renameat2`
/// RENAME_EXCHANGE; elsewhere by two renames, between which `out` is briefly absent but
/// never mixed). A failure at any point (a full disk) leaves the old folder as it was.
/// The old folder is deleted when it holds only files of the names in `files` (the
/// previous write of the same report); anything else in it (a sub-folder, a user's note,
/// a figure this write no longer makes) keeps it, renamed to `<out>.previous-<unix time>`,
/// which is returned. Temporary folders of earlier writers
/// that are certainly gone ([`TmpWriter::orphaned`]) are removed first.
pub fn write_folder_atomic(
    out: &Path,
    files: &BTreeMap<String, Vec<u8>>,
) -> Result<Option<PathBuf>, IoError> {
    let parent = parent_dir(out).to_path_buf();
    let name = out.file_name().ok_or_else(|| no_name(out))?;
    fs::create_dir_all(&parent).map_err(fs_err(&parent, "create the folder"))?;
    remove_orphaned_folders(&parent, &name.to_string_lossy());
    // Kept on success (it becomes `out`, or after the exchange holds the old folder);
    // removed below on failure.
    let tmp = temporary(name, 0o777, |b| b.tempdir_in(&parent))
        .map_err(fs_err(&parent, "create a temporary folder in"))?
        .keep();
    let result = (|| {
        for (n, bytes) in files {
            let p = tmp.join(n);
            fs::write(&p, bytes).map_err(fs_err(&p, "write the file"))?;
            File::open(&p)
                .and_then(|f| f.sync_all())
                .map_err(fs_err(&p, "fsync the file"))?;
        }
        sync_dir(&tmp)?;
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
    sync_dir(&parent)?;
    Ok(kept)
}

/// Put the complete folder `tmp` in the place of `out`; what to do with the old one as
/// [`write_folder_atomic`] says.
fn swap_in(tmp: &Path, out: &Path, names: &BTreeSet<&str>) -> Result<Option<PathBuf>, IoError> {
    let rename =
        |from: &Path, to: &Path| fs::rename(from, to).map_err(fs_err(to, "rename a folder to"));
    match fs::symlink_metadata(out) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            rename(tmp, out)?;
            return Ok(None);
        }
        Err(e) => return Err(fs_err(out, "look at the folder")(e)),
        Ok(m) if !m.is_dir() => {
            return Err(IoError::Invalid {
                path: out.to_path_buf(),
                what: "exists and is not a folder".into(),
            });
        }
        Ok(_) => {}
    }
    // After this, `tmp` names the old folder.
    if !exchange(tmp, out) {
        let aside = tmp.with_extension("old");
        rename(out, &aside)?;
        if let Err(e) = rename(tmp, out) {
            let _ = fs::rename(&aside, out);
            return Err(e);
        }
        rename(&aside, tmp)?;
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
        fs::remove_dir_all(tmp).map_err(fs_err(tmp, "remove the old folder"))?;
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
    rename(tmp, &keep)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_say_who_wrote_them_and_only_gone_writers_are_orphans() {
        let w = TmpWriter::of("0-relax-0000000024.ckpt.tmp-4242-7-node-a1.cluster").unwrap();
        assert_eq!(w.pid, 4242);
        assert_eq!(w.host.as_deref(), Some("node-a1.cluster"));
        let r = TmpWriter::of("0-relax-0000000024.ckpt.tmp-4242-a8Zq01-node-a1").unwrap();
        assert_eq!((r.pid, r.host.as_deref()), (4242, Some("node-a1")));
        let old = TmpWriter::of("manifest.json.tmp-17-0").unwrap();
        assert_eq!((old.pid, old.host), (17, None));
        assert_eq!(TmpWriter::of("0-relax-0000000024.ckpt"), None);
        assert_eq!(TmpWriter::of("x.tmp-notapid-0"), None);
        assert_eq!(TmpWriter::of("x.tmp-17-"), None);
        assert_eq!(TmpWriter::of("x.tmp-17-a.b-host"), None);
        let here = host::host();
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
    fn a_file_is_replaced_whole_named_after_its_writer_meanwhile() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("a.txt");
        let mut seen = None;
        let h = write_atomic(&p, |tmp| {
            seen = tmp.file_name().map(|n| n.to_string_lossy().into_owned());
            fs::write(tmp, b"one").map_err(fs_err(tmp, "write"))
        })
        .unwrap();
        let seen = seen.unwrap();
        let w = TmpWriter::of(&seen).unwrap_or_else(|| panic!("{seen}"));
        assert!(seen.starts_with("a.txt.tmp-"), "{seen}");
        assert_eq!(w.pid, std::process::id());
        assert_eq!(w.host, Some(host::host()));
        assert_eq!(h, file_blake3(&p).unwrap());
        assert_eq!(fs::read(&p).unwrap(), b"one");
        // Readable by the group as a plain create would make it (umask 022 or 002), not
        // tempfile's owner-only 0600.
        let mode = fs::metadata(&p).unwrap().permissions().mode();
        assert_eq!(mode & 0o040, 0o040, "{mode:o}");
        // A failing write leaves the old file and no temporary.
        let e = write_atomic(&p, |tmp| {
            fs::write(tmp, b"torn").unwrap();
            Err(IoError::Invalid {
                path: tmp.to_path_buf(),
                what: "test".into(),
            })
        })
        .unwrap_err();
        assert!(matches!(e, IoError::Invalid { .. }), "{e}");
        assert_eq!(fs::read(&p).unwrap(), b"one");
        assert_eq!(names(d.path()), ["a.txt"]);
    }

    #[test]
    fn a_folder_is_replaced_whole_or_not_at_all() {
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
            host::host()
        ));
        fs::create_dir(&stale).unwrap();
        write_folder_atomic(&out, &set("five")).unwrap();
        assert!(!stale.exists());
    }
}
