//! Planning a campaign into the ledger: how each planned job relates to what the ledger
//! holds ([`PlanClass`], [`PlanReport`]), how a campaign file differs from the current plan
//! ([`PlanDifference`]), the plan's writes (jobs, stages, the campaign's job list, its
//! ensemble), and setting failed jobs back to pending.

use std::collections::BTreeSet;
use std::path::Path;

use rusqlite::{Connection, OptionalExtension, params};

use super::{JobState, Store, StoreError, now, sql_error};
use crate::campaign::plan::PlannedJob;
use crate::campaign::spec::CampaignSpec;

/// How a planned job relates to the ledger.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanClass {
    /// Not in the ledger yet.
    New,
    /// In the ledger, not finished (pending or running).
    Unchanged,
    /// In the ledger and done: left alone.
    Finished,
    /// In the ledger and failed.
    Failed,
}

impl PlanClass {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            PlanClass::New => "new",
            PlanClass::Unchanged => "unchanged",
            PlanClass::Finished => "finished",
            PlanClass::Failed => "failed",
        }
    }
}

/// Result of planning (or of a dry run).
#[derive(Debug, Clone)]
pub struct PlanReport {
    /// (job id, class) in grid order.
    pub jobs: Vec<(String, PlanClass)>,
    /// Jobs the campaign's previous plan listed and this one does not (kept in the ledger,
    /// no longer run).
    pub retired: Vec<String>,
}

impl PlanReport {
    /// Number of jobs in a class.
    pub fn count(&self, c: PlanClass) -> usize {
        self.jobs.iter().filter(|(_, k)| *k == c).count()
    }
}

/// How a campaign file differs from the campaign's current plan in the ledger
/// ([`Store::plan_difference`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanDifference {
    /// Jobs the file describes that the plan does not list.
    pub unplanned: usize,
    /// Jobs the plan lists that the file does not describe.
    pub undescribed: usize,
    /// The model versions of the planned jobs other than this binary's
    /// ([`MODEL_VERSION`](crate::campaign::identity::MODEL_VERSION)), sorted: a ledger
    /// planned by a binary of another model (its jobs have other identities).
    pub other_models: Vec<String>,
}

impl PlanDifference {
    /// Whether the file describes exactly the planned jobs.
    pub fn is_empty(&self) -> bool {
        self.unplanned == 0 && self.undescribed == 0
    }
}

impl Store {
    /// [`Store::classify`] on `conn`: the ledger's connection, or the plan's write
    /// transaction (so that the plan writes what it classified).
    fn classify_in(
        conn: &Connection,
        path: &Path,
        spec: &CampaignSpec,
    ) -> Result<PlanReport, StoreError> {
        let e = sql_error(path);
        let mut jobs = Vec::new();
        let mut planned = BTreeSet::new();
        for j in &spec.jobs {
            let row: Option<(JobState, String)> = conn
                .query_row(
                    "SELECT state, canonical FROM jobs WHERE id = ?1",
                    [&j.identity.id],
                    |r| Ok((r.get(0)?, r.get(1)?)),
                )
                .optional()
                .map_err(e)?;
            let class = match row {
                None => PlanClass::New,
                Some((_, canonical)) if canonical != j.identity.canonical => {
                    return Err(StoreError::Conflict {
                        id: j.identity.id.clone(),
                    });
                }
                Some((state, _)) => match state {
                    JobState::Done => PlanClass::Finished,
                    JobState::Failed => PlanClass::Failed,
                    JobState::Pending | JobState::Running => PlanClass::Unchanged,
                },
            };
            planned.insert(j.identity.id.clone());
            jobs.push((j.identity.id.clone(), class));
        }
        let mut stmt = conn
            .prepare("SELECT job_id FROM campaign_jobs WHERE campaign = ?1 AND active = 1")
            .map_err(e)?;
        let previous: Vec<String> = stmt
            .query_map([&spec.name], |r| r.get(0))
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        // An ensemble's grown realizations are the file's too: planning keeps them, and
        // settling (after the plan) decides which of them the targets keep active.
        let described = spec.described_ids();
        let retired = previous
            .into_iter()
            .filter(|id| !planned.contains(id) && !described.contains(id))
            .collect();
        Ok(PlanReport { jobs, retired })
    }

    /// What planning `spec` would do, without writing.
    pub fn classify(&self, spec: &CampaignSpec) -> Result<PlanReport, StoreError> {
        Self::classify_in(&self.conn, &self.path, spec)
    }

    /// How the campaign's current plan in this ledger differs from `spec`; nothing
    /// ([`PlanDifference::is_empty`]) when the file describes exactly the planned jobs
    /// (comments and formatting do not matter).
    pub fn plan_difference(&self, spec: &CampaignSpec) -> Result<PlanDifference, StoreError> {
        let e = sql_error(&self.path);
        let mut stmt = self
            .conn
            .prepare("SELECT job_id FROM campaign_jobs WHERE campaign = ?1 AND active = 1")
            .map_err(e)?;
        let active: BTreeSet<String> = stmt
            .query_map([&spec.name], |r| r.get(0))
            .map_err(e)?
            .collect::<Result<_, _>>()
            .map_err(e)?;
        let wanted: BTreeSet<String> = spec.jobs.iter().map(|j| j.identity.id.clone()).collect();
        // An ensemble's grown realizations are described by the file too.
        let described = spec.described_ids();
        let ours = crate::campaign::identity::MODEL_VERSION;
        let other_models: Vec<String> = self
            .model_versions(&spec.name)?
            .into_iter()
            .filter(|v| v != ours)
            .collect();
        Ok(PlanDifference {
            unplanned: wanted.difference(&active).count(),
            undescribed: active.difference(&described).count(),
            other_models,
        })
    }

    /// The model versions of the active jobs of `campaign` (from their canonical
    /// parameters), sorted.
    pub fn model_versions(&self, campaign: &str) -> Result<Vec<String>, StoreError> {
        let e = self.sql();
        let mut stmt = self
            .conn
            .prepare(
                "SELECT j.canonical FROM jobs j JOIN campaign_jobs c ON c.job_id = j.id
                 WHERE c.campaign = ?1 AND c.active = 1",
            )
            .map_err(e)?;
        let versions: BTreeSet<String> = stmt
            .query_map([campaign], |r| r.get::<_, String>(0))
            .map_err(e)?
            .filter_map(|c| {
                let c = c.ok()?;
                let line = c
                    .lines()
                    .find_map(|l| l.strip_prefix("model_version=str:"))?;
                serde_json::from_str::<String>(line).ok()
            })
            .collect();
        Ok(versions.into_iter().collect())
    }

    /// Plan `spec`: add new jobs, keep existing ones (finished ones untouched), make the
    /// campaign's job list exactly this plan's. Idempotent.
    pub fn plan(&mut self, spec: &CampaignSpec) -> Result<PlanReport, StoreError> {
        let t = now();
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let report = Self::classify_in(tx, w.path(), spec)?;
        tx.execute(
            "INSERT INTO campaigns (name, spec_path, spec_blake3, planned_at) VALUES (?1, ?2, ?3, ?4)
             ON CONFLICT (name) DO UPDATE SET spec_path = excluded.spec_path,
               spec_blake3 = excluded.spec_blake3, planned_at = excluded.planned_at",
            params![spec.name, spec.source.display().to_string(), spec.source_blake3, t],
        )
        .map_err(e)?;
        tx.execute(
            "UPDATE campaign_jobs SET active = 0 WHERE campaign = ?1",
            [&spec.name],
        )
        .map_err(e)?;
        for (j, (_, class)) in spec.jobs.iter().zip(&report.jobs) {
            insert_job(tx, j, *class, spec, t).map_err(e)?;
            tx.execute(
                "INSERT INTO campaign_jobs (campaign, job_id, active, variant) VALUES (?1, ?2, 1, ?3)
                 ON CONFLICT (campaign, job_id) DO UPDATE SET active = 1, variant = excluded.variant",
                params![spec.name, j.identity.id, j.params.variant],
            )
            .map_err(e)?;
        }
        match &spec.ensemble {
            Some(ens) => {
                tx.execute(
                    "INSERT INTO ensembles (campaign, config_json) VALUES (?1, ?2)
                     ON CONFLICT (campaign) DO UPDATE SET config_json = excluded.config_json",
                    params![
                        spec.name,
                        serde_json::to_string(ens).expect("Ensemble serialises")
                    ],
                )
                .map_err(e)?;
                // Realizations grown before stay the campaign's; settling below decides
                // which of them the (perhaps new) targets keep active.
                for id in spec.described_ids() {
                    tx.execute(
                        "UPDATE campaign_jobs SET active = 1 WHERE campaign = ?1 AND job_id = ?2",
                        params![spec.name, id],
                    )
                    .map_err(e)?;
                }
            }
            None => {
                tx.execute("DELETE FROM ensembles WHERE campaign = ?1", [&spec.name])
                    .map_err(e)?;
            }
        }
        w.commit()?;
        self.settle_ensembles()?;
        Ok(report)
    }

    /// Set failed jobs back to pending (their checkpoints are kept and resumed from).
    pub fn retry_failed(&mut self) -> Result<usize, StoreError> {
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        tx.execute(
            "UPDATE job_stages SET state = 'pending' WHERE state = 'failed'",
            [],
        )
        .map_err(e)?;
        let n = tx
            .execute(
                "UPDATE jobs SET state = 'pending', error = NULL, worker = NULL WHERE state = 'failed'",
                [],
            )
            .map_err(e)?;
        w.commit()?;
        Ok(n)
    }
}

/// Insert job `j` (and its stages) unless a job of its id exists. Its `[[variant]]` label is
/// not stored with it: that is the planning campaign's (campaign_jobs.variant).
pub(in crate::campaign) fn insert_planned_job(
    tx: &Connection,
    j: &PlannedJob,
    every: i64,
    keep: i64,
    t: f64,
) -> rusqlite::Result<()> {
    let mut params = j.params.clone();
    params.variant.clear();
    let json = serde_json::to_string(&params).expect("JobParams serialises");
    let n = tx.execute(
        "INSERT INTO jobs (id, canonical, params_json, ckpt_every, ckpt_keep, created_at)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6) ON CONFLICT (id) DO NOTHING",
        params![j.identity.id, j.identity.canonical, json, every, keep, t],
    )?;
    if n == 1 {
        for (ord, s) in j.params.stages.iter().enumerate() {
            tx.execute(
                "INSERT INTO job_stages (job_id, ord, stage) VALUES (?1, ?2, ?3)",
                params![j.identity.id, ord as i64, s.name()],
            )?;
        }
    }
    Ok(())
}

fn insert_job(
    tx: &Connection,
    j: &PlannedJob,
    class: PlanClass,
    spec: &CampaignSpec,
    t: f64,
) -> rusqlite::Result<()> {
    match class {
        PlanClass::New => {
            insert_planned_job(
                tx,
                j,
                spec.checkpoint_every as i64,
                spec.checkpoint_keep as i64,
                t,
            )?;
        }
        PlanClass::Unchanged | PlanClass::Failed => {
            // Checkpoint policy may change between plans; it does not change results.
            tx.execute(
                "UPDATE jobs SET ckpt_every = ?2, ckpt_keep = ?3 WHERE id = ?1",
                params![
                    j.identity.id,
                    spec.checkpoint_every as i64,
                    spec.checkpoint_keep
                ],
            )?;
        }
        PlanClass::Finished => {}
    }
    Ok(())
}
