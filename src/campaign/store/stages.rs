//! Stages addressed by content (schema 7, `stages` and `job_stages.stage_id`): a stage's
//! identity is [`crate::campaign::identity::stage_identities`] (the hash of the stage it
//! starts from and of exactly the parameters it reads); once one job of the ledger has
//! finished a stage, every job with that stage id starts from its stage-end checkpoint.
//!
//! - plan: a job's stage ids are written with its stages ([`register_job_stages`]);
//! - end of a stage: its stage-end checkpoint, recorded with status ok (by a worker or by
//!   `campaign collect` from a Slurm task's manifest), becomes the stage's end when it
//!   has none yet ([`stage_end_recorded`]); a checkpoint found damaged stops being one
//!   ([`checkpoint_unusable`]);
//! - claim (and Slurm reservation): a job whose furthest stage with an end is beyond its
//!   own checkpoints gets that end as a checkpoint row of its own, pointing at the other
//!   job's file ([`adopt_shared_end`]); the restore then resumes from it like from any
//!   checkpoint (its blake3 verified), and the stages up to it are recorded as reused.
//!   A claim passes over a job whose next stage another live job is computing
//!   ([`BLOCKED_BY_A_SHARED_STAGE`]), so two workers do not compute one stage twice.
//!
//! Ledgers planned before schema 7 (migration, [`backfill`]): every job gets its stage
//! ids, and its finished relaxation, compression and analysis ends become the stages'
//! ends, except for a job that had started at a punch speed or stick rule other than the
//! defaults: before stage identities its relaxation's state carried those, so its stages
//! are the same computation but not the same bits as this program's, and the job keeps
//! them to itself (stage ids NULL: neither shared nor reused). Generation ends of those
//! ledgers are never shared (their state carried the whole model).

use rusqlite::{Connection, OptionalExtension, params};

use super::{Store, StoreError};
use crate::campaign::identity::{self, short};
use crate::campaign::job::JobParams;
use crate::sim::StageKind;

/// SQL condition on a candidate job `j`: one of its stages without an end is being
/// computed by another job under a live lease (`?1` = now). Claims skip such jobs.
pub(super) const BLOCKED_BY_A_SHARED_STAGE: &str = "EXISTS (
    SELECT 1 FROM job_stages mine
      JOIN stages s ON s.id = mine.stage_id AND s.path IS NULL
      JOIN job_stages theirs ON theirs.stage_id = mine.stage_id AND theirs.job_id <> mine.job_id
                            AND theirs.state <> 'done'
      JOIN jobs r ON r.id = theirs.job_id AND r.state = 'running' AND r.lease_until >= ?1
     WHERE mine.job_id = j.id AND mine.state <> 'done')";

/// Write the stage ids of job `job_id` (parameters `p`) into its `job_stages` rows, and the
/// stages into `stages`.
pub(in crate::campaign) fn register_job_stages(
    tx: &Connection,
    job_id: &str,
    p: &JobParams,
) -> rusqlite::Result<()> {
    for (ord, s) in identity::stage_identities(p).iter().enumerate() {
        tx.execute(
            "INSERT INTO stages (id, stage, canonical) VALUES (?1, ?2, ?3) ON CONFLICT (id) DO NOTHING",
            params![s.id, s.kind.name(), s.canonical],
        )?;
        tx.execute(
            "UPDATE job_stages SET stage_id = ?3 WHERE job_id = ?1 AND ord = ?2",
            params![job_id, ord as i64, s.id],
        )?;
    }
    Ok(())
}

/// Schema 7's migration of the jobs already planned (see the module documentation).
pub(super) fn backfill(tx: &Connection) -> rusqlite::Result<()> {
    let jobs: Vec<(String, String, bool)> = {
        let mut q = tx.prepare(
            "SELECT id, params_json, EXISTS (SELECT 1 FROM checkpoints c WHERE c.job_id = jobs.id)
             FROM jobs ORDER BY seq",
        )?;
        q.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?
            .collect::<Result<_, _>>()?
    };
    for (id, json, started) in jobs {
        // Parameters this program cannot read are a job it does not share (it runs, or
        // fails, as before).
        let Ok(p) = super::decode_params(&json) else {
            continue;
        };
        if started && p.relax_model() != p.model {
            continue;
        }
        register_job_stages(tx, &id, &p)?;
    }
    // Finished stage ends, oldest first (the first job to finish a stage holds it).
    let ends: Vec<(String, i64, String, String, String, f64)> = {
        let mut q = tx.prepare(
            "SELECT c.job_id, c.ord, c.path, c.blake3, c.content_hash, c.created_at
               FROM checkpoints c JOIN job_stages js ON js.job_id = c.job_id AND js.ord = c.ord
              WHERE c.stage_done = 1 AND c.status = 'ok' AND js.stage_id IS NOT NULL
                AND c.stage <> 'generate'
              ORDER BY c.created_at, c.id",
        )?;
        // Column i into field i (rusqlite's conversion of a row to a tuple).
        q.query_map([], |r| r.try_into())?
            .collect::<Result<_, _>>()?
    };
    for (job, ord, path, blake3, content, t) in ends {
        set_end(tx, &job, ord, &path, &blake3, &content, t)?;
    }
    Ok(())
}

fn set_end(
    tx: &Connection,
    job_id: &str,
    ord: i64,
    path: &str,
    blake3: &str,
    content_hash: &str,
    t: f64,
) -> rusqlite::Result<usize> {
    tx.execute(
        "UPDATE stages SET job_id = ?1, path = ?3, blake3 = ?4, content_hash = ?5, done_at = ?6
          WHERE id = (SELECT stage_id FROM job_stages WHERE job_id = ?1 AND ord = ?2)
            AND path IS NULL",
        params![job_id, ord, path, blake3, content_hash, t],
    )
}

/// A stage-end checkpoint of `job_id` at stage `ord` was recorded with status ok: it
/// becomes its stage's end if the stage has none (a row a job adopted from another is
/// already one).
pub(in crate::campaign) fn stage_end_recorded(
    tx: &Connection,
    job_id: &str,
    ord: u32,
    path: &str,
    blake3: &str,
    content_hash: &str,
    t: f64,
) -> rusqlite::Result<()> {
    set_end(tx, job_id, ord as i64, path, blake3, content_hash, t)?;
    Ok(())
}

/// The checkpoint file `path` (with bytes `blake3`) was found unusable: no stage ends there
/// any more (the next job that needs the stage computes it, and its end replaces this).
pub(in crate::campaign) fn checkpoint_unusable(
    tx: &Connection,
    path: &str,
    blake3: &str,
) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE stages SET job_id = NULL, path = NULL, blake3 = NULL, content_hash = NULL, done_at = NULL
          WHERE path = ?1 AND blake3 = ?2",
        params![path, blake3],
    )?;
    Ok(())
}

/// What `adopt_shared_end` gave a job: the stage it starts after, and whose it was.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Adopted {
    /// Stage position in the job's stage list.
    pub ord: u32,
    /// The stage.
    pub stage: StageKind,
    /// The job that computed it.
    pub from_job: String,
}

/// If another job has finished a stage of `job_id` beyond the job's own newest usable
/// checkpoint, give the job that stage's end as a checkpoint row of its own (the furthest
/// such stage), and record its stages up to it as reused (see the module documentation).
pub(in crate::campaign) fn adopt_shared_end(
    tx: &Connection,
    job_id: &str,
    t: f64,
) -> rusqlite::Result<Option<Adopted>> {
    // The job's own furthest position: (ord, done) of its newest usable checkpoint.
    let own: Option<(i64, bool)> = tx
        .query_row(
            "SELECT ord, stage_done FROM checkpoints WHERE job_id = ?1 AND status = 'ok'
             ORDER BY ord DESC, step DESC LIMIT 1",
            [job_id],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    let shared: Option<(i64, String, String, String, String, String)> = tx
        .query_row(
            "SELECT js.ord, js.stage, s.job_id, s.path, s.blake3, s.content_hash
               FROM job_stages js JOIN stages s ON s.id = js.stage_id
              WHERE js.job_id = ?1 AND s.path IS NOT NULL AND s.job_id <> ?1
              ORDER BY js.ord DESC LIMIT 1",
            [job_id],
            // Column i into field i, as in `backfill`.
            |r| r.try_into(),
        )
        .optional()?;
    let Some((ord, stage, from_job, path, blake3, content)) = shared else {
        return Ok(None);
    };
    if own.is_some_and(|(o, done)| o > ord || (o == ord && done)) {
        return Ok(None);
    }
    let Some(kind) = StageKind::from_name(&stage) else {
        return Ok(None);
    };
    // The step of the stage-end checkpoint in the job that computed it.
    let step: i64 = tx
        .query_row(
            "SELECT step FROM checkpoints WHERE job_id = ?1 AND path = ?2 AND blake3 = ?3
             ORDER BY id DESC LIMIT 1",
            params![from_job, path, blake3],
            |r| r.get(0),
        )
        .optional()?
        .unwrap_or(0);
    tx.execute(
        "INSERT INTO checkpoints (job_id, ord, stage, step, path, blake3, content_hash, stage_done, status, note, created_at)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, 1, 'ok', ?8, ?9)
         ON CONFLICT (job_id, ord, step) DO UPDATE SET path = excluded.path, blake3 = excluded.blake3,
           content_hash = excluded.content_hash, stage_done = 1, status = 'ok', note = excluded.note,
           created_at = excluded.created_at",
        params![
            job_id,
            ord,
            stage,
            step,
            path,
            blake3,
            content,
            format!("shared: the {stage} stage of job {}", short(&from_job)),
            t
        ],
    )?;
    // The stage ends before it too (the report reads every stage's end): those the job
    // that computed the stage used, where this job has none of its own.
    tx.execute(
        "INSERT INTO checkpoints (job_id, ord, stage, step, path, blake3, content_hash, stage_done, status, note, created_at)
         SELECT ?1, c.ord, c.stage, c.step, c.path, c.blake3, c.content_hash, 1, 'ok',
                'shared: the ' || c.stage || ' stage of job ' || substr(?3, 1, 12), ?4
           FROM checkpoints c
          WHERE c.job_id = ?3 AND c.ord < ?2 AND c.stage_done = 1 AND c.status = 'ok'
            AND NOT EXISTS (SELECT 1 FROM checkpoints m WHERE m.job_id = ?1 AND m.ord = c.ord
                              AND m.stage_done = 1 AND m.status = 'ok')
         ON CONFLICT (job_id, ord, step) DO NOTHING",
        params![job_id, ord, from_job, t],
    )?;
    tx.execute(
        "UPDATE job_stages SET state = 'done', finished_at = COALESCE(finished_at, ?3),
                reused_from = COALESCE((SELECT s.job_id FROM stages s WHERE s.id = job_stages.stage_id AND s.path IS NOT NULL), ?4)
          WHERE job_id = ?1 AND ord <= ?2 AND state <> 'done'",
        params![job_id, ord, t, from_job],
    )?;
    Ok(Some(Adopted {
        ord: ord as u32,
        stage: kind,
        from_job,
    }))
}

/// Stages of the ledger's jobs: how many each kind computed and reused.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StageReuse {
    /// (stage, computed by the job itself (done), reused from another job).
    pub by_stage: Vec<(StageKind, u64, u64)>,
}

impl StageReuse {
    /// Stages reused in all.
    pub fn reused(&self) -> u64 {
        self.by_stage.iter().map(|(_, _, r)| r).sum()
    }
}

impl Store {
    /// Computed and reused stages of `campaign`'s current jobs (every campaign's when None).
    pub fn stage_reuse(&self, campaign: Option<&str>) -> Result<StageReuse, StoreError> {
        let rows: Vec<(String, i64, i64)> = self.rows(
            "SELECT js.stage,
                    SUM(js.state = 'done' AND js.reused_from IS NULL),
                    SUM(js.reused_from IS NOT NULL)
               FROM job_stages js
              WHERE ?1 IS NULL OR EXISTS (SELECT 1 FROM campaign_jobs c
                    WHERE c.job_id = js.job_id AND c.campaign = ?1 AND c.active = 1)
              GROUP BY js.stage",
            [campaign],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )?;
        let mut by_stage: Vec<(StageKind, u64, u64)> = rows
            .into_iter()
            .filter_map(|(s, c, r)| StageKind::from_name(&s).map(|k| (k, c as u64, r as u64)))
            .collect();
        by_stage.sort_by_key(|(k, _, _)| StageKind::ALL.iter().position(|x| x == k));
        Ok(StageReuse { by_stage })
    }

    /// The job whose finished stage each stage of `job_id` reused (None: computed by the
    /// job, or not yet run), in stage order.
    pub fn reused_from(&self, job_id: &str) -> Result<Vec<Option<String>>, StoreError> {
        self.rows(
            "SELECT reused_from FROM job_stages WHERE job_id = ?1 ORDER BY ord",
            [job_id],
            |r| r.get::<_, Option<String>>(0),
        )
    }
}
