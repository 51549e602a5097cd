//! Analysis of scenes and runs: turf statistics (tortuosity, line density, heights, mass
//! density), compression measurements (modulus, peak, sigma_b, wavelength, binormals), line
//! fits and ensemble statistics (bootstrap intervals over realizations). Connectivity is
//! counted by the contact module.
//!
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod ensemble;
pub mod fit;
pub mod measure;
pub mod stats;

pub use stats::{TurfStats, turf_stats};
