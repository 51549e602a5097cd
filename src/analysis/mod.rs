//! Analysis of scenes: turf statistics (tortuosity, line density, heights, mass density).
//! Connectivity and the mechanical measurements live with their producers.
//!
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod stats;

pub use stats::{TurfStats, turf_stats};
