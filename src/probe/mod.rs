//! The swarm as a turbulence probe, from what the ground hears: the flight log (`log`), the
//! swarm at one instant with ground-computed force vectors (`snapshot`), the structure function
//! (`structure`) and the analysis of a recorded flight (`analyze`, `stencil analyze`).

pub mod analyze;
pub mod bootstrap;
pub mod breathing;
pub mod calibration;
#[cfg(test)]
mod known_slope;
pub mod log;
#[cfg(feature = "view")]
pub mod plots;
pub mod record;
pub mod snapshot;
pub mod structure;
pub mod verdict;
