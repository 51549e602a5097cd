//! The campaign file as serde reads it: one `Raw*` struct a table, every value kept with
//! its span (for the line of a message), unknown keys refused.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFile {
    pub(super) campaign: RawCampaign,
    pub(super) grid: RawGrid,
    pub(super) turf: RawTurf,
    #[serde(default)]
    pub(super) model: BTreeMap<String, Spanned<toml::Value>>,
    pub(super) relax: RawRelax,
    pub(super) compress: Option<RawCompress>,
    pub(super) checkpoint: Option<RawCheckpoint>,
    pub(super) report: RawReport,
    pub(super) slurm: Option<RawSlurm>,
    pub(super) ensemble: Option<RawEnsemble>,
    #[serde(default)]
    pub(super) variant: Vec<RawVariant>,
    pub(super) series: Option<RawSeries>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawVariant {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) model: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    pub(super) turf: BTreeMap<String, Spanned<toml::Value>>,
    #[serde(default)]
    pub(super) compress: BTreeMap<String, Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSeries {
    pub(super) key: Spanned<String>,
    pub(super) values: Spanned<Vec<Spanned<toml::Value>>>,
    pub(super) tolerance: Option<Spanned<BTreeMap<String, Spanned<f64>>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawEnsemble {
    pub(super) target: Spanned<BTreeMap<String, Spanned<f64>>>,
    pub(super) min: Spanned<u32>,
    pub(super) max: Spanned<u32>,
    pub(super) batch: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSlurm {
    pub(super) account: Option<Spanned<String>>,
    pub(super) partition: Option<Spanned<String>>,
    pub(super) time: Option<Spanned<String>>,
    pub(super) cpus_per_task: Option<Spanned<u32>>,
    pub(super) max_parallel: Option<Spanned<u32>>,
    pub(super) warn_secs: Option<Spanned<u32>>,
    pub(super) requeue: Option<bool>,
    pub(super) job_name: Option<Spanned<String>>,
    pub(super) turfsim: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) setup: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) directives: Vec<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCampaign {
    pub(super) name: Spanned<String>,
    #[serde(default)]
    pub(super) description: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGrid {
    pub(super) seed_density_per_um2: Spanned<Vec<Spanned<f64>>>,
    pub(super) cone_angle: Spanned<Vec<Spanned<toml::Value>>>,
    pub(super) realizations: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTurf {
    pub(super) n_tubes: Spanned<u32>,
    pub(super) elements_per_tube: Spanned<u32>,
    pub(super) element_length_um: Spanned<f64>,
    pub(super) walk_step_um: Spanned<f64>,
    pub(super) min_seed_spacing_um: Option<Spanned<f64>>,
    pub(super) walk_angles: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRelax {
    pub(super) time_us: Spanned<f64>,
    #[serde(default)]
    pub(super) until_equilibrium: bool,
    pub(super) equilibrium_tol: Option<Spanned<f64>>,
    pub(super) equilibrium_window_us: Option<Spanned<f64>>,
    pub(super) equilibrium_drift_tol: Option<Spanned<f64>>,
    pub(super) equilibrium_kinetic_tol: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCompress {
    pub(super) speed_um_per_us: Option<Spanned<f64>>,
    pub(super) max_strain: Option<Spanned<f64>>,
    #[serde(default)]
    pub(super) model: BTreeMap<String, Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCheckpoint {
    pub(super) every_steps: Option<Spanned<u64>>,
    pub(super) keep: Option<Spanned<u32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawReport {
    pub(super) wants: Spanned<Vec<Spanned<String>>>,
    #[serde(default)]
    pub(super) figures: Vec<Spanned<String>>,
}
