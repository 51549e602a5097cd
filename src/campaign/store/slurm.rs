//! Slurm in the ledger (tables `slurm_submissions`, `slurm_tasks`, schema/0002): reserving
//! jobs for a submission ([`Reservation`]), sbatch's answer, the tasks `collect` visits
//! ([`TaskRow`]) and `status` shows ([`SlurmTaskStatus`]), and the writes a task's manifest
//! and Slurm's view of it make (the task's columns, its job's and stages' state). What a
//! manifest or Slurm's answer means is decided in [`crate::campaign::slurm::ledger`], which
//! calls the functions here inside its own transactions. Only the submitting host opens
//! the ledger (see [`crate::campaign::slurm`]).

use rusqlite::{Connection, OptionalExtension, params};

use super::checkpoints::{Stages, set_stages};
use super::queries::JobRow;
use super::{CheckpointRow, JobState, Store, StoreError, check_executor, now};
use crate::campaign::job::JobParams;
use crate::campaign::slurm::queue::TaskView;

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

/// The jobs a submission may take, in planning order: [`JobRow`]'s columns.
const RUNNABLE: &str = "
    SELECT j.id, j.params_json, j.state, j.ckpt_every, j.ckpt_keep FROM jobs j
      JOIN campaign_jobs c ON c.job_id = j.id AND c.campaign = ?1 AND c.active = 1
     WHERE (j.state = 'pending' OR (j.state = 'running' AND j.lease_until < ?2)
            OR (?3 AND j.state = 'failed'))
       AND NOT EXISTS (SELECT 1 FROM slurm_tasks t WHERE t.job_id = j.id AND t.open = 1)
     ORDER BY j.seq LIMIT ?4";

/// Up to `max` jobs of `campaign` a submission may take now ([`RUNNABLE`]).
fn runnable(
    conn: &Connection,
    campaign: &str,
    retry_failed: bool,
    max: usize,
) -> rusqlite::Result<Vec<JobRow>> {
    let mut stmt = conn.prepare(RUNNABLE)?;
    let rows = stmt.query_map(
        params![campaign, now(), retry_failed, max as i64],
        JobRow::from_row,
    )?;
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

    /// The number the next submission will have (`slurm/<n>/`).
    pub fn slurm_next_submission(&self) -> Result<i64, StoreError> {
        self.conn
            .query_row(
                "SELECT COALESCE(MAX(id), 0) + 1 FROM slurm_submissions",
                [],
                |r| r.get(0),
            )
            .map_err(self.sql())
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
            tx.execute(
                "INSERT INTO slurm_tasks (submission, task_index, job_id) VALUES (?1, ?2, ?3)",
                params![submission, index as i64, r.id],
            )
            .map_err(e)?;
            // Failed (retried) or held by a dead local worker: pending again, as a claim does.
            tx.execute(
                "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL, error = NULL
                 WHERE id = ?1 AND state <> 'pending'",
                [&r.id],
            )
            .map_err(e)?;
            tx.execute(
                "UPDATE jobs SET executor = ?2 WHERE id = ?1",
                params![r.id, executor],
            )
            .map_err(e)?;
            set_stages(tx, &r.id, Stages::Reopened).map_err(e)?;
            let params = r.params(w.path())?;
            // A stage another job finished is this job's to start from (stages.rs).
            super::stages::adopt_shared_end(tx, &r.id, now()).map_err(e)?;
            let checkpoints = super::checkpoints::checkpoints_of(tx, w.path(), &r.id)?;
            jobs.push(Reserved {
                index: index as u32,
                job_id: r.id,
                params,
                ckpt_every: r.ckpt_every.max(1) as u64,
                ckpt_keep: r.ckpt_keep.max(1) as u32,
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
        self.rows(
            "SELECT t.submission, t.task_index, t.job_id, s.array_job_id, t.open, t.manifest_seq,
                    t.manifest_state, j.state
               FROM slurm_tasks t
               JOIN slurm_submissions s ON s.id = t.submission
               JOIN jobs j ON j.id = t.job_id
              WHERE s.state <> 'refused'
                AND (t.open = 1 OR (j.state <> 'done' AND t.submission =
                     (SELECT MAX(u.submission) FROM slurm_tasks u WHERE u.job_id = t.job_id)))
              ORDER BY t.submission, t.task_index",
            [],
            |r| {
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
            },
        )
    }

    /// Submissions still marked reserved (sbatch's answer never recorded) for longer than
    /// `secs`: (submission, tasks).
    pub fn slurm_stale_reservations(&self, secs: f64) -> Result<Vec<i64>, StoreError> {
        self.rows(
            "SELECT id FROM slurm_submissions WHERE state = 'reserved' AND submitted_at < ?1",
            [now() - secs],
            |r| r.get(0),
        )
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
        self.rows(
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
            [now()],
            |r| {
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
            },
        )
    }
}

/// The last manifest write of task `t` merged (its `manifest_seq` as stored now).
pub(in crate::campaign) fn task_manifest_seq(
    conn: &Connection,
    t: &TaskRow,
) -> rusqlite::Result<i64> {
    conn.query_row(
        "SELECT manifest_seq FROM slurm_tasks WHERE submission = ?1 AND task_index = ?2",
        params![t.submission, t.index],
        |r| r.get(0),
    )
}

/// Record that task `t`'s manifest write `seq` (in `state`, by Slurm job `slurm_job_id`,
/// stopped by the signal `interrupted_by`) has been merged.
pub(in crate::campaign) fn record_task_manifest(
    conn: &Connection,
    t: &TaskRow,
    seq: u64,
    state: &str,
    slurm_job_id: Option<&str>,
    interrupted_by: Option<&str>,
) -> rusqlite::Result<()> {
    conn.execute(
        "UPDATE slurm_tasks SET manifest_seq = ?3, manifest_state = ?4,
                slurm_job_id = COALESCE(?5, slurm_job_id),
                note = CASE WHEN ?6 IS NULL THEN note ELSE 'interrupted by ' || ?6 END
         WHERE submission = ?1 AND task_index = ?2",
        params![
            t.submission,
            t.index,
            seq as i64,
            state,
            slurm_job_id,
            interrupted_by
        ],
    )?;
    Ok(())
}

/// Where a task's manifest says the task is in its job's stage `ord`, in the ledger's terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::campaign) struct StageReached {
    /// Stage position in the job's stage list.
    pub ord: u32,
    /// The stage's state from now on.
    pub state: JobState,
    /// Stage step reached.
    pub step: u64,
    /// Stage steps in all.
    pub steps_total: u64,
    /// Steps per second, when measured.
    pub rate: Option<f64>,
}

/// Set stage `s.ord` of `job_id` to where a task reached (at time `t`): its state, step
/// and steps, its start if it had none, and its end when it is done (none otherwise).
pub(in crate::campaign) fn set_stage_reached(
    conn: &Connection,
    job_id: &str,
    s: &StageReached,
    t: f64,
) -> rusqlite::Result<()> {
    conn.execute(
        "UPDATE job_stages SET state = ?3, step = ?4, steps_total = ?5, rate = COALESCE(?6, rate),
                started_at = COALESCE(started_at, ?7),
                finished_at = CASE WHEN ?8 THEN COALESCE(finished_at, ?7) ELSE NULL END
         WHERE job_id = ?1 AND ord = ?2",
        params![
            job_id,
            s.ord,
            s.state,
            s.step as i64,
            s.steps_total as i64,
            s.rate,
            t,
            s.state == JobState::Done
        ],
    )?;
    Ok(())
}

/// What a Slurm task made of its job ([`set_job_from_task`]). `worker` names the task
/// (`slurm <array>_<index> on <host>`); `at` is when its manifest was written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::campaign) enum TaskJob<'a> {
    /// The job runs in the task (no lease: a task is fenced by its submission).
    Running {
        /// The task.
        worker: &'a str,
        /// Its manifest's time.
        at: f64,
    },
    /// The task finished the job, in the state with this content hash.
    Done {
        /// The task.
        worker: &'a str,
        /// Content hash of the final state.
        final_content_hash: Option<&'a str>,
        /// Its manifest's time.
        at: f64,
    },
    /// The job failed in the task with `error`.
    Failed {
        /// The task.
        worker: &'a str,
        /// Why.
        error: &'a str,
        /// Its manifest's time.
        at: f64,
    },
    /// Slurm ended the task before it finished the job: failed at `t` with `error`, held
    /// by nobody.
    Lost {
        /// Why.
        error: &'a str,
        /// Time, s since the epoch.
        t: f64,
    },
    /// The task stopped before finishing the job: pending again, held by nobody.
    Released,
}

/// Set `job_id`'s state (with its worker, end, final hash or error) to what its Slurm task
/// made of it.
pub(in crate::campaign) fn set_job_from_task(
    conn: &Connection,
    job_id: &str,
    to: TaskJob<'_>,
) -> rusqlite::Result<()> {
    match to {
        TaskJob::Running { worker, at } => conn.execute(
            "UPDATE jobs SET state = 'running', worker = ?2, heartbeat_at = ?3, lease_until = NULL,
                    error = NULL
             WHERE id = ?1",
            params![job_id, worker, at],
        ),
        TaskJob::Done {
            worker,
            final_content_hash,
            at,
        } => conn.execute(
            "UPDATE jobs SET state = 'done', worker = ?2, final_content_hash = ?3,
                    finished_at = ?4, lease_until = NULL, error = NULL, heartbeat_at = ?4
             WHERE id = ?1",
            params![job_id, worker, final_content_hash, at],
        ),
        TaskJob::Failed { worker, error, at } => conn.execute(
            "UPDATE jobs SET state = 'failed', worker = ?2, error = ?3, finished_at = ?4,
                    lease_until = NULL
             WHERE id = ?1",
            params![job_id, worker, error, at],
        ),
        TaskJob::Lost { error, t } => conn.execute(
            "UPDATE jobs SET state = 'failed', error = ?2, worker = NULL, lease_until = NULL,
                    finished_at = ?3 WHERE id = ?1",
            params![job_id, error, t],
        ),
        TaskJob::Released => conn.execute(
            "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL WHERE id = ?1",
            [job_id],
        ),
    }
    .map(drop)
}

/// Record Slurm's view of task `t` at time `at`: `state` (`gone` when no tool knows it,
/// `view` None then), with what the tool said beside it.
pub(in crate::campaign) fn record_task_view(
    conn: &Connection,
    t: &TaskRow,
    state: &str,
    view: Option<&TaskView>,
    at: f64,
) -> rusqlite::Result<()> {
    conn.execute(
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
            at
        ],
    )?;
    Ok(())
}

/// What task `t` last reported (its manifest's state, None before any) and its job's state
/// now.
pub(in crate::campaign) fn task_outcome(
    conn: &Connection,
    t: &TaskRow,
) -> rusqlite::Result<(Option<String>, JobState)> {
    conn.query_row(
        "SELECT t.manifest_state, j.state FROM slurm_tasks t JOIN jobs j ON j.id = t.job_id
         WHERE t.submission = ?1 AND t.task_index = ?2",
        params![t.submission, t.index],
        |r| Ok((r.get(0)?, r.get(1)?)),
    )
}

/// Close task `t` (Slurm no longer runs it), with `note` unless it is empty; then its
/// submission too at time `at` once no task of it is open.
pub(in crate::campaign) fn close_task(
    conn: &Connection,
    t: &TaskRow,
    note: &str,
    at: f64,
) -> rusqlite::Result<()> {
    conn.execute(
        "UPDATE slurm_tasks SET open = 0, note = COALESCE(NULLIF(?3, ''), note)
         WHERE submission = ?1 AND task_index = ?2",
        params![t.submission, t.index, note],
    )?;
    conn.execute(
        "UPDATE slurm_submissions SET state = 'closed', closed_at = ?2
         WHERE id = ?1 AND state = 'submitted'
           AND NOT EXISTS (SELECT 1 FROM slurm_tasks WHERE submission = ?1 AND open = 1)",
        params![t.submission, at],
    )?;
    Ok(())
}
