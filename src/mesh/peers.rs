//! The latest state of every roster member, as the mesh reported it, and whether to believe
//! it: a report must come from the roster, be finite, lie inside the geofence, claim a velocity
//! no drone can exceed, be newer on the sender's own clock (`time_boot_ms`) than the one held,
//! and be reachable from the held one at the fastest speed a drone can fly — over the shorter
//! of the sender's and the receiver's intervals, so that a forged clock (0, 0xFFFFFFFF) buys
//! no distance. Anything else is refused and counted, and the peer keeps its last good report
//! (or goes missing when that is stale). A roster id whose reports keep failing (a forger
//! sharing the id, or a broken sender) is quarantined: nothing from it is taken for a while
//! and its slot counts as missing (reduced Ω), which moves no one. A peer that went stale may
//! start a new clock (a restarted daemon). While a peer is fresh its reports are taken only from
//! the address its last good one came from: on an open mesh a forger sending under a member's id
//! from elsewhere is refused without a strike, so its flood can neither move the member's place
//! nor get the member itself quarantined (a relay forwarding every member from one address is
//! one source per id too). Pure: times are passed in (seconds on the daemon's monotonic clock).

use std::collections::HashMap;
use std::net::SocketAddr;

use thiserror::Error;

use crate::formation::Point;

/// A position report from one peer, in the swarm frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report<const D: usize> {
    pub position: Point<D>,
    pub velocity: Point<D>,
    /// When the position was measured, on the local clock (receive time minus the age the
    /// sender reported).
    pub measured_at: f64,
    /// The sender's own clock (LOCAL_POSITION_NED time_boot_ms).
    pub sent_ms: u32,
}

/// What a believable report is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plausibility {
    /// No drone flies faster than this, m s⁻¹.
    pub max_speed: f64,
    /// Position noise allowed on top of the distance flown, m.
    pub tolerance: f64,
    /// Reports farther than this from the swarm origin are outside the geofence, m.
    pub fence_radius: f64,
}

impl Plausibility {
    /// Anything finite goes (tests of other parts).
    pub const ANY: Self = Self { max_speed: f64::INFINITY, tolerance: f64::INFINITY, fence_radius: f64::INFINITY };

    /// Whether `to` can be reached from `from` in `dt` seconds.
    pub fn reachable(&self, from: &[f64], to: &[f64], dt: f64) -> bool {
        let d = from.iter().zip(to).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        d <= self.max_speed * dt.max(0.0) + self.tolerance
    }

    pub fn inside_fence(&self, horizontal: [f64; 2]) -> bool {
        horizontal[0].hypot(horizontal[1]) <= self.fence_radius
    }
}

/// Why a report was not taken.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum Rejected {
    #[error("system id {sysid} is not in the roster")]
    UnknownSystem { sysid: u8 },
    #[error("system id {sysid}: non-finite position or velocity")]
    NonFinite { sysid: u8 },
    #[error("system id {sysid}: report older than the one held")]
    OutOfOrder { sysid: u8 },
    #[error("system id {sysid}: outside the geofence")]
    OutsideFence { sysid: u8 },
    #[error("system id {sysid}: moved faster than a drone can fly")]
    Jump { sysid: u8 },
    #[error("system id {sysid}: reported a velocity beyond limits.max_speed")]
    TooFast { sysid: u8 },
    #[error("system id {sysid}: quarantined after repeated implausible reports")]
    Quarantined { sysid: u8 },
    #[error("system id {sysid}: from {from}, while its reports come from elsewhere")]
    WrongSource { sysid: u8, from: SocketAddr },
}

/// Implausible reports (not merely old ones: radios reorder) within [`STRIKE_WINDOW_S`] that
/// quarantine a roster id.
pub const STRIKES: u32 = 5;
pub const STRIKE_WINDOW_S: f64 = 1.0;
/// How long a quarantine lasts, s; then the id starts afresh (its held report forgotten).
pub const QUARANTINE_S: f64 = 2.0;
/// A report older than the held one by more than this on the sender's clock is no reordering
/// but a forged (or reset) clock, and counts as a strike, ms.
const CLOCK_FORGED_MS: u32 = 10_000;

/// Counters of what was rejected, for status and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RejectCounts {
    pub unknown_system: u64,
    pub non_finite: u64,
    pub out_of_order: u64,
    pub outside_fence: u64,
    pub jumps: u64,
    pub too_fast: u64,
    pub quarantined: u64,
    /// Quarantines begun.
    pub quarantines: u64,
    /// Reports of a fresh peer from another address than its own.
    pub wrong_source: u64,
}

/// One roster id's recent implausible reports.
#[derive(Clone, Copy, Debug, Default)]
struct Strikes {
    count: u32,
    since: f64,
    quarantined_until: f64,
}

/// The peer table of one daemon.
#[derive(Clone, Debug)]
pub struct Peers<const D: usize> {
    slot_of: HashMap<u8, usize>,
    latest: Vec<Option<Report<D>>>,
    /// Each slot's staleness threshold, s (`mesh.far`: it follows the rate the peer sends at).
    stale_after: Vec<f64>,
    plausible: Plausibility,
    rejects: RejectCounts,
    strikes: Vec<Strikes>,
    /// Where each slot's last good report came from.
    sources: Vec<Option<SocketAddr>>,
}

impl<const D: usize> Peers<D> {
    /// `roster[slot]` is the MAVLink system id flying that slot.
    pub fn new(roster: &[u8], stale_after: f64, plausible: Plausibility) -> Self {
        let slot_of = roster.iter().enumerate().map(|(s, &id)| (id, s)).collect();
        let n = roster.len();
        Self {
            slot_of,
            latest: vec![None; n],
            stale_after: vec![stale_after; n],
            plausible,
            rejects: RejectCounts::default(),
            strikes: vec![Strikes::default(); n],
            sources: vec![None; n],
        }
    }

    /// From now on a report of `slot` older than `stale_after` s is stale.
    pub fn set_stale_after(&mut self, slot: usize, stale_after: f64) {
        if let Some(t) = self.stale_after.get_mut(slot) {
            *t = stale_after;
        }
    }

    pub fn slot_of(&self, sysid: u8) -> Option<usize> {
        self.slot_of.get(&sysid).copied()
    }

    pub fn rejects(&self) -> RejectCounts {
        self.rejects
    }

    /// Takes a report if it is from the roster and believable, whatever address it came from.
    pub fn update(&mut self, sysid: u8, report: Report<D>) -> Result<usize, Rejected> {
        self.update_from(sysid, report, None)
    }

    /// Takes a report heard from `from` if it is from the roster, from the peer's own address
    /// while the peer is fresh, and believable (see the module's doc).
    pub fn update_from(&mut self, sysid: u8, report: Report<D>, from: Option<SocketAddr>) -> Result<usize, Rejected> {
        let Some(slot) = self.slot_of(sysid) else {
            self.rejects.unknown_system += 1;
            return Err(Rejected::UnknownSystem { sysid });
        };
        if let (Some(from), Some(own)) = (from, self.sources[slot]) {
            if from != own && self.fresh(slot, report.measured_at).is_some() {
                self.rejects.wrong_source += 1;
                return Err(Rejected::WrongSource { sysid, from });
            }
        }
        let verdict = self.judge(slot, sysid, &report);
        if let Err(e) = &verdict {
            let c = &mut self.rejects;
            *match e {
                Rejected::UnknownSystem { .. } => &mut c.unknown_system,
                Rejected::NonFinite { .. } => &mut c.non_finite,
                Rejected::OutOfOrder { .. } => &mut c.out_of_order,
                Rejected::OutsideFence { .. } => &mut c.outside_fence,
                Rejected::Jump { .. } => &mut c.jumps,
                Rejected::TooFast { .. } => &mut c.too_fast,
                Rejected::Quarantined { .. } => &mut c.quarantined,
                Rejected::WrongSource { .. } => &mut c.wrong_source,
            } += 1;
            if self.is_strike(slot, e, &report) {
                self.strike(slot, report.measured_at);
            }
            return Err(e.clone());
        }
        self.latest[slot] = Some(report);
        if from.is_some() {
            self.sources[slot] = from;
        }
        Ok(slot)
    }

    /// Whether a refusal says the id is forged or broken (a merely overtaken report does not).
    fn is_strike(&self, slot: usize, e: &Rejected, r: &Report<D>) -> bool {
        match e {
            Rejected::NonFinite { .. } | Rejected::OutsideFence { .. } | Rejected::Jump { .. } => true,
            Rejected::TooFast { .. } => true,
            Rejected::OutOfOrder { .. } => {
                self.latest[slot].is_some_and(|h| h.sent_ms.abs_diff(r.sent_ms) > CLOCK_FORGED_MS)
            }
            Rejected::UnknownSystem { .. } | Rejected::Quarantined { .. } | Rejected::WrongSource { .. } => false,
        }
    }

    fn strike(&mut self, slot: usize, now: f64) {
        let s = &mut self.strikes[slot];
        if s.count == 0 || now - s.since > STRIKE_WINDOW_S {
            *s = Strikes { count: 0, since: now, quarantined_until: s.quarantined_until };
        }
        s.count += 1;
        if s.count >= STRIKES {
            s.quarantined_until = now + QUARANTINE_S;
            s.count = 0;
            self.latest[slot] = None;
            self.sources[slot] = None;
            self.rejects.quarantines += 1;
        }
    }

    /// Whether a slot is quarantined at `now`.
    pub fn quarantined(&self, slot: usize, now: f64) -> bool {
        self.strikes.get(slot).is_some_and(|s| now < s.quarantined_until)
    }

    fn judge(&self, slot: usize, sysid: u8, r: &Report<D>) -> Result<(), Rejected> {
        let finite = r.position.iter().chain(r.velocity.iter()).all(|c| c.is_finite());
        if !finite || !r.measured_at.is_finite() {
            return Err(Rejected::NonFinite { sysid });
        }
        if self.quarantined(slot, r.measured_at) {
            return Err(Rejected::Quarantined { sysid });
        }
        let horizontal = [r.position[0], if D > 1 { r.position[1] } else { 0.0 }];
        if !self.plausible.inside_fence(horizontal) {
            return Err(Rejected::OutsideFence { sysid });
        }
        if r.velocity.norm() > self.plausible.max_speed {
            return Err(Rejected::TooFast { sysid });
        }
        // A stale peer may have restarted (a new clock, a new place): start afresh.
        let Some(held) = self.fresh(slot, r.measured_at) else { return Ok(()) };
        if r.sent_ms <= held.sent_ms || r.measured_at < held.measured_at {
            return Err(Rejected::OutOfOrder { sysid });
        }
        // The sender's interval, but never more than ours: a forged clock gains no distance
        // (a report that waited in the network is judged over the shorter interval, and the
        // tolerance covers a fast drone's reorder jitter).
        let dt = ((r.sent_ms - held.sent_ms) as f64 * 1e-3).min(r.measured_at - held.measured_at);
        if !self.plausible.reachable(held.position.as_slice(), r.position.as_slice(), dt) {
            return Err(Rejected::Jump { sysid });
        }
        Ok(())
    }

    /// The latest report of a slot if it is not stale at `now`.
    pub fn fresh(&self, slot: usize, now: f64) -> Option<&Report<D>> {
        self.latest[slot].as_ref().filter(|r| now - r.measured_at <= self.stale_after[slot])
    }

    /// Every slot's position extrapolated to `now` by its velocity; stale or unheard → None.
    pub fn positions_at(&self, now: f64) -> Vec<Option<Point<D>>> {
        (0..self.latest.len())
            .map(|s| self.fresh(s, now).map(|r| r.position + r.velocity * (now - r.measured_at)))
            .collect()
    }

    /// Every slot's last reported velocity; stale or unheard → None.
    pub fn velocities_at(&self, now: f64) -> Vec<Option<Point<D>>> {
        (0..self.latest.len()).map(|s| self.fresh(s, now).map(|r| r.velocity)).collect()
    }

    /// The latest believed report of a slot, however old.
    pub fn last(&self, slot: usize) -> Option<&Report<D>> {
        self.latest.get(slot).and_then(Option::as_ref)
    }

    /// Slots that have been heard but are now stale.
    pub fn stale(&self, now: f64) -> Vec<usize> {
        (0..self.latest.len()).filter(|&s| self.latest[s].is_some() && self.fresh(s, now).is_none()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rep(x: f64, vx: f64, t: f64) -> Report<2> {
        let sent_ms = (t * 1e3) as u32;
        Report { position: Point::<2>::new(x, 0.0), velocity: Point::<2>::new(vx, 0.0), measured_at: t, sent_ms }
    }

    const REAL: Plausibility = Plausibility { max_speed: 20.0, tolerance: 1.0, fence_radius: 100.0 };

    #[test]
    fn extrapolates_fresh_reports_and_drops_stale_ones() {
        let mut p = Peers::<2>::new(&[1, 2, 3], 0.5, REAL);
        p.update(1, rep(0.0, 2.0, 10.0)).unwrap();
        p.update(3, rep(5.0, 0.0, 9.0)).unwrap();
        let at = p.positions_at(10.25);
        assert_eq!(at[0], Some(Point::<2>::new(0.5, 0.0)));
        assert_eq!(at[1], None, "never heard");
        assert_eq!(at[2], None, "1.25 s old > 0.5 s");
        assert_eq!(p.stale(10.25), vec![2]);
        p.set_stale_after(2, 2.0);
        assert_eq!(p.positions_at(10.25)[2], Some(Point::<2>::new(5.0, 0.0)), "a far peer's threshold");
        assert!(p.stale(10.25).is_empty());
    }

    /// A forger under a fresh member's id from another address changes nothing, not even
    /// the member's strikes; once the member is stale, a report from anywhere starts afresh.
    #[test]
    fn a_fresh_peer_is_heard_only_from_its_own_address() {
        let (own, forger): (SocketAddr, SocketAddr) =
            ("10.0.0.2:15000".parse().unwrap(), "10.0.0.66:4000".parse().unwrap());
        let mut p = Peers::<2>::new(&[1, 2], 0.5, REAL);
        assert_eq!(p.update_from(2, rep(1.0, 0.0, 5.0), Some(own)), Ok(1));
        for k in 0..50 {
            let t = 5.01 + 0.001 * k as f64;
            let forged = Report { sent_ms: u32::MAX, ..rep(f64::NAN, 0.0, t) };
            assert_eq!(p.update_from(2, forged, Some(forger)), Err(Rejected::WrongSource { sysid: 2, from: forger }));
            assert_eq!(
                p.update_from(2, rep(1.2, 0.0, t), Some(forger)),
                Err(Rejected::WrongSource { sysid: 2, from: forger })
            );
        }
        assert!(!p.quarantined(1, 5.1), "the forger's flood is no strike against the member");
        assert_eq!(p.update_from(2, rep(1.05, 0.0, 5.1), Some(own)), Ok(1));
        assert_eq!(p.rejects().wrong_source, 100);
        assert_eq!(p.update_from(2, rep(3.0, 0.0, 6.0), Some(forger)), Ok(1), "stale: a restarted peer may move");
        assert_eq!(p.update_from(2, rep(3.0, 0.0, 6.1), Some(own)), Err(Rejected::WrongSource { sysid: 2, from: own }));
    }

    #[test]
    fn unknown_ids_nan_and_old_reports_change_nothing_and_are_counted() {
        let mut p = Peers::<2>::new(&[1, 2], 1.0, REAL);
        p.update(2, rep(1.0, 0.0, 5.0)).unwrap();
        assert_eq!(p.update(9, rep(0.0, 0.0, 6.0)), Err(Rejected::UnknownSystem { sysid: 9 }));
        assert_eq!(p.update(2, rep(f64::NAN, 0.0, 6.0)), Err(Rejected::NonFinite { sysid: 2 }));
        assert_eq!(p.update(2, rep(7.0, 0.0, 4.0)), Err(Rejected::OutOfOrder { sysid: 2 }));
        assert_eq!(p.positions_at(5.0)[1], Some(Point::<2>::new(1.0, 0.0)));
        let expect = RejectCounts { unknown_system: 1, non_finite: 1, out_of_order: 1, ..Default::default() };
        assert_eq!(p.rejects(), expect);
    }

    #[test]
    fn a_forged_clock_buys_no_distance_and_a_velocity_beyond_the_limit_is_refused() {
        let mut p = Peers::<2>::new(&[1], 1.0, REAL);
        p.update(1, rep(0.0, 0.0, 5.0)).unwrap();
        // 0xFFFFFFFF ms on the sender's clock, 10 ms later on ours: 30 m is a jump.
        let mut forged = rep(30.0, 0.0, 5.01);
        forged.sent_ms = u32::MAX;
        assert_eq!(p.update(1, forged), Err(Rejected::Jump { sysid: 1 }));
        assert_eq!(p.update(1, rep(0.1, 20.5, 5.05)), Err(Rejected::TooFast { sysid: 1 }), "20.5 > 20 m/s");
        assert_eq!(p.update(1, rep(0.1, 19.0, 5.05)), Ok(0));
        assert_eq!(p.rejects().too_fast, 1);
    }

    #[test]
    fn an_id_whose_reports_keep_failing_is_quarantined_then_starts_afresh() {
        let mut p = Peers::<2>::new(&[1], 1.0, REAL);
        p.update(1, rep(0.0, 0.0, 5.0)).unwrap();
        // Reordered reports are no strikes.
        for i in 0..20 {
            assert_eq!(p.update(1, rep(0.0, 0.0, 4.99 - 0.001 * i as f64)), Err(Rejected::OutOfOrder { sysid: 1 }));
        }
        assert!(!p.quarantined(0, 5.0));
        for i in 0..STRIKES {
            let t = 5.01 + 0.01 * i as f64;
            assert_eq!(p.update(1, rep(90.0, 0.0, t)), Err(Rejected::Jump { sysid: 1 }));
        }
        assert!(p.quarantined(0, 5.1) && p.positions_at(5.1)[0].is_none(), "quarantined and missing");
        assert_eq!(p.update(1, rep(0.2, 0.0, 5.2)), Err(Rejected::Quarantined { sysid: 1 }), "even a good one");
        let after = 5.1 + QUARANTINE_S;
        assert!(!p.quarantined(0, after));
        assert_eq!(p.update(1, rep(0.3, 0.0, after)), Ok(0), "afterwards, afresh");
        assert_eq!(p.rejects().quarantines, 1);
    }

    #[test]
    fn finite_garbage_jumps_and_replays_are_refused() {
        let mut p = Peers::<2>::new(&[1], 1.0, REAL);
        p.update(1, rep(1.0, 0.0, 5.0)).unwrap();
        assert_eq!(p.update(1, rep(1e30, 0.0, 5.1)), Err(Rejected::OutsideFence { sysid: 1 }));
        assert_eq!(p.update(1, rep(3.4e38, 0.0, 5.1)), Err(Rejected::OutsideFence { sysid: 1 }));
        assert_eq!(p.update(1, rep(61.0, 0.0, 5.1)), Err(Rejected::Jump { sysid: 1 }), "60 m in 0.1 s");
        assert_eq!(p.update(1, rep(2.5, 0.0, 5.1)), Ok(0), "1.5 m in 0.1 s: 20 m/s + 1 m noise");
        let mut replay = rep(2.0, 0.0, 5.2);
        replay.sent_ms = 5_100;
        assert_eq!(p.update(1, replay), Err(Rejected::OutOfOrder { sysid: 1 }), "same sender clock");
        // Stale for a while: a restarted peer with a new clock, elsewhere, is taken.
        let mut restarted = rep(40.0, 0.0, 9.0);
        restarted.sent_ms = 10;
        assert_eq!(p.update(1, restarted), Ok(0));
        assert_eq!(p.rejects().jumps, 1);
    }
}
