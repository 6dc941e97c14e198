//! MAVLink 2 signing's replay policy, ours rather than the `mavlink` crate's (whose signature
//! code we use): the crate trusts any new signing stream whose timestamp is less than a minute
//! old and forgets everything at restart, so a captured `land` could be replayed to a daemon
//! restarted seconds later. Here a new stream (link id, system, component) is taken only with
//! a timestamp within [`DEFAULT_WINDOW_S`] of our own clock, and the last accepted timestamps
//! are persisted ([`GuardState`]) so a restarted daemon refuses what it accepted before.
//! Timestamps are the standard's: units of 10 µs since 2015-01-01 00:00 UTC (wall clock).
//!
//! The standard asks every stream's timestamps to grow; a radio (or UDP through a router)
//! reorders, and "strictly newer than the last" then drops every overtaken frame (40 % at
//! 0–200 ms jitter, issue 28). So each stream keeps, as IPsec's and DTLS's anti-replay windows
//! do, the set of timestamps it accepted within a window below its newest: a frame is taken
//! once if it is newer than the newest, or older but inside the window and not seen; below
//! the window it is refused. The window is the last [`Reorder::frames`] accepted timestamps
//! and at most [`Reorder::span_s`] below the newest (timestamps are sparse — 5 000 units
//! between 20 Hz reports — so the "bitmap" is a sorted list of the accepted ones). Pure: the
//! wall time is passed in.

use std::collections::{HashMap, VecDeque};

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
    #[error("timestamp already accepted on this stream (a replay)")]
    Replay,
    #[error("timestamp below the stream's reorder window (a replay, or a frame delayed too long)")]
    BelowWindow,
    #[error("a new signing stream whose timestamp is not within the window of our clock")]
    OutsideWindow,
}

/// The reorder window of every stream (`mesh.reorder_frames`, `mesh.reorder_window_s`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reorder {
    /// Accepted timestamps remembered below the newest; 0: strictly increasing (the standard).
    pub frames: usize,
    /// How far below the newest a frame may still be taken, s.
    pub span_s: f64,
}

impl Default for Reorder {
    fn default() -> Self {
        Self { frames: 64, span_s: 0.5 }
    }
}

/// One stream: every timestamp ≤ `floor` is refused, and so is every one in `seen`; `seen`
/// holds the accepted timestamps above `floor`, ascending (its last is the newest accepted).
/// A sorted ring rather than a tree: frames arrive nearly in order, so an insert is at or near
/// the back, and once its capacity has grown to the window it never allocates again.
#[derive(Clone, Debug, PartialEq)]
struct Window {
    floor: u64,
    seen: VecDeque<u64>,
}

impl Window {
    fn newest(&self) -> u64 {
        self.seen.back().copied().unwrap_or(self.floor)
    }

    fn contains(&self, ts: u64) -> bool {
        self.seen.binary_search(&ts).is_ok()
    }

    fn insert(&mut self, ts: u64) {
        if let Err(at) = self.seen.binary_search(&ts) {
            self.seen.insert(at, ts);
        }
    }
}

/// The accepted timestamps of every stream heard.
#[derive(Clone, Debug)]
pub struct ReplayGuard {
    window: u64,
    reorder: Reorder,
    streams: HashMap<Stream, Window>,
    changed: bool,
}

/// What is persisted between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GuardState {
    /// [link id, system id, component id, newest accepted timestamp]: a restarted guard
    /// refuses everything up to it (the reorder window is not kept: losing it costs only the
    /// frames overtaken at the moment of the restart).
    pub streams: Vec<(u8, u8, u8, u64)>,
}

impl ReplayGuard {
    pub fn new(window_s: f64) -> Self {
        Self { window: (window_s * 1e5) as u64, reorder: Reorder::default(), streams: HashMap::new(), changed: false }
    }

    pub fn from_state(window_s: f64, state: &GuardState) -> Self {
        let mut g = Self::new(window_s);
        g.streams =
            state.streams.iter().map(|&(l, s, c, t)| ((l, s, c), Window { floor: t, seen: VecDeque::new() })).collect();
        g
    }

    pub fn with_reorder(mut self, reorder: Reorder) -> Self {
        self.reorder = reorder;
        self
    }

    pub fn state(&self) -> GuardState {
        let mut streams: Vec<_> = self.streams.iter().map(|(&(l, s, c), w)| (l, s, c, w.newest())).collect();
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
            Some(w) if ts <= w.floor => Err(Refusal::BelowWindow),
            Some(w) if w.contains(ts) => Err(Refusal::Replay),
            Some(_) => Ok(()),
            None if ts.saturating_add(self.window) < now => Err(Refusal::OutsideWindow),
            None => Ok(()),
        }
    }

    /// Records a frame that passed [`Self::check`] and its signature.
    pub fn accept(&mut self, stream: Stream, ts: u64) {
        if self.streams.len() >= MAX_STREAMS && !self.streams.contains_key(&stream) {
            if let Some(oldest) = self.streams.iter().min_by_key(|(_, w)| w.newest()).map(|(k, _)| *k) {
                self.streams.remove(&oldest);
            }
        }
        let w = self.streams.entry(stream).or_insert_with(|| Window { floor: 0, seen: VecDeque::new() });
        w.insert(ts);
        let span = (self.reorder.span_s * 1e5) as u64;
        w.floor = w.floor.max(w.newest().saturating_sub(span));
        // Everything at or below the floor is refused by it: forget it, then keep the newest
        // `frames` (the floor is then the next older accepted one; with 0 frames, the newest:
        // strictly increasing, as the standard).
        while w.seen.front().is_some_and(|&low| low <= w.floor) {
            w.seen.pop_front();
        }
        while w.seen.len() > self.reorder.frames {
            if let Some(low) = w.seen.pop_front() {
                w.floor = low;
            }
        }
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
        assert_eq!(g.check(s, timestamp(NOW - 1.1), now), Ok(()), "overtaken, inside the reorder window");
        assert_eq!(g.check(s, timestamp(NOW - 1.6), now), Err(Refusal::BelowWindow), "0.6 s below the newest");
        assert!(g.take_changed() && !g.take_changed());
    }

    #[test]
    fn a_restarted_guard_refuses_what_it_accepted_before() {
        let mut g = ReplayGuard::new(5.0);
        let s = (7, 255, 190);
        let land = timestamp(NOW);
        g.accept(s, land);
        let restarted = ReplayGuard::from_state(5.0, &g.state());
        assert_eq!(restarted.check(s, land, timestamp(NOW + 2.0)), Err(Refusal::BelowWindow));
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
    fn zero_frames_is_the_standards_strictly_increasing_rule() {
        let mut g = ReplayGuard::new(5.0).with_reorder(Reorder { frames: 0, span_s: 0.5 });
        let (s, now) = ((0, 2, 191), timestamp(NOW));
        g.accept(s, now);
        assert_eq!(g.check(s, now - 1, now), Err(Refusal::BelowWindow));
        assert_eq!(g.check(s, now, now), Err(Refusal::BelowWindow));
        assert_eq!(g.check(s, now + 1, now), Ok(()));
    }

    /// A sender's stamps (20 Hz, one stream) and a delivery order: each frame delayed by
    /// `delay[i]` (10 µs units), delivered in arrival order.
    fn delivered(delay: &[u64]) -> Vec<u64> {
        let t0 = timestamp(NOW);
        let mut arrivals: Vec<(u64, u64)> =
            delay.iter().enumerate().map(|(i, d)| (t0 + 5_000 * i as u64 + d, t0 + 5_000 * i as u64)).collect();
        arrivals.sort_unstable();
        arrivals.into_iter().map(|(_, ts)| ts).collect()
    }

    proptest::proptest! {
        /// Whatever arrives in whatever order, with any window: no timestamp is taken twice,
        /// and a restarted guard takes none of those taken before.
        #[test]
        fn nothing_is_taken_twice(
            stamps in proptest::collection::vec(0u64..200_000, 1..300),
            frames in 0usize..80,
            span in 0.0f64..3.0,
        ) {
            let mut g = ReplayGuard::new(5.0).with_reorder(Reorder { frames, span_s: span });
            let s = (1, 2, 3);
            let now = 200_000;
            let mut taken = std::collections::HashSet::new();
            for &ts in &stamps {
                if g.check(s, ts, now).is_ok() {
                    proptest::prop_assert!(taken.insert(ts), "{} taken twice", ts);
                    g.accept(s, ts);
                }
                let w = &g.streams[&s];
                proptest::prop_assert!(w.seen.len() <= frames, "the window holds at most W timestamps");
                proptest::prop_assert!(w.seen.iter().all(|&t| t > w.floor));
            }
            let restarted = ReplayGuard::from_state(5.0, &g.state());
            for &ts in &taken {
                proptest::prop_assert!(restarted.check(s, ts, now).is_err());
            }
        }

        /// Reordering by less than the window (in frames and in time) loses nothing.
        #[test]
        fn reordering_inside_the_window_loses_nothing(
            delay in proptest::collection::vec(0u64..20_000, 1..400),
        ) {
            // 0–200 ms at 20 Hz overtakes at most 4 frames: W = 64 and 0.5 s hold it.
            let mut g = ReplayGuard::new(5.0);
            let s = (0, 4, 191);
            let order = delivered(&delay);
            for &ts in &order {
                proptest::prop_assert_eq!(g.check(s, ts, ts + 20_000), Ok(()));
                g.accept(s, ts);
            }
        }
    }

    #[test]
    fn the_strict_rule_drops_a_third_under_the_same_reordering() {
        // Why the window (issue 28): U[0, 200 ms] delays at 20 Hz, the strict rule against W = 64.
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let delay: Vec<u64> = (0..4000)
            .map(|_| {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                rng % 20_001
            })
            .collect();
        let lost = |reorder| {
            let mut g = ReplayGuard::new(5.0).with_reorder(reorder);
            let order = delivered(&delay);
            let n = order.len();
            let taken = order
                .into_iter()
                .filter(|&ts| {
                    let ok = g.check((0, 1, 1), ts, ts + 20_000).is_ok();
                    if ok {
                        g.accept((0, 1, 1), ts);
                    }
                    ok
                })
                .count();
            1.0 - taken as f64 / n as f64
        };
        let strict = lost(Reorder { frames: 0, span_s: 0.5 });
        let windowed = lost(Reorder::default());
        eprintln!(
            "U[0, 200 ms] at 20 Hz, 4000 frames: strict rule lost {:.1} %, W = 64 / 0.5 s lost {:.1} %",
            100.0 * strict,
            100.0 * windowed
        );
        assert!(strict > 0.3, "the strict rule lost only {strict}");
        assert_eq!(windowed, 0.0);
    }

    #[test]
    fn stamps_increase_even_when_the_clock_does_not() {
        let mut s = Stamper::new();
        assert_eq!((s.next(10), s.next(10), s.next(5), s.next(100)), (10, 11, 12, 100));
    }
}
