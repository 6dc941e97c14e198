//! The daemon's time on the autopilot's clock (`fcu.clock = "autopilot"`). A lock-stepped
//! simulator runs its autopilot slower than the wall clock (many vehicles on few cores),
//! faster (ArduPilot's `--speedup`) or not at all (paused); the daemon then paces its control
//! tick, ages its neighbours' reports and dates its own on the autopilot's boot clock instead
//! of the host's. Pure: the autopilot's `time_boot_ms` and the host's time come in, the
//! daemon's `now` comes out.
//!
//! - Before the first sample the daemon runs on the host's time (it must greet the autopilot
//!   and ask for its streams before any time comes).
//! - From the first sample on, `now` = offset + the autopilot's time, the offset chosen so
//!   that `now` carries on from where the host's time had brought it: it never jumps.
//! - `now` moves only when a newer sample comes. A paused autopilot stops the daemon's time,
//!   so no control tick, watchdog or timeout happens until it moves again: no setpoints are
//!   sent while it stands still, and no neighbour goes stale during a world-wide pause.
//! - A sample more than [`RESTART_MS`] older than the newest is a restart (the autopilot
//!   rebooted, or its 32-bit millisecond counter wrapped after 49.7 days): the clock re-syncs
//!   (a new offset, `now` carries on, never backwards) and says so, so that the shell resets
//!   the autopilot session. An older sample within [`RESTART_MS`] is held (no change): two
//!   messages' stamps may be taken at slightly different instants.

/// Backwards by more than this is a restart, not stamp jitter, ms.
pub const RESTART_MS: u32 = 1_000;
/// A secondary source (SYSTEM_TIME) moves the clock only when this far ahead of the newest
/// sample, ms: while LOCAL_POSITION_NED streams, its stamps alone set the time (SYSTEM_TIME's,
/// taken at another instant, would make the next positions look old and cost control ticks);
/// when positions stop, SYSTEM_TIME keeps the time (and the watchdog and status) going.
pub const SECONDARY_AHEAD_MS: u32 = 500;
/// Host seconds without a newer sample after which the autopilot's time counts as stopped.
pub const STALL_S: f64 = 1.0;

/// Which message a sample came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// LOCAL_POSITION_NED: the stream the daemon asks for at the control rate.
    Position,
    /// SYSTEM_TIME (1 Hz from PX4; ArduPilot's EXTRA3 stream group).
    SystemTime,
}

/// What a sample did to the clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// The first sample: the clock follows the autopilot from now on.
    Synced,
    /// Newer: the daemon's time moved.
    Advanced,
    /// Not newer (a repeat, jitter, a secondary source not far enough ahead): nothing changed.
    Held,
    /// Far older than the newest: the autopilot restarted; the clock re-synced.
    Restarted { from_ms: u32, to_ms: u32 },
}

/// The daemon's time from the autopilot's.
#[derive(Clone, Debug, Default)]
pub struct AutopilotClock {
    /// The daemon's time minus the autopilot's, s; None before the first sample.
    offset: Option<f64>,
    /// The newest autopilot time taken, ms.
    newest_ms: u32,
    /// The daemon's time, s (from the first sample on).
    now: f64,
    /// The host's time when the clock last moved (or synced), s.
    moved_at: f64,
    stalled: bool,
    /// Restarts seen, and stops (stalls) of the autopilot's time.
    pub restarts: u64,
    pub stalls: u64,
}

impl AutopilotClock {
    pub fn new() -> Self {
        Self::default()
    }

    /// The daemon's time at the host's time `host` (both s since the daemon started).
    pub fn now(&self, host: f64) -> f64 {
        if self.offset.is_some() {
            self.now
        } else {
            host
        }
    }

    /// Whether a sample has come.
    pub fn synced(&self) -> bool {
        self.offset.is_some()
    }

    /// The newest autopilot time taken, s.
    pub fn autopilot_s(&self) -> f64 {
        self.newest_ms as f64 * 1e-3
    }

    /// A sample: the autopilot's `time_boot_ms` from `source`, heard at the host's time `host`.
    pub fn observe(&mut self, boot_ms: u32, source: Source, host: f64) -> Step {
        let at = |offset: f64, ms: u32| offset + ms as f64 * 1e-3;
        let Some(offset) = self.offset else {
            self.offset = Some(host - boot_ms as f64 * 1e-3);
            (self.newest_ms, self.now, self.moved_at) = (boot_ms, host, host);
            return Step::Synced;
        };
        if boot_ms < self.newest_ms.saturating_sub(RESTART_MS) {
            let from_ms = self.newest_ms;
            let offset = self.now - boot_ms as f64 * 1e-3;
            self.offset = Some(offset);
            (self.newest_ms, self.moved_at, self.stalled) = (boot_ms, host, false);
            self.restarts += 1;
            return Step::Restarted { from_ms, to_ms: boot_ms };
        }
        let lead = match source {
            Source::Position => 0,
            Source::SystemTime => SECONDARY_AHEAD_MS,
        };
        if boot_ms <= self.newest_ms.saturating_add(lead) {
            return Step::Held;
        }
        self.newest_ms = boot_ms;
        // Never below the time already given out (a re-synced offset starts at `now`).
        self.now = at(offset, boot_ms).max(self.now);
        (self.moved_at, self.stalled) = (host, false);
        Step::Advanced
    }

    /// Whether the autopilot's time has just been found stopped at the host's time `host`
    /// (once per stop; a newer sample ends it), after [`STALL_S`] without a newer sample.
    pub fn stopped(&mut self, host: f64) -> bool {
        if !self.synced() || self.stalled || host - self.moved_at < STALL_S {
            return false;
        }
        self.stalled = true;
        self.stalls += 1;
        true
    }

    /// Host seconds since the autopilot's time last moved.
    pub fn still_for(&self, host: f64) -> f64 {
        host - self.moved_at
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fake autopilot: its time runs at `rate` autopilot seconds per host second from
    /// `boot_ms` at host time `t0`, sampled at 50 Hz of host time.
    fn feed(c: &mut AutopilotClock, t0: f64, t1: f64, boot_ms: u32, rate: f64) -> Vec<f64> {
        let n = ((t1 - t0) * 50.0).round() as usize;
        (0..n)
            .map(|k| {
                let host = t0 + k as f64 / 50.0;
                let ms = boot_ms + ((host - t0) * rate * 1e3).round() as u32;
                c.observe(ms, Source::Position, host);
                c.now(host)
            })
            .collect()
    }

    #[test]
    fn before_the_first_sample_it_is_the_hosts_time_then_carries_on_from_it() {
        let mut c = AutopilotClock::new();
        assert_eq!(c.now(2.5), 2.5);
        assert_eq!(c.observe(120_000, Source::Position, 3.0), Step::Synced);
        assert_eq!(c.now(3.0), 3.0, "no jump at the sync");
        assert_eq!(c.observe(120_500, Source::Position, 3.1), Step::Advanced);
        assert!((c.now(3.1) - 3.5).abs() < 1e-9, "half a second of the autopilot's time: {}", c.now(3.1));
        assert!((c.now(99.0) - 3.5).abs() < 1e-9, "the host's time alone moves nothing");
    }

    #[test]
    fn a_fast_autopilot_runs_the_daemon_fast_and_a_paused_one_stops_it() {
        let mut c = AutopilotClock::new();
        let fast = feed(&mut c, 0.0, 2.0, 0, 3.0);
        let ran = fast.last().unwrap() - fast.first().unwrap();
        assert!((ran - 3.0 * 1.98).abs() < 1e-6, "3× for 1.98 host seconds: {ran}");
        // Paused for 3 host seconds: the same sample again and again, then nothing at all.
        let paused_at = c.now(2.0);
        let last = (c.autopilot_s() * 1e3).round() as u32;
        for k in 0..50 {
            assert_eq!(c.observe(last, Source::Position, 2.0 + k as f64 * 0.02), Step::Held);
        }
        assert!(!c.stopped(2.5), "not yet: {} s", c.still_for(2.5));
        assert!(c.stopped(3.1), "stopped after a second without a newer sample");
        assert!(!c.stopped(4.0), "said once");
        assert_eq!(c.now(5.0), paused_at, "no time passed for the daemon");
        assert_eq!(c.stalls, 1);
        let resumed = feed(&mut c, 5.0, 6.0, last + 20, 1.0);
        assert!((resumed[0] - (paused_at + 0.02)).abs() < 1e-9, "resumes where it stood: {}", resumed[0]);
    }

    #[test]
    fn a_restart_of_the_autopilot_resyncs_without_going_backwards() {
        let mut c = AutopilotClock::new();
        feed(&mut c, 0.0, 10.0, 600_000, 1.0);
        let before = c.now(10.0);
        let newest = (c.autopilot_s() * 1e3).round() as u32;
        assert_eq!(c.observe(1_200, Source::Position, 12.0), Step::Restarted { from_ms: newest, to_ms: 1_200 });
        assert_eq!(c.now(12.0), before, "the daemon's time carries on, never backwards");
        assert_eq!(c.observe(1_300, Source::Position, 12.1), Step::Advanced);
        assert!((c.now(12.1) - (before + 0.1)).abs() < 1e-9);
        assert_eq!(c.restarts, 1);
        // The counter's wrap after 49.7 days is a restart too, and handled the same way.
        let mut w = AutopilotClock::new();
        w.observe(u32::MAX - 10, Source::Position, 0.0);
        assert!(matches!(w.observe(10, Source::Position, 0.02), Step::Restarted { .. }));
        assert_eq!(w.observe(30, Source::Position, 0.04), Step::Advanced);
        assert!((w.now(0.04) - 0.02).abs() < 1e-9);
    }

    #[test]
    fn jitter_between_stamps_holds_the_time_and_system_time_only_fills_gaps() {
        let mut c = AutopilotClock::new();
        c.observe(10_000, Source::Position, 0.0);
        assert_eq!(c.observe(9_990, Source::Position, 0.01), Step::Held, "10 ms older: jitter");
        assert_eq!(c.now(0.01), 0.0);
        assert_eq!(c.observe(10_030, Source::SystemTime, 0.02), Step::Held, "positions set the time");
        assert_eq!(c.observe(10_020, Source::Position, 0.02), Step::Advanced);
        // Positions stop; SYSTEM_TIME at 1 Hz keeps the time going.
        assert_eq!(c.observe(11_000, Source::SystemTime, 1.0), Step::Advanced);
        assert!((c.now(1.0) - 1.0).abs() < 1e-9);
        assert_eq!(
            c.observe(11_000 - RESTART_MS - 1, Source::SystemTime, 1.1),
            Step::Restarted { from_ms: 11_000, to_ms: 11_000 - RESTART_MS - 1 }
        );
    }
}
