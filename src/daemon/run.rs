//! The daemon's async shell: the autopilot link, the mesh socket, the timers, the stats file and
//! the state directory. It only moves bytes and time: everything it decides comes from
//! [`super::router::Daemon`]. The clock is passed in ([`Clock`]; the system one runs on tokio's
//! clock, so `tokio::time::pause` drives it in tests) and so is the shutdown signal. With
//! `fcu.clock = "autopilot"` the daemon's time is the autopilot's instead (`Time`, over
//! [`super::clock`]): the host's timers then only wake the loop.

use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;
use thiserror::Error;
use tokio::time::{interval, Instant, MissedTickBehavior};

use super::autopilot::Source;
use super::clock::{AutopilotClock, Step, STALL_S};
use super::latency::Latency;
use super::pace::{Every, Pace, STATS_HZ, STATUS_HZ, WATCHDOG_HZ};
use super::router::{Daemon, Out};
use super::settings::Settings;
use super::stats::ByteRates;
use crate::config::{FcuClock, SwarmFile};
use crate::fcu::link::{Link, LinkError};
use crate::mesh::admission::{Admission, Budgets};
use crate::mesh::signing::GuardState;
use crate::mesh::socket::{Batch, MeshSocket, BATCH};
use crate::mesh::wire::{Codec, COMPONENT};

#[derive(Debug, Error)]
pub enum DaemonError {
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error(transparent)]
    Link(#[from] LinkError),
    #[error("mesh socket {addr}: {error}")]
    Mesh { addr: SocketAddr, error: std::io::Error },
    #[error("state directory {path}: {error} (the signed mesh keeps its replay state there; set mesh.state_dir or --state-dir)")]
    StateDir { path: PathBuf, error: std::io::Error },
    #[error("state file {path}: {message}")]
    StateFile { path: PathBuf, message: String },
}

/// Command-line choices on top of the swarm file.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub slot: usize,
    pub fcu_link: Option<String>,
    pub mesh_bind: Option<SocketAddr>,
    /// Overrides `mesh.state_dir`.
    pub state_dir: Option<PathBuf>,
    /// Write the counters (JSON) here every second and at exit.
    pub stats: Option<PathBuf>,
    /// Stop after this many seconds (tests).
    pub duration: Option<f64>,
}

/// Where the shell reads time.
pub trait Clock {
    /// Monotonic seconds since start.
    fn now(&self) -> f64;
    /// Wall-clock UNIX seconds (signing timestamps, the stats file).
    fn unix(&self) -> f64;
}

/// tokio's clock (paused in tests) and the system's wall clock at start.
pub struct SystemClock {
    start: Instant,
    unix_at_start: f64,
}

impl SystemClock {
    pub fn new() -> Self {
        let unix = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
        Self { start: Instant::now(), unix_at_start: unix }
    }
}

impl Default for SystemClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for SystemClock {
    fn now(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
    fn unix(&self) -> f64 {
        self.unix_at_start + self.now()
    }
}

/// The daemon's time: the host's [`Clock`] or, with `fcu.clock = "autopilot"`, the autopilot's
/// ([`AutopilotClock`], fed from the link's frames) on top of it. Signing, the stats file's
/// byte rates, `--duration` and the latency stay on the host's clock.
struct Time<C> {
    host: C,
    autopilot: Option<AutopilotClock>,
    sysid: u8,
}

impl<C: Clock> Time<C> {
    fn new(host: C, choice: FcuClock, sysid: u8) -> Self {
        let autopilot = (choice == FcuClock::Autopilot).then(AutopilotClock::new);
        Self { host, autopilot, sysid }
    }

    /// The daemon's `now`, s.
    fn now(&self) -> f64 {
        let host = self.host.now();
        self.autopilot.as_ref().map_or(host, |a| a.now(host))
    }

    /// A frame from the autopilot link: its time taken if it carries the autopilot's; true if
    /// the daemon's time moved (or re-synced). A restart resets the autopilot session.
    fn hear(&mut self, daemon: &mut Daemon, from: Source, h: &MavHeader, m: &apm::MavMessage) -> bool {
        let Some(a) = self.autopilot.as_mut() else { return false };
        let Some((ms, source)) = daemon.autopilot_time(from, h, m) else { return false };
        let host = self.host.now();
        let stood_s = a.still_for(host);
        let step = a.observe(ms, source, host);
        let (sysid, daemon_s) = (self.sysid, a.now(host));
        match step {
            Step::Held => return false,
            Step::Advanced if stood_s >= STALL_S => {
                tracing::info!(sysid, autopilot_ms = ms, stood_s, daemon_s, "the autopilot's time moves again")
            }
            Step::Advanced => {}
            Step::Synced => {
                tracing::info!(sysid, autopilot_ms = ms, daemon_s, "the daemon runs on the autopilot's time")
            }
            Step::Restarted { from_ms, to_ms } => {
                tracing::warn!(
                    sysid,
                    from_ms,
                    to_ms,
                    daemon_s,
                    "the autopilot's time went back (a restart): re-synced, the session starts afresh"
                );
                daemon.autopilot_restarted(daemon_s);
            }
        }
        true
    }

    /// The stats tick: logs a stop of the autopilot's time, counts into `st`.
    fn supervise(&mut self, daemon: &mut Daemon) {
        let host = self.host.now();
        let now = self.now();
        let st = daemon.counters_mut();
        st.clock_s = now;
        let Some(a) = self.autopilot.as_mut() else { return };
        if a.stopped(host) {
            tracing::warn!(
                sysid = self.sysid,
                autopilot_s = a.autopilot_s(),
                daemon_s = now,
                "the autopilot's time stopped: no control ticks, setpoints or timeouts until it moves"
            );
        }
        (st.autopilot_restarts, st.autopilot_time_stops) = (a.restarts, a.stalls);
    }
}

/// Mesh datagrams read per drain, at most: a flood waits in the kernel buffer (and is dropped
/// there) instead of starving the control loop and the shutdown signal.
fn max_reads(bots: usize) -> usize {
    // Everything a flood can queue in the kernel's buffer (≈ 1 MB of small datagrams), so that
    // reports never wait behind it for a later tick; `Admission` decides what is decoded.
    (64 * bots).max(8192)
}

/// The signing state file of one daemon, and what it held.
struct StateFile {
    path: PathBuf,
}

impl StateFile {
    fn open(dir: PathBuf, sysid: u8) -> Result<(Self, GuardState), DaemonError> {
        std::fs::create_dir_all(&dir).map_err(|error| DaemonError::StateDir { path: dir.clone(), error })?;
        let path = dir.join(format!("signing-{sysid}.json"));
        let state = match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map_err(|e| DaemonError::StateFile { path: path.clone(), message: e.to_string() })?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => GuardState::default(),
            Err(error) => return Err(DaemonError::StateDir { path, error }),
        };
        let me = Self { path };
        me.save(&state)?;
        Ok((me, state))
    }

    fn save(&self, state: &GuardState) -> Result<(), DaemonError> {
        let tmp = self.path.with_extension("tmp");
        let text = serde_json::to_string(state).expect("plain data serialises");
        std::fs::write(&tmp, text)
            .and_then(|_| std::fs::rename(&tmp, &self.path))
            .map_err(|error| DaemonError::StateDir { path: self.path.clone(), error })
    }
}

pub async fn run(
    file: SwarmFile,
    opts: Options,
    clock: impl Clock,
    shutdown: impl Future<Output = ()>,
) -> Result<(), DaemonError> {
    let swarm = file.build()?;
    let bots = swarm.len();
    let mut settings = Settings::from_file(&file, bots, opts.slot)?;
    settings.unix_at_zero = clock.unix() - clock.now();
    let mesh_cfg = file.mesh.clone().expect("checked by Settings");
    let fcu_cfg = file.fcu.clone().expect("checked by Settings");
    let sysid = settings.sysid;
    let control_rate = settings.control_rate;
    let roster = settings.roster.clone();
    let mut daemon = Daemon::new(settings, swarm)?;
    daemon.counters_mut().clock = format!("{:?}", fcu_cfg.clock).to_lowercase();
    let mut time = Time::new(clock, fcu_cfg.clock, sysid);

    let key = file.mesh_key()?;
    let (state_file, mut codec) = match key {
        Some(_) => {
            let dir = opts.state_dir.clone().unwrap_or(mesh_cfg.state_dir.clone());
            let (sf, state) = StateFile::open(dir, sysid)?;
            (
                Some(sf),
                Codec::new(sysid, COMPONENT, key)
                    .with_signing_state(0, mesh_cfg.signing_window_s, &state)
                    .with_reorder(mesh_cfg.reorder()),
            )
        }
        None => {
            tracing::warn!(
                sysid,
                "UNSIGNED MESH: anyone on the network can command this swarm and fake neighbours; \
                 set mesh.key_file (stencil keygen) — docs/security.md"
            );
            (None, Codec::new(sysid, COMPONENT, None))
        }
    };

    let link_spec = opts.fcu_link.clone().unwrap_or(fcu_cfg.link.clone());
    let mut link = Link::open(&link_spec).await?;
    let bind = opts.mesh_bind.unwrap_or(mesh_cfg.bind);
    let mesh = MeshSocket::bind(bind, &mesh_cfg.send_to, mesh_cfg.shared_port)
        .map_err(|error| DaemonError::Mesh { addr: bind, error })?;
    let fcu_local = link.local_addr();
    tracing::info!(sysid, slot = opts.slot, link = %link_spec, ?fcu_local, mesh = ?mesh.local_addr().ok(), signed = key.is_some(), "stencil daemon up");

    let tick = |hz: f64| {
        let mut i = interval(Duration::from_secs_f64(1.0 / hz));
        i.set_missed_tick_behavior(MissedTickBehavior::Skip);
        i
    };
    // Control runs when the own position arrives (the autopilot streams it at the control
    // rate), so a setpoint is never older than the measurement it uses; the watchdog only keeps
    // the setpoint stream alive when positions stop. When is [`Pace`]'s (the in-process
    // flight paces the daemon with it too).
    let mut pace = Pace::new(control_rate, mesh_cfg.rate_hz);
    // The watchdog is never reset: tokio wakes for a reset timer's old deadline anyway, which
    // at 50 resets a second doubled the daemon's wake-ups.
    let (mut watchdog, mut status, mut stats_tick) = (tick(WATCHDOG_HZ), tick(STATUS_HZ), tick(STATS_HZ));
    // On the autopilot's clock the host's watchdog and status timers only wake the loop; the
    // ticks are these, on the daemon's time (which moves only when the autopilot's does).
    let mut on_autopilot = time.autopilot.is_some().then(|| (Every::new(WATCHDOG_HZ, 0.0), Every::new(STATUS_HZ, 0.0)));
    let mut latency = Latency::default();
    let admission = Admission::new(&roster, Budgets::for_swarm(bots, mesh_cfg.rate_hz));
    let mut mesh_in = MeshIn { max_reads: max_reads(bots), batch: Batch::default(), admission };
    let mut mesh = Mesh { socket: mesh, frame: Vec::with_capacity(FRAME), sent: 0, bytes: 0 };
    let mut fcu = FcuOut { seq: 0, frame: Vec::with_capacity(FRAME), calls: 0 };
    let (mut tick_sum, mut ticks) = (0.0f64, 0u64);
    let mut byte_rates = ByteRates::default();
    let deadline = opts.duration;
    // Reused every wake-up: the steady loop allocates no buffers of its own.
    let (mut frames, mut outs, mut handled) = (Vec::new(), Vec::new(), Vec::new());
    tokio::pin!(shutdown);

    loop {
        let mut sensed: Option<Instant> = None;
        let (mut dog, mut beat) = (false, false);
        outs.clear();
        tokio::select! {
            from = link.recv_into(&mut frames) => {
                let read = Instant::now();
                let mut t = time.now();
                fcu.calls += 1;
                handled.clear();
                let mut position = false;
                for (h, m) in &frames {
                    if time.hear(&mut daemon, from, h, m) {
                        t = time.now();
                    }
                    let (o, p) = daemon.on_fcu(t, from, h, m);
                    handled.extend(o);
                    position |= p;
                }
                link.set_peer(daemon.fcu_source().flatten());
                match position.then(|| pace.on_position(t)).flatten() {
                    Some(tick) => {
                        // The setpoint goes out first; the latency is taken when it has been written.
                        let drained_at = pace.drained_at(t);
                        let mut drained = std::mem::take(&mut handled);
                        mesh_in.drain(&mut mesh.socket, &mut codec, &mut daemon, &time.host, drained_at, &mut drained);
                        outs.extend(timed_control(&mut daemon, t, &mut tick_sum, &mut ticks));
                        if !outs.is_empty() {
                            sensed = Some(read);
                        }
                        outs.append(&mut drained);
                        handled = drained;
                        if tick.publish {
                            outs.extend(daemon.publish(t));
                        }
                    }
                    None => outs.append(&mut handled),
                }
            }
            _ = watchdog.tick() => dog = on_autopilot.is_none(),
            _ = status.tick() => beat = on_autopilot.is_none(),
            _ = stats_tick.tick() => {
                time.supervise(&mut daemon);
                let st = daemon.counters_mut();
                st.sense_to_setpoint = latency.summary();
                st.fcu_foreign_datagrams = link.foreign();
                st.mesh_calls = mesh.socket.calls();
                st.fcu_calls = fcu.calls;
                byte_rates.update(time.host.now(), st);
                write_stats(&opts.stats, &mut daemon);
                save_state(&state_file, &mut codec);
                if deadline.is_some_and(|d| time.host.now() >= d) {
                    break;
                }
            }
            _ = &mut shutdown => break,
        };
        let t = time.now();
        if let Some((w, s)) = on_autopilot.as_mut() {
            (dog, beat) = (w.fired(t), s.fired(t));
        }
        if dog && pace.on_watchdog(t) {
            outs.extend(timed_control(&mut daemon, t, &mut tick_sum, &mut ticks));
            mesh_in.drain(&mut mesh.socket, &mut codec, &mut daemon, &time.host, pace.drained_at(t), &mut outs);
        }
        if beat {
            outs.extend(daemon.status(t));
        }
        daemon.counters_mut().shell_wakeups += 1;
        for o in outs.drain(..) {
            if let Out::Fcu(m) = o {
                fcu.send(&mut link, sysid, &m).await;
                if let Some(read) = sensed.take() {
                    latency.record(read.elapsed().as_secs_f64() * 1e6);
                }
            } else {
                mesh.send(o, &mut codec, &time.host, &mut daemon, &mesh_cfg.send_to);
            }
        }
        let st = daemon.counters_mut();
        st.mesh_out += std::mem::take(&mut mesh.sent);
        st.mesh_bytes_out += std::mem::take(&mut mesh.bytes);
    }
    let st = daemon.counters_mut();
    st.mesh_calls = mesh.socket.calls();
    st.fcu_calls = fcu.calls;
    daemon.counters_mut().sense_to_setpoint = latency.summary();
    time.supervise(&mut daemon);
    write_stats(&opts.stats, &mut daemon);
    save_state(&state_file, &mut codec);
    tracing::info!(sysid, "stencil daemon stopped");
    Ok(())
}

/// Room for one MAVLink 2 frame, bytes.
const FRAME: usize = 280;

/// The autopilot link's sending side: the sequence number and a reused frame buffer.
struct FcuOut {
    seq: u8,
    frame: Vec<u8>,
    /// Datagrams read and frames written.
    calls: u64,
}

impl FcuOut {
    async fn send(&mut self, link: &mut Link, sysid: u8, m: &apm::MavMessage) {
        let h = MavHeader { system_id: sysid as u32, component_id: COMPONENT, sequence: self.seq };
        self.seq = self.seq.wrapping_add(1);
        self.frame.clear();
        if mavlink::write_v2_msg(&mut self.frame, h, m).is_ok() {
            self.calls += 1;
            link.send(&self.frame).await;
        }
    }
}

/// The mesh socket's sending side: a reused frame buffer and what went out since the last
/// count.
struct Mesh {
    socket: MeshSocket,
    frame: Vec<u8>,
    sent: u64,
    bytes: u64,
}

impl Mesh {
    /// One of the daemon's mesh outputs (not [`Out::Fcu`]), encoded and sent.
    fn send(&mut self, o: Out, codec: &mut Codec, clock: &impl Clock, daemon: &mut Daemon, send_to: &[SocketAddr]) {
        let f = &mut self.frame;
        let k = match o {
            Out::Fcu(_) => return,
            Out::Mesh(m) => {
                codec.encode_into(clock.unix(), &m, f);
                self.socket.fan_out(f)
            }
            Out::Peers(slots, m) => {
                codec.encode_into(clock.unix(), &m, f);
                self.socket.send_each(f, slots.iter().filter_map(|&s| send_to.get(s).copied()))
            }
            Out::Reply(to, m) => {
                codec.encode_into(clock.unix(), &m, f);
                self.socket.send_each(f, [to])
            }
            Out::Subscribers(m) => {
                codec.encode_into(clock.unix(), &m, f);
                self.socket.send_each(f, daemon.charge_subscribers(f.len()))
            }
        };
        self.sent += k as u64;
        self.bytes += (k * self.frame.len()) as u64;
    }
}

/// The mesh socket's receiving side.
struct MeshIn {
    max_reads: usize,
    batch: Batch,
    admission: Admission,
}

impl MeshIn {
    /// What waits on the mesh socket (at most `max_reads` datagrams, read in batches), handed
    /// to the daemon as heard at `arrived` ([`Pace::drained_at`]); what it answers goes to
    /// `out`.
    fn drain(
        &mut self,
        mesh: &mut MeshSocket,
        codec: &mut Codec,
        daemon: &mut Daemon,
        clock: &impl Clock,
        arrived: f64,
        out: &mut Vec<Out>,
    ) {
        let unix = clock.unix();
        let mut read = 0;
        loop {
            if read == self.max_reads {
                daemon.counters_mut().mesh_reads_deferred += 1;
                break;
            }
            let want = (self.max_reads - read).min(BATCH);
            let n = mesh.recv_batch(&mut self.batch, want);
            for i in 0..n {
                let (datagram, from) = self.batch.get(i);
                daemon.counters_mut().mesh_bytes_in += datagram.len() as u64;
                if self.admission.admit(arrived, from, datagram) {
                    out.extend(daemon.on_datagram(arrived, unix, codec, from, datagram));
                }
            }
            read += n;
            if n < want {
                break;
            }
        }
        daemon.counters_mut().mesh_flood_dropped = self.admission.dropped();
    }
}

/// One control tick, its compute time added to the stats.
fn timed_control(daemon: &mut Daemon, t: f64, sum: &mut f64, n: &mut u64) -> Vec<Out> {
    let t0 = std::time::Instant::now();
    let o = daemon.control(t);
    let us = t0.elapsed().as_secs_f64() * 1e6;
    *sum += us;
    *n += 1;
    let st = daemon.counters_mut();
    st.control_ticks = *n;
    st.tick_us_mean = *sum / *n as f64;
    st.tick_us_max = st.tick_us_max.max(us);
    o
}

fn write_stats(path: &Option<PathBuf>, d: &mut Daemon) {
    let Some(p) = path else { return };
    let tmp = p.with_extension("tmp");
    if let Ok(text) = serde_json::to_string(d.stats()) {
        if std::fs::write(&tmp, text).is_ok() {
            let _ = std::fs::rename(&tmp, p);
        }
    }
}

fn save_state(file: &Option<StateFile>, codec: &mut Codec) {
    let (Some(f), Some(state)) = (file, codec.guard_changed()) else { return };
    if let Err(e) = f.save(&state) {
        tracing::error!(error = %e, "cannot save the signing state: a restart would accept replays");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::harness;
    use mavlink::dialects::ardupilotmega as apm;

    /// The shell on tokio's paused clock: 10 virtual seconds of a daemon talking to a fake
    /// autopilot over real loopback UDP take a few milliseconds, and the 2 Hz companion
    /// heartbeat comes out at 2 Hz of that clock; the shutdown future stops it.
    #[tokio::test(start_paused = true)]
    async fn the_shell_runs_on_the_clock_it_is_given_and_stops_on_shutdown() {
        let fcu = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let mut file = harness::swarm_file("floppy", 8);
        file.mesh.as_mut().unwrap().send_to = vec!["127.0.0.1:9".parse().unwrap()];
        let opts = Options {
            fcu_link: Some(format!("udpout:{}", fcu.local_addr().unwrap())),
            mesh_bind: Some("127.0.0.1:0".parse().unwrap()),
            ..Default::default()
        };
        let wall = std::time::Instant::now();
        let daemon = tokio::spawn(run(file, opts, SystemClock::new(), tokio::time::sleep(Duration::from_secs(10))));
        let mut beats = 0;
        let mut buf = [0u8; 512];
        let listen = async {
            loop {
                let (n, _) = fcu.recv_from(&mut buf).await.unwrap();
                let mut r = mavlink::MavlinkReader::new(&buf[..n]);
                if let Ok((_, apm::MavMessage::HEARTBEAT(_))) = r.read_any_message::<apm::MavMessage>() {
                    beats += 1;
                }
            }
        };
        tokio::select! {
            r = daemon => r.unwrap().unwrap(),
            _ = listen => unreachable!(),
        }
        assert!((19..=21).contains(&beats), "{beats} heartbeats in 10 virtual seconds at 2 Hz");
        assert!(wall.elapsed() < Duration::from_secs(5), "virtual time: {:?} of wall clock", wall.elapsed());
    }

    /// `fcu.clock = "autopilot"` in the shell: a fake autopilot streams LOCAL_POSITION_NED at
    /// 50 Hz of (tokio's paused) host time, its `time_boot_ms` running 3× for 5 s, then standing
    /// still for 5 s. The daemon's 2 Hz status heartbeat follows the autopilot's time: 6 a
    /// second of host time, then none.
    #[tokio::test(start_paused = true)]
    async fn on_the_autopilots_clock_the_status_tick_follows_its_time_and_stops_with_it() {
        let fcu = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let mut file = harness::swarm_file("floppy", 8);
        file.mesh.as_mut().unwrap().send_to = vec!["127.0.0.1:9".parse().unwrap()];
        file.fcu.as_mut().unwrap().clock = FcuClock::Autopilot;
        let opts = Options {
            fcu_link: Some(format!("udpout:{}", fcu.local_addr().unwrap())),
            mesh_bind: Some("127.0.0.1:0".parse().unwrap()),
            ..Default::default()
        };
        let mut daemon = tokio::spawn(run(file, opts, SystemClock::new(), tokio::time::sleep(Duration::from_secs(10))));
        let mut buf = [0u8; 512];
        let (_, to) = fcu.recv_from(&mut buf).await.unwrap();
        let start = Instant::now();
        let (mut beats, mut next, mut frame) = ([0; 2], start, Vec::new());
        loop {
            tokio::select! {
                r = &mut daemon => break r.unwrap().unwrap(),
                r = fcu.recv_from(&mut buf) => {
                    let (n, _) = r.unwrap();
                    let mut r = mavlink::MavlinkReader::new(&buf[..n]);
                    if let Ok((_, apm::MavMessage::HEARTBEAT(_))) = r.read_any_message::<apm::MavMessage>() {
                        beats[(start.elapsed() >= Duration::from_secs(5)) as usize] += 1;
                    }
                }
                _ = tokio::time::sleep_until(next) => {
                    let host = start.elapsed().as_secs_f64().min(5.0);
                    let p = harness::local_position((3.0 * host * 1e3) as u32, 0.0, 0.0, 0.0);
                    frame.clear();
                    mavlink::write_v2_msg(&mut frame, MavHeader { system_id: 1, component_id: 1, sequence: 0 }, &p).unwrap();
                    fcu.send_to(&frame, to).await.unwrap();
                    next += Duration::from_millis(20);
                }
            }
        }
        assert!(
            (29..=31).contains(&beats[0]),
            "{} heartbeats in 5 s of a 3× autopilot (15 s of its time at 2 Hz)",
            beats[0]
        );
        assert!(beats[1] <= 1, "{} heartbeats while the autopilot's time stood still", beats[1]);
    }
}
