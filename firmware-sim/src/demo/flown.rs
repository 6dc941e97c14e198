//! What one flight of the demo left behind for judging, whichever way it was flown (child
//! processes over sockets, or in-process).

use super::judge;
use super::processes::ProcReport;
use super::relay::RelayCounters;
use crate::sim::config::SimConfig;

/// What one flight left behind for judging.
pub struct Flown {
    /// Simulator times: formation reached, mode command, end of the flight.
    pub t_floppy: f64,
    pub t_switch: f64,
    pub t_end: f64,
    pub samples: Vec<judge::Sample>,
    pub stats: Vec<serde_json::Value>,
    pub mode_line: serde_json::Value,
    pub unix_switch: f64,
    pub landed: bool,
    /// The processes' CPU and memory (a flight over sockets; None in-process).
    pub procs: Option<ProcReport>,
    pub cfg: SimConfig,
    /// Slots whose daemons were killed (`--kill-daemons`), and when (simulator time).
    pub killed: Vec<usize>,
    pub t_kill: Option<f64>,
    /// The daemons over the flight, about once a minute (a soak's evidence).
    pub health: Vec<Health>,
    /// The mesh relay's counters (`--mesh-loss`, `--mesh-delay`).
    pub relay: Option<RelayCounters>,
    /// How fast an in-process flight went (None over sockets: real time).
    pub speed: Option<Speed>,
}

impl Flown {
    /// Start of the settled rigid window: 10 s after the switch, or half the rigid phase if
    /// shorter.
    pub fn settled_from(&self) -> f64 {
        self.t_switch + (0.5 * (self.t_end - self.t_switch)).min(10.0)
    }
}

/// Simulated seconds flown, the wall seconds they took, and their ratio.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Speed {
    pub sim_s: f64,
    pub wall_s: f64,
    pub factor: f64,
}

/// One sample of the daemons' health in flight.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Health {
    /// Wall seconds since formation was reached.
    pub wall_s: f64,
    /// Resident memory per live daemon, MiB: mean and max.
    pub rss_mib_mean: f64,
    pub rss_mib_max: f64,
    /// Stale-neighbour events so far, summed over the daemons' stats files.
    pub stale_neighbour_events: u64,
}
