//! What a test does when a dependency it needs outside Rust (h5py, VTK's Python reader, a
//! tmpfs to fill) is missing: under `CI=true` it fails with the reason, so CI cannot go green
//! without running it; elsewhere it says so on stderr and the caller returns.

/// Report that `test` cannot run because `why`; panics under `CI=true`.
pub fn missing_dependency(test: &str, why: &str) {
    let msg = format!("{test}: {why}");
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{msg} (CI=true: this test may not be skipped)");
    }
    eprintln!("NOTICE: {msg}; the test did not run (under CI=true it fails)");
}
