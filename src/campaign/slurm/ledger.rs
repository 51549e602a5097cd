//! The ledger's side of Slurm (tables `slurm_submissions`, `slurm_tasks`, schema/0002):
//! reserving jobs for a submission, merging task manifests, and recording what Slurm says.
//! Only the submitting host calls these (see [`super`]); every write is one short
//! `BEGIN IMMEDIATE` transaction, as in [`crate::campaign::store`].

use rusqlite::{Connection, OptionalExtension, params};

use super::manifest::{Manifest, TaskState};
use super::queue::{TaskView, is_active, is_failure};
use crate::campaign::job::JobParams;
use crate::campaign::store::{
    CheckpointRow, JobState, Store, StoreError, check_executor, now, record_observables,
    upsert_checkpoint,
};
use crate::sim::StageKind;

/// A job reserved for a submission.
#[derive(Debug, Clone)]
pub struct Reserved {
    /// Array index.
    pub index: u32,
    /// Job id.
    pub job_id: String,
    /// Parameters.
    pub params: JobParams,
    /// Checkpoint interval, steps.
    pub ckpt_every: u64,
    /// Mid-stage checkpoints kept.
    pub ckpt_keep: u32,
    /// Usable checkpoints, newest first.
    pub checkpoints: Vec<CheckpointRow>,
}

/// A submission with its reserved jobs.
#[derive(Debug, Clone)]
pub struct Reservation {
    /// Submission number (`slurm/<n>/`).
    pub submission: i64,
    /// The jobs, in array order.
    pub jobs: Vec<Reserved>,
}

/// A task as the ledger has it.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskRow {
    /// Submission.
    pub submission: i64,
    /// Array index.
    pub index: u32,
    /// Job id.
    pub job_id: String,
    /// The array's job id (None if sbatch never answered).
    pub array_job_id: Option<String>,
    /// Slurm may still run it.
    pub open: bool,
    /// Last manifest write merged.
    pub manifest_seq: u64,
    /// State of that manifest.
    pub manifest_state: Option<String>,
    /// The job's state in the ledger.
    pub job_state: JobState,
}

impl TaskRow {
    /// `<array>_<index>` as Slurm names it (`?_<index>` before sbatch answered).
    pub fn slurm_name(&self) -> String {
        format!(
            "{}_{}",
            self.array_job_id.as_deref().unwrap_or("?"),
            self.index
        )
    }

    /// The task's log, relative to the campaign folder.
    pub fn log(&self) -> String {
        format!(
            "slurm/{}/logs/{}_{}.log",
            self.submission,
            self.array_job_id.as_deref().unwrap_or("?"),
            self.index
        )
    }
}

/// One task for `campaign status`: Slurm's state beside ours.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SlurmTaskStatus {
    /// Submission.
    pub submission: i64,
    /// Array job id.
    pub array_job_id: Option<String>,
    /// Array index.
    pub task: u32,
    /// The task's own Slurm job id.
    pub slurm_job_id: Option<String>,
    /// Job id.
    pub job_id: String,
    /// Slurm may still run it.
    pub open: bool,
    /// The job's state in the ledger.
    pub job_state: JobState,
    /// Running stage (ledger).
    pub stage: Option<String>,
    /// Steps of that stage done (ledger).
    pub step: Option<u64>,
    /// Steps of that stage in all (ledger).
    pub steps_total: Option<u64>,
    /// What the task's manifest said last (running, done, failed, interrupted).
    pub manifest_state: Option<String>,
    /// Seconds since the task last wrote its manifest (while running).
    pub manifest_age_s: Option<f64>,
    /// Slurm's state when last asked.
    pub slurm_state: Option<String>,
    /// Slurm's reason (pending).
    pub reason: Option<String>,
    /// Node.
    pub node: Option<String>,
    /// Run time as Slurm prints it ([D-]HH:MM:SS or MM:SS).
    pub elapsed: Option<String>,
    /// Requeues seen (a count).
    pub restarts: i64,
    /// Exit code as Slurm prints it, `code:signal`.
    pub exit_code: Option<String>,
    /// Which tool answered (squeue, scontrol, sacct, none).
    pub seen_by: Option<String>,
    /// Remarks (why a task was closed).
    pub note: Option<String>,
}

fn checkpoints_in(conn: &Connection, job_id: &str) -> rusqlite::Result<Vec<CheckpointRow>> {
    let mut stmt = conn.prepare(
        "SELECT id, ord, stage, step, path, blake3, content_hash, stage_done FROM checkpoints
         WHERE job_id = ?1 AND status = 'ok' ORDER BY ord DESC, step DESC",
    )?;
    let rows = stmt.query_map([job_id], |r| {
        let stage: String = r.get(2)?;
        Ok(CheckpointRow {
            id: r.get(0)?,
            ord: r.get(1)?,
            stage: StageKind::from_name(&stage).unwrap_or(StageKind::Generate),
            step: r.get::<_, i64>(3)? as u64,
            path: r.get(4)?,
            blake3: r.get(5)?,
            content_hash: r.get(6)?,
            stage_done: r.get(7)?,
        })
    })?;
    rows.collect()
}

const RUNNABLE: &str = "
    SELECT j.id, j.params_json, j.ckpt_every, j.ckpt_keep FROM jobs j
      JOIN campaign_jobs c ON c.job_id = j.id AND c.campaign = ?1 AND c.active = 1
     WHERE (j.state = 'pending' OR (j.state = 'running' AND j.lease_until < ?2)
            OR (?3 AND j.state = 'failed'))
       AND NOT EXISTS (SELECT 1 FROM slurm_tasks t WHERE t.job_id = j.id AND t.open = 1)
     ORDER BY j.seq LIMIT ?4";

/// A job a submission may take ([`RUNNABLE`]).
struct Runnable {
    /// Job id.
    id: String,
    /// Its parameters, as stored (`jobs.params_json`).
    params_json: String,
    /// Checkpoint interval, steps (as stored).
    ckpt_every: i64,
    /// Mid-stage checkpoints kept (as stored).
    ckpt_keep: i64,
}

fn runnable(
    conn: &Connection,
    campaign: &str,
    retry_failed: bool,
    max: usize,
) -> rusqlite::Result<Vec<Runnable>> {
    let mut stmt = conn.prepare(RUNNABLE)?;
    let rows = stmt.query_map(params![campaign, now(), retry_failed, max as i64], |r| {
        Ok(Runnable {
            id: r.get(0)?,
            params_json: r.get(1)?,
            ckpt_every: r.get(2)?,
            ckpt_keep: r.get(3)?,
        })
    })?;
    rows.collect()
}

impl Store {
    /// Ids of the jobs a submission would take now: pending (or held by a dead local
    /// worker; failed ones too with `retry_failed`), in no open Slurm task.
    pub fn slurm_runnable(
        &self,
        campaign: &str,
        retry_failed: bool,
    ) -> Result<Vec<String>, StoreError> {
        Ok(
            runnable(&self.conn, campaign, retry_failed, i64::MAX as usize)
                .map_err(self.sql())?
                .into_iter()
                .map(|r| r.id)
                .collect(),
        )
    }

    /// Reserve up to `max` runnable jobs for a new submission (one transaction, so no local
    /// worker can claim them in between): None when there are none.
    pub fn slurm_reserve(
        &mut self,
        campaign: &str,
        options_json: &str,
        max: usize,
        retry_failed: bool,
        executor: &str,
    ) -> Result<Option<Reservation>, StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        check_executor(tx, w.path(), executor)?;
        let rows = runnable(tx, campaign, retry_failed, max).map_err(e)?;
        if rows.is_empty() {
            return Ok(None);
        }
        tx.execute(
            "INSERT INTO slurm_submissions (campaign, dir, n_tasks, options_json, submitted_at)
             VALUES (?1, '', ?2, ?3, ?4)",
            params![campaign, rows.len() as i64, options_json, t],
        )
        .map_err(e)?;
        let submission = tx.last_insert_rowid();
        tx.execute(
            "UPDATE slurm_submissions SET dir = 'slurm/' || id WHERE id = ?1",
            [submission],
        )
        .map_err(e)?;
        let mut jobs = Vec::new();
        for (index, r) in rows.into_iter().enumerate() {
            let Runnable {
                id,
                params_json,
                ckpt_every,
                ckpt_keep,
            } = r;
            tx.execute(
                "INSERT INTO slurm_tasks (submission, task_index, job_id) VALUES (?1, ?2, ?3)",
                params![submission, index as i64, id],
            )
            .map_err(e)?;
            // Failed (retried) or held by a dead local worker: pending again, as a claim does.
            tx.execute(
                "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL, error = NULL
                 WHERE id = ?1 AND state <> 'pending'",
                [&id],
            )
            .map_err(e)?;
            tx.execute(
                "UPDATE jobs SET executor = ?2 WHERE id = ?1",
                params![id, executor],
            )
            .map_err(e)?;
            tx.execute(
                "UPDATE job_stages SET state = 'pending', rate = NULL
                 WHERE job_id = ?1 AND state IN ('running', 'failed')",
                [&id],
            )
            .map_err(e)?;
            let params: JobParams =
                serde_json::from_str(&params_json).map_err(|err| StoreError::BadRow {
                    path: w.path().to_path_buf(),
                    why: format!("job {id}: params_json: {err}"),
                })?;
            // A stage another job finished is this job's to start from (stages.rs).
            crate::campaign::store::adopt_shared_end(tx, &id, now()).map_err(e)?;
            let checkpoints = checkpoints_in(tx, &id).map_err(e)?;
            jobs.push(Reserved {
                index: index as u32,
                job_id: id,
                params,
                ckpt_every: ckpt_every.max(1) as u64,
                ckpt_keep: ckpt_keep.max(1) as u32,
                checkpoints,
            });
        }
        w.commit()?;
        Ok(Some(Reservation { submission, jobs }))
    }

    /// sbatch accepted the submission as array `array_job_id`.
    pub fn slurm_submitted(
        &mut self,
        submission: i64,
        array_job_id: &str,
        cluster: Option<&str>,
    ) -> Result<(), StoreError> {
        self.conn
            .execute(
                "UPDATE slurm_submissions SET state = 'submitted', array_job_id = ?2, cluster = ?3
                 WHERE id = ?1",
                params![submission, array_job_id, cluster],
            )
            .map_err(self.sql())?;
        Ok(())
    }

    /// sbatch refused the submission: release its jobs.
    pub fn slurm_refused(&mut self, submission: i64, why: &str) -> Result<(), StoreError> {
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        tx.execute(
            "UPDATE slurm_submissions SET state = 'refused', note = ?2, closed_at = ?3 WHERE id = ?1",
            params![submission, why, now()],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE slurm_tasks SET open = 0, note = 'sbatch refused the submission' WHERE submission = ?1",
            [submission],
        )
        .map_err(e)?;
        w.commit()?;
        Ok(())
    }

    /// Tasks `collect` looks at: every open one, and the latest task of every job that is
    /// not done (a closed task's manifest may still bring news: a shared file system can
    /// show a file late).
    pub fn slurm_tasks_to_visit(&self) -> Result<Vec<TaskRow>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT t.submission, t.task_index, t.job_id, s.array_job_id, t.open, t.manifest_seq,
                        t.manifest_state, j.state
                   FROM slurm_tasks t
                   JOIN slurm_submissions s ON s.id = t.submission
                   JOIN jobs j ON j.id = t.job_id
                  WHERE s.state <> 'refused'
                    AND (t.open = 1 OR (j.state <> 'done' AND t.submission =
                         (SELECT MAX(u.submission) FROM slurm_tasks u WHERE u.job_id = t.job_id)))
                  ORDER BY t.submission, t.task_index",
            )
            .map_err(self.sql())?;
        let rows = stmt
            .query_map([], |r| {
                Ok(TaskRow {
                    submission: r.get(0)?,
                    index: r.get(1)?,
                    job_id: r.get(2)?,
                    array_job_id: r.get(3)?,
                    open: r.get(4)?,
                    manifest_seq: r.get::<_, i64>(5)? as u64,
                    manifest_state: r.get(6)?,
                    job_state: r.get(7)?,
                })
            })
            .map_err(self.sql())?;
        rows.collect::<Result<_, _>>().map_err(self.sql())
    }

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
        let recorded: Option<String> = self
            .conn
            .query_row(
                "SELECT executor FROM jobs WHERE id = ?1",
                [&t.job_id],
                |r| r.get(0),
            )
            .map_err(self.sql())?;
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
        let seq: i64 = tx
            .query_row(
                "SELECT manifest_seq FROM slurm_tasks WHERE submission = ?1 AND task_index = ?2",
                params![t.submission, t.index],
                |r| r.get(0),
            )
            .map_err(e)?;
        if m.seq as i64 <= seq {
            return Ok(false);
        }
        for c in &m.checkpoints {
            upsert_checkpoint(tx, &t.job_id, &c.row, &c.status, c.note.as_deref(), now_t)
                .map_err(e)?;
        }
        let state: JobState = tx
            .query_row("SELECT state FROM jobs WHERE id = ?1", [&t.job_id], |r| {
                r.get(0)
            })
            .map_err(e)?;
        // A closed task's late news of running changes nothing: Slurm no longer runs it.
        if state != JobState::Done && (t.open || m.state != TaskState::Running) {
            merge_task_state(tx, t, m, now_t).map_err(e)?;
        }
        tx.execute(
            "UPDATE slurm_tasks SET manifest_seq = ?3, manifest_state = ?4,
                    slurm_job_id = COALESCE(?5, slurm_job_id),
                    note = CASE WHEN ?6 IS NULL THEN note ELSE 'interrupted by ' || ?6 END
             WHERE submission = ?1 AND task_index = ?2",
            params![
                t.submission,
                t.index,
                m.seq as i64,
                m.state.name(),
                m.slurm.job_id,
                m.interrupted_by
            ],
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
        tx.execute(
            "UPDATE slurm_tasks SET slurm_state = ?3, slurm_reason = ?4, slurm_node = COALESCE(?5, slurm_node),
                    slurm_elapsed = COALESCE(?6, slurm_elapsed), restarts = MAX(restarts, COALESCE(?7, 0)),
                    exit_code = COALESCE(?8, exit_code), slurm_job_id = COALESCE(slurm_job_id, ?9),
                    seen_by = ?10, seen_at = ?11
             WHERE submission = ?1 AND task_index = ?2",
            params![
                t.submission,
                t.index,
                state,
                view.and_then(|v| v.reason.clone()),
                view.and_then(|v| v.node.clone()),
                view.and_then(|v| v.elapsed.clone()),
                view.and_then(|v| v.restarts.map(i64::from)),
                view.and_then(|v| v.exit_code.clone()),
                view.and_then(|v| v.job_id.clone()),
                view.map_or("none", |v| v.source),
                now_t
            ],
        )
        .map_err(e)?;
        let mut said = None;
        if t.open && !is_active(state) {
            let (manifest_state, job_state): (Option<String>, JobState) = tx
                .query_row(
                    "SELECT t.manifest_state, j.state FROM slurm_tasks t JOIN jobs j ON j.id = t.job_id
                     WHERE t.submission = ?1 AND t.task_index = ?2",
                    params![t.submission, t.index],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .map_err(e)?;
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
                tx.execute(
                    "UPDATE jobs SET state = 'failed', error = ?2, worker = NULL, lease_until = NULL,
                            finished_at = ?3 WHERE id = ?1",
                    params![t.job_id, msg, now_t],
                )
                .map_err(e)?;
                tx.execute(
                    "UPDATE job_stages SET state = 'failed' WHERE job_id = ?1 AND state = 'running'",
                    [&t.job_id],
                )
                .map_err(e)?;
                msg
            } else {
                tx.execute(
                    "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL WHERE id = ?1",
                    [&t.job_id],
                )
                .map_err(e)?;
                tx.execute(
                    "UPDATE job_stages SET state = 'pending' WHERE job_id = ?1 AND state = 'running'",
                    [&t.job_id],
                )
                .map_err(e)?;
                format!(
                    "task {} {how} with the job unfinished ({}); pending again: `campaign submit` resumes it from its checkpoint",
                    t.slurm_name(),
                    manifest_state.as_deref().unwrap_or("no manifest")
                )
            };
            tx.execute(
                "UPDATE slurm_tasks SET open = 0, note = COALESCE(NULLIF(?3, ''), note)
                 WHERE submission = ?1 AND task_index = ?2",
                params![t.submission, t.index, note],
            )
            .map_err(e)?;
            tx.execute(
                "UPDATE slurm_submissions SET state = 'closed', closed_at = ?2
                 WHERE id = ?1 AND state = 'submitted'
                   AND NOT EXISTS (SELECT 1 FROM slurm_tasks WHERE submission = ?1 AND open = 1)",
                params![t.submission, now_t],
            )
            .map_err(e)?;
            said = (!note.is_empty()).then_some(note);
        }
        w.commit()?;
        Ok(said)
    }

    /// The campaign file the latest plan of `campaign` read (as given to `plan`).
    pub fn campaign_spec_path(&self, campaign: &str) -> Result<Option<String>, StoreError> {
        self.conn
            .query_row(
                "SELECT spec_path FROM campaigns WHERE name = ?1",
                [campaign],
                |r| r.get(0),
            )
            .optional()
            .map_err(self.sql())
    }

    /// Submissions still marked reserved (sbatch's answer never recorded) for longer than
    /// `secs`: (submission, tasks).
    pub fn slurm_stale_reservations(&self, secs: f64) -> Result<Vec<i64>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT id FROM slurm_submissions WHERE state = 'reserved' AND submitted_at < ?1",
            )
            .map_err(self.sql())?;
        let rows = stmt
            .query_map([now() - secs], |r| r.get(0))
            .map_err(self.sql())?;
        rows.collect::<Result<_, _>>().map_err(self.sql())
    }

    /// Open tasks.
    pub fn slurm_open_tasks(&self) -> Result<u64, StoreError> {
        self.conn
            .query_row("SELECT COUNT(*) FROM slurm_tasks WHERE open = 1", [], |r| {
                r.get::<_, i64>(0)
            })
            .map(|n| n as u64)
            .map_err(self.sql())
    }

    /// Whether any submission was ever made (read-only opens of an old ledger: false).
    pub fn slurm_any(&self) -> Result<bool, StoreError> {
        self.conn
            .query_row("SELECT EXISTS (SELECT 1 FROM slurm_submissions)", [], |r| {
                r.get(0)
            })
            .optional()
            .map(|v| v.unwrap_or(false))
            .map_err(self.sql())
    }

    /// Tasks of the submissions that are still open, and of the latest one: Slurm's state
    /// beside the ledger's, for `campaign status`.
    pub fn slurm_status(&self) -> Result<Vec<SlurmTaskStatus>, StoreError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT t.submission, s.array_job_id, t.task_index, t.slurm_job_id, t.job_id, t.open, j.state,
                        (SELECT g.stage FROM job_stages g WHERE g.job_id = j.id AND g.state = 'running' ORDER BY g.ord LIMIT 1),
                        (SELECT g.step FROM job_stages g WHERE g.job_id = j.id AND g.state = 'running' ORDER BY g.ord LIMIT 1),
                        (SELECT g.steps_total FROM job_stages g WHERE g.job_id = j.id AND g.state = 'running' ORDER BY g.ord LIMIT 1),
                        t.manifest_state, CASE WHEN j.state = 'running' THEN ?1 - j.heartbeat_at END,
                        t.slurm_state, t.slurm_reason, t.slurm_node, t.slurm_elapsed, t.restarts, t.exit_code,
                        t.seen_by, t.note
                   FROM slurm_tasks t
                   JOIN slurm_submissions s ON s.id = t.submission
                   JOIN jobs j ON j.id = t.job_id
                  WHERE s.state IN ('reserved', 'submitted')
                     OR s.id = (SELECT MAX(id) FROM slurm_submissions)
                  ORDER BY t.submission, t.task_index",
            )
            .map_err(self.sql())?;
        let rows = stmt
            .query_map([now()], |r| {
                Ok(SlurmTaskStatus {
                    submission: r.get(0)?,
                    array_job_id: r.get(1)?,
                    task: r.get(2)?,
                    slurm_job_id: r.get(3)?,
                    job_id: r.get(4)?,
                    open: r.get(5)?,
                    job_state: r.get(6)?,
                    stage: r.get(7)?,
                    step: r.get::<_, Option<i64>>(8)?.map(|x| x as u64),
                    steps_total: r.get::<_, Option<i64>>(9)?.map(|x| x as u64),
                    manifest_state: r.get(10)?,
                    manifest_age_s: r.get(11)?,
                    slurm_state: r.get(12)?,
                    reason: r.get(13)?,
                    node: r.get(14)?,
                    elapsed: r.get(15)?,
                    restarts: r.get(16)?,
                    exit_code: r.get(17)?,
                    seen_by: r.get(18)?,
                    note: r.get(19)?,
                })
            })
            .map_err(self.sql())?;
        rows.collect::<Result<_, _>>().map_err(self.sql())
    }
}

/// The ledger's side of a merged manifest `m` of task `t` (checkpoints aside): the stage it
/// reached (earlier stages done), and the job's state with its worker, observables and
/// final hash or error.
fn merge_task_state(
    tx: &Connection,
    t: &TaskRow,
    m: &Manifest,
    now_t: f64,
) -> rusqlite::Result<()> {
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
        tx.execute(
            "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?3)
             WHERE job_id = ?1 AND ord < ?2 AND state <> 'done'",
            params![t.job_id, p.ord, now_t],
        )?;
        let stage_state = match (m.state, p.done) {
            (TaskState::Done, _) | (_, true) => JobState::Done,
            (TaskState::Running, false) => JobState::Running,
            (TaskState::Failed, false) => JobState::Failed,
            (TaskState::Interrupted, false) => JobState::Pending,
        };
        tx.execute(
            "UPDATE job_stages SET state = ?3, step = ?4, steps_total = ?5, rate = COALESCE(?6, rate),
                    started_at = COALESCE(started_at, ?7),
                    finished_at = CASE WHEN ?8 THEN COALESCE(finished_at, ?7) ELSE NULL END
             WHERE job_id = ?1 AND ord = ?2",
            params![
                t.job_id,
                p.ord,
                stage_state,
                p.step as i64,
                p.steps_total as i64,
                p.rate,
                now_t,
                stage_state == JobState::Done
            ],
        )?;
    }
    match m.state {
        TaskState::Running => tx.execute(
            "UPDATE jobs SET state = 'running', worker = ?2, heartbeat_at = ?3, lease_until = NULL,
                    error = NULL
             WHERE id = ?1",
            params![t.job_id, worker, m.updated_at],
        ),
        TaskState::Done => {
            tx.execute(
                "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?2)
                 WHERE job_id = ?1",
                params![t.job_id, now_t],
            )?;
            let obs: Vec<(String, f64)> = m
                .observables
                .iter()
                .map(|(n, v)| (n.clone(), v.unwrap_or(f64::NAN)))
                .collect();
            record_observables(tx, &t.job_id, &obs)?;
            tx.execute(
                "UPDATE jobs SET state = 'done', worker = ?2, final_content_hash = ?3,
                        finished_at = ?4, lease_until = NULL, error = NULL, heartbeat_at = ?4
                 WHERE id = ?1",
                params![t.job_id, worker, m.final_content_hash, m.updated_at],
            )
        }
        TaskState::Failed => tx.execute(
            "UPDATE jobs SET state = 'failed', worker = ?2, error = ?3, finished_at = ?4,
                    lease_until = NULL
             WHERE id = ?1",
            params![
                t.job_id,
                worker,
                m.error.as_deref().unwrap_or("failed"),
                m.updated_at
            ],
        ),
        TaskState::Interrupted => tx.execute(
            "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL WHERE id = ?1",
            [&t.job_id],
        ),
    }?;
    Ok(())
}
