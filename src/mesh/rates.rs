//! Who gets every position report (`mesh.far`). A swarm of N fanning every report out to every
//! peer sends N(N − 1) · 20 datagrams a second; most of them go to daemons that use them only
//! for Model B's ghost fit, X and the roster, where a report a far period old, extrapolated by
//! its velocity, does as well. So each daemon asks the peers it needs — its force's stencil
//! support (either model) and any vehicle near enough for separation ([`near`]) — for the full
//! rate ([`Needs`]), a request that holds for a lease and is renewed while needed; every report
//! goes to the peers holding a lease and, in turn, to a share of the others ([`Schedule`]), so
//! each of them hears one every `every` reports. A peer's staleness follows the rate it is sent
//! at: `mesh.stale_after_s` once its full-rate reports had time to start, the far threshold
//! otherwise. Pure: times in, slots out.

use crate::formation::Point;

/// The sender's side: the leases peers hold and the far peers' turn.
#[derive(Clone, Debug)]
pub struct Schedule {
    me: usize,
    every: u64,
    beat_every: u64,
    lease: f64,
    reports: u64,
    beats: u64,
    leased_until: Vec<f64>,
}

impl Schedule {
    /// `bots` slots, this daemon's `me`; far peers get every `every`-th report and every
    /// `beat_every`-th HEARTBEAT; a request holds for `lease` s.
    pub fn new(bots: usize, me: usize, every: u32, beat_every: u32, lease: f64) -> Self {
        Self {
            me,
            every: every.max(1) as u64,
            beat_every: beat_every.max(1) as u64,
            lease,
            reports: 0,
            beats: 0,
            leased_until: vec![f64::NEG_INFINITY; bots],
        }
    }

    /// Slot `slot` asked for the full rate at `now` (false: not a peer's slot).
    pub fn grant(&mut self, slot: usize, now: f64) -> bool {
        if slot == self.me || slot >= self.leased_until.len() {
            return false;
        }
        self.leased_until[slot] = now + self.lease;
        true
    }

    /// Whether `slot` holds a lease at `now`.
    pub fn leased(&self, slot: usize, now: f64) -> bool {
        self.leased_until.get(slot).is_some_and(|&u| now < u)
    }

    /// How many peers hold a lease at `now`.
    pub fn leases(&self, now: f64) -> usize {
        (0..self.leased_until.len()).filter(|&s| self.leased(s, now)).count()
    }

    /// The slots the report sent at `now` goes to: every lease holder, and the far peers whose
    /// turn it is (staggered by slot, so the far sends spread evenly over the reports).
    pub fn recipients(&mut self, now: f64) -> Vec<usize> {
        let k = self.reports;
        self.reports += 1;
        self.turn(now, k, self.every)
    }

    /// The slots the HEARTBEAT sent at `now` goes to, likewise: the lease holders (the peers
    /// whose Ω this daemon is in) every one, the others in turn.
    pub fn beat_recipients(&mut self, now: f64) -> Vec<usize> {
        let k = self.beats;
        self.beats += 1;
        self.turn(now, k, self.beat_every)
    }

    fn turn(&self, now: f64, k: u64, every: u64) -> Vec<usize> {
        (0..self.leased_until.len())
            .filter(|&s| s != self.me && (self.leased(s, now) || (k + s as u64) % every == 0))
            .collect()
    }
}

/// The receiver's side: which peers this daemon asked for the full rate, when to ask again, and
/// each peer's staleness threshold.
#[derive(Clone, Debug)]
pub struct Needs {
    me: usize,
    near_stale: f64,
    far_stale: f64,
    renew: f64,
    /// Since when each slot has been needed without a break (None: not needed).
    since: Vec<Option<f64>>,
    asked_at: Vec<f64>,
}

impl Needs {
    /// `near_stale` (`mesh.stale_after_s`) for a peer sending at the full rate, `far_stale`
    /// (`mesh.far.stale_after_s`) for the others; requests renewed every `lease` / 4.
    pub fn new(bots: usize, me: usize, near_stale: f64, far_stale: f64, lease: f64) -> Self {
        Self {
            me,
            near_stale,
            far_stale,
            renew: lease / 4.0,
            since: vec![None; bots],
            asked_at: vec![f64::NEG_INFINITY; bots],
        }
    }

    /// `needed[s]`: this daemon needs slot `s` at the full rate now. The slots to ask (newly
    /// needed, or due for renewal).
    pub fn update(&mut self, now: f64, needed: &[bool]) -> Vec<usize> {
        let mut ask = Vec::new();
        for s in 0..self.since.len() {
            let need = s != self.me && needed.get(s).copied().unwrap_or(false);
            if !need {
                self.since[s] = None;
                continue;
            }
            self.since[s].get_or_insert(now);
            if now - self.asked_at[s] >= self.renew {
                self.asked_at[s] = now;
                ask.push(s);
            }
        }
        ask
    }

    pub fn needed(&self, slot: usize) -> bool {
        self.since.get(slot).is_some_and(Option::is_some)
    }

    /// How old a report of `slot` may be at `now`: the full rate's threshold once the peer has
    /// been asked for `near_stale` (its full-rate reports have started by then, unless lost:
    /// then it is stale, as any peer whose reports stop), the far one otherwise.
    pub fn stale_after(&self, slot: usize, now: f64) -> f64 {
        match self.since.get(slot).copied().flatten() {
            Some(t) if now - t >= self.near_stale => self.near_stale,
            _ => self.far_stale,
        }
    }
}

/// Whether a peer at `rel` (its position minus ours) moving at `rel_vel` (its velocity minus
/// ours) is near: its distance, less what it closes at that speed in `horizon` s, is within
/// `range` m.
pub fn near(rel: Point<2>, rel_vel: Point<2>, range: f64, horizon: f64) -> bool {
    let d = rel.norm();
    let closing = if d > 0.0 { (-rel_vel.dot(&rel) / d).max(0.0) } else { 0.0 };
    d - closing * horizon <= range
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn far_peers_get_every_kth_report_and_lease_holders_every_one() {
        let mut s = Schedule::new(6, 0, 10, 4, 2.0);
        assert!(s.grant(3, 0.0));
        assert!(!s.grant(0, 0.0), "not to itself");
        let mut got = [0usize; 6];
        for k in 0..20 {
            for r in s.recipients(k as f64 * 0.05) {
                got[r] += 1;
            }
        }
        assert_eq!(got, [0, 2, 2, 20, 2, 2]);
        // The lease ran out at 2 s: slot 3 is a far peer again.
        let late: Vec<Vec<usize>> = (0..10).map(|k| s.recipients(2.0 + k as f64 * 0.05)).collect();
        assert_eq!(late.iter().filter(|r| r.contains(&3)).count(), 1);
        assert_eq!(s.leases(2.0), 0);
        let beats: Vec<Vec<usize>> = (0..4).map(|_| s.beat_recipients(2.0)).collect();
        assert_eq!(beats.concat().len(), 5, "a far peer gets every 4th heartbeat");
        s.grant(2, 2.0);
        assert_eq!((0..4).filter(|_| s.beat_recipients(2.1).contains(&2)).count(), 4);
    }

    #[test]
    fn a_needed_peer_is_asked_at_once_renewed_and_its_threshold_tightens_after_the_grace() {
        let mut n = Needs::new(4, 1, 0.5, 2.0, 2.0);
        let need = [true, false, false, true];
        assert_eq!(n.update(0.0, &need), vec![0, 3]);
        assert_eq!(n.stale_after(0, 0.2), 2.0, "its full-rate reports may not have started");
        assert_eq!(n.stale_after(0, 0.5), 0.5);
        assert_eq!(n.stale_after(2, 0.5), 2.0, "not needed: the far threshold");
        assert!(n.update(0.3, &need).is_empty());
        assert_eq!(n.update(0.5, &need), vec![0, 3], "renewed every lease / 4");
        assert_eq!(n.update(0.6, &[true, true, false, false]), Vec::<usize>::new(), "slot 1 is me");
        assert!(!n.needed(3));
        assert_eq!(n.stale_after(3, 0.6), 2.0, "no longer needed: relaxed at once");
        assert!(n.update(0.7, &need).is_empty(), "needed again within its lease: not asked again");
        assert_eq!(n.stale_after(3, 1.0), 2.0, "but the grace starts again");
        assert_eq!(n.update(1.0, &need), vec![0, 3]);
    }

    #[test]
    fn an_approaching_peer_is_near_before_it_is_close() {
        let at = |x: f64| Point::<2>::new(x, 0.0);
        assert!(near(at(9.0), at(0.0), 10.0, 1.0));
        assert!(!near(at(15.0), at(0.0), 10.0, 1.0));
        assert!(near(at(15.0), at(-6.0), 10.0, 1.0), "closing at 6 m/s");
        assert!(!near(at(15.0), at(6.0), 10.0, 1.0), "leaving");
        assert!(near(at(0.0), at(0.0), 0.0, 1.0));
    }

    proptest! {
        /// Whatever the leases, each peer gets at least one report in every `every` consecutive
        /// ones, and a lease holder every one; never this daemon.
        #[test]
        fn no_peer_waits_longer_than_a_far_period(
            bots in 2usize..40, me in 0usize..40, every in 1u32..15,
            grants in proptest::collection::vec((0usize..40, 0.0f64..5.0), 0..30),
        ) {
            let me = me % bots;
            let mut s = Schedule::new(bots, me, every, 1, 1.0);
            let mut last = vec![None::<usize>; bots];
            for k in 0..(4 * every as usize + 4) {
                let now = k as f64 * 0.05;
                for &(slot, at) in &grants {
                    if (at - now).abs() < 0.025 {
                        s.grant(slot % bots, now);
                    }
                }
                let leased: Vec<bool> = (0..bots).map(|p| s.leased(p, now)).collect();
                let r = s.recipients(now);
                prop_assert!(!r.contains(&me));
                for p in (0..bots).filter(|&p| p != me) {
                    if leased[p] {
                        prop_assert!(r.contains(&p));
                    }
                    if r.contains(&p) {
                        last[p] = Some(k);
                    }
                    let gap = k - last[p].unwrap_or(0);
                    prop_assert!(k < every as usize || gap < every as usize, "slot {p} waited {gap} reports");
                }
            }
        }

        /// The staleness threshold is always one of the two, and the full rate's only for a
        /// needed peer.
        #[test]
        fn the_threshold_is_the_far_one_unless_needed_for_the_grace(
            steps in proptest::collection::vec(proptest::collection::vec(any::<bool>(), 5), 1..40),
        ) {
            let mut n = Needs::new(5, 2, 0.5, 2.0, 2.0);
            for (k, need) in steps.iter().enumerate() {
                let now = k as f64 * 0.1;
                n.update(now, need);
                for (s, &needed) in need.iter().enumerate() {
                    let t = n.stale_after(s, now);
                    prop_assert!(t == 0.5 || t == 2.0);
                    if t == 0.5 {
                        prop_assert!(needed && s != 2);
                    }
                }
            }
        }
    }
}
