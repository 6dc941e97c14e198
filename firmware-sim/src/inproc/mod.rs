//! Flights faster than real time, on the same code: the real daemon core and the real
//! autopilot emulation in one process, joined by in-memory links on the simulator's clock
//! ([`flight::InProcess`]), the ground's commands scripted on that clock ([`ground::Ground`]).
//! `stencil-sim demo --in-process` flies the demo's protocol this way (docs/firmware-sim.md,
//! "In-process flights").

pub mod flight;
pub mod ground;

pub use flight::{InProcess, InProcessError, TruthSample, UNIX_AT_ZERO};
pub use ground::{Milestones, ModeLine, Script};
