//! The compute side's first step: every finished job of a campaign read from the ledger
//! and its stage-end checkpoints (each verified against its recorded blake3 first), in
//! planning order, as plain [`JobResult`]s; and the reanalysis that re-measures recorded
//! observables of another analysis version from the final checkpoints.

use std::collections::BTreeMap;

use super::ReportError;
use crate::analysis::measure::{Measurements, measure_compression};
use crate::analysis::{ANALYSIS_VERSION, TurfStats, turf_stats};
use crate::campaign::ckpt;
use crate::campaign::job::JobParams;
use crate::campaign::store::{CampaignJob, JobState, Store};
use crate::contact::count_contacts;
use crate::sim::{StageKind, StageState};

/// One finished job's results.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// Job id (blake3 hex).
    pub id: String,
    /// Its parameters.
    pub params: JobParams,
    /// (stage, content hash) of every stage result used.
    pub hashes: Vec<(StageKind, String)>,
    /// Statistics of the generated turf.
    pub before: TurfStats,
    /// Statistics of the relaxed turf.
    pub after: Option<TurfStats>,
    /// Connectivity of the relaxed turf, 1/um.
    pub gamma: Option<f64>,
    /// Relaxation state (series).
    pub relax: Option<StageState>,
    /// Compression state and its measurements.
    pub compress: Option<(StageState, Measurements)>,
}

fn load_stage(
    store: &Store,
    id: &str,
    stage: StageKind,
) -> Result<Option<(StageState, String)>, ReportError> {
    let rows = store.checkpoints(id)?;
    let Some(row) = rows.iter().find(|r| r.stage == stage && r.stage_done) else {
        return Ok(None);
    };
    let path = store.root().join(&row.path);
    let got = ckpt::file_blake3(&path)?;
    if got != row.blake3 {
        return Err(ReportError::Changed {
            path,
            got,
            recorded: row.blake3.clone(),
            ledger: store.path().to_path_buf(),
        });
    }
    let st = ckpt::read_state(&path)?;
    Ok(Some((st, row.content_hash.clone())))
}

/// What a report says about the analysis and the model of the ledger it reads.
#[derive(Debug, Clone, Default)]
pub struct ReportNotes {
    /// Jobs whose recorded observables were re-measured from their final checkpoints by
    /// [`remeasure_observables`], each with the analysis version they had been recorded
    /// under.
    pub remeasured: Vec<(String, String)>,
    /// Why recorded observables of another analysis version were not re-recorded (a
    /// read-only report, an executor other than the physics), if so.
    pub not_rerecorded: Option<String>,
    /// The model versions of the ledger's jobs when they are not this binary's (a
    /// read-only report of an older model's ledger); empty otherwise.
    pub ledger_models: Vec<String>,
}

/// Reanalysis without re-running: every finished job of `campaign` whose observables were
/// recorded under another analysis version than [`ANALYSIS_VERSION`] is measured again from
/// its final checkpoint (verified against its recorded blake3) and its observables are
/// re-recorded with this version; the job's id, model version, state and checkpoints stay.
/// A job recorded under this version is left alone (not even read). Only for ledgers of the
/// physics executor (the engine's test stand-in records synthetic observables: listed in
/// `not_rerecorded`, nothing changed).
pub fn remeasure_observables(
    store: &mut Store,
    campaign: &str,
) -> Result<ReportNotes, ReportError> {
    let mut notes = ReportNotes::default();
    let stale: Vec<(String, String)> = store
        .analysis_versions(campaign)?
        .into_iter()
        .filter(|(_, v)| v != ANALYSIS_VERSION)
        .collect();
    if stale.is_empty() {
        return Ok(notes);
    }
    let executors = store.executors()?;
    if executors.iter().any(|e| e != "physics") {
        notes.not_rerecorded = Some(format!(
            "{} job(s) recorded under another analysis version were not re-measured: the ledger's executor is {}, not the physics",
            stale.len(),
            executors.join(", ")
        ));
        return Ok(notes);
    }
    let params: BTreeMap<String, JobParams> = store
        .campaign_jobs(campaign)?
        .into_iter()
        .map(|j| (j.id, j.params))
        .collect();
    for (id, version) in stale {
        let Some(p) = params.get(&id) else { continue };
        use crate::campaign::StageExecutor as _;
        let exec = crate::campaign::physics::PhysicsExecutor;
        // As a run records them: every stage's end, then the final state's (the last
        // stage's end, read once).
        let mut observables = Vec::new();
        let mut last = None;
        for &kind in &p.stages {
            last = load_stage(store, &id, kind)?.map(|(st, _)| st);
            if let Some(st) = &last {
                observables.extend(exec.stage_observables(p, st));
            }
        }
        if let Some(st) = &last {
            observables.extend(exec.observables(p, st));
        }
        store.rerecord_observables(&id, &observables)?;
        notes.remeasured.push((id, version));
    }
    Ok(notes)
}

/// Load the results of every finished job of `campaign` (planning order). Jobs not done
/// are listed in the second value.
pub fn collect(
    store: &Store,
    campaign: &str,
) -> Result<(Vec<JobResult>, Vec<String>), ReportError> {
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for job in store.campaign_jobs(campaign)? {
        let CampaignJob {
            id, params, state, ..
        } = job;
        if state != JobState::Done {
            missing.push(format!("{} ({state})", &id[..12]));
            continue;
        }
        // Every checkpoint the ledger keeps for the job is verified, not only those read
        // below: a report stands on all of them (README, "Kill and resume").
        let root = store.root();
        for row in store.checkpoints(&id)? {
            if let Some(why) = crate::campaign::workers::file_damage(&root, &row) {
                return Err(ReportError::Damaged {
                    path: root.join(&row.path),
                    why,
                    ledger: store.path().to_path_buf(),
                });
            }
        }
        let mut hashes = Vec::new();
        let (generated, h) = load_stage(store, &id, StageKind::Generate)?
            .ok_or_else(|| ReportError::NoGenerate(id.clone()))?;
        hashes.push((StageKind::Generate, h));
        let before = turf_stats(&generated.scene);
        let relax = load_stage(store, &id, StageKind::Relax)?;
        let (after, gamma, relax) = match relax {
            Some((st, h)) => {
                hashes.push((StageKind::Relax, h));
                let s = turf_stats(&st.scene);
                let g = count_contacts(&st.scene).per_tube_length();
                (Some(s), Some(g), Some(st))
            }
            None => (None, None, None),
        };
        let compress = match load_stage(store, &id, StageKind::Compress)? {
            Some((st, h)) => {
                hashes.push((StageKind::Compress, h));
                let m = measure_compression(&st);
                Some((st, m))
            }
            None => None,
        };
        out.push(JobResult {
            id,
            params,
            hashes,
            before,
            after,
            gamma,
            relax,
            compress,
        });
    }
    Ok((out, missing))
}
