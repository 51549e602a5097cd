//! The physical model: units, parameters, the Hermite elastica element and tubes.
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod element;
pub mod params;
pub mod scene;
pub mod tube;
pub mod units;

pub use element::ElementMatrices;
pub use params::{ModelParams, ParamError, PunchStick};
pub use scene::{Diagnostics, Generation, Punch, Scene};
pub use tube::{EndBc, Tube, Vec3};
