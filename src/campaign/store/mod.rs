//! The campaign ledger: one SQLite database per campaign folder.
//!
//! # Design
//!
//! *What lives here.* Jobs (identity, parameters, state, lease), the stages of each job with
//! their progress, and every checkpoint file with its blake3 hash. The ledger is the single
//! source of truth: `status` answers from it alone, never by scanning job folders.
//!
//! *Schema.* Numbered migrations `schema/NNNN_*.sql`, compiled in ([`MIGRATIONS`]). The
//! database's `PRAGMA user_version` is the number of the last one applied. Opening applies
//! the missing ones inside one `BEGIN EXCLUSIVE` transaction (so two processes opening a
//! fresh ledger at once cannot both migrate), and refuses a database whose version is newer
//! than this program knows ([`StoreError::TooNew`]) before touching it.
//!
//! *Concurrency.* WAL journal mode is set once, when the file is created; it persists in the
//! file and lets readers (status) proceed while one writer commits. Every connection sets a
//! generous `busy_timeout`, so contention waits instead of failing. Every write is a short
//! `BEGIN IMMEDIATE` transaction: the write lock is taken at the start, so a
//! read-then-write (claiming a job) can never be overtaken by another writer between its read
//! and its write. No transaction is held while physics runs.
//!
//! *Leases.* A worker claims a job with one `UPDATE ... RETURNING` under `BEGIN IMMEDIATE`,
//! setting `worker`, a lease deadline and `attempt = attempt + 1`. A heartbeat extends the
//! lease. A job whose lease has expired (its worker died) is claimable again. Every later
//! write of the worker is fenced on `(id, worker, attempt, state = 'running')`: a worker
//! that lost its lease (paused past the deadline and reclaimed by another) finds its update
//! matched no row and gives the job up, so a job is never run by two workers at once.
//!
//! *File systems.* WAL needs shared memory between the processes using the database, i.e.
//! one host and a local (or at least lock-correct) file system; NFS and most cluster file
//! systems do not qualify. Several `campaign run` processes on one machine are safe. Across a
//! cluster, only the submitting host opens the ledger (`campaign submit`, `collect`,
//! `status`); Slurm array tasks never do: each writes a manifest in its job folder, which
//! `collect` merges ([`super::slurm`]). A job in a Slurm task that may still run is never
//! claimed by a local worker (`slurm_tasks.open`).
//!
//! *Durability.* `synchronous = FULL`. A checkpoint file is fsynced and renamed before its
//! row is written, so a row always names a complete file; a file without a row (kill between
//! rename and commit) is simply rewritten, with the same bytes, on resume.
//!
//! # Files
//!
//! - `mod.rs` (this file): the [`Store`] handle, [`StoreError`], and the write
//!   transaction every write goes through (`Store::write_tx`).
//! - `state.rs`: [`JobState`], the state of a job or stage as stored.
//! - `open.rs`: opening (read-write or read-only), integrity check, the migrations, the
//!   identity of the ledger's files.
//! - `plan.rs`: planning a campaign into the ledger ([`PlanClass`], [`PlanReport`],
//!   [`PlanDifference`]), retrying failed jobs.
//! - `claims.rs`: claims and leases: [`Lease`], [`Claim`], heartbeats, the end of a job
//!   (done, failed) and its redo.
//! - `checkpoints.rs`: stage progress and checkpoint rows ([`CheckpointRow`]).
//! - `stages.rs`: stages addressed by content (a finished stage reused by every job
//!   with its stage id): registration at plan, stage ends, adoption at claim.
//! - `series.rs`: adaptive series (the values run, the one that converged).
//! - `ensembles.rs`: the reads of adaptive ensembles (their configurations, their jobs,
//!   the results) and the campaign job list their rule settles.
//! - `slurm.rs`: Slurm submissions and array tasks ([`Reservation`], [`TaskRow`],
//!   [`SlurmTaskStatus`]), and the writes their manifests and Slurm's answers make.
//! - `queries.rs`: reads for status, reports and redo ([`Status`], [`JobSummary`],
//!   [`CampaignJob`]), and a job's row as submissions and ensembles read it.
//!
//! Every SQL statement of the campaign engine is in these files: the engine's other
//! modules (the Slurm ledger code, the ensemble rule) call them (tests/layout.rs checks).

mod checkpoints;
mod claims;
mod ensembles;
mod open;
mod plan;
mod queries;
mod series;
mod slurm;
mod stages;
mod state;

use std::path::{Path, PathBuf};

use rusqlite::{Connection, TransactionBehavior};

use super::job::JobParams;

pub use self::checkpoints::CheckpointRow;
pub(in crate::campaign) use self::checkpoints::{Stages, set_stages, upsert_checkpoint};
pub use self::claims::{Claim, Lease, StageProgress};
pub(in crate::campaign) use self::claims::{check_executor, record_observables};
pub(in crate::campaign) use self::ensembles::{EnsembleReads, set_active};
pub use self::open::{LedgerFiles, MIGRATIONS, SCHEMA_VERSION};
pub(in crate::campaign) use self::plan::insert_planned_job;
pub use self::plan::{PlanClass, PlanDifference, PlanReport};
pub(in crate::campaign) use self::queries::job_state;
pub use self::queries::{
    ACTIVE_GAP_FACTOR, ACTIVE_GAP_FLOOR_S, CampaignJob, FailedJob, JobSummary, RunningJob,
    StageCounts, Status, active_seconds,
};
pub use self::series::SeriesState;
pub use self::slurm::{Reservation, Reserved, SlurmTaskStatus, TaskRow};
pub(in crate::campaign) use self::slurm::{
    StageReached, TaskJob, close_task, record_task_manifest, record_task_view, set_job_from_task,
    set_stage_reached, task_manifest_seq, task_outcome,
};
pub use self::stages::{Adopted, StageReuse};
pub use self::state::JobState;

/// Ledger failures.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite failed.
    // The cause is printed in the message and is deliberately not the error's `source`:
    // as both, `{:#}` printed it twice ("malformed: malformed").
    #[error("ledger {path}: {cause}{hint}", hint = sql_hint(.cause, .path))]
    Sql {
        /// Database file.
        path: PathBuf,
        /// Cause.
        cause: rusqlite::Error,
    },
    /// The database was written by a newer turfsim.
    #[error(
        "ledger {path} has schema version {found}, newer than this turfsim knows ({known}); \
         use the turfsim that wrote it (or a newer one). Nothing was changed."
    )]
    TooNew {
        /// Database file.
        path: PathBuf,
        /// Its user_version.
        found: u32,
        /// The newest this program knows.
        known: u32,
    },
    /// A read-only open found a schema that would need migrating.
    #[error(
        "ledger {path} has schema version {found}; run `campaign plan` (without --dry-run) to upgrade it to {known}"
    )]
    NeedsMigration {
        /// Database file.
        path: PathBuf,
        /// Its user_version.
        found: u32,
        /// The version this program writes.
        known: u32,
    },
    /// No ledger at the path.
    #[error("no ledger at {0}; run `campaign plan FILE` first")]
    Missing(PathBuf),
    /// The path is a folder, not a ledger file.
    #[error(
        "{} is a folder, not a ledger file: give the ledger itself (--db {})",
        .0.display(),
        .0.join("ledger.sqlite").display()
    )]
    Folder(PathBuf),
    /// The worker's lease on the job is gone (expired and taken by another worker).
    #[error("lease on job {0} lost (expired and reclaimed by another worker)")]
    LeaseLost(String),
    /// Two different parameter sets with the same id (would mean a hash collision or a
    /// changed canonical encoding without a version bump).
    #[error("job {id}: the ledger holds different canonical parameters under the same id")]
    Conflict {
        /// Job id.
        id: String,
    },
    /// The file is not an intact ledger (empty, or failing SQLite's integrity check).
    #[error(
        "ledger {path} is damaged: {why}. Nothing was changed. Restore it from a backup; or \
         recover what SQLite can still read with `sqlite3 {path} .recover | sqlite3 \
         {path}.recovered` and use that with --db (checkpoints are verified against it on \
         resume); or, to start over, move it away and run `campaign plan` again (finished \
         jobs then run again)"
    )]
    Damaged {
        /// Database file.
        path: PathBuf,
        /// What the check found.
        why: String,
    },
    /// Another executor's results are in the ledger (test results must never mix with
    /// physics results under the same job ids).
    #[error(
        "ledger {path} holds jobs run by the `{recorded}` executor; this run uses `{this}`, and \
         one ledger takes the results of one executor only. Use another --db for it, or unset \
         TURFSIM_EXECUTOR (the physics executor) if that was meant. Nothing was changed."
    )]
    ExecutorMix {
        /// Database file.
        path: PathBuf,
        /// The executor recorded in the ledger.
        recorded: String,
        /// The executor of this run.
        this: String,
    },
    /// The ledger's files were deleted or replaced under this process (see
    /// [`Store::files_unchanged`]).
    #[error(
        "ledger {0}: its file or its -wal file was deleted or replaced while this run had it \
         open; what this run writes would no longer reach other runs, so it stops (its jobs \
         are given up; another run may take them). Never delete a ledger's -wal or -shm file \
         while a command uses it; check `campaign status`, then run again"
    )]
    FilesReplaced(PathBuf),
    /// A stored row could not be decoded.
    #[error("ledger {path}: bad row: {why}")]
    BadRow {
        /// Database file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

/// Maps a SQLite error to [`StoreError::Sql`] on the ledger at `path`.
pub(in crate::campaign) fn sql_error(
    path: &Path,
) -> impl Fn(rusqlite::Error) -> StoreError + Copy + '_ {
    move |cause| StoreError::Sql {
        path: path.to_path_buf(),
        cause,
    }
}

/// What to do about a SQLite failure, for the messages (empty when there is nothing to add).
fn sql_hint(e: &rusqlite::Error, path: &Path) -> String {
    use rusqlite::ErrorCode as C;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    match e.sqlite_error_code() {
        Some(C::ReadOnly) => format!(
            " (the ledger or its folder {} is not writable: every command writes to the ledger, \
             status included, since SQLite's WAL mode keeps -wal and -shm files beside it; make \
             the folder writable, or copy the campaign folder somewhere writable and use --db)",
            dir.display()
        ),
        Some(C::DiskFull) | Some(C::SystemIoFailure)
            if e.sqlite_error_code() == Some(C::DiskFull)
                || crate::io::host::free_bytes(dir)
                    .is_some_and(|f| f < crate::io::FULL_DISK_BYTES) =>
        {
            format!(
                " (the disk holding {} is full: free some space and run the command again; the \
                 change was rolled back, the ledger is intact)",
                dir.display()
            )
        }
        Some(C::DatabaseCorrupt) | Some(C::NotADatabase) => {
            " (the file is damaged or not a ledger: restore it from a backup, or try \
             `sqlite3 FILE .recover` into a new file)"
                .to_string()
        }
        Some(C::CannotOpen) => format!(
            " (it cannot be opened: does {} exist and may this user read and write it?)",
            dir.display()
        ),
        _ => String::new(),
    }
}

/// Every row `sql` gives on `conn` (the ledger at `path`) with `params`, each mapped by
/// `f`, in the query's order: a statement prepared for the call, every error mapped by
/// [`sql_error`].
pub(in crate::campaign) fn select_rows<T, P: rusqlite::Params>(
    conn: &Connection,
    path: &Path,
    sql: &str,
    params: P,
    f: impl FnMut(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
) -> Result<Vec<T>, StoreError> {
    let e = sql_error(path);
    let mut stmt = conn.prepare(sql).map_err(e)?;
    stmt.query_map(params, f)
        .map_err(e)?
        .collect::<Result<_, _>>()
        .map_err(e)
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// An open ledger.
pub struct Store {
    pub(in crate::campaign) conn: Connection,
    pub(in crate::campaign) path: PathBuf,
}

impl Store {
    /// Maps a SQLite error to this ledger's [`StoreError::Sql`].
    pub(in crate::campaign) fn sql(&self) -> impl Fn(rusqlite::Error) -> StoreError + Copy + '_ {
        sql_error(&self.path)
    }

    /// Every row `sql` gives with `params`, each mapped by `f` ([`select_rows`] on this
    /// ledger's connection).
    pub(in crate::campaign) fn rows<T, P: rusqlite::Params>(
        &self,
        sql: &str,
        params: P,
        f: impl FnMut(&rusqlite::Row<'_>) -> rusqlite::Result<T>,
    ) -> Result<Vec<T>, StoreError> {
        select_rows(&self.conn, &self.path, sql, params, f)
    }

    /// Begin a short write transaction (the write lock taken at once).
    pub(in crate::campaign) fn write_tx(&mut self) -> Result<WriteTx<'_>, StoreError> {
        let path = self.path.as_path();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(sql_error(path))?;
        Ok(WriteTx { tx, path })
    }
}

/// A `BEGIN IMMEDIATE` transaction on a ledger ([`Store::write_tx`]), with its error
/// mapping: every write of the ledger goes through one (the migrations excepted, which
/// take an exclusive lock).
pub(in crate::campaign) struct WriteTx<'a> {
    /// The transaction.
    pub tx: rusqlite::Transaction<'a>,
    path: &'a Path,
}

impl WriteTx<'_> {
    /// Maps a SQLite error to this ledger's [`StoreError::Sql`].
    pub fn e(&self) -> impl Fn(rusqlite::Error) -> StoreError + Copy + '_ {
        sql_error(self.path)
    }

    /// The ledger file.
    pub fn path(&self) -> &Path {
        self.path
    }

    /// Commit.
    pub fn commit(self) -> Result<(), StoreError> {
        self.tx.commit().map_err(sql_error(self.path))
    }
}

/// Job `id`'s parameters from their stored JSON (`jobs.params_json`) in the ledger at
/// `path` ([`StoreError::BadRow`] when they do not decode).
fn params_of(path: &Path, id: &str, json: &str) -> Result<JobParams, StoreError> {
    decode_params(json).map_err(|why| StoreError::BadRow {
        path: path.to_path_buf(),
        why: format!("job {id}: params_json: {why}"),
    })
}

/// A job's parameters from their stored JSON (`jobs.params_json`). A ledger written before
/// model 7 leaves out of `model` the keys it skipped at model 6's default
/// ([`ModelParams::ABSENT_BEFORE_MODEL_7`](crate::model::ModelParams::ABSENT_BEFORE_MODEL_7)):
/// they are put back at that value, so an old job reads as the job it was; so are the keys
/// added by model 8
/// ([`ModelParams::ABSENT_BEFORE_MODEL_8`](crate::model::ModelParams::ABSENT_BEFORE_MODEL_8)).
pub fn decode_params(json: &str) -> Result<JobParams, serde_json::Error> {
    let mut v: serde_json::Value = serde_json::from_str(json)?;
    if let Some(model) = v.get_mut("model").and_then(|m| m.as_object_mut()) {
        for (key, value) in crate::model::ModelParams::ABSENT_BEFORE_MODEL_7 {
            model.entry(key).or_insert(serde_json::Value::from(value));
        }
        for (key, value) in crate::model::ModelParams::ABSENT_BEFORE_MODEL_8 {
            model.entry(key).or_insert(serde_json::Value::Bool(value));
        }
    }
    serde_json::from_value(v)
}
