//! Stencil: keep a drone swarm in a pattern in turbulent wind by suppressing only the
//! non-affine part of each neighbourhood's deformation, and read the turbulence off the forces.
//!
//! - [`formation`]: the pure math of the seed paper (no I/O).
//! - [`config`]: the typed swarm file, validated once at start-up.
//! - [`inspect`]: `stencil forces`, every bot's χ and force at given positions.
//! - [`mesh`]: the mesh protocol, signing, the peer table, agreement and commands (pure).
//! - [`daemon`]: `stencil daemon`, a pure router over its parts + a tokio shell.
//! - [`ground`]: the ground station (`stencil mode|status|swarm|keygen`).
//! - [`fcu`]: PX4/ArduPilot conventions and the autopilot link's shell.
//! - [`separation`]: keeping clear of other vehicles (a setpoint filter).
//! - [`setpoint`]: force → bounded acceleration setpoint (limits, geofence, altitude hold).
//! - `plot` (feature `plot`): the pictures' common parts, for `stencil analyze` and the demo.

pub mod config;
pub mod daemon;
pub mod fcu;
pub mod formation;
#[doc(hidden)]
pub mod fuzzing;
pub mod ground;
pub mod inspect;
pub mod mesh;
#[cfg(feature = "plot")]
pub mod plot;
pub mod probe;
pub mod separation;
pub mod setpoint;
pub mod tune;
#[cfg(feature = "view")]
pub mod view;
