//! One Slurm array task: `turfsim campaign task --dir D --submission N --index I`.
//!
//! Reads line I of `slurm/N/tasks.txt` (a job id) and that job's `task.json`, restores the
//! newest good checkpoint (from its previous manifest, else those the ledger knew), runs
//! the remaining stages through [`workers::run_stages`] — the same code as `campaign run` —
//! and reports to `manifest.json` instead of the ledger. It never opens the ledger.
//!
//! Signals: SIGUSR1 (Slurm's warning before the time limit, `--signal=B:USR1@s`), SIGTERM
//! (scancel, preemption, the limit itself) and SIGINT ask the task to stop; it stops right
//! after the next checkpoint (each advance call ends at one: an interval multiple or a
//! stage end), marks the manifest `interrupted` and exits 0. A second SIGTERM or SIGINT
//! exits at once. The next task for the job resumes from that checkpoint, bit for bit.
//!
//! Exit codes: 0 done or interrupted (the manifest says which), 1 the job failed (the
//! manifest has the error) or the task could not start (the log says why).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::error::SlurmError;

use super::manifest::{
    MANIFEST_FORMAT, Manifest, ManifestCheckpoint, SlurmIds, StageProgress, TaskSpec, TaskState,
    manifest_path, newest_first, task_path,
};
use crate::campaign::StageExecutor;
use crate::campaign::identity::{self, short};
use crate::campaign::progress::Progress;
use crate::campaign::store::{CheckpointRow, now};
use crate::campaign::workers::{self, JobError, JobRun, JobSink};
use crate::sim::StageState;

/// How a task ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TaskOutcome {
    /// Every stage done; the final content hash.
    Done(String),
    /// Stopped on a signal after a checkpoint.
    Interrupted(String),
    /// The job failed.
    Failed(String),
    /// Nothing to do: the task's job now belongs to another submission.
    Superseded(String),
}

/// Signals that ask a task to stop, and the flag they set (the signal number).
pub fn install_stop_signals() -> Result<Arc<AtomicUsize>, SlurmError> {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    let flag = Arc::new(AtomicUsize::new(0));
    // A second SIGTERM/SIGINT while the first is pending exits at once.
    let first = Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [SIGTERM, SIGINT] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, first.clone())
            .map_err(SlurmError::Signals)?;
        signal_hook::flag::register(sig, first.clone()).map_err(SlurmError::Signals)?;
    }
    for sig in [SIGUSR1, SIGTERM, SIGINT] {
        signal_hook::flag::register_usize(sig, flag.clone(), sig as usize)
            .map_err(SlurmError::Signals)?;
    }
    Ok(flag)
}

/// Name of a stop signal.
pub fn signal_name(n: usize) -> String {
    use signal_hook::consts::{SIGINT, SIGTERM, SIGUSR1};
    match n as i32 {
        SIGUSR1 => "SIGUSR1".into(),
        SIGTERM => "SIGTERM".into(),
        SIGINT => "SIGINT".into(),
        _ => format!("signal {n}"),
    }
}

/// The job id on line `index` (0-based) of `slurm/<submission>/tasks.txt`.
pub fn job_of(root: &Path, submission: i64, index: u32) -> Result<String, SlurmError> {
    let list = tasks_path(root, submission);
    let text = std::fs::read_to_string(&list).map_err(|cause| SlurmError::Fs {
        what: "reading",
        path: list.clone(),
        cause,
    })?;
    let id = text
        .lines()
        .nth(index as usize)
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .ok_or_else(|| SlurmError::Task {
            path: list.clone(),
            why: format!("no line for task index {index}"),
        })?;
    Ok(id.to_string())
}

/// `slurm/<submission>/tasks.txt`.
pub fn tasks_path(root: &Path, submission: i64) -> PathBuf {
    submission_dir(root, submission).join("tasks.txt")
}

/// `slurm/<submission>` under the campaign folder.
pub fn submission_dir(root: &Path, submission: i64) -> PathBuf {
    root.join("slurm").join(submission.to_string())
}

struct ManifestSink<'a> {
    manifest: Manifest,
    path: PathBuf,
    keep: u32,
    stop: &'a AtomicUsize,
}

impl ManifestSink<'_> {
    fn write(&mut self) -> Result<(), JobError> {
        self.manifest.seq += 1;
        self.manifest.updated_at = now();
        self.manifest
            .write(&self.path)
            .map_err(|e| JobError::Fault(format!("manifest write failed: {e}")))
    }
}

impl JobSink for ManifestSink<'_> {
    fn stage_started(&mut self, ord: u32, st: &StageState) -> Result<(), JobError> {
        self.manifest.stage = Some(StageProgress {
            ord,
            stage: st.kind.name().to_string(),
            step: st.stage_step,
            steps_total: st.stage_steps_total,
            rate: None,
            done: false,
        });
        self.write()
    }

    fn checkpoint(
        &mut self,
        row: &CheckpointRow,
        steps_total: u64,
        rate: Option<f64>,
    ) -> Result<Vec<String>, JobError> {
        let pruned = self.manifest.record_checkpoint(row, self.keep);
        self.manifest.stage = Some(StageProgress {
            ord: row.ord,
            stage: row.stage.name().to_string(),
            step: row.step,
            steps_total,
            rate,
            done: row.stage_done,
        });
        // The manifest names the new checkpoint before older files go.
        self.write()?;
        Ok(pruned)
    }

    fn progress(&mut self, _ord: u32, step: u64, rate: f64) {
        if let Some(p) = &mut self.manifest.stage {
            p.step = step;
            p.rate = Some(rate);
        }
    }

    fn stop_requested(&mut self) -> Option<String> {
        match self.stop.load(Ordering::SeqCst) {
            0 => None,
            n => Some(signal_name(n)),
        }
    }
}

/// Checkpoints to try, newest first: the previous manifest's (it knows what the last task
/// wrote) and the ledger's at submission, merged by (stage, step).
fn candidates(spec: &TaskSpec, previous: Option<&Manifest>) -> Vec<ManifestCheckpoint> {
    let mut all: Vec<ManifestCheckpoint> =
        previous.map(|m| m.checkpoints.clone()).unwrap_or_default();
    for row in &spec.checkpoints {
        if !all
            .iter()
            .any(|c| c.row.ord == row.ord && c.row.step == row.step)
        {
            all.push(ManifestCheckpoint {
                row: row.clone(),
                status: "ok".into(),
                note: None,
            });
        }
    }
    newest_first(&mut all);
    all
}

/// Run task `index` of `submission` in campaign folder `root` (see the module docs).
/// `threads`: handed to the executor. `stop`: set by a stop signal.
pub fn run_task(
    root: &Path,
    submission: i64,
    index: u32,
    threads: usize,
    exec: &dyn StageExecutor,
    stop: &AtomicUsize,
) -> Result<TaskOutcome, SlurmError> {
    let (id, tp, spec) = read_task(root, submission, index)?;
    if spec.submission != submission {
        return Ok(TaskOutcome::Superseded(format!(
            "job {} was handed to submission {} after this task's submission {submission}; this task does nothing",
            short(&id),
            spec.submission
        )));
    }
    check_identity(&tp, &id, &spec)?;
    let (mp, previous, mut manifest) = start_manifest(root, &id, submission, index, &spec, exec);
    if let Some(p) = &previous
        && p.state == TaskState::Done
        && p.final_content_hash.is_some()
        && p.submission == submission
    {
        // A requeued task whose job had finished: say so again, do nothing.
        manifest.state = TaskState::Done;
        manifest.final_content_hash = p.final_content_hash.clone();
        manifest.stage = p.stage.clone();
        manifest.seq += 1;
        manifest.write(&mp)?;
        return Ok(TaskOutcome::Done(
            p.final_content_hash.clone().unwrap_or_default(),
        ));
    }
    let rows: Vec<CheckpointRow> = manifest
        .checkpoints
        .iter()
        .filter(|c| c.status == "ok")
        .map(|c| c.row.clone())
        .collect();
    let mut bad: Vec<(u32, u64, String)> = Vec::new();
    let prepared = workers::prepare_job(root, &id, rows, &mut |row, why| {
        bad.push((row.ord, row.step, why.to_string()));
        Ok(())
    })?;
    for (ord, step, why) in &bad {
        manifest.mark_bad(*ord, *step, why);
    }
    let progress = Progress::new(false, 1, 0, 1);
    let rel_dir = prepared.rel_dir.clone();
    match prepared.resuming_line(&id) {
        Some(line) => progress.line(0, &line),
        None => progress.line(0, &format!("job {}: starting", short(&id))),
    }
    let run = JobRun {
        id: &id,
        params: &spec.params,
        ckpt_every: spec.ckpt_every,
        root,
        rel_dir: &rel_dir,
        threads: threads.max(1),
    };
    let mut sink = ManifestSink {
        manifest,
        path: mp,
        keep: spec.ckpt_keep,
        stop,
    };
    sink.write().map_err(job_error)?;
    let result = workers::run_stages(exec, &run, prepared, &mut sink, 0, &progress);
    let outcome = task_outcome(result, &mut sink, &progress, &id);
    sink.write().map_err(job_error)?;
    Ok(outcome)
}

/// The job of task `index` of `submission` and its task file, checked against tasks.txt.
fn read_task(
    root: &Path,
    submission: i64,
    index: u32,
) -> Result<(String, PathBuf, TaskSpec), SlurmError> {
    let id = job_of(root, submission, index)?;
    let tp = task_path(root, &id);
    let task = |why: String| SlurmError::Task {
        path: tp.clone(),
        why,
    };
    let spec = TaskSpec::read(&tp)?.ok_or_else(|| task("missing".into()))?;
    if spec.job_id != id {
        return Err(task(format!(
            "is for job {}, tasks.txt says {id}",
            spec.job_id
        )));
    }
    Ok((id, tp, spec))
}

/// The task's parameters hash to its job's id: this binary is the one that planned the job.
fn check_identity(tp: &Path, id: &str, spec: &TaskSpec) -> Result<(), SlurmError> {
    let identity = identity::identity(&spec.params);
    if identity.id != id {
        return Err(SlurmError::Task {
            path: tp.to_path_buf(),
            why: format!(
                "the parameters hash to {}, not to the job id {id}: this turfsim ({}) is not the one that planned the job; set [slurm] turfsim to a matching binary",
                short(&identity.id),
                identity::MODEL_VERSION
            ),
        });
    }
    Ok(())
}

/// The manifest path, the previous manifest of the job (if readable) and this task's new
/// manifest, running, with the checkpoints it may resume from.
fn start_manifest(
    root: &Path,
    id: &str,
    submission: i64,
    index: u32,
    spec: &TaskSpec,
    exec: &dyn StageExecutor,
) -> (PathBuf, Option<Manifest>, Manifest) {
    let mp = manifest_path(root, id);
    let previous = match Manifest::read(&mp) {
        Ok(m) => m.filter(|m| m.job_id == id),
        Err(e) => {
            eprintln!("warning: {e}; starting from the checkpoints the ledger knew");
            None
        }
    };
    let manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        job_id: id.to_string(),
        submission,
        index,
        seq: previous
            .as_ref()
            .filter(|m| m.submission == submission && m.index == index)
            .map_or(0, |m| m.seq),
        state: TaskState::Running,
        host: workers::host(),
        pid: std::process::id(),
        slurm: SlurmIds::from_env(),
        started_at: now(),
        updated_at: now(),
        stage: None,
        checkpoints: candidates(spec, previous.as_ref()),
        final_content_hash: None,
        error: None,
        interrupted_by: None,
        executor: Some(exec.name().to_string()),
        observables: Vec::new(),
    };
    (mp, previous, manifest)
}

/// How the stages ended, recorded in the manifest and said on the progress line.
fn task_outcome(
    result: Result<workers::JobEnd, JobError>,
    sink: &mut ManifestSink,
    progress: &Progress,
    id: &str,
) -> TaskOutcome {
    match result {
        Ok(end) => {
            sink.manifest.state = TaskState::Done;
            sink.manifest.final_content_hash = Some(end.hash.clone());
            sink.manifest.observables = end
                .observables
                .iter()
                .map(|(n, v)| (n.clone(), v.is_finite().then_some(*v)))
                .collect();
            progress.job_finished(0, id, true);
            TaskOutcome::Done(end.hash)
        }
        Err(JobError::Interrupted(why)) => {
            sink.manifest.state = TaskState::Interrupted;
            sink.manifest.interrupted_by = Some(why.clone());
            let at = sink.manifest.stage.as_ref().map_or(String::new(), |p| {
                format!(" at {} step {}", p.stage, p.step)
            });
            progress.line(
                0,
                &format!(
                    "job {}: {why}: stopped after the checkpoint{at}; the next task for this job resumes from it",
                    short(id)
                ),
            );
            TaskOutcome::Interrupted(why)
        }
        // A fault of the machine is not the job's result: the job is left resumable from
        // its newest checkpoint, as after an interruption.
        Err(JobError::Fault(msg)) => {
            let why = format!("a fault of the machine ({msg})");
            sink.manifest.state = TaskState::Interrupted;
            sink.manifest.interrupted_by = Some(why.clone());
            eprintln!(
                "error: job {}: {msg}: a fault of the machine, not a result of the job; it stays resumable (fix the cause, then `campaign collect` and `campaign submit`)",
                short(id)
            );
            TaskOutcome::Interrupted(why)
        }
        Err(e) => {
            let msg = job_error(e).to_string();
            sink.manifest.state = TaskState::Failed;
            sink.manifest.error = Some(msg.clone());
            eprintln!("error: job {}: {msg}", short(id));
            TaskOutcome::Failed(msg)
        }
    }
}

fn job_error(e: JobError) -> SlurmError {
    match e {
        JobError::Job(m) | JobError::Interrupted(m) | JobError::Fault(m) => SlurmError::Job(m),
        JobError::LeaseLost => SlurmError::Job("lease lost".into()),
        JobError::Engine(e) => SlurmError::Engine(e),
    }
}
