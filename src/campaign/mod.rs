//! Campaigns: a grid of jobs planned into a SQLite ledger, run through restartable stages
//! with content-hashed checkpoints, resumable bit for bit after any interruption.
//!
//! - [`spec`]: campaign files (TOML): parsing and validation, section by section;
//! - [`job`]: what one job is (the parameters that determine its results);
//! - [`plan`]: grid expansion (density x angle x realization into planned jobs);
//! - [`resources`]: what a job needs of the machine (its memory, estimated from its
//!   parameters) and the check of a plan or a run against the memory available;
//! - [`identity`]: what enters a job's id (the canonical encoding);
//! - [`store`]: the ledger (schema, migrations, leases, status);
//! - [`ckpt`]: checkpoint files (the storage seam);
//! - [`workers`]: `campaign run`'s workers, the [`workers::StageExecutor`] trait, resume;
//! - [`pool`]: scoped worker threads (N workers by index, or a task queue), shared by
//!   [`workers`] and [`sweep`];
//! - [`sweep`]: paired compressions (`scene sweep`): the runs planned, compressed on the
//!   pool, and the tables' intervals;
//! - [`ensemble`]: adaptive ensembles (points grow realizations to a target interval);
//! - [`series`]: adaptive series (a setting refined until neighbours agree);
//! - [`physics`]: the physics executor (the stages run by the real model);
//! - [`fake`]: a deterministic stand-in executor for tests;
//! - [`progress`]: progress display;
//! - [`slurm`]: Slurm job arrays (submit, task, collect).
//!
//! What a campaign's finished jobs give (`campaign report`, `campaign compare`) is the
//! top-level module `report`, beside this one: it reads the ledger and the checkpoints
//! and writes nothing here.
//!
//! Layout on disk (default; `--db` moves it): `runs/<campaign name>/ledger.sqlite`, and next
//! to it `jobs/<job id>/<ord>-<stage>-<step>.ckpt`. Checkpoint paths in the ledger are
//! relative to the ledger's folder, so the folder can be moved as a whole.

pub mod ckpt;
pub mod ensemble;
pub mod fake;
pub mod identity;
pub mod job;
pub mod physics;
pub mod plan;
pub mod pool;
pub mod progress;
pub mod resources;
pub mod series;
pub mod slurm;
pub mod spec;
pub mod store;
pub mod sweep;
pub mod workers;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use job::JobParams;
pub use spec::CampaignSpec;
pub use store::Store;
pub use workers::{RunOptions, RunSummary, StageExecutor};

/// Default ledger of a campaign: `runs/<name>/ledger.sqlite` under `base`.
pub fn default_ledger(base: &Path, campaign_name: &str) -> PathBuf {
    base.join("runs").join(campaign_name).join("ledger.sqlite")
}

/// An environment variable that selects or configures the executor has a value it cannot
/// take; the message names the variable and the value.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct EnvError(pub String);

/// The executor the binary uses: `TURFSIM_EXECUTOR=fake` selects [`fake::FakeExecutor`]
/// (tests); otherwise the physics executor [`physics::PhysicsExecutor`].
pub fn executor_from_env() -> Result<Arc<dyn StageExecutor>, EnvError> {
    Ok(match executor_name_from_env()? {
        "fake" => Arc::new(fake::FakeExecutor::from_env()?),
        _ => Arc::new(physics::PhysicsExecutor),
    })
}

/// The name of the executor `TURFSIM_EXECUTOR` selects (`physics` when unset or empty), as
/// [`StageExecutor::name`] gives it.
pub fn executor_name_from_env() -> Result<&'static str, EnvError> {
    match std::env::var("TURFSIM_EXECUTOR").as_deref() {
        Ok("fake") => Ok("fake"),
        Ok(other) if !other.is_empty() && other != "physics" => Err(EnvError(format!(
            "TURFSIM_EXECUTOR={other}: unknown executor (known: fake, physics)"
        ))),
        _ => Ok("physics"),
    }
}
