//! The localhost swarm demo (`stencil-sim demo`): `stencil-sim run` with N vehicles in wind,
//! N `stencil daemon` processes on loopback, the whole sequence flown through the real
//! command-line tools (`stencil swarm arm|takeoff|start|land`, `stencil mode rigid`): floppy,
//! then rigid, then land — or the same flight in this process on the simulator's clock. Judged
//! from the simulator's ground truth; writes `summary.json` and pictures to the output folder.
//!
//! The modules, from the bottom up: each imports only modules of the lines above its own.
//! 1. [`options`] what to fly, [`error`] what can stop it;
//! 2. [`judge`] pure judging of ground-truth samples, [`relay`] the lossy mesh relay,
//!    [`processes`] the child processes' supervision, [`wind`] the demo's wind;
//! 3. [`flown`] what a flight left behind;
//! 4. [`sim_config`] and [`swarm_file`] the flight's configuration, [`ground`] the ground tools;
//! 5. [`flight`] a flight over sockets, [`in_process`] one in this process;
//! 6. [`fly`] either;
//! 7. [`verdict`] a flight judged;
//! 8. [`report`] summary.json and the printed verdict, [`plots`] the pictures, [`probe`] and
//!    [`probe_flight`] the turbulence probe;
//! 9. [`compare`] against position hold;
//! 10. [`run`] the whole demo.

pub mod compare;
pub mod error;
pub mod flight;
pub mod flown;
pub mod fly;
pub mod ground;
pub mod in_process;
pub mod judge;
pub mod options;
pub mod plots;
pub mod probe;
pub mod probe_flight;
pub mod processes;
pub mod relay;
pub mod report;
pub mod run;
pub mod sim_config;
pub mod swarm_file;
pub mod verdict;
pub mod wind;

pub use error::DemoError;
pub use flown::{Flown, Health};
pub use options::{Law, MeshKind, Options};
pub use run::run;
