//! The daemon's async shell: the autopilot link, the mesh socket, the timers, the stats file.
//! Everything it decides comes from [`super::core::Daemon`].

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use mavlink::MavHeader;
use thiserror::Error;
use tokio::time::{interval, MissedTickBehavior};

use mavlink::dialects::ardupilotmega::MavMessage;

use super::core::{Daemon, Out, Settings};
use super::latency::Latency;
use crate::config::SwarmFile;
use crate::fcu::link::{Link, LinkError};
use crate::mesh::socket::MeshSocket;
use crate::mesh::wire::{Codec, COMPONENT};

#[derive(Debug, Error)]
pub enum DaemonError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{0}")]
    Settings(String),
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("mesh socket {addr}: {source}")]
    Mesh { addr: SocketAddr, source: std::io::Error },
}

/// Command-line choices on top of the swarm file.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub slot: usize,
    pub fcu_link: Option<String>,
    pub mesh_bind: Option<SocketAddr>,
    /// Write the counters (JSON) here every second and at exit.
    pub stats: Option<PathBuf>,
    /// Stop after this many seconds (tests).
    pub duration: Option<f64>,
}

pub async fn run(file: SwarmFile, opts: Options) -> Result<(), DaemonError> {
    let swarm = file.build()?;
    let mut settings = Settings::from_file(&file, swarm.len(), opts.slot).map_err(DaemonError::Settings)?;
    let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    settings.unix_at_zero = unix;
    let mesh_cfg = file.mesh.clone().expect("checked by Settings");
    let fcu_cfg = file.fcu.clone().expect("checked by Settings");
    let sysid = settings.sysid;
    let control_rate = settings.control_rate;
    let mut daemon = Daemon::new(settings, swarm).map_err(DaemonError::Settings)?;

    let link_spec = opts.fcu_link.clone().unwrap_or(fcu_cfg.link.clone());
    let mut link = Link::open(&link_spec).await?;
    let bind = opts.mesh_bind.unwrap_or(mesh_cfg.bind);
    let mesh = MeshSocket::bind(bind, &mesh_cfg.send_to, mesh_cfg.shared_port)
        .map_err(|source| DaemonError::Mesh { addr: bind, source })?;
    let key = mesh_cfg.key().map_err(DaemonError::Settings)?;
    let mut codec = Codec::new(sysid, key);
    tracing::info!(sysid, slot = opts.slot, link = %link_spec, mesh = ?mesh.local_addr().ok(), "stencil daemon up");

    let start = Instant::now();
    let now = || start.elapsed().as_secs_f64();
    let tick = |hz: f64| {
        let mut i = interval(Duration::from_secs_f64(1.0 / hz));
        i.set_missed_tick_behavior(MissedTickBehavior::Skip);
        i
    };
    // Control runs when the own position arrives (the autopilot streams it at the control
    // rate), so a setpoint is never older than the measurement it uses; the watchdog only keeps
    // the setpoint stream alive when positions stop.
    let period = 1.0 / control_rate;
    // The watchdog runs at 5 Hz and is never reset: tokio wakes for a reset timer's old
    // deadline anyway, which at 50 resets a second doubled the daemon's wake-ups.
    let (mut watchdog, mut status, mut stats_tick) = (tick(5.0), tick(2.0), tick(1.0));
    // The mesh report goes out on the position that just arrived, every 1/rate (to within a
    // control period): no timer of its own, no extra wake-up.
    let publish_every = 1.0 / mesh_cfg.rate_hz - 0.5 * period;
    let mut last_publish = f64::NEG_INFINITY;
    let mut last_control = f64::NEG_INFINITY;
    let mut latency = Latency::default();
    let mut last_drain = 0.0;
    let mut fcu_seq = 0u8;
    let mut buf = vec![0u8; 2048];
    let (mut tick_sum, mut ticks) = (0.0f64, 0u64);
    let deadline = opts.duration.map(|d| start + Duration::from_secs_f64(d));
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();

    loop {
        let mut sensed: Option<Instant> = None;
        let outs = tokio::select! {
            frames = link.recv() => {
                let read = Instant::now();
                let t = now();
                let handled: Vec<Out> = frames.iter().flat_map(|(h, m)| daemon.on_fcu(t, h, m)).collect();
                let position = frames.iter().any(|(_, m)| matches!(m, MavMessage::LOCAL_POSITION_NED(_)));
                // At most one tick per half period, if positions come faster than asked.
                if position && t - last_control >= 0.5 * period {
                    last_control = t;
                    let drained = drain_mesh(&mesh, &mut codec, &mut daemon, &mut buf, &mut last_drain, t);
                    // The setpoint goes out first; the latency is taken when it has been written.
                    let mut o = timed_control(&mut daemon, t, &mut tick_sum, &mut ticks);
                    if !o.is_empty() {
                        sensed = Some(read);
                    }
                    o.extend(handled);
                    o.extend(drained);
                    if t - last_publish >= publish_every {
                        last_publish = t;
                        o.extend(daemon.publish(t));
                    }
                    o
                } else {
                    handled
                }
            }
            _ = watchdog.tick() => {
                // No position for 1.5 periods: tick anyway (the daemon holds or stops streaming;
                // PX4 leaves OFFBOARD below 2 Hz of setpoints).
                let t = now();
                if t - last_control < 1.5 * period {
                    Vec::new()
                } else {
                    last_control = t;
                    let mut o = timed_control(&mut daemon, t, &mut tick_sum, &mut ticks);
                    o.extend(drain_mesh(&mesh, &mut codec, &mut daemon, &mut buf, &mut last_drain, t));
                    o
                }
            }
            _ = status.tick() => daemon.status(now()),
            _ = stats_tick.tick() => {
                daemon.stats.sense_to_setpoint = latency.summary();
                write_stats(&opts.stats, &daemon);
                if deadline.is_some_and(|d| Instant::now() >= d) {
                    break;
                }
                Vec::new()
            }
            _ = tokio::signal::ctrl_c() => break,
            _ = async { match term.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => break,
        };
        for o in outs {
            match o {
                Out::Fcu(m) => {
                    let h = MavHeader { system_id: sysid as u32, component_id: COMPONENT, sequence: fcu_seq };
                    fcu_seq = fcu_seq.wrapping_add(1);
                    let mut frame = Vec::with_capacity(64);
                    if mavlink::write_v2_msg(&mut frame, h, &m).is_ok() {
                        link.send(&frame).await;
                    }
                    if let Some(read) = sensed.take() {
                        latency.record(read.elapsed().as_secs_f64() * 1e6);
                    }
                }
                Out::Mesh(m) => mesh.fan_out(&codec.encode(&m)),
                Out::Reply(to, m) => mesh.send_to(&codec.encode(&m), to),
                Out::Subscribers(m) => {
                    let frame = codec.encode(&m);
                    for to in daemon.subscribers().collect::<Vec<_>>() {
                        mesh.send_to(&frame, to);
                    }
                }
            }
        }
    }
    daemon.stats.sense_to_setpoint = latency.summary();
    write_stats(&opts.stats, &daemon);
    tracing::info!(sysid, "stencil daemon stopped");
    Ok(())
}

/// Everything waiting on the mesh socket, handed to the daemon. A datagram arrived somewhere
/// since the last drain: it is dated at the middle of that interval (error ≤ half a control
/// period, ≤ 10 ms at 50 Hz, against the velocity extrapolation of docs/physics.md).
fn drain_mesh(
    mesh: &MeshSocket,
    codec: &mut Codec,
    daemon: &mut Daemon,
    buf: &mut [u8],
    last_drain: &mut f64,
    t: f64,
) -> Vec<Out> {
    let arrived = 0.5 * (*last_drain + t);
    *last_drain = t;
    let mut out = Vec::new();
    while let Some((n, from)) = mesh.try_recv(buf) {
        match codec.decode(&buf[..n]) {
            Ok((h, m)) => out.extend(daemon.on_mesh(arrived.max(t - 0.05), from, &h, &m)),
            Err(e) => {
                daemon.stats.mesh_malformed += 1;
                tracing::debug!(%from, error = %e, "mesh frame dropped");
            }
        }
    }
    out
}

/// One control tick, its compute time added to the stats.
fn timed_control(daemon: &mut Daemon, t: f64, sum: &mut f64, n: &mut u64) -> Vec<Out> {
    let t0 = Instant::now();
    let o = daemon.control(t);
    let us = t0.elapsed().as_secs_f64() * 1e6;
    *sum += us;
    *n += 1;
    daemon.stats.tick_us_mean = *sum / *n as f64;
    daemon.stats.tick_us_max = daemon.stats.tick_us_max.max(us);
    o
}

fn write_stats(path: &Option<PathBuf>, d: &Daemon) {
    let Some(p) = path else { return };
    let tmp = p.with_extension("tmp");
    if let Ok(text) = serde_json::to_string(&d.stats) {
        if std::fs::write(&tmp, text).is_ok() {
            let _ = std::fs::rename(&tmp, p);
        }
    }
}
