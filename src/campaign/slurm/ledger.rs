//! The ledger's side of Slurm: what a task's manifest and Slurm's view of a task mean for
//! the job ([`Store::slurm_merge_manifest`], [`Store::slurm_observe`]). The statements, the
//! rows ([`TaskRow`], [`SlurmTaskStatus`]) and the other Slurm reads and writes (reserving
//! jobs for a submission, sbatch's answer) are [`crate::campaign::store`]'s; each of these
//! is one short `BEGIN IMMEDIATE` transaction of the store's. Only the submitting host
//! calls these (see [`super`]).

use super::manifest::{Manifest, TaskState};
use super::queue::{TaskView, is_active, is_failure};
use crate::campaign::store::{
    JobState, StageReached, Stages, Store, StoreError, TaskJob, WriteTx, close_task, job_state,
    now, record_observables, record_task_manifest, record_task_view, set_job_from_task,
    set_stage_reached, set_stages, task_manifest_seq, task_outcome, upsert_checkpoint,
};
pub use crate::campaign::store::{Reservation, Reserved, SlurmTaskStatus, TaskRow};

impl Store {
    /// Merge a task's manifest (if it is newer than the last merged write of that task):
    /// its checkpoints, its stage progress, and the job's state (running, done, failed, or
    /// pending again when interrupted). A job already done is left done. Returns whether
    /// anything was merged.
    pub fn slurm_merge_manifest(&mut self, t: &TaskRow, m: &Manifest) -> Result<bool, StoreError> {
        if m.job_id != t.job_id
            || m.submission != t.submission
            || m.index != t.index
            || m.seq <= t.manifest_seq
        {
            return Ok(false);
        }
        // A task that ran another executor than the one recorded at submission (the
        // environment changed under it): its results are not taken, the job fails.
        let recorded = self.executor_of(&t.job_id)?;
        let refused;
        let m = match (&m.executor, &recorded) {
            (Some(ran), Some(rec)) if ran != rec => {
                refused = Manifest {
                    state: TaskState::Failed,
                    error: Some(format!(
                        "the task ran the `{ran}` executor, but the job was submitted for `{rec}`; its results were not taken (check TURFSIM_EXECUTOR where the tasks run)"
                    )),
                    checkpoints: Vec::new(),
                    final_content_hash: None,
                    ..m.clone()
                };
                &refused
            }
            _ => m,
        };
        let now_t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let seq = task_manifest_seq(tx, t).map_err(e)?;
        if m.seq as i64 <= seq {
            return Ok(false);
        }
        for c in &m.checkpoints {
            upsert_checkpoint(tx, &t.job_id, &c.row, &c.status, c.note.as_deref(), now_t)
                .map_err(e)?;
        }
        let state = job_state(tx, &t.job_id).map_err(e)?;
        // A closed task's late news of running changes nothing: Slurm no longer runs it.
        if state != JobState::Done && (t.open || m.state != TaskState::Running) {
            merge_task_state(&w, t, m, now_t)?;
        }
        record_task_manifest(
            tx,
            t,
            m.seq,
            m.state.name(),
            m.slurm.job_id.as_deref(),
            m.interrupted_by.as_deref(),
        )
        .map_err(e)?;
        w.commit()?;
        Ok(true)
    }

    /// Record Slurm's view of an open task (`None`: no tool knows it). When Slurm no longer
    /// runs it (ended, or unknown to every tool) the task is closed; a job it left
    /// unfinished becomes pending again (resumable from its checkpoints), or failed when
    /// Slurm says the program failed (FAILED, OUT_OF_MEMORY, BOOT_FAIL) without a final
    /// manifest. Returns a line saying what was concluded, if anything.
    pub fn slurm_observe(
        &mut self,
        t: &TaskRow,
        view: Option<&TaskView>,
    ) -> Result<Option<String>, StoreError> {
        let now_t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let state = view.map_or("gone", |v| v.state.as_str());
        record_task_view(tx, t, state, view, now_t).map_err(e)?;
        let mut said = None;
        if t.open && !is_active(state) {
            let (manifest_state, job_state) = task_outcome(tx, t).map_err(e)?;
            let exit = view
                .and_then(|v| v.exit_code.clone())
                .map_or(String::new(), |x| format!(" (exit {x})"));
            let how = if state == "gone" {
                "is no longer known to Slurm".to_string()
            } else {
                format!("ended {state}{exit}")
            };
            let note = if matches!(job_state, JobState::Done | JobState::Failed) {
                // The manifest said how it ended; nothing to add unless Slurm disagrees.
                if job_state == JobState::Done && state == "COMPLETED" {
                    String::new()
                } else {
                    format!("task {} {how}", t.slurm_name())
                }
            } else if is_failure(state) && manifest_state.as_deref() != Some("interrupted") {
                let msg = format!(
                    "Slurm task {} {how} before finishing the job; see {}",
                    t.slurm_name(),
                    t.log()
                );
                let lost = TaskJob::Lost {
                    error: &msg,
                    t: now_t,
                };
                set_job_from_task(tx, &t.job_id, lost).map_err(e)?;
                set_stages(tx, &t.job_id, Stages::RunningFailed).map_err(e)?;
                msg
            } else {
                set_job_from_task(tx, &t.job_id, TaskJob::Released).map_err(e)?;
                set_stages(tx, &t.job_id, Stages::RunningPending).map_err(e)?;
                format!(
                    "task {} {how} with the job unfinished ({}); pending again: `campaign submit` resumes it from its checkpoint",
                    t.slurm_name(),
                    manifest_state.as_deref().unwrap_or("no manifest")
                )
            };
            close_task(tx, t, &note, now_t).map_err(e)?;
            said = (!note.is_empty()).then_some(note);
        }
        w.commit()?;
        Ok(said)
    }
}

/// The ledger's side of a merged manifest `m` of task `t` (checkpoints aside), inside the
/// merge's transaction `w`: the stage it reached (earlier stages done), and the job's state
/// with its worker, observables and final hash or error.
fn merge_task_state(
    w: &WriteTx<'_>,
    t: &TaskRow,
    m: &Manifest,
    now_t: f64,
) -> Result<(), StoreError> {
    let (tx, e) = (&w.tx, w.e());
    let worker = format!(
        "slurm {}_{} on {}",
        m.slurm
            .array_job_id
            .as_deref()
            .or(t.array_job_id.as_deref())
            .unwrap_or("?"),
        t.index,
        m.host
    );
    if let Some(p) = &m.stage {
        let before = Stages::DoneBefore {
            ord: p.ord,
            t: now_t,
        };
        set_stages(tx, &t.job_id, before).map_err(e)?;
        let state = match (m.state, p.done) {
            (TaskState::Done, _) | (_, true) => JobState::Done,
            (TaskState::Running, false) => JobState::Running,
            (TaskState::Failed, false) => JobState::Failed,
            (TaskState::Interrupted, false) => JobState::Pending,
        };
        let reached = StageReached {
            ord: p.ord,
            state,
            step: p.step,
            steps_total: p.steps_total,
            rate: p.rate,
        };
        set_stage_reached(tx, &t.job_id, &reached, now_t).map_err(e)?;
    }
    let worker = worker.as_str();
    let to = match m.state {
        TaskState::Running => TaskJob::Running {
            worker,
            at: m.updated_at,
        },
        TaskState::Done => {
            set_stages(tx, &t.job_id, Stages::AllDone { t: now_t }).map_err(e)?;
            let obs: Vec<(String, f64)> = m
                .observables
                .iter()
                .map(|(n, v)| (n.clone(), v.unwrap_or(f64::NAN)))
                .collect();
            record_observables(tx, &t.job_id, &obs).map_err(e)?;
            TaskJob::Done {
                worker,
                final_content_hash: m.final_content_hash.as_deref(),
                at: m.updated_at,
            }
        }
        TaskState::Failed => TaskJob::Failed {
            worker,
            error: m.error.as_deref().unwrap_or("failed"),
            at: m.updated_at,
        },
        TaskState::Interrupted => TaskJob::Released,
    };
    set_job_from_task(tx, &t.job_id, to).map_err(e)
}
