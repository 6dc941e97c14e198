//! The demo's ground station, scripted on the simulator's clock: the same commands as
//! `stencil-sim demo` sends through `stencil swarm arm|takeoff|start|land` and `stencil mode
//! rigid` (the mesh protocol's `Command` frames, signed by a ground [`Codec`], a command
//! repeated every 0.3 s under one id until every daemon answered, a fresh id 0.5 s after an
//! attempt that did not get every drone to accept), and the status it hears as `stencil record`
//! does (a ground HEARTBEAT every 0.1 s subscribes; the daemons' HEARTBEATs say phase and
//! model). Pure: time and datagrams in, datagrams out.

use std::collections::BTreeMap;

use mavlink::dialects::common::{MavMessage, MavResult};
use serde::Serialize;
use stencil::formation::Model;
use stencil::mesh::mode::newer;
use stencil::mesh::protocol::{
    self, Beat, Command, CommandKey, Phase, Request, CMD_FLIGHT, CMD_SET_MODEL, COMPONENT, GROUND_COMPONENT,
    GROUND_SYSID, SEQ_NEXT,
};
use stencil::mesh::signing::{GuardState, DEFAULT_WINDOW_S};
use stencil::mesh::wire::Codec;

/// `stencil swarm`'s resend period and the ground tools' subscription period, s.
const RESEND_S: f64 = 0.3;
const SUBSCRIBE_S: f64 = 0.1;
/// One `stencil swarm CMD --no-wait --timeout 2` attempt, and the demo's pause between them, s.
const ATTEMPT_S: f64 = 2.0;
const RETRY_PAUSE_S: f64 = 0.5;
/// `stencil mode` listens this long first (to learn the swarm's sequence numbers), s.
const MODE_LISTEN_S: f64 = 0.7;
/// `stencil mode`'s default timeout, s.
const MODE_TIMEOUT_S: f64 = 5.0;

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

/// What `stencil mode rigid` found (the fields `stencil-sim demo` reads of its JSON line).
#[derive(Clone, Debug, Default, Serialize)]
pub struct ModeLine {
    pub model: String,
    pub id: u16,
    pub sent_unix: f64,
    pub seconds: f64,
    pub switched: Vec<u8>,
    pub missing: Vec<u8>,
}

/// Simulator times the judge needs, and how the flight ended.
#[derive(Clone, Debug, Default)]
pub struct Milestones {
    pub t_floppy: Option<f64>,
    pub t_switch: Option<f64>,
    pub t_end: Option<f64>,
    pub mode: Option<ModeLine>,
    pub landed: bool,
}

#[derive(Clone, Debug, Default)]
struct Heard {
    phase: Option<Phase>,
    model: Option<Model>,
    seq: Option<u16>,
}

/// The scripted ground station.
pub struct Ground {
    codec: Codec,
    roster: Vec<u8>,
    script: Script,
    rows: BTreeMap<u8, Heard>,
    acks: BTreeMap<u8, MavResult>,
    step: Step,
    step_from: f64,
    attempt_from: f64,
    /// The command in flight: its key, when it was last sent; `None` between attempts.
    command: Option<(Command, f64)>,
    mode_before: BTreeMap<u8, u16>,
    next_id: u16,
    last_subscribe: f64,
    failed: Option<String>,
    pub milestones: Milestones,
}

impl Ground {
    /// A ground station for the `roster`'s daemons, signing with `key` (link id 1: one
    /// deterministic stream).
    pub fn new(roster: Vec<u8>, key: Option<[u8; 32]>, script: Script) -> Self {
        let codec = Codec::new(GROUND_SYSID, GROUND_COMPONENT, key).with_signing_state(
            1,
            DEFAULT_WINDOW_S,
            &GuardState::default(),
        );
        Self {
            codec,
            roster,
            script,
            rows: BTreeMap::new(),
            acks: BTreeMap::new(),
            step: Step::Command(Request::Arm),
            step_from: 0.0,
            attempt_from: 0.0,
            command: None,
            mode_before: BTreeMap::new(),
            next_id: 1,
            last_subscribe: f64::NEG_INFINITY,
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
        self.rows.values().filter(|r| r.phase == Some(phase)).count()
    }

    /// A datagram from the mesh, at the wall time `unix`.
    pub fn hear(&mut self, unix: f64, bytes: &[u8]) {
        let Ok((h, m)) = self.codec.decode(unix, bytes) else { return };
        let sysid = h.system_id as u8;
        if h.component_id != COMPONENT || !self.roster.contains(&sysid) {
            return;
        }
        let row = self.rows.entry(sysid).or_default();
        match m {
            MavMessage::HEARTBEAT(hb) => {
                if let Some(b) = Beat::decode(&hb) {
                    row.phase = Some(b.phase);
                    row.model = Some(b.model);
                    row.seq = Some(b.seq);
                }
            }
            MavMessage::COMMAND_ACK(a) if a.command == CMD_SET_MODEL || a.command == CMD_FLIGHT => {
                self.acks.insert(sysid, a.result);
            }
            _ => {}
        }
    }

    fn fresh_key(&mut self) -> CommandKey {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        CommandKey { origin: GROUND_SYSID, id }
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
        self.command = None;
        self.acks.clear();
    }

    /// The ground's frames due at simulator time `t` (wall time `unix`): each to every daemon.
    pub fn advance(&mut self, t: f64, unix: f64) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        if self.step == Step::Done {
            return out;
        }
        if t - self.last_subscribe >= SUBSCRIBE_S - 1e-9 {
            self.last_subscribe = t;
            out.push(self.codec.encode(unix, &protocol::ground_heartbeat()));
        }
        if t < self.script.start_after_s {
            return out;
        }
        if self.step == Step::Command(Request::Arm) && self.step_from < self.script.start_after_s {
            self.next(t, self.step);
        }
        let n = self.roster.len();
        match self.step {
            Step::Command(req) => {
                let timeout = if req == Request::Arm { ARM_TIMEOUT_S } else { COMMAND_TIMEOUT_S };
                let accepted = self.acks.values().filter(|r| **r == MavResult::MAV_RESULT_ACCEPTED).count();
                if accepted == n {
                    let after = match req {
                        Request::Arm => Step::Command(Request::Takeoff),
                        Request::Takeoff => Step::Wait(Phase::Hovering),
                        Request::Start => Step::Wait(Phase::Formation),
                        Request::Land => Step::Wait(Phase::Idle),
                    };
                    self.next(t, after);
                } else if t - self.step_from > timeout {
                    self.fail(format!("stencil swarm {req:?}: {accepted} of {n} accepted in {timeout} s"));
                } else {
                    let attempt_over = self.acks.len() == n || t - self.attempt_from >= ATTEMPT_S;
                    match self.command {
                        Some(_) if attempt_over => {
                            // This attempt ends; the next starts after the demo's pause.
                            self.command = None;
                            self.attempt_from = t;
                        }
                        None if t - self.attempt_from >= RETRY_PAUSE_S || self.attempt_from == self.step_from => {
                            self.acks.clear();
                            self.attempt_from = t;
                            let c = Command::flight(self.fresh_key(), req);
                            out.push(self.codec.encode(unix, &c.encode()));
                            self.command = Some((c, t));
                        }
                        Some((c, sent)) if t - sent >= RESEND_S - 1e-9 => {
                            out.push(self.codec.encode(unix, &c.encode()));
                            self.command = Some((c, t));
                        }
                        _ => {}
                    }
                }
            }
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

    /// `stencil mode rigid`: listen, then a "next" model command every 0.3 s until every
    /// daemon's heartbeat shows rigid with a newer sequence number (or the timeout).
    fn mode(&mut self, t: f64, unix: f64, out: &mut Vec<Vec<u8>>) {
        let listened = t - self.step_from;
        if listened < MODE_LISTEN_S - 1e-9 {
            return;
        }
        if self.command.is_none() {
            // The listening done: learn what the swarm holds, then send.
            self.mode_before = self.rows.iter().filter_map(|(id, r)| Some((*id, r.seq?))).collect();
        }
        let switched: Vec<u8> = self
            .roster
            .iter()
            .copied()
            .filter(|id| {
                self.rows.get(id).is_some_and(|r| {
                    r.model == Some(Model::Rigid)
                        && r.seq.is_some_and(|s| self.mode_before.get(id).is_none_or(|b| newer(s, *b)))
                })
            })
            .collect();
        let first_send = self.step_from + MODE_LISTEN_S;
        if self.command.is_some() && (switched.len() == self.roster.len() || t - first_send > MODE_TIMEOUT_S) {
            let (c, _) = self.command.expect("checked");
            let missing = self.roster.iter().copied().filter(|id| !switched.contains(id)).collect();
            self.milestones.mode = Some(ModeLine {
                model: Model::Rigid.to_string(),
                id: c.key.id,
                sent_unix: unix - (t - first_send),
                seconds: t - first_send,
                switched,
                missing,
            });
            let until = t + self.script.rigid_s;
            self.next(t, Step::Fly { until, next: After::Extra });
            return;
        }
        match self.command {
            None => {
                let c = Command::model(self.fresh_key(), SEQ_NEXT, Model::Rigid);
                out.push(self.codec.encode(unix, &c.encode()));
                self.command = Some((c, t));
            }
            Some((c, sent)) if t - sent >= RESEND_S - 1e-9 => {
                out.push(self.codec.encode(unix, &c.encode()));
                self.command = Some((c, t));
            }
            _ => {}
        }
    }
}
