//! A lossy, delaying relay between the demo's daemons (`--mesh-loss P --mesh-delay S`): a
//! radio mesh's loss and latency on loopback, without netem or root.
//!
//! Every daemon sends its mesh frames to the relay's one loopback port (its swarm file's
//! `mesh.send_to`); the relay knows the sender from the datagram's source address (the daemon's
//! own bind) and forwards a copy to every *other* daemon, each copy dropped with probability P
//! independently and otherwise delayed by a uniform random time in [0, S] s (copies may be
//! reordered, as on a radio with retries). Ground tools are not relayed: their swarm file
//! names the daemons' own addresses and the daemons answer them directly.
//!
//! Reproducible: the fate of the k-th datagram from daemon i to daemon j is the k-th draw of
//! the ChaCha8 stream (seed `--mesh-seed`, stream i·N + j), whatever the interleaving of the
//! senders.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::error::{DemoError, Result};

/// Loss and delay of every daemon → daemon copy.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Impairment {
    /// Probability that a copy is dropped, 0 … 1.
    pub loss: f64,
    /// The largest delay of a copy, s (uniform in [0, delay_s]).
    pub delay_s: f64,
    pub seed: u64,
}

impl Impairment {
    /// The demo's flags, checked; `None` when neither loss nor delay is asked for.
    pub fn from_flags(loss: f64, delay_s: f64, seed: u64) -> Result<Option<Self>> {
        if !(loss.is_finite() && (0.0..=1.0).contains(&loss)) {
            return Err(DemoError::Options(format!("--mesh-loss must be a probability 0 … 1, got {loss}")));
        }
        if !(delay_s.is_finite() && (0.0..=10.0).contains(&delay_s)) {
            return Err(DemoError::Options(format!("--mesh-delay must be 0 … 10 s, got {delay_s}")));
        }
        Ok((loss > 0.0 || delay_s > 0.0).then_some(Self { loss, delay_s, seed }))
    }
}

/// The draws of every (sender, receiver) pair: pure, seeded.
pub struct Dice {
    n: usize,
    imp: Impairment,
    pairs: Vec<ChaCha8Rng>,
}

impl Dice {
    pub fn new(n: usize, imp: Impairment) -> Self {
        let pairs = (0..n * n)
            .map(|k| {
                let mut r = ChaCha8Rng::seed_from_u64(imp.seed);
                r.set_stream(k as u64);
                r
            })
            .collect();
        Self { n, imp, pairs }
    }

    /// The next copy from `from` to `to`: its delay, s, or `None` if it is lost. Both numbers
    /// are drawn every time, so one pair's k-th copy has the same fate whatever P and S are.
    pub fn fate(&mut self, from: usize, to: usize) -> Option<f64> {
        let r = &mut self.pairs[from * self.n + to];
        let (u, v): (f64, f64) = (r.random(), r.random());
        (u >= self.imp.loss).then_some(v * self.imp.delay_s)
    }
}

/// What the relay did, for summary.json.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RelayCounters {
    /// Datagrams the daemons sent to the relay.
    pub received: u64,
    /// Copies delivered to a daemon.
    pub forwarded: u64,
    /// Copies dropped (the loss).
    pub dropped: u64,
    /// Copies still waiting for their delay when the relay stopped.
    pub pending: u64,
    /// Datagrams from an address that is no daemon's (ignored).
    pub foreign: u64,
}

#[derive(Default)]
struct Shared {
    stop: AtomicBool,
    received: AtomicU64,
    forwarded: AtomicU64,
    dropped: AtomicU64,
    pending: AtomicU64,
    foreign: AtomicU64,
}

/// The running relay (a thread of the demo); stopped when finished or dropped.
pub struct Relay {
    addr: SocketAddr,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl Relay {
    /// Relays between the daemons bound at `daemons` (slot order), on a new loopback port.
    pub fn start(daemons: Vec<SocketAddr>, imp: Impairment) -> Result<Self> {
        let sock = UdpSocket::bind("127.0.0.1:0").map_err(|e| DemoError::at("the mesh relay's socket", e))?;
        let addr = sock.local_addr()?;
        let shared = Arc::new(Shared::default());
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("mesh-relay".into())
            .spawn(move || run(sock, daemons, imp, &s))
            .map_err(|e| DemoError::at("the mesh relay's thread", e))?;
        Ok(Self { addr, shared, thread: Some(thread) })
    }

    /// Where the daemons send (their `mesh.send_to`).
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops the relay; its counters.
    pub fn finish(mut self) -> RelayCounters {
        self.stop();
        let c = |a: &AtomicU64| a.load(Ordering::Relaxed);
        let s = &self.shared;
        RelayCounters {
            received: c(&s.received),
            forwarded: c(&s.forwarded),
            dropped: c(&s.dropped),
            pending: c(&s.pending),
            foreign: c(&s.foreign),
        }
    }

    fn stop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop();
    }
}

/// A delayed copy: (due, sequence, receiver, bytes); the heap pops the earliest, ties in
/// arrival order.
type Delayed = Reverse<(Instant, u64, usize, Arc<[u8]>)>;

/// The relay's loop: receive, draw each copy's fate, send what is due.
fn run(sock: UdpSocket, daemons: Vec<SocketAddr>, imp: Impairment, s: &Shared) {
    let n = daemons.len();
    let slot_of: HashMap<SocketAddr, usize> = daemons.iter().enumerate().map(|(i, a)| (*a, i)).collect();
    let mut dice = Dice::new(n, imp);
    let mut queue: BinaryHeap<Delayed> = BinaryHeap::new();
    let mut seq = 0u64;
    let mut buf = vec![0u8; 65_536];
    let add = |a: &AtomicU64, k: u64| a.fetch_add(k, Ordering::Relaxed);
    while !s.stop.load(Ordering::Relaxed) {
        let now = Instant::now();
        while queue.peek().is_some_and(|Reverse(q)| q.0 <= now) {
            let Some(Reverse((_, _, to, bytes))) = queue.pop() else { break };
            let _ = sock.send_to(&bytes, daemons[to]);
            add(&s.forwarded, 1);
        }
        let wait = queue.peek().map_or(Duration::from_millis(20), |Reverse(q)| q.0.saturating_duration_since(now));
        let _ = sock.set_read_timeout(Some(wait.clamp(Duration::from_micros(100), Duration::from_millis(20))));
        let Ok((len, from)) = sock.recv_from(&mut buf) else { continue };
        let Some(&i) = slot_of.get(&from) else {
            add(&s.foreign, 1);
            continue;
        };
        add(&s.received, 1);
        let bytes: Arc<[u8]> = Arc::from(&buf[..len]);
        let arrived = Instant::now();
        for j in (0..n).filter(|&j| j != i) {
            match dice.fate(i, j) {
                None => {
                    add(&s.dropped, 1);
                }
                Some(d) if d <= 0.0 => {
                    let _ = sock.send_to(&bytes, daemons[j]);
                    add(&s.forwarded, 1);
                }
                Some(d) => {
                    seq += 1;
                    queue.push(Reverse((arrived + Duration::from_secs_f64(d), seq, j, bytes.clone())));
                }
            }
        }
    }
    s.pending.store(queue.len() as u64, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    const IMP: Impairment = Impairment { loss: 0.3, delay_s: 0.2, seed: 7 };

    #[test]
    fn the_fates_are_seeded_and_do_not_depend_on_the_senders_interleaving() {
        let mut a = Dice::new(4, IMP);
        let mut b = Dice::new(4, IMP);
        let from_a: Vec<Option<f64>> = (0..100).map(|_| a.fate(1, 2)).collect();
        // b draws for other pairs in between: pair (1, 2) sees the same sequence.
        let from_b: Vec<Option<f64>> = (0..100)
            .map(|_| {
                b.fate(2, 1);
                b.fate(0, 3);
                b.fate(1, 2)
            })
            .collect();
        assert_eq!(from_a, from_b);
        let mut c = Dice::new(4, Impairment { seed: 8, ..IMP });
        let from_c: Vec<Option<f64>> = (0..100).map(|_| c.fate(1, 2)).collect();
        assert_ne!(from_a, from_c, "another seed, other fates");
        let mut d = Dice::new(4, IMP);
        assert_ne!(from_a, (0..100).map(|_| d.fate(2, 1)).collect::<Vec<_>>(), "pairs draw independently");
    }

    #[test]
    fn loss_and_delay_have_the_asked_distribution() {
        let mut d = Dice::new(3, IMP);
        let fates: Vec<Option<f64>> = (0..20_000).map(|k| d.fate(k % 3, (k + 1) % 3)).collect();
        let lost = fates.iter().filter(|f| f.is_none()).count() as f64 / fates.len() as f64;
        assert!((lost - 0.3).abs() < 0.015, "lost {lost}");
        let delays: Vec<f64> = fates.iter().flatten().copied().collect();
        assert!(delays.iter().all(|t| (0.0..=0.2).contains(t)));
        let mean = delays.iter().sum::<f64>() / delays.len() as f64;
        assert!((mean - 0.1).abs() < 0.003, "mean delay {mean}");
        let none = Impairment { loss: 0.0, delay_s: 0.0, seed: 1 };
        let mut z = Dice::new(2, none);
        assert!((0..1000).all(|_| z.fate(0, 1) == Some(0.0)));
    }

    #[test]
    fn flags_are_checked() {
        assert!(Impairment::from_flags(-0.1, 0.0, 1).is_err());
        assert!(Impairment::from_flags(1.5, 0.0, 1).is_err());
        assert!(Impairment::from_flags(0.3, f64::NAN, 1).is_err());
        assert!(Impairment::from_flags(0.3, 11.0, 1).is_err());
        assert_eq!(Impairment::from_flags(0.0, 0.0, 1).unwrap(), None);
        assert_eq!(Impairment::from_flags(0.3, 0.2, 5).unwrap(), Some(Impairment { loss: 0.3, delay_s: 0.2, seed: 5 }));
    }

    #[test]
    fn every_other_daemon_gets_a_copy_and_the_sender_none() {
        let daemons: Vec<UdpSocket> = (0..3).map(|_| UdpSocket::bind("127.0.0.1:0").unwrap()).collect();
        let addrs: Vec<SocketAddr> = daemons.iter().map(|s| s.local_addr().unwrap()).collect();
        let relay = Relay::start(addrs, Impairment { loss: 0.0, delay_s: 0.01, seed: 1 }).unwrap();
        for s in &daemons {
            s.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
        }
        for k in 0..10u8 {
            daemons[0].send_to(&[k], relay.addr()).unwrap();
        }
        let mut buf = [0u8; 8];
        for s in &daemons[1..] {
            let mut got: Vec<u8> = (0..10).map(|_| s.recv_from(&mut buf).map(|(_, _)| buf[0]).unwrap()).collect();
            got.sort_unstable();
            assert_eq!(got, (0..10).collect::<Vec<u8>>());
        }
        daemons[0].set_read_timeout(Some(Duration::from_millis(100))).unwrap();
        assert!(daemons[0].recv_from(&mut buf).is_err(), "no copy back to the sender");
        let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
        stranger.send_to(&[9], relay.addr()).unwrap();
        std::thread::sleep(Duration::from_millis(50));
        let c = relay.finish();
        assert_eq!(c, RelayCounters { received: 10, forwarded: 20, dropped: 0, pending: 0, foreign: 1 });
    }
}
