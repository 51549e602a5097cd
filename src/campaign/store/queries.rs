//! Reads: the ledger's [`Status`] (two queries), the jobs of a campaign's current plan
//! ([`CampaignJob`], for reports) and every job in planning order ([`JobSummary`], for
//! redo and tests); a job's row as submissions and ensembles read it ([`JobRow`]), and a
//! job's state.

use std::collections::BTreeMap;
use std::path::Path;

use rusqlite::{Connection, Row};

use super::{JobState, Store, StoreError, now, params_of};
use crate::campaign::job::JobParams;
use crate::sim::StageKind;

/// Status of the ledger, from [`Store::status`].
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Status {
    /// Ledger file.
    pub ledger: String,
    /// Job counts by state (pending, running, done, failed; `retired` for jobs no current plan lists).
    pub jobs: BTreeMap<String, u64>,
    /// Per stage (pipeline order): counts by state.
    pub stages: Vec<StageCounts>,
    /// Running jobs.
    pub running: Vec<RunningJob>,
    /// Failed jobs.
    pub failed: Vec<FailedJob>,
    /// Pending jobs that a fault of the machine stopped (a full disk, an I/O error): not
    /// failed, retried by the next run; `error` is the last fault (`stage` is null).
    pub faulted: Vec<FailedJob>,
    /// Wall-clock seconds from the first start to the last end of a finished stage of the
    /// current plans' jobs: the campaign's elapsed time so far, pauses and interruptions
    /// included (None before any stage finished).
    pub span_s: Option<f64>,
    /// Wall-clock seconds in which at least one job of the current plans computed work that
    /// reached a checkpoint ([`active_seconds`] of the checkpoint records): the span without
    /// the interruptions and pauses (None before the first checkpoint). Local workers only:
    /// a Slurm task's records carry the time `campaign collect` merged them, so jobs ever
    /// submitted to Slurm are left out (Slurm reports their elapsed times).
    pub active_s: Option<f64>,
}

impl Status {
    /// Jobs of the current plans in `state`.
    pub fn count(&self, state: JobState) -> u64 {
        self.jobs.get(state.name()).copied().unwrap_or(0)
    }

    /// Jobs no current plan lists.
    pub fn retired(&self) -> u64 {
        self.jobs.get("retired").copied().unwrap_or(0)
    }
}

/// A gap between two consecutive checkpoint records of one job counts as an interruption
/// (the job was not computing) when it is longer than this many times the job's median
/// gap, and at least [`ACTIVE_GAP_FLOOR_S`].
pub const ACTIVE_GAP_FACTOR: f64 = 10.0;

/// The shortest gap between two checkpoint records of a job that can count as an
/// interruption, s.
pub const ACTIVE_GAP_FLOOR_S: f64 = 60.0;

/// Wall-clock seconds in which at least one job computed, from the times its checkpoints
/// were recorded: `records` are (job, time s) sorted by job, then time. For each job, the
/// interval between two consecutive records counts unless it is an interruption (longer
/// than [`ACTIVE_GAP_FACTOR`] times the job's median interval and than
/// [`ACTIVE_GAP_FLOOR_S`]: a killed or paused worker, the time between two sessions); the
/// result is the length of the union of all jobs' intervals, so concurrent workers count
/// once. Work lost after a job's last checkpoint is not counted. None without records.
pub fn active_seconds<J: PartialEq>(records: &[(J, f64)]) -> Option<f64> {
    if records.is_empty() {
        return None;
    }
    let mut kept: Vec<(f64, f64)> = Vec::new();
    for job in records.chunk_by(|a, b| a.0 == b.0) {
        let mut gaps: Vec<f64> = job.windows(2).map(|w| w[1].1 - w[0].1).collect();
        if gaps.is_empty() {
            continue;
        }
        gaps.sort_by(f64::total_cmp);
        let limit = (ACTIVE_GAP_FACTOR * gaps[gaps.len() / 2]).max(ACTIVE_GAP_FLOOR_S);
        kept.extend(
            job.windows(2)
                .map(|w| (w[0].1, w[1].1))
                .filter(|(a, b)| b - a <= limit),
        );
    }
    kept.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut total = 0.0;
    let mut cur: Option<(f64, f64)> = None;
    for (a, b) in kept {
        cur = match cur {
            Some((s, e)) if a <= e => Some((s, e.max(b))),
            Some((s, e)) => {
                total += e - s;
                Some((a, b))
            }
            None => Some((a, b)),
        };
    }
    if let Some((s, e)) = cur {
        total += e - s;
    }
    Some(total)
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
    /// Of the finished, those a job took from another job with the same stage identity
    /// instead of computing them (stages addressed by content).
    pub reused: u64,
    /// Wall-clock seconds of the finished ones computed here (not the reused), summed: each
    /// from its first start to its end, so a stage that was interrupted and resumed counts
    /// the time between too.
    pub done_wall_s: f64,
}

/// A running job.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunningJob {
    /// Job id.
    pub id: String,
    /// Current stage (None between stages).
    pub stage: Option<String>,
    /// Steps of the current stage done (as of the last heartbeat).
    pub step: Option<u64>,
    /// Steps of the current stage in all.
    pub steps_total: Option<u64>,
    /// Stage steps per second of wall time, as the worker last reported it.
    pub rate: Option<f64>,
    /// Worker that holds the job, `host:pid:n` (n: its number in that process).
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

/// Every job's [`JobSummary`] columns, in planning order.
const JOB_SUMMARIES: &str = "SELECT id, state, attempt, final_content_hash FROM jobs ORDER BY seq";

/// A job as listed by [`Store::job_summaries`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JobSummary {
    /// Job id.
    pub id: String,
    /// State.
    pub state: JobState,
    /// Claims so far.
    pub attempt: i64,
    /// Content hash of the final state (done jobs; kept while a job is redone).
    pub final_hash: Option<String>,
}

/// A job of a campaign's current plan, as listed by [`Store::campaign_jobs`].
#[derive(Debug, Clone)]
pub struct CampaignJob {
    /// Job id.
    pub id: String,
    /// Parameters.
    pub params: JobParams,
    /// State.
    pub state: JobState,
    /// Content hash of the final state (done jobs; kept while a job is redone).
    pub final_hash: Option<String>,
}

impl Store {
    /// Names of the campaigns planned into this ledger, sorted.
    pub fn campaign_names(&self) -> Result<Vec<String>, StoreError> {
        self.rows("SELECT name FROM campaigns ORDER BY name", [], |r| r.get(0))
    }

    /// The jobs the latest plan of `campaign` lists, grid points sorted. `params.variant` is
    /// the label this campaign gives the job (campaign_jobs.variant), whatever the
    /// parameters stored with the job say: a job shared by two campaigns may carry a label
    /// in one and none in the other.
    pub fn campaign_jobs(&self, campaign: &str) -> Result<Vec<CampaignJob>, StoreError> {
        let rows: Vec<(String, String, JobState, Option<String>, String)> = self.rows(
            "SELECT j.id, j.params_json, j.state, j.final_content_hash, c.variant FROM jobs j
             JOIN campaign_jobs c ON c.job_id = j.id
             WHERE c.campaign = ?1 AND c.active = 1 ORDER BY j.seq",
            [campaign],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
        )?;
        let mut jobs = rows
            .into_iter()
            .map(|(id, json, state, final_hash, variant)| {
                let mut params = params_of(&self.path, &id, &json)?;
                params.variant = variant;
                Ok(CampaignJob {
                    id,
                    params,
                    state,
                    final_hash,
                })
            })
            .collect::<Result<Vec<CampaignJob>, StoreError>>()?;
        // Grid points sorted (seed density, then cone angle, ascending), realizations in
        // order within each; jobs of several variants at one point and realization stay in
        // planning order. So the order is a function of the jobs alone: not of the planning
        // history (a grid extended and re-planned, a ledger shared with another campaign
        // that planned some of the jobs first), nor of when an adaptive point grew.
        jobs.sort_by(
            |CampaignJob { params: a, .. }, CampaignJob { params: b, .. }| {
                a.seed_density_per_um2
                    .total_cmp(&b.seed_density_per_um2)
                    .then(a.cone_angle_deg.total_cmp(&b.cone_angle_deg))
                    .then(a.realization.cmp(&b.realization))
            },
        );
        Ok(jobs)
    }

    /// How many jobs the current plans list (the retired ones excluded): what `status`
    /// counts, in one cheap query.
    pub fn planned_jobs(&self) -> Result<u64, StoreError> {
        self.conn
            .query_row(
                "SELECT COUNT(DISTINCT job_id) FROM campaign_jobs WHERE active = 1",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n as u64)
            .map_err(self.sql())
    }

    /// Every job, in planning order.
    pub fn job_summaries(&self) -> Result<Vec<JobSummary>, StoreError> {
        self.rows(JOB_SUMMARIES, [], |r| {
            Ok(JobSummary {
                id: r.get(0)?,
                state: r.get(1)?,
                attempt: r.get(2)?,
                final_hash: r.get(3)?,
            })
        })
    }

    /// Ledger status, from two SQL queries (counts, running and failed jobs, timing; the
    /// checkpoint records for [`Status::active_s`]).
    pub fn status(&self) -> Result<Status, StoreError> {
        let mut stmt = self.prepare_status()?;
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
        let (mut first, mut last) = (f64::INFINITY, f64::NEG_INFINITY);
        while let Some(r) = rows.next().map_err(self.sql())? {
            let kind: String = r.get(0).map_err(self.sql())?;
            match kind.as_str() {
                "stage" => {
                    let stage: String = r.get(1).map_err(self.sql())?;
                    let state: JobState = r.get(2).map_err(self.sql())?;
                    let n: i64 = r.get(3).map_err(self.sql())?;
                    if let Some(i) = stage_index(&stage) {
                        seen[i] = true;
                        let c = &mut stages[i];
                        match state {
                            JobState::Pending => c.pending += n as u64,
                            JobState::Running => c.running += n as u64,
                            JobState::Done => c.done += n as u64,
                            JobState::Failed => c.failed += n as u64,
                        }
                    }
                }
                "job" => {
                    let state: String = r.get(1).map_err(self.sql())?;
                    let n: i64 = r.get(3).map_err(self.sql())?;
                    st.jobs.insert(state, n as u64);
                }
                "running" => st.running.push(self.running_job(r)?),
                "reused" => {
                    let stage: String = r.get(1).map_err(self.sql())?;
                    let n: i64 = r.get(3).map_err(self.sql())?;
                    if let Some(i) = stage_index(&stage) {
                        stages[i].reused = n as u64;
                    }
                }
                "timing" => {
                    let stage: String = r.get(1).map_err(self.sql())?;
                    let wall: f64 = r.get(6).map_err(self.sql())?;
                    first = first.min(r.get(8).map_err(self.sql())?);
                    last = last.max(r.get(9).map_err(self.sql())?);
                    if let Some(i) = stage_index(&stage) {
                        stages[i].done_wall_s = wall;
                    }
                }
                other => {
                    let job = self.failed_job(r)?;
                    if other == "faulted" {
                        st.faulted.push(job);
                    } else {
                        st.failed.push(job);
                    }
                }
            }
        }
        st.span_s = (last >= first).then_some(last - first);
        drop(rows);
        st.active_s = active_seconds(&self.active_checkpoint_records()?);
        st.stages = stages
            .into_iter()
            .zip(seen)
            .filter(|(_, s)| *s)
            .map(|(c, _)| c)
            .collect();
        for s in JobState::ALL {
            st.jobs.entry(s.name().to_string()).or_insert(0);
        }
        Ok(st)
    }

    /// The status query ([`STATUS_SQL`]), prepared with or without the reused-stage rows
    /// as the ledger's schema has them.
    fn prepare_status(&self) -> Result<rusqlite::Statement<'_>, StoreError> {
        // A ledger before schema 7 has no job_stages.reused_from: the query without it
        // (asked only then, so that status stays two statements).
        match self
            .conn
            .prepare(&STATUS_SQL.replace("{REUSED}", STATUS_REUSED_SQL))
        {
            Ok(s) => Ok(s),
            Err(_) if self.schema_version()? < 7 => self
                .conn
                .prepare(&STATUS_SQL.replace("{REUSED}", ""))
                .map_err(self.sql()),
            Err(e) => Err(self.sql()(e)),
        }
    }

    /// A `running` row of the status query as a [`RunningJob`].
    fn running_job(&self, r: &Row) -> Result<RunningJob, StoreError> {
        Ok(RunningJob {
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
        })
    }

    /// A `failed` or `faulted` row of the status query as a [`FailedJob`].
    fn failed_job(&self, r: &Row) -> Result<FailedJob, StoreError> {
        Ok(FailedJob {
            id: r.get(1).map_err(self.sql())?,
            stage: r.get(2).map_err(self.sql())?,
            error: r
                .get::<_, Option<String>>(9)
                .map_err(self.sql())?
                .unwrap_or_default(),
        })
    }

    /// The checkpoint records (job id, created at in s) of the current plans' jobs never
    /// submitted to Slurm, by job and time: what [`active_seconds`] reads.
    fn active_checkpoint_records(&self) -> Result<Vec<(String, f64)>, StoreError> {
        self.rows(
            "SELECT c.job_id, c.created_at FROM checkpoints c
              WHERE c.job_id IN (SELECT job_id FROM campaign_jobs WHERE active = 1)
                AND c.job_id NOT IN (SELECT job_id FROM slurm_tasks)
              ORDER BY c.job_id, c.created_at",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
    }
}

/// Position of a stage, by name, in [`StageKind::ALL`] (None for a name not there).
fn stage_index(stage: &str) -> Option<usize> {
    StageKind::ALL.iter().position(|k| k.name() == stage)
}

/// The status query, one row a fact (`kind`: stage counts, job counts, running, failed
/// and faulted jobs, reused stages, stage timing); `{REUSED}` takes [`STATUS_REUSED_SQL`]
/// or nothing, `?1` is now (s).
const STATUS_SQL: &str = "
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
              FROM jobs j WHERE j.state = 'failed'
            UNION ALL
            SELECT 'faulted', j.id, NULL, NULL, NULL, NULL, NULL, NULL, NULL, j.error
              FROM jobs j WHERE j.state = 'pending' AND j.error IS NOT NULL
               AND j.id IN (SELECT job_id FROM active)
            UNION ALL{REUSED}
            SELECT 'timing', s.stage, NULL, COUNT(*), NULL, NULL,
                   SUM(s.finished_at - s.started_at), NULL, MIN(s.started_at), MAX(s.finished_at)
              FROM job_stages s JOIN active ON active.job_id = s.job_id
             WHERE s.state = 'done' AND s.started_at IS NOT NULL AND s.finished_at IS NOT NULL
             GROUP BY s.stage";

/// Stages reused from other jobs: schema 7 on (status reads older ledgers as they are).
const STATUS_REUSED_SQL: &str = "
            SELECT 'reused', s.stage, NULL, COUNT(*), NULL, NULL, NULL, NULL, NULL, NULL
              FROM job_stages s JOIN active ON active.job_id = s.job_id
             WHERE s.reused_from IS NOT NULL
             GROUP BY s.stage
            UNION ALL";

/// A job's row as a submission and the ensemble rule read it: the columns
/// `j.id, j.params_json, j.state, j.ckpt_every, j.ckpt_keep`, in that order, first in the
/// query ([`JobRow::from_row`]).
#[derive(Debug, Clone)]
pub(in crate::campaign) struct JobRow {
    /// Job id.
    pub id: String,
    /// Its parameters as stored (decoded by [`JobRow::params`]).
    pub params_json: String,
    /// State.
    pub state: JobState,
    /// Checkpoint interval, steps (as stored).
    pub ckpt_every: i64,
    /// Mid-stage checkpoints kept (as stored).
    pub ckpt_keep: i64,
}

impl JobRow {
    /// The row from a query's first five columns (see [`JobRow`]).
    pub fn from_row(r: &Row<'_>) -> rusqlite::Result<JobRow> {
        Ok(JobRow {
            id: r.get(0)?,
            params_json: r.get(1)?,
            state: r.get(2)?,
            ckpt_every: r.get(3)?,
            ckpt_keep: r.get(4)?,
        })
    }

    /// The job's parameters, decoded ([`StoreError::BadRow`] on the ledger at `path` when
    /// they do not decode).
    pub fn params(&self, path: &Path) -> Result<JobParams, StoreError> {
        params_of(path, &self.id, &self.params_json)
    }
}

/// The state of job `job_id` (an error when there is no such job).
pub(in crate::campaign) fn job_state(
    conn: &Connection,
    job_id: &str,
) -> rusqlite::Result<JobState> {
    conn.query_row("SELECT state FROM jobs WHERE id = ?1", [job_id], |r| {
        r.get(0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every(job: &'static str, t0: f64, dt: f64, n: usize) -> Vec<(&'static str, f64)> {
        (0..n).map(|i| (job, t0 + dt * i as f64)).collect()
    }

    #[test]
    fn active_time_is_the_union_of_the_jobs_intervals_without_interruptions() {
        assert_eq!(active_seconds::<&str>(&[]), None);
        // One record: nothing measured between records.
        assert_eq!(active_seconds(&[("a", 5.0)]), Some(0.0));
        // Job a: records every 2 s from 0 to 100, then killed, resumed 1000 s later for
        // another 50 s; job b, concurrent, every 3 s from 50 to 200.
        let mut r = every("a", 0.0, 2.0, 51);
        r.extend(every("a", 1100.0, 2.0, 26));
        r.extend(every("b", 50.0, 3.0, 51));
        let active = active_seconds(&r).unwrap();
        // Union: [0, 200] (a's first part and b overlap) and [1100, 1150].
        assert!((active - 250.0).abs() < 1e-9, "{active}");
        // A gap below the floor is work, whatever the job's usual interval (a slow stage).
        let slow = [("c", 0.0), ("c", 1.0), ("c", 2.0), ("c", 50.0)];
        assert_eq!(active_seconds(&slow), Some(50.0));
        // Sparse checkpoints: a job whose records are 10 min apart is computing between
        // them; a gap of ten times its median is an interruption.
        let mut sparse = every("d", 0.0, 600.0, 5);
        sparse.push(("d", 2400.0 + 6001.0));
        assert_eq!(active_seconds(&sparse), Some(2400.0));
    }

    /// SQLite's trace of every statement started on `store`'s connection, counted.
    fn count_statements<T>(store: &Store, f: impl FnOnce() -> T) -> (T, usize) {
        use std::ffi::{c_int, c_uint, c_void};
        use std::sync::atomic::{AtomicUsize, Ordering};
        unsafe extern "C" fn on_statement(
            _event: c_uint,
            ctx: *mut c_void,
            _stmt: *mut c_void,
            _sql: *mut c_void,
        ) -> c_int {
            // SAFETY: ctx is the counter below, alive until the trace is removed.
            unsafe { (*(ctx as *const AtomicUsize)).fetch_add(1, Ordering::Relaxed) };
            0
        }
        let n = AtomicUsize::new(0);
        let ctx = &n as *const AtomicUsize as *mut c_void;
        // SAFETY: the callback only touches the counter, and the trace is removed before
        // the counter goes out of scope.
        unsafe {
            let db = store.conn.handle();
            rusqlite::ffi::sqlite3_trace_v2(
                db,
                rusqlite::ffi::SQLITE_TRACE_STMT,
                Some(on_statement),
                ctx,
            );
            let out = f();
            rusqlite::ffi::sqlite3_trace_v2(db, 0, None, std::ptr::null_mut());
            (out, n.load(Ordering::Relaxed))
        }
    }

    /// `status` reads the ledger in two statements however many jobs and stages it holds
    /// (the job and stage counts, the running and failed jobs and the stage times in one,
    /// the checkpoint records of the active time in the other), counted by SQLite's trace
    /// of every statement it starts (a statement per job would show as more).
    #[test]
    fn status_reads_the_ledger_in_two_statements() {
        use crate::campaign::CampaignSpec;
        use std::time::Duration;
        let text = r#"
[campaign]
name = "count"
[grid]
seed_density_per_um2 = [50, 25, 30]
cone_angle = ["pi/3", "pi/4"]
realizations = 2
[turf]
n_tubes = 4
elements_per_tube = 6
element_length_um = 0.1
walk_step_um = 1.0
[relax]
time_us = 0.05
[compress]
speed_um_per_us = 1.0
[checkpoint]
every_steps = 16
[report]
wants = ["sigma_b"]
"#;
        let spec = CampaignSpec::from_str_named(text, std::path::Path::new("count.toml"))
            .expect("valid campaign");
        let dir = tempfile::tempdir().unwrap();
        let mut store = Store::open(&dir.path().join("l.sqlite")).unwrap();
        store.plan(&spec).unwrap();
        let (st, n) = count_statements(&store, || store.status().unwrap());
        assert_eq!(st.jobs["pending"], 12);
        assert_eq!(n, 2, "statements of status over 12 pending jobs");
        // A failed job and a running one add rows, not statements.
        let lease = Duration::from_secs(30);
        for _ in 0..2 {
            let c = store.claim("w", lease, "fake").unwrap().unwrap();
            store.stage_started(&c.lease, lease, 0, 0, 0).unwrap();
            if store.status().unwrap().jobs["failed"] == 0 {
                store.job_failed(&c.lease, "boom").unwrap();
            }
        }
        let (st, n) = count_statements(&store, || store.status().unwrap());
        assert_eq!((st.failed.len(), st.running.len()), (1, 1));
        assert_eq!(n, 2, "statements of status with a failed and a running job");
    }
}
