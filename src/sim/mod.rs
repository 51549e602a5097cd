//! Simulation stages (relax, compress) over whole scenes, and the observers that record
//! their series. Physics only: no storage, no command line.

pub mod engine;
pub mod stage;
pub mod stages;

pub use engine::{Engine, FieldReport, ForceField, NoField, SimError, StepReport};
pub use stage::{IntervalSums, Sample, StageKind, StageState};
pub use stages::{CompressSettings, RelaxSettings};
