//! The ground station's pure core: what `stencil mode`, `stencil status` and `stencil swarm`
//! know and decide, as time and datagrams in, datagrams and results out (as `daemon::router`
//! takes `now`). [`Station`] keeps the rows heard from the daemons and their acks and signs
//! what it sends; [`ModeSwitch`], [`FlightAsk`] and [`FlightWait`] are the three procedures,
//! each polled with the time until it returns its result. The shells move the bytes and read
//! the clocks: the blocking socket of [`super::Ground`], firmware-sim's in-process script.
//!
//! Two clocks come in: `now`, monotonic seconds from any origin (what the policy's periods and
//! timeouts count), and `unix`, wall time (what signing stamps and results report).

use std::collections::BTreeMap;

use mavlink::dialects::common::{self as cm, MavMessage};
use mavlink::MavHeader;

use super::results::{goal_of, DroneOutcome, FlightResult, ModeResult, Row, WaitResult};
use crate::formation::Model;
use crate::mesh::mode::newer;
use crate::mesh::protocol::{
    self, Beat, Command, CommandKey, Request, CMD_FLIGHT, CMD_SET_MODEL, COMPONENT, FORCES_NAME, GROUND_COMPONENT,
    GROUND_SYSID, SEQ_NEXT,
};
use crate::mesh::signing::{GuardState, DEFAULT_WINDOW_S};
use crate::mesh::wire::Codec;

/// Subscription heartbeats per second: each earns the daemon's reply budget its own size
/// (docs/protocol.md): 20 Hz pays for the status at 2 Hz and the autopilot's mode and battery
/// at 1 Hz. Seconds.
pub const SUBSCRIBE_EVERY_S: f64 = 0.05;
/// Commands are repeated this often until answered (copies are deduplicated by id), s.
pub const RESEND_EVERY_S: f64 = 0.3;
/// A waited command stops waiting for a drone never heard at all after this long (its daemon
/// is gone: it has been asked every [`RESEND_EVERY_S`]); the others are still waited for, s.
pub const SILENT_GIVE_UP_S: f64 = 10.0;
/// A refused waited command is asked again under a fresh id this often, s.
pub const RENEW_REFUSED_S: f64 = 1.0;
/// `stencil mode` listens this long first, to learn the sequence numbers the swarm holds, s.
pub const MODE_LISTEN_S: f64 = 0.7;
/// `stencil mode`'s default timeout, s.
pub const MODE_TIMEOUT_S: f64 = 5.0;

/// Periods are compared with this slack: a simulator's clock steps in binary fractions.
const EPS: f64 = 1e-9;

/// The ground station's state: who it has heard, what they answered.
pub struct Station {
    roster: Vec<u8>,
    codec: Codec,
    last_subscribe: Option<f64>,
    pub rows: BTreeMap<u8, Row>,
    pub acks: BTreeMap<u8, cm::MavResult>,
    /// Frames dropped: malformed, unsigned or badly signed on a signed mesh.
    pub refused_frames: u64,
}

impl Station {
    /// A station expecting the `roster`'s system ids, signing with `key` if the swarm is signed,
    /// on the signing link `link_id` (two ground tools at once are two streams).
    pub fn new(roster: Vec<u8>, key: Option<[u8; 32]>, link_id: u8) -> Self {
        let codec = Codec::new(GROUND_SYSID, GROUND_COMPONENT, key).with_signing_state(
            link_id,
            DEFAULT_WINDOW_S,
            &GuardState::default(),
        );
        Self { roster, codec, last_subscribe: None, rows: BTreeMap::new(), acks: BTreeMap::new(), refused_frames: 0 }
    }

    pub fn roster(&self) -> &[u8] {
        &self.roster
    }

    pub fn signed(&self) -> bool {
        self.codec.signed()
    }

    /// `m` framed (and signed) for the mesh at wall time `unix`.
    pub fn frame(&mut self, unix: f64, m: &MavMessage) -> Vec<u8> {
        self.codec.encode(unix, m)
    }

    /// The subscription HEARTBEAT for every daemon, when one is due at `now` (each daemon
    /// sends its status here while the credit lasts).
    pub fn subscription(&mut self, now: f64, unix: f64) -> Option<Vec<u8>> {
        if self.last_subscribe.is_some_and(|t| now - t < SUBSCRIBE_EVERY_S - EPS) {
            return None;
        }
        self.last_subscribe = Some(now);
        Some(self.frame(unix, &protocol::ground_heartbeat()))
    }

    /// A datagram from the mesh at `now` (wall time `unix`, for the signature's timestamp).
    pub fn hear(&mut self, now: f64, unix: f64, bytes: &[u8]) {
        match self.codec.decode(unix, bytes) {
            Ok((h, m)) => self.take(now, &h, &m),
            Err(_) => self.refused_frames += 1,
        }
    }

    fn take(&mut self, now: f64, h: &MavHeader, m: &MavMessage) {
        let sysid = h.system_id as u8;
        if h.component_id != COMPONENT || !self.roster.contains(&sysid) {
            return;
        }
        let row = self.rows.entry(sysid).or_insert_with(|| Row { sysid, ..Default::default() });
        match m {
            MavMessage::HEARTBEAT(hb) => {
                if let Some(b) = Beat::decode(hb) {
                    row.model = Some(b.model.to_string());
                    row.model_seq = Some(b.seq);
                    row.phase = Some(b.phase.name().into());
                    row.holding = b.holding;
                    row.fcu_link = b.fcu_link;
                }
            }
            MavMessage::NAMED_VALUE_INT(v) => {
                if let Some((flavour, custom_mode)) = protocol::decode_autopilot_mode(v) {
                    row.autopilot = Some(flavour.name().into());
                    row.autopilot_mode = Some(flavour.mode_name(custom_mode));
                } else if let Some(n) = protocol::decode_refusal_number(v) {
                    if row.refusal_id != Some(n) {
                        row.refusal_id = Some(n);
                        row.refusal_at = Some(now);
                    }
                }
            }
            MavMessage::BATTERY_STATUS(b) => {
                if let Some(b) = protocol::decode_battery(b) {
                    (row.battery_v, row.battery_a, row.battery_pct) = (b.voltage_v, b.current_a, b.remaining_pct);
                }
            }
            // A daemon's only STATUSTEXT: the text of its refusal report.
            MavMessage::STATUSTEXT(t) => row.refusal = Some(protocol::decode_text(t)),
            MavMessage::LOCAL_POSITION_NED(p) => {
                row.altitude_m = Some(-p.z);
                row.position = Some([p.x, p.y, p.z]);
                row.velocity = Some([p.vx, p.vy, p.vz]);
                row.position_at = Some(now);
            }
            MavMessage::DEBUG_VECT(d) if d.name.to_str().is_ok_and(|n| n == FORCES_NAME) => {
                row.force = Some(d.x);
                row.chi = Some(d.y);
                row.x = Some(d.z);
            }
            MavMessage::COMMAND_ACK(a) if a.command == CMD_SET_MODEL || a.command == CMD_FLIGHT => {
                self.acks.insert(sysid, a.result);
            }
            _ => {}
        }
    }

    /// The status rows with their positions' ages at `now`.
    pub fn table(&mut self, now: f64) -> Vec<Row> {
        self.rows
            .values_mut()
            .map(|r| {
                r.position_age_s = r.position_at.map(|t| now - t);
                r.clone()
            })
            .collect()
    }

    /// Roster members whose HEARTBEAT shows `model` with a sequence newer than in `before`.
    fn showing(&self, model: &str, before: &BTreeMap<u8, u16>) -> Vec<u8> {
        let shows = |id: &u8| {
            self.rows.get(id).is_some_and(|r| {
                r.model.as_deref() == Some(model)
                    && r.model_seq.is_some_and(|s| before.get(id).is_none_or(|b| newer(s, *b)))
            })
        };
        self.roster.iter().copied().filter(shows).collect()
    }

    fn in_phase(&self, id: u8, phase: &str) -> bool {
        self.rows.get(&id).is_some_and(|r| r.phase.as_deref() == Some(phase))
    }
}

/// What a procedure asks of its shell at one poll.
#[derive(Debug)]
pub enum Poll<T> {
    /// Send these frames (none: nothing due), then poll again after hearing for a while.
    Send(Vec<Vec<u8>>),
    /// The procedure is over.
    Done(T),
}

/// A command frame repeated every [`RESEND_EVERY_S`].
#[derive(Clone, Copy, Debug)]
struct Repeat {
    cmd: Command,
    last: Option<f64>,
}

impl Repeat {
    fn new(cmd: Command) -> Self {
        Self { cmd, last: None }
    }

    fn due(&mut self, st: &mut Station, now: f64, unix: f64) -> Option<Vec<u8>> {
        if self.last.is_some_and(|t| now - t < RESEND_EVERY_S - EPS) {
            return None;
        }
        self.last = Some(now);
        Some(st.frame(unix, &self.cmd.encode()))
    }
}

/// `stencil mode`: listen [`MODE_LISTEN_S`], then a "next" model command (sequence 0, so
/// whatever sequence the swarm holds, this one is newer) every [`RESEND_EVERY_S`] until every
/// roster member's HEARTBEAT shows the new model with a newer sequence than before, or the
/// timeout (counted from the first send).
pub struct ModeSwitch {
    model: Model,
    timeout: f64,
    first_send: f64,
    before: BTreeMap<u8, u16>,
    repeat: Repeat,
}

impl ModeSwitch {
    /// Starts at `now` with the command id `id`.
    pub fn new(model: Model, id: u16, now: f64, timeout: f64) -> Self {
        let cmd = Command::model(CommandKey { origin: GROUND_SYSID, id }, SEQ_NEXT, model);
        Self { model, timeout, first_send: now + MODE_LISTEN_S, before: BTreeMap::new(), repeat: Repeat::new(cmd) }
    }

    pub fn poll(&mut self, st: &mut Station, now: f64, unix: f64) -> Poll<ModeResult> {
        if now < self.first_send - EPS {
            return Poll::Send(Vec::new());
        }
        let want = self.model.to_string();
        if self.repeat.last.is_none() {
            // The listening done: learn what the swarm holds, then send.
            self.before = st.rows.iter().filter_map(|(id, r)| Some((*id, r.model_seq?))).collect();
            st.acks.clear();
        } else {
            let switched = st.showing(&want, &self.before);
            if switched.len() == st.roster.len() || now - self.first_send > self.timeout {
                let missing = st.roster.iter().copied().filter(|id| !switched.contains(id)).collect();
                let seconds = now - self.first_send;
                let id = self.repeat.cmd.key.id;
                return Poll::Done(ModeResult {
                    model: want,
                    id,
                    sent_unix: unix - seconds,
                    seconds,
                    switched,
                    missing,
                });
            }
        }
        Poll::Send(self.repeat.due(st, now, unix).into_iter().collect())
    }
}

/// `stencil swarm CMD --no-wait`: a flight command to every daemon (repeated, one id) until
/// every roster member answered or the timeout.
pub struct FlightAsk {
    req: Request,
    t0: f64,
    timeout: f64,
    repeat: Repeat,
    started: bool,
}

impl FlightAsk {
    /// Starts at `now` with the command id `id`.
    pub fn new(req: Request, id: u16, now: f64, timeout: f64) -> Self {
        let cmd = Command::flight(CommandKey { origin: GROUND_SYSID, id }, req);
        Self { req, t0: now, timeout, repeat: Repeat::new(cmd), started: false }
    }

    pub fn poll(&mut self, st: &mut Station, now: f64, unix: f64) -> Poll<FlightResult> {
        if !self.started {
            st.acks.clear();
            self.started = true;
        }
        if now - self.t0 >= self.timeout - EPS || st.acks.len() >= st.roster.len() {
            let ok = cm::MavResult::MAV_RESULT_ACCEPTED;
            let by = |f: &dyn Fn(&cm::MavResult) -> bool| -> Vec<u8> {
                st.acks.iter().filter(|(_, r)| f(r)).map(|(id, _)| *id).collect()
            };
            let (accepted, refused) = (by(&|r| *r == ok), by(&|r| *r != ok));
            let silent = st.roster.iter().copied().filter(|id| !st.acks.contains_key(id)).collect();
            return Poll::Done(FlightResult { command: command_name(self.req), accepted, refused, silent });
        }
        Poll::Send(self.repeat.due(st, now, unix).into_iter().collect())
    }
}

fn command_name(req: Request) -> String {
    format!("{req:?}").to_lowercase()
}

/// `stencil swarm CMD`: a flight command, then wait until every roster member has reached its
/// goal phase ([`goal_of`]) or the timeout. Members that refuse (an autopilot not ready yet, a
/// phase still in progress, an arm its autopilot refused — its text is kept for the outcome)
/// are asked again every [`RENEW_REFUSED_S`] with a fresh command id (from `ids`); members
/// never heard at all are given up after [`SILENT_GIVE_UP_S`].
pub struct FlightWait<I> {
    req: Request,
    goal: &'static str,
    t0: f64,
    timeout: f64,
    ids: I,
    repeat: Repeat,
    last_new_id: f64,
    accepted: BTreeMap<u8, bool>,
    refusals: BTreeMap<u8, String>,
    started: bool,
}

impl<I: Iterator<Item = u16>> FlightWait<I> {
    /// Starts at `now`, drawing command ids from `ids`.
    pub fn new(req: Request, mut ids: I, now: f64, timeout: f64) -> Self {
        let repeat = Repeat::new(Self::command(req, &mut ids));
        let (accepted, refusals) = (BTreeMap::new(), BTreeMap::new());
        let goal = goal_of(req).name();
        Self { req, goal, t0: now, timeout, ids, repeat, last_new_id: now, accepted, refusals, started: false }
    }

    fn command(req: Request, ids: &mut I) -> Command {
        Command::flight(CommandKey { origin: GROUND_SYSID, id: ids.next().unwrap_or(1) }, req)
    }

    fn accepted(&self, id: u8) -> bool {
        self.accepted.get(&id) == Some(&true)
    }

    fn result(&self, st: &Station, now: f64) -> WaitResult {
        let drones = st
            .roster
            .iter()
            .map(|&id| DroneOutcome {
                sysid: id,
                accepted: self.accepted(id),
                phase: st.rows.get(&id).and_then(|r| r.phase.clone()),
                reached: self.accepted(id) && st.in_phase(id, self.goal),
                refusal: self.refusals.get(&id).cloned(),
            })
            .collect();
        let silent = st.roster.iter().copied().filter(|id| !self.accepted.contains_key(id)).collect();
        WaitResult { command: command_name(self.req), goal: self.goal.into(), seconds: now - self.t0, drones, silent }
    }

    /// Takes what the daemons answered since the last poll: acks, refusals, phases reached.
    fn take_answers(&mut self, st: &mut Station) {
        for (id, r) in &st.acks {
            let ok = *r == cm::MavResult::MAV_RESULT_ACCEPTED;
            *self.accepted.entry(*id).or_insert(ok) |= ok;
        }
        for &id in &st.roster {
            if st.in_phase(id, self.goal) {
                self.refusals.remove(&id);
            }
        }
        // An arm its daemon took but its autopilot refused (a refusal heard since this
        // command id, the drone back to idle) is a refusal too: asked again, and named.
        if self.req == Request::Arm {
            for id in &st.roster {
                let Some(r) = st.rows.get(id) else { continue };
                if r.refusal_at.is_some_and(|t| t >= self.last_new_id) && r.phase.as_deref() == Some("idle") {
                    self.refusals.insert(*id, r.refusal.clone().unwrap_or_default());
                    self.accepted.insert(*id, false);
                    st.acks.insert(*id, cm::MavResult::MAV_RESULT_DENIED);
                }
            }
        }
    }

    pub fn poll(&mut self, st: &mut Station, now: f64, unix: f64) -> Poll<WaitResult> {
        if !self.started {
            st.acks.clear();
            self.started = true;
        } else {
            self.take_answers(st);
        }
        let gone =
            |id: &u8| now - self.t0 > SILENT_GIVE_UP_S && !st.rows.contains_key(id) && !self.accepted.contains_key(id);
        let done = st.roster.iter().all(|id| (self.accepted(*id) && st.in_phase(*id, self.goal)) || gone(id));
        if done || now - self.t0 > self.timeout {
            return Poll::Done(self.result(st, now));
        }
        let refused = st.acks.values().any(|r| *r != cm::MavResult::MAV_RESULT_ACCEPTED);
        if refused && now - self.last_new_id >= RENEW_REFUSED_S - EPS {
            self.repeat = Repeat::new(Self::command(self.req, &mut self.ids));
            self.last_new_id = now;
            st.acks.retain(|_, r| *r == cm::MavResult::MAV_RESULT_ACCEPTED);
        }
        let asking = st.roster.iter().any(|id| !self.accepted(*id));
        Poll::Send(if asking { self.repeat.due(st, now, unix).into_iter().collect() } else { Vec::new() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::protocol::{Inbound, Order, Phase};

    const KEY: Option<[u8; 32]> = Some([7u8; 32]);
    /// The fake clock's tick, s (the socket shell polls every 20 ms).
    const DT: f64 = 0.02;
    /// Any fixed wall time: signing needs one, the procedures never read it.
    const UNIX0: f64 = 1.8e9;

    /// Fake daemons on the fake clock: each answers every frame with its heartbeat (as a status
    /// burst), takes what `obeys` lets it take, and acks flight commands as `accepts` says.
    struct Daemons {
        codecs: Vec<Codec>,
        rx: Codec,
        model: Vec<Model>,
        seq: Vec<u16>,
        phase: Vec<Phase>,
        /// Commands seen: (time, key id, order).
        heard: Vec<(f64, u16, Order)>,
        subscriptions: Vec<f64>,
    }

    impl Daemons {
        fn new(n: u8) -> Self {
            Self {
                codecs: (1..=n).map(|id| Codec::new(id, COMPONENT, KEY)).collect(),
                rx: Codec::new(1, COMPONENT, KEY),
                model: vec![Model::Floppy; n as usize],
                seq: vec![5; n as usize],
                phase: vec![Phase::Idle; n as usize],
                heard: Vec::new(),
                subscriptions: Vec::new(),
            }
        }

        /// Daemon `k`'s heartbeat and, when given, an ack.
        fn answer(&mut self, k: usize, ack: Option<(cm::MavCmd, bool)>, unix: f64) -> Vec<Vec<u8>> {
            let beat =
                Beat { model: self.model[k], seq: self.seq[k], phase: self.phase[k], holding: false, fcu_link: true };
            let mut out = vec![self.codecs[k].encode(unix, &beat.heartbeat())];
            if let Some((cmd, ok)) = ack {
                out.push(self.codecs[k].encode(unix, &protocol::ack(cmd, ok)));
            }
            out
        }

        /// What the daemons send back for one frame of the station at `now`; `decide(k, order)`
        /// says whether daemon `k` takes the order.
        fn hear(&mut self, now: f64, frame: &[u8], decide: &dyn Fn(usize, u16, Order) -> bool) -> Vec<Vec<u8>> {
            let unix = UNIX0 + now;
            let Ok((h, m)) = self.rx.decode(unix, frame) else { panic!("the station's frame did not verify") };
            let mut out = Vec::new();
            for k in 0..self.codecs.len() {
                let ack = match protocol::classify(&h, &m, k as u8 + 1) {
                    Inbound::Subscribe => {
                        if k == 0 {
                            self.subscriptions.push(now);
                        }
                        None
                    }
                    Inbound::Command(c) => {
                        if k == 0 {
                            self.heard.push((now, c.key.id, c.order));
                        }
                        let take = decide(k, c.key.id, c.order);
                        match c.order {
                            Order::Model { model, .. } if take => {
                                self.model[k] = model;
                                self.seq[k] = crate::mesh::mode::after(self.seq[k]);
                                None
                            }
                            Order::Model { .. } => None,
                            Order::Flight(req) => {
                                if take {
                                    self.phase[k] = goal_of(req);
                                }
                                Some((CMD_FLIGHT, take))
                            }
                        }
                    }
                    _ => None,
                };
                out.extend(self.answer(k, ack, unix));
            }
            out
        }
    }

    /// Runs a procedure on the fake clock from t = 0 (datagrams delivered within the tick);
    /// returns its result and the time it ended.
    fn fly<T>(
        st: &mut Station,
        d: &mut Daemons,
        decide: &dyn Fn(usize, u16, Order) -> bool,
        mut poll: impl FnMut(&mut Station, f64, f64) -> Poll<T>,
    ) -> (T, f64) {
        for tick in 0..100_000 {
            let now = tick as f64 * DT;
            let mut frames: Vec<Vec<u8>> = st.subscription(now, UNIX0 + now).into_iter().collect();
            match poll(st, now, UNIX0 + now) {
                Poll::Done(r) => return (r, now),
                Poll::Send(f) => frames.extend(f),
            }
            for f in frames {
                for back in d.hear(now, &f, decide) {
                    st.hear(now, UNIX0 + now, &back);
                }
            }
        }
        panic!("the procedure never ended");
    }

    #[test]
    fn mode_listens_then_resends_until_the_timeout_and_names_the_daemon_that_did_not_switch() {
        let mut st = Station::new(vec![1, 2], KEY, 1);
        let mut d = Daemons::new(2);
        // Daemon 2 never switches.
        let decide = |k: usize, _: u16, _: Order| k == 0;
        let mut op = ModeSwitch::new(Model::Rigid, 42, 0.0, 1.5);
        let (r, end) = fly(&mut st, &mut d, &decide, |st, now, unix| op.poll(st, now, unix));
        assert_eq!((r.switched, r.missing), (vec![1], vec![2]));
        assert_eq!((r.model.as_str(), r.id), ("rigid", 42));
        // The first send after the listening; then every 0.3 s until 1.5 s after it.
        let sends: Vec<f64> = d.heard.iter().map(|h| h.0).collect();
        assert!((sends[0] - MODE_LISTEN_S).abs() < 1e-9, "{sends:?}");
        assert!(sends.windows(2).all(|w| (w[1] - w[0] - RESEND_EVERY_S).abs() < DT + 1e-9), "{sends:?}");
        assert!(d.heard.iter().all(|h| h.1 == 42 && h.2 == Order::Model { seq: SEQ_NEXT, model: Model::Rigid }));
        assert!((end - MODE_LISTEN_S - 1.5).abs() <= DT + 1e-9, "ended at {end}");
        assert!(
            (r.seconds - (end - MODE_LISTEN_S)).abs() < 1e-9 && (r.sent_unix - (UNIX0 + MODE_LISTEN_S)).abs() < 1e-6
        );
        assert_eq!(sends.len(), 5, "0.7 s, then 0.3 s apart until the timeout: {sends:?}");
        // The subscription every 50 ms throughout.
        assert!(d.subscriptions.windows(2).all(|w| (w[1] - w[0] - SUBSCRIBE_EVERY_S).abs() < DT + 1e-9));
        assert_eq!(st.refused_frames, 0, "the fake daemons' signed frames were taken");
    }

    #[test]
    fn mode_ends_when_every_daemon_shows_the_model_with_a_newer_sequence() {
        let mut st = Station::new(vec![1, 2], KEY, 1);
        let mut d = Daemons::new(2);
        // Both already rigid at sequence 5: only a newer sequence confirms.
        d.model = vec![Model::Rigid; 2];
        let decide = |_: usize, _: u16, _: Order| true;
        let mut op = ModeSwitch::new(Model::Rigid, 7, 0.0, 5.0);
        let (r, end) = fly(&mut st, &mut d, &decide, |st, now, unix| op.poll(st, now, unix));
        assert_eq!((r.switched, r.missing), (vec![1, 2], vec![]));
        assert_eq!(d.seq, vec![6, 6]);
        assert_eq!(d.heard.len(), 1, "one send confirmed within the tick");
        assert!((end - MODE_LISTEN_S - DT).abs() < 1e-9, "confirmed on the next poll: {end}");
    }

    #[test]
    fn swarm_no_wait_stops_once_every_daemon_answered() {
        let mut st = Station::new(vec![1, 2, 3], KEY, 1);
        let mut d = Daemons::new(2);
        let decide = |k: usize, _: u16, _: Order| k == 0;
        let mut op = FlightAsk::new(Request::Arm, 9, 0.0, 2.0);
        let (r, end) = fly(&mut st, &mut d, &decide, |st, now, unix| op.poll(st, now, unix));
        assert_eq!((r.accepted, r.refused, r.silent), (vec![1], vec![2], vec![3]));
        assert_eq!(r.command, "arm");
        assert!((end - 2.0).abs() < 1e-9, "sysid 3 never answers: the timeout ends it at {end}");
        assert_eq!(d.heard.len(), 7, "0 to 1.8 s every 0.3 s");
    }

    #[test]
    fn swarm_waits_for_the_goal_and_asks_a_refusing_drone_again_under_a_fresh_id() {
        let mut st = Station::new(vec![1, 2], KEY, 1);
        let mut d = Daemons::new(2);
        // Daemon 2 refuses the first id, takes the second.
        let decide = |k: usize, id: u16, _: Order| k == 0 || id != 100;
        let mut op = FlightWait::new(Request::Takeoff, [100u16, 101, 102].into_iter(), 0.0, 30.0);
        let (r, end) = fly(&mut st, &mut d, &decide, |st, now, unix| op.poll(st, now, unix));
        assert!(r.all_reached(), "{r:?}");
        assert_eq!(r.goal, "hovering");
        assert!(r.silent.is_empty() && r.drones.iter().all(|o| o.accepted && o.refusal.is_none()), "{r:?}");
        let ids: Vec<u16> = d.heard.iter().map(|h| h.1).collect();
        assert_eq!(ids.first(), Some(&100));
        assert_eq!(ids.last(), Some(&101), "renewed once: {ids:?}");
        let renewed = d.heard.iter().find(|h| h.1 == 101).unwrap().0;
        assert!(
            (renewed - RENEW_REFUSED_S).abs() < 1e-9,
            "a fresh id {RENEW_REFUSED_S} s after the refusal: {renewed}"
        );
        assert!(end < renewed + 0.1, "done once both hover: {end}");
    }

    #[test]
    fn swarm_gives_up_on_a_drone_never_heard() {
        let mut st = Station::new(vec![1, 2], KEY, 1);
        let mut d = Daemons::new(1);
        let decide = |_: usize, _: u16, _: Order| true;
        let mut op = FlightWait::new(Request::Land, std::iter::repeat(5), 0.0, 60.0);
        let (r, end) = fly(&mut st, &mut d, &decide, |st, now, unix| op.poll(st, now, unix));
        assert_eq!(r.silent, vec![2]);
        assert!(r.drones[0].reached && !r.drones[1].reached);
        assert!(end > SILENT_GIVE_UP_S && end <= SILENT_GIVE_UP_S + DT + 1e-9, "given up at {end}");
    }
}
