//! The swarm mesh: who is where, which model the swarm flies and which commands it took, as
//! heard from the others.
//!
//! Pure parts: [`protocol`] (every message, command and status word), [`wire`] (MAVLink frames
//! ↔ messages, signing), [`signing`] (the replay policy), [`peers`] (the latest believable
//! report of every roster member), [`mode`] (agreeing on floppy/rigid), [`commands`]
//! (at-most-once delivery, the relay budget), [`subscribers`] (ground stations' status
//! subscriptions), [`rates`] (who gets every report, `mesh.far`), [`admission`] (which waiting datagrams
//! are decoded: flood isolation). The shell: [`socket`] (UDP fan-out / broadcast).

pub mod admission;
pub mod commands;
pub mod mode;
pub mod peers;
pub mod protocol;
pub mod rates;
pub mod signing;
pub mod socket;
pub mod subscribers;
pub mod wire;
