//! MAVLink 2 signing's replay policy, ours rather than the `mavlink` crate's (whose signature
//! code we use): the crate trusts any new signing stream whose timestamp is less than a minute
//! old and forgets everything at restart, so a captured `land` could be replayed to a daemon
//! restarted seconds later. Here a new stream (link id, system, component) is taken only with
//! a timestamp within [`DEFAULT_WINDOW_S`] of our own clock, every stream's timestamp must
//! grow, and the last accepted timestamps are persisted ([`GuardState`]) so a restarted daemon
//! refuses what it accepted before. Timestamps are the standard's: units of 10 µs since
//! 2015-01-01 00:00 UTC (wall clock). Pure: the wall time is passed in.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// 2015-01-01 00:00:00 UTC, in UNIX seconds.
const EPOCH_2015: f64 = 1_420_070_400.0;
/// How far from our clock a new stream's timestamp may be, s.
pub const DEFAULT_WINDOW_S: f64 = 5.0;
/// Streams remembered; the least recently used is forgotten beyond this.
pub const MAX_STREAMS: usize = 1024;

/// A signing timestamp (10 µs since 2015) of a UNIX time.
pub fn timestamp(unix_s: f64) -> u64 {
    ((unix_s - EPOCH_2015).max(0.0) * 1e5) as u64
}

/// (link id, system id, component id): one sender's stream.
pub type Stream = (u8, u8, u8);

#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
pub enum Refusal {
    #[error("timestamp not newer than the stream's last one (a replay)")]
    Replay,
    #[error("a new signing stream whose timestamp is not within the window of our clock")]
    OutsideWindow,
}

/// The accepted timestamps of every stream heard.
#[derive(Clone, Debug)]
pub struct ReplayGuard {
    window: u64,
    streams: HashMap<Stream, u64>,
    changed: bool,
}

/// What is persisted between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardState {
    /// [link id, system id, component id, last timestamp].
    pub streams: Vec<(u8, u8, u8, u64)>,
}

impl ReplayGuard {
    pub fn new(window_s: f64) -> Self {
        Self { window: (window_s * 1e5) as u64, streams: HashMap::new(), changed: false }
    }

    pub fn from_state(window_s: f64, state: &GuardState) -> Self {
        let mut g = Self::new(window_s);
        g.streams = state.streams.iter().map(|&(l, s, c, t)| ((l, s, c), t)).collect();
        g
    }

    pub fn state(&self) -> GuardState {
        let mut streams: Vec<_> = self.streams.iter().map(|(&(l, s, c), &t)| (l, s, c, t)).collect();
        streams.sort_unstable();
        GuardState { streams }
    }

    /// Whether something was accepted since the last call (then it is worth saving).
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    /// Whether a frame with a valid signature and this timestamp may be taken at `now`.
    pub fn check(&self, stream: Stream, ts: u64, now: u64) -> Result<(), Refusal> {
        if ts > now.saturating_add(self.window) {
            return Err(Refusal::OutsideWindow);
        }
        match self.streams.get(&stream) {
            Some(&last) if ts <= last => Err(Refusal::Replay),
            Some(_) => Ok(()),
            None if ts.saturating_add(self.window) < now => Err(Refusal::OutsideWindow),
            None => Ok(()),
        }
    }

    /// Records a frame that passed [`Self::check`] and its signature.
    pub fn accept(&mut self, stream: Stream, ts: u64) {
        if self.streams.len() >= MAX_STREAMS && !self.streams.contains_key(&stream) {
            if let Some(oldest) = self.streams.iter().min_by_key(|(_, t)| **t).map(|(k, _)| *k) {
                self.streams.remove(&oldest);
            }
        }
        self.streams.insert(stream, ts);
        self.changed = true;
    }
}

/// The outgoing side: strictly increasing timestamps from the wall clock.
#[derive(Clone, Debug)]
pub struct Stamper {
    last: u64,
}

impl Stamper {
    pub fn new() -> Self {
        Self { last: 0 }
    }

    pub fn next(&mut self, now: u64) -> u64 {
        self.last = now.max(self.last + 1);
        self.last
    }
}

impl Default for Stamper {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const NOW: f64 = 1_765_000_000.0;

    #[test]
    fn timestamps_count_ten_microseconds_since_2015() {
        assert_eq!(timestamp(EPOCH_2015 + 1.0), 100_000);
        assert_eq!(timestamp(0.0), 0);
    }

    #[test]
    fn a_new_stream_must_be_near_our_clock_and_then_only_grow() {
        let mut g = ReplayGuard::new(5.0);
        let now = timestamp(NOW);
        let s = (0, 3, 191);
        assert_eq!(g.check(s, timestamp(NOW - 10.0), now), Err(Refusal::OutsideWindow), "captured 10 s ago");
        assert_eq!(g.check(s, timestamp(NOW + 10.0), now), Err(Refusal::OutsideWindow), "from the future");
        assert_eq!(g.check(s, timestamp(NOW - 1.0), now), Ok(()));
        g.accept(s, timestamp(NOW - 1.0));
        assert_eq!(g.check(s, timestamp(NOW - 1.0), now), Err(Refusal::Replay));
        assert_eq!(g.check(s, timestamp(NOW - 1.0) + 1, now), Ok(()));
        assert!(g.take_changed() && !g.take_changed());
    }

    #[test]
    fn a_restarted_guard_refuses_what_it_accepted_before() {
        let mut g = ReplayGuard::new(5.0);
        let s = (7, 255, 190);
        let land = timestamp(NOW);
        g.accept(s, land);
        let restarted = ReplayGuard::from_state(5.0, &g.state());
        assert_eq!(restarted.check(s, land, timestamp(NOW + 2.0)), Err(Refusal::Replay));
        let forgetful = ReplayGuard::new(5.0);
        assert_eq!(forgetful.check(s, land, timestamp(NOW + 2.0)), Ok(()), "why the state is persisted");
        assert_eq!(forgetful.check(s, land, timestamp(NOW + 10.0)), Err(Refusal::OutsideWindow));
    }

    #[test]
    fn the_stream_table_is_bounded() {
        let mut g = ReplayGuard::new(5.0);
        for i in 0..(MAX_STREAMS + 10) {
            g.accept(((i >> 8) as u8, i as u8, 1), i as u64 + 1);
        }
        assert_eq!(g.state().streams.len(), MAX_STREAMS);
    }

    #[test]
    fn stamps_increase_even_when_the_clock_does_not() {
        let mut s = Stamper::new();
        assert_eq!((s.next(10), s.next(10), s.next(5), s.next(100)), (10, 11, 12, 100));
    }
}
