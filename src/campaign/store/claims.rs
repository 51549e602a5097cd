//! Claims and leases: a worker claims a job ([`Claim`]) under a [`Lease`] that heartbeats
//! extend and that fences its every write; the end of a job (done with its final hash and
//! observables, or failed); a finished job set back to be redone; the executor recorded
//! with the jobs; a job's observables (table `job_observables`: written here, read by the
//! ensemble and series rules).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use rusqlite::{Connection, OptionalExtension, params};

use super::checkpoints::{Stages, set_stages};
use super::{JobState, Store, StoreError, now, params_of, select_rows, sql_error};
use crate::campaign::job::JobParams;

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
    /// State before the claim (pending, or running under an expired lease).
    pub previous_state: JobState,
}

/// Where the running stage of a leased job stands, recorded by a heartbeat.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageProgress {
    /// Stage position in the job's stage list.
    pub ord: u32,
    /// Stage step reached.
    pub step: u64,
    /// Steps per second.
    pub rate: f64,
}

impl Store {
    /// Claim the next runnable job (pending, or running with an expired lease) of any
    /// campaign's current plan, for `lease`, to be run by `executor` (recorded with the job;
    /// refused with [`StoreError::ExecutorMix`] when the ledger holds another's jobs).
    pub fn claim(
        &mut self,
        worker: &str,
        lease: Duration,
        executor: &str,
    ) -> Result<Option<Claim>, StoreError> {
        self.claim_except(worker, lease, executor, &[])
    }

    /// [`Store::claim`], passing over the jobs in `skip` (those a fault of the machine
    /// stopped in this run).
    pub fn claim_except(
        &mut self,
        worker: &str,
        lease: Duration,
        executor: &str,
        skip: &[String],
    ) -> Result<Option<Claim>, StoreError> {
        let skip = serde_json::to_string(skip).expect("strings serialise");
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        check_executor(tx, w.path(), executor)?;
        // A job whose next stage another live job is computing waits for that stage's end
        // (stages.rs): it then starts from it instead of computing it again.
        let prev: Option<(i64, JobState, Option<String>)> = tx
            .query_row(
                &format!(
                    "SELECT seq, state, worker FROM jobs j
                 WHERE (j.state = 'pending' OR (j.state = 'running' AND j.lease_until < ?1))
                   AND EXISTS (SELECT 1 FROM campaign_jobs c WHERE c.job_id = j.id AND c.active = 1)
                   AND NOT EXISTS (SELECT 1 FROM slurm_tasks t WHERE t.job_id = j.id AND t.open = 1)
                   AND j.id NOT IN (SELECT value FROM json_each(?2))
                   AND NOT {}
                 ORDER BY seq LIMIT 1",
                    super::stages::BLOCKED_BY_A_SHARED_STAGE
                ),
                params![t, skip],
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
        set_stages(tx, &id, Stages::Reopened).map_err(e)?;
        super::stages::adopt_shared_end(tx, &id, t).map_err(e)?;
        w.commit()?;
        let params = params_of(&self.path, &id, &params_json)?;
        Ok(Some(Claim {
            lease: Lease {
                job_id: id,
                worker: worker.to_string(),
                attempt,
            },
            params,
            ckpt_every: every.max(1) as u64,
            ckpt_keep: keep.max(1) as u32,
            reclaimed_from: if previous_state == JobState::Running {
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

    /// The executor recorded with job `job_id` (None before it was first claimed or
    /// submitted; an error when there is no such job).
    pub(in crate::campaign) fn executor_of(
        &self,
        job_id: &str,
    ) -> Result<Option<String>, StoreError> {
        self.conn
            .query_row("SELECT executor FROM jobs WHERE id = ?1", [job_id], |r| {
                r.get(0)
            })
            .map_err(self.sql())
    }

    /// The executors recorded in the ledger (sorted; empty when no job has started).
    pub fn executors(&self) -> Result<Vec<String>, StoreError> {
        self.rows(
            "SELECT DISTINCT executor FROM jobs WHERE executor IS NOT NULL ORDER BY executor",
            [],
            |r| r.get::<_, String>(0),
        )
    }

    /// The analysis version recorded with each finished job of `campaign` (planning
    /// order): [`crate::analysis::ANALYSIS_VERSION_UNRECORDED`] where none was recorded.
    pub fn analysis_versions(&self, campaign: &str) -> Result<Vec<(String, String)>, StoreError> {
        let rows = self.rows(
            "SELECT j.id, j.analysis_version FROM jobs j JOIN campaign_jobs c ON c.job_id = j.id
             WHERE c.campaign = ?1 AND c.active = 1 AND j.state = 'done' ORDER BY j.seq",
            [campaign],
            |r| Ok((r.get::<_, String>(0)?, r.get::<_, Option<String>>(1)?)),
        )?;
        Ok(rows
            .into_iter()
            .map(|(id, v)| {
                (
                    id,
                    v.unwrap_or_else(|| crate::analysis::ANALYSIS_VERSION_UNRECORDED.to_string()),
                )
            })
            .collect())
    }

    /// Replace the observables of the finished job `job_id` by `observables` measured again
    /// from its final checkpoint by this program's analysis (reanalysis: nothing else of
    /// the job changes).
    pub fn rerecord_observables(
        &mut self,
        job_id: &str,
        observables: &[(String, f64)],
    ) -> Result<(), StoreError> {
        let w = self.write_tx()?;
        record_observables(&w.tx, job_id, observables).map_err(w.e())?;
        w.commit()
    }

    /// Expire the leases of running jobs whose worker is a process of `host` that no longer
    /// exists (`alive(pid)` false): a run killed a moment ago holds leases that would
    /// otherwise block its jobs until they expire, and a run restarted within that time
    /// would start new jobs first and leave the interrupted ones waiting. Workers are named
    /// `host:pid:n`; other hosts' and unparsable names are left alone (a process here can
    /// only tell whether a pid of its own host is alive). Returns the jobs released, which
    /// the next claims take over in planning order like any expired lease.
    pub fn expire_dead_local_leases(
        &mut self,
        host: &str,
        alive: &dyn Fn(u32) -> bool,
    ) -> Result<Vec<String>, StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let held: Vec<(String, Option<String>)> = select_rows(
            tx,
            w.path(),
            "SELECT id, worker FROM jobs WHERE state = 'running' AND lease_until >= ?1",
            [t],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        let mut released = Vec::new();
        for (id, worker) in held {
            let Some(worker) = worker else { continue };
            let mut parts = worker.rsplitn(3, ':');
            let (_n, pid, h) = (parts.next(), parts.next(), parts.next());
            let Some(pid) = pid.and_then(|p| p.parse::<u32>().ok()) else {
                continue;
            };
            if h == Some(host) && !alive(pid) {
                tx.execute(
                    "UPDATE jobs SET lease_until = ?2 WHERE id = ?1 AND state = 'running'",
                    params![id, t - 1.0],
                )
                .map_err(e)?;
                released.push(id);
            }
        }
        w.commit()?;
        Ok(released)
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
        progress: Option<StageProgress>,
    ) -> Result<(), StoreError> {
        let (w, _) = self.fenced_tx(lease, extend)?;
        let (tx, e) = (&w.tx, w.e());
        if let Some(StageProgress { ord, step, rate }) = progress {
            tx.execute(
                "UPDATE job_stages SET step = ?3, rate = ?4 WHERE job_id = ?1 AND ord = ?2 AND state = 'running'",
                params![lease.job_id, ord, step as i64, rate],
            )
            .map_err(e)?;
        }
        w.commit()?;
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
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let before: Option<String> = tx
            .query_row(
                "SELECT final_content_hash FROM jobs WHERE id = ?1",
                [&lease.job_id],
                |r| r.get(0),
            )
            .optional()
            .map_err(e)?
            .flatten();
        end_held_job(
            tx,
            lease,
            JobState::Done,
            "final_content_hash",
            &final_content_hash,
            t,
        )
        .map_err(e)??;
        record_observables(tx, &lease.job_id, observables).map_err(e)?;
        set_stages(tx, &lease.job_id, Stages::AllDone { t }).map_err(e)?;
        w.commit()?;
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
            super::checkpoints::forget_stage_end_of(tx, *id).map_err(e)?;
        }
        tx.execute(
            "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL, error = NULL,
                    finished_at = NULL
             WHERE id = ?1",
            [job_id],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE job_stages SET state = 'pending', finished_at = NULL, rate = NULL, reused_from = NULL
             WHERE job_id = ?1 AND ord >= ?2",
            params![job_id, from_ord],
        )
        .map_err(e)?;
        w.commit()?;
        Ok(true)
    }

    /// Give the job back after a fault of the machine (not its result): pending again, the
    /// fault kept in `error` for `status`, its stages pending; its checkpoints stay.
    pub fn job_faulted(&mut self, lease: &Lease, fault: &str) -> Result<(), StoreError> {
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let n = tx
            .execute(
                "UPDATE jobs SET state = 'pending', worker = NULL, lease_until = NULL, error = ?4
                 WHERE id = ?1 AND worker = ?2 AND attempt = ?3 AND state = 'running'",
                params![lease.job_id, lease.worker, lease.attempt, fault],
            )
            .map_err(e)?;
        if n != 1 {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        tx.execute(
            "UPDATE job_stages SET state = 'pending', rate = NULL WHERE job_id = ?1 AND state = 'running'",
            [&lease.job_id],
        )
        .map_err(e)?;
        w.commit()?;
        Ok(())
    }

    /// Mark the job failed with its error (the running stage, if any, too).
    pub fn job_failed(&mut self, lease: &Lease, error: &str) -> Result<(), StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        end_held_job(tx, lease, JobState::Failed, "error", &error, t).map_err(e)??;
        set_stages(tx, &lease.job_id, Stages::RunningFailed).map_err(e)?;
        w.commit()?;
        Ok(())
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
        .map_err(sql_error(path))?;
    match other {
        Some(recorded) => Err(StoreError::ExecutorMix {
            path: path.to_path_buf(),
            recorded,
            this: executor.to_string(),
        }),
        None => Ok(()),
    }
}

impl Store {
    /// A write transaction of the holder of `lease`, which is extended by `extend` first,
    /// and the time it was taken at; [`StoreError::LeaseLost`] when the lease is no longer
    /// held (expired and taken over), so a fenced-out worker writes nothing.
    pub(super) fn fenced_tx(
        &mut self,
        lease: &Lease,
        extend: Duration,
    ) -> Result<(super::WriteTx<'_>, f64), StoreError> {
        let t = now();
        let w = self.write_tx()?;
        if !fence(&w.tx, lease, t, extend).map_err(w.e())? {
            return Err(StoreError::LeaseLost(lease.job_id.clone()));
        }
        Ok((w, t))
    }
}

/// End the job held by `lease` in `state` (done or failed) at time `t`, setting `column`
/// (its final content hash, or its error) to `value`; `Err(LeaseLost)` inside when the
/// lease no longer holds it (nothing is changed then).
fn end_held_job(
    tx: &Connection,
    lease: &Lease,
    state: JobState,
    column: &str,
    value: &dyn rusqlite::ToSql,
    t: f64,
) -> rusqlite::Result<Result<(), StoreError>> {
    let n = tx.execute(
        &format!(
            "UPDATE jobs SET state = '{}', {column} = ?4, finished_at = ?5, lease_until = NULL
             WHERE id = ?1 AND worker = ?2 AND attempt = ?3 AND state = 'running'",
            state.name()
        ),
        params![lease.job_id, lease.worker, lease.attempt, value, t],
    )?;
    Ok(if n == 1 {
        Ok(())
    } else {
        Err(StoreError::LeaseLost(lease.job_id.clone()))
    })
}

/// Extend the lease if still held; false when it is not.
pub(super) fn fence(
    conn: &Connection,
    lease: &Lease,
    t: f64,
    extend: Duration,
) -> rusqlite::Result<bool> {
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

/// Replace the recorded observables of `job_id` (NaN stored as NULL), stamped with this
/// program's [`crate::analysis::ANALYSIS_VERSION`].
pub(in crate::campaign) fn record_observables(
    tx: &Connection,
    job_id: &str,
    observables: &[(String, f64)],
) -> rusqlite::Result<()> {
    tx.execute(
        "UPDATE jobs SET analysis_version = ?2 WHERE id = ?1",
        params![job_id, crate::analysis::ANALYSIS_VERSION],
    )?;
    tx.execute("DELETE FROM job_observables WHERE job_id = ?1", [job_id])?;
    for (name, v) in observables {
        tx.execute(
            "INSERT INTO job_observables (job_id, name, value) VALUES (?1, ?2, ?3)",
            params![job_id, name, v.is_finite().then_some(*v)],
        )?;
    }
    Ok(())
}

/// The recorded observables of `job_id` by name (a NULL, an undefined measurement, as NaN;
/// empty when none are recorded).
pub(in crate::campaign) fn observables_of(
    conn: &Connection,
    job_id: &str,
) -> rusqlite::Result<BTreeMap<String, f64>> {
    let mut q = conn.prepare_cached("SELECT name, value FROM job_observables WHERE job_id = ?1")?;
    q.query_map([job_id], |r| {
        Ok((
            r.get::<_, String>(0)?,
            r.get::<_, Option<f64>>(1)?.unwrap_or(f64::NAN),
        ))
    })?
    .collect()
}
