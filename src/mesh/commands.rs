//! At-most-once commands. Each daemon remembers the (origin, id) of the last [`CAPACITY`]
//! commands it took, with the answer it gave: a copy (a relay, a ground station's retry) gets
//! the same answer and is neither executed nor relayed again, however many daemons pass it on
//! and in whatever order — a command crosses each mesh link at most twice, so no set of
//! commands can circulate. A token bucket bounds how many new commands a daemon relays per
//! second, so a flood of distinct ids is not multiplied by the swarm's size. Ids a daemon
//! derived from a bare command's frame sequence byte ([`FRAME_IDS`]…) come back whenever that
//! byte wraps (every 256 frames of the sender's), so they are remembered for
//! [`FRAME_ID_MEMORY_S`] only: long enough for every relay and retry of one click, short
//! enough that the next click with the same byte is a new command. Pure: `now` is passed in.

use std::collections::{HashMap, VecDeque};

use super::protocol::{CommandKey, FRAME_IDS};

/// Seconds a frame-derived command id is remembered.
pub const FRAME_ID_MEMORY_S: f64 = 10.0;

/// Commands remembered (≈ 10 minutes of a ground station retrying every 300 ms).
pub const CAPACITY: usize = 2048;
/// New commands relayed per second, sustained, and in a burst.
pub const RELAY_RATE: f64 = 10.0;
pub const RELAY_BURST: f64 = 20.0;

/// The recent commands of one daemon.
#[derive(Clone, Debug, Default)]
pub struct Recent {
    order: VecDeque<CommandKey>,
    /// The answer given and when the command was taken.
    answers: HashMap<CommandKey, (bool, f64)>,
}

impl Recent {
    /// The answer given to this command, if it was taken before (a frame-derived id: within
    /// the last [`FRAME_ID_MEMORY_S`]).
    pub fn answer(&self, key: &CommandKey, now: f64) -> Option<bool> {
        let &(answer, at) = self.answers.get(key)?;
        (key.id < FRAME_IDS || now - at <= FRAME_ID_MEMORY_S).then_some(answer)
    }

    /// Remembers a command taken at `now`; the oldest is forgotten beyond [`CAPACITY`].
    pub fn remember(&mut self, key: CommandKey, accepted: bool, now: f64) {
        if self.answers.insert(key, (accepted, now)).is_none() {
            self.order.push_back(key);
        }
        while self.order.len() > CAPACITY {
            if let Some(old) = self.order.pop_front() {
                self.answers.remove(&old);
            }
        }
    }

    pub fn len(&self) -> usize {
        self.order.len()
    }

    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }
}

/// A token bucket: `take` succeeds at most `rate` times a second on average, `burst` at once.
#[derive(Clone, Debug)]
pub struct Budget {
    rate: f64,
    burst: f64,
    tokens: f64,
    at: f64,
}

impl Budget {
    pub fn new(rate: f64, burst: f64) -> Self {
        Self { rate, burst, tokens: burst, at: f64::NEG_INFINITY }
    }

    pub fn relays() -> Self {
        Self::new(RELAY_RATE, RELAY_BURST)
    }

    /// When `take` was last asked (−∞: never).
    pub fn last_asked(&self) -> f64 {
        self.at
    }

    pub fn take(&mut self, now: f64) -> bool {
        let refill = if self.at.is_finite() { (now - self.at).max(0.0) * self.rate } else { self.burst };
        self.tokens = (self.tokens + refill).min(self.burst);
        self.at = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(origin: u8, id: u16) -> CommandKey {
        CommandKey { origin, id }
    }

    #[test]
    fn a_command_is_answered_the_same_way_every_time_and_the_set_is_bounded() {
        let mut r = Recent::default();
        r.remember(key(255, 1), true, 0.0);
        r.remember(key(255, 2), false, 0.0);
        r.remember(key(255, 1), true, 0.0);
        assert_eq!(
            (r.answer(&key(255, 1), 1e6), r.answer(&key(255, 2), 1e6), r.answer(&key(254, 1), 0.0)),
            (Some(true), Some(false), None)
        );
        for id in 0..(CAPACITY as u16 + 100) {
            r.remember(key(7, id), true, 0.0);
        }
        assert_eq!(r.len(), CAPACITY);
        assert_eq!(r.answer(&key(255, 1), 0.0), None, "the oldest are forgotten first");
        assert_eq!(r.answer(&key(7, CAPACITY as u16 + 99), 0.0), Some(true));
    }

    /// A GCS's bare clicks take their id from the frame's sequence byte, which wraps: the same
    /// id seconds later is a retry or a relay, minutes later it is a new click.
    #[test]
    fn frame_derived_ids_are_remembered_for_a_while_only() {
        let mut r = Recent::default();
        let click = key(255, FRAME_IDS | 7);
        r.remember(click, true, 100.0);
        assert_eq!(r.answer(&click, 100.0 + FRAME_ID_MEMORY_S), Some(true), "a relay or retry of the click");
        assert_eq!(r.answer(&click, 100.0 + FRAME_ID_MEMORY_S + 0.1), None, "the next click with that byte");
        r.remember(click, false, 400.0);
        assert_eq!(r.answer(&click, 401.0), Some(false), "remembered again from the new click");
        assert_eq!(r.len(), 1);
        let explicit = key(255, FRAME_IDS - 1);
        r.remember(explicit, true, 0.0);
        assert_eq!(r.answer(&explicit, 1e6), Some(true), "explicit ids are remembered for good");
    }

    #[test]
    fn the_relay_budget_allows_a_burst_then_the_rate() {
        let mut b = Budget::new(10.0, 20.0);
        let burst = (0..100).filter(|_| b.take(0.0)).count();
        assert_eq!(burst, 20);
        let later = (0..100).filter(|k| b.take(1.0 + *k as f64 * 1e-3)).count();
        assert!((10..=11).contains(&later), "{later} in 0.1 s after one second's refill");
    }
}
