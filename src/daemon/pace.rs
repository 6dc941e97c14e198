//! When the daemon's shell ticks, on whatever clock it is given: the control tick on the own
//! position's arrival (at most one per half period), the mesh report every 1/rate on the
//! control tick, the watchdog's tick when positions stop, and the date given to mesh datagrams
//! drained since the last tick. Pure: times in, decisions out — the socket shell
//! ([`super::run`]) and the simulator's in-process flight (`stencil_sim::inproc`) both pace
//! the same [`super::router::Daemon`] with it.

/// The watchdog's rate, Hz: keeps setpoints flowing if positions stop.
pub const WATCHDOG_HZ: f64 = 5.0;
/// The status tick's rate, Hz ([`super::router::Daemon::status`]): the protocol's.
pub use crate::mesh::protocol::STATUS_HZ;
/// The stats file's rate, Hz.
pub const STATS_HZ: f64 = 1.0;

/// What a control tick also does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tick {
    /// Send the mesh report ([`super::router::Daemon::publish`]) after the setpoint.
    pub publish: bool,
}

/// The shell's pacing state.
#[derive(Clone, Debug)]
pub struct Pace {
    period: f64,
    publish_every: f64,
    last_control: f64,
    /// When the last report was due (not when it went out: the rate is kept on average).
    last_due: f64,
    last_drain: f64,
}

/// Slack on every comparison of times, s: two clocks' rounding must not decide a tick.
const SLACK: f64 = 1e-6;

impl Pace {
    /// `control_rate_hz` (`control.rate_hz`) and `mesh_rate_hz` (`mesh.rate_hz`).
    pub fn new(control_rate_hz: f64, mesh_rate_hz: f64) -> Self {
        let period = 1.0 / control_rate_hz;
        // The mesh report goes out on the control tick nearest each 1/rate (to within half a
        // control period, the rate kept on average): no timer of its own, no extra wake-up.
        Self {
            period,
            publish_every: 1.0 / mesh_rate_hz,
            last_control: f64::NEG_INFINITY,
            last_due: f64::NEG_INFINITY,
            last_drain: 0.0,
        }
    }

    /// A trusted own position arrived at `t`: the control tick if one is due (at most one
    /// per half period, if positions come faster than asked).
    pub fn on_position(&mut self, t: f64) -> Option<Tick> {
        if t - self.last_control < 0.5 * self.period - SLACK {
            return None;
        }
        self.last_control = t;
        let due = self.last_due + self.publish_every;
        let publish = t >= due - 0.5 * self.period - SLACK;
        if publish {
            // Late by more than a period (a pause, the first report): the rate restarts now.
            self.last_due = if t - due > self.period { t } else { due };
        }
        Some(Tick { publish })
    }

    /// The watchdog fired at `t`: tick anyway if no position came for 1.5 periods (the
    /// daemon holds or stops streaming; PX4 leaves OFFBOARD below 2 Hz of setpoints).
    pub fn on_watchdog(&mut self, t: f64) -> bool {
        if t - self.last_control < 1.5 * self.period - SLACK {
            return false;
        }
        self.last_control = t;
        true
    }

    /// The time given to the mesh datagrams drained at `t`: each arrived somewhere since the
    /// last drain, so it is dated at the middle of that interval (error ≤ half a control
    /// period, ≤ 10 ms at 50 Hz, against the velocity extrapolation of docs/physics.md), and
    /// never more than 50 ms back.
    pub fn drained_at(&mut self, t: f64) -> f64 {
        let arrived = (0.5 * (self.last_drain + t)).max(t - 0.05);
        self.last_drain = t;
        arrived
    }
}

/// A fixed-rate timer on an injected clock, as tokio's `interval` with
/// `MissedTickBehavior::Skip`: the first tick at the start, then every 1/rate; ticks missed
/// while nobody asked are skipped, not bunched.
#[derive(Clone, Debug)]
pub struct Every {
    period: f64,
    next: f64,
}

impl Every {
    pub fn new(rate_hz: f64, start: f64) -> Self {
        Self { period: 1.0 / rate_hz, next: start }
    }

    /// Whether the timer fired by `t` (once, however many periods passed).
    pub fn fired(&mut self, t: f64) -> bool {
        if t + 1e-12 < self.next {
            return false;
        }
        let behind = ((t - self.next) / self.period).floor().max(0.0);
        self.next += (behind + 1.0) * self.period;
        true
    }

    /// When it fires next.
    pub fn next(&self) -> f64 {
        self.next
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_faster_than_the_control_rate_tick_once_per_half_period() {
        let mut p = Pace::new(50.0, 20.0);
        let ticks: Vec<f64> = (0..100).map(|k| k as f64 * 0.004).filter(|&t| p.on_position(t).is_some()).collect();
        assert_eq!(ticks.len(), 34, "250 Hz positions, ticks ≥ 10 ms apart: {ticks:?}");
        assert!(ticks.windows(2).all(|w| w[1] - w[0] >= 0.01 - 1e-12));
    }

    #[test]
    fn the_mesh_report_goes_out_at_its_rate_on_control_ticks() {
        let mut p = Pace::new(50.0, 20.0);
        let published = (0..50).filter(|k| p.on_position(*k as f64 * 0.02).is_some_and(|t| t.publish)).count();
        assert_eq!(published, 20, "20 Hz from 50 Hz ticks: 2 or 3 ticks apart, 1 s in all");
    }

    #[test]
    fn the_watchdog_ticks_only_when_positions_stopped() {
        let mut p = Pace::new(50.0, 20.0);
        assert!(p.on_position(1.0).is_some());
        assert!(!p.on_watchdog(1.02), "a position 20 ms ago");
        assert!(p.on_watchdog(1.031));
        assert!(!p.on_watchdog(1.04));
    }

    #[test]
    fn drained_datagrams_are_dated_mid_interval_and_at_most_50_ms_back() {
        let mut p = Pace::new(50.0, 20.0);
        assert_eq!(p.drained_at(0.02), 0.01);
        assert!((p.drained_at(0.04) - 0.03).abs() < 1e-12);
        assert!((p.drained_at(1.0) - 0.95).abs() < 1e-12);
    }

    #[test]
    fn a_timer_fires_at_start_then_at_its_rate_and_skips_what_it_missed() {
        let mut e = Every::new(2.0, 0.0);
        let fired: Vec<f64> = (0..=300).map(|k| k as f64 * 0.01).filter(|&t| e.fired(t)).collect();
        assert_eq!(fired, vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0]);
        let mut e = Every::new(2.0, 0.0);
        assert!(e.fired(0.0) && e.fired(2.2), "late: fires once");
        assert_eq!(e.next(), 2.5, "the missed ticks at 0.5 … 2.0 skipped");
    }
}
