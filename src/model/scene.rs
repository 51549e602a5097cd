//! A scene: everything needed to continue a simulation, and nothing else (no scratch).
//!
//! A checkpoint is exactly a serialised `Scene`: restoring it and stepping on gives the same
//! bits as never having stopped.

use serde::{Deserialize, Serialize};

use super::params::ModelParams;
use super::tube::Tube;

/// The rigid flat punch: a horizontal plane moving down at constant speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Punch {
    /// Height of the punch face, um.
    pub z: f64,
    /// Downward speed, um/us (= m/s).
    pub speed: f64,
    /// Punch height at the first tube contact (None until contact), um.
    pub z_first_contact: Option<f64>,
}

/// How the turf was generated (kept with the scene for provenance and statistics).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Generation {
    /// Seed density rho_S, 1/um^2.
    pub seed_density_per_um2: f64,
    /// Limiting cone angle alpha, rad.
    pub cone_angle_rad: f64,
    /// Random-walk step w, um.
    pub walk_step_um: f64,
    /// Random seed (64 bits; in campaigns derived from the job's content hash).
    pub seed: u64,
}

/// Counters of events that are handled but must not pass silently.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct Diagnostics {
    /// Contact evaluations with wall distance below `lj_r_min_um` (force continued linearly).
    pub lj_capped: u64,
    /// Contact evaluations with (near) coincident centre lines (no direction; force skipped).
    pub degenerate_contacts: u64,
    /// Tube ends that stuck to the punch (first contacts and re-sticks), cumulative.
    pub punch_attachments: u64,
    /// Stuck ends that detached from the punch (pulled past the cut-off), cumulative.
    pub punch_detachments: u64,
}

/// One contact's friction carried from one step to the next: the warm start of model 6's
/// implicit friction (docs/contact.md). Part of the state: a run resumed from a checkpoint
/// must start its next step from the same friction as the uninterrupted run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionMemory {
    /// Node A of the contact: its global index (tubes in scene order, nodes from the base).
    pub node: u32,
    /// Segment B of the contact: the global index of its first node.
    pub seg: u32,
    /// The friction force on A at the end of the last step, pN (in the contact's tangent
    /// plane).
    pub force: [f64; 3],
    /// Its magnitude over mu P_m then (phi(|slip|) when sliding, less when stuck).
    pub ratio: f64,
}

/// The whole simulated system. The default is an empty scene in a cell of no size.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Scene {
    /// Model parameters.
    pub params: ModelParams,
    /// Periodic cell size in x and y, um.
    pub cell: [f64; 2],
    /// The tubes.
    pub tubes: Vec<Tube>,
    /// Simulated time, us.
    pub time: f64,
    /// Steps taken since generation.
    pub step: u64,
    /// The punch, when present.
    pub punch: Option<Punch>,
    /// Generation record.
    pub generation: Generation,
    /// Diagnostic counters (cumulative).
    pub diagnostics: Diagnostics,
    /// The friction of every contact at the end of the last step (model 6's implicit
    /// friction), sorted by (node, seg); empty under the explicit scheme and without
    /// contacts.
    #[serde(default)]
    pub friction: Vec<FrictionMemory>,
}

impl Scene {
    /// A scene of `tubes` in a periodic cell of `cell` (um) at time 0, step 0, with no
    /// punch, no generation record and zero diagnostics.
    pub fn new(params: ModelParams, cell: [f64; 2], tubes: Vec<Tube>) -> Scene {
        Scene {
            params,
            cell,
            tubes,
            ..Scene::default()
        }
    }

    /// Cell area, um^2.
    pub fn cell_area(&self) -> f64 {
        self.cell[0] * self.cell[1]
    }

    /// Total number of elements.
    pub fn n_elements(&self) -> usize {
        self.tubes.iter().map(|t| t.n_elem()).sum()
    }
}
