//! The ground station (`stencil mode`, `stencil status`, `stencil swarm`, `stencil keygen`):
//! system id 255, component 190, on an ephemeral UDP port; it sends to the daemons' mesh
//! addresses, signs with the swarm's key when there is one, and hears their status. Blocking
//! std sockets: these are one-shot command-line tools. This file is the shell: what the tools
//! know and decide is [`station`] (pure: time and datagrams in, datagrams and results out),
//! what they find is [`results`]; [`table`] draws `stencil status`.

pub mod results;
pub mod station;
pub mod table;

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use crate::formation::Model;
use crate::mesh::protocol::{Request, FRAME_IDS};
pub use results::{goal_of, DroneOutcome, FlightResult, ModeResult, Row, WaitResult};
use station::{FlightAsk, FlightWait, ModeSwitch, Poll, Station};

/// The blocking shell: one UDP socket to the daemons' mesh addresses and the process's clocks
/// around a [`Station`].
pub struct Ground {
    sock: UdpSocket,
    daemons: Vec<SocketAddr>,
    clock: Instant,
    pub station: Station,
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// A random command id, below the frame-derived ones ([`FRAME_IDS`]: those are forgotten soon).
pub fn command_id() -> u16 {
    random_u16() % (FRAME_IDS - 1) + 1
}

/// A random non-zero 16-bit value (the signing link id).
pub fn random_u16() -> u16 {
    let mut b = [0u8; 2];
    if getrandom::fill(&mut b).is_err() {
        // No OS randomness: the clock's low bits still differ between runs.
        b = ((unix_now() * 1e6) as u64 as u16).to_le_bytes();
    }
    u16::from_le_bytes(b).max(1)
}

/// How long the shell hears between two polls of a procedure.
const POLL_EVERY: Duration = Duration::from_millis(20);

impl Ground {
    /// A ground station for daemons at `daemons`, expecting the `roster`'s system ids, signing
    /// with `key` if the swarm is signed.
    pub fn new(daemons: Vec<SocketAddr>, roster: Vec<u8>, key: Option<[u8; 32]>) -> std::io::Result<Self> {
        let local = if daemons.iter().all(|a| a.ip().is_loopback()) { "127.0.0.1:0" } else { "0.0.0.0:0" };
        let sock = UdpSocket::bind(local)?;
        sock.set_broadcast(true)?;
        sock.set_read_timeout(Some(POLL_EVERY))?;
        // Each run signs on its own link id: two ground tools at once are two streams.
        let station = Station::new(roster, key, random_u16() as u8);
        Ok(Self { sock, daemons, clock: Instant::now(), station })
    }

    pub fn signed(&self) -> bool {
        self.station.signed()
    }

    /// Frames dropped: malformed, unsigned or badly signed on a signed mesh.
    pub fn refused_frames(&self) -> u64 {
        self.station.refused_frames
    }

    fn now(&self) -> f64 {
        self.clock.elapsed().as_secs_f64()
    }

    fn send(&self, frame: &[u8], to: Option<SocketAddr>) {
        for t in to.map(|t| vec![t]).unwrap_or_else(|| self.daemons.clone()) {
            let _ = self.sock.send_to(frame, t);
        }
    }

    /// Hears for `d`, updating rows and acks, renewing the subscription as it goes.
    pub fn listen(&mut self, d: Duration) {
        let end = Instant::now() + d;
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            let now = self.now();
            if let Some(f) = self.station.subscription(now, unix_now()) {
                self.send(&f, None);
            }
            let Ok((n, _)) = self.sock.recv_from(&mut buf) else { continue };
            let now = self.now();
            self.station.hear(now, unix_now(), &buf[..n]);
        }
    }

    /// The status rows with ages filled in.
    pub fn table(&mut self) -> Vec<Row> {
        self.station.table(self.now())
    }

    /// Polls a procedure until it is done: its frames to `to` (or every daemon), hearing between.
    fn run<T>(&mut self, to: Option<SocketAddr>, mut poll: impl FnMut(&mut Station, f64, f64) -> Poll<T>) -> T {
        loop {
            let now = self.now();
            match poll(&mut self.station, now, unix_now()) {
                Poll::Done(r) => return r,
                Poll::Send(frames) => frames.iter().for_each(|f| self.send(f, to)),
            }
            self.listen(POLL_EVERY);
        }
    }

    /// `stencil mode`: [`ModeSwitch`] sent to `to` or to every daemon.
    pub fn mode(&mut self, model: Model, to: Option<SocketAddr>, timeout: Duration) -> ModeResult {
        let mut op = ModeSwitch::new(model, command_id(), self.now(), timeout.as_secs_f64());
        self.run(to, |st, now, unix| op.poll(st, now, unix))
    }

    /// `stencil swarm CMD --no-wait`: [`FlightAsk`].
    pub fn flight(&mut self, req: Request, timeout: Duration) -> FlightResult {
        let mut op = FlightAsk::new(req, command_id(), self.now(), timeout.as_secs_f64());
        self.run(None, |st, now, unix| op.poll(st, now, unix))
    }

    /// `stencil swarm CMD`: [`FlightWait`], with random command ids.
    pub fn flight_and_wait(&mut self, req: Request, timeout: Duration) -> WaitResult {
        let ids = std::iter::repeat_with(command_id);
        let mut op = FlightWait::new(req, ids, self.now(), timeout.as_secs_f64());
        self.run(None, |st, now, unix| op.poll(st, now, unix))
    }
}

/// `stencil keygen`: a new random 32-byte swarm key, as 64 hex digits.
pub fn new_key_hex() -> Result<String, getrandom::Error> {
    let mut k = [0u8; 32];
    getrandom::fill(&mut k)?;
    Ok(k.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::protocol::{self, Beat, COMPONENT};
    use crate::mesh::wire::Codec;

    /// Two fake daemons on one loopback socket: sysid 1 switches when told, sysid 2 never does.
    fn fake_swarm(key: Option<[u8; 32]>) -> (SocketAddr, std::thread::JoinHandle<()>) {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let addr = sock.local_addr().unwrap();
        let t = std::thread::spawn(move || {
            let mut codecs = [1u8, 2].map(|id| Codec::new(id, COMPONENT, key));
            let mut rx = Codec::new(1, COMPONENT, key);
            let mut model = [Model::Floppy; 2];
            let mut seq = [5u16; 2];
            let end = Instant::now() + Duration::from_secs(4);
            let mut buf = [0u8; 512];
            while Instant::now() < end {
                let Ok((n, from)) = sock.recv_from(&mut buf) else { continue };
                // Answers every datagram (a status burst), obeys only valid model commands.
                if let Ok((h, m)) = rx.decode(unix_now(), &buf[..n]) {
                    if let crate::mesh::protocol::Inbound::Command(c) = protocol::classify(&h, &m, 1) {
                        if let protocol::Order::Model { model: want, .. } = c.order {
                            model[0] = want;
                            seq[0] = crate::mesh::mode::after(seq[0]);
                        }
                    }
                }
                for k in 0..2 {
                    let beat = Beat {
                        model: model[k],
                        seq: seq[k],
                        phase: protocol::Phase::Formation,
                        holding: false,
                        fcu_link: true,
                    };
                    let _ = sock.send_to(&codecs[k].encode(unix_now(), &beat.heartbeat()), from);
                }
            }
        });
        (addr, t)
    }

    #[test]
    fn mode_confirms_from_heartbeats_and_names_the_daemon_that_did_not_switch() {
        let key = Some([9u8; 32]);
        let (addr, t) = fake_swarm(key);
        let mut g = Ground::new(vec![addr], vec![1, 2], key).unwrap();
        let r = g.mode(Model::Rigid, None, Duration::from_millis(1500));
        assert_eq!((r.switched, r.missing), (vec![1], vec![2]));
        assert_eq!(g.refused_frames(), 0, "the fake daemons' signed frames were taken");
        t.join().unwrap();
    }

    #[test]
    fn a_ground_with_another_key_takes_nothing_from_the_swarm() {
        let (addr, t) = fake_swarm(Some([9u8; 32]));
        let mut other = Ground::new(vec![addr], vec![1, 2], Some([1u8; 32])).unwrap();
        other.listen(Duration::from_millis(500));
        assert!(other.station.rows.is_empty() && other.refused_frames() > 0, "{} refused", other.refused_frames());
        t.join().unwrap();
    }
}
