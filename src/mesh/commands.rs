//! At-most-once commands. Each daemon remembers the (origin, id) of the last [`CAPACITY`]
//! commands it took, with the answer it gave: a copy (a relay, a ground station's retry) gets
//! the same answer and is neither executed nor relayed again, however many daemons pass it on
//! and in whatever order — a command crosses each mesh link at most twice, so no set of
//! commands can circulate. A token bucket bounds how many new commands a daemon relays per
//! second, so a flood of distinct ids is not multiplied by the swarm's size. Pure: `now` is
//! passed in.

use std::collections::{HashMap, VecDeque};

use super::protocol::CommandKey;

/// Commands remembered (≈ 10 minutes of a ground station retrying every 300 ms).
pub const CAPACITY: usize = 2048;
/// New commands relayed per second, sustained, and in a burst.
pub const RELAY_RATE: f64 = 10.0;
pub const RELAY_BURST: f64 = 20.0;

/// The recent commands of one daemon.
#[derive(Clone, Debug, Default)]
pub struct Recent {
    order: VecDeque<CommandKey>,
    answers: HashMap<CommandKey, bool>,
}

impl Recent {
    /// The answer given to this command, if it was taken before.
    pub fn answer(&self, key: &CommandKey) -> Option<bool> {
        self.answers.get(key).copied()
    }

    /// Remembers a command taken now; the oldest is forgotten beyond [`CAPACITY`].
    pub fn remember(&mut self, key: CommandKey, accepted: bool) {
        if self.answers.insert(key, accepted).is_none() {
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
        r.remember(key(255, 1), true);
        r.remember(key(255, 2), false);
        r.remember(key(255, 1), true);
        assert_eq!(
            (r.answer(&key(255, 1)), r.answer(&key(255, 2)), r.answer(&key(254, 1))),
            (Some(true), Some(false), None)
        );
        for id in 0..(CAPACITY as u16 + 100) {
            r.remember(key(7, id), true);
        }
        assert_eq!(r.len(), CAPACITY);
        assert_eq!(r.answer(&key(255, 1)), None, "the oldest are forgotten first");
        assert_eq!(r.answer(&key(7, CAPACITY as u16 + 99)), Some(true));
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
