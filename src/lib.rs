//! Stencil: keep a drone swarm in a pattern in turbulent wind by suppressing only the
//! non-affine part of each neighbourhood's deformation, and read the turbulence off the forces.
//!
//! - [`formation`]: the pure math of the seed paper (no I/O).
//! - [`config`]: the typed swarm file, validated once at start-up.
//! - [`inspect`]: `stencil forces`, every bot's χ and force at given positions.
//! - [`mesh`]: the peer table the daemon's mesh fills (pure state).
//! - [`daemon`]: `stencil daemon` (flight sequence, control loop, mesh), pure core + tokio shell.
//! - [`setpoint`]: force → bounded acceleration setpoint (limits, geofence, altitude hold).

pub mod config;
pub mod daemon;
pub mod fcu;
pub mod formation;
pub mod inspect;
pub mod mesh;
pub mod setpoint;
