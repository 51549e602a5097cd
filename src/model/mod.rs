//! The physical model: units, parameters, the 3-vector type, the Hermite elastica element
//! and tubes.
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod element;
pub(crate) mod fields;
pub mod params;
pub mod scene;
pub mod tube;
pub mod units;
pub mod vec3;

pub use element::ElementMatrices;
pub use params::{FrictionScheme, ModelParams, ParamError, PunchStick};
pub use scene::{Diagnostics, FrictionMemory, Generation, Punch, Scene};
pub use tube::{EndBc, Tube};
pub use vec3::Vec3;
