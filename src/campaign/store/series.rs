//! Adaptive series in the ledger (table `series`, schema 7): the plan writes a campaign's
//! adaptive `[series]` with its first two values planned (the others' jobs kept with the
//! series, made when their value runs); [`Store::settle_series`] applies [`crate::campaign::series::neighbours`]
//! once the values run so far have finished, activating the next value or recording the
//! one that converged.

use std::collections::BTreeMap;

use rusqlite::{Connection, OptionalExtension, params};

use super::{Store, StoreError, now, select_rows, sql_error};
use crate::campaign::identity;
use crate::campaign::job::JobParams;
use crate::campaign::plan::PlannedJob;
use crate::campaign::series::{Check, Results, neighbours};
use crate::campaign::spec::Series;

/// Where an adaptive series stands ([`Store::series_state`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SeriesState {
    /// The series as planned.
    pub config: Series,
    /// Values run so far (the first `active_values` of `config.names`).
    pub active_values: usize,
    /// `running`, `converged` or `exhausted` (every value run, none converged).
    pub state: String,
    /// The value (variant name) that converged.
    pub converged: Option<String>,
    /// The last comparison of neighbours.
    pub checks: Vec<Check>,
}

/// How many values of `campaign`'s adaptive `series` the plan runs: as many as the ledger
/// runs already when it has the same series, else the first two. None: no adaptive series.
pub(super) fn planned_values(
    tx: &Connection,
    campaign: &str,
    series: Option<&Series>,
) -> rusqlite::Result<Option<usize>> {
    let Some(s) = series.filter(|s| s.adaptive()) else {
        return Ok(None);
    };
    let json = serde_json::to_string(s).expect("Series serialises");
    let kept: Option<i64> = tx
        .query_row(
            "SELECT active_values FROM series WHERE campaign = ?1 AND config_json = ?2",
            params![campaign, json],
            |r| r.get(0),
        )
        .optional()?;
    Ok(Some(
        kept.map_or(2, |a| a.max(2) as usize).min(s.names.len()),
    ))
}

/// The jobs of the values an adaptive series has not run yet, kept with the series until
/// it runs them (so that they are no job of the ledger before: `status` would count them
/// as retired).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Pending {
    every: i64,
    keep: i64,
    jobs: Vec<JobParams>,
}

/// Write `campaign`'s adaptive series (plan) with `active` values run and the jobs of the
/// others (`pending`); no adaptive series: the row goes.
pub(super) fn plan_series(
    tx: &Connection,
    campaign: &str,
    series: Option<&Series>,
    active: Option<usize>,
    pending: Vec<JobParams>,
    every: i64,
    keep: i64,
) -> rusqlite::Result<()> {
    let (Some(s), Some(active)) = (series.filter(|s| s.adaptive()), active) else {
        tx.execute("DELETE FROM series WHERE campaign = ?1", [campaign])?;
        return Ok(());
    };
    let json = serde_json::to_string(s).expect("Series serialises");
    let pending = serde_json::to_string(&Pending {
        every,
        keep,
        jobs: pending,
    })
    .expect("jobs serialise");
    tx.execute(
        "INSERT INTO series (campaign, config_json, active_values, state, pending_json)
         VALUES (?1, ?2, ?3, 'running', ?4)
         ON CONFLICT (campaign) DO UPDATE SET active_values = excluded.active_values,
           pending_json = excluded.pending_json,
           state = CASE WHEN config_json = excluded.config_json THEN state ELSE 'running' END,
           converged = CASE WHEN config_json = excluded.config_json THEN converged ELSE NULL END,
           evaluation_json = CASE WHEN config_json = excluded.config_json THEN evaluation_json ELSE NULL END,
           config_json = excluded.config_json",
        params![campaign, json, active as i64, pending],
    )?;
    Ok(())
}

/// Make the jobs of value `name` of `campaign`'s series (kept pending with it) and put
/// them in the campaign's plan.
fn activate(tx: &Connection, campaign: &str, name: &str, t: f64) -> rusqlite::Result<()> {
    let json: Option<String> = tx.query_row(
        "SELECT pending_json FROM series WHERE campaign = ?1",
        [campaign],
        |r| r.get(0),
    )?;
    let Some(p) = json.and_then(|j| serde_json::from_str::<Pending>(&j).ok()) else {
        return Ok(());
    };
    for params in p.jobs.iter().filter(|j| j.variant == name) {
        let job = PlannedJob {
            identity: identity::identity(params),
            params: params.clone(),
        };
        super::plan::insert_planned_job(tx, &job, p.every, p.keep, t)?;
        tx.execute(
            "INSERT INTO campaign_jobs (campaign, job_id, active, variant) VALUES (?1, ?2, 1, ?3)
             ON CONFLICT (campaign, job_id) DO UPDATE SET active = 1, variant = excluded.variant",
            params![campaign, job.identity.id, name],
        )?;
    }
    Ok(())
}

/// The variant names of `campaign`'s values not run yet (empty without an adaptive series).
pub(super) fn inactive_values(conn: &Connection, campaign: &str) -> rusqlite::Result<Vec<String>> {
    let row: Option<(String, i64)> = conn
        .query_row(
            "SELECT config_json, active_values FROM series WHERE campaign = ?1",
            [campaign],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )
        .optional()?;
    Ok(row
        .and_then(|(j, a)| {
            let s: Series = serde_json::from_str(&j).ok()?;
            Some(s.names.into_iter().skip(a.max(0) as usize).collect())
        })
        .unwrap_or_default())
}

/// Results of `campaign`'s jobs by variant; None when a job of one of `names` is not
/// finished.
fn results(
    tx: &Connection,
    campaign: &str,
    names: &[String],
) -> rusqlite::Result<Option<BTreeMap<String, Results>>> {
    let rows: Vec<(String, String, String, String)> = {
        let mut q = tx.prepare(
            "SELECT c.variant, j.id, j.state, j.params_json FROM campaign_jobs c
               JOIN jobs j ON j.id = c.job_id WHERE c.campaign = ?1 ORDER BY j.seq",
        )?;
        q.query_map([campaign], |r| {
            Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?))
        })?
        .collect::<Result<_, _>>()?
    };
    let mut out: BTreeMap<String, Results> = BTreeMap::new();
    for (variant, id, state, json) in rows {
        if !names.contains(&variant) {
            continue;
        }
        if state != "done" && state != "failed" {
            return Ok(None);
        }
        let Ok(p) = super::decode_params(&json) else {
            continue;
        };
        let obs = if state == "done" {
            super::claims::observables_of(tx, &id)?
        } else {
            BTreeMap::new()
        };
        let point = format!("{} {}", p.seed_density_per_um2, p.cone_angle_deg);
        out.entry(variant)
            .or_default()
            .insert((point, p.realization), obs);
    }
    Ok(Some(out))
}

/// A `series` row: config, active values, state, converged value, evaluation.
type SeriesRow = (String, i64, String, Option<String>, Option<String>);

impl Store {
    /// Apply the rule of [`crate::campaign::series`] to every running adaptive series:
    /// once the values run so far have finished, compare the last two; activate the next
    /// value, or record the converged one (or that none did). Idempotent; run with
    /// [`Store::settle_ensembles`] (at plan, at the start of a run, after every finished
    /// job, and by `collect`).
    pub fn settle_series(&mut self) -> Result<(), StoreError> {
        let w = self.write_tx()?;
        let (tx, e) = (&w.tx, w.e());
        let running: Vec<(String, String, i64)> = select_rows(
            tx,
            w.path(),
            "SELECT campaign, config_json, active_values FROM series WHERE state = 'running'",
            [],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )?;
        for (campaign, json, active) in running {
            let Ok(s) = serde_json::from_str::<Series>(&json) else {
                continue;
            };
            let mut a = (active.max(2) as usize).min(s.names.len());
            loop {
                let Some(res) = results(tx, &campaign, &s.names[..a]).map_err(e)? else {
                    break;
                };
                let empty = Results::new();
                let coarse = res.get(&s.names[a - 2]).unwrap_or(&empty);
                let fine = res.get(&s.names[a - 1]).unwrap_or(&empty);
                let (ok, checks) = neighbours(&s.tolerance, coarse, fine);
                let eval = serde_json::to_string(&checks).expect("checks serialise");
                if ok || a == s.names.len() {
                    let (state, converged) = if ok {
                        ("converged", Some(s.names[a - 2].clone()))
                    } else {
                        ("exhausted", None)
                    };
                    tx.execute(
                        "UPDATE series SET state = ?2, converged = ?3, evaluation_json = ?4,
                                active_values = ?5 WHERE campaign = ?1",
                        params![campaign, state, converged, eval, a as i64],
                    )
                    .map_err(e)?;
                    break;
                }
                a += 1;
                tx.execute(
                    "UPDATE series SET active_values = ?2, evaluation_json = ?3 WHERE campaign = ?1",
                    params![campaign, a as i64, eval],
                )
                .map_err(e)?;
                activate(tx, &campaign, &s.names[a - 1], now()).map_err(e)?;
            }
        }
        w.commit()
    }

    /// Every campaign's adaptive series (empty for a ledger before schema 7).
    pub fn series_states(&self) -> Result<Vec<(String, SeriesState)>, StoreError> {
        if self.schema_version()? < 7 {
            return Ok(Vec::new());
        }
        let names: Vec<String> =
            self.rows("SELECT campaign FROM series ORDER BY campaign", [], |r| {
                r.get(0)
            })?;
        let mut out = Vec::new();
        for n in names {
            if let Some(s) = self.series_state(&n)? {
                out.push((n, s));
            }
        }
        Ok(out)
    }

    /// The adaptive series of `campaign` (None: it has none, or the ledger is older than
    /// schema 7).
    pub fn series_state(&self, campaign: &str) -> Result<Option<SeriesState>, StoreError> {
        if self.schema_version()? < 7 {
            return Ok(None);
        }
        let e = sql_error(&self.path);
        let row: Option<SeriesRow> = self
            .conn
            .query_row(
                "SELECT config_json, active_values, state, converged, evaluation_json
                   FROM series WHERE campaign = ?1",
                [campaign],
                |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?, r.get(4)?)),
            )
            .optional()
            .map_err(e)?;
        let Some((json, active, state, converged, eval)) = row else {
            return Ok(None);
        };
        let bad = |why: String| StoreError::BadRow {
            path: self.path.clone(),
            why: format!("series of {campaign}: {why}"),
        };
        let config: Series = serde_json::from_str(&json).map_err(|x| bad(x.to_string()))?;
        let checks: Vec<Check> = match eval {
            Some(j) => serde_json::from_str(&j).map_err(|x| bad(x.to_string()))?,
            None => Vec::new(),
        };
        Ok(Some(SeriesState {
            config,
            active_values: active.max(0) as usize,
            state,
            converged,
            checks,
        }))
    }
}
