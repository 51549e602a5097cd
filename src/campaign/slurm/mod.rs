//! Campaigns on Slurm: job arrays, not a scheduler of our own (docs/slurm.md).
//!
//! # Design
//!
//! *Who writes what.* One process on the submitting (login) host owns the ledger:
//! `campaign submit --slurm` reserves the runnable jobs for a new submission (one
//! transaction, so a local `campaign run` cannot claim them meanwhile), writes
//! `slurm/<n>/tasks.txt` (line i = the job of array index i), each job's
//! `jobs/<id>/task.json` (parameters, checkpoint policy, the checkpoints the ledger knows)
//! and the sbatch script `slurm/<n>/submit.sbatch`, then calls `sbatch --parsable` and
//! records the array job id. An array task (`campaign task`, [`task`]) reads only those
//! files and writes only into its job's folder: checkpoints and `manifest.json`, each by
//! temporary file + fsync + rename. `campaign collect` (and `status`) merge manifests into
//! the ledger and ask Slurm (`squeue`, `scontrol`, `sacct` where accounting exists,
//! [`queue`]) what became of each task.
//!
//! *File systems.* The campaign folder sits on the cluster's shared file system (NFS,
//! Lustre, GPFS, BeeGFS): what is assumed of it is that a rename within one folder is
//! atomic and that a file a task closed is seen whole by a reader that opens it afterwards
//! (NFS close-to-open consistency; the others are stronger). No file locks, no shared
//! memory, no mmap are needed across hosts. SQLite is not used across hosts: its WAL mode
//! needs every process on one host (shared-memory index), and its locking over NFS is
//! unreliable, so only the submitting host opens the ledger. Because a shared file system
//! may show a rename late to another host, collect keeps reading the latest task's manifest
//! of every unfinished job even after Slurm has let the task go: late news still lands.
//!
//! *Ownership of a job.* A job in an open task (Slurm may still run it, including after a
//! requeue) is never claimed by a local worker nor put into another submission (a unique
//! index on open tasks per job). A task closes once Slurm no longer lists it; a job it left
//! unfinished is pending again and the next `campaign submit` resumes it from its newest
//! checkpoint. A task that finds its `task.json` taken over by a newer submission does
//! nothing.

mod error;
pub mod ledger;
pub mod manifest;
pub mod options;
pub mod queue;
pub mod script;
pub mod task;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use self::error::SlurmError;
use self::ledger::TaskRow;
use self::manifest::{Manifest, TASK_FORMAT, TaskSpec, manifest_path, task_path};
use self::options::SlurmSettings;
use self::queue::SlurmCli;
use self::script::{ScriptInput, sbatch_script};
use self::task::{submission_dir, tasks_path};
use super::Store;
use super::ckpt;
use super::store::JobState;

/// Largest array when Slurm cannot be asked (its default MaxArraySize is 1001).
pub const DEFAULT_MAX_ARRAY_SIZE: u32 = 1001;
/// A submission whose sbatch answer was never recorded (the submitting process died) is
/// given up after this long if no task of it ever wrote a manifest.
pub const STALE_RESERVATION_SECS: f64 = 600.0;

/// One array submitted.
#[derive(Debug, Clone)]
pub struct Submitted {
    /// Submission number (`slurm/<n>/`).
    pub submission: i64,
    /// Slurm's array job id.
    pub array_job_id: String,
    /// Tasks.
    pub n_tasks: usize,
    /// The script.
    pub script: PathBuf,
    /// The folder of the task logs.
    pub logs: PathBuf,
}

/// What a collect did.
#[derive(Debug, Clone, Default)]
pub struct CollectReport {
    /// Manifest writes merged.
    pub merged: usize,
    /// Conclusions (tasks closed and why) and warnings.
    pub notes: Vec<String>,
    /// Why Slurm could not be asked (then no task was closed for being gone).
    pub unavailable: Option<String>,
    /// Tasks Slurm may still run.
    pub open: u64,
}

fn absolute(p: &Path) -> Result<PathBuf, SlurmError> {
    std::fs::canonicalize(p).map_err(|cause| SlurmError::Fs {
        what: "resolving",
        path: p.to_path_buf(),
        cause,
    })
}

fn create_dir(dir: &Path) -> Result<(), SlurmError> {
    std::fs::create_dir_all(dir).map_err(|cause| SlurmError::Fs {
        what: "creating",
        path: dir.to_path_buf(),
        cause,
    })
}

/// The turfsim binary the tasks run: `[slurm] turfsim`, else this one.
pub fn turfsim_binary(settings: &SlurmSettings) -> Result<PathBuf, SlurmError> {
    match &settings.turfsim {
        Some(p) => Ok(PathBuf::from(p)),
        None => absolute(&std::env::current_exe().map_err(SlurmError::CurrentExe)?),
    }
}

fn write_files(
    root: &Path,
    campaign: &str,
    r: &ledger::Reservation,
    settings: &SlurmSettings,
    bin: &Path,
) -> Result<PathBuf, SlurmError> {
    let dir = submission_dir(root, r.submission);
    create_dir(&dir.join("logs"))?;
    let mut list = String::new();
    for j in &r.jobs {
        list.push_str(&j.job_id);
        list.push('\n');
        let spec = TaskSpec {
            format: TASK_FORMAT.into(),
            job_id: j.job_id.clone(),
            submission: r.submission,
            index: j.index,
            ckpt_every: j.ckpt_every,
            ckpt_keep: j.ckpt_keep,
            params: j.params.clone(),
            checkpoints: j.checkpoints.clone(),
        };
        let p = task_path(root, &j.job_id);
        create_dir(p.parent().expect("job folder"))?;
        spec.write(&p)?;
    }
    ckpt::write_bytes_atomic(&tasks_path(root, r.submission), list.as_bytes())?;
    let executor = std::env::var("TURFSIM_EXECUTOR").ok();
    let text = sbatch_script(&ScriptInput {
        campaign,
        submission: r.submission,
        n_tasks: r.jobs.len(),
        root,
        dir: &dir,
        turfsim: bin,
        executor: executor.as_deref().filter(|e| !e.is_empty()),
        settings,
    })
    .map_err(SlurmError::Script)?;
    let script = dir.join("submit.sbatch");
    ckpt::write_bytes_atomic(&script, text.as_bytes())?;
    Ok(script)
}

/// Submit every runnable job of `campaign` as Slurm job arrays (one per MaxArraySize
/// jobs), after a [`collect`], to be run by `executor` (recorded with each job; the tasks
/// run the executor `TURFSIM_EXECUTOR` names, exported into the script). Returns what was
/// submitted (nothing when no job is runnable).
pub fn submit(
    store: &mut Store,
    campaign: &str,
    settings: &SlurmSettings,
    retry_failed: bool,
    cli: &dyn SlurmCli,
    executor: &str,
) -> Result<(CollectReport, Vec<Submitted>), SlurmError> {
    settings.validate().map_err(SlurmError::Settings)?;
    let report = collect(store, cli)?;
    let root = absolute(&store.root())?;
    script::check_directive_path(&root).map_err(SlurmError::Script)?;
    let bin = turfsim_binary(settings)?;
    // Indices 0 to MaxArraySize - 1: at most MaxArraySize tasks in one array.
    let max = cli
        .max_array_size()
        .unwrap_or(DEFAULT_MAX_ARRAY_SIZE)
        .max(1) as usize;
    let options_json = serde_json::to_string(settings).expect("settings serialise");
    let mut out = Vec::new();
    while let Some(r) = store.slurm_reserve(campaign, &options_json, max, retry_failed, executor)? {
        let script = match write_files(&root, campaign, &r, settings, &bin) {
            Ok(s) => s,
            Err(e) => {
                store.slurm_refused(r.submission, &e.to_string())?;
                return Err(SlurmError::Prepare {
                    submission: r.submission,
                    cause: Box::new(e),
                });
            }
        };
        let answer = match cli.sbatch(&script) {
            Ok(a) => a,
            Err(e) => {
                store.slurm_refused(r.submission, &e)?;
                return Err(SlurmError::Refused {
                    submission: r.submission,
                    script,
                    why: e,
                });
            }
        };
        let (id, cluster) = match answer.split_once(';') {
            Some((a, c)) => (a.trim().to_string(), Some(c.trim().to_string())),
            None => (answer.trim().to_string(), None),
        };
        if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
            store.slurm_refused(
                r.submission,
                &format!("unexpected sbatch answer {answer:?}"),
            )?;
            return Err(SlurmError::BadAnswer(answer));
        }
        store.slurm_submitted(r.submission, &id, cluster.as_deref())?;
        out.push(Submitted {
            submission: r.submission,
            array_job_id: id,
            n_tasks: r.jobs.len(),
            logs: submission_dir(&root, r.submission).join("logs"),
            script,
        });
    }
    Ok((report, out))
}

/// The script `submit` would write now, and the jobs it would take (a dry run: nothing is
/// written and Slurm is not asked, so tasks that ended since the last collect still count
/// as running).
pub fn dry_run(
    store: &Store,
    campaign: &str,
    settings: &SlurmSettings,
    retry_failed: bool,
) -> Result<(String, Vec<String>), SlurmError> {
    settings.validate().map_err(SlurmError::Settings)?;
    let ids = store.slurm_runnable(campaign, retry_failed)?;
    let root = absolute(&store.root())?;
    let next = store.slurm_next_submission()?;
    let dir = submission_dir(&root, next);
    let bin = turfsim_binary(settings)?;
    let executor = std::env::var("TURFSIM_EXECUTOR").ok();
    let text = sbatch_script(&ScriptInput {
        campaign,
        submission: next,
        n_tasks: ids.len().max(1),
        root: &root,
        dir: &dir,
        turfsim: &bin,
        executor: executor.as_deref().filter(|e| !e.is_empty()),
        settings,
    })
    .map_err(SlurmError::Script)?;
    Ok((text, ids))
}

fn read_manifest(root: &Path, t: &TaskRow, notes: &mut Vec<String>) -> Option<Manifest> {
    match Manifest::read(&manifest_path(root, &t.job_id)) {
        Ok(m) => m,
        Err(e) => {
            notes.push(format!("warning: task {}: {e}", t.slurm_name()));
            None
        }
    }
}

/// Merge what the tasks wrote and what Slurm says into the ledger (see the module docs).
pub fn collect(store: &mut Store, cli: &dyn SlurmCli) -> Result<CollectReport, SlurmError> {
    let root = store.root();
    let mut rep = CollectReport::default();
    // A submitting process that died between reserving and recording sbatch's answer:
    // its tasks may have said their array id in a manifest; else give them up.
    let stale: BTreeSet<i64> = store
        .slurm_stale_reservations(STALE_RESERVATION_SECS)?
        .into_iter()
        .collect();
    let tasks = store.slurm_tasks_to_visit()?;
    for t in &tasks {
        let Some(m) = read_manifest(&root, t, &mut rep.notes) else {
            continue;
        };
        if t.array_job_id.is_none()
            && m.submission == t.submission
            && let Some(a) = &m.slurm.array_job_id
        {
            store.slurm_submitted(t.submission, a, None)?;
        }
        if store.slurm_merge_manifest(t, &m)? {
            rep.merged += 1;
        }
    }
    let tasks = store.slurm_tasks_to_visit()?;
    let arrays: Vec<String> = tasks
        .iter()
        .filter(|t| t.open)
        .filter_map(|t| t.array_job_id.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    match queue::view(cli, &arrays) {
        Err(e) => {
            if !arrays.is_empty() {
                rep.notes.push(format!(
                    "warning: cannot ask Slurm ({e}); open tasks stay open until it answers"
                ));
                rep.unavailable = Some(e);
            }
        }
        Ok((view, notes)) => {
            rep.notes.extend(
                notes
                    .into_iter()
                    .filter(|n| !n.contains("accounting storage is disabled")),
            );
            for t in tasks.iter().filter(|t| t.open) {
                let v = match &t.array_job_id {
                    Some(a) => view.get(&(a.clone(), t.index)),
                    None if stale.contains(&t.submission) => None,
                    None => continue,
                };
                // A task that ended after its manifest was merged above wrote its last
                // manifest since: read it again before deciding how the task ended (else a
                // finished job is taken for an interrupted one).
                if v.is_none_or(|v| !queue::is_active(&v.state))
                    && let Some(m) = read_manifest(&root, t, &mut Vec::new())
                    && store.slurm_merge_manifest(t, &m)?
                {
                    rep.merged += 1;
                }
                if let Some(line) = store.slurm_observe(t, v)? {
                    rep.notes.push(line);
                }
            }
        }
    }
    rep.open = store.slurm_open_tasks()?;
    // Finished tasks may complete an ensemble point's realizations: it grows (the new
    // jobs go out with the next submit) or settles.
    store.settle_ensembles()?;
    Ok(rep)
}

/// [`collect`] every `poll` until no task is open (or `timeout` passes: Err), printing
/// what changed.
pub fn collect_until_done(
    store: &mut Store,
    cli: &dyn SlurmCli,
    poll: Duration,
    timeout: Option<Duration>,
    say: &mut dyn FnMut(&str),
) -> Result<CollectReport, SlurmError> {
    let t0 = Instant::now();
    let mut last = String::new();
    loop {
        let rep = collect(store, cli)?;
        for n in &rep.notes {
            say(n);
        }
        let st = store.status()?;
        let n = |k| st.count(k);
        let line = format!(
            "jobs: {} pending, {} running, {} done, {} failed; Slurm tasks open: {}",
            n(JobState::Pending),
            n(JobState::Running),
            n(JobState::Done),
            n(JobState::Failed),
            rep.open
        );
        if line != last {
            say(&line);
            last = line;
        }
        if rep.open == 0 {
            return Ok(rep);
        }
        if let Some(limit) = timeout
            && t0.elapsed() >= limit
        {
            return Err(SlurmError::StillOpen {
                open: rep.open,
                secs: limit.as_secs_f64(),
            });
        }
        std::thread::sleep(poll);
    }
}
