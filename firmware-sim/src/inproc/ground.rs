//! The demo's ground station, scripted on the simulator's clock: the same commands as
//! `stencil-sim demo` sends through `stencil swarm arm|takeoff|start|land --no-wait` and
//! `stencil mode rigid`, by the same procedures of the ground station's pure core
//! ([`stencil::ground::station`]: its periods, its signing, what it hears), and a fresh attempt
//! 0.5 s after one that did not get every drone to accept, as the demo does. Pure: time and
//! datagrams in, datagrams out.

use mavlink::dialects::common::MavResult;
use stencil::formation::Model;
use stencil::ground::station::{FlightAsk, ModeSwitch, Poll, Station, MODE_TIMEOUT_S};
use stencil::mesh::protocol::{Phase, Request};

/// One `stencil swarm CMD --no-wait --timeout 2` attempt, and the demo's pause between them, s.
const ATTEMPT_S: f64 = 2.0;
const RETRY_PAUSE_S: f64 = 0.5;

/// The flight the ground flies: the demo's sequence with its durations and timeouts (s).
#[derive(Clone, Debug)]
pub struct Script {
    /// Seconds flown floppy (from formation reached) and rigid (from the mode switch's end).
    pub floppy_s: f64,
    pub rigid_s: f64,
    /// Keep flying after the rigid phase until this simulator time (`--compare`).
    pub until: Option<f64>,
    /// Simulator seconds before the first command (the real-time demo's tools start later:
    /// its formation is reached about 3 s later than in-process).
    pub start_after_s: f64,
}

/// The demo's timeouts for each step, s (as `stencil-sim demo` waits on the wall clock).
const ARM_TIMEOUT_S: f64 = 30.0;
const COMMAND_TIMEOUT_S: f64 = 10.0;
const HOVER_TIMEOUT_S: f64 = 40.0;
const FORM_TIMEOUT_S: f64 = 90.0;
const IDLE_TIMEOUT_S: f64 = 60.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Step {
    Command(Request),
    Wait(Phase),
    Fly { until: f64, next: After },
    Mode,
    Done,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum After {
    Mode,
    Extra,
    Land,
}

/// What `stencil mode rigid` found.
pub use stencil::ground::ModeResult as ModeLine;

/// Simulator times the judge needs, and how the flight ended.
#[derive(Clone, Debug, Default)]
pub struct Milestones {
    pub t_floppy: Option<f64>,
    pub t_switch: Option<f64>,
    pub t_end: Option<f64>,
    pub mode: Option<ModeLine>,
    pub landed: bool,
}

/// The procedure in flight.
enum Op {
    None,
    Ask(FlightAsk),
    Mode(ModeSwitch),
}

/// The scripted ground station.
pub struct Ground {
    station: Station,
    script: Script,
    step: Step,
    step_from: f64,
    attempt_from: f64,
    op: Op,
    next_id: u16,
    failed: Option<String>,
    pub milestones: Milestones,
}

impl Ground {
    /// A ground station for the `roster`'s daemons, signing with `key` (link id 1: one
    /// deterministic stream).
    pub fn new(roster: Vec<u8>, key: Option<[u8; 32]>, script: Script) -> Self {
        Self {
            station: Station::new(roster, key, 1),
            script,
            step: Step::Command(Request::Arm),
            step_from: 0.0,
            attempt_from: 0.0,
            op: Op::None,
            next_id: 1,
            failed: None,
            milestones: Milestones::default(),
        }
    }

    pub fn done(&self) -> bool {
        self.step == Step::Done
    }

    /// Why the flight stopped early (a step that timed out), if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// How many daemons' heartbeats show `phase`.
    pub fn count(&self, phase: Phase) -> usize {
        self.station.rows.values().filter(|r| r.phase.as_deref() == Some(phase.name())).count()
    }

    /// A datagram from the mesh at simulator time `t`, wall time `unix`.
    pub fn hear(&mut self, t: f64, unix: f64, bytes: &[u8]) {
        self.station.hear(t, unix, bytes);
    }

    /// Deterministic command ids: 1, 2, 3, … (one stream per flight).
    fn fresh_id(&mut self) -> u16 {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        id
    }

    fn fail(&mut self, why: String) {
        tracing::warn!(why, "in-process ground: step failed");
        self.failed = Some(why);
        self.step = Step::Done;
    }

    fn next(&mut self, t: f64, step: Step) {
        self.step = step;
        self.step_from = t;
        self.attempt_from = t;
        self.op = if step == Step::Mode {
            Op::Mode(ModeSwitch::new(Model::Rigid, self.fresh_id(), t, MODE_TIMEOUT_S))
        } else {
            Op::None
        };
        self.station.acks.clear();
    }

    /// The ground's frames due at simulator time `t` (wall time `unix`): each to every daemon.
    pub fn advance(&mut self, t: f64, unix: f64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        if self.step == Step::Done {
            return out;
        }
        out.extend(self.station.subscription(t, unix));
        if t < self.script.start_after_s {
            return out;
        }
        if self.step == Step::Command(Request::Arm) && self.step_from < self.script.start_after_s {
            self.next(t, self.step);
        }
        let n = self.station.roster().len();
        match self.step {
            Step::Command(req) => self.command(req, t, unix, &mut out),
            Step::Wait(phase) => {
                let timeout = match phase {
                    Phase::Hovering => HOVER_TIMEOUT_S,
                    Phase::Formation => FORM_TIMEOUT_S,
                    _ => IDLE_TIMEOUT_S,
                };
                if self.count(phase) == n {
                    match phase {
                        Phase::Hovering => self.next(t, Step::Command(Request::Start)),
                        Phase::Formation => {
                            self.milestones.t_floppy = Some(t);
                            let until = t + self.script.floppy_s;
                            self.next(t, Step::Fly { until, next: After::Mode });
                        }
                        _ => {
                            self.milestones.landed = true;
                            self.next(t, Step::Done);
                        }
                    }
                } else if t - self.step_from > timeout {
                    if phase == Phase::Idle {
                        self.next(t, Step::Done);
                    } else {
                        self.fail(format!(
                            "only {} of {n} daemons reached {} in {timeout} s",
                            self.count(phase),
                            phase.name()
                        ));
                    }
                }
            }
            Step::Fly { until, next } => {
                if t + 1e-9 >= until {
                    match next {
                        After::Mode => {
                            self.milestones.t_switch = Some(t);
                            self.next(t, Step::Mode);
                        }
                        After::Extra => match self.script.until {
                            Some(u) if u > t => self.next(t, Step::Fly { until: u + 0.5, next: After::Land }),
                            _ => self.land(t),
                        },
                        After::Land => self.land(t),
                    }
                }
            }
            Step::Mode => self.mode(t, unix, &mut out),
            Step::Done => {}
        }
        out
    }

    fn land(&mut self, t: f64) {
        self.milestones.t_end = Some(t);
        self.next(t, Step::Command(Request::Land));
    }

    /// One `stencil swarm CMD --no-wait --timeout 2` attempt after another (0.5 s apart) until
    /// every daemon accepted, or the step's timeout.
    fn command(&mut self, req: Request, t: f64, unix: f64, out: &mut Vec<Vec<u8>>) {
        let n = self.station.roster().len();
        let timeout = if req == Request::Arm { ARM_TIMEOUT_S } else { COMMAND_TIMEOUT_S };
        let accepted = self.station.acks.values().filter(|r| **r == MavResult::MAV_RESULT_ACCEPTED).count();
        if accepted == n {
            let after = match req {
                Request::Arm => Step::Command(Request::Takeoff),
                Request::Takeoff => Step::Wait(Phase::Hovering),
                Request::Start => Step::Wait(Phase::Formation),
                Request::Land => Step::Wait(Phase::Idle),
            };
            self.next(t, after);
            return;
        }
        if t - self.step_from > timeout {
            self.fail(format!("stencil swarm {req:?}: {accepted} of {n} accepted in {timeout} s"));
            return;
        }
        if matches!(self.op, Op::None)
            && (t - self.attempt_from >= RETRY_PAUSE_S || self.attempt_from == self.step_from)
        {
            self.attempt_from = t;
            self.op = Op::Ask(FlightAsk::new(req, self.fresh_id(), t, ATTEMPT_S));
        }
        if let Op::Ask(ask) = &mut self.op {
            match ask.poll(&mut self.station, t, unix) {
                Poll::Send(frames) => out.extend(frames),
                // This attempt ends; the next starts after the demo's pause.
                Poll::Done(_) => {
                    self.op = Op::None;
                    self.attempt_from = t;
                }
            }
        }
    }

    /// `stencil mode rigid` ([`ModeSwitch`]), then the rigid flight.
    fn mode(&mut self, t: f64, unix: f64, out: &mut Vec<Vec<u8>>) {
        let Op::Mode(op) = &mut self.op else { return };
        match op.poll(&mut self.station, t, unix) {
            Poll::Send(frames) => out.extend(frames),
            Poll::Done(r) => {
                self.milestones.mode = Some(r);
                let until = t + self.script.rigid_s;
                self.next(t, Step::Fly { until, next: After::Extra });
            }
        }
    }
}
