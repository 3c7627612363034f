//! Small-vector vocabulary shared by every crate of the workspace.

/// A 3-vector of `f64` (positions, velocities, forces, torques).
pub type Vec3 = nalgebra::Vector3<f64>;

/// The zero vector, usable in `const` contexts.
pub const ZERO: Vec3 = Vec3::new(0.0, 0.0, 0.0);
