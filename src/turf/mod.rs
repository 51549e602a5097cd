//! Virtual turf generation (paper section 3, SPEC section 6): seeds by random sequential
//! adsorption in the periodic cell, constrained random walks, C2 cubic splines through the
//! control points, tubes cut by arc length into equal elements, projected onto the
//! inextensibility constraints, without initial overlaps. The algorithm and its choices are
//! documented in docs/turf.md.
//!
//! Physics only: nothing here knows about storage, campaigns or the command line.

pub mod generate;
pub mod overlap;
pub mod rng;
pub mod seeds;
pub mod spec;
pub mod spline;
pub mod walk;

pub use generate::{GenerationReport, generate, tube_from_curve, tube_from_spline};
pub use spec::{BaseTangent, RSA_JAMMING_COVERAGE, TurfError, TurfSpec};
pub use walk::WalkAngles;
