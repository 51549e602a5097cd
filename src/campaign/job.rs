//! What one job is: the parameters that determine its results ([`JobParams`] and its
//! parts), as planned from a campaign file, hashed into the job's identity
//! ([`super::identity`]) and handed to the executor.

use serde::{Deserialize, Serialize};

use crate::model::ModelParams;
use crate::sim::StageKind;
use crate::turf::WalkAngles;

/// Turf generation parameters of a job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurfParams {
    /// Number of tubes in the periodic cell.
    pub n_tubes: u32,
    /// Elements per tube.
    pub elements_per_tube: u32,
    /// Element length, um.
    pub element_length_um: f64,
    /// Random-walk step w, um.
    pub walk_step_um: f64,
    /// Minimum distance between seeds, um.
    pub min_seed_spacing_um: f64,
    /// How the walk's polar angle is drawn (default uniform phi; in the job hash only when
    /// it is not the default, so older jobs keep their ids).
    #[serde(default, skip_serializing_if = "WalkAngles::is_default")]
    pub walk_angles: WalkAngles,
}

/// Relaxation settings of a job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RelaxParams {
    /// Relaxation time (the upper bound when `until_equilibrium`), us.
    pub time_us: f64,
    /// Stop early once the executor's equilibrium criterion holds.
    pub until_equilibrium: bool,
    /// Tolerance of that criterion (meaning defined by the executor; ignored otherwise).
    pub equilibrium_tol: f64,
}

/// Compression settings of a job (present only when the job compresses).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompressParams {
    /// Punch speed, um/us (= m/s). Also written into `model.punch_speed_um_per_us`.
    pub speed_um_per_us: f64,
    /// Nominal strain at which compression stops.
    pub final_strain: f64,
}

/// Everything that determines one job's results, as handed to the executor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobParams {
    /// Seed density rho_S, 1/um^2.
    pub seed_density_per_um2: f64,
    /// Limiting cone angle alpha, degrees (see [`JobParams::cone_angle_rad`]).
    pub cone_angle_deg: f64,
    /// Realization index, 0-based.
    pub realization: u32,
    /// Turf generation.
    pub turf: TurfParams,
    /// Model parameters after the campaign's overrides.
    pub model: ModelParams,
    /// Relaxation.
    pub relax: RelaxParams,
    /// Compression (None: this job does not compress).
    pub compress: Option<CompressParams>,
    /// Stages this job runs, in order.
    pub stages: Vec<StageKind>,
    /// Random seed: first 8 bytes (little-endian) of the job hash. Not itself hashed.
    pub seed: u64,
    /// The `[[variant]]` this job belongs to (empty without variants). A label for the
    /// report, not hashed: the parameters it changes are.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub variant: String,
}

impl JobParams {
    /// The cone angle in radians: `cone_angle_deg.to_radians()`.
    pub fn cone_angle_rad(&self) -> f64 {
        self.cone_angle_deg.to_radians()
    }
}
