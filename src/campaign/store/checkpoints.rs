//! Stages and checkpoints: a stage started, a checkpoint recorded (the stage's progress
//! with it, older mid-stage checkpoints pruned), the usable checkpoints of a job, and a
//! damaged one marked bad; the changes of a job's stage states that its end, its failure
//! or its taking up again make (by a local worker or a Slurm task). The rows are
//! [`CheckpointRow`]s; the files are [`crate::campaign::ckpt`]'s.

use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, params};

use super::{JobState, Lease, Store, StoreError, sql_error};
use crate::sim::StageKind;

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

impl Store {
    /// Mark stage `ord` running with its step count.
    pub fn stage_started(
        &mut self,
        lease: &Lease,
        extend: Duration,
        ord: u32,
        step: u64,
        steps_total: u64,
    ) -> Result<(), StoreError> {
        let (w, t) = self.fenced_tx(lease, extend)?;
        let (tx, e) = (&w.tx, w.e());
        set_stages(tx, &lease.job_id, Stages::DoneBefore { ord, t }).map_err(e)?;
        // The job computes this stage itself (a shared end it was given may have failed
        // verification): not reused, from here on.
        tx.execute(
            "UPDATE job_stages SET state = 'running', step = ?3, steps_total = ?4,
                    started_at = COALESCE(started_at, ?5), reused_from = NULL
             WHERE job_id = ?1 AND ord = ?2",
            params![lease.job_id, ord, step as i64, steps_total as i64, t],
        )
        .map_err(e)?;
        w.commit()?;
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
        let (w, t) = self.fenced_tx(lease, extend)?;
        let (tx, e) = (&w.tx, w.e());
        upsert_checkpoint(tx, &lease.job_id, row, "ok", None, t).map_err(e)?;
        let stage_state = if row.stage_done {
            JobState::Done
        } else {
            JobState::Running
        };
        tx.execute(
            "UPDATE job_stages SET step = ?3, steps_total = ?4, rate = COALESCE(?5, rate),
                    state = ?6, finished_at = ?7
             WHERE job_id = ?1 AND ord = ?2",
            params![
                lease.job_id,
                row.ord,
                row.step as i64,
                steps_total as i64,
                rate,
                stage_state,
                row.stage_done.then_some(t)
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
        w.commit()?;
        Ok(pruned)
    }

    /// The job's usable checkpoints (status ok), newest first (later stage, then later step).
    pub fn checkpoints(&self, job_id: &str) -> Result<Vec<CheckpointRow>, StoreError> {
        checkpoints_of(&self.conn, &self.path, job_id)
    }

    /// Mark a checkpoint unusable, with the reason.
    pub fn mark_checkpoint_bad(&mut self, id: i64, note: &str) -> Result<(), StoreError> {
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        tx.execute(
            "UPDATE checkpoints SET status = 'bad', note = ?2 WHERE id = ?1",
            params![id, note],
        )
        .map_err(e)?;
        forget_stage_end_of(tx, id).map_err(e)?;
        w.commit()?;
        Ok(())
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
    match status {
        "ok" if row.stage_done => super::stages::stage_end_recorded(
            conn,
            job_id,
            row.ord,
            &row.path,
            &row.blake3,
            &row.content_hash,
            t,
        )?,
        "bad" => super::stages::checkpoint_unusable(conn, &row.path, &row.blake3)?,
        _ => {}
    }
    Ok(())
}

/// Checkpoint row `id` was marked bad: if a stage ended in its file, it no longer does.
pub(in crate::campaign) fn forget_stage_end_of(conn: &Connection, id: i64) -> rusqlite::Result<()> {
    use rusqlite::OptionalExtension;
    let file: Option<(String, String)> = conn
        .query_row(
            "SELECT path, blake3 FROM checkpoints WHERE id = ?1",
            [id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    if let Some((path, blake3)) = file {
        super::stages::checkpoint_unusable(conn, &path, &blake3)?;
    }
    Ok(())
}

/// `job_id`'s usable checkpoints (status ok) in the ledger at `path`, newest first (later
/// stage, then later step): [`Store::checkpoints`], and inside a transaction.
pub(super) fn checkpoints_of(
    conn: &Connection,
    path: &Path,
    job_id: &str,
) -> Result<Vec<CheckpointRow>, StoreError> {
    let e = sql_error(path);
    let mut stmt = conn
        .prepare(
            "SELECT id, ord, stage, step, path, blake3, content_hash, stage_done FROM checkpoints
             WHERE job_id = ?1 AND status = 'ok' ORDER BY ord DESC, step DESC",
        )
        .map_err(e)?;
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
        .map_err(e)?
        .collect::<Result<Vec<_>, _>>()
        .map_err(e)?;
    rows.into_iter()
        .map(
            |(id, ord, stage, step, file, blake3, content_hash, stage_done)| {
                let stage = StageKind::from_name(&stage).ok_or_else(|| StoreError::BadRow {
                    path: path.to_path_buf(),
                    why: format!("checkpoint {id}: unknown stage {stage}"),
                })?;
                Ok(CheckpointRow {
                    id,
                    ord,
                    stage,
                    step: step as u64,
                    path: file,
                    blake3,
                    content_hash,
                    stage_done,
                })
            },
        )
        .collect()
}

/// A change of the states of a job's stages ([`set_stages`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(in crate::campaign) enum Stages {
    /// The stages before `ord` are done (those not done yet finished at `t`): stage `ord`
    /// starts, or a task reached it.
    DoneBefore {
        /// The stage reached.
        ord: u32,
        /// Time, s since the epoch.
        t: f64,
    },
    /// Every stage is done (those without an end finished at `t`): the job ended.
    AllDone {
        /// Time, s since the epoch.
        t: f64,
    },
    /// The running or failed stages are pending again, without a rate: the job is taken up
    /// again (by a claim, or a submission).
    Reopened,
    /// The running stage, if any, failed (with its job).
    RunningFailed,
    /// The running stage, if any, is pending again, its rate kept (its Slurm task stopped;
    /// the job resumes from its checkpoints).
    RunningPending,
}

/// Change the states of `job_id`'s stages as `to` says.
pub(in crate::campaign) fn set_stages(
    conn: &Connection,
    job_id: &str,
    to: Stages,
) -> rusqlite::Result<()> {
    match to {
        Stages::DoneBefore { ord, t } => conn.execute(
            "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?3)
             WHERE job_id = ?1 AND ord < ?2 AND state <> 'done'",
            params![job_id, ord, t],
        ),
        Stages::AllDone { t } => conn.execute(
            "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?2) WHERE job_id = ?1",
            params![job_id, t],
        ),
        Stages::Reopened => conn.execute(
            "UPDATE job_stages SET state = 'pending', rate = NULL WHERE job_id = ?1 AND state IN ('running', 'failed')",
            [job_id],
        ),
        Stages::RunningFailed => conn.execute(
            "UPDATE job_stages SET state = 'failed' WHERE job_id = ?1 AND state = 'running'",
            [job_id],
        ),
        Stages::RunningPending => conn.execute(
            "UPDATE job_stages SET state = 'pending' WHERE job_id = ?1 AND state = 'running'",
            [job_id],
        ),
    }
    .map(drop)
}
