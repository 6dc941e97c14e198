//! The socket shell of `json-physics`: one UDP socket per SITL instance, datagrams → protocol →
//! lock-step → world → replies to each instance's sender, ground truth to a file. Time here is
//! only for noticing a silent instance; the world's clock is the frames' steps.

use super::config::JsonPhysicsConfig;
use super::lockstep::{Arrival, Lockstep};
use super::protocol::ServoPacket;
use super::truth::Line;
use super::world::{MulticopterTruth, World};
use crate::sim::sockets::{self, SocketError};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

/// Errors of the shell.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Socket(#[from] SocketError),
    #[error("ground truth {0}: {1}")]
    Truth(std::path::PathBuf, std::io::Error),
    #[error("wind: {0}")]
    Wind(crate::sim::world::WindError),
    #[error(transparent)]
    Vehicle(#[from] crate::multicopter::ParamError),
}

/// How long to run.
#[derive(Clone, Debug, Default)]
pub struct ServeOptions {
    /// Stop when the world's clock reaches this, s; none = forever.
    pub duration: Option<f64>,
}

/// Counters of one run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ServeStats {
    /// World frames stepped.
    pub frames: u64,
    pub sim_time: f64,
    pub wall_time: f64,
    pub datagrams_in: u64,
    /// Datagrams that were not servo packets (dropped).
    pub malformed: u64,
    pub replies_out: u64,
    /// Repeated frames answered again with the last state.
    pub resends: u64,
    /// Repeated frames while the world was still waiting for other instances.
    pub waiting_repeats: u64,
    pub joins: u64,
    pub resets: u64,
    pub leaves: u64,
    pub missed_frames: u64,
    pub overruns: u64,
    pub send_errors: u64,
    /// Frames per wall second over the run.
    pub frame_rate: f64,
}

struct Datagram {
    instance: usize,
    from: SocketAddr,
    bytes: Vec<u8>,
}

struct Truth {
    path: std::path::PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

impl Truth {
    fn write(&mut self, line: &Line) -> Result<(), ServeError> {
        writeln!(self.out, "{}", line.to_json()).map_err(|e| ServeError::Truth(self.path.clone(), e))
    }
}

/// Serves `cfg.vehicles` SITL instances until `opts.duration` (or forever). `on_bound` gets the
/// bound address of each instance before the first packet is read. Call inside a tokio runtime.
pub async fn serve(
    cfg: JsonPhysicsConfig,
    opts: ServeOptions,
    on_bound: impl FnOnce(&[SocketAddr]),
) -> Result<ServeStats, ServeError> {
    let n = cfg.vehicles;
    let wind = crate::sim::world::wind_field(&cfg.wind).map_err(ServeError::Wind)?;
    let world = World::new(&cfg, wind)?;
    let ep = &cfg.endpoints;
    let mut sockets = Vec::with_capacity(n);
    let mut addrs = Vec::with_capacity(n);
    for i in 0..n {
        let port = if ep.port_base == 0 { 0 } else { ep.port_base + ep.port_stride * i as u16 };
        let s = sockets::udp(&ep.bind, port)?;
        addrs.push(s.local_addr().map_err(|e| SocketError::Bind(format!("{}:{port}", ep.bind), e))?);
        sockets.push(s);
    }
    on_bound(&addrs);
    tracing::info!(instances = n, first = %addrs[0], "json-physics: waiting for every SITL instance");
    let truth = open_truth(&cfg)?;
    let (tx, mut rx) = mpsc::unbounded_channel::<Datagram>();
    let tasks: Vec<_> =
        sockets.iter().enumerate().map(|(i, s)| tokio::spawn(receive(s.clone(), i, tx.clone()))).collect();
    drop(tx);

    let mut check = tokio::time::interval(Duration::from_millis(250));
    let mut session = Session::new(&cfg, world, sockets, truth);
    let start = Instant::now();
    loop {
        tokio::select! {
            d = rx.recv() => match d {
                Some(d) => session.arrive(d)?,
                None => break,
            },
            _ = check.tick() => session.drop_silent(Duration::from_secs_f64(cfg.stall_timeout_s))?,
        }
        if session.step_ready(opts.duration)? {
            break;
        }
    }
    for t in tasks {
        t.abort();
    }
    session.finish(start)
}

fn open_truth(cfg: &JsonPhysicsConfig) -> Result<Option<Truth>, ServeError> {
    let Some(p) = &cfg.truth.path else { return Ok(None) };
    let f = std::fs::File::create(p).map_err(|e| ServeError::Truth(p.clone(), e))?;
    let mut t = Truth { path: p.clone(), out: std::io::BufWriter::new(f) };
    t.write(&Line::Start {
        vehicles: cfg.vehicles,
        flavour: "ardupilot-json",
        physics: "multicopter-6dof",
        config: cfg,
    })?;
    Ok(Some(t))
}

async fn receive(sock: Arc<UdpSocket>, i: usize, tx: mpsc::UnboundedSender<Datagram>) {
    let mut buf = vec![0u8; 2048];
    loop {
        match sock.recv_from(&mut buf).await {
            Ok((len, from)) => {
                if tx.send(Datagram { instance: i, from, bytes: buf[..len].to_vec() }).is_err() {
                    return;
                }
            }
            Err(e) => tracing::debug!(instance = i, error = %e, "recv"),
        }
    }
}

/// The served world and what the shell knows of each instance: its address, its last reply
/// (for a resend), when it was last heard, whether it ever joined and is in the lock-step.
struct Session {
    world: World,
    lockstep: Lockstep,
    sockets: Vec<Arc<UdpSocket>>,
    truth: Option<Truth>,
    truth_period: f64,
    next_truth: f64,
    truth_buf: Vec<MulticopterTruth>,
    stats: ServeStats,
    peers: Vec<Option<SocketAddr>>,
    last_reply: Vec<Option<String>>,
    heard: Vec<Instant>,
    ever_joined: Vec<bool>,
    active: Vec<bool>,
    started_at: Option<Instant>,
}

impl Session {
    fn new(cfg: &JsonPhysicsConfig, world: World, sockets: Vec<Arc<UdpSocket>>, truth: Option<Truth>) -> Self {
        let n = cfg.vehicles;
        Session {
            world,
            lockstep: Lockstep::new(n, cfg.default_step),
            sockets,
            truth,
            truth_period: 1.0 / cfg.truth.rate_hz,
            next_truth: 0.0,
            truth_buf: Vec::with_capacity(n),
            stats: ServeStats::default(),
            peers: vec![None; n],
            last_reply: vec![None; n],
            heard: vec![Instant::now(); n],
            ever_joined: vec![false; n],
            active: vec![false; n],
            started_at: None,
        }
    }

    fn event(&mut self, i: usize, event: &'static str, frame: u32) -> Result<(), ServeError> {
        match self.truth.as_mut() {
            Some(t) => t.write(&Line::Event { t: self.world.time(), id: (i + 1) as u8, event, frame }),
            None => Ok(()),
        }
    }

    /// Drops from the lock-step every instance the world waits on that has been silent `stall`.
    fn drop_silent(&mut self, stall: Duration) -> Result<(), ServeError> {
        if !self.lockstep.started() {
            return Ok(());
        }
        for i in self.lockstep.waiting_on() {
            if self.heard[i].elapsed() > stall {
                self.lockstep.leave(i);
                self.stats.leaves += 1;
                tracing::warn!(
                    instance = i,
                    silent_s = self.heard[i].elapsed().as_secs_f64(),
                    "instance silent: dropped from the lock-step"
                );
                self.event(i, "left", 0)?;
            }
        }
        Ok(())
    }

    /// One datagram from an instance: a servo packet into the lock-step.
    fn arrive(&mut self, d: Datagram) -> Result<(), ServeError> {
        self.stats.datagrams_in += 1;
        let i = d.instance;
        let pkt = match ServoPacket::decode(&d.bytes) {
            Ok(p) => p,
            Err(e) => {
                self.stats.malformed += 1;
                if self.stats.malformed == 1 || self.stats.malformed % 1000 == 0 {
                    tracing::warn!(instance = i, from = %d.from, error = %e, malformed = self.stats.malformed, "dropped datagram");
                }
                return Ok(());
            }
        };
        self.heard[i] = Instant::now();
        self.peers[i] = Some(d.from);
        let arrival = self.lockstep.arrive(i, &pkt);
        if let Some(event) = self.arrival(i, arrival) {
            tracing::info!(instance = i, event, frame = pkt.frame_count, frame_rate = pkt.frame_rate, from = %d.from, "instance");
            self.event(i, event, pkt.frame_count)?;
        }
        Ok(())
    }

    /// What an arrival means for the world; the event it is worth in the truth, if any.
    fn arrival(&mut self, i: usize, arrival: Arrival) -> Option<&'static str> {
        let s = &mut self.stats;
        match arrival {
            Arrival::Joined if self.ever_joined[i] => {
                self.world.rejoin(i);
                Some("rejoined")
            }
            Arrival::Joined => {
                self.world.reset(i);
                self.ever_joined[i] = true;
                s.joins += 1;
                Some("joined")
            }
            Arrival::Reset => {
                self.world.reset(i);
                s.resets += 1;
                Some("reset")
            }
            Arrival::Fresh { missed } => {
                s.missed_frames += missed as u64;
                None
            }
            Arrival::Resend => {
                if let (Some(r), Some(to)) = (&self.last_reply[i], self.peers[i]) {
                    send(&self.sockets[i], r, to, s);
                    s.resends += 1;
                }
                None
            }
            Arrival::Waiting => {
                s.waiting_repeats += 1;
                None
            }
            Arrival::Overrun => {
                s.overruns += 1;
                None
            }
        }
    }

    /// Steps the world through every frame the lock-step has ready, answering each instance;
    /// whether the run's `duration` has been reached.
    fn step_ready(&mut self, duration: Option<f64>) -> Result<bool, ServeError> {
        while self.lockstep.ready() {
            if self.started_at.is_none() {
                self.started_at = Some(Instant::now());
                tracing::info!(instances = self.peers.len(), "json-physics: all instances joined; the world starts");
            }
            let frame = self.lockstep.take();
            self.world.step(frame.dt, &frame.pwm);
            self.stats.frames += 1;
            for (i, p) in frame.pwm.iter().enumerate() {
                self.active[i] = self.lockstep.is_active(i);
                if p.is_some() {
                    self.reply(i);
                }
            }
            self.record_state()?;
            if duration.is_some_and(|d| self.world.time() >= d - 1e-9) {
                return Ok(true);
            }
        }
        Ok(false)
    }

    fn reply(&mut self, i: usize) {
        match self.world.state(i).encode() {
            Ok(reply) => {
                if let Some(to) = self.peers[i] {
                    send(&self.sockets[i], &reply, to, &mut self.stats);
                }
                self.last_reply[i] = Some(reply);
            }
            Err(e) => tracing::error!(instance = i, error = %e, "not answered"),
        }
    }

    /// The vehicles' states into the truth at its rate.
    fn record_state(&mut self) -> Result<(), ServeError> {
        let Some(t) = self.truth.as_mut() else { return Ok(()) };
        let (now, period) = (self.world.time(), self.truth_period);
        if now + 1e-9 >= self.next_truth {
            self.next_truth += period * ((now - self.next_truth) / period + 1.0).floor().max(1.0);
            self.world.truth(&self.active, &mut self.truth_buf);
            t.write(&Line::State { t: now, vehicles: &self.truth_buf })?;
            t.out.flush().map_err(|e| ServeError::Truth(t.path.clone(), e))?;
        }
        Ok(())
    }

    fn finish(mut self, start: Instant) -> Result<ServeStats, ServeError> {
        if let Some(t) = self.truth.as_mut() {
            t.out.flush().map_err(|e| ServeError::Truth(t.path.clone(), e))?;
        }
        self.stats.sim_time = self.world.time();
        self.stats.wall_time = start.elapsed().as_secs_f64();
        if let Some(s) = self.started_at {
            self.stats.frame_rate = self.stats.frames as f64 / s.elapsed().as_secs_f64().max(1e-9);
        }
        Ok(self.stats)
    }
}

fn send(sock: &UdpSocket, reply: &str, to: SocketAddr, stats: &mut ServeStats) {
    match sock.try_send_to(reply.as_bytes(), to) {
        Ok(_) => stats.replies_out += 1,
        Err(e) => {
            stats.send_errors += 1;
            tracing::debug!(%to, error = %e, "send");
        }
    }
}
