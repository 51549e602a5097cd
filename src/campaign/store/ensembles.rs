//! Adaptive ensembles in the ledger (table `ensembles`, written by the plan): what the rule
//! of [`crate::campaign::ensemble`] reads ([`EnsembleReads`]: the configurations, the jobs
//! of each campaign, their observables) and the campaign job list it settles (a
//! realization's job made active or inactive). The rule itself, and when it runs, are
//! [`crate::campaign::ensemble`]'s.

use std::collections::BTreeMap;
use std::path::Path;

use rusqlite::{Connection, OptionalExtension, params};

use super::queries::JobRow;
use super::{Store, StoreError, WriteTx, select_rows, sql_error};
use crate::campaign::job::JobParams;
use crate::campaign::spec::Ensemble;

/// The ensemble rule's reads of a ledger, through the store's connection
/// ([`Store::ensemble_reads`]) or inside a write transaction ([`WriteTx::ensemble_reads`]).
#[derive(Clone, Copy)]
pub(in crate::campaign) struct EnsembleReads<'a> {
    conn: &'a Connection,
    path: &'a Path,
}

impl Store {
    /// The ensemble rule's reads through this store's connection.
    pub(in crate::campaign) fn ensemble_reads(&self) -> EnsembleReads<'_> {
        EnsembleReads {
            conn: &self.conn,
            path: &self.path,
        }
    }

    /// The `[ensemble]` of `campaign` as planned (None: fixed realizations).
    pub fn ensemble_of(&self, campaign: &str) -> Result<Option<Ensemble>, StoreError> {
        let json: Option<String> = self
            .conn
            .query_row(
                "SELECT config_json FROM ensembles WHERE campaign = ?1",
                [campaign],
                |r| r.get(0),
            )
            .optional()
            .map_err(self.sql())?;
        json.map(|j| config_of(&self.path, campaign, &j))
            .transpose()
    }
}

impl WriteTx<'_> {
    /// The ensemble rule's reads inside this transaction.
    pub fn ensemble_reads(&self) -> EnsembleReads<'_> {
        EnsembleReads {
            conn: &self.tx,
            path: self.path,
        }
    }
}

/// `campaign`'s ensemble from its stored JSON (`ensembles.config_json`) in the ledger at
/// `path`.
fn config_of(path: &Path, campaign: &str, json: &str) -> Result<Ensemble, StoreError> {
    serde_json::from_str(json).map_err(|why| StoreError::BadRow {
        path: path.to_path_buf(),
        why: format!("ensembles.config_json of {campaign}: {why}"),
    })
}

impl EnsembleReads<'_> {
    /// Every campaign with an `[ensemble]`, with it, by campaign name.
    pub fn ensembles(&self) -> Result<Vec<(String, Ensemble)>, StoreError> {
        let rows: Vec<(String, String)> = select_rows(
            self.conn,
            self.path,
            "SELECT campaign, config_json FROM ensembles ORDER BY campaign",
            [],
            |r| Ok((r.get(0)?, r.get(1)?)),
        )?;
        rows.into_iter()
            .map(|(campaign, json)| {
                let cfg = config_of(self.path, &campaign, &json)?;
                Ok((campaign, cfg))
            })
            .collect()
    }

    /// Every job `campaign` lists, active or not, in planning order, with its parameters.
    pub fn jobs(&self, campaign: &str) -> Result<Vec<(JobRow, JobParams)>, StoreError> {
        let rows: Vec<JobRow> = select_rows(
            self.conn,
            self.path,
            "SELECT j.id, j.params_json, j.state, j.ckpt_every, j.ckpt_keep FROM jobs j
             JOIN campaign_jobs c ON c.job_id = j.id
             WHERE c.campaign = ?1 ORDER BY j.seq",
            [campaign],
            JobRow::from_row,
        )?;
        rows.into_iter()
            .map(|r| {
                let params = r.params(self.path)?;
                Ok((r, params))
            })
            .collect()
    }

    /// The recorded observables of the finished job `job_id` (NaN where undefined).
    pub fn observables(&self, job_id: &str) -> Result<BTreeMap<String, f64>, StoreError> {
        super::claims::observables_of(self.conn, job_id).map_err(sql_error(self.path))
    }
}

/// Put job `job_id` into `campaign`'s current plan (`active`: an ensemble's realization
/// below its planned count), or take it out, keeping it listed (one at or above it).
pub(in crate::campaign) fn set_active(
    conn: &Connection,
    campaign: &str,
    job_id: &str,
    active: bool,
) -> rusqlite::Result<()> {
    if active {
        conn.execute(
            "INSERT INTO campaign_jobs (campaign, job_id, active) VALUES (?1, ?2, 1)
             ON CONFLICT (campaign, job_id) DO UPDATE SET active = 1",
            params![campaign, job_id],
        )
    } else {
        conn.execute(
            "UPDATE campaign_jobs SET active = 0 WHERE campaign = ?1 AND job_id = ?2",
            params![campaign, job_id],
        )
    }
    .map(drop)
}
