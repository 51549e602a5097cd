//! This process on this machine: the host name and whether another process is alive.
//! Used to name temporary files after their writer and to delete only the ones whose writer
//! is certainly gone; the free space of a file system, to name a full disk as such; and
//! the memory available to new processes, against which a campaign's plan and run check
//! what their jobs need (`campaign::resources`).

use std::sync::OnceLock;

/// This machine's host name (read once).
pub fn host() -> String {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(|| {
        std::fs::read_to_string("/proc/sys/kernel/hostname")
            .ok()
            .or_else(|| std::env::var("HOSTNAME").ok())
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "localhost".to_string())
    })
    .clone()
}

/// Whether process `pid` of this machine exists (a stopped process exists). Errs on the
/// side of "alive": only a definite "no such process" answers false.
pub fn pid_alive(pid: u32) -> bool {
    let Ok(p) = libc::pid_t::try_from(pid) else {
        return true;
    };
    if p <= 0 {
        return true;
    }
    // SAFETY: kill with signal 0 sends nothing; it only checks that the process exists.
    let r = unsafe { libc::kill(p, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// Bytes available to this user on the file system holding `dir` (None if unknown).
pub fn free_bytes(dir: &std::path::Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut st = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: a valid NUL-terminated path and a buffer statvfs fills on success.
    let r = unsafe { libc::statvfs(c.as_ptr(), st.as_mut_ptr()) };
    if r != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so it filled the struct.
    let st = unsafe { st.assume_init() };
    // The field types differ between platforms (u64 on Linux x86-64, u32 elsewhere).
    #[allow(clippy::useless_conversion)]
    Some(u64::from(st.f_bavail).saturating_mul(u64::from(st.f_frsize)))
}

/// Bytes of memory available to new processes without swapping (`MemAvailable` of
/// /proc/meminfo; None where that file or line is missing: not Linux, or a kernel before
/// 3.14).
pub fn mem_available_bytes() -> Option<u64> {
    mem_available_from(&std::fs::read_to_string("/proc/meminfo").ok()?)
}

/// `MemAvailable` of a /proc/meminfo text, bytes (the file gives kB, i.e. KiB).
pub fn mem_available_from(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let kib: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") | None => kib.checked_mul(1024),
        Some(_) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mem_available_is_read_in_bytes() {
        let text = "MemTotal:       24683860 kB\nMemFree:        14283520 kB\n\
                    MemAvailable:   24060244 kB\nBuffers:          123456 kB\n";
        assert_eq!(mem_available_from(text), Some(24_060_244 * 1024));
        // An older kernel without the line, or a line in another unit: unknown.
        assert_eq!(
            mem_available_from("MemTotal: 1000 kB\nMemFree: 10 kB\n"),
            None
        );
        assert_eq!(mem_available_from("MemAvailable: 10 MB\n"), None);
        assert_eq!(mem_available_from("MemAvailable: lots kB\n"), None);
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn a_linux_host_says_how_much_memory_is_available() {
        assert!(mem_available_bytes().is_some_and(|b| b > 0));
    }
}
