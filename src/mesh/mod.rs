//! The swarm mesh: who is where, as heard from the other drones.
//!
//! [`peers`] is the pure state (a table of the latest report of every roster member, with
//! staleness and extrapolation); the socket shell that fills it comes with the daemon.

pub mod peers;
