//! Simulation stages (relax, compress) over whole scenes, and the observers that record
//! their series. Physics only: no storage, no command line.

pub mod stage;

pub use stage::{Sample, StageKind, StageState};
