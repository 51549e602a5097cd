//! The stage state: what a stage is ([`StageKind`]), its recorded series ([`Sample`],
//! [`IntervalSums`]) and the complete [`StageState`] a stage continues from; the interface
//! between the physics and the campaign's worker pool. The stepping itself is in
//! [`super::stages`].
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
///
/// Two kinds of value: *instantaneous* ones, of the last step before the sample, and
/// *interval means* (`*_mean`), the average over every step since the previous sample,
/// accumulated step by step in [`IntervalSums`]. The punch force of a compressed turf rings
/// at periods of a few steps to a few hundred (stuck ends, contacts snapping); one value
/// per interval aliases that ringing into noise of either sign, the mean does not. Forces
/// and potential energies are those of the configuration q_n a step starts from (where
/// the forces were evaluated), the kinetic energy is at the step's new half-step
/// velocities, strain is that of the punch position of q_n for the means and of the state
/// after the step for `strain`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Sample {
    /// Simulated time (after the step), us.
    pub time: f64,
    /// Bending (strain) energy, aJ.
    pub bending_energy: f64,
    /// Lennard-Jones energy (tube-tube and walls), aJ.
    pub lj_energy: f64,
    /// Kinetic energy, aJ.
    pub kinetic_energy: f64,
    /// Punch height (after the step), um (NaN without a punch).
    pub punch_z: f64,
    /// Punch force (upward positive force of the turf on the punch), pN.
    pub punch_force: f64,
    /// Nominal strain after the step (0 before first contact).
    pub strain: f64,
    /// Nominal stress = punch force / cell area, Pa.
    pub stress: f64,
    /// Worst constraint residual since the previous sample.
    pub constraint_residual: f64,
    /// Upward force of the supports (base clamps + substrate wall) on the turf, pN.
    pub support_force: f64,
    /// Interval mean of the bending energy, aJ.
    pub bending_energy_mean: f64,
    /// Interval mean of the LJ energy, aJ.
    pub lj_energy_mean: f64,
    /// Interval mean of the kinetic energy, aJ.
    pub kinetic_energy_mean: f64,
    /// Interval mean of the punch force, pN.
    pub punch_force_mean: f64,
    /// Interval mean of the support force, pN.
    pub support_force_mean: f64,
    /// Interval mean of the nominal strain.
    pub strain_mean: f64,
    /// Interval mean of the nominal stress (punch force mean / cell area), Pa.
    pub stress_mean: f64,
    /// Tube ends on the punch at the sample (a count).
    pub stuck_ends: f64,
    /// Attachments of tube ends to the punch since the scene began (a count).
    pub punch_attachments: f64,
    /// Detachments of tube ends from the punch since the scene began (a count).
    pub punch_detachments: f64,
}

/// Running sums over the steps since the last sample, from which the interval means of the
/// next [`Sample`] are formed. Kept in the [`StageState`] (and its checkpoints), so a series
/// does not depend on how a run is cut into calls. Summed in step order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct IntervalSums {
    /// Steps summed.
    pub steps: u64,
    /// Sum of the bending energy, aJ.
    pub bending_energy: f64,
    /// Sum of the LJ energy, aJ.
    pub lj_energy: f64,
    /// Sum of the kinetic energy, aJ.
    pub kinetic_energy: f64,
    /// Sum of the punch force, pN.
    pub punch_force: f64,
    /// Sum of the support force, pN.
    pub support_force: f64,
    /// Sum of the nominal strain.
    pub strain: f64,
    /// Worst constraint residual (max |c| / L_e).
    pub max_residual: f64,
}

impl IntervalSums {
    /// Mean of a sum over the interval (NaN for an empty interval).
    pub fn mean(&self, sum: f64) -> f64 {
        sum / self.steps as f64
    }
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
    /// Sums over the steps since the last sample: the next sample's interval means and
    /// worst constraint residual. Kept in the state so that the series does not depend on
    /// how a run is cut into calls (checkpoint chunks, interruptions).
    pub interval: IntervalSums,
    /// Snapshots kept for later measurements (e.g. binormals at set instants), by label.
    pub snapshots: Vec<(String, Scene)>,
    /// True once the stage has finished.
    pub done: bool,
}

impl StageState {
    /// A stage at its step 0 that will take `stage_steps_total` steps: no series yet, empty
    /// interval sums.
    pub fn at_start(
        kind: StageKind,
        scene: Scene,
        stage_steps_total: u64,
        snapshots: Vec<(String, Scene)>,
        done: bool,
    ) -> StageState {
        StageState {
            kind,
            scene,
            stage_step: 0,
            stage_steps_total,
            series: Vec::new(),
            interval: IntervalSums::default(),
            snapshots,
            done,
        }
    }
}
