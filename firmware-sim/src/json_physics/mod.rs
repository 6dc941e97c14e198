//! `stencil-sim json-physics`: the 6-DoF multicopters of `crate::multicopter`, in one shared
//! wind field and on one clock, as ArduPilot SITL's JSON external physics for N instances.
//! Pure core — `protocol` (servo packet, JSON state), `lockstep` (when the world may step),
//! `world` (the vehicles and the wind), `config`, `truth` — and the socket shell `server`.

pub mod config;
pub mod lockstep;
pub mod protocol;
pub mod server;
pub mod truth;
pub mod world;

pub use config::JsonPhysicsConfig;
pub use server::{serve, ServeOptions, ServeStats};
