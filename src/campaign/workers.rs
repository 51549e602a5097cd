//! The worker pool of `campaign run`: workers claim jobs from the ledger, restore the newest
//! good checkpoint, run the job's stages through a [`StageExecutor`] and checkpoint as they
//! go; also resume, redo and orphan clean-up.
//!
//! Checkpoints are taken when the stage step reaches a multiple of the job's interval and at
//! every stage end, so an interrupted and resumed job writes the same checkpoints as an
//! uninterrupted one. The pool knows nothing of the physics beyond the trait.
//!
//! Faults are not results. A failure of the physics (the executor's [`StageError`]: a
//! non-finite state, a projection that does not converge, a turf that cannot be generated)
//! is the job's result: recorded as failed, and counted by an adaptive ensemble as a
//! realization without a value. A failure of the machine ([`JobError::Fault`]: a checkpoint
//! that cannot be written for a full disk, an I/O error or a permission, a job folder that
//! cannot be made) is not: the job is retried from its newest good checkpoint after a pause
//! ([`FAULT_TRIES`] tries, the pause doubling from [`FAULT_BACKOFF`]), then left pending
//! with the fault noted, and the run ends with an error that says what to fix
//! ([`RunSummary::faulted`]). A killed process or a lost lease never records anything
//! either: the job is resumed or taken over.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::ckpt::{self, IoError, TmpWriter};
use super::identity::short;
use super::job::JobParams;
use super::pool;
use super::progress::Progress;
use super::store::{CheckpointRow, Claim, JobState, Lease, StageProgress, Store, StoreError};
use crate::sim::{StageKind, StageState};

/// The physics behind a job, seen by the worker pool. Implemented for real by
/// [`super::physics::PhysicsExecutor`] and by a cheap deterministic fake
/// ([`super::fake::FakeExecutor`]) in tests.
pub trait StageExecutor: Send + Sync {
    /// The executor's name, recorded in the ledger with every job it runs (`physics`,
    /// `fake`): one ledger never mixes two executors' results.
    fn name(&self) -> &'static str;
    /// What an `[ensemble]` may target, measured on a job's final state (names from
    /// [`super::spec::OBSERVABLES`]; NaN where undefined). Recorded with the job's result.
    fn observables(&self, _job: &JobParams, _last: &StageState) -> Vec<(String, f64)> {
        Vec::new()
    }
    /// Measurements of one finished stage's end state `end`, recorded with the job's
    /// observables (names outside [`super::spec::OBSERVABLES`]: nothing targets them; NaN
    /// where undefined): the physics executor's equilibrium of the relaxation. Called for
    /// every stage of the job, from its end state, whichever run computed it.
    fn stage_observables(&self, _job: &JobParams, _end: &StageState) -> Vec<(String, f64)> {
        Vec::new()
    }
    /// Initial state of stage `kind` for `job`, from the previous stage's final state (None
    /// for the first stage).
    fn start(
        &self,
        job: &JobParams,
        kind: StageKind,
        prev: Option<&StageState>,
    ) -> Result<StageState, StageError>;
    /// Advance by at most `max_steps` steps (sets state.done when finished). Deterministic:
    /// the result depends only on (job, state) — never on how the work was split into calls,
    /// nor on `threads`.
    fn advance(
        &self,
        job: &JobParams,
        state: &mut StageState,
        max_steps: u64,
        threads: usize,
    ) -> Result<(), StageError>;
}

/// Why an executor could not start or advance a stage: the job fails with this message
/// (recorded in the ledger), the run goes on.
#[derive(Debug, thiserror::Error)]
pub enum StageError {
    /// The stage needs what an earlier stage makes, and was not given it.
    #[error("stage {stage} needs {what}")]
    MissingInput {
        /// The stage's name.
        stage: &'static str,
        /// What it needs.
        what: &'static str,
    },
    /// The turf generator refused the job's turf.
    // Causes are in the messages, not the `source` (they printed twice under `{:#}`).
    #[error("turf generation failed: {0}")]
    Generate(crate::turf::TurfError),
    /// A step of the simulation failed.
    #[error("{stage} stage: {cause}")]
    Step {
        /// The stage's name.
        stage: &'static str,
        /// What failed.
        cause: crate::sim::SimError,
    },
    /// The job compresses nothing, yet the compress stage was asked for.
    #[error("job has no compression settings")]
    NoCompression,
    /// A failure injected by the test executor ([`super::fake::FakeExecutor`]).
    #[error("injected failure ({0})")]
    Injected(&'static str),
}

/// Engine failures that stop a worker (job-level failures are recorded in the ledger instead).
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// Ledger failure.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// File-system failure outside a job's checkpoints.
    // The cause is in the message, not the `source` (it printed twice under `{:#}`).
    #[error("{path}: {cause}")]
    Fs {
        /// Path concerned.
        path: PathBuf,
        /// Cause.
        cause: std::io::Error,
    },
    /// A worker thread panicked.
    #[error("worker {0} panicked")]
    Panic(usize),
}

/// Tries of a job that a fault of the machine stops, in one run ([`JobError::Fault`]).
pub const FAULT_TRIES: u32 = 3;

/// Pause before the first retry after a fault; doubled before each further one. A test
/// may shorten it with `TURFSIM_FAULT_BACKOFF_MS`.
pub const FAULT_BACKOFF: Duration = Duration::from_millis(500);

fn fault_backoff(tries: u32) -> Duration {
    let base = std::env::var("TURFSIM_FAULT_BACKOFF_MS")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .map_or(FAULT_BACKOFF, Duration::from_millis);
    base * 2u32.saturating_pow(tries.saturating_sub(1)).min(64)
}

/// How to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads in this process (each runs one job at a time).
    pub workers: usize,
    /// Threads each worker hands to the executor.
    pub threads: usize,
    /// Lease length; heartbeats renew it every quarter.
    pub lease: Duration,
    /// Draw progress bars (false: plain lines).
    pub bars: bool,
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunSummary {
    /// Jobs this process finished.
    pub done: usize,
    /// Jobs this process marked failed.
    pub failed: usize,
    /// Jobs this process gave up because their lease was lost.
    pub lease_lost: usize,
    /// Jobs a fault of the machine stopped [`FAULT_TRIES`] times (job id, the last fault):
    /// left pending, not failed; the run did not take them again.
    pub faulted: Vec<(String, String)>,
}

pub use crate::io::host::host;

/// Run every runnable job of the ledger until none is left (jobs held by other live workers
/// are waited for, and taken over if their lease expires).
pub fn run(
    ledger: &Path,
    exec: Arc<dyn StageExecutor>,
    opts: &RunOptions,
) -> Result<RunSummary, EngineError> {
    let mut store = Store::open_existing(ledger)?;
    store.check_executor(exec.name())?;
    // Jobs of a run of this host that was killed hold leases until they expire: release
    // them now, so that this run resumes them first (in planning order).
    for id in store.expire_dead_local_leases(&host(), &crate::io::host::pid_alive)? {
        eprintln!(
            "job {}: its worker on this host is gone; resuming it",
            short(&id)
        );
    }
    // Settle first: a run killed between a job's end and its point's growth resumes here.
    store.settle_ensembles()?;
    let st = store.status()?;
    let total: u64 = JobState::ALL.iter().map(|s| st.count(*s)).sum();
    let done0 = st.count(JobState::Done);
    drop(store);
    let progress = Arc::new(Progress::new(opts.bars, total, done0, opts.workers.max(1)));
    // Jobs a fault stopped for good in this run: no worker of it claims them again.
    let faulted = Mutex::new(Vec::<(String, String)>::new());
    let host = host();
    let pid = std::process::id();
    let results = pool::scoped(opts.workers.max(1), |w| {
        let name = format!("{host}:{pid}:{w}");
        worker(ledger, &*exec, opts, &name, w, &progress, &faulted)
    });
    progress.finish();
    let mut sum = RunSummary::default();
    for r in results {
        let r = r.map_err(|p| EngineError::Panic(p.index))??;
        sum.done += r.done;
        sum.failed += r.failed;
        sum.lease_lost += r.lease_lost;
    }
    sum.faulted = faulted.into_inner().unwrap_or_else(|p| p.into_inner());
    Ok(sum)
}

enum Outcome {
    Done,
    Failed,
    LeaseLost,
    /// Stopped by a fault of the machine [`FAULT_TRIES`] times; left pending.
    Faulted(String),
}

fn worker(
    ledger: &Path,
    exec: &dyn StageExecutor,
    opts: &RunOptions,
    name: &str,
    index: usize,
    progress: &Progress,
    faulted: &Mutex<Vec<(String, String)>>,
) -> Result<RunSummary, EngineError> {
    let mut store = Store::open_existing(ledger)?;
    let files = store.file_identity();
    let mut sum = RunSummary::default();
    let poll = (opts.lease / 4).clamp(Duration::from_millis(100), Duration::from_secs(2));
    loop {
        if !store.files_unchanged(&files) {
            return Err(StoreError::FilesReplaced(ledger.to_path_buf()).into());
        }
        let skip: Vec<String> = faulted
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .iter()
            .map(|(id, _)| id.clone())
            .collect();
        match store.claim_except(name, opts.lease, exec.name(), &skip)? {
            Some(claim) => {
                let id = claim.lease.job_id.clone();
                match run_job(&mut store, ledger, exec, opts, claim, index, progress)? {
                    Outcome::Done => sum.done += 1,
                    Outcome::Failed => sum.failed += 1,
                    Outcome::LeaseLost => sum.lease_lost += 1,
                    Outcome::Faulted(msg) => faulted
                        .lock()
                        .unwrap_or_else(|p| p.into_inner())
                        .push((id, msg)),
                }
            }
            None => {
                if store.live_leases()? == 0 {
                    break;
                }
                progress.idle(index);
                std::thread::sleep(poll);
            }
        }
    }
    Ok(sum)
}

/// Shared between a job's worker and its heartbeat thread.
struct Beat {
    progress: Mutex<Option<StageProgress>>,
    lost: AtomicBool,
    stop: AtomicBool,
}

/// Delete the temporary files in `dir` that an interrupted checkpoint (or manifest) write
/// left, when their writer is certainly gone ([`TmpWriter::orphaned`]). A temporary file of
/// a live process (a run paused past its lease, whose job this one takes over) is kept:
/// that process renames it or removes it itself, and then finds its lease lost.
pub fn remove_orphans(dir: &Path, job: &str) -> Result<(), EngineError> {
    let rd = std::fs::read_dir(dir).map_err(|source| EngineError::Fs {
        path: dir.to_path_buf(),
        cause: source,
    })?;
    for entry in rd.flatten() {
        let name = entry.file_name();
        let Some(writer) = TmpWriter::of(&name.to_string_lossy()) else {
            continue;
        };
        let p = entry.path();
        let age = entry
            .metadata()
            .ok()
            .and_then(|m| m.modified().ok())
            .and_then(|t| t.elapsed().ok());
        if !writer.orphaned(age) {
            eprintln!(
                "note: job {}: kept temporary file {}: its writer (pid {} on {}) may still be alive",
                short(job),
                p.display(),
                writer.pid,
                writer.host.as_deref().unwrap_or("this host")
            );
            continue;
        }
        match std::fs::remove_file(&p) {
            Ok(()) => eprintln!(
                "note: job {}: removed orphaned temporary file {} (an interrupted checkpoint write)",
                short(job),
                p.display()
            ),
            Err(e) => eprintln!(
                "warning: job {}: cannot remove orphaned {}: {e}",
                short(job),
                p.display()
            ),
        }
    }
    Ok(())
}

/// What is wrong with checkpoint `row`'s file under `root` (missing, unreadable, bytes
/// other than the ledger's blake3), or None when its bytes are the ones written.
pub fn file_damage(root: &Path, row: &CheckpointRow) -> Option<String> {
    match ckpt::file_blake3(&root.join(&row.path)) {
        Err(IoError::Fs { cause, .. }) if cause.kind() == std::io::ErrorKind::NotFound => {
            Some("file is missing".to_string())
        }
        Err(e) => Some(format!("cannot read it: {e}")),
        Ok(h) if h != row.blake3 => Some(format!(
            "blake3 mismatch: ledger has {}, file has {} (truncated or altered)",
            short(&row.blake3),
            short(&h)
        )),
        Ok(_) => None,
    }
}

/// What [`redo`] did with one job.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Redo {
    /// Job id.
    pub job_id: String,
    /// Damaged checkpoints found: (file relative to the campaign folder, what is wrong).
    pub damaged: Vec<(String, String)>,
    /// Where the next run resumes it: (stage, step) of the newest good checkpoint, None
    /// for the start.
    pub resumes_from: Option<(StageKind, u64)>,
    /// False when a live worker or an open Slurm task holds the job (nothing was changed).
    pub queued: bool,
}

/// Verify the checkpoint files of `jobs` (None: of every done job, and queue only those
/// with a damaged file), mark damaged ones bad and set the jobs back to pending, so the
/// next `campaign run` redoes each from its newest good checkpoint (and checks that it
/// ends at the recorded final hash). Named jobs are queued even when every file is good:
/// they then finish at once from their last stage end.
pub fn redo(store: &mut Store, jobs: Option<&[String]>) -> Result<Vec<Redo>, EngineError> {
    let root = store.root();
    let candidates: Vec<String> = match jobs {
        Some(ids) => ids.to_vec(),
        None => store
            .job_summaries()?
            .into_iter()
            .filter(|j| j.state == JobState::Done)
            .map(|j| j.id)
            .collect(),
    };
    let mut out = Vec::new();
    for id in candidates {
        // Newest first; every stage end must be intact for the report, so the job resumes
        // from before its oldest damaged checkpoint, and the (good) ones after it are
        // superseded: the redo writes them again, bit for bit, and they are ok again.
        let rows = store.checkpoints(&id)?;
        let damage: Vec<Option<String>> = rows.iter().map(|r| file_damage(&root, r)).collect();
        let oldest_bad = damage.iter().rposition(Option::is_some);
        if jobs.is_none() && oldest_bad.is_none() {
            continue;
        }
        let cut = oldest_bad.map_or(0, |k| k + 1);
        let mut bad = Vec::new();
        let mut damaged = Vec::new();
        for (row, why) in rows[..cut].iter().zip(&damage) {
            match why {
                Some(why) => {
                    bad.push((row.id, why.clone()));
                    damaged.push((row.path.clone(), why.clone()));
                }
                None => bad.push((
                    row.id,
                    "superseded: the job is redone from before a damaged checkpoint".to_string(),
                )),
            }
        }
        let resume = rows.get(cut);
        let from_ord = match (oldest_bad, resume) {
            (Some(k), _) => rows[k].ord,
            (None, Some(r)) => r.ord,
            (None, None) => 0,
        };
        let queued = store.redo_job(&id, &bad, from_ord)?;
        out.push(Redo {
            job_id: id,
            damaged,
            resumes_from: resume.map(|r| (r.stage, r.step)),
            queued,
        });
    }
    Ok(out)
}

/// Newest checkpoint of `rows` (newest first) that verifies, falling back (and saying so)
/// past bad or missing ones; `mark_bad` records each one given up.
pub fn restore(
    root: &Path,
    job: &str,
    rows: Vec<CheckpointRow>,
    mark_bad: &mut dyn FnMut(&CheckpointRow, &str) -> Result<(), EngineError>,
) -> Result<Option<(u32, StageState)>, EngineError> {
    let had = !rows.is_empty();
    for row in rows {
        let p = root.join(&row.path);
        let why = match file_damage(root, &row) {
            Some(why) => why,
            None => match ckpt::read_state(&p) {
                Ok(s) if s.kind == row.stage && s.stage_step == row.step => {
                    return Ok(Some((row.ord, s)));
                }
                Ok(s) => format!(
                    "holds {} step {}, ledger says {} step {}",
                    s.kind.name(),
                    s.stage_step,
                    row.stage.name(),
                    row.step
                ),
                Err(e) => e.to_string(),
            },
        };
        eprintln!(
            "warning: job {}: checkpoint {} ({} step {}) is unusable: {why}; falling back to the previous checkpoint",
            short(job),
            p.display(),
            row.stage.name(),
            row.step
        );
        mark_bad(&row, &why)?;
    }
    if had {
        eprintln!(
            "warning: job {}: no usable checkpoint left; restarting the job from its first stage",
            short(job)
        );
    }
    Ok(None)
}

/// A job made ready to run ([`prepare_job`]).
#[derive(Debug)]
pub struct Prepared {
    /// The job's folder, relative to the campaign folder.
    pub rel_dir: PathBuf,
    /// The stage (position) and state to resume from; None: from the start.
    pub resumed: Option<(u32, StageState)>,
    /// The end states of the stages finished before the resumed one (for their
    /// [`StageExecutor::stage_observables`]), in stage order; a stage whose end checkpoint
    /// cannot be read is left out, with a warning.
    pub earlier_ends: Vec<StageState>,
}

impl Prepared {
    /// The progress line of job `id` resumed from its checkpoint (`job <id>: resuming from
    /// <stage> step <n>`), the same from `campaign run` and a Slurm array task; None for a
    /// job that starts from the beginning.
    pub fn resuming_line(&self, id: &str) -> Option<String> {
        self.resumed.as_ref().map(|(_, s)| {
            format!(
                "job {}: resuming from {} step {}",
                short(id),
                s.kind.name(),
                s.stage_step
            )
        })
    }
}

/// Make a job's folder `jobs/<id>/` under `root`, clear orphaned temporary files, and
/// restore its newest good checkpoint of `rows` (newest first), with the end states of the
/// stages before it.
pub fn prepare_job(
    root: &Path,
    id: &str,
    rows: Vec<CheckpointRow>,
    mark_bad: &mut dyn FnMut(&CheckpointRow, &str) -> Result<(), EngineError>,
) -> Result<Prepared, EngineError> {
    let rel_dir = PathBuf::from("jobs").join(id);
    let dir = root.join(&rel_dir);
    std::fs::create_dir_all(&dir).map_err(|source| EngineError::Fs {
        path: dir.clone(),
        cause: source,
    })?;
    remove_orphans(&dir, id)?;
    let ends: Vec<CheckpointRow> = rows.iter().filter(|r| r.stage_done).cloned().collect();
    let resumed = restore(root, id, rows, mark_bad)?;
    let before = resumed.as_ref().map_or(0, |(ord, _)| *ord);
    let mut earlier_ends: Vec<StageState> = Vec::new();
    for ord in 0..before {
        // The newest end of the stage (rows are newest first).
        let Some(row) = ends.iter().find(|r| r.ord == ord) else {
            continue;
        };
        let p = root.join(&row.path);
        let read = match file_damage(root, row) {
            Some(why) => Err(why),
            None => ckpt::read_state(&p).map_err(|e| e.to_string()),
        };
        match read {
            Ok(s) if s.kind == row.stage && s.done => earlier_ends.push(s),
            Ok(_) => eprintln!(
                "warning: job {}: {} is not the end of its {} stage; that stage's measurements are not recorded",
                short(id),
                p.display(),
                row.stage.name()
            ),
            Err(why) => eprintln!(
                "warning: job {}: the end of its {} stage ({}) is unreadable ({why}); that stage's measurements are not recorded",
                short(id),
                row.stage.name(),
                p.display()
            ),
        }
    }
    Ok(Prepared {
        rel_dir,
        resumed,
        earlier_ends,
    })
}

/// Where a running job reports what it does: the ledger (`campaign run`, `LedgerSink`)
/// or a manifest file in the job's folder (a Slurm array task, see
/// [`super::slurm::task`]). The stages themselves run in [`run_stages`], the same for both.
pub trait JobSink {
    /// Stage `ord` starts, or resumes, in state `st`.
    fn stage_started(&mut self, ord: u32, st: &StageState) -> Result<(), JobError>;
    /// A checkpoint file is complete under its final name: record it. Returns the files
    /// (relative to the campaign folder) of older checkpoints to delete.
    fn checkpoint(
        &mut self,
        row: &CheckpointRow,
        steps_total: u64,
        rate: Option<f64>,
    ) -> Result<Vec<String>, JobError>;
    /// Progress after an advance call (stage position, stage step, steps per second).
    fn progress(&mut self, ord: u32, step: u64, rate: f64);
    /// Asked right after every advance call, before its checkpoint is written: an error
    /// stops the job ([`JobError::LeaseLost`]).
    fn check(&mut self) -> Result<(), JobError> {
        Ok(())
    }
    /// Asked after every advance call once its checkpoint is written (every call ends at a
    /// checkpoint: an interval multiple or a stage end): `Some(why)` stops the job there
    /// as [`JobError::Interrupted`], resumable from that checkpoint.
    fn stop_requested(&mut self) -> Option<String> {
        None
    }
}

/// What [`run_stages`] needs to know of the job.
#[derive(Debug, Clone, Copy)]
pub struct JobRun<'a> {
    /// Job id.
    pub id: &'a str,
    /// Parameters.
    pub params: &'a JobParams,
    /// Checkpoint interval, steps.
    pub ckpt_every: u64,
    /// Campaign folder (the ledger's folder); checkpoint paths are relative to it.
    pub root: &'a Path,
    /// The job's folder, relative to `root`.
    pub rel_dir: &'a Path,
    /// Threads handed to the executor.
    pub threads: usize,
}

struct LedgerSink<'a> {
    store: &'a mut Store,
    lease: &'a Lease,
    extend: Duration,
    keep: u32,
    beat: &'a Beat,
}

impl JobSink for LedgerSink<'_> {
    fn stage_started(&mut self, ord: u32, st: &StageState) -> Result<(), JobError> {
        self.store.stage_started(
            self.lease,
            self.extend,
            ord,
            st.stage_step,
            st.stage_steps_total,
        )?;
        Ok(())
    }

    fn checkpoint(
        &mut self,
        row: &CheckpointRow,
        steps_total: u64,
        rate: Option<f64>,
    ) -> Result<Vec<String>, JobError> {
        Ok(self.store.record_checkpoint(
            self.lease,
            self.extend,
            row,
            steps_total,
            rate,
            self.keep,
        )?)
    }

    fn progress(&mut self, ord: u32, step: u64, rate: f64) {
        *self.beat.progress.lock().unwrap_or_else(|p| p.into_inner()) =
            Some(StageProgress { ord, step, rate });
    }

    fn check(&mut self) -> Result<(), JobError> {
        if self.beat.lost.load(Ordering::SeqCst) {
            return Err(JobError::LeaseLost);
        }
        Ok(())
    }
}

fn run_job(
    store: &mut Store,
    ledger: &Path,
    exec: &dyn StageExecutor,
    opts: &RunOptions,
    claim: Claim,
    index: usize,
    progress: &Progress,
) -> Result<Outcome, EngineError> {
    let lease = claim.lease.clone();
    let id = lease.job_id.clone();
    if let Some(w) = &claim.reclaimed_from {
        eprintln!(
            "note: job {}: lease of worker {w} expired; taking the job over",
            short(&id)
        );
    }
    let mut tries = 0;
    loop {
        tries += 1;
        let result = attempt_job(store, ledger, exec, opts, &claim, index, progress)?;
        match result {
            Err(JobError::Fault(msg)) if tries < FAULT_TRIES => {
                let pause = fault_backoff(tries);
                eprintln!(
                    "warning: job {}: {msg}: a fault of the machine, not a result of the job; \
                     retrying from its newest good checkpoint in {:.1} s (try {} of {FAULT_TRIES})",
                    short(&id),
                    pause.as_secs_f64(),
                    tries + 1
                );
                std::thread::sleep(pause);
                match store.heartbeat(&lease, opts.lease, None) {
                    Ok(()) => {}
                    Err(StoreError::LeaseLost(_)) => return Ok(lease_lost(&id, index, progress)),
                    Err(e) => return Err(e.into()),
                }
            }
            Err(JobError::Fault(msg)) => {
                progress.job_finished(index, &id, false);
                return match store.job_faulted(&lease, &msg) {
                    Ok(()) => {
                        eprintln!(
                            "error: job {}: {msg}: a fault of the machine, {FAULT_TRIES} tries; \
                             the job is not failed: it stays pending, to be resumed once the \
                             cause is fixed",
                            short(&id)
                        );
                        Ok(Outcome::Faulted(msg))
                    }
                    Err(StoreError::LeaseLost(_)) => Ok(lease_lost(&id, index, progress)),
                    Err(e) => Err(e.into()),
                };
            }
            other => return finish_job(store, &lease, other, index, progress),
        }
    }
}

fn lease_lost(id: &str, index: usize, progress: &Progress) -> Outcome {
    eprintln!(
        "warning: job {}: lease lost (another worker took it over); giving it up",
        short(id)
    );
    progress.job_finished(index, id, false);
    Outcome::LeaseLost
}

/// One try of a claimed job: restore its newest good checkpoint and run its stages. A job
/// folder that cannot be made or read is a fault of the machine ([`JobError::Fault`]).
fn attempt_job(
    store: &mut Store,
    ledger: &Path,
    exec: &dyn StageExecutor,
    opts: &RunOptions,
    claim: &Claim,
    index: usize,
    progress: &Progress,
) -> Result<Result<JobEnd, JobError>, EngineError> {
    let lease = &claim.lease;
    let id = lease.job_id.clone();
    let root = store.root();
    let rows = store.checkpoints(&id)?;
    let prepared = prepare_job(&root, &id, rows, &mut |row, why| {
        Ok(store.mark_checkpoint_bad(row.id, why)?)
    });
    let prepared = match prepared {
        Ok(p) => p,
        // The job's own folder is unusable (a regular file in its place, no permission):
        // a fault of the machine, not of the job; the run goes on with the others.
        Err(EngineError::Fs { path, cause }) => {
            return Ok(Err(JobError::Fault(format!(
                "cannot use the job folder {}: {cause} (move away whatever is at that path, or make it writable)",
                path.display()
            ))));
        }
        Err(e) => return Err(e),
    };
    let rel_dir = prepared.rel_dir.clone();
    if let Some(line) = prepared.resuming_line(&id) {
        progress.line(index, &line);
    }

    let beat = Beat {
        progress: Mutex::new(None),
        lost: AtomicBool::new(false),
        stop: AtomicBool::new(false),
    };
    let run = JobRun {
        id: &id,
        params: &claim.params,
        ckpt_every: claim.ckpt_every,
        root: &root,
        rel_dir: &rel_dir,
        threads: opts.threads.max(1),
    };
    Ok(std::thread::scope(|s| {
        let hb = s.spawn(|| heartbeat(ledger, lease, opts.lease, &beat));
        let mut sink = LedgerSink {
            store: &mut *store,
            lease,
            extend: opts.lease,
            keep: claim.ckpt_keep,
            beat: &beat,
        };
        // A panic in a stage (a bug) fails this job with its message; the heartbeat is
        // stopped either way, so the run goes on instead of waiting for it forever.
        let r = run_stages(exec, &run, prepared, &mut sink, index, progress);
        beat.stop.store(true, Ordering::SeqCst);
        hb.thread().unpark();
        let _ = hb.join();
        r
    }))
}

/// Record how a try of a job ended (anything but a fault of the machine).
fn finish_job(
    store: &mut Store,
    lease: &Lease,
    result: Result<JobEnd, JobError>,
    index: usize,
    progress: &Progress,
) -> Result<Outcome, EngineError> {
    let id = &lease.job_id;
    match result {
        Ok(end) => {
            let final_hash = end.hash;
            if let Some(before) = store.job_done(lease, &final_hash, &end.observables)? {
                eprintln!(
                    "warning: job {}: redone to final content hash {}, but it ended at {} before: \
                     the result is not reproducible (a defect; please report it with both hashes)",
                    short(id),
                    short(&final_hash),
                    short(&before)
                );
            }
            // An ensemble point may now have all its realizations: it grows or settles (and
            // the count of jobs with it).
            store.settle_ensembles()?;
            progress.set_total(store.planned_jobs()?);
            progress.job_finished(index, id, true);
            Ok(Outcome::Done)
        }
        Err(JobError::LeaseLost)
        | Err(JobError::Engine(EngineError::Store(StoreError::LeaseLost(_)))) => {
            Ok(lease_lost(id, index, progress))
        }
        Err(JobError::Engine(e)) => Err(e),
        // run_job retries faults and leaves the job pending; none reaches here.
        Err(JobError::Fault(msg)) => unreachable!("a fault is not a result: {msg}"),
        Err(JobError::Job(msg)) | Err(JobError::Interrupted(msg)) => {
            progress.job_finished(index, id, false);
            match store.job_failed(lease, &msg) {
                Ok(()) => {
                    eprintln!("error: job {}: {msg}", short(id));
                    Ok(Outcome::Failed)
                }
                // The job is another worker's now (this run was paused past its lease, for
                // example): what went wrong here is not the job's failure.
                Err(StoreError::LeaseLost(_)) => {
                    eprintln!(
                        "warning: job {}: lease lost (another worker took it over); giving it up (what stopped it here: {msg})",
                        short(id)
                    );
                    Ok(Outcome::LeaseLost)
                }
                Err(e) => Err(e.into()),
            }
        }
    }
}

/// The text of a caught panic.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    format!(
        "a stage panicked (a bug in turfsim; please report it): {}",
        pool::panic_text(payload)
    )
}

/// Why [`run_stages`] stopped before the job's end.
#[derive(Debug)]
pub enum JobError {
    /// The job itself failed (an executor error: the physics): recorded, run goes on.
    Job(String),
    /// A fault of the machine (a checkpoint or manifest that cannot be written: full disk,
    /// I/O error, permission): not the job's result; retried, never recorded as failed.
    Fault(String),
    /// The lease went away.
    LeaseLost,
    /// Stopped on request (a signal) right after a checkpoint; resumable from it. The text
    /// says what asked.
    Interrupted(String),
    /// Infrastructure failure: stop.
    Engine(EngineError),
}

impl From<StoreError> for JobError {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::LeaseLost(_) => JobError::LeaseLost,
            e => JobError::Engine(e.into()),
        }
    }
}

fn heartbeat(ledger: &Path, lease: &Lease, extend: Duration, beat: &Beat) {
    let mut store = match Store::open_existing(ledger) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("warning: heartbeat cannot open the ledger: {e}");
            return;
        }
    };
    let every = extend / 4;
    let files = store.file_identity();
    loop {
        let t0 = Instant::now();
        while t0.elapsed() < every {
            if beat.stop.load(Ordering::SeqCst) {
                return;
            }
            std::thread::park_timeout(every.saturating_sub(t0.elapsed()));
        }
        if !store.files_unchanged(&files) {
            eprintln!(
                "warning: job {}: {}",
                short(&lease.job_id),
                StoreError::FilesReplaced(ledger.to_path_buf())
            );
            beat.lost.store(true, Ordering::SeqCst);
            return;
        }
        let p = *beat.progress.lock().unwrap_or_else(|p| p.into_inner());
        match store.heartbeat(lease, extend, p) {
            Ok(()) => {}
            Err(StoreError::LeaseLost(_)) => {
                beat.lost.store(true, Ordering::SeqCst);
                return;
            }
            Err(e) => eprintln!("warning: heartbeat: {e}"),
        }
    }
}

/// Run the job's stages from `prepared`'s resume point (or from the start) to the end, checkpointing every
/// `ckpt_every` stage steps and at every stage end, reporting to `sink`. Returns the
/// content hash and the observables of the final state. The one implementation behind
/// `campaign run` and a Slurm array task: both call the executor with the same step
/// counts, so both give the same bits. A panic in a stage (a bug) becomes that job's
/// failure ([`JobError::Job`] with the panic's message), so the run or task goes on.
pub fn run_stages(
    exec: &dyn StageExecutor,
    run: &JobRun,
    prepared: Prepared,
    sink: &mut dyn JobSink,
    index: usize,
    progress: &Progress,
) -> Result<JobEnd, JobError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        stages(exec, run, prepared, sink, index, progress)
    }))
    .unwrap_or_else(|payload| Err(JobError::Job(panic_message(payload.as_ref()))))
}

fn stages(
    exec: &dyn StageExecutor,
    run: &JobRun,
    prepared: Prepared,
    sink: &mut dyn JobSink,
    index: usize,
    progress: &Progress,
) -> Result<JobEnd, JobError> {
    let job = run.params;
    let every = run.ckpt_every.max(1);
    let n_stages = job.stages.len() as u32;
    // What the stages finished before this run measured of their ends, then each stage
    // this run finishes or resumes finished.
    let mut stage_obs: Vec<(String, f64)> = Vec::new();
    for end in &prepared.earlier_ends {
        stage_obs.extend(exec.stage_observables(job, end));
    }
    let (first, mut current, mut prev) = match prepared.resumed {
        Some((ord, s)) if s.done => (ord + 1, None, Some(s)),
        Some((ord, s)) => (ord, Some(s), None),
        None => (0, None, None),
    };
    if let Some(done) = &prev {
        stage_obs.extend(exec.stage_observables(job, done));
    }
    for ord in first..n_stages {
        let kind = job.stages[ord as usize];
        let mut st = match current.take() {
            Some(s) => s,
            None => exec
                .start(job, kind, prev.as_ref())
                .map_err(|e| JobError::Job(format!("{} start: {e:#}", kind.name())))?,
        };
        if st.kind != kind {
            return Err(JobError::Job(format!(
                "executor started stage {} when {} was asked for",
                st.kind.name(),
                kind.name()
            )));
        }
        sink.stage_started(ord, &st)?;
        progress.stage(
            index,
            run.id,
            kind,
            st.stage_step,
            st.stage_steps_total,
            None,
        );
        let mut rate = None;
        let mut written_at: Option<u64> = None;
        loop {
            if st.done {
                if written_at != Some(st.stage_step) {
                    checkpoint(sink, run, ord, &st, rate)?;
                }
                break;
            }
            let n = every - st.stage_step % every;
            let before = st.stage_step;
            let t0 = Instant::now();
            exec.advance(job, &mut st, n, run.threads.max(1))
                .map_err(|e| {
                    JobError::Job(format!("{} at step {}: {e:#}", kind.name(), st.stage_step))
                })?;
            sink.check()?;
            let did = st.stage_step.saturating_sub(before);
            if did == 0 && !st.done {
                return Err(JobError::Job(format!(
                    "{}: executor made no progress at step {}",
                    kind.name(),
                    st.stage_step
                )));
            }
            let dt = t0.elapsed().as_secs_f64();
            if dt > 0.0 && did > 0 {
                rate = Some(did as f64 / dt);
            }
            sink.progress(ord, st.stage_step, rate.unwrap_or(0.0));
            if st.done || st.stage_step.is_multiple_of(every) {
                checkpoint(sink, run, ord, &st, rate)?;
                written_at = Some(st.stage_step);
            }
            progress.stage(
                index,
                run.id,
                kind,
                st.stage_step,
                st.stage_steps_total,
                rate,
            );
            // Every advance call ends at a checkpoint (an interval multiple or the stage
            // end), so stopping here loses nothing.
            if !(st.done && ord + 1 == n_stages)
                && let Some(why) = sink.stop_requested()
            {
                return Err(JobError::Interrupted(why));
            }
        }
        stage_obs.extend(exec.stage_observables(job, &st));
        prev = Some(st);
    }
    let last = prev.ok_or_else(|| JobError::Job("job has no stages".into()))?;
    stage_obs.extend(exec.observables(job, &last));
    Ok(JobEnd {
        hash: ckpt::state_content_hash(&last),
        observables: stage_obs,
    })
}

/// How a job ended ([`run_stages`]).
#[derive(Debug, Clone, PartialEq)]
pub struct JobEnd {
    /// Content hash of the final state.
    pub hash: String,
    /// [`StageExecutor::observables`] of the final state.
    pub observables: Vec<(String, f64)>,
}

fn checkpoint(
    sink: &mut dyn JobSink,
    run: &JobRun,
    ord: u32,
    st: &StageState,
    rate: Option<f64>,
) -> Result<(), JobError> {
    let rel = run.rel_dir.join(format!(
        "{ord}-{}-{:010}.ckpt",
        st.kind.name(),
        st.stage_step
    ));
    let abs = run.root.join(&rel);
    let blake3 = ckpt::write_state_atomic(&abs, st)
        .map_err(|e| JobError::Fault(format!("checkpoint write failed: {e}")))?;
    let row = CheckpointRow {
        id: 0,
        ord,
        stage: st.kind,
        step: st.stage_step,
        path: rel.to_string_lossy().into_owned(),
        blake3,
        content_hash: ckpt::state_content_hash(st),
        stage_done: st.done,
    };
    let pruned = sink.checkpoint(&row, st.stage_steps_total, rate)?;
    for p in pruned {
        let _ = std::fs::remove_file(run.root.join(p));
    }
    Ok(())
}
