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

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{Connection, OpenFlags, OptionalExtension, TransactionBehavior, params};

use super::spec::{CampaignSpec, JobParams, PlannedJob};
use crate::sim::StageKind;

/// The migrations, in order: (user_version after applying, file name, SQL).
pub const MIGRATIONS: &[(u32, &str, &str)] = &[
    (
        1,
        "0001_init.sql",
        include_str!("../../schema/0001_init.sql"),
    ),
    (
        2,
        "0002_slurm.sql",
        include_str!("../../schema/0002_slurm.sql"),
    ),
    (
        3,
        "0003_executor.sql",
        include_str!("../../schema/0003_executor.sql"),
    ),
    (
        4,
        "0004_ensembles.sql",
        include_str!("../../schema/0004_ensembles.sql"),
    ),
    (
        5,
        "0005_variants.sql",
        include_str!("../../schema/0005_variants.sql"),
    ),
];

/// The schema version this program writes: the last migration's, so a new migration cannot
/// be added without it (it would otherwise be skipped on ledgers at the old version).
pub const SCHEMA_VERSION: u32 = MIGRATIONS[MIGRATIONS.len() - 1].0;

const BUSY_TIMEOUT: Duration = Duration::from_secs(60);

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

/// Whether a ledger file exists at `path`, refusing an empty one ([`StoreError::Damaged`]:
/// SQLite would take it for a new database).
fn not_empty(path: &Path) -> Result<bool, StoreError> {
    match std::fs::metadata(path) {
        Ok(m) if m.len() == 0 => Err(StoreError::Damaged {
            path: path.to_path_buf(),
            why: "the file is empty (0 bytes), not a ledger (a failed copy or a truncated file?)"
                .into(),
        }),
        Ok(_) => Ok(true),
        Err(_) => Ok(false),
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
                || super::host::free_bytes(dir)
                    .is_some_and(|f| f < super::ckpt::FULL_DISK_BYTES) =>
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

/// Identity of a ledger's files ([`Store::file_identity`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LedgerFiles {
    db: Option<(u64, u64)>,
    wal: Option<(u64, u64)>,
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// How a planned job relates to the ledger.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanClass {
    /// Not in the ledger yet.
    New,
    /// In the ledger, not finished (pending or running).
    Unchanged,
    /// In the ledger and done: left alone.
    Finished,
    /// In the ledger and failed.
    Failed,
}

impl PlanClass {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            PlanClass::New => "new",
            PlanClass::Unchanged => "unchanged",
            PlanClass::Finished => "finished",
            PlanClass::Failed => "failed",
        }
    }
}

/// Result of planning (or of a dry run).
#[derive(Debug, Clone)]
pub struct PlanReport {
    /// (job id, class) in grid order.
    pub jobs: Vec<(String, PlanClass)>,
    /// Jobs the campaign's previous plan listed and this one does not (kept in the ledger,
    /// no longer run).
    pub retired: Vec<String>,
}

impl PlanReport {
    /// Number of jobs in a class.
    pub fn count(&self, c: PlanClass) -> usize {
        self.jobs.iter().filter(|(_, k)| *k == c).count()
    }
}

/// A worker's hold on a job; every write is fenced on it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lease {
    /// Job id.
    pub job_id: String,
    /// Worker name (host:pid:index).
    pub worker: String,
    /// Claim number (fence token).
    pub attempt: i64,
}

/// A claimed job.
#[derive(Debug, Clone)]
pub struct Claim {
    /// The lease.
    pub lease: Lease,
    /// Parameters.
    pub params: JobParams,
    /// Checkpoint interval, steps.
    pub ckpt_every: u64,
    /// Mid-stage checkpoints kept.
    pub ckpt_keep: u32,
    /// The worker whose expired lease this claim took over, if any.
    pub reclaimed_from: Option<String>,
    /// State before the claim (pending, running, failed).
    pub previous_state: String,
}

/// A checkpoint row.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckpointRow {
    /// Row id.
    pub id: i64,
    /// Stage position in the job's stage list.
    pub ord: u32,
    /// Stage.
    pub stage: StageKind,
    /// Stage step.
    pub step: u64,
    /// Path relative to the ledger folder.
    pub path: String,
    /// blake3 of the file.
    pub blake3: String,
    /// Content hash of the state.
    pub content_hash: String,
    /// Written at the stage's end.
    pub stage_done: bool,
}

/// Status of the ledger, from one query.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Status {
    /// Ledger file.
    pub ledger: String,
    /// Job counts by state (pending, running, done, failed; `retired` for jobs no current plan lists).
    pub jobs: std::collections::BTreeMap<String, u64>,
    /// Per stage (pipeline order): counts by state.
    pub stages: Vec<StageCounts>,
    /// Running jobs.
    pub running: Vec<RunningJob>,
    /// Failed jobs.
    pub failed: Vec<FailedJob>,
}

/// Counts of one stage.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct StageCounts {
    /// Stage name.
    pub stage: String,
    /// Not started.
    pub pending: u64,
    /// In progress.
    pub running: u64,
    /// Finished.
    pub done: u64,
    /// Failed.
    pub failed: u64,
}

/// A running job.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunningJob {
    /// Job id.
    pub id: String,
    /// Current stage (None between stages).
    pub stage: Option<String>,
    /// Stage step.
    pub step: Option<u64>,
    /// Stage steps in all.
    pub steps_total: Option<u64>,
    /// Steps per second.
    pub rate: Option<f64>,
    /// Worker.
    pub worker: Option<String>,
    /// Seconds since the last heartbeat.
    pub heartbeat_age_s: Option<f64>,
    /// The lease has expired (the worker is probably dead; the job will be reclaimed).
    pub lease_expired: bool,
}

/// A failed job.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FailedJob {
    /// Job id.
    pub id: String,
    /// Stage that failed (None if before any stage).
    pub stage: Option<String>,
    /// The error.
    pub error: String,
}

/// (job id, state, attempt (claims so far), final content hash), as listed by
/// [`Store::job_summaries`].
pub type JobSummary = (String, String, i64, Option<String>);

/// (job id, parameters, state, final content hash), as listed by [`Store::campaign_jobs`].
pub type CampaignJob = (String, JobParams, String, Option<String>);

/// An open ledger.
pub struct Store {
    pub(in crate::campaign) conn: Connection,
    pub(in crate::campaign) path: PathBuf,
}

fn stages_of(json: &str) -> Result<JobParams, String> {
    serde_json::from_str(json).map_err(|e| e.to_string())
}

impl Store {
    pub(in crate::campaign) fn sql(&self) -> impl FnOnce(rusqlite::Error) -> StoreError + '_ {
        move |source| StoreError::Sql {
            path: self.path.clone(),
            cause: source,
        }
    }

    fn configure(conn: &Connection, path: &Path) -> Result<(), StoreError> {
        let e = |source| StoreError::Sql {
            path: path.to_path_buf(),
            cause: source,
        };
        conn.busy_timeout(BUSY_TIMEOUT).map_err(e)?;
        conn.pragma_update(None, "foreign_keys", "ON").map_err(e)?;
        conn.pragma_update(None, "synchronous", "FULL").map_err(e)?;
        Ok(())
    }

    fn user_version(conn: &Connection, path: &Path) -> Result<u32, StoreError> {
        conn.pragma_query_value(None, "user_version", |r| r.get(0))
            .map_err(|source| StoreError::Sql {
                path: path.to_path_buf(),
                cause: source,
            })
    }

    /// Open the ledger, creating it (and its folder) if missing, and migrate it.
    pub fn open(path: &Path) -> Result<Store, StoreError> {
        if let Some(dir) = path.parent()
            && !dir.as_os_str().is_empty()
        {
            std::fs::create_dir_all(dir).map_err(|e| StoreError::Sql {
                path: path.to_path_buf(),
                cause: rusqlite::Error::ToSqlConversionFailure(Box::new(e)),
            })?;
        }
        let existed = not_empty(path)?;
        let conn = Connection::open(path).map_err(|source| StoreError::Sql {
            path: path.to_path_buf(),
            cause: source,
        })?;
        let mut s = Store {
            conn,
            path: path.to_path_buf(),
        };
        if existed {
            s.check_integrity()?;
        }
        s.migrate()?;
        Ok(s)
    }

    /// The identity (device, inode) of the ledger file and of its `-wal` file now, for
    /// [`Store::files_unchanged`].
    pub fn file_identity(&self) -> LedgerFiles {
        use std::os::unix::fs::MetadataExt;
        let id = |p: &Path| std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()));
        let mut wal = self.path.clone().into_os_string();
        wal.push("-wal");
        LedgerFiles {
            db: id(&self.path),
            wal: id(Path::new(&wal)),
        }
    }

    /// Whether the ledger's files are still the ones `before` saw. SQLite keeps the WAL
    /// file while any connection is open; deleted or replaced under an open connection,
    /// that connection goes on in a private copy no other process sees (a second run would
    /// take its jobs again), so a run that finds this stops.
    pub fn files_unchanged(&self, before: &LedgerFiles) -> bool {
        let now = self.file_identity();
        now.db == before.db && (before.wal.is_none() || now.wal == before.wal)
    }

    /// SQLite's `PRAGMA quick_check` (milliseconds for a campaign's ledger): a damaged file
    /// is refused with [`StoreError::Damaged`] before anything reads or writes it.
    pub fn check_integrity(&self) -> Result<(), StoreError> {
        self.conn
            .busy_timeout(BUSY_TIMEOUT)
            .map_err(|source| StoreError::Sql {
                path: self.path.clone(),
                cause: source,
            })?;
        let damaged = |why: String| StoreError::Damaged {
            path: self.path.clone(),
            why,
        };
        let rows: Vec<String> =
            match self
                .conn
                .prepare("PRAGMA quick_check(5)")
                .and_then(|mut q| {
                    q.query_map([], |r| r.get::<_, String>(0))?
                        .collect::<Result<Vec<_>, _>>()
                }) {
                Ok(r) => r,
                Err(e)
                    if matches!(
                        e.sqlite_error_code(),
                        Some(rusqlite::ErrorCode::DatabaseCorrupt)
                            | Some(rusqlite::ErrorCode::NotADatabase)
                    ) =>
                {
                    return Err(damaged(e.to_string()));
                }
                Err(e) => {
                    return Err(StoreError::Sql {
                        path: self.path.clone(),
                        cause: e,
                    });
                }
            };
        if rows.len() == 1 && rows[0] == "ok" {
            return Ok(());
        }
        Err(damaged(format!("integrity check: {}", rows.join("; "))))
    }

    /// Open an existing ledger (error if missing) and migrate it.
    pub fn open_existing(path: &Path) -> Result<Store, StoreError> {
        if !path.exists() {
            return Err(StoreError::Missing(path.to_path_buf()));
        }
        Self::open(path)
    }

    /// Open read-only for inspection (dry runs): None when there is no ledger yet.
    pub fn open_read_only(path: &Path) -> Result<Option<Store>, StoreError> {
        if !path.exists() {
            return Ok(None);
        }
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(
            |source| StoreError::Sql {
                path: path.to_path_buf(),
                cause: source,
            },
        )?;
        conn.busy_timeout(BUSY_TIMEOUT)
            .map_err(|source| StoreError::Sql {
                path: path.to_path_buf(),
                cause: source,
            })?;
        not_empty(path)?;
        let store = Store {
            conn,
            path: path.to_path_buf(),
        };
        store.check_integrity()?;
        let conn = store.conn;
        let v = Self::user_version(&conn, path)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path: path.to_path_buf(),
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        if v < SCHEMA_VERSION {
            return Err(StoreError::NeedsMigration {
                path: path.to_path_buf(),
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        Ok(Some(Store {
            conn,
            path: path.to_path_buf(),
        }))
    }

    fn migrate(&mut self) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        // Refuse a newer database before changing anything, even pragmas.
        self.conn.busy_timeout(BUSY_TIMEOUT).map_err(e)?;
        let v = Self::user_version(&self.conn, &path)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path,
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        Self::configure(&self.conn, &path)?;
        if v == SCHEMA_VERSION {
            return Ok(());
        }
        if v == 0 {
            // Fresh file: WAL once, persistent in the file.
            let mode: String = self
                .conn
                .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
                .map_err(e)?;
            if !mode.eq_ignore_ascii_case("wal") {
                eprintln!(
                    "warning: ledger {}: journal mode {mode}, not WAL (file system without shared memory?)",
                    path.display()
                );
            }
        }
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Exclusive)
            .map_err(e)?;
        // Re-read inside the lock: another process may have migrated meanwhile.
        let v: u32 = tx
            .pragma_query_value(None, "user_version", |r| r.get(0))
            .map_err(e)?;
        if v > SCHEMA_VERSION {
            return Err(StoreError::TooNew {
                path,
                found: v,
                known: SCHEMA_VERSION,
            });
        }
        for (n, _name, sql) in MIGRATIONS {
            if *n > v {
                tx.execute_batch(sql).map_err(e)?;
                tx.pragma_update(None, "user_version", n).map_err(e)?;
            }
        }
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// The ledger file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The folder holding the ledger; checkpoint paths are relative to it.
    pub fn root(&self) -> PathBuf {
        match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// Schema version of the open database.
    pub fn schema_version(&self) -> Result<u32, StoreError> {
        Self::user_version(&self.conn, &self.path)
    }

    fn classify_in(
        conn: &Connection,
        path: &Path,
        spec: &CampaignSpec,
    ) -> Result<PlanReport, StoreError> {
        let e = |source| StoreError::Sql {
            path: path.to_path_buf(),
            cause: source,
        };
        let mut jobs = Vec::new();
        let mut planned = BTreeSet::new();
        for j in &spec.jobs {
            let row: Option<(String, String)> = conn
                .query_row(
                    "SELECT state, canonical FROM jobs WHERE id = ?1",
                    [&j.identity.id],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()
                .map_err(e)?;
            let class = match row {
                None => PlanClass::New,
                Some((_, canonical)) if canonical != j.identity.canonical => {
                    return Err(StoreError::Conflict {
                        id: j.identity.id.clone(),
                    });
                }
                Some((state, _)) => match state.as_str() {
                    "done" => PlanClass::Finished,
                    "failed" => PlanClass::Failed,
                    _ => PlanClass::Unchanged,
                },
            };
            planned.insert(j.identity.id.clone());
            jobs.push((j.identity.id.clone(), class));
        }
        let mut stmt = conn
            .prepare("SELECT job_id FROM campaign_jobs WHERE campaign = ?1 AND active = 1")
            .map_err(e)?;
        let previous: Vec<String> = stmt
            .query_map([&spec.name], |r| r.get(0))
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let retired = previous
            .into_iter()
            .filter(|id| !planned.contains(id))
            .collect();
        Ok(PlanReport { jobs, retired })
    }

    /// What planning `spec` would do, without writing.
    pub fn classify(&self, spec: &CampaignSpec) -> Result<PlanReport, StoreError> {
        Self::classify_in(&self.conn, &self.path, spec)
    }

    /// How the campaign's current plan in this ledger differs from `spec`: (jobs of `spec`
    /// the plan does not list, jobs the plan lists that `spec` does not). (0, 0) when the
    /// file describes exactly the planned jobs (comments and formatting do not matter).
    pub fn plan_difference(&self, spec: &CampaignSpec) -> Result<(usize, usize), StoreError> {
        let e = |source| StoreError::Sql {
            path: self.path.clone(),
            cause: source,
        };
        let mut stmt = self
            .conn
            .prepare("SELECT job_id FROM campaign_jobs WHERE campaign = ?1 AND active = 1")
            .map_err(e)?;
        let active: std::collections::BTreeSet<String> = stmt
            .query_map([&spec.name], |r| r.get(0))
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let wanted: std::collections::BTreeSet<String> =
            spec.jobs.iter().map(|j| j.identity.id.clone()).collect();
        // An ensemble's grown realizations are described by the file too.
        let described = spec.described_ids();
        Ok((
            wanted.difference(&active).count(),
            active.difference(&described).count(),
        ))
    }

    /// Plan `spec`: add new jobs, keep existing ones (finished ones untouched), make the
    /// campaign's job list exactly this plan's. Idempotent.
    pub fn plan(&mut self, spec: &CampaignSpec) -> Result<PlanReport, StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        let report = Self::classify_in(&tx, &path, spec)?;
        tx.execute(
            "INSERT INTO campaigns (name, spec_path, spec_blake3, planned_at) VALUES (?1, ?2, ?3, ?4)
             ON CONFLICT (name) DO UPDATE SET spec_path = excluded.spec_path,
               spec_blake3 = excluded.spec_blake3, planned_at = excluded.planned_at",
            params![spec.name, spec.source.display().to_string(), spec.source_blake3, t],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE campaign_jobs SET active = 0 WHERE campaign = ?1",
            [&spec.name],
        )
        .map_err(e)?;
        for (j, (_, class)) in spec.jobs.iter().zip(&report.jobs) {
            insert_job(&tx, j, *class, spec, t).map_err(e)?;
            tx.execute(
                "INSERT INTO campaign_jobs (campaign, job_id, active, variant) VALUES (?1, ?2, 1, ?3)
                 ON CONFLICT (campaign, job_id) DO UPDATE SET active = 1, variant = excluded.variant",
                params![spec.name, j.identity.id, j.params.variant],
            )
            .map_err(e)?;
        }
        match &spec.ensemble {
            Some(ens) => {
                tx.execute(
                    "INSERT INTO ensembles (campaign, config_json) VALUES (?1, ?2)
                     ON CONFLICT (campaign) DO UPDATE SET config_json = excluded.config_json",
                    params![
                        spec.name,
                        serde_json::to_string(ens).expect("Ensemble serialises")
                    ],
                )
                .map_err(e)?;
                // Realizations grown before stay the campaign's; settling below decides
                // which of them the (perhaps new) targets keep active.
                for id in spec.described_ids() {
                    tx.execute(
                        "UPDATE campaign_jobs SET active = 1 WHERE campaign = ?1 AND job_id = ?2",
                        params![spec.name, id],
                    )
                    .map_err(e)?;
                }
            }
            None => {
                tx.execute("DELETE FROM ensembles WHERE campaign = ?1", [&spec.name])
                    .map_err(e)?;
            }
        }
        tx.commit().map_err(e)?;
        self.settle_ensembles()?;
        Ok(report)
    }

    /// Set failed jobs back to pending (their checkpoints are kept and resumed from).
    pub fn retry_failed(&mut self) -> Result<usize, StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'pending' WHERE state = 'failed'",
            [],
        )
        .map_err(e)?;
        let n = tx
            .execute(
                "UPDATE jobs SET state = 'pending', error = NULL, worker = NULL WHERE state = 'failed'",
                [],
            )
            .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(n)
    }

    /// Claim the next runnable job (pending, or running with an expired lease) of any
    /// campaign's current plan, for `lease`, to be run by `executor` (recorded with the job;
    /// refused with [`StoreError::ExecutorMix`] when the ledger holds another's jobs).
    pub fn claim(
        &mut self,
        worker: &str,
        lease: Duration,
        executor: &str,
    ) -> Result<Option<Claim>, StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        check_executor(&tx, &path, executor)?;
        let prev: Option<(i64, String, Option<String>)> = tx
            .query_row(
                "SELECT seq, state, worker FROM jobs j
                 WHERE (j.state = 'pending' OR (j.state = 'running' AND j.lease_until < ?1))
                   AND EXISTS (SELECT 1 FROM campaign_jobs c WHERE c.job_id = j.id AND c.active = 1)
                   AND NOT EXISTS (SELECT 1 FROM slurm_tasks t WHERE t.job_id = j.id AND t.open = 1)
                 ORDER BY seq LIMIT 1",
                [t],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
            )
            .optional()
            .map_err(e)?;
        let Some((seq, previous_state, previous_worker)) = prev else {
            return Ok(None);
        };
        let (id, params_json, every, keep, attempt): (String, String, i64, i64, i64) = tx
            .query_row(
                "UPDATE jobs SET state = 'running', worker = ?2, attempt = attempt + 1,
                        lease_until = ?3, heartbeat_at = ?4, error = NULL, executor = ?5
                 WHERE seq = ?1 AND (state = 'pending' OR (state = 'running' AND lease_until < ?4))
                 RETURNING id, params_json, ckpt_every, ckpt_keep, attempt",
                params![seq, worker, t + lease.as_secs_f64(), t, executor],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
            )
            .map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'pending', rate = NULL WHERE job_id = ?1 AND state IN ('running', 'failed')",
            [&id],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        let params = stages_of(&params_json).map_err(|why| StoreError::BadRow {
            path: self.path.clone(),
            why: format!("job {id}: params_json: {why}"),
        })?;
        Ok(Some(Claim {
            lease: Lease {
                job_id: id,
                worker: worker.to_string(),
                attempt,
            },
            params,
            ckpt_every: every.max(1) as u64,
            ckpt_keep: keep.max(1) as u32,
            reclaimed_from: if previous_state == "running" {
                previous_worker
            } else {
                None
            },
            previous_state,
        }))
    }

    /// Refuse `executor` when the ledger records another one for any job
    /// ([`StoreError::ExecutorMix`]); a run checks this before it starts.
    pub fn check_executor(&self, executor: &str) -> Result<(), StoreError> {
        check_executor(&self.conn, &self.path, executor)
    }

    /// The executors recorded in the ledger (sorted; empty when no job has started).
    pub fn executors(&self) -> Result<Vec<String>, StoreError> {
        let mut q = self
            .conn
            .prepare(
                "SELECT DISTINCT executor FROM jobs WHERE executor IS NOT NULL ORDER BY executor",
            )
            .map_err(self.e())?;
        let rows = q
            .query_map([], |r| r.get::<_, String>(0))
            .map_err(self.e())?
            .collect::<Result<Vec<_>, _>>()
            .map_err(self.e())?;
        Ok(rows)
    }

    /// Number of current-plan jobs held by a live lease (another worker is on them).
    pub fn live_leases(&self) -> Result<u64, StoreError> {
        self.conn
            .query_row(
                "SELECT COUNT(*) FROM jobs j WHERE j.state = 'running' AND j.lease_until >= ?1
                   AND EXISTS (SELECT 1 FROM campaign_jobs c WHERE c.job_id = j.id AND c.active = 1)",
                [now()],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n as u64)
            .map_err(self.sql())
    }

    /// Extend the lease and record progress; Err(LeaseLost) if the lease is gone.
    pub fn heartbeat(
        &mut self,
        lease: &Lease,
        extend: Duration,
        progress: Option<(u32, u64, f64)>,
    ) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        fence(&tx, lease, t, extend)
            .map_err(e)?
            .then_some(())
            .ok_or_else(|| StoreError::LeaseLost(lease.job_id.clone()))?;
        if let Some((ord, step, rate)) = progress {
            tx.execute(
                "UPDATE job_stages SET step = ?3, rate = ?4 WHERE job_id = ?1 AND ord = ?2 AND state = 'running'",
                params![lease.job_id, ord, step as i64, rate],
            )
            .map_err(e)?;
        }
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// Mark stage `ord` running with its step count.
    pub fn stage_started(
        &mut self,
        lease: &Lease,
        extend: Duration,
        ord: u32,
        step: u64,
        steps_total: u64,
    ) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        if !fence(&tx, lease, t, extend).map_err(e)? {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        tx.execute(
            "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?3)
             WHERE job_id = ?1 AND ord < ?2 AND state <> 'done'",
            params![lease.job_id, ord, t],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'running', step = ?3, steps_total = ?4,
                    started_at = COALESCE(started_at, ?5)
             WHERE job_id = ?1 AND ord = ?2",
            params![lease.job_id, ord, step as i64, steps_total as i64, t],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// Record a checkpoint written for `lease`'s job (marks the stage done when
    /// `row.stage_done`), prune old mid-stage checkpoints beyond `keep`, and return the files
    /// to delete (relative paths).
    pub fn record_checkpoint(
        &mut self,
        lease: &Lease,
        extend: Duration,
        row: &CheckpointRow,
        steps_total: u64,
        rate: Option<f64>,
        keep: u32,
    ) -> Result<Vec<String>, StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        if !fence(&tx, lease, t, extend).map_err(e)? {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        upsert_checkpoint(&tx, &lease.job_id, row, "ok", None, t).map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET step = ?3, steps_total = ?4, rate = COALESCE(?5, rate),
                    state = CASE WHEN ?6 THEN 'done' ELSE 'running' END,
                    finished_at = CASE WHEN ?6 THEN ?7 ELSE NULL END
             WHERE job_id = ?1 AND ord = ?2",
            params![
                lease.job_id,
                row.ord,
                row.step as i64,
                steps_total as i64,
                rate,
                row.stage_done,
                t
            ],
        )
        .map_err(e)?;
        let mut pruned = Vec::new();
        if !row.stage_done {
            let mut stmt = tx
                .prepare(
                    "SELECT id, path FROM checkpoints WHERE job_id = ?1 AND stage_done = 0 AND status = 'ok'
                     ORDER BY ord DESC, step DESC LIMIT -1 OFFSET ?2",
                )
                .map_err(e)?;
            let old: Vec<(i64, String)> = stmt
                .query_map(params![lease.job_id, keep], |r| Ok((r.get(0)?, r.get(1)?)))
                .map_err(e)?
                .collect::<Result<_, _>>()
                .map_err(e)?;
            drop(stmt);
            for (id, p) in old {
                tx.execute(
                    "UPDATE checkpoints SET status = 'pruned' WHERE id = ?1",
                    [id],
                )
                .map_err(e)?;
                pruned.push(p);
            }
        }
        tx.commit().map_err(e)?;
        Ok(pruned)
    }

    /// The job's usable checkpoints (status ok), newest first (later stage, then later step).
    pub fn checkpoints(&self, job_id: &str) -> Result<Vec<CheckpointRow>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT id, ord, stage, step, path, blake3, content_hash, stage_done FROM checkpoints
                 WHERE job_id = ?1 AND status = 'ok' ORDER BY ord DESC, step DESC",
            )
            .map_err(self.sql())?;
        let rows = stmt
            .query_map([job_id], |r| {
                Ok((
                    r.get::<_, i64>(0)?,
                    r.get::<_, u32>(1)?,
                    r.get::<_, String>(2)?,
                    r.get::<_, i64>(3)?,
                    r.get::<_, String>(4)?,
                    r.get::<_, String>(5)?,
                    r.get::<_, String>(6)?,
                    r.get::<_, bool>(7)?,
                ))
            })
            .map_err(self.sql())?
            .collect::<Result<Vec<_>, _>>()
            .map_err(self.sql())?;
        rows.into_iter()
            .map(
                |(id, ord, stage, step, path, blake3, content_hash, stage_done)| {
                    let stage = StageKind::from_name(&stage).ok_or_else(|| StoreError::BadRow {
                        path: self.path.clone(),
                        why: format!("checkpoint {id}: unknown stage {stage}"),
                    })?;
                    Ok(CheckpointRow {
                        id,
                        ord,
                        stage,
                        step: step as u64,
                        path,
                        blake3,
                        content_hash,
                        stage_done,
                    })
                },
            )
            .collect()
    }

    /// Mark a checkpoint unusable, with the reason.
    pub fn mark_checkpoint_bad(&mut self, id: i64, note: &str) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        tx.execute(
            "UPDATE checkpoints SET status = 'bad', note = ?2 WHERE id = ?1",
            params![id, note],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// Mark the job done with the content hash of its final state.
    ///
    /// Returns the final hash the job had before when it differs from this one (a job
    /// redone by [`Store::redo_job`] must end where it ended: anything else is a
    /// reproducibility defect the caller reports).
    pub fn job_done(
        &mut self,
        lease: &Lease,
        final_content_hash: &str,
        observables: &[(String, f64)],
    ) -> Result<Option<String>, StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        let before: Option<String> = tx
            .query_row(
                "SELECT final_content_hash FROM jobs WHERE id = ?1",
                [&lease.job_id],
                |r| r.get(0),
            )
            .optional()
            .map_err(e)?
            .flatten();
        let n = tx
            .execute(
                "UPDATE jobs SET state = 'done', final_content_hash = ?4, finished_at = ?5, lease_until = NULL
                 WHERE id = ?1 AND worker = ?2 AND attempt = ?3 AND state = 'running'",
                params![lease.job_id, lease.worker, lease.attempt, final_content_hash, t],
            )
            .map_err(e)?;
        if n != 1 {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        record_observables(&tx, &lease.job_id, observables).map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?2) WHERE job_id = ?1",
            params![lease.job_id, t],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(before.filter(|b| b != final_content_hash))
    }

    /// Set a finished (or failed) job back to pending so that the next run redoes it from
    /// its newest good checkpoint; `bad` are its checkpoints found damaged (id, why), marked
    /// bad first; stages from `from_ord` on are pending again. The recorded final hash is
    /// kept: the redone job is checked against it ([`Store::job_done`]). Refused (false)
    /// for a job held by a live worker or an open Slurm task.
    pub fn redo_job(
        &mut self,
        job_id: &str,
        bad: &[(i64, String)],
        from_ord: u32,
    ) -> Result<bool, StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let busy: bool = tx
            .query_row(
                "SELECT (state = 'running' AND COALESCE(lease_until, 0) >= ?2)
                     OR EXISTS (SELECT 1 FROM slurm_tasks s WHERE s.job_id = ?1 AND s.open = 1)
                 FROM jobs WHERE id = ?1",
                params![job_id, t],
                |r| r.get(0),
            )
            .map_err(e)?;
        if busy {
            return Ok(false);
        }
        for (id, why) in bad {
            tx.execute(
                "UPDATE checkpoints SET status = 'bad', note = ?2 WHERE id = ?1",
                params![id, why],
            )
            .map_err(e)?;
        }
        tx.execute(
            "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL, error = NULL,
                    finished_at = NULL
             WHERE id = ?1",
            [job_id],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'pending', finished_at = NULL, rate = NULL
             WHERE job_id = ?1 AND ord >= ?2",
            params![job_id, from_ord],
        )
        .map_err(e)?;
        w.commit()?;
        Ok(true)
    }

    /// Mark the job failed with its error (the running stage, if any, too).
    pub fn job_failed(&mut self, lease: &Lease, error: &str) -> Result<(), StoreError> {
        let path = self.path.clone();
        let e = |source| StoreError::Sql {
            path: path.clone(),
            cause: source,
        };
        let t = now();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(e)?;
        let n = tx
            .execute(
                "UPDATE jobs SET state = 'failed', error = ?4, finished_at = ?5, lease_until = NULL
                 WHERE id = ?1 AND worker = ?2 AND attempt = ?3 AND state = 'running'",
                params![lease.job_id, lease.worker, lease.attempt, error, t],
            )
            .map_err(e)?;
        if n != 1 {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        tx.execute(
            "UPDATE job_stages SET state = 'failed' WHERE job_id = ?1 AND state = 'running'",
            [&lease.job_id],
        )
        .map_err(e)?;
        tx.commit().map_err(e)?;
        Ok(())
    }

    /// Names of the campaigns planned into this ledger, sorted.
    pub fn campaign_names(&self) -> Result<Vec<String>, StoreError> {
        let mut stmt = self
            .conn
            .prepare("SELECT name FROM campaigns ORDER BY name")
            .map_err(self.sql())?;
        stmt.query_map([], |r| r.get(0))
            .map_err(self.sql())?
            .collect::<Result<_, _>>()
            .map_err(self.sql())
    }

    /// The jobs the latest plan of `campaign` lists: (id, params, state, final content
    /// hash), in planning order. `params.variant` is the label this campaign gives the job
    /// (campaign_jobs.variant), whatever the parameters stored with the job say: a job
    /// shared by two campaigns may carry a label in one and none in the other.
    pub fn campaign_jobs(&self, campaign: &str) -> Result<Vec<CampaignJob>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT j.id, j.params_json, j.state, j.final_content_hash, c.variant FROM jobs j
                 JOIN campaign_jobs c ON c.job_id = j.id
                 WHERE c.campaign = ?1 AND c.active = 1 ORDER BY j.seq",
            )
            .map_err(self.sql())?;
        let rows: Vec<(String, String, String, Option<String>, String)> = stmt
            .query_map([campaign], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?))
            })
            .map_err(self.sql())?
            .collect::<Result<_, _>>()
            .map_err(self.sql())?;
        let mut jobs = rows
            .into_iter()
            .map(|(id, json, state, hash, variant)| {
                let mut params = stages_of(&json).map_err(|why| StoreError::BadRow {
                    path: self.path.clone(),
                    why: format!("job {id}: params_json: {why}"),
                })?;
                params.variant = variant;
                Ok((id, params, state, hash))
            })
            .collect::<Result<Vec<CampaignJob>, StoreError>>()?;
        // Grid points in the order their first jobs were planned, realizations in order
        // within each: the planning order for a fixed plan, and for an adaptive ensemble
        // independent of when each point grew (which depends on timing).
        let mut rank: Vec<(u64, u64)> = Vec::new();
        for (_, p, ..) in &jobs {
            let k = (p.seed_density_per_um2.to_bits(), p.cone_angle_deg.to_bits());
            if !rank.contains(&k) {
                rank.push(k);
            }
        }
        jobs.sort_by_key(|(_, p, ..)| {
            let k = (p.seed_density_per_um2.to_bits(), p.cone_angle_deg.to_bits());
            (rank.iter().position(|r| *r == k), p.realization)
        });
        Ok(jobs)
    }

    /// (id, state, attempt, final content hash) of every job, in planning order.
    pub fn job_summaries(&self) -> Result<Vec<JobSummary>, StoreError> {
        let mut stmt = self
            .conn
            .prepare("SELECT id, state, attempt, final_content_hash FROM jobs ORDER BY seq")
            .map_err(self.sql())?;
        stmt.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
            .map_err(self.sql())?
            .collect::<Result<_, _>>()
            .map_err(self.sql())
    }

    /// Ledger status, from a single SQL query.
    pub fn status(&self) -> Result<Status, StoreError> {
        const Q: &str = "
            WITH active AS (SELECT DISTINCT job_id FROM campaign_jobs WHERE active = 1)
            SELECT 'stage' AS kind, s.stage AS a, s.state AS b, COUNT(*) AS n, NULL AS step,
                   NULL AS total, NULL AS rate, NULL AS worker, NULL AS age, NULL AS expired
              FROM job_stages s JOIN active ON active.job_id = s.job_id
             GROUP BY s.stage, s.state
            UNION ALL
            SELECT 'job', CASE WHEN j.id IN (SELECT job_id FROM active) THEN j.state ELSE 'retired' END,
                   NULL, COUNT(*), NULL, NULL, NULL, NULL, NULL, NULL
              FROM jobs j GROUP BY 2
            UNION ALL
            SELECT 'running', j.id, s.stage, NULL, s.step, s.steps_total, s.rate, j.worker,
                   ?1 - j.heartbeat_at, j.lease_until < ?1
              FROM jobs j LEFT JOIN job_stages s ON s.job_id = j.id AND s.state = 'running'
             WHERE j.state = 'running'
            UNION ALL
            SELECT 'failed', j.id,
                   (SELECT f.stage FROM job_stages f WHERE f.job_id = j.id AND f.state = 'failed' ORDER BY f.ord LIMIT 1),
                   NULL, NULL, NULL, NULL, j.worker, NULL, j.error
              FROM jobs j WHERE j.state = 'failed'";
        let mut stmt = self.conn.prepare(Q).map_err(self.sql())?;
        let mut rows = stmt.query([now()]).map_err(self.sql())?;
        let mut st = Status {
            ledger: self.path.display().to_string(),
            ..Default::default()
        };
        let mut stages: Vec<StageCounts> = StageKind::ALL
            .iter()
            .map(|k| StageCounts {
                stage: k.name().to_string(),
                ..Default::default()
            })
            .collect();
        let mut seen = [false; 4];
        while let Some(r) = rows.next().map_err(self.sql())? {
            let kind: String = r.get(0).map_err(self.sql())?;
            match kind.as_str() {
                "stage" => {
                    let stage: String = r.get(1).map_err(self.sql())?;
                    let state: String = r.get(2).map_err(self.sql())?;
                    let n: i64 = r.get(3).map_err(self.sql())?;
                    if let Some(i) = StageKind::ALL.iter().position(|k| k.name() == stage) {
                        seen[i] = true;
                        let c = &mut stages[i];
                        match state.as_str() {
                            "pending" => c.pending += n as u64,
                            "running" => c.running += n as u64,
                            "done" => c.done += n as u64,
                            _ => c.failed += n as u64,
                        }
                    }
                }
                "job" => {
                    let state: String = r.get(1).map_err(self.sql())?;
                    let n: i64 = r.get(3).map_err(self.sql())?;
                    st.jobs.insert(state, n as u64);
                }
                "running" => st.running.push(RunningJob {
                    id: r.get(1).map_err(self.sql())?,
                    stage: r.get(2).map_err(self.sql())?,
                    step: r
                        .get::<_, Option<i64>>(4)
                        .map_err(self.sql())?
                        .map(|x| x as u64),
                    steps_total: r
                        .get::<_, Option<i64>>(5)
                        .map_err(self.sql())?
                        .map(|x| x as u64),
                    rate: r.get(6).map_err(self.sql())?,
                    worker: r.get(7).map_err(self.sql())?,
                    heartbeat_age_s: r.get(8).map_err(self.sql())?,
                    lease_expired: r
                        .get::<_, Option<bool>>(9)
                        .map_err(self.sql())?
                        .unwrap_or(false),
                }),
                _ => st.failed.push(FailedJob {
                    id: r.get(1).map_err(self.sql())?,
                    stage: r.get(2).map_err(self.sql())?,
                    error: r
                        .get::<_, Option<String>>(9)
                        .map_err(self.sql())?
                        .unwrap_or_default(),
                }),
            }
        }
        st.stages = stages
            .into_iter()
            .zip(seen)
            .filter(|(_, s)| *s)
            .map(|(c, _)| c)
            .collect();
        for s in ["pending", "running", "done", "failed"] {
            st.jobs.entry(s.to_string()).or_insert(0);
        }
        Ok(st)
    }
}

/// Refuse `executor` when the ledger records another one for any job (inside the write
/// transaction that then records it).
pub(in crate::campaign) fn check_executor(
    conn: &Connection,
    path: &Path,
    executor: &str,
) -> Result<(), StoreError> {
    let other: Option<String> = conn
        .query_row(
            "SELECT executor FROM jobs WHERE executor IS NOT NULL AND executor <> ?1 LIMIT 1",
            [executor],
            |r| r.get(0),
        )
        .optional()
        .map_err(|source| StoreError::Sql {
            path: path.to_path_buf(),
            cause: source,
        })?;
    match other {
        Some(recorded) => Err(StoreError::ExecutorMix {
            path: path.to_path_buf(),
            recorded,
            this: executor.to_string(),
        }),
        None => Ok(()),
    }
}

/// A `BEGIN IMMEDIATE` transaction on a ledger, with its error mapping.
pub(in crate::campaign) struct WriteTx<'a> {
    /// The transaction.
    pub tx: rusqlite::Transaction<'a>,
    path: &'a Path,
}

impl WriteTx<'_> {
    /// Maps a SQLite error to this ledger's [`StoreError::Sql`].
    pub fn e(&self) -> impl Fn(rusqlite::Error) -> StoreError + Copy + '_ {
        move |source| StoreError::Sql {
            path: self.path.to_path_buf(),
            cause: source,
        }
    }

    /// Commit.
    pub fn commit(self) -> Result<(), StoreError> {
        let path = self.path;
        self.tx.commit().map_err(|source| StoreError::Sql {
            path: path.to_path_buf(),
            cause: source,
        })
    }
}

impl Store {
    /// Begin a short write transaction (the write lock taken at once).
    pub(in crate::campaign) fn write_tx(&mut self) -> Result<WriteTx<'_>, StoreError> {
        let path = self.path.as_path();
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(|source| StoreError::Sql {
                path: path.to_path_buf(),
                cause: source,
            })?;
        Ok(WriteTx { tx, path })
    }
}

/// Insert or replace the row of a checkpoint file (`status`: ok, bad or pruned).
pub(in crate::campaign) fn upsert_checkpoint(
    conn: &Connection,
    job_id: &str,
    row: &CheckpointRow,
    status: &str,
    note: Option<&str>,
    t: f64,
) -> rusqlite::Result<()> {
    conn.execute(
        "INSERT INTO checkpoints (job_id, ord, stage, step, path, blake3, content_hash, stage_done, status, note, created_at)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11)
         ON CONFLICT (job_id, ord, step) DO UPDATE SET path = excluded.path, blake3 = excluded.blake3,
           content_hash = excluded.content_hash, stage_done = excluded.stage_done, status = excluded.status,
           note = excluded.note, created_at = excluded.created_at",
        params![
            job_id,
            row.ord,
            row.stage.name(),
            row.step as i64,
            row.path,
            row.blake3,
            row.content_hash,
            row.stage_done as i64,
            status,
            note,
            t
        ],
    )?;
    Ok(())
}

/// Extend the lease if still held; false when it is not.
fn fence(conn: &Connection, lease: &Lease, t: f64, extend: Duration) -> rusqlite::Result<bool> {
    let n = conn.execute(
        "UPDATE jobs SET lease_until = ?4, heartbeat_at = ?5
         WHERE id = ?1 AND worker = ?2 AND attempt = ?3 AND state = 'running'",
        params![
            lease.job_id,
            lease.worker,
            lease.attempt,
            t + extend.as_secs_f64(),
            t
        ],
    )?;
    Ok(n == 1)
}

/// Replace the recorded observables of `job_id` (NaN stored as NULL).
pub(in crate::campaign) fn record_observables(
    tx: &Connection,
    job_id: &str,
    observables: &[(String, f64)],
) -> rusqlite::Result<()> {
    tx.execute("DELETE FROM job_observables WHERE job_id = ?1", [job_id])?;
    for (name, v) in observables {
        tx.execute(
            "INSERT INTO job_observables (job_id, name, value) VALUES (?1, ?2, ?3)",
            params![job_id, name, v.is_finite().then_some(*v)],
        )?;
    }
    Ok(())
}

/// Insert job `j` (and its stages) unless a job of its id exists. Its `[[variant]]` label is
/// not stored with it: that is the planning campaign's (campaign_jobs.variant).
pub(in crate::campaign) fn insert_planned_job(
    tx: &Connection,
    j: &PlannedJob,
    every: i64,
    keep: i64,
    t: f64,
) -> rusqlite::Result<()> {
    let mut params = j.params.clone();
    params.variant.clear();
    let json = serde_json::to_string(&params).expect("JobParams serialises");
    let n = tx.execute(
        "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6) ON CONFLICT (id) DO NOTHING",
        params![j.identity.id, j.identity.canonical, json, every, keep, t],
    )?;
    if n == 1 {
        for (ord, s) in j.params.stages.iter().enumerate() {
            tx.execute(
                "INSERT INTO job_stages (job_id, ord, stage) VALUES (?1, ?2, ?3)",
                params![j.identity.id, ord as i64, s.name()],
            )?;
        }
    }
    Ok(())
}

fn insert_job(
    tx: &Connection,
    j: &PlannedJob,
    class: PlanClass,
    spec: &CampaignSpec,
    t: f64,
) -> rusqlite::Result<()> {
    match class {
        PlanClass::New => {
            insert_planned_job(
                tx,
                j,
                spec.checkpoint_every as i64,
                spec.checkpoint_keep as i64,
                t,
            )?;
        }
        PlanClass::Unchanged | PlanClass::Failed => {
            // Checkpoint policy may change between plans; it does not change results.
            tx.execute(
                "UPDATE jobs SET ckpt_every = ?2, ckpt_keep = ?3 WHERE id = ?1",
                params![
                    j.identity.id,
                    spec.checkpoint_every as i64,
                    spec.checkpoint_keep
                ],
            )?;
        }
        PlanClass::Finished => {}
    }
    Ok(())
}
