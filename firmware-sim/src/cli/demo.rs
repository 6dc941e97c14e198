//! `stencil-sim demo`: the command line of the localhost swarm demo ([`crate::demo`], which
//! flies it): parses the flags into [`Options`] and runs it.

use std::path::PathBuf;

use anyhow::{bail, Result};

use crate::autopilot::Flavour;
use crate::demo::{self, Law, MeshKind, Options};

/// The demo's defaults, which the flags' defaults show.
fn d() -> Options {
    Options::default()
}

/// Arguments of `stencil-sim demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of vehicles (and daemons).
    #[arg(long, default_value_t = d().vehicles)]
    pub vehicles: usize,
    /// Seconds flown in each mode (floppy, then rigid).
    #[arg(long, default_value_t = d().duration)]
    pub duration: f64,
    /// R.m.s. speed of the turbulent wind, m/s.
    #[arg(long, default_value_t = d().speed)]
    pub speed: f64,
    /// Seed of the synthetic wind's realisation (the random angles of eq. S2 and the λ draws).
    #[arg(long, default_value_t = d().wind_seed)]
    pub wind_seed: u64,
    /// Output directory (summary.json, pictures, logs, ground truth).
    #[arg(long, default_value_os_t = d().out)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = d().autopilot)]
    pub autopilot: Flavour,
    /// A `stencil-sim run` configuration whose plant, estimate and wind are used.
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Ring radius R_s, m.
    #[arg(long, default_value_t = d().radius)]
    pub radius: f64,
    /// h_X of Model A (floppy), per unit mass, s⁻².
    #[arg(long, default_value_t = d().h_floppy, allow_hyphen_values = true)]
    pub h_floppy: f64,
    /// h_X of Model B (rigid), per unit mass, s⁻².
    #[arg(long, default_value_t = d().h_rigid, allow_hyphen_values = true)]
    pub h_rigid: f64,
    /// Non-affine velocity damping of Model A, s⁻¹ (`control.damping`; 0 = the paper's force).
    #[arg(long, default_value_t = d().damping_floppy)]
    pub damping_floppy: f64,
    /// Non-affine velocity damping of Model B, s⁻¹.
    #[arg(long, default_value_t = d().damping_rigid)]
    pub damping_rigid: f64,
    /// Formation altitude, m.
    #[arg(long, default_value_t = d().altitude)]
    pub altitude: f64,
    /// Ground spacing of the vehicles' spawn grid, m (each has its own home and local frame).
    #[arg(long, default_value_t = d().spacing)]
    pub spacing: f64,
    /// What flies the slots: the non-affine force, or the baseline of per-drone absolute
    /// position hold (the autopilot holding each fixed slot).
    #[arg(long, value_enum, default_value_t = d().law.into())]
    pub law: LawArg,
    /// After the flight, fly the same swarm in the same wind with position hold, judge both over
    /// the same time windows, and write `comparison.json` (docs/results.md).
    #[arg(long)]
    pub compare: bool,
    /// How the daemons' mesh is wired on this machine.
    #[arg(long, value_enum, default_value_t = d().mesh.into())]
    pub mesh: MeshArg,
    /// Fly an unsigned mesh (by default the demo makes a key with `stencil keygen` and every
    /// daemon and ground command signs with it).
    #[arg(long)]
    pub unsigned: bool,
    /// Serve the live view (`stencil view`, with the simulator's true vorticity under the
    /// swarm) on 127.0.0.1:PORT (default 8080) and print its URL (docs/view.md).
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8080")]
    pub view: Option<u16>,
    /// Kill this many daemons (slots 1…K, SIGKILL) a third into the floppy phase: their
    /// vehicles hover where they were; the survivors re-slot and keep clear of them.
    #[arg(long, default_value_t = d().kill_daemons)]
    pub kill_daemons: usize,
    /// Seconds flown rigid (default: `--duration`).
    #[arg(long)]
    pub rigid_duration: Option<f64>,
    /// Model A's hold on the ring's affine mode: stiffness, s⁻² (`control.affine_hold`).
    #[arg(long, default_value_t = d().affine_k)]
    pub affine_k: f64,
    /// … and damping of the affine velocity field, s⁻¹.
    #[arg(long, default_value_t = d().affine_c)]
    pub affine_c: f64,
    /// Drop each daemon → daemon mesh datagram with this probability (0 … 1), independently
    /// per copy, in a relay between the daemons (`--mesh fanout`; ground tools are not relayed).
    #[arg(long, default_value_t = d().mesh_loss)]
    pub mesh_loss: f64,
    /// Delay each relayed copy by a uniform random time in [0, S] s (copies may be reordered).
    #[arg(long, default_value_t = d().mesh_delay)]
    pub mesh_delay: f64,
    /// Seed of the relay's loss and delay draws (the same seed, the same fates).
    #[arg(long, default_value_t = d().mesh_seed)]
    pub mesh_seed: u64,
    /// Give every vehicle a GCS link (its autopilot's second MAVLink link, as PX4 SITL's)
    /// streaming to 127.0.0.1:`--gcs-port`, so QGroundControl or MAVProxy on this host can
    /// watch the demo, see every daemon (component 191, routed by the autopilots) and command
    /// the swarm through an autopilot (configs/qgc/MavlinkActions.json; docs/deploy.md).
    #[arg(long)]
    pub gcs: bool,
    /// Where the GCS links stream (QGroundControl and MAVProxy listen on 14550).
    #[arg(long, default_value_t = d().gcs_port, requires = "gcs")]
    pub gcs_port: u16,
    /// Fly in this process on the simulator's clock, as fast as the machine goes: the real
    /// daemon cores and autopilot emulation joined by in-memory links (signed mesh frames),
    /// the ground's commands scripted (docs/firmware-sim.md, "In-process flights").
    #[arg(long)]
    pub in_process: bool,
    /// With --in-process: simulator seconds before the ground's first command (to line the
    /// flight's phases up in time with a real-time one, whose tools start later).
    #[arg(long, default_value_t = d().start_after)]
    pub start_after: f64,
    /// Report at this rate (Hz) to the peers a daemon does not need at the full 20 Hz: its
    /// stencil support and near vehicles ask for every report (`mesh.far`, docs/protocol.md;
    /// fan-out only). For large swarms: a report's sends grow with N, not N².
    #[arg(long, value_name = "HZ")]
    pub mesh_far_rate: Option<f64>,
    /// Fly the probe flight: 24 drones, R_s = 12 m, 10 s floppy, 300 s rigid where those flags
    /// are left at their defaults (docs/view.md, "A probe flight").
    #[arg(long)]
    pub probe: bool,
    /// With --in-process: the probe's A_sat from a calibration flight (S_U = S_F/(A_sat γ²)).
    #[arg(long)]
    pub probe_a_sat: Option<f64>,
    /// With --in-process: the noise floor of a calm-air probe flight (its `probe/summary.json`,
    /// flown with `--speed 0`), subtracted from S_F bin by bin before the fit.
    #[arg(long)]
    pub probe_floor: Option<std::path::PathBuf>,
    /// Do not fly the probe recipe in-process after a flight over sockets (by default the
    /// demo does, ≈ 30–50 s more on two cores, and prints its reading: the real-time
    /// flight's short rigid window is too short to measure S_F's slope; docs/view.md,
    /// "A probe flight").
    #[arg(long)]
    pub no_probe_flight: bool,
}

/// `--mesh`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MeshArg {
    /// Each daemon on its own loopback port, sending to every peer (no set-up, no root).
    Fanout,
    /// One multicast group (239.255.42.1) on a shared port, as between hosts on a radio
    /// network: one send per report. Needs an interface with multicast and a route for
    /// 224.0.0.0/4 — e.g. run the demo inside `unshare -rn` with `lo` set up (docs/deploy.md).
    Multicast,
}

/// `--law`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LawArg {
    Stencil,
    PositionHold,
}

impl From<LawArg> for Law {
    fn from(l: LawArg) -> Self {
        match l {
            LawArg::Stencil => Law::Stencil,
            LawArg::PositionHold => Law::PositionHold,
        }
    }
}

impl From<Law> for LawArg {
    fn from(l: Law) -> Self {
        match l {
            Law::Stencil => LawArg::Stencil,
            Law::PositionHold => LawArg::PositionHold,
        }
    }
}

impl From<MeshArg> for MeshKind {
    fn from(m: MeshArg) -> Self {
        match m {
            MeshArg::Fanout => MeshKind::Fanout,
            MeshArg::Multicast => MeshKind::Multicast,
        }
    }
}

impl From<MeshKind> for MeshArg {
    fn from(m: MeshKind) -> Self {
        match m {
            MeshKind::Fanout => MeshArg::Fanout,
            MeshKind::Multicast => MeshArg::Multicast,
        }
    }
}

impl From<Args> for Options {
    fn from(a: Args) -> Self {
        Options {
            vehicles: a.vehicles,
            duration: a.duration,
            speed: a.speed,
            wind_seed: a.wind_seed,
            out: a.out,
            autopilot: a.autopilot,
            sim_config: a.sim_config,
            radius: a.radius,
            h_floppy: a.h_floppy,
            h_rigid: a.h_rigid,
            damping_floppy: a.damping_floppy,
            damping_rigid: a.damping_rigid,
            altitude: a.altitude,
            spacing: a.spacing,
            law: a.law.into(),
            compare: a.compare,
            mesh: a.mesh.into(),
            unsigned: a.unsigned,
            view: a.view,
            kill_daemons: a.kill_daemons,
            rigid_duration: a.rigid_duration,
            affine_k: a.affine_k,
            affine_c: a.affine_c,
            mesh_loss: a.mesh_loss,
            mesh_delay: a.mesh_delay,
            mesh_seed: a.mesh_seed,
            gcs: a.gcs,
            gcs_port: a.gcs_port,
            in_process: a.in_process,
            start_after: a.start_after,
            mesh_far_rate: a.mesh_far_rate,
            probe: a.probe,
            probe_a_sat: a.probe_a_sat,
            probe_floor: a.probe_floor,
            probe_flight: !a.no_probe_flight,
        }
    }
}

/// Flies the demo; an error when it could not be flown, or when its verdict is FAIL.
pub fn main(a: Args) -> Result<()> {
    if !demo::run(a.into())? {
        bail!("demo verdict: FAIL");
    }
    Ok(())
}
