//! Analysis of scenes and runs: turf statistics (tortuosity, line density, heights, mass
//! density), compression measurements (modulus, peak, sigma_b, wavelength, binormals),
//! where the turf buckles (local strain per band of relaxed height), line fits and
//! ensemble statistics (bootstrap intervals over realizations). Connectivity is counted
//! by the contact module.
//!
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod buckling;
pub mod ensemble;
pub mod fit;
pub mod measure;
pub mod stats;

pub use stats::{TurfStats, turf_stats};

/// The version of the measurements (the definitions of E, the first peak, sigma_b, lambda,
/// ...), recorded with the observables of every finished job. A changed definition bumps
/// it; `campaign report` then re-measures a finished campaign from its final checkpoints
/// instead of re-running it (the model version and the jobs' ids are unchanged). History:
/// 1, E the steepest 0.005 window before the first peak (ledgers without a recorded
/// version); 2, E the least-squares slope over strain 0.0025..0.0125 (issue 27); 3, the
/// relaxation's equilibrium criterion recorded with every job (`equilibrium_us`,
/// `equilibrium_drift`, `equilibrium_kinetic`, `relax_end_us`; issue 28 item 3).
pub const ANALYSIS_VERSION: &str = "turfsim-analysis/3";

/// The analysis version of observables recorded without one (before versions existed).
pub const ANALYSIS_VERSION_UNRECORDED: &str = "turfsim-analysis/1";
