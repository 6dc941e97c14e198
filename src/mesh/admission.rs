//! Which waiting datagrams a daemon decodes: flood isolation. The socket is drained at each
//! control tick; a flood (3 000 ground heartbeats every 2 s) used to fill the bounded reads of
//! a tick, so that the neighbours' reports waited behind it and went stale. Every waiting
//! datagram is now read, and sorted by the system id its MAVLink header claims — before any
//! decoding or signature check — into two budgets:
//! - **roster** ids (the swarm's own traffic): one token bucket sized to the swarm, 4× what N − 1
//!   members send at `mesh.rate_hz` plus their heartbeats. No per-source limit: a relay or a
//!   router legitimately forwards every member from one address.
//! - **everyone else** (ground stations, strangers): a per-source bucket (a ground tool needs a
//!   few datagrams a second) and a shared one, so that neither one loud source nor many quiet
//!   ones cost more than a bounded share of a tick.
//!
//! What is over budget is dropped unread and counted. A forger claiming roster ids still passes
//! this stage (the peer table's checks and quarantine, signing and `formation::outliers` deal
//! with what it says); it can only spend the roster budget, which is 4× the swarm's need. Pure:
//! `now` is passed in (seconds, the daemon's clock).

use std::collections::HashMap;
use std::net::SocketAddr;

use super::commands::Budget;

/// The budgets, datagrams per second (bursts: what may arrive at once).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Budgets {
    pub roster_rate: f64,
    pub roster_burst: f64,
    pub other_rate: f64,
    pub other_burst: f64,
    pub per_source_rate: f64,
    pub per_source_burst: f64,
}

impl Budgets {
    /// For a swarm of `bots` reporting at `rate_hz` (heartbeats at 1 Hz, commands and relays
    /// rare): 4× the steady roster traffic, half a second of it at once; ground stations 400/s
    /// shared, 40/s each.
    pub fn for_swarm(bots: usize, rate_hz: f64) -> Self {
        let roster = 4.0 * bots.saturating_sub(1).max(1) as f64 * (rate_hz + 2.0);
        Self {
            roster_rate: roster,
            roster_burst: 0.5 * roster,
            other_rate: 400.0,
            other_burst: 200.0,
            per_source_rate: 40.0,
            per_source_burst: 40.0,
        }
    }
}

/// Sources remembered at once; beyond, the longest idle is forgotten (a spoofed-address flood
/// costs bounded memory).
pub const MAX_SOURCES: usize = 1024;

#[derive(Clone, Debug)]
pub struct Admission {
    roster: [bool; 256],
    budgets: Budgets,
    roster_bucket: Budget,
    other_bucket: Budget,
    sources: HashMap<SocketAddr, Budget>,
    dropped: u64,
}

impl Admission {
    pub fn new(roster: &[u8], budgets: Budgets) -> Self {
        let mut ids = [false; 256];
        for &id in roster {
            ids[id as usize] = true;
        }
        Self {
            roster: ids,
            budgets,
            roster_bucket: Budget::new(budgets.roster_rate, budgets.roster_burst),
            other_bucket: Budget::new(budgets.other_rate, budgets.other_burst),
            sources: HashMap::new(),
            dropped: 0,
        }
    }

    /// Whether to decode `datagram` from `from`, heard at `now`.
    pub fn admit(&mut self, now: f64, from: SocketAddr, datagram: &[u8]) -> bool {
        let ok = match claimed_system(datagram) {
            Some(id) if self.roster[id as usize] => self.roster_bucket.take(now),
            _ => self.source(from).take(now) && self.other_bucket.take(now),
        };
        self.dropped += !ok as u64;
        ok
    }

    /// Datagrams dropped unread so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    fn source(&mut self, from: SocketAddr) -> &mut Budget {
        if !self.sources.contains_key(&from) && self.sources.len() >= MAX_SOURCES {
            let idle =
                self.sources.iter().min_by(|a, b| a.1.last_asked().total_cmp(&b.1.last_asked())).map(|(k, _)| *k);
            if let Some(k) = idle {
                self.sources.remove(&k);
            }
        }
        let b = self.budgets;
        self.sources.entry(from).or_insert_with(|| Budget::new(b.per_source_rate, b.per_source_burst))
    }
}

/// The system id a MAVLink v1 or v2 frame's header claims (unauthenticated), if it is one.
pub fn claimed_system(datagram: &[u8]) -> Option<u8> {
    match datagram.first()? {
        0xFD => datagram.get(5).copied(),
        0xFE => datagram.get(3).copied(),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn addr(port: u16) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, 1], port))
    }

    fn frame(sysid: u8) -> Vec<u8> {
        vec![0xFD, 9, 0, 0, 0, sysid, 190, 0, 0, 0]
    }

    #[test]
    fn the_header_claims_its_system_in_v1_and_v2() {
        assert_eq!(claimed_system(&[0xFD, 9, 0, 0, 7, 42, 1]), Some(42));
        assert_eq!(claimed_system(&[0xFE, 9, 7, 42, 1]), Some(42));
        assert_eq!(claimed_system(&[0xFD, 9]), None);
        assert_eq!(claimed_system(&[0x00, 1, 2, 3, 4, 5]), None);
        assert_eq!(claimed_system(&[]), None);
    }

    #[test]
    fn a_heartbeat_flood_from_many_sources_costs_a_bounded_share_and_the_roster_passes() {
        let mut a = Admission::new(&[1, 2, 3, 4, 5, 6, 7, 8], Budgets::for_swarm(8, 20.0));
        let mut admitted = 0;
        // 5 bursts of 3 000 from 30 sources, every 2 s; the swarm's 7 peers at 20 Hz between.
        let mut roster_refused = 0;
        for burst in 0..5 {
            let t = 2.0 * burst as f64;
            for k in 0..3000 {
                admitted += a.admit(t, addr(40_000 + (k % 30) as u16), &frame(200 + (k % 50) as u8)) as usize;
            }
            for tick in 0..40 {
                for peer in 2..=8u8 {
                    roster_refused +=
                        !a.admit(t + 0.05 * tick as f64, addr(30_000 + peer as u16), &frame(peer)) as usize;
                }
            }
        }
        assert_eq!(roster_refused, 0);
        // Each burst gets at most the shared bucket's burst (200), whatever 2 s refilled.
        assert!(admitted <= 5 * 200, "{admitted}");
        assert_eq!(a.dropped(), (5 * 3000 - admitted) as u64);
    }

    #[test]
    fn one_loud_source_cannot_starve_a_quiet_ground_station() {
        let mut a = Admission::new(&[1, 2], Budgets::for_swarm(2, 20.0));
        let mut quiet = 0;
        for k in 0..10_000 {
            let t = k as f64 * 1e-4;
            a.admit(t, addr(1), &frame(250));
            if k % 1000 == 0 {
                quiet += a.admit(t, addr(2), &frame(255)) as usize;
            }
        }
        assert_eq!(quiet, 10, "the loud source spent only its own bucket");
    }

    proptest! {
        /// Over any schedule, what is admitted from outside the roster in [0, T] is at most
        /// the shared burst plus its rate × T.
        #[test]
        fn admitted_strangers_never_exceed_the_shared_budget(
            times in prop::collection::vec(0.0f64..10.0, 1..3000),
            ports in prop::collection::vec(1u16..2000, 1..3000),
        ) {
            let b = Budgets::for_swarm(8, 20.0);
            let mut a = Admission::new(&[1, 2, 3], b);
            let mut times = times;
            times.sort_by(f64::total_cmp);
            let mut n = 0.0;
            for (t, p) in times.iter().zip(ports.iter().cycle()) {
                n += a.admit(*t, addr(*p), &frame(99)) as u8 as f64;
            }
            let horizon = times.last().copied().unwrap_or(0.0);
            prop_assert!(n <= b.other_burst + b.other_rate * horizon + 1e-9);
            prop_assert!(a.sources.len() <= MAX_SOURCES);
        }
    }
}
