//! stencil-sim: the turbulent-wind plant, simulated autopilots, and the paper's experiments.
//!
//! Pure cores (`wind`, `plant`, autopilot state machines) with thin shells (`cli`, the
//! async endpoint runner) around them; `demo` is the localhost swarm demo as a library.
// The demo's summary.json is one `serde_json::json!` literal of ~50 fields (demo::report).
#![recursion_limit = "256"]

pub mod autopilot;
pub mod campaign;
pub mod cli;
pub mod demo;
pub mod experiments;
pub mod inproc;
pub mod json_physics;
pub mod multicopter;
pub mod plant;
pub mod procstat;
pub mod px4_hil;
pub mod regime;
pub mod sim;
pub mod vehicle;
pub mod wind;
