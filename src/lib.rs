//! Stencil: keep a drone swarm in a pattern in turbulent wind by suppressing only the
//! non-affine part of each neighbourhood's deformation, and read the turbulence off the forces.
//!
//! - [`formation`]: the pure math of the seed paper (no I/O).
//! - [`config`]: the typed swarm file, validated once at start-up.

pub mod config;
pub mod formation;
pub mod inspect;
