//! What one job is: the parameters that determine its results ([`JobParams`] and its
//! parts), as planned from a campaign file, hashed into the job's identity
//! ([`super::identity`]) and handed to the executor; and which model parameters each of
//! its stages reads ([`JobParams::generation_model`], [`JobParams::relax_model`],
//! [`JobParams::compress_model`]), the rule behind stage identities
//! ([`super::identity::stage_identities`]).
//!
//! # Which keys each stage reads
//!
//! - generation: the grid point, the realization, `[turf]`, and of the model only
//!   [`GENERATION_MODEL_KEYS`] (the tube's diameter, mass and LJ geometry, the cut-off and
//!   the constraint tolerance); its state carries those and the defaults of the others.
//! - relaxation: the generated turf, `[relax]`, and every model key but
//!   [`COMPRESSION_ONLY_MODEL_KEYS`] (the punch's speed and stick rule, which no relaxation
//!   step reads); its state carries those at their defaults.
//! - compression: the relaxed turf, `[compress]`, and the model as the compression runs it:
//!   `[model]` with `[compress] model = { ... }` laid over it (a time step, damping or
//!   friction setting of the compression alone) and the punch speed from `[compress]
//!   speed_um_per_us`, its one home.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::model::ModelParams;
use crate::sim::StageKind;
use crate::sim::equilibrium::EquilibriumCriterion;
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
    /// Stop at the first sample at which the equilibrium criterion holds.
    pub until_equilibrium: bool,
    /// Models 1-6 before 2026-12-24: the tolerance of the kinetic-energy-only criterion that
    /// `until_equilibrium` used then. Read from older ledgers' job records only (never
    /// written, not in the id): the parser refuses the key, and such a job's id is
    /// recomputed under the drift-and-kinetic criterion below when it is planned again.
    #[serde(default, skip_serializing)]
    pub equilibrium_tol: Option<f64>,
    /// The equilibrium criterion (`sim::equilibrium`): where `until_equilibrium` stops, and
    /// what every job records of its relaxation. At its default, in neither the job's JSON
    /// nor its id.
    #[serde(default, skip_serializing_if = "is_default_criterion")]
    pub equilibrium: EquilibriumCriterion,
}

fn is_default_criterion(c: &EquilibriumCriterion) -> bool {
    *c == EquilibriumCriterion::default()
}

/// Compression settings of a job (present only when the job compresses).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompressParams {
    /// Punch speed, um/us (= m/s): its one home. `model.punch_speed_um_per_us` is set to it
    /// for the job's canonical text (encoding 1 has the line; job ids kept), and no stage but
    /// the compression reads it.
    pub speed_um_per_us: f64,
    /// Nominal strain at which compression stops.
    pub final_strain: f64,
    /// Model keys the compression runs with other values than `[model]` (TOML literals by
    /// key, `time_step_us = "1e-06"`): the relaxation does not see them, so compressions
    /// that differ only here start from the same relaxed turf. Empty for most jobs (then
    /// neither in the job's JSON nor in its id).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub model: BTreeMap<String, String>,
}

/// The model keys the turf generator reads (`turf::generate`: clearance, projection, cell
/// check and the validation that ties `lj_r_min_um` and `cutoff_um` to `lj_sigma_um`).
pub const GENERATION_MODEL_KEYS: &[&str] = &[
    "outer_diameter_um",
    "lj_sigma_um",
    "lj_r_min_um",
    "cutoff_um",
    "mass_per_length_fg_per_um",
    "constraint_tol",
];

/// Model keys only a compression reads (the punch): left at their defaults in the
/// relaxation's state and out of its identity.
pub const COMPRESSION_ONLY_MODEL_KEYS: &[&str] = &["punch_speed_um_per_us", "punch_stick"];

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

    /// The model the generation reads: [`GENERATION_MODEL_KEYS`] from the job's model, every
    /// other key at its default.
    pub fn generation_model(&self) -> ModelParams {
        let p = &self.model;
        ModelParams {
            outer_diameter_um: p.outer_diameter_um,
            lj_sigma_um: p.lj_sigma_um,
            lj_r_min_um: p.lj_r_min_um,
            cutoff_um: p.cutoff_um,
            mass_per_length_fg_per_um: p.mass_per_length_fg_per_um,
            constraint_tol: p.constraint_tol,
            ..ModelParams::default()
        }
    }

    /// The model the relaxation runs: the job's, with [`COMPRESSION_ONLY_MODEL_KEYS`] at
    /// their defaults.
    pub fn relax_model(&self) -> ModelParams {
        let d = ModelParams::default();
        ModelParams {
            punch_speed_um_per_us: d.punch_speed_um_per_us,
            punch_stick: d.punch_stick,
            ..self.model.clone()
        }
    }

    /// The model the compression runs: the job's with `[compress] model` laid over it and
    /// the punch speed from `[compress]` (the job's model when it does not compress).
    pub fn compress_model(&self) -> ModelParams {
        let Some(c) = &self.compress else {
            return self.model.clone();
        };
        let mut m = self.model.clone();
        for (k, v) in &c.model {
            m = m
                .with_override(k, v)
                .unwrap_or_else(|e| panic!("[compress] model {k} = {v} passed the plan: {e}"));
        }
        m.punch_speed_um_per_us = c.speed_um_per_us;
        m
    }

    /// The model stage `kind` runs under (the analysis: the compression's, or the
    /// relaxation's for a job that does not compress).
    pub fn stage_model(&self, kind: StageKind) -> ModelParams {
        match kind {
            StageKind::Generate => self.generation_model(),
            StageKind::Relax => self.relax_model(),
            StageKind::Compress => self.compress_model(),
            StageKind::Analyse if self.compress.is_some() => self.compress_model(),
            StageKind::Analyse => self.relax_model(),
        }
    }
}
