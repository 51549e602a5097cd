//! The stage interface between the physics and the campaign engine.
//!
//! A job runs the stages generate -> relax -> compress -> analyse (only those its report
//! needs). A stage is started from the previous stage's final state, advanced in chunks of
//! steps, and may be interrupted between any two chunks: the complete, serialisable
//! [`StageState`] is all that is needed to continue, and continuing from a restored state
//! gives exactly the bits of an uninterrupted run. Scratch memory (neighbour lists, solver
//! work arrays) lives in an engine object that a stage may rebuild at any
//! time without changing results.

use serde::{Deserialize, Serialize};

use crate::model::Scene;

/// The stages, in pipeline order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum StageKind {
    /// Constrained random walk turf generation.
    Generate,
    /// Relaxation under bending and van der Waals forces.
    Relax,
    /// Flat-punch compression.
    Compress,
    /// Measurements on the final state (no time stepping).
    Analyse,
}

impl StageKind {
    /// All stages in order.
    pub const ALL: [StageKind; 4] = [
        StageKind::Generate,
        StageKind::Relax,
        StageKind::Compress,
        StageKind::Analyse,
    ];

    /// Lower-case name used in files, the ledger and the CLI.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::Generate => "generate",
            StageKind::Relax => "relax",
            StageKind::Compress => "compress",
            StageKind::Analyse => "analyse",
        }
    }

    /// Parse a lower-case name.
    pub fn from_name(s: &str) -> Option<StageKind> {
        StageKind::ALL.into_iter().find(|k| k.name() == s)
    }
}

/// One sample of the time series a stage records, internal units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Sample {
    /// Simulated time, us.
    pub time: f64,
    /// Bending (strain) energy, aJ.
    pub bending_energy: f64,
    /// Lennard-Jones energy, aJ.
    pub lj_energy: f64,
    /// Kinetic energy, aJ.
    pub kinetic_energy: f64,
    /// Punch height, um (NaN without a punch).
    pub punch_z: f64,
    /// Punch force (downward positive reaction of the turf on the punch), pN.
    pub punch_force: f64,
    /// Nominal strain (0 before first contact).
    pub strain: f64,
    /// Nominal stress = punch force / cell area, Pa.
    pub stress: f64,
    /// Worst constraint residual since the previous sample.
    pub constraint_residual: f64,
}

/// Everything a stage needs to continue: the scene plus the stage's own progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageState {
    /// Which stage this is.
    pub kind: StageKind,
    /// The simulated system.
    pub scene: Scene,
    /// Steps taken in this stage.
    pub stage_step: u64,
    /// Steps this stage will take in all (may be revised by an equilibrium criterion).
    pub stage_steps_total: u64,
    /// Recorded series (appended at the stage's sampling interval).
    pub series: Vec<Sample>,
    /// Worst constraint residual (max |c| / L_e) of the steps since the last sample: the
    /// next sample's `constraint_residual`. Kept in the state so that the series does not
    /// depend on how a run is cut into calls (checkpoint chunks, interruptions).
    pub residual_since_sample: f64,
    /// Snapshots kept for later measurements (e.g. binormals at set instants), by label.
    pub snapshots: Vec<(String, Scene)>,
    /// True once the stage has finished.
    pub done: bool,
}
