//! The flight sequence, on command only: arm → take off → (stream setpoints, then) OFFBOARD /
//! GUIDED → form up on the slot → fly the formation → land. Pure: the shell passes `now` and
//! what the autopilot reports; this says what to ask of it. Nothing here ever starts by itself,
//! with one exception: a drone whose autopilot link dropped while it streamed rejoins through
//! the same sequence as `start` when the link is back and the autopilot is still airborne and
//! holding (its own failsafe) — unless the operator landed or disarmed it meanwhile.

use crate::fcu::flavour::{Flavour, FlightMode};

pub use crate::mesh::protocol::{Phase, Request};

/// What the autopilot reports, as far as the sequence cares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FcuView {
    pub flavour: Flavour,
    pub ready: bool,
    pub armed: bool,
    pub mode: FlightMode,
    /// Height above the swarm origin, m (None: no position yet).
    pub height: Option<f64>,
}

/// What to ask of the autopilot now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    Arm,
    /// Take off to this height above the swarm origin.
    Takeoff,
    SetMode(FlightMode),
}

/// The flight sequence of one drone.
#[derive(Clone, Debug)]
pub struct Flight {
    phase: Phase,
    since: f64,
    last_action: f64,
    altitude: f64,
    /// The link dropped while streaming: rejoin when it is back (see the module's doc).
    rejoin: bool,
}

/// Seconds between repeats of an unanswered request, and before giving up.
const RETRY: f64 = 1.0;
const GIVE_UP: f64 = 15.0;
/// How long hold setpoints are streamed before OFFBOARD is requested (PX4 wants > 2 Hz first).
const PRESTREAM: f64 = 0.5;

impl Flight {
    pub fn new(altitude: f64) -> Self {
        Self { phase: Phase::Idle, since: 0.0, last_action: f64::NEG_INFINITY, altitude, rejoin: false }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    fn enter(&mut self, phase: Phase, now: f64) {
        tracing::info!(from = self.phase.name(), to = phase.name(), "flight phase");
        self.phase = phase;
        self.since = now;
        self.last_action = f64::NEG_INFINITY;
    }

    /// A command from the ground. Refused (with the reason) unless it fits the current phase.
    pub fn request(&mut self, req: Request, now: f64, fcu: Option<&FcuView>) -> Result<(), &'static str> {
        let Some(f) = fcu else { return Err("no autopilot link") };
        use Phase::*;
        let next = match (req, self.phase) {
            (Request::Arm, Idle) if !f.ready => return Err("autopilot not ready (position estimate)"),
            (Request::Arm, Idle) => Arming,
            (Request::Arm, Arming | Armed) => return Ok(()),
            (Request::Takeoff, Armed) => TakingOff,
            (Request::Takeoff, TakingOff | Hovering) => return Ok(()),
            (Request::Start, Hovering) => Starting,
            (Request::Start, Starting | Forming | Formation) => return Ok(()),
            (Request::Land, Armed | TakingOff | Hovering | Starting | Forming | Formation) => Landing,
            (Request::Land, Landing) => return Ok(()),
            _ => return Err("not possible in this flight phase"),
        };
        // Any operator command decides what the drone does next: no rejoin on its own.
        self.rejoin = false;
        self.enter(next, now);
        Ok(())
    }

    /// Whether the drone will rejoin the formation by itself when its autopilot link is back.
    pub fn rejoining(&self) -> bool {
        self.rejoin
    }

    /// The formation took over from forming (the drone reached its slot).
    pub fn formed(&mut self, now: f64) {
        if self.phase == Phase::Forming {
            self.enter(Phase::Formation, now);
        }
    }

    /// The autopilot link was lost: whatever the autopilot does now is its own fallback (PX4's
    /// offboard-loss action, ArduPilot's GUIDED timeout); when the link is back the drone
    /// rejoins if it was streaming.
    pub fn link_lost(&mut self, now: f64) {
        if self.phase.streams() {
            self.enter(Phase::Hovering, now);
            self.rejoin = true;
            tracing::warn!("autopilot link lost while flying the formation: will rejoin when it is back");
        }
    }

    /// Advances the sequence from what the autopilot reports; the action to send, if any.
    pub fn update(&mut self, now: f64, f: &FcuView) -> Option<Action> {
        use Phase::*;
        let in_air = f.height.is_some_and(|h| h > 0.5);
        match self.phase {
            Idle if f.armed && in_air => self.enter(Hovering, now),
            Arming if f.armed => self.enter(Armed, now),
            Armed | TakingOff | Hovering | Starting | Forming | Formation if !f.armed => {
                self.rejoin = false;
                self.enter(Idle, now)
            }
            // Back, airborne, and holding (its failsafe) or still in external control: rejoin.
            // Any other mode (Land, RTL, a pilot's choice) is respected and ends the rejoin.
            Hovering if self.rejoin && in_air => {
                self.rejoin = false;
                if matches!(f.mode, FlightMode::Hold | FlightMode::External) {
                    tracing::info!(mode = ?f.mode, "autopilot link back: rejoining the formation");
                    self.enter(Starting, now)
                } else {
                    tracing::warn!(mode = ?f.mode, "autopilot link back in another mode: not rejoining");
                }
            }
            Landing if !f.armed => self.enter(Idle, now),
            TakingOff if f.height.is_some_and(|h| h > self.altitude - 0.3) => self.enter(Hovering, now),
            Starting | Forming if f.mode == FlightMode::External && self.phase == Starting => self.enter(Forming, now),
            Forming | Formation if f.mode != FlightMode::External => {
                tracing::warn!(mode = ?f.mode, "the autopilot left external control: hovering, waiting for `start`");
                self.enter(Hovering, now)
            }
            _ => {}
        }
        let waited = now - self.since;
        if matches!(self.phase, Arming | Starting | Landing) && waited > GIVE_UP {
            tracing::warn!(phase = self.phase.name(), "no answer from the autopilot, giving up");
            let back = match self.phase {
                Arming => Idle,
                _ if in_air => Hovering,
                _ => Idle,
            };
            self.enter(back, now);
            return None;
        }
        let action = match self.phase {
            // ArduCopter arms in GUIDED (it takes off in GUIDED); PX4 arms in Hold.
            Arming if f.flavour == Flavour::ArduPilot && f.mode != FlightMode::External => {
                Some(Action::SetMode(FlightMode::External))
            }
            Arming => Some(Action::Arm),
            TakingOff if f.flavour == Flavour::ArduPilot && f.mode != FlightMode::External => {
                Some(Action::SetMode(FlightMode::External))
            }
            TakingOff if f.height.is_some_and(|h| h < 0.2) => Some(Action::Takeoff),
            Starting if waited >= PRESTREAM => Some(Action::SetMode(FlightMode::External)),
            Landing if f.mode != FlightMode::Land => Some(Action::SetMode(FlightMode::Land)),
            _ => None,
        };
        let due = now - self.last_action >= RETRY;
        action.filter(|_| due).inspect(|_| self.last_action = now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(armed: bool, mode: FlightMode, h: f64) -> FcuView {
        FcuView { flavour: Flavour::Px4, ready: true, armed, mode, height: Some(h) }
    }

    #[test]
    fn px4_sequence_runs_only_on_command() {
        let mut f = Flight::new(5.0);
        let ground = view(false, FlightMode::Hold, 0.0);
        for t in 0..50 {
            assert_eq!(f.update(t as f64 * 0.1, &ground), None, "never acts unasked");
        }
        assert!(f.request(Request::Takeoff, 5.0, Some(&ground)).is_err(), "not armed");
        f.request(Request::Arm, 5.0, Some(&ground)).unwrap();
        assert_eq!(f.update(5.0, &ground), Some(Action::Arm));
        assert_eq!(f.update(5.5, &ground), None, "retry only after a second");
        assert_eq!(f.update(6.1, &ground), Some(Action::Arm));
        f.update(6.2, &view(true, FlightMode::Hold, 0.0));
        assert_eq!(f.phase(), Phase::Armed);
        f.request(Request::Takeoff, 7.0, Some(&view(true, FlightMode::Hold, 0.0))).unwrap();
        assert_eq!(f.update(7.0, &view(true, FlightMode::Hold, 0.0)), Some(Action::Takeoff));
        f.update(9.0, &view(true, FlightMode::Takeoff, 4.8));
        assert_eq!(f.phase(), Phase::Hovering);
        f.request(Request::Start, 10.0, Some(&view(true, FlightMode::Hold, 5.0))).unwrap();
        assert!(f.phase().streams());
        assert_eq!(f.update(10.2, &view(true, FlightMode::Hold, 5.0)), None, "stream first");
        assert_eq!(f.update(10.6, &view(true, FlightMode::Hold, 5.0)), Some(Action::SetMode(FlightMode::External)));
        f.update(10.7, &view(true, FlightMode::External, 5.0));
        assert_eq!(f.phase(), Phase::Forming);
        f.formed(11.0);
        assert_eq!(f.phase(), Phase::Formation);
        // Offboard loss → the autopilot holds; the daemon stops streaming and waits.
        f.update(12.0, &view(true, FlightMode::Hold, 5.0));
        assert_eq!(f.phase(), Phase::Hovering);
        f.request(Request::Land, 13.0, Some(&view(true, FlightMode::Hold, 5.0))).unwrap();
        assert_eq!(f.update(13.0, &view(true, FlightMode::Hold, 5.0)), Some(Action::SetMode(FlightMode::Land)));
        f.update(20.0, &view(false, FlightMode::Land, 0.0));
        assert_eq!(f.phase(), Phase::Idle);
    }

    fn in_formation() -> Flight {
        let mut f = Flight::new(5.0);
        let hold = view(true, FlightMode::Hold, 5.0);
        f.update(0.0, &hold);
        assert_eq!(f.phase(), Phase::Hovering, "found airborne");
        f.request(Request::Start, 1.0, Some(&hold)).unwrap();
        f.update(1.1, &view(true, FlightMode::External, 5.0));
        f.formed(2.0);
        assert_eq!(f.phase(), Phase::Formation);
        f
    }

    #[test]
    fn a_drone_whose_link_came_back_rejoins_through_the_start_sequence() {
        let mut f = in_formation();
        f.link_lost(3.0);
        assert_eq!((f.phase(), f.rejoining()), (Phase::Hovering, true));
        // Back 6 s later, the autopilot in Hold (PX4's offboard-loss action).
        let hold = view(true, FlightMode::Hold, 5.0);
        assert_eq!(f.update(9.0, &hold), None, "streams hold setpoints first");
        assert_eq!(f.phase(), Phase::Starting);
        assert_eq!(f.update(9.6, &hold), Some(Action::SetMode(FlightMode::External)));
        f.update(9.7, &view(true, FlightMode::External, 5.0));
        f.formed(10.5);
        assert_eq!((f.phase(), f.rejoining()), (Phase::Formation, false));
    }

    #[test]
    fn no_rejoin_after_the_operator_landed_or_the_autopilot_chose_another_mode() {
        let mut f = in_formation();
        f.link_lost(3.0);
        f.request(Request::Land, 4.0, Some(&view(true, FlightMode::Hold, 5.0))).unwrap();
        assert!(!f.rejoining());
        f.update(5.0, &view(true, FlightMode::Hold, 5.0));
        assert_eq!(f.phase(), Phase::Landing);
        let mut g = in_formation();
        g.link_lost(3.0);
        g.update(9.0, &view(true, FlightMode::Land, 4.0));
        assert_eq!((g.phase(), g.rejoining()), (Phase::Hovering, false), "RTL/Land on return is respected");
        g.update(10.0, &view(true, FlightMode::Hold, 4.0));
        assert_eq!(g.phase(), Phase::Hovering, "and not later either");
    }

    #[test]
    fn arming_is_refused_before_the_autopilot_is_ready() {
        let mut f = Flight::new(5.0);
        let v = FcuView { ready: false, ..view(false, FlightMode::Hold, 0.0) };
        assert!(f.request(Request::Arm, 0.0, Some(&v)).is_err());
        assert!(f.request(Request::Arm, 0.0, None).is_err());
        assert_eq!(f.phase(), Phase::Idle);
    }

    #[test]
    fn ardupilot_arms_and_takes_off_in_guided() {
        let mut f = Flight::new(5.0);
        let v = |armed, mode| FcuView { flavour: Flavour::ArduPilot, ..view(armed, mode, 0.0) };
        f.request(Request::Arm, 0.0, Some(&v(false, FlightMode::Other(0)))).unwrap();
        assert_eq!(f.update(0.0, &v(false, FlightMode::Other(0))), Some(Action::SetMode(FlightMode::External)));
        assert_eq!(f.update(1.5, &v(false, FlightMode::External)), Some(Action::Arm));
    }
}
