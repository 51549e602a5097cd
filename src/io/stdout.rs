//! Standard output that never panics: `println!` panics when the write fails (a full disk
//! behind `> /dev/full`), and a panic while a lock is held poisons it for every other
//! thread. Every command prints through [`write()`] (the crate's `outln!` and `out!`), which
//! remembers the first failure instead; `main` asks [`finish`] and ends with an error that
//! names it. (A closed pipe ends the process quietly, by SIGPIPE, before any of this.)

use std::io::Write;
use std::sync::Mutex;

static FAILED: Mutex<Option<String>> = Mutex::new(None);

/// Write `args` to standard output; a failure is remembered for [`finish`], not raised.
pub fn write(args: std::fmt::Arguments) {
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        let mut f = FAILED.lock().unwrap_or_else(|p| p.into_inner());
        f.get_or_insert_with(|| e.to_string());
    }
}

/// Flush standard output; the first write that failed, if any.
pub fn finish() -> Option<String> {
    if let Err(e) = std::io::stdout().lock().flush() {
        let mut f = FAILED.lock().unwrap_or_else(|p| p.into_inner());
        f.get_or_insert_with(|| e.to_string());
    }
    FAILED.lock().unwrap_or_else(|p| p.into_inner()).clone()
}
