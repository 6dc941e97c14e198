//! `stencil daemon`: one per drone, on its companion computer. It flies its slot of the
//! formation through the autopilot (PX4 OFFBOARD / ArduPilot GUIDED acceleration setpoints),
//! hears the other daemons on the mesh, and switches floppy ↔ rigid with the swarm.
//!
//! Pure: [`frame`] (local ↔ swarm frame), [`flight`] (the flight sequence), [`status`] (what a
//! daemon reports), [`core`] (messages and ticks in, messages out), [`latency`] (the live loop's
//! sense-to-setpoint window). Shell: [`run`].

pub mod core;
pub mod flight;
pub mod frame;
pub mod ground;
pub mod latency;
pub mod run;
pub mod status;
