//! Sense-to-setpoint latency of the live loop: from the moment a LOCAL_POSITION_NED datagram is
//! read off the autopilot link to the moment the setpoint computed from it has been written to
//! the link. The last [`WINDOW`] samples are kept; quantiles are taken over them.

use serde::Serialize;

/// Samples kept (about 80 s at 50 Hz).
pub const WINDOW: usize = 4096;

/// A window of latency samples, µs.
#[derive(Clone, Debug, Default)]
pub struct Latency {
    samples: Vec<f64>,
    next: usize,
    count: u64,
    max: f64,
}

/// What the stats file reports.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct LatencySummary {
    /// Samples since start.
    pub count: u64,
    /// Over the last `WINDOW` samples, µs.
    pub p50_us: f64,
    pub p99_us: f64,
    /// Since start, µs.
    pub max_us: f64,
}

impl Latency {
    pub fn record(&mut self, us: f64) {
        if !us.is_finite() || us < 0.0 {
            return;
        }
        if self.samples.len() < WINDOW {
            self.samples.push(us);
        } else {
            self.samples[self.next] = us;
        }
        self.next = (self.next + 1) % WINDOW;
        self.count += 1;
        self.max = self.max.max(us);
    }

    pub fn summary(&self) -> LatencySummary {
        let mut s = self.samples.clone();
        s.sort_by(f64::total_cmp);
        // Nearest-rank quantile.
        let q =
            |p: f64| if s.is_empty() { 0.0 } else { s[((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1] };
        LatencySummary { count: self.count, p50_us: q(0.50), p99_us: q(0.99), max_us: self.max }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_nearest_rank_over_the_window() {
        let mut l = Latency::default();
        for i in 1..=100 {
            l.record(i as f64);
        }
        let s = l.summary();
        assert_eq!((s.count, s.p50_us, s.p99_us, s.max_us), (100, 50.0, 99.0, 100.0));
        // The window forgets old samples but the count and the max do not.
        for _ in 0..WINDOW {
            l.record(7.0);
        }
        let s = l.summary();
        assert_eq!((s.count, s.p50_us, s.p99_us, s.max_us), (100 + WINDOW as u64, 7.0, 7.0, 100.0));
        l.record(f64::NAN);
        assert_eq!(l.summary().count, 100 + WINDOW as u64, "NaN is not a sample");
    }
}
