//! Simulation stages (relax, compress) over whole scenes, and the observers that record
//! their series. Physics only: no storage, no command line.
//!
//! - [`engine`]: one time step of a whole scene (parallel tubes, contact, punch);
//! - [`equilibrium`]: when a relaxation has reached equilibrium, read off its series;
//! - [`stages`]: the relax and compress stages, started, advanced in chunks and finished;
//! - [`state`]: the stage state they advance and a checkpoint stores (kind, series, scene).

pub mod engine;
pub mod equilibrium;
pub mod stages;
pub mod state;

pub use engine::{Engine, FieldReport, ForceField, NoField, SimError, StepReport};
pub use stages::{CompressSettings, RelaxSettings};
pub use state::{IntervalSums, Sample, StageKind, StageState};
