//! What a demo flies: the plain options behind `stencil-sim demo`'s flags (the command line
//! in `cli::demo` parses into this; the regime map and the benchmarks fill it in directly).

use std::path::PathBuf;

use stencil::config::ControlLaw;

use crate::autopilot::Flavour;

/// The demo's options; `Default` is the demo's defaults (the flags' defaults are taken from it).
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Number of vehicles (and daemons).
    pub vehicles: usize,
    /// Seconds flown in each mode (floppy, then rigid).
    pub duration: f64,
    /// R.m.s. speed of the turbulent wind, m/s.
    pub speed: f64,
    /// Seed of the synthetic wind's realisation (the random angles of eq. S2 and the λ draws).
    pub wind_seed: u64,
    /// Output directory (summary.json, pictures, logs, ground truth).
    pub out: PathBuf,
    pub autopilot: Flavour,
    /// A `stencil-sim run` configuration whose plant, estimate and wind are used.
    pub sim_config: Option<PathBuf>,
    /// Ring radius R_s, m.
    pub radius: f64,
    /// h_X of Model A (floppy), per unit mass, s⁻².
    pub h_floppy: f64,
    /// h_X of Model B (rigid), per unit mass, s⁻².
    pub h_rigid: f64,
    /// Non-affine velocity damping of Model A, s⁻¹ (`control.damping`; 0 = the paper's force).
    pub damping_floppy: f64,
    /// Non-affine velocity damping of Model B, s⁻¹.
    pub damping_rigid: f64,
    /// Formation altitude, m.
    pub altitude: f64,
    /// Ground spacing of the vehicles' spawn grid, m (each has its own home and local frame).
    pub spacing: f64,
    /// What flies the slots.
    pub law: Law,
    /// After the flight, fly the same swarm in the same wind with position hold and compare.
    pub compare: bool,
    /// How the daemons' mesh is wired on this machine.
    pub mesh: MeshKind,
    /// Fly an unsigned mesh (by default every daemon and ground command signs with a new key).
    pub unsigned: bool,
    /// Serve the live view on 127.0.0.1:PORT.
    pub view: Option<u16>,
    /// Kill this many daemons (slots 1…K) a third into the floppy phase.
    pub kill_daemons: usize,
    /// Seconds flown rigid (default: `duration`).
    pub rigid_duration: Option<f64>,
    /// Model A's hold on the ring's affine mode: stiffness, s⁻² (`control.affine_hold`).
    pub affine_k: f64,
    /// … and damping of the affine velocity field, s⁻¹.
    pub affine_c: f64,
    /// Drop each daemon → daemon mesh datagram with this probability (0 … 1).
    pub mesh_loss: f64,
    /// Delay each relayed copy by a uniform random time in [0, S] s.
    pub mesh_delay: f64,
    /// Seed of the relay's loss and delay draws.
    pub mesh_seed: u64,
    /// Give every vehicle a GCS link streaming to 127.0.0.1:`gcs_port`.
    pub gcs: bool,
    pub gcs_port: u16,
    /// Fly in this process on the simulator's clock.
    pub in_process: bool,
    /// In-process: simulator seconds before the ground's first command.
    pub start_after: f64,
    /// Report at this rate (Hz) to the peers a daemon does not need at the full 20 Hz.
    pub mesh_far_rate: Option<f64>,
    /// Fly the probe flight's recipe ([`super::probe_flight::apply`]).
    pub probe: bool,
    /// In-process: the probe's A_sat from a calibration flight.
    pub probe_a_sat: Option<f64>,
    /// In-process: a calm-air probe flight's `probe/summary.json`, its S_F the noise floor.
    pub probe_floor: Option<std::path::PathBuf>,
    /// After a flight over sockets, fly the probe recipe in-process in the same wind seed and
    /// speed and print its reading ([`super::probe_flight::fly_beside`]): the real-time flight's
    /// short rigid window cannot measure a slope.
    pub probe_flight: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            vehicles: 16,
            duration: 30.0,
            speed: 0.5,
            wind_seed: 2026,
            out: PathBuf::from("demo-out"),
            autopilot: Flavour::Px4,
            sim_config: None,
            radius: 8.0,
            h_floppy: -0.5,
            h_rigid: -0.3,
            damping_floppy: 0.5,
            damping_rigid: 0.5,
            altitude: 10.0,
            spacing: 5.0,
            law: Law::Stencil,
            compare: false,
            mesh: MeshKind::Fanout,
            unsigned: false,
            view: None,
            kill_daemons: 0,
            rigid_duration: None,
            affine_k: 0.01,
            affine_c: 0.3,
            mesh_loss: 0.0,
            mesh_delay: 0.0,
            mesh_seed: 1,
            gcs: false,
            gcs_port: 14550,
            in_process: false,
            start_after: 0.0,
            mesh_far_rate: None,
            probe: false,
            probe_a_sat: None,
            probe_floor: None,
            probe_flight: true,
        }
    }
}

impl Options {
    /// Seconds flown rigid.
    pub fn rigid_s(&self) -> f64 {
        self.rigid_duration.unwrap_or(self.duration)
    }
}

/// How the daemons' mesh is wired on this machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshKind {
    /// Each daemon on its own loopback port, sending to every peer.
    Fanout,
    /// One multicast group (239.255.42.1) on a shared port.
    Multicast,
}

/// What flies the slots: the non-affine force, or per-drone absolute position hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Law {
    Stencil,
    PositionHold,
}

impl Law {
    /// The law's name in the swarm file and summary.json.
    pub fn toml(self) -> &'static str {
        match self {
            Law::Stencil => "stencil",
            Law::PositionHold => "position_hold",
        }
    }
}

impl From<Law> for ControlLaw {
    fn from(l: Law) -> Self {
        match l {
            Law::Stencil => ControlLaw::Stencil,
            Law::PositionHold => ControlLaw::PositionHold,
        }
    }
}
