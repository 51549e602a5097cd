//! Planning a campaign into the ledger: how each planned job relates to what the ledger
//! holds ([`PlanClass`], [`PlanReport`]), how a campaign file differs from the current plan
//! ([`PlanDifference`]), the plan's writes (jobs, stages, the campaign's job list, its
//! ensemble), what a plan recorded of its campaign (its file, its model versions), and
//! setting failed jobs back to pending.

use std::collections::BTreeSet;
use std::path::Path;

use rusqlite::{Connection, OptionalExtension, params};

use super::{JobState, Store, StoreError, now, select_rows, sql_error};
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
    /// Settings that change what runs, as `key: <plan's value> in the plan, <file's> in
    /// the file` (the `[ensemble]` settings; the `[checkpoint]` settings of the unfinished
    /// jobs), in key order.
    pub settings: Vec<String>,
    /// Whether the campaign is planned in this ledger at all (if not, every other field
    /// says nothing about an edit).
    pub planned: bool,
}

impl PlanDifference {
    /// Whether the file describes exactly the planned jobs, with the planned settings.
    pub fn is_empty(&self) -> bool {
        self.unplanned == 0 && self.undescribed == 0 && self.settings.is_empty()
    }
}

/// `key: a in the plan, b in the file` for every field of the JSON objects `plan` and
/// `file` (keys prefixed by `table`) that differs.
fn differing_fields(
    table: &str,
    plan: &serde_json::Value,
    file: &serde_json::Value,
    out: &mut Vec<String>,
) {
    let empty = serde_json::Map::new();
    let (p, f) = (
        plan.as_object().unwrap_or(&empty),
        file.as_object().unwrap_or(&empty),
    );
    let keys: BTreeSet<&String> = p.keys().chain(f.keys()).collect();
    for k in keys {
        let (a, b) = (p.get(k), f.get(k));
        if a != b {
            let text = |v: Option<&serde_json::Value>| {
                v.map_or("nothing".to_string(), |v| v.to_string().replace('"', ""))
            };
            out.push(format!(
                "{table}{k}: {} in the plan, {} in the file",
                text(a),
                text(b)
            ));
        }
    }
}

/// The ids of the jobs `campaign`'s latest plan lists (`campaign_jobs.active`), on `conn`
/// (the ledger at `path`).
fn active_job_ids(
    conn: &Connection,
    path: &Path,
    campaign: &str,
) -> Result<Vec<String>, StoreError> {
    select_rows(
        conn,
        path,
        "SELECT job_id FROM campaign_jobs WHERE campaign = ?1 AND active = 1",
        [campaign],
        |r| r.get(0),
    )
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
        let previous = active_job_ids(conn, path, &spec.name)?;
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
        let active: BTreeSet<String> = active_job_ids(&self.conn, &self.path, &spec.name)?
            .into_iter()
            .collect();
        // An adaptive series' values not run yet are described, not planned.
        let later = if self.schema_version()? >= 7 {
            super::series::inactive_values(&self.conn, &spec.name).map_err(e)?
        } else {
            Vec::new()
        };
        let wanted: BTreeSet<String> = spec
            .jobs
            .iter()
            .filter(|j| !later.contains(&j.params.variant))
            .map(|j| j.identity.id.clone())
            .collect();
        // An ensemble's grown realizations are described by the file too.
        let described = spec.described_ids();
        let ours = crate::campaign::identity::MODEL_VERSION;
        let other_models: Vec<String> = self
            .model_versions(&spec.name)?
            .into_iter()
            .filter(|v| v != ours)
            .collect();
        let planned: bool = self
            .conn
            .query_row(
                "SELECT EXISTS (SELECT 1 FROM campaigns WHERE name = ?1)",
                [&spec.name],
                |r| r.get(0),
            )
            .map_err(e)?;
        let mut settings = Vec::new();
        if planned {
            let plan_ens: Option<String> = self
                .conn
                .query_row(
                    "SELECT config_json FROM ensembles WHERE campaign = ?1",
                    [&spec.name],
                    |r| r.get(0),
                )
                .optional()
                .map_err(e)?;
            let plan_ens = plan_ens
                .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
                .unwrap_or(serde_json::Value::Null);
            let file_ens = spec.ensemble.as_ref().map_or(serde_json::Value::Null, |x| {
                serde_json::to_value(x).expect("Ensemble serialises")
            });
            match (plan_ens.is_null(), file_ens.is_null()) {
                (true, true) => {}
                (false, true) => settings.push(
                    "[ensemble]: a table in the plan, none in the file (fixed realizations)"
                        .to_string(),
                ),
                (true, false) => settings.push(
                    "[ensemble]: none in the plan (fixed realizations), a table in the file"
                        .to_string(),
                ),
                (false, false) => {
                    differing_fields("[ensemble] ", &plan_ens, &file_ens, &mut settings)
                }
            }
            // The checkpoint settings of the jobs still to run (a finished job keeps those
            // it ran with).
            let mut stmt = self
                .conn
                .prepare(
                    "SELECT DISTINCT j.ckpt_every, j.ckpt_keep FROM jobs j
                     JOIN campaign_jobs c ON c.job_id = j.id
                     WHERE c.campaign = ?1 AND c.active = 1 AND j.state <> 'done'
                     ORDER BY j.ckpt_every, j.ckpt_keep",
                )
                .map_err(e)?;
            let planned_ckpt: Vec<(i64, i64)> = stmt
                .query_map([&spec.name], |r| Ok((r.get(0)?, r.get(1)?)))
                .map_err(e)?
                .collect::<Result<_, _>>()
                .map_err(e)?;
            let file_every = i64::try_from(spec.checkpoint_every).unwrap_or(i64::MAX);
            let list = |v: Vec<i64>| {
                v.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let every: BTreeSet<i64> = planned_ckpt.iter().map(|c| c.0).collect();
            let keep: BTreeSet<i64> = planned_ckpt.iter().map(|c| c.1).collect();
            if every.iter().any(|&x| x != file_every) {
                settings.push(format!(
                    "[checkpoint] every_steps: {} in the plan, {} in the file",
                    list(every.into_iter().collect()),
                    spec.checkpoint_every
                ));
            }
            if keep.iter().any(|&x| x != spec.checkpoint_keep as i64) {
                settings.push(format!(
                    "[checkpoint] keep: {} in the plan, {} in the file",
                    list(keep.into_iter().collect()),
                    spec.checkpoint_keep
                ));
            }
        }
        Ok(PlanDifference {
            unplanned: wanted.difference(&active).count(),
            undescribed: active.difference(&described).count(),
            other_models,
            settings,
            planned,
        })
    }

    /// The model versions of the active jobs of `campaign` (from their canonical
    /// parameters), sorted.
    pub fn model_versions(&self, campaign: &str) -> Result<Vec<String>, StoreError> {
        // A row that cannot be read is the ledger's error, as in every other read; a
        // canonical text without a readable version line names no version.
        let canonical = self.rows(
            "SELECT j.canonical FROM jobs j JOIN campaign_jobs c ON c.job_id = j.id
             WHERE c.campaign = ?1 AND c.active = 1",
            [campaign],
            |r| r.get::<_, String>(0),
        )?;
        let versions: BTreeSet<String> = canonical
            .iter()
            .filter_map(|c| {
                let line = c
                    .lines()
                    .find_map(|l| l.strip_prefix("model_version=str:"))?;
                serde_json::from_str::<String>(line).ok()
            })
            .collect();
        Ok(versions.into_iter().collect())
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
        // An adaptive series plans the values it runs; the others wait with it.
        let series_values =
            super::series::planned_values(tx, &spec.name, spec.series.as_ref()).map_err(e)?;
        let later: Vec<&str> = match (&spec.series, series_values) {
            (Some(s), Some(a)) => s.names[a..].iter().map(String::as_str).collect(),
            _ => Vec::new(),
        };
        let mut pending = Vec::new();
        for (j, (_, class)) in spec.jobs.iter().zip(&report.jobs) {
            if later.contains(&j.params.variant.as_str()) {
                pending.push(j.params.clone());
                continue;
            }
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
        super::series::plan_series(
            tx,
            &spec.name,
            spec.series.as_ref(),
            series_values,
            pending,
            spec.checkpoint_every as i64,
            spec.checkpoint_keep as i64,
        )
        .map_err(e)?;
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
        super::stages::register_job_stages(tx, &j.identity.id, &j.params)?;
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
