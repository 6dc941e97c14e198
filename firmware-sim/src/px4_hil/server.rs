//! The socket shell of `px4-hil`: one TCP listener per PX4 instance (4560 + i), a reader thread
//! per connection decoding MAVLink into one channel, and the loop that feeds `sim::Hil` and
//! writes its bytes back. Time here only paces the world while a PX4 is still booting (not yet
//! lock-stepped); the world's clock is `Hil::step`.

use super::sim::{Hil, STEP};
use crate::json_physics::truth::Line;
use crate::json_physics::world::MulticopterTruth;
use crate::json_physics::JsonPhysicsConfig;
use mavlink::dialects::ardupilotmega::MavMessage;
use std::io::Write;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Errors of the shell.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error("binding {0}: {1}")]
    Bind(String, std::io::Error),
    #[error("ground truth {0}: {1}")]
    Truth(std::path::PathBuf, std::io::Error),
    #[error("wind: {0}")]
    Wind(crate::sim::world::WindError),
    #[error(transparent)]
    Vehicle(#[from] crate::multicopter::ParamError),
    #[error("sensor noise {0:?}: every σ must be finite and ≥ 0")]
    Noise(super::noise::NoiseParams),
}

/// Where and how long.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    pub bind: String,
    /// Instance i listens on `port_base + i`; 0 = an ephemeral port each (tests).
    pub port_base: u16,
    /// Stop when the world's clock reaches this, s; none = forever.
    pub duration: Option<f64>,
    pub home: super::protocol::Home,
    /// Once every instance is lock-stepped, run the world at most this many times the wall
    /// clock (1 = real time: daemons and ground tools on the host clock see true rates and
    /// timeouts); none = as fast as the lock-step allows (a booting PX4 is paced at 1× anyway).
    pub speed: Option<f64>,
    /// Earth's field and the sensor noise.
    pub sensors: super::sim::Sensors,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            bind: "127.0.0.1".into(),
            port_base: 4560,
            duration: None,
            home: Default::default(),
            speed: None,
            sensors: Default::default(),
        }
    }
}

/// Counters of one run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ServeStats {
    pub steps: u64,
    pub sim_time: f64,
    pub wall_time: f64,
    pub connections: u64,
    pub disconnections: u64,
    pub controls_in: u64,
    pub extra_controls: u64,
    pub write_errors: u64,
    /// Steps per wall second.
    pub step_rate: f64,
}

/// Pacing of the world's clock to the wall clock at `speed` × real time. Pure: the shell hands
/// it both clocks. A world that fell behind (PX4 slower than `speed`) is re-anchored instead of
/// caught up in a burst, so lock-stepped firmware never sees time leap.
#[derive(Clone, Debug)]
pub struct Pacer {
    speed: f64,
    anchor: Option<(f64, f64)>,
}

/// How far behind the paced schedule the world may fall before it is re-anchored, wall s.
const PACE_SLACK_S: f64 = 0.05;

impl Pacer {
    pub fn new(speed: f64) -> Self {
        Self { speed, anchor: None }
    }

    /// Whether a step at world time `sim` may be taken at wall time `wall` (both s).
    pub fn due(&mut self, sim: f64, wall: f64) -> bool {
        let (s0, w0) = *self.anchor.get_or_insert((sim, wall));
        let at = w0 + (sim - s0) / self.speed;
        if at + PACE_SLACK_S < wall {
            self.anchor = Some((sim, wall));
        }
        at <= wall
    }
}

enum Input {
    Connected(usize, TcpStream),
    Message(usize, u64, Box<MavMessage>),
    Closed(usize, u64),
}

fn listen(opts: &ServeOptions, n: usize) -> Result<Vec<TcpListener>, ServeError> {
    (0..n)
        .map(|i| {
            let port = if opts.port_base == 0 { 0 } else { opts.port_base + i as u16 };
            let addr = format!("{}:{port}", opts.bind);
            TcpListener::bind(&addr).map_err(|e| ServeError::Bind(addr, e))
        })
        .collect()
}

/// Accepts connections for instance `i` forever, handing each to the loop.
fn acceptor(i: usize, l: TcpListener, tx: mpsc::Sender<Input>) {
    std::thread::spawn(move || {
        for s in l.incoming().flatten() {
            if tx.send(Input::Connected(i, s)).is_err() {
                return;
            }
        }
    });
}

/// Decodes one connection's MAVLink until it closes.
fn reader(i: usize, generation: u64, s: TcpStream, tx: mpsc::Sender<Input>) {
    std::thread::spawn(move || {
        let mut r = mavlink::MavlinkReader::new(s);
        loop {
            match r.read_message::<MavMessage>(mavlink::MavlinkVersion::V2) {
                Ok((_, m)) => {
                    if tx.send(Input::Message(i, generation, Box::new(m))).is_err() {
                        return;
                    }
                }
                Err(mavlink::error::MessageReadError::Io(_)) => {
                    let _ = tx.send(Input::Closed(i, generation));
                    return;
                }
                Err(_) => continue,
            }
        }
    });
}

struct Truth {
    file: Option<std::io::BufWriter<std::fs::File>>,
    every: u64,
    buf: Vec<MulticopterTruth>,
}

impl Truth {
    fn open(cfg: &JsonPhysicsConfig) -> Result<Self, ServeError> {
        let file = match &cfg.truth.path {
            Some(p) => {
                let f = std::fs::File::create(p).map_err(|e| ServeError::Truth(p.clone(), e))?;
                let mut w = std::io::BufWriter::new(f);
                let start = Line::Start {
                    vehicles: cfg.vehicles,
                    flavour: "px4-hil",
                    physics: "multicopter-6dof",
                    config: cfg,
                };
                writeln!(w, "{}", start.to_json()).map_err(|e| ServeError::Truth(p.clone(), e))?;
                Some(w)
            }
            None => None,
        };
        let every = ((1.0 / cfg.truth.rate_hz.max(1e-3)) / STEP).round().max(1.0) as u64;
        Ok(Self { file, every, buf: Vec::new() })
    }

    fn line(&mut self, l: &Line) {
        if let Some(f) = &mut self.file {
            let _ = writeln!(f, "{}", l.to_json());
        }
    }

    fn state(&mut self, hil: &Hil) {
        if self.file.is_some() && hil.steps() % self.every == 0 {
            let mut buf = std::mem::take(&mut self.buf);
            hil.truth(&mut buf);
            self.line(&Line::State { t: hil.world().time(), vehicles: &buf });
            self.buf = buf;
        }
    }
}

/// Serves `cfg.vehicles` PX4 instances; `ready` gets the listening addresses once bound.
pub fn serve(
    cfg: &JsonPhysicsConfig,
    opts: &ServeOptions,
    ready: impl FnOnce(&[SocketAddr]),
) -> Result<ServeStats, ServeError> {
    if !opts.sensors.noise.is_valid() {
        return Err(ServeError::Noise(opts.sensors.noise));
    }
    let wind = crate::sim::world::wind_field(&cfg.wind).map_err(ServeError::Wind)?;
    let mut hil = Hil::new(cfg, wind, opts.home, opts.sensors)?;
    let listeners = listen(opts, cfg.vehicles)?;
    let addrs: Vec<SocketAddr> = listeners.iter().filter_map(|l| l.local_addr().ok()).collect();
    let (tx, rx) = mpsc::channel();
    for (i, l) in listeners.into_iter().enumerate() {
        acceptor(i, l, tx.clone());
    }
    ready(&addrs);
    let mut truth = Truth::open(cfg)?;
    let mut stats = ServeStats::default();
    let mut streams: Vec<Option<(u64, TcpStream)>> = (0..cfg.vehicles).map(|_| None).collect();
    let mut generation = 0u64;
    let start = Instant::now();
    let mut next_paced = Instant::now();
    let mut pacer = opts.speed.map(Pacer::new);
    while opts.duration.is_none_or(|d| hil.world().time() < d) {
        match rx.recv_timeout(Duration::from_millis(1)) {
            Ok(Input::Connected(i, s)) => {
                generation += 1;
                let _ = s.set_nodelay(true);
                if let Ok(r) = s.try_clone() {
                    reader(i, generation, r, tx.clone());
                }
                let mut s = s;
                let bytes = hil.connect(i);
                if s.write_all(&bytes).is_err() {
                    stats.write_errors += 1;
                }
                streams[i] = Some((generation, s));
                stats.connections += 1;
                truth.line(&Line::Event {
                    t: hil.world().time(),
                    id: i as u8 + 1,
                    event: "joined",
                    frame: hil.steps() as u32,
                });
                tracing::info!(instance = i, "PX4 connected");
            }
            Ok(Input::Message(i, g, m)) if streams[i].as_ref().is_some_and(|(sg, _)| *sg == g) => {
                if let Some(a) = hil.receive(i, &m) {
                    stats.controls_in += 1;
                    if a == super::lockstep::Answer::Extra {
                        stats.extra_controls += 1;
                    }
                }
            }
            Ok(Input::Closed(i, g)) if streams[i].as_ref().is_some_and(|(sg, _)| *sg == g) => {
                streams[i] = None;
                hil.disconnect(i);
                stats.disconnections += 1;
                truth.line(&Line::Event {
                    t: hil.world().time(),
                    id: i as u8 + 1,
                    event: "left",
                    frame: hil.steps() as u32,
                });
                tracing::info!(instance = i, "PX4 disconnected");
            }
            Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        // Step as often as the lock-step allows; paced to the wall clock while a PX4 boots.
        while hil.ready() && opts.duration.is_none_or(|d| hil.world().time() < d) {
            if hil.lockstep().needs_pacing() {
                let now = Instant::now();
                if now < next_paced {
                    break;
                }
                next_paced = next_paced.max(now - Duration::from_millis(50)) + Duration::from_secs_f64(STEP);
            } else if let Some(p) = &mut pacer {
                if !p.due(hil.world().time(), start.elapsed().as_secs_f64()) {
                    break;
                }
            }
            for (i, bytes) in hil.step() {
                if let Some((_, s)) = &mut streams[i] {
                    if s.write_all(&bytes).is_err() {
                        stats.write_errors += 1;
                    }
                }
            }
            truth.state(&hil);
            if !hil.lockstep().needs_pacing() && pacer.is_none() {
                break;
            }
        }
    }
    stats.steps = hil.steps();
    stats.sim_time = hil.world().time();
    stats.wall_time = start.elapsed().as_secs_f64();
    stats.step_rate = stats.steps as f64 / stats.wall_time.max(1e-9);
    if let Some(f) = &mut truth.file {
        let _ = f.flush();
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::Pacer;

    #[test]
    fn pacer_holds_the_world_to_speed_times_the_wall_clock() {
        let mut p = Pacer::new(1.0);
        assert!(p.due(10.0, 100.0), "the first step anchors both clocks");
        assert!(!p.due(10.004, 100.0), "one step ahead of the wall clock waits");
        assert!(p.due(10.004, 100.004));
        let mut fast = Pacer::new(3.0);
        assert!(fast.due(0.0, 0.0));
        assert!(fast.due(0.03, 0.01), "3×: 30 ms of world in 10 ms of wall");
        assert!(!fast.due(0.036, 0.01));
    }

    #[test]
    fn pacer_re_anchors_a_world_that_fell_behind_instead_of_bursting() {
        let mut p = Pacer::new(1.0);
        assert!(p.due(0.0, 0.0));
        // PX4 stalled the lock-step for 2 s of wall: the next step is due, and re-anchors.
        assert!(p.due(0.004, 2.0));
        assert!(!p.due(0.008, 2.0), "no catch-up burst after a stall");
        assert!(p.due(0.008, 2.004));
    }
}
