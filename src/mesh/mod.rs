//! The swarm mesh: who is where, and which model the swarm flies, as heard from the others.
//!
//! Pure parts: [`wire`] (MAVLink frames ↔ messages, signing), [`peers`] (the latest report of
//! every roster member, staleness, extrapolation), [`mode`] (agreeing on floppy/rigid). The
//! shell: [`socket`] (UDP fan-out / broadcast).

pub mod mode;
pub mod peers;
pub mod socket;
pub mod wire;
