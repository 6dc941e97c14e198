//! `stencil daemon`: one per drone, on its companion computer. It flies its slot of the
//! formation through the autopilot (PX4 OFFBOARD / ArduPilot GUIDED acceleration setpoints),
//! hears the other daemons on the mesh, and switches floppy ↔ rigid with the swarm.
//!
//! [`router::Daemon`] is a pure router over parts it owns, each pure and unit-tested:
//! [`autopilot`] (the autopilot session: trust, heartbeat, streams, readiness, frame, own
//! position, what is sent), [`control`] (positions in → setpoint out), [`flight`] (the flight
//! sequence), [`gcs`] (ground stations behind the autopilot), [`settings`], [`stats`]; the mesh
//! protocol is [`crate::mesh`]. Also pure: [`frame`] (local ↔ swarm frame), [`latency`], [`pace`]
//! (when the shell ticks, on any clock), [`clock`] (the daemon's time from the autopilot's).
//! The shell: [`run`] (sockets, timers, the clock, the state directory).

pub mod autopilot;
pub mod clock;
pub mod control;
pub mod flight;
pub mod frame;
pub mod gcs;
pub mod harness;
pub mod latency;
pub mod pace;
pub mod router;
#[cfg(test)]
mod router_tests;
pub mod run;
pub mod settings;
pub mod stats;

pub use router::{Daemon, Out};
pub use settings::Settings;
