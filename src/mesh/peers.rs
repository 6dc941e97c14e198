//! The latest state of every roster member, as the mesh reported it. Pure: times are passed in
//! (seconds on the daemon's monotonic clock).

use std::collections::HashMap;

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
}

/// Counters of what was rejected, for status and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RejectCounts {
    pub unknown_system: u64,
    pub non_finite: u64,
    pub out_of_order: u64,
}

/// The peer table of one daemon.
#[derive(Clone, Debug)]
pub struct Peers<const D: usize> {
    slot_of: HashMap<u8, usize>,
    latest: Vec<Option<Report<D>>>,
    stale_after: f64,
    rejects: RejectCounts,
}

impl<const D: usize> Peers<D> {
    /// `roster[slot]` is the MAVLink system id flying that slot.
    pub fn new(roster: &[u8], stale_after: f64) -> Self {
        let slot_of = roster.iter().enumerate().map(|(s, &id)| (id, s)).collect();
        Self { slot_of, latest: vec![None; roster.len()], stale_after, rejects: RejectCounts::default() }
    }

    pub fn slot_of(&self, sysid: u8) -> Option<usize> {
        self.slot_of.get(&sysid).copied()
    }

    pub fn rejects(&self) -> RejectCounts {
        self.rejects
    }

    /// Takes a report if it is from the roster, finite and newer than the one held.
    pub fn update(&mut self, sysid: u8, report: Report<D>) -> Result<usize, Rejected> {
        let Some(slot) = self.slot_of(sysid) else {
            self.rejects.unknown_system += 1;
            return Err(Rejected::UnknownSystem { sysid });
        };
        let finite = report.position.iter().chain(report.velocity.iter()).all(|c| c.is_finite());
        if !finite || !report.measured_at.is_finite() {
            self.rejects.non_finite += 1;
            return Err(Rejected::NonFinite { sysid });
        }
        if self.latest[slot].is_some_and(|r| r.measured_at > report.measured_at) {
            self.rejects.out_of_order += 1;
            return Err(Rejected::OutOfOrder { sysid });
        }
        self.latest[slot] = Some(report);
        Ok(slot)
    }

    /// The latest report of a slot if it is not stale at `now`.
    pub fn fresh(&self, slot: usize, now: f64) -> Option<&Report<D>> {
        self.latest[slot].as_ref().filter(|r| now - r.measured_at <= self.stale_after)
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

    /// Slots that have been heard but are now stale.
    pub fn stale(&self, now: f64) -> Vec<usize> {
        (0..self.latest.len()).filter(|&s| self.latest[s].is_some() && self.fresh(s, now).is_none()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rep(x: f64, vx: f64, t: f64) -> Report<2> {
        Report { position: Point::<2>::new(x, 0.0), velocity: Point::<2>::new(vx, 0.0), measured_at: t }
    }

    #[test]
    fn extrapolates_fresh_reports_and_drops_stale_ones() {
        let mut p = Peers::<2>::new(&[1, 2, 3], 0.5);
        p.update(1, rep(0.0, 2.0, 10.0)).unwrap();
        p.update(3, rep(5.0, 0.0, 9.0)).unwrap();
        let at = p.positions_at(10.25);
        assert_eq!(at[0], Some(Point::<2>::new(0.5, 0.0)));
        assert_eq!(at[1], None, "never heard");
        assert_eq!(at[2], None, "1.25 s old > 0.5 s");
        assert_eq!(p.stale(10.25), vec![2]);
    }

    #[test]
    fn unknown_ids_nan_and_old_reports_change_nothing_and_are_counted() {
        let mut p = Peers::<2>::new(&[1, 2], 1.0);
        p.update(2, rep(1.0, 0.0, 5.0)).unwrap();
        assert_eq!(p.update(9, rep(0.0, 0.0, 6.0)), Err(Rejected::UnknownSystem { sysid: 9 }));
        assert_eq!(p.update(2, rep(f64::NAN, 0.0, 6.0)), Err(Rejected::NonFinite { sysid: 2 }));
        assert_eq!(p.update(2, rep(7.0, 0.0, 4.0)), Err(Rejected::OutOfOrder { sysid: 2 }));
        assert_eq!(p.positions_at(5.0)[1], Some(Point::<2>::new(1.0, 0.0)));
        assert_eq!(p.rejects(), RejectCounts { unknown_system: 1, non_finite: 1, out_of_order: 1 });
    }
}
