//! The two files through which the submitting host and an array task talk, both JSON in
//! the job's folder `jobs/<id>/`, both written by temporary file + fsync + rename
//! ([`ckpt::write_bytes_atomic`]), so a reader sees the old or the new file, never a torn one:
//!
//! - `task.json` ([`TaskSpec`]), written by `campaign submit`: the job's parameters, its
//!   checkpoint policy and the checkpoints the ledger knows (to resume from);
//! - `manifest.json` ([`Manifest`]), written by the task: its state, progress, every
//!   checkpoint it wrote or pruned, and the final content hash. `campaign collect` merges
//!   it into the ledger; `seq` grows with every write, so a write is merged once.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::campaign::ckpt;
use crate::campaign::job::JobParams;
use crate::campaign::store::CheckpointRow;

/// Format tag of `task.json`.
pub const TASK_FORMAT: &str = "turfsim-task/1";
/// Format tag of `manifest.json`.
pub const MANIFEST_FORMAT: &str = "turfsim-manifest/1";

/// `jobs/<id>/task.json` under the campaign folder.
pub fn task_path(root: &Path, job_id: &str) -> PathBuf {
    root.join("jobs").join(job_id).join("task.json")
}

/// `jobs/<id>/manifest.json` under the campaign folder.
pub fn manifest_path(root: &Path, job_id: &str) -> PathBuf {
    root.join("jobs").join(job_id).join("manifest.json")
}

/// What a task needs to run its job, written by `campaign submit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// [`TASK_FORMAT`].
    pub format: String,
    /// Job id; the task checks it against the hash of `params`.
    pub job_id: String,
    /// Submission (ledger `slurm_submissions.id`) and array index this spec was written for.
    pub submission: i64,
    /// Array index.
    pub index: u32,
    /// Checkpoint interval, steps.
    pub ckpt_every: u64,
    /// Mid-stage checkpoints kept.
    pub ckpt_keep: u32,
    /// The job's parameters.
    pub params: JobParams,
    /// Usable checkpoints the ledger knew at submission, newest first.
    pub checkpoints: Vec<CheckpointRow>,
}

/// A task's state as its manifest says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskState {
    /// Working (or died without a word: Slurm's view decides).
    Running,
    /// Every stage finished; `final_content_hash` is set.
    Done,
    /// The job failed; `error` says why.
    Failed,
    /// Stopped on a signal right after a checkpoint; resumable.
    Interrupted,
}

impl TaskState {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            TaskState::Running => "running",
            TaskState::Done => "done",
            TaskState::Failed => "failed",
            TaskState::Interrupted => "interrupted",
        }
    }

    /// Done or failed: nothing more will happen to the job in this task.
    pub fn is_final(self) -> bool {
        matches!(self, TaskState::Done | TaskState::Failed)
    }
}

/// Where the task is in its job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageProgress {
    /// Stage position.
    pub ord: u32,
    /// Stage name.
    pub stage: String,
    /// Stage step.
    pub step: u64,
    /// Stage steps in all (an estimate for compression).
    pub steps_total: u64,
    /// Steps per second, last measured.
    pub rate: Option<f64>,
    /// The stage is finished (its final checkpoint is written).
    pub done: bool,
}

/// A checkpoint as the task knows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestCheckpoint {
    /// The row (its `id` is meaningless here).
    pub row: CheckpointRow,
    /// ok, pruned (file deleted) or bad (failed verification).
    pub status: String,
    /// Why it is bad.
    pub note: Option<String>,
}

/// Slurm's names for the task, from its environment.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlurmIds {
    /// SLURM_JOB_ID (the task's own job id).
    pub job_id: Option<String>,
    /// SLURM_ARRAY_JOB_ID.
    pub array_job_id: Option<String>,
    /// SLURM_ARRAY_TASK_ID.
    pub array_task_id: Option<String>,
    /// SLURM_RESTART_COUNT (requeues so far).
    pub restart_count: Option<u32>,
}

impl SlurmIds {
    /// From the environment of the running process.
    pub fn from_env() -> SlurmIds {
        let v = |k: &str| std::env::var(k).ok().filter(|s| !s.is_empty());
        SlurmIds {
            job_id: v("SLURM_JOB_ID"),
            array_job_id: v("SLURM_ARRAY_JOB_ID"),
            array_task_id: v("SLURM_ARRAY_TASK_ID"),
            restart_count: v("SLURM_RESTART_COUNT").and_then(|s| s.parse().ok()),
        }
    }
}

/// What a task reports, in `manifest.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// Job id.
    pub job_id: String,
    /// Submission the task belongs to.
    pub submission: i64,
    /// Array index.
    pub index: u32,
    /// Write counter (1 for the first write of this submission's task; grows by one).
    pub seq: u64,
    /// State.
    pub state: TaskState,
    /// Host the task runs on.
    pub host: String,
    /// Its process id.
    pub pid: u32,
    /// Slurm's ids of the task.
    pub slurm: SlurmIds,
    /// When this run of the task started, s since the epoch.
    pub started_at: f64,
    /// When the manifest was written, s since the epoch.
    pub updated_at: f64,
    /// Current (or last) stage.
    pub stage: Option<StageProgress>,
    /// Every checkpoint known, newest first.
    pub checkpoints: Vec<ManifestCheckpoint>,
    /// Content hash of the final state (state done).
    pub final_content_hash: Option<String>,
    /// The failure (state failed).
    pub error: Option<String>,
    /// What stopped the task (state interrupted): the signal.
    pub interrupted_by: Option<String>,
    /// The executor the task ran ([`crate::campaign::StageExecutor::name`]); absent in
    /// manifests written before ledger schema 3.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub executor: Option<String>,
    /// [`crate::campaign::StageExecutor::observables`] of the final state (state done);
    /// None for an undefined measurement (JSON has no NaN).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub observables: Vec<(String, Option<f64>)>,
}

/// Reading or writing the files failed.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// The file could not be read or written.
    #[error("{path}: {why}")]
    Io {
        /// File.
        path: PathBuf,
        /// Cause.
        why: String,
    },
    /// The file is not what it should be.
    #[error("{path}: {why}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
}

fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), ManifestError> {
    let mut text = serde_json::to_string_pretty(v).expect("serialises");
    text.push('\n');
    ckpt::write_bytes_atomic(path, text.as_bytes()).map_err(|e| ManifestError::Io {
        path: path.to_path_buf(),
        why: e.to_string(),
    })?;
    Ok(())
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>, ManifestError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(ManifestError::Io {
                path: path.to_path_buf(),
                why: e.to_string(),
            });
        }
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| ManifestError::Invalid {
            path: path.to_path_buf(),
            why: e.to_string(),
        })
}

/// Order checkpoints newest first (later stage, then later step), as the ledger lists them.
pub fn newest_first(list: &mut [ManifestCheckpoint]) {
    list.sort_by_key(|c| std::cmp::Reverse((c.row.ord, c.row.step)));
}

impl TaskSpec {
    /// Write atomically.
    pub fn write(&self, path: &Path) -> Result<(), ManifestError> {
        write_json(path, self)
    }

    /// Read; None when the file is missing.
    pub fn read(path: &Path) -> Result<Option<TaskSpec>, ManifestError> {
        let s: Option<TaskSpec> = read_json(path)?;
        if let Some(s) = &s
            && s.format != TASK_FORMAT
        {
            return Err(ManifestError::Invalid {
                path: path.to_path_buf(),
                why: format!("format {:?}, this turfsim reads {TASK_FORMAT:?}", s.format),
            });
        }
        Ok(s)
    }
}

impl Manifest {
    /// Write atomically.
    pub fn write(&self, path: &Path) -> Result<(), ManifestError> {
        write_json(path, self)
    }

    /// Read; None when the file is missing.
    pub fn read(path: &Path) -> Result<Option<Manifest>, ManifestError> {
        let m: Option<Manifest> = read_json(path)?;
        if let Some(m) = &m
            && m.format != MANIFEST_FORMAT
        {
            return Err(ManifestError::Invalid {
                path: path.to_path_buf(),
                why: format!(
                    "format {:?}, this turfsim reads {MANIFEST_FORMAT:?}",
                    m.format
                ),
            });
        }
        Ok(m)
    }

    /// Record a checkpoint the task wrote (replacing any row at the same stage and step,
    /// kept newest first) and prune mid-stage checkpoints beyond the newest `keep`, as the
    /// ledger does for `campaign run`. Returns the paths to delete.
    pub fn record_checkpoint(&mut self, row: &CheckpointRow, keep: u32) -> Vec<String> {
        self.checkpoints
            .retain(|c| !(c.row.ord == row.ord && c.row.step == row.step));
        self.checkpoints.push(ManifestCheckpoint {
            row: row.clone(),
            status: "ok".into(),
            note: None,
        });
        newest_first(&mut self.checkpoints);
        let mut pruned = Vec::new();
        if !row.stage_done {
            let mut kept = 0;
            for c in &mut self.checkpoints {
                if c.row.stage_done || c.status != "ok" {
                    continue;
                }
                kept += 1;
                if kept > keep as usize {
                    c.status = "pruned".into();
                    pruned.push(c.row.path.clone());
                }
            }
        }
        pruned
    }

    /// The usable checkpoints, newest first.
    pub fn usable(&self) -> Vec<CheckpointRow> {
        self.checkpoints
            .iter()
            .filter(|c| c.status == "ok")
            .map(|c| c.row.clone())
            .collect()
    }

    /// Mark the checkpoint at (ord, step) bad.
    pub fn mark_bad(&mut self, ord: u32, step: u64, why: &str) {
        for c in &mut self.checkpoints {
            if c.row.ord == ord && c.row.step == step {
                c.status = "bad".into();
                c.note = Some(why.to_string());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::StageKind;

    fn row(ord: u32, stage: StageKind, step: u64, done: bool) -> CheckpointRow {
        CheckpointRow {
            id: 0,
            ord,
            stage,
            step,
            path: format!("jobs/x/{ord}-{}-{step:010}.ckpt", stage.name()),
            blake3: "b".into(),
            content_hash: "c".into(),
            stage_done: done,
        }
    }

    #[test]
    fn checkpoints_are_pruned_as_the_ledger_prunes_them() {
        let mut m = Manifest {
            format: MANIFEST_FORMAT.into(),
            job_id: "x".into(),
            submission: 1,
            index: 0,
            seq: 0,
            state: TaskState::Running,
            host: "h".into(),
            pid: 1,
            slurm: SlurmIds::default(),
            started_at: 0.0,
            updated_at: 0.0,
            stage: None,
            checkpoints: Vec::new(),
            final_content_hash: None,
            error: None,
            interrupted_by: None,
            executor: None,
            observables: Vec::new(),
        };
        assert!(
            m.record_checkpoint(&row(0, StageKind::Generate, 0, true), 2)
                .is_empty()
        );
        let mut gone = Vec::new();
        for step in [10, 20, 30, 40] {
            gone.extend(m.record_checkpoint(&row(1, StageKind::Relax, step, false), 2));
        }
        assert_eq!(
            gone,
            [
                "jobs/x/1-relax-0000000010.ckpt",
                "jobs/x/1-relax-0000000020.ckpt"
            ]
        );
        // A stage end is never pruned; the usable list is newest first.
        let usable: Vec<u64> = m.usable().iter().map(|r| r.step).collect();
        assert_eq!(usable, [40, 30, 0]);
        // Rewriting a checkpoint (same stage and step) replaces its row.
        m.record_checkpoint(&row(1, StageKind::Relax, 40, false), 2);
        assert_eq!(m.checkpoints.iter().filter(|c| c.row.step == 40).count(), 1);
        m.mark_bad(1, 40, "blake3 mismatch");
        assert_eq!(m.usable()[0].step, 30);
        // Observables round-trip, an undefined one (a failed measurement) included: JSON
        // has no NaN (written as null, it once made the manifest unreadable).
        m.observables = vec![("sigma_b".into(), Some(0.25)), ("modulus".into(), None)];
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("manifest.json");
        m.write(&p).unwrap();
        assert_eq!(
            Manifest::read(&p).unwrap().unwrap().observables,
            m.observables
        );
        let back: Manifest = serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
        assert_eq!(back, m);
    }
}
