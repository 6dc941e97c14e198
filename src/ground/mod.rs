//! The ground station (`stencil mode`, `stencil status`, `stencil swarm`, `stencil keygen`):
//! system id 255, component 190, on an ephemeral UDP port; it sends to the daemons' mesh
//! addresses, signs with the swarm's key when there is one, and hears their status. Blocking
//! std sockets: these are one-shot command-line tools. [`table`] draws `stencil status`.

pub mod table;

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::common::{self as cm, MavMessage};
use mavlink::MavHeader;
use serde::Serialize;

use crate::mesh::protocol::Phase;

use crate::formation::Model;
use crate::mesh::mode::newer;
use crate::mesh::protocol::{
    self, Beat, Command, CommandKey, Request, CMD_FLIGHT, CMD_SET_MODEL, COMPONENT, FORCES_NAME, FRAME_IDS,
    GROUND_COMPONENT, GROUND_SYSID, SEQ_NEXT,
};
use crate::mesh::signing::{GuardState, DEFAULT_WINDOW_S};
use crate::mesh::wire::Codec;

/// Subscription heartbeats per second: each earns the daemon's reply budget its own size
/// (docs/protocol.md): 20 Hz pays for the status at 2 Hz and the autopilot's mode and battery
/// at 1 Hz.
const SUBSCRIBE_EVERY: Duration = Duration::from_millis(50);
/// Commands are repeated this often until answered (copies are deduplicated by id).
const RESEND_EVERY: Duration = Duration::from_millis(300);
/// A waited command stops waiting for a drone never heard at all after this long (its daemon
/// is gone: it has been asked every [`RESEND_EVERY`]); the others are still waited for.
const SILENT_GIVE_UP: Duration = Duration::from_secs(10);

/// One daemon as the ground sees it.
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize)]
pub struct Row {
    pub sysid: u8,
    pub model: Option<String>,
    pub model_seq: Option<u16>,
    pub phase: Option<String>,
    pub holding: bool,
    pub fcu_link: bool,
    pub position: Option<[f32; 3]>,
    /// The reported velocity NED, m s⁻¹ (LOCAL_POSITION_NED vx, vy, vz).
    #[serde(default)]
    pub velocity: Option<[f32; 3]>,
    #[serde(skip)]
    pub position_at: Option<Instant>,
    pub position_age_s: Option<f64>,
    pub force: Option<f32>,
    pub chi: Option<f32>,
    pub x: Option<f32>,
    /// Height above the swarm origin, m (−position down).
    #[serde(default)]
    pub altitude_m: Option<f32>,
    /// The autopilot's firmware (`px4`, `ardupilot`) and its mode by the firmware's own name
    /// (`OFFBOARD`, `AUTO.LOITER`, `GUIDED`, `LAND`).
    #[serde(default)]
    pub autopilot: Option<String>,
    #[serde(default)]
    pub autopilot_mode: Option<String>,
    /// The autopilot's battery: pack voltage (V), current (A), remaining capacity (%).
    #[serde(default)]
    pub battery_v: Option<f32>,
    #[serde(default)]
    pub battery_a: Option<f32>,
    #[serde(default)]
    pub battery_pct: Option<u8>,
    /// The autopilot's last arm refusal, in its own words (e.g. `PreArm: …`).
    #[serde(default)]
    pub refusal: Option<String>,
    #[serde(skip)]
    pub refusal_id: Option<u16>,
    #[serde(skip)]
    pub refusal_at: Option<Instant>,
}

/// What `stencil mode` found.
#[derive(Clone, Debug, Serialize)]
pub struct ModeResult {
    pub model: String,
    pub id: u16,
    /// UNIX time of the first send.
    pub sent_unix: f64,
    /// Seconds until the last daemon confirmed (or the timeout).
    pub seconds: f64,
    /// System ids whose HEARTBEAT shows the new model.
    pub switched: Vec<u8>,
    /// Roster members that did not confirm.
    pub missing: Vec<u8>,
}

/// One drone's outcome of a waited `stencil swarm` command.
#[derive(Clone, Debug, Serialize)]
pub struct DroneOutcome {
    pub sysid: u8,
    pub accepted: bool,
    /// The flight phase its last heartbeat showed (None: never heard).
    pub phase: Option<String>,
    /// It reached the command's goal phase.
    pub reached: bool,
    /// Its autopilot's refusal heard while this command was asked (arm: e.g. ArduPilot's
    /// `PreArm: Need Position Estimate`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refusal: Option<String>,
}

/// What a waited `stencil swarm` command found: every drone's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct WaitResult {
    pub command: String,
    /// The phase every drone had to reach.
    pub goal: String,
    pub seconds: f64,
    pub drones: Vec<DroneOutcome>,
    /// Roster members that never answered.
    pub silent: Vec<u8>,
}

impl WaitResult {
    pub fn all_reached(&self) -> bool {
        self.drones.iter().all(|d| d.reached)
    }
}

/// The phase a flight command brings a drone to: armed; at altitude (hovering); in formation;
/// landed and disarmed (idle).
pub fn goal_of(req: Request) -> Phase {
    match req {
        Request::Arm => Phase::Armed,
        Request::Takeoff => Phase::Hovering,
        Request::Start => Phase::Formation,
        Request::Land => Phase::Idle,
    }
}

/// What `stencil swarm` found.
#[derive(Clone, Debug, Serialize)]
pub struct FlightResult {
    pub command: String,
    pub accepted: Vec<u8>,
    pub refused: Vec<u8>,
    /// Roster members that did not answer at all.
    pub silent: Vec<u8>,
}

pub struct Ground {
    sock: UdpSocket,
    daemons: Vec<SocketAddr>,
    roster: Vec<u8>,
    codec: Codec,
    last_subscribe: Option<Instant>,
    pub rows: BTreeMap<u8, Row>,
    pub acks: BTreeMap<u8, cm::MavResult>,
    /// Frames dropped: malformed, unsigned or badly signed on a signed mesh.
    pub refused_frames: u64,
}

fn unix_now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// A random command id, below the frame-derived ones ([`FRAME_IDS`]: those are forgotten soon).
pub fn command_id() -> u16 {
    random_u16() % (FRAME_IDS - 1) + 1
}

/// A random non-zero 16-bit value (the signing link id).
pub fn random_u16() -> u16 {
    let mut b = [0u8; 2];
    if getrandom::fill(&mut b).is_err() {
        // No OS randomness: the clock's low bits still differ between runs.
        b = ((unix_now() * 1e6) as u64 as u16).to_le_bytes();
    }
    u16::from_le_bytes(b).max(1)
}

impl Ground {
    /// A ground station for daemons at `daemons`, expecting the `roster`'s system ids, signing
    /// with `key` if the swarm is signed.
    pub fn new(daemons: Vec<SocketAddr>, roster: Vec<u8>, key: Option<[u8; 32]>) -> std::io::Result<Self> {
        let local = if daemons.iter().all(|a| a.ip().is_loopback()) { "127.0.0.1:0" } else { "0.0.0.0:0" };
        let sock = UdpSocket::bind(local)?;
        sock.set_broadcast(true)?;
        sock.set_read_timeout(Some(Duration::from_millis(20)))?;
        // Each run signs on its own link id: two ground tools at once are two streams.
        let codec = Codec::new(GROUND_SYSID, GROUND_COMPONENT, key).with_signing_state(
            random_u16() as u8,
            DEFAULT_WINDOW_S,
            &GuardState::default(),
        );
        Ok(Self {
            sock,
            daemons,
            roster,
            codec,
            last_subscribe: None,
            rows: BTreeMap::new(),
            acks: BTreeMap::new(),
            refused_frames: 0,
        })
    }

    pub fn signed(&self) -> bool {
        self.codec.signed()
    }

    fn send(&mut self, m: &MavMessage, to: Option<SocketAddr>) {
        let frame = self.codec.encode(unix_now(), m);
        let targets = to.map(|t| vec![t]).unwrap_or_else(|| self.daemons.clone());
        for t in targets {
            let _ = self.sock.send_to(&frame, t);
        }
    }

    /// A GCS HEARTBEAT to every daemon: each sends its status here while the credit lasts.
    pub fn subscribe(&mut self) {
        self.send(&protocol::ground_heartbeat(), None);
        self.last_subscribe = Some(Instant::now());
    }

    /// Hears for `d`, updating rows and acks, renewing the subscription as it goes.
    pub fn listen(&mut self, d: Duration) {
        let end = Instant::now() + d;
        let mut buf = [0u8; 2048];
        while Instant::now() < end {
            if self.last_subscribe.is_none_or(|t| t.elapsed() >= SUBSCRIBE_EVERY) {
                self.subscribe();
            }
            let Ok((n, _)) = self.sock.recv_from(&mut buf) else { continue };
            match self.codec.decode(unix_now(), &buf[..n]) {
                Ok((h, m)) => self.hear(&h, &m),
                Err(_) => self.refused_frames += 1,
            }
        }
    }

    fn hear(&mut self, h: &MavHeader, m: &MavMessage) {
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
                        row.refusal_at = Some(Instant::now());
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
                row.position_at = Some(Instant::now());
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

    /// The status rows with ages filled in.
    pub fn table(&mut self) -> Vec<Row> {
        let now = Instant::now();
        self.rows
            .values_mut()
            .map(|r| {
                r.position_age_s = r.position_at.map(|t| (now - t).as_secs_f64());
                r.clone()
            })
            .collect()
    }

    /// Switches the swarm's model: a "next" command (sequence 0, so whatever sequence the swarm
    /// holds, this one is newer) sent to `to` or to every daemon, repeated until every roster
    /// member's HEARTBEAT shows the new model with a newer sequence than before, or `timeout`.
    pub fn mode(&mut self, model: Model, to: Option<SocketAddr>, timeout: Duration) -> ModeResult {
        self.listen(Duration::from_millis(700));
        let before: BTreeMap<u8, u16> = self.rows.iter().filter_map(|(id, r)| Some((*id, r.model_seq?))).collect();
        let id = command_id();
        let cmd = Command::model(CommandKey { origin: GROUND_SYSID, id }, SEQ_NEXT, model).encode();
        self.acks.clear();
        let t0 = Instant::now();
        let sent_unix = unix_now();
        let want = model.to_string();
        let mut last_send: Option<Instant> = None;
        loop {
            if last_send.is_none_or(|t| t.elapsed() >= RESEND_EVERY) {
                self.send(&cmd, to);
                last_send = Some(Instant::now());
            }
            self.listen(Duration::from_millis(20));
            let switched: Vec<u8> = self
                .roster
                .iter()
                .copied()
                .filter(|id| {
                    self.rows.get(id).is_some_and(|r| {
                        r.model.as_deref() == Some(want.as_str())
                            && r.model_seq.is_some_and(|s| before.get(id).is_none_or(|b| newer(s, *b)))
                    })
                })
                .collect();
            if switched.len() == self.roster.len() || t0.elapsed() > timeout {
                let missing = self.roster.iter().copied().filter(|id| !switched.contains(id)).collect();
                return ModeResult {
                    model: want,
                    id,
                    sent_unix,
                    seconds: t0.elapsed().as_secs_f64(),
                    switched,
                    missing,
                };
            }
        }
    }

    /// Sends a flight command to every daemon (repeated, one id) until every roster member
    /// answered or `timeout`.
    pub fn flight(&mut self, req: Request, timeout: Duration) -> FlightResult {
        let cmd = Command::flight(CommandKey { origin: GROUND_SYSID, id: command_id() }, req).encode();
        self.acks.clear();
        let t0 = Instant::now();
        while t0.elapsed() < timeout && self.acks.len() < self.roster.len() {
            self.send(&cmd, None);
            self.listen(RESEND_EVERY);
        }
        let ok = cm::MavResult::MAV_RESULT_ACCEPTED;
        let by = |f: &dyn Fn(&cm::MavResult) -> bool| -> Vec<u8> {
            self.acks.iter().filter(|(_, r)| f(r)).map(|(id, _)| *id).collect()
        };
        let (accepted, refused) = (by(&|r| *r == ok), by(&|r| *r != ok));
        let silent = self.roster.iter().copied().filter(|id| !self.acks.contains_key(id)).collect();
        FlightResult { command: format!("{req:?}").to_lowercase(), accepted, refused, silent }
    }
}

impl Ground {
    /// Sends a flight command and waits until every roster member has reached its goal phase
    /// ([`goal_of`]) or `timeout`: members that refuse (an autopilot not ready yet, a phase
    /// still in progress, an arm its autopilot refused — its text is kept for the outcome)
    /// are asked again each second with a fresh command id; members never heard at all are
    /// given up after [`SILENT_GIVE_UP`].
    pub fn flight_and_wait(&mut self, req: Request, timeout: Duration) -> WaitResult {
        let goal = goal_of(req).name();
        let t0 = Instant::now();
        let mut accepted: BTreeMap<u8, bool> = BTreeMap::new();
        let mut cmd = Command::flight(CommandKey { origin: GROUND_SYSID, id: command_id() }, req).encode();
        let mut last_new_id = Instant::now();
        let mut refusals: BTreeMap<u8, String> = BTreeMap::new();
        self.acks.clear();
        loop {
            let reached = |g: &Self, id: &u8| g.rows.get(id).is_some_and(|r| r.phase.as_deref() == Some(goal));
            let gone = |g: &Self, id: &u8| {
                t0.elapsed() > SILENT_GIVE_UP && !g.rows.contains_key(id) && !accepted.contains_key(id)
            };
            let done =
                self.roster.iter().all(|id| (accepted.get(id) == Some(&true) && reached(self, id)) || gone(self, id));
            if done || t0.elapsed() > timeout {
                let drones = self
                    .roster
                    .iter()
                    .map(|&id| DroneOutcome {
                        sysid: id,
                        accepted: accepted.get(&id) == Some(&true),
                        phase: self.rows.get(&id).and_then(|r| r.phase.clone()),
                        reached: accepted.get(&id) == Some(&true) && reached(self, &id),
                        refusal: refusals.get(&id).cloned(),
                    })
                    .collect();
                let silent = self.roster.iter().copied().filter(|id| !accepted.contains_key(id)).collect();
                return WaitResult {
                    command: format!("{req:?}").to_lowercase(),
                    goal: goal.into(),
                    seconds: t0.elapsed().as_secs_f64(),
                    drones,
                    silent,
                };
            }
            // An arm its daemon took but its autopilot refused (a refusal heard since this
            // command id, the drone back to idle) is a refusal too: asked again, and named.
            if req == Request::Arm {
                for id in &self.roster {
                    let Some(r) = self.rows.get(id) else { continue };
                    if r.refusal_at.is_some_and(|t| t >= last_new_id) && r.phase.as_deref() == Some("idle") {
                        refusals.insert(*id, r.refusal.clone().unwrap_or_default());
                        accepted.insert(*id, false);
                        self.acks.insert(*id, cm::MavResult::MAV_RESULT_DENIED);
                    }
                }
            }
            let refused = self.acks.values().any(|r| *r != cm::MavResult::MAV_RESULT_ACCEPTED);
            if refused && last_new_id.elapsed() >= Duration::from_secs(1) {
                cmd = Command::flight(CommandKey { origin: GROUND_SYSID, id: command_id() }, req).encode();
                last_new_id = Instant::now();
                self.acks.retain(|_, r| *r == cm::MavResult::MAV_RESULT_ACCEPTED);
            }
            if self.roster.iter().any(|id| accepted.get(id) != Some(&true)) {
                self.send(&cmd, None);
            }
            self.listen(RESEND_EVERY);
            for (id, r) in &self.acks {
                let ok = *r == cm::MavResult::MAV_RESULT_ACCEPTED;
                let e = accepted.entry(*id).or_insert(ok);
                *e |= ok;
            }
            for id in &self.roster {
                if reached(self, id) {
                    refusals.remove(id);
                }
            }
        }
    }
}

/// `stencil keygen`: a new random 32-byte swarm key, as 64 hex digits.
pub fn new_key_hex() -> Result<String, getrandom::Error> {
    let mut k = [0u8; 32];
    getrandom::fill(&mut k)?;
    Ok(k.iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two fake daemons on one loopback socket: sysid 1 switches when told, sysid 2 never does.
    fn fake_swarm(key: Option<[u8; 32]>) -> (SocketAddr, std::thread::JoinHandle<()>) {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
        let addr = sock.local_addr().unwrap();
        let t = std::thread::spawn(move || {
            let mut codecs = [1u8, 2].map(|id| Codec::new(id, COMPONENT, key));
            let mut rx = Codec::new(1, COMPONENT, key);
            let mut model = [Model::Floppy; 2];
            let mut seq = [5u16; 2];
            let end = Instant::now() + Duration::from_secs(4);
            let mut buf = [0u8; 512];
            while Instant::now() < end {
                let Ok((n, from)) = sock.recv_from(&mut buf) else { continue };
                // Answers every datagram (a status burst), obeys only valid model commands.
                if let Ok((h, m)) = rx.decode(unix_now(), &buf[..n]) {
                    if let crate::mesh::protocol::Inbound::Command(c) = protocol::classify(&h, &m, 1) {
                        if let protocol::Order::Model { model: want, .. } = c.order {
                            model[0] = want;
                            seq[0] = crate::mesh::mode::after(seq[0]);
                        }
                    }
                }
                for k in 0..2 {
                    let beat = Beat {
                        model: model[k],
                        seq: seq[k],
                        phase: protocol::Phase::Formation,
                        holding: false,
                        fcu_link: true,
                    };
                    let _ = sock.send_to(&codecs[k].encode(unix_now(), &beat.heartbeat()), from);
                }
            }
        });
        (addr, t)
    }

    #[test]
    fn mode_confirms_from_heartbeats_and_names_the_daemon_that_did_not_switch() {
        let key = Some([9u8; 32]);
        let (addr, t) = fake_swarm(key);
        let mut g = Ground::new(vec![addr], vec![1, 2], key).unwrap();
        let r = g.mode(Model::Rigid, None, Duration::from_millis(1500));
        assert_eq!((r.switched, r.missing), (vec![1], vec![2]));
        assert_eq!(g.refused_frames, 0, "the fake daemons' signed frames were taken");
        t.join().unwrap();
    }

    #[test]
    fn a_ground_with_another_key_takes_nothing_from_the_swarm() {
        let (addr, t) = fake_swarm(Some([9u8; 32]));
        let mut other = Ground::new(vec![addr], vec![1, 2], Some([1u8; 32])).unwrap();
        other.listen(Duration::from_millis(500));
        assert!(other.rows.is_empty() && other.refused_frames > 0, "{} refused", other.refused_frames);
        t.join().unwrap();
    }
}
