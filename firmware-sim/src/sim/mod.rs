//! The simulation: N vehicles in one wind field (`world`, pure), its configuration, the ground
//! truth it records, and the async shell that connects it to UDP (`runner`, its sockets from
//! `sockets`, shared with the JSON backend).

pub mod config;
pub mod runner;
pub mod sockets;
pub mod truth;
pub mod world;
