//! Analysis: turf statistics, compression measurements, fits. Physics only (no storage).

pub mod fit;
pub mod measure;
