//! Message streams of one link: which message ids are sent at which interval, changed with
//! MAV_CMD_SET_MESSAGE_INTERVAL (interval in µs; −1 off, 0 the default). Pure.

/// One stream.
#[derive(Clone, Debug, PartialEq)]
struct Stream {
    id: u32,
    default: Option<f64>,
    interval: Option<f64>,
    next: f64,
}

/// The streams of one link.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StreamSet {
    streams: Vec<Stream>,
}

/// Interval from a rate in Hz (0 Hz = off).
fn interval(rate_hz: f64) -> Option<f64> {
    (rate_hz > 0.0).then(|| 1.0 / rate_hz)
}

impl StreamSet {
    /// Streams with default rates `(message id, Hz)`.
    pub fn new(defaults: &[(u32, f64)]) -> Self {
        let streams = defaults
            .iter()
            .map(|&(id, hz)| Stream { id, default: interval(hz), interval: interval(hz), next: 0.0 })
            .collect();
        Self { streams }
    }

    /// Sets the rate of a known or new stream in Hz (0 = off).
    pub fn set_rate(&mut self, id: u32, hz: f64, now: f64) {
        self.set(id, interval(hz), now);
    }

    fn set(&mut self, id: u32, iv: Option<f64>, now: f64) {
        match self.streams.iter_mut().find(|s| s.id == id) {
            Some(s) => {
                s.interval = iv;
                s.next = now;
            }
            None => self.streams.push(Stream { id, default: None, interval: iv, next: now }),
        }
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL semantics: `us` −1 disables, 0 restores the default, >0 sets.
    /// Returns false for a value the protocol does not define.
    pub fn set_interval_us(&mut self, id: u32, us: f32, now: f64) -> bool {
        if !us.is_finite() || us < -1.0 {
            return false;
        }
        if us == -1.0 {
            self.set(id, None, now);
        } else if us == 0.0 {
            let d = self.streams.iter().find(|s| s.id == id).and_then(|s| s.default);
            self.set(id, d, now);
        } else if us > 0.0 {
            self.set(id, Some(us as f64 * 1e-6), now);
        } else {
            return false;
        }
        true
    }

    /// The current interval of `id` in µs (−1 when off), as MESSAGE_INTERVAL reports it.
    pub fn interval_us(&self, id: u32) -> i32 {
        self.streams.iter().find(|s| s.id == id).and_then(|s| s.interval).map_or(-1, |iv| (iv * 1e6).round() as i32)
    }

    /// Appends to `out` the ids due at `now` and schedules their next time.
    pub fn due(&mut self, now: f64, out: &mut Vec<u32>) {
        for s in &mut self.streams {
            if let Some(iv) = s.interval {
                if now + 1e-9 >= s.next {
                    out.push(s.id);
                    // Keep the phase; after a long gap, do not burst.
                    s.next += iv;
                    if s.next < now {
                        s.next = now + iv;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(set: &mut StreamSet, id: u32, t_end: f64, dt: f64) -> usize {
        let mut out = Vec::new();
        let mut n = 0;
        let steps = (t_end / dt).round() as usize;
        for k in 0..steps {
            out.clear();
            set.due(k as f64 * dt, &mut out);
            n += out.iter().filter(|&&i| i == id).count();
        }
        n
    }

    #[test]
    fn rates_follow_defaults_and_set_message_interval() {
        let mut s = StreamSet::new(&[(0, 1.0), (32, 30.0)]);
        assert_eq!(count(&mut s, 32, 10.0, 0.004), 300);
        assert!(s.set_interval_us(32, 20_000.0, 10.0));
        assert_eq!(s.interval_us(32), 20_000);
        let mut s2 = s.clone();
        // 50 Hz from t = 10 s.
        let mut out = Vec::new();
        let mut n = 0;
        for k in 2500..5000 {
            out.clear();
            s2.due(k as f64 * 0.004, &mut out);
            n += out.iter().filter(|&&i| i == 32).count();
        }
        assert_eq!(n, 500);
        assert!(s.set_interval_us(32, -1.0, 0.0));
        assert_eq!(s.interval_us(32), -1);
        assert!(s.set_interval_us(32, 0.0, 0.0));
        assert_eq!(s.interval_us(32), 33_333);
        assert!(!s.set_interval_us(32, -5.0, 0.0));
        assert_eq!(count(&mut StreamSet::new(&[(0, 1.0)]), 0, 10.0, 0.004), 10);
    }
}
