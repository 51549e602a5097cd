//! Why a Slurm submission, collection or array task could not go on: one error type for
//! `slurm/mod.rs` and `slurm/task.rs`, every variant naming what it was doing.

use std::path::PathBuf;

use super::manifest::ManifestError;
use crate::campaign::store::StoreError;
use crate::campaign::workers::EngineError;
use crate::io::IoError;

/// A Slurm operation's failure.
// Causes are in the messages, not the `source` (they printed twice under `{:#}`).
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// The ledger could not be read or written.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// A task list, script or checkpoint could not be written or read.
    #[error(transparent)]
    Io(#[from] IoError),
    /// A task file or manifest could not be written or read.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// A file-system operation failed.
    #[error("{what} {}: {cause}", path.display())]
    Fs {
        /// What was being done ("resolving", "creating", "reading").
        what: &'static str,
        /// The path concerned.
        path: PathBuf,
        /// The operating system's error.
        cause: std::io::Error,
    },
    /// The path of this binary is unknown.
    #[error("finding this turfsim binary: {0}")]
    CurrentExe(std::io::Error),
    /// The stop-signal handlers could not be installed.
    #[error("installing the stop-signal handlers: {0}")]
    Signals(std::io::Error),
    /// `[slurm]` settings that cannot be used.
    #[error("[slurm] {0}")]
    Settings(String),
    /// The sbatch script cannot be written for this campaign (a path it cannot hold, ...).
    #[error("{0}")]
    Script(String),
    /// A submission's files could not be prepared (its jobs are free again).
    #[error("preparing submission {submission}: {cause}")]
    Prepare {
        /// The submission.
        submission: i64,
        /// Why.
        cause: Box<SlurmError>,
    },
    /// sbatch refused the script.
    #[error(
        "sbatch refused submission {submission} ({}): {why}\nits jobs are free again; nothing else changed",
        script.display()
    )]
    Refused {
        /// The submission.
        submission: i64,
        /// Its script.
        script: PathBuf,
        /// sbatch's answer.
        why: String,
    },
    /// sbatch answered something that is not a job id.
    #[error("sbatch answered {0:?}, not a job id")]
    BadAnswer(String),
    /// `collect --wait` gave up.
    #[error("{open} Slurm task(s) still open after {secs:.0} s")]
    StillOpen {
        /// Tasks still open.
        open: u64,
        /// How long it waited, s.
        secs: f64,
    },
    /// A task's files do not say what it is to run.
    #[error("{}: {why}", path.display())]
    Task {
        /// The task list or task file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The task's job could not be run or recorded (its manifest says why).
    #[error("{0}")]
    Job(String),
    /// The worker engine failed.
    #[error(transparent)]
    Engine(#[from] EngineError),
}
