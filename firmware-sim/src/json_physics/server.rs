//! The socket shell of `json-physics`: one UDP socket per SITL instance, datagrams → protocol →
//! lock-step → world → replies to each instance's sender, ground truth to a file. Time here is
//! only for noticing a silent instance; the world's clock is the frames' steps.

use super::config::JsonPhysicsConfig;
use super::lockstep::{Arrival, Lockstep};
use super::protocol::ServoPacket;
use super::truth::Line;
use super::world::{MulticopterTruth, World};
use std::io::Write;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket as StdUdpSocket};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use tokio::sync::mpsc;

/// Errors of the shell.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("binding {0}: {1}")]
    Bind(String, std::io::Error),
    #[error("address {0}: {1}")]
    Address(String, String),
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

fn bind(host: &str, port: u16) -> Result<Arc<UdpSocket>, ServeError> {
    let addr = (host, port)
        .to_socket_addrs()
        .map_err(|e| ServeError::Address(format!("{host}:{port}"), e.to_string()))?
        .next()
        .ok_or_else(|| ServeError::Address(format!("{host}:{port}"), "no address".into()))?;
    let s = StdUdpSocket::bind(addr).map_err(|e| ServeError::Bind(addr.to_string(), e))?;
    s.set_nonblocking(true).map_err(|e| ServeError::Bind(addr.to_string(), e))?;
    Ok(Arc::new(UdpSocket::from_std(s).map_err(|e| ServeError::Bind(addr.to_string(), e))?))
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
    let mut world = World::new(&cfg, wind)?;
    let mut lockstep = Lockstep::new(n, cfg.default_step);
    let ep = &cfg.endpoints;
    let mut sockets = Vec::with_capacity(n);
    let mut addrs = Vec::with_capacity(n);
    for i in 0..n {
        let port = if ep.port_base == 0 { 0 } else { ep.port_base + ep.port_stride * i as u16 };
        let s = bind(&ep.bind, port)?;
        addrs.push(s.local_addr().map_err(|e| ServeError::Bind(format!("{}:{port}", ep.bind), e))?);
        sockets.push(s);
    }
    on_bound(&addrs);
    tracing::info!(instances = n, first = %addrs[0], "json-physics: waiting for every SITL instance");

    let mut truth = match &cfg.truth.path {
        Some(p) => {
            let f = std::fs::File::create(p).map_err(|e| ServeError::Truth(p.clone(), e))?;
            let mut t = Truth { path: p.clone(), out: std::io::BufWriter::new(f) };
            t.write(&Line::Start {
                vehicles: n,
                flavour: "ardupilot-json",
                physics: "multicopter-6dof",
                config: &cfg,
            })?;
            Some(t)
        }
        None => None,
    };
    let truth_period = 1.0 / cfg.truth.rate_hz;
    let mut next_truth = 0.0;
    let mut truth_buf: Vec<MulticopterTruth> = Vec::with_capacity(n);

    let (tx, mut rx) = mpsc::unbounded_channel::<Datagram>();
    let mut tasks = Vec::new();
    for (i, sock) in sockets.iter().enumerate() {
        let (sock, tx) = (sock.clone(), tx.clone());
        tasks.push(tokio::spawn(async move {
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
        }));
    }
    drop(tx);

    let stall = Duration::from_secs_f64(cfg.stall_timeout_s);
    let mut check = tokio::time::interval(Duration::from_millis(250));
    let mut stats = ServeStats::default();
    let mut peers: Vec<Option<SocketAddr>> = vec![None; n];
    let mut last_reply: Vec<Option<String>> = vec![None; n];
    let mut heard: Vec<Instant> = vec![Instant::now(); n];
    let mut ever_joined = vec![false; n];
    let mut active = vec![false; n];
    let start = Instant::now();
    let mut started_at: Option<Instant> = None;
    'run: loop {
        let d = tokio::select! {
            d = rx.recv() => match d { Some(d) => Some(d), None => break 'run },
            _ = check.tick() => {
                if lockstep.started() {
                    for i in lockstep.waiting_on() {
                        if heard[i].elapsed() > stall {
                            lockstep.leave(i);
                            stats.leaves += 1;
                            tracing::warn!(instance = i, silent_s = heard[i].elapsed().as_secs_f64(), "instance silent: dropped from the lock-step");
                            if let Some(t) = truth.as_mut() {
                                t.write(&Line::Event { t: world.time(), id: (i + 1) as u8, event: "left", frame: 0 })?;
                            }
                        }
                    }
                }
                None
            }
        };
        if let Some(d) = d {
            stats.datagrams_in += 1;
            let i = d.instance;
            let pkt = match ServoPacket::decode(&d.bytes) {
                Ok(p) => p,
                Err(e) => {
                    stats.malformed += 1;
                    if stats.malformed == 1 || stats.malformed % 1000 == 0 {
                        tracing::warn!(instance = i, from = %d.from, error = %e, malformed = stats.malformed, "dropped datagram");
                    }
                    continue;
                }
            };
            heard[i] = Instant::now();
            peers[i] = Some(d.from);
            let arrival = lockstep.arrive(i, &pkt);
            let event = match arrival {
                Arrival::Joined if ever_joined[i] => {
                    world.rejoin(i);
                    Some("rejoined")
                }
                Arrival::Joined => {
                    world.reset(i);
                    ever_joined[i] = true;
                    stats.joins += 1;
                    Some("joined")
                }
                Arrival::Reset => {
                    world.reset(i);
                    stats.resets += 1;
                    Some("reset")
                }
                Arrival::Fresh { missed } => {
                    stats.missed_frames += missed as u64;
                    None
                }
                Arrival::Resend => {
                    if let (Some(r), Some(to)) = (&last_reply[i], peers[i]) {
                        send(&sockets[i], r, to, &mut stats);
                        stats.resends += 1;
                    }
                    None
                }
                Arrival::Waiting => {
                    stats.waiting_repeats += 1;
                    None
                }
                Arrival::Overrun => {
                    stats.overruns += 1;
                    None
                }
            };
            if let Some(event) = event {
                tracing::info!(instance = i, event, frame = pkt.frame_count, frame_rate = pkt.frame_rate, from = %d.from, "instance");
                if let Some(t) = truth.as_mut() {
                    t.write(&Line::Event { t: world.time(), id: (i + 1) as u8, event, frame: pkt.frame_count })?;
                }
            }
        }
        while lockstep.ready() {
            if started_at.is_none() {
                started_at = Some(Instant::now());
                tracing::info!(instances = n, "json-physics: all instances joined; the world starts");
            }
            let frame = lockstep.take();
            world.step(frame.dt, &frame.pwm);
            stats.frames += 1;
            for (i, p) in frame.pwm.iter().enumerate() {
                active[i] = lockstep.is_active(i);
                if p.is_none() {
                    continue;
                }
                match world.state(i).encode() {
                    Ok(reply) => {
                        if let Some(to) = peers[i] {
                            send(&sockets[i], &reply, to, &mut stats);
                        }
                        last_reply[i] = Some(reply);
                    }
                    Err(e) => tracing::error!(instance = i, error = %e, "not answered"),
                }
            }
            if let Some(t) = truth.as_mut() {
                if world.time() + 1e-9 >= next_truth {
                    next_truth += truth_period * ((world.time() - next_truth) / truth_period + 1.0).floor().max(1.0);
                    world.truth(&active, &mut truth_buf);
                    t.write(&Line::State { t: world.time(), vehicles: &truth_buf })?;
                    t.out.flush().map_err(|e| ServeError::Truth(t.path.clone(), e))?;
                }
            }
            if opts.duration.is_some_and(|d| world.time() >= d - 1e-9) {
                break 'run;
            }
        }
    }
    for t in tasks {
        t.abort();
    }
    if let Some(t) = truth.as_mut() {
        t.out.flush().map_err(|e| ServeError::Truth(t.path.clone(), e))?;
    }
    stats.sim_time = world.time();
    stats.wall_time = start.elapsed().as_secs_f64();
    if let Some(s) = started_at {
        stats.frame_rate = stats.frames as f64 / s.elapsed().as_secs_f64().max(1e-9);
    }
    Ok(stats)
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
