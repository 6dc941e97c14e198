//! One flight in one process: the simulator's [`World`] (plants, estimators, the PX4/ArduPilot
//! emulation) and N real daemon cores ([`stencil::daemon::Daemon`]) joined by in-memory links,
//! all on the simulator's clock. The copper-rs pattern: the sources and sinks are swapped —
//! sockets for queues — and nothing else changes:
//!
//! - **autopilot link**: the autopilots' messages go to their daemon as typed MAVLink values
//!   with the header the simulator would have framed, in the order the simulator's shell
//!   sends them (after each physics tick); the daemon's go back the same way and are handled
//!   before the next tick, as the shell handles what arrived while it slept;
//! - **mesh**: real MAVLink 2 frames, signed by each daemon's own [`Codec`] when the swarm is
//!   signed, queued per daemon and drained on its control tick exactly as the socket shell
//!   drains its socket (dated by [`Pace::drained_at`]);
//! - **timers**: control on the own position's arrival, the watchdog, the status — the same
//!   [`Pace`] and rates as `stencil daemon`'s shell, on the simulator's time; the signing
//!   clock is that time plus a fixed UNIX epoch ([`UNIX_AT_ZERO`]);
//! - **ground**: the demo's commands from a scripted [`Ground`].
//!
//! Pure: no sockets, no clocks, no threads; the same inputs give the same flight, bit for bit.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use stencil::config::{ConfigError, SwarmFile};
use stencil::daemon::pace::{Every, Pace, STATUS_HZ, WATCHDOG_HZ};
use stencil::daemon::{Daemon, Out, Settings};
use stencil::formation::Point;
use stencil::mesh::protocol::COMPONENT;
use stencil::mesh::wire::Codec;

use super::ground::{Ground, Script};
use crate::autopilot::{Event, Outbox};
use crate::sim::config::SimConfig;
use crate::sim::truth::VehicleTruth;
use crate::sim::world::{World, WorldError};

/// The signing clock at simulator time 0: 2027-01-01T00:00:00Z, s. Any fixed epoch after the
/// MAVLink signing epoch (2015) does; fixed, so a flight repeats bit for bit.
pub const UNIX_AT_ZERO: f64 = 1_798_761_600.0;
/// Where the in-memory mesh says frames come from (never bound: addresses only name the
/// queues): daemon `i` at port `MESH_PORT + i`, the ground station at [`GROUND_ADDR`].
pub const MESH_PORT: u16 = 15_000;
pub const GROUND_ADDR: ([u8; 4], u16) = ([127, 0, 0, 1], 14_999);
/// The autopilot's address as the daemon sees it (its session locks onto it).
const FCU_ADDR: ([u8; 4], u16) = ([127, 0, 0, 1], 14_540);

#[derive(Debug, thiserror::Error)]
pub enum InProcessError {
    #[error("the simulator: {0}")]
    World(WorldError),
    #[error("the swarm file: {0}")]
    Swarm(ConfigError),
    #[error("the swarm file has {swarm} slots, the simulator {sim} vehicles")]
    Size { swarm: usize, sim: usize },
}

/// One daemon and its side of the links.
struct Node {
    daemon: Daemon,
    codec: Codec,
    pace: Pace,
    watchdog: Every,
    status: Every,
    sysid: u8,
    fcu_seq: u8,
    /// The simulator's sequence byte on this vehicle's link.
    sim_seq: u8,
    /// Mesh datagrams waiting to be drained: sender, bytes.
    inbox: Vec<(SocketAddr, Vec<u8>)>,
    /// Frames for the autopilot, handled before the next physics tick.
    to_fcu: Vec<(MavHeader, apm::MavMessage)>,
}

/// One recorded ground-truth sample (every vehicle) at simulator time `t`.
pub struct TruthSample {
    pub t: f64,
    pub vehicles: Vec<VehicleTruth>,
}

/// The in-process flight.
pub struct InProcess {
    world: World,
    nodes: Vec<Node>,
    addrs: Vec<SocketAddr>,
    ground: Ground,
    ground_inbox: Vec<Vec<u8>>,
    outbox: Outbox,
    ticks: u64,
    truth_every: u64,
    truth: Vec<TruthSample>,
    events: Vec<(u8, Event)>,
}

fn mesh_addr(i: usize) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], MESH_PORT + i as u16))
}

impl InProcess {
    /// The world of `sim` (one onboard link per vehicle), a daemon per slot of `file` signing
    /// with `key`, the ground flying `script`. Ground truth is kept at `sim.truth.rate_hz`.
    pub fn new(
        sim: &SimConfig,
        file: &SwarmFile,
        key: Option<[u8; 32]>,
        script: Script,
    ) -> Result<Self, InProcessError> {
        let world = World::new(sim, 1).map_err(InProcessError::World)?;
        let swarm = file.build().map_err(InProcessError::Swarm)?;
        let n = swarm.len();
        if n != world.len() {
            return Err(InProcessError::Size { swarm: n, sim: world.len() });
        }
        let mesh = file.mesh.clone().ok_or_else(|| {
            InProcessError::Swarm(ConfigError::MissingSection { path: file.path.clone(), section: "mesh" })
        })?;
        let mut nodes = Vec::with_capacity(n);
        for slot in 0..n {
            let mut s = Settings::from_file(file, n, slot).map_err(InProcessError::Swarm)?;
            s.unix_at_zero = UNIX_AT_ZERO;
            let sysid = s.sysid;
            let pace = Pace::new(s.control_rate, mesh.rate_hz);
            let daemon = Daemon::new(s, swarm.clone()).map_err(InProcessError::Swarm)?;
            let codec =
                Codec::new(sysid, COMPONENT, key).with_signing_state(0, mesh.signing_window_s, &Default::default());
            nodes.push(Node {
                daemon,
                codec,
                pace,
                watchdog: Every::new(WATCHDOG_HZ, 0.0),
                status: Every::new(STATUS_HZ, 0.0),
                sysid,
                fcu_seq: 0,
                sim_seq: 0,
                inbox: Vec::new(),
                to_fcu: Vec::new(),
            });
        }
        let roster = nodes.iter().map(|n| n.sysid).collect();
        Ok(Self {
            truth_every: (sim.physics_hz / sim.truth.rate_hz).round().max(1.0) as u64,
            world,
            nodes,
            addrs: (0..n).map(mesh_addr).collect(),
            ground: Ground::new(roster, key, script),
            ground_inbox: Vec::new(),
            outbox: Outbox::default(),
            ticks: 0,
            truth: Vec::new(),
            events: Vec::new(),
        })
    }

    pub fn time(&self) -> f64 {
        self.world.time()
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn ground(&self) -> &Ground {
        &self.ground
    }

    /// Whether the ground's script has ended (landed, or a step failed).
    pub fn done(&self) -> bool {
        self.ground.done()
    }

    /// Every daemon's counters ([`stencil::daemon::stats::Stats`]), in slot order.
    pub fn stats(&mut self) -> Vec<serde_json::Value> {
        self.nodes.iter_mut().map(|n| serde_json::to_value(n.daemon.stats()).unwrap_or_default()).collect()
    }

    /// The ground truth recorded so far, and the autopilots' events.
    pub fn truth(&self) -> (&[TruthSample], &[(u8, Event)]) {
        (&self.truth, &self.events)
    }

    /// Runs until the script ends or the simulator's clock reaches `limit`.
    pub fn run(&mut self, limit: f64) {
        while !self.done() && self.time() < limit {
            self.step();
        }
    }

    /// One physics tick and everything that happens on it, in the simulator shell's order:
    /// frames that arrived are handled, physics steps, the streams due go out (each handled by
    /// its daemon as it arrives), then the daemons' timers and the ground.
    pub fn step(&mut self) {
        for i in 0..self.nodes.len() {
            let frames = std::mem::take(&mut self.nodes[i].to_fcu);
            for (h, m) in &frames {
                self.world.handle(i, 0, h, m, &mut self.outbox);
            }
            self.deliver_to_daemon(i);
        }
        self.world.step();
        let t = self.world.time();
        let unix = UNIX_AT_ZERO + t;
        for i in 0..self.nodes.len() {
            self.world.emit(i, &mut self.outbox);
            self.deliver_to_daemon(i);
        }
        for i in 0..self.nodes.len() {
            let node = &mut self.nodes[i];
            if node.watchdog.fired(t) && node.pace.on_watchdog(t) {
                let mut out = node.daemon.control(t);
                let at = node.pace.drained_at(t);
                out.extend(self.drain(i, at, unix));
                self.route(i, out, unix);
            }
            let node = &mut self.nodes[i];
            if node.status.fired(t) {
                let out = node.daemon.status(t);
                self.route(i, out, unix);
            }
        }
        for bytes in self.ground.advance(t, unix) {
            for q in 0..self.nodes.len() {
                self.nodes[q].inbox.push((SocketAddr::from(GROUND_ADDR), bytes.clone()));
            }
        }
        for bytes in std::mem::take(&mut self.ground_inbox) {
            self.ground.hear(t, unix, &bytes);
        }
        self.ticks += 1;
        self.events.extend(self.world.drain_events());
        if self.ticks % self.truth_every == 0 {
            let mut vehicles = Vec::with_capacity(self.nodes.len());
            self.world.truth(&mut vehicles);
            self.truth.push(TruthSample { t, vehicles });
        }
    }

    /// The autopilot's frames in the outbox to vehicle `i`'s daemon, one by one (the
    /// simulator sends one frame per datagram; the daemon's shell paces each).
    fn deliver_to_daemon(&mut self, i: usize) {
        if self.outbox.msgs.is_empty() {
            return;
        }
        let t = self.world.time();
        let unix = UNIX_AT_ZERO + t;
        let from = Some(SocketAddr::from(FCU_ADDR));
        let msgs = std::mem::take(&mut self.outbox.msgs);
        for (_, m) in msgs {
            let node = &mut self.nodes[i];
            // The simulator frames as system i + 1, component 1 (its shell's `send_all`).
            let h = MavHeader { system_id: (i + 1) as u32, component_id: 1, sequence: node.sim_seq };
            node.sim_seq = node.sim_seq.wrapping_add(1);
            let (handled, position) = node.daemon.on_fcu(t, from, &h, &m);
            let mut out = Vec::new();
            match position.then(|| node.pace.on_position(t)).flatten() {
                Some(tick) => {
                    let at = node.pace.drained_at(t);
                    let drained = self.drain(i, at, unix);
                    let node = &mut self.nodes[i];
                    out = node.daemon.control(t);
                    out.extend(handled);
                    out.extend(drained);
                    if tick.publish {
                        out.extend(node.daemon.publish(t));
                    }
                }
                None => out.extend(handled),
            }
            self.route(i, out, unix);
        }
    }

    /// Daemon `i`'s mesh queue, handed to it as heard at `at`.
    fn drain(&mut self, i: usize, at: f64, unix: f64) -> Vec<Out> {
        let node = &mut self.nodes[i];
        let inbox = std::mem::take(&mut node.inbox);
        let mut out = Vec::new();
        for (from, bytes) in &inbox {
            out.extend(node.daemon.on_datagram(at, unix, &mut node.codec, *from, bytes));
        }
        out
    }

    /// Daemon `i`'s output to where it goes: the autopilot's queue, every peer's mesh queue,
    /// one address (a reply), or the subscribed ground stations as far as their credit goes.
    fn route(&mut self, i: usize, out: Vec<Out>, unix: f64) {
        for o in out {
            let node = &mut self.nodes[i];
            match o {
                Out::Fcu(m) => {
                    let h = MavHeader { system_id: node.sysid as u32, component_id: COMPONENT, sequence: node.fcu_seq };
                    node.fcu_seq = node.fcu_seq.wrapping_add(1);
                    node.to_fcu.push((h, m));
                }
                Out::Mesh(m) => {
                    let frame = node.codec.encode(unix, &m);
                    let me = self.addrs[i];
                    for (q, peer) in self.nodes.iter_mut().enumerate() {
                        if q != i {
                            peer.inbox.push((me, frame.clone()));
                        }
                    }
                }
                Out::Peers(slots, m) => {
                    let frame = node.codec.encode(unix, &m);
                    let me = self.addrs[i];
                    let n = self.nodes.len();
                    for q in slots.into_iter().filter(|&q| q != i && q < n) {
                        self.nodes[q].inbox.push((me, frame.clone()));
                    }
                }
                Out::Reply(to, m) => {
                    let frame = node.codec.encode(unix, &m);
                    self.send_to(i, to, frame);
                }
                Out::Subscribers(m) => {
                    let frame = node.codec.encode(unix, &m);
                    for to in node.daemon.charge_subscribers(frame.len()) {
                        self.send_to(i, to, frame.clone());
                    }
                }
            }
        }
    }

    fn send_to(&mut self, from: usize, to: SocketAddr, frame: Vec<u8>) {
        if to == SocketAddr::from(GROUND_ADDR) {
            self.ground_inbox.push(frame);
        } else if let Some(q) = self.addrs.iter().position(|a| *a == to) {
            let me = self.addrs[from];
            self.nodes[q].inbox.push((me, frame));
        }
    }
}

/// A truth sample's horizontal positions, velocities and accelerations, in slot order (the
/// samples of [`crate::demo::judge`], built without the text round trip: serde_json writes
/// an f64 so that it reads back the same).
pub fn horizontal(s: &TruthSample) -> (Vec<Point<2>>, Vec<Point<2>>, Vec<Point<2>>) {
    let xy = |v: [f64; 3]| Point::<2>::new(v[0], v[1]);
    (
        s.vehicles.iter().map(|v| xy(v.pos)).collect(),
        s.vehicles.iter().map(|v| xy(v.vel)).collect(),
        s.vehicles.iter().map(|v| xy(v.acc)).collect(),
    )
}
