//! The async shell: binds one UDP socket (or, for an onboard link over TCP, a listener) per
//! vehicle and link, moves MAVLink frames between the
//! sockets and the pure `World`, steps physics on a fixed tick (real time, scaled, or as fast as
//! possible — a virtual clock), and writes the ground truth. No protocol or physics logic here.

use super::config::{SimConfig, Transport};
use super::sockets::{self, SocketError};
use super::truth::{Line, VehicleTruth};
use super::world::World;
use crate::autopilot::{Dest, Outbox};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkReader, Message};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::mpsc;

/// Errors of the shell.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Socket(#[from] SocketError),
    #[error("ground truth {0}: {1}")]
    Truth(std::path::PathBuf, std::io::Error),
    #[error("{0}")]
    World(crate::sim::world::WorldError),
}

/// How to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Stop after this much simulated time, s.
    pub duration: Option<f64>,
    /// Simulated seconds per wall second (the autopilots' clock rate: their `time_boot_ms`,
    /// streams and physics all run on it); 0 = as fast as possible (virtual clock).
    pub speed: f64,
    /// A pause of the whole world: at this simulated time, s, it stands still for this many
    /// wall seconds — no physics, no streams, no answers, as a lock-stepped autopilot whose
    /// simulator stalls — then runs on at `speed`.
    pub pause: Option<Pause>,
    /// Rewrite this file with the wind's vorticity around the vehicles (`super::truth::WindGrid` JSON,
    /// for `stencil view --wind`) every [`WIND_FILE_EVERY_S`] of simulated time.
    pub wind_file: Option<std::path::PathBuf>,
}

/// A window in which the world stands still ([`RunOptions::pause`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pause {
    /// Simulated time at which it starts, s.
    pub at: f64,
    /// How long it lasts, wall s.
    pub wall_s: f64,
}

/// Simulated seconds between rewrites of `RunOptions::wind_file`.
pub const WIND_FILE_EVERY_S: f64 = 0.5;
/// Cells per side of the wind file's grid.
pub const WIND_FILE_CELLS: usize = 40;

/// Bound local addresses, per vehicle: onboard link, GCS link.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Endpoint {
    pub id: u8,
    pub onboard: SocketAddr,
    pub gcs: Option<SocketAddr>,
}

/// Counters of one run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RunStats {
    pub ticks: u64,
    pub sim_time: f64,
    pub wall_time: f64,
    pub datagrams_in: u64,
    pub frames_in: u64,
    pub frames_out: u64,
    pub send_errors: u64,
    pub encode_errors: u64,
    pub local_position_ned_out: u64,
    /// Processing time per tick (excluding waiting), s: median, 99th percentile, max.
    pub tick_median: f64,
    pub tick_p99: f64,
    pub tick_max: f64,
    /// Ticks that started more than one period late.
    pub late_ticks: u64,
}

/// The client of a TCP link, when one is connected: its writer.
type TcpClient = Arc<std::sync::Mutex<Option<mpsc::UnboundedSender<Vec<u8>>>>>;

enum Socket {
    Udp(Arc<UdpSocket>),
    Tcp(Arc<TcpListener>, TcpClient),
}

struct Link {
    socket: Socket,
    /// Configured remote, if any.
    remote: Option<SocketAddr>,
    /// Last sender: PX4 and ArduPilot reply to it.
    peer: Option<SocketAddr>,
    seq: u8,
}

struct Datagram {
    vehicle: usize,
    link: usize,
    from: SocketAddr,
    bytes: Vec<u8>,
}

fn bind_tcp(host: &str, base: u16, i: usize) -> Result<Arc<TcpListener>, SocketError> {
    sockets::tcp(host, if base == 0 { 0 } else { base + 10 * i as u16 })
}

/// The length of the MAVLink frame at the start of `b` (v1 or v2, with a v2 signature), or
/// None while incomplete; `Some(1)` for a byte that starts no frame (skipped).
fn frame_len(b: &[u8]) -> Option<usize> {
    match *b.first()? {
        0xFE => Some(8 + *b.get(1)? as usize),
        0xFD => {
            let signed = *b.get(2)? & 1 != 0;
            Some(12 + *b.get(1)? as usize + if signed { 13 } else { 0 })
        }
        _ => Some(1),
    }
}

/// Serves one TCP client of vehicle `i`'s link `l`: frames in as datagrams, `out` to the socket.
async fn serve_tcp(
    stream: tokio::net::TcpStream,
    from: SocketAddr,
    i: usize,
    l: usize,
    client: TcpClient,
    tx: mpsc::UnboundedSender<Datagram>,
) {
    let _ = stream.set_nodelay(true);
    let (rd, wr) = stream.into_split();
    let (otx, mut orx) = mpsc::unbounded_channel::<Vec<u8>>();
    if let Ok(mut c) = client.lock() {
        *c = Some(otx);
    }
    let writer = tokio::spawn(async move {
        while let Some(b) = orx.recv().await {
            let mut off = 0;
            while off < b.len() {
                if wr.writable().await.is_err() {
                    return;
                }
                match wr.try_write(&b[off..]) {
                    Ok(n) => off += n,
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                    Err(_) => return,
                }
            }
        }
    });
    let mut buf = vec![0u8; 8192];
    let mut pending: Vec<u8> = Vec::new();
    loop {
        if rd.readable().await.is_err() {
            break;
        }
        match rd.try_read(&mut buf) {
            Ok(0) => break,
            Ok(n) => pending.extend_from_slice(&buf[..n]),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
            Err(_) => break,
        }
        let mut start = 0;
        while let Some(len) = frame_len(&pending[start..]) {
            if start + len > pending.len() {
                break;
            }
            if len > 1 {
                let bytes = pending[start..start + len].to_vec();
                if tx.send(Datagram { vehicle: i, link: l, from, bytes }).is_err() {
                    writer.abort();
                    return;
                }
            }
            start += len;
        }
        pending.drain(..start);
    }
    tracing::info!(vehicle = i, %from, "TCP client gone");
    writer.abort();
}

fn bind(host: &str, base: u16, i: usize) -> Result<Arc<UdpSocket>, SocketError> {
    sockets::udp(host, if base == 0 { 0 } else { base + i as u16 })
}

/// Vehicle `i`'s links: the onboard one (UDP or TCP) and, with `ep.gcs`, the GCS one.
fn bind_links(ep: &super::config::EndpointConfig, i: usize) -> Result<(Vec<Link>, Endpoint), SocketError> {
    let mut v = Vec::new();
    let (socket, remote, onboard_addr) = match ep.onboard_transport {
        Transport::Udp => {
            let onboard = bind(&ep.onboard_bind, ep.onboard_port, i)?;
            let remote = match ep.onboard_remote_port {
                0 => None,
                p => Some(sockets::resolve(&ep.onboard_remote, p + i as u16)?),
            };
            let addr = onboard.local_addr().map_err(|e| SocketError::Bind("onboard".into(), e))?;
            (Socket::Udp(onboard), remote, addr)
        }
        Transport::Tcp => {
            let l = bind_tcp(&ep.onboard_bind, ep.onboard_port, i)?;
            let addr = l.local_addr().map_err(|e| SocketError::Bind("onboard".into(), e))?;
            (Socket::Tcp(l, Arc::default()), None, addr)
        }
    };
    v.push(Link { socket, remote, peer: None, seq: 0 });
    let mut gcs_addr = None;
    if ep.gcs {
        let s = bind(&ep.gcs_bind, ep.gcs_port, i)?;
        gcs_addr = Some(s.local_addr().map_err(|e| SocketError::Bind("gcs".into(), e))?);
        let remote = match ep.gcs_remote_port {
            0 => None,
            p => Some(sockets::resolve(&ep.gcs_remote, p)?),
        };
        v.push(Link { socket: Socket::Udp(s), remote, peer: None, seq: 0 });
    }
    Ok((v, Endpoint { id: (i + 1) as u8, onboard: onboard_addr, gcs: gcs_addr }))
}

/// The ground-truth file (its start line written), if the config names one.
type TruthFile = Option<(std::path::PathBuf, std::io::BufWriter<std::fs::File>)>;

fn open_truth(cfg: &SimConfig) -> Result<TruthFile, RunError> {
    let Some(p) = &cfg.truth.path else { return Ok(None) };
    let f = std::fs::File::create(p).map_err(|e| RunError::Truth(p.clone(), e))?;
    let mut w = std::io::BufWriter::new(f);
    let flavour = format!("{:?}", cfg.autopilot.flavour).to_lowercase();
    let start = Line::Start { vehicles: cfg.vehicles, flavour: &flavour, physics_hz: cfg.physics_hz, config: cfg };
    writeln!(w, "{}", start.to_json()).map_err(|e| RunError::Truth(p.clone(), e))?;
    Ok(Some((p.clone(), w)))
}

/// One receiving task per socket (a TCP listener: one per accepted client), all feeding `tx`.
fn spawn_receivers(links: &[Vec<Link>], tx: &mpsc::UnboundedSender<Datagram>) -> Vec<tokio::task::JoinHandle<()>> {
    let mut tasks = Vec::new();
    for (i, v) in links.iter().enumerate() {
        for (l, link) in v.iter().enumerate() {
            let tx = tx.clone();
            tasks.push(match &link.socket {
                Socket::Udp(s) => tokio::spawn(receive_udp(s.clone(), i, l, tx)),
                Socket::Tcp(listener, client) => tokio::spawn(accept_tcp(listener.clone(), client.clone(), i, l, tx)),
            });
        }
    }
    tasks
}

async fn receive_udp(sock: Arc<UdpSocket>, i: usize, l: usize, tx: mpsc::UnboundedSender<Datagram>) {
    let mut buf = vec![0u8; 65_536];
    loop {
        match sock.recv_from(&mut buf).await {
            Ok((len, from)) => {
                if tx.send(Datagram { vehicle: i, link: l, from, bytes: buf[..len].to_vec() }).is_err() {
                    return;
                }
            }
            Err(e) => tracing::debug!(vehicle = i, link = l, error = %e, "recv"),
        }
    }
}

async fn accept_tcp(
    listener: Arc<TcpListener>,
    client: TcpClient,
    i: usize,
    l: usize,
    tx: mpsc::UnboundedSender<Datagram>,
) {
    loop {
        match listener.accept().await {
            Ok((stream, from)) => {
                tracing::info!(vehicle = i, %from, "TCP client connected");
                tokio::spawn(serve_tcp(stream, from, i, l, client.clone(), tx.clone()));
            }
            Err(e) => {
                tracing::debug!(vehicle = i, error = %e, "accept");
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    }
}

/// This tick's events and, every `every` ticks, the vehicles' states, into the truth file (or
/// the events into the log when there is none).
fn record_truth(
    world: &mut World,
    truth_file: &mut TruthFile,
    due: bool,
    buf: &mut Vec<VehicleTruth>,
) -> Result<(), RunError> {
    let Some((path, w)) = truth_file.as_mut() else {
        for (id, e) in world.drain_events() {
            tracing::info!(vehicle = id, t = e.t, event = ?e.kind, "event");
        }
        return Ok(());
    };
    let t = world.time();
    let mut lines = String::new();
    for (id, e) in world.drain_events() {
        lines.push_str(&Line::Event { t: e.t, id, event: &e.kind }.to_json());
        lines.push('\n');
    }
    if due {
        world.truth(buf);
        lines.push_str(&Line::State { t, vehicles: buf }.to_json());
        lines.push('\n');
    }
    if !lines.is_empty() {
        w.write_all(lines.as_bytes()).and_then(|_| w.flush()).map_err(|e| RunError::Truth(path.clone(), e))?;
    }
    Ok(())
}

/// Runs until `opts.duration` or forever; `on_bound` receives the bound endpoints before the first
/// tick. Must be called inside a tokio runtime.
pub async fn run(cfg: SimConfig, opts: RunOptions, on_bound: impl FnOnce(&[Endpoint])) -> Result<RunStats, RunError> {
    let n = cfg.vehicles;
    let mut world = World::new(&cfg, if cfg.endpoints.gcs { 2 } else { 1 }).map_err(RunError::World)?;
    let (mut links, mut endpoints) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let (v, e) = bind_links(&cfg.endpoints, i)?;
        links.push(v);
        endpoints.push(e);
    }
    // Learn writability once, so the non-blocking sends of the first tick are not dropped.
    for l in links.iter().flatten() {
        if let Socket::Udp(s) = &l.socket {
            s.writable().await.map_err(|e| SocketError::Bind("writable".into(), e))?;
        }
    }
    on_bound(&endpoints);
    let mut truth_file = open_truth(&cfg)?;
    let truth_every = (cfg.physics_hz / cfg.truth.rate_hz).round().max(1.0) as u64;
    let (tx, mut rx) = mpsc::unbounded_channel::<Datagram>();
    let tasks = spawn_receivers(&links, &tx);
    drop(tx);

    let dt = world.dt();
    let mut stats = RunStats::default();
    let mut out = Outbox::default();
    let mut frame = Vec::with_capacity(300);
    let mut truth_buf: Vec<VehicleTruth> = Vec::with_capacity(n);
    let mut tick_times = Vec::new();
    let start = Instant::now();
    // Where the tick schedule starts: moved on by a pause, so the world resumes at its rate.
    let mut schedule = start;
    let mut pause = opts.pause;
    let period = if opts.speed > 0.0 { Some(Duration::from_secs_f64(dt / opts.speed)) } else { None };
    loop {
        if let Some(w) = pause.filter(|w| world.time() >= w.at - 1e-9) {
            pause = None;
            tracing::info!(t = world.time(), wall_s = w.wall_s, "world paused");
            tokio::time::sleep(Duration::from_secs_f64(w.wall_s)).await;
            schedule += Duration::from_secs_f64(w.wall_s);
            tracing::info!(t = world.time(), "world resumed");
        }
        if let Some(p) = period {
            let due = schedule + p.mul_f64(stats.ticks as f64);
            let now = Instant::now();
            if due > now {
                tokio::time::sleep_until(due.into()).await;
            } else if now - due > p {
                stats.late_ticks += 1;
            }
        } else if stats.ticks % 64 == 0 {
            tokio::task::yield_now().await;
        }
        let t0 = Instant::now();
        // 1. Incoming frames.
        while let Ok(d) = rx.try_recv() {
            stats.datagrams_in += 1;
            let link = &mut links[d.vehicle][d.link];
            link.peer = Some(d.from);
            let mut reader = MavlinkReader::new(&d.bytes[..]);
            while let Ok((header, msg)) = reader.read_any_message::<MavMessage>() {
                stats.frames_in += 1;
                world.handle(d.vehicle, d.link, &header, &msg, &mut out);
            }
            send_all(&mut links[d.vehicle], d.vehicle, &mut out, &mut frame, &mut stats);
        }
        // 2. Physics, 3. streams.
        world.step();
        for (i, l) in links.iter_mut().enumerate() {
            world.emit(i, &mut out);
            send_all(l, i, &mut out, &mut frame, &mut stats);
        }
        stats.ticks += 1;
        // 4. Ground truth.
        record_truth(&mut world, &mut truth_file, stats.ticks % truth_every == 0, &mut truth_buf)?;
        if let Some(p) = &opts.wind_file {
            let every = (WIND_FILE_EVERY_S / dt).round().max(1.0) as u64;
            if stats.ticks % every == 1 || every == 1 {
                write_wind_file(p, &world.wind_grid(WIND_FILE_CELLS));
            }
        }
        tick_times.push(t0.elapsed().as_secs_f64());
        if opts.duration.is_some_and(|d| world.time() >= d - 1e-9) {
            break;
        }
    }
    for t in tasks {
        t.abort();
    }
    stats.sim_time = world.time();
    stats.wall_time = start.elapsed().as_secs_f64();
    tick_times.sort_by(f64::total_cmp);
    if !tick_times.is_empty() {
        let q = |f: f64| tick_times[((tick_times.len() - 1) as f64 * f) as usize];
        stats.tick_median = q(0.5);
        stats.tick_p99 = q(0.99);
        stats.tick_max = q(1.0);
    }
    Ok(stats)
}

/// Writes the wind file whole (a temporary file renamed over it, so a reader never sees half).
fn write_wind_file(path: &std::path::Path, grid: &super::truth::WindGrid) {
    let tmp = path.with_extension("tmp");
    let r = serde_json::to_string(grid)
        .map_err(std::io::Error::other)
        .and_then(|s| std::fs::write(&tmp, s))
        .and_then(|_| std::fs::rename(&tmp, path));
    if let Err(e) = r {
        tracing::warn!(path = %path.display(), error = %e, "wind file");
    }
}

/// Serialises and sends everything in `out` for vehicle `i`: its own messages as MAVLink 2,
/// system id i+1, component 1, on each link's sequence; forwarded frames with the header they
/// came with (as the firmware passes them on unchanged).
fn send_all(links: &mut [Link], i: usize, out: &mut Outbox, frame: &mut Vec<u8>, stats: &mut RunStats) {
    for (dest, msg) in out.msgs.drain(..) {
        let range = match dest {
            Dest::All => 0..links.len(),
            Dest::Link(l) => l..l + 1,
        };
        for link in &mut links[range] {
            let header = MavHeader { system_id: (i + 1) as u32, component_id: 1, sequence: link.seq };
            link.seq = link.seq.wrapping_add(1);
            send_one(link, i, header, &msg, frame, stats);
        }
    }
    for (l, header, msg) in out.forwards.drain(..) {
        if let Some(link) = links.get_mut(l) {
            send_one(link, i, header, &msg, frame, stats);
        }
    }
}

fn send_one(link: &mut Link, i: usize, header: MavHeader, msg: &MavMessage, frame: &mut Vec<u8>, stats: &mut RunStats) {
    frame.clear();
    if let Err(e) = mavlink::write_v2_msg(frame, header, msg) {
        tracing::warn!(vehicle = i, id = msg.message_id(), error = %e, "encode");
        stats.encode_errors += 1;
        return;
    }
    if msg.message_id() == crate::autopilot::telemetry::LOCAL_POSITION_NED {
        stats.local_position_ned_out += 1;
    }
    let sock = match &link.socket {
        Socket::Udp(s) => s,
        Socket::Tcp(_, client) => {
            // Over TCP to the connected client, if any (ArduPilot SITL's SERIAL0).
            let sent = client.lock().ok().and_then(|c| c.as_ref().map(|c| c.send(frame.clone()).is_ok()));
            match sent {
                Some(true) => stats.frames_out += 1,
                Some(false) => stats.send_errors += 1,
                None => {}
            }
            return;
        }
    };
    // Reply to the last sender, else the configured remote (PX4's behaviour on UDP).
    let Some(to) = link.peer.or(link.remote) else { return };
    match sock.try_send_to(frame, to) {
        Ok(_) => stats.frames_out += 1,
        Err(e) => {
            tracing::debug!(vehicle = i, %to, error = %e, "send");
            stats.send_errors += 1;
        }
    }
}
