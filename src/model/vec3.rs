//! The Cartesian 3-vector of positions, tangents, velocities and forces, shared by the
//! element, the tube and everything built on them.

/// Cartesian 3-vector, um or um/us.
pub type Vec3 = nalgebra::Vector3<f64>;
