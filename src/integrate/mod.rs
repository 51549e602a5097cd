//! Time integration: half-step leapfrog with per-tube constraint projection, damping and
//! boundary conditions; and the static (Newton) path used for validation.

pub mod band;
pub mod lanes;
pub mod leapfrog;
pub mod mass;
pub mod statics;

pub use leapfrog::{
    EndLoads, ImpulseEnd, StepConfig, StepError, StepStats, TubeWork, advance_tube, apply_impulses,
};
