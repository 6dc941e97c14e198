//! Every message of the mesh, in one place: who is who (system and component ids), the two
//! swarm commands (model switch, flight sequence) with their parameter layout, the daemon's
//! HEARTBEAT status word, the position report, the DEBUG_VECT forces and the acks. Pure: typed
//! values ↔ `mavlink` messages. docs/protocol.md is the same table in prose.

use mavlink::dialects::common::{
    MavAutopilot, MavBatteryFunction, MavBatteryType, MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity,
    MavState, MavType, BATTERY_STATUS_DATA, COMMAND_ACK_DATA, COMMAND_LONG_DATA, DEBUG_VECT_DATA, HEARTBEAT_DATA,
    LOCAL_POSITION_NED_DATA, NAMED_VALUE_INT_DATA, STATUSTEXT_DATA,
};
use mavlink::MavHeader;
use serde::Serialize;
use thiserror::Error;

use crate::fcu::battery::Battery;
use crate::fcu::flavour::Flavour;
use crate::formation::{Model, Point};

/// MAV_COMP_ID_ONBOARD_COMPUTER: the daemon is this component of its vehicle's system id.
pub const COMPONENT: u8 = 191;
/// The ground tools' system id (as MAVProxy and QGroundControl use) and component
/// (MAV_COMP_ID_MISSIONPLANNER).
pub const GROUND_SYSID: u8 = 255;
pub const GROUND_COMPONENT: u8 = 190;
/// Switches the swarm's model (MAV_CMD_USER_1: no autopilot interprets it).
pub const CMD_SET_MODEL: MavCmd = MavCmd::MAV_CMD_USER_1;
/// The flight sequence (MAV_CMD_USER_2).
pub const CMD_FLIGHT: MavCmd = MavCmd::MAV_CMD_USER_2;
/// Command ids from here up are a bare command's own (`FRAME_IDS | sequence byte`, for
/// senders that give no id); ground tools draw their ids below ([`crate::mesh::commands`]).
pub const FRAME_IDS: u16 = 0xFF00;
/// A model command's sequence number 0: "the next one after whatever you hold" (the stateless
/// form for ground stations that do not track the swarm's sequence).
pub const SEQ_NEXT: u16 = 0;

/// How often a daemon sends its status (HEARTBEAT and STATUSTEXT) to the mesh, Hz: part of the
/// protocol, since peers and ground stations judge staleness and link budgets by it.
pub const STATUS_HZ: f64 = 2.0;

/// HEARTBEAT custom_mode of a daemon: bit 0 model, bits 4–7 phase, bit 8 holding, bit 9 link,
/// bits 16–31 the model's sequence number.
const BEAT_RIGID: u32 = 1;
const BEAT_PHASE_SHIFT: u32 = 4;
const BEAT_HOLDING: u32 = 1 << 8;
const BEAT_LINK: u32 = 1 << 9;
const BEAT_SEQ_SHIFT: u32 = 16;
/// DEBUG_VECT name of a daemon's forces report.
pub const FORCES_NAME: &str = "stencil";
/// NAMED_VALUE_INT names of a daemon's report of its autopilot's mode (value: the autopilot's
/// HEARTBEAT custom_mode, bit for bit), one per flavour: the name says how to read the value.
pub const PX4_MODE_NAME: &str = "px4_mode";
pub const APM_MODE_NAME: &str = "apm_mode";
/// Seconds between a daemon's reports of its autopilot (mode, battery) to subscribers: every
/// status tick (2 Hz; below 0.5 s so that timer jitter cannot skip a tick).
pub const AUTOPILOT_REPORT_EVERY_S: f64 = 0.4;

/// Where a drone is in the flight sequence (as its HEARTBEAT reports it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// On the ground, disarmed (or not yet known).
    Idle = 0,
    Arming = 1,
    /// Armed on the ground, waiting for `takeoff`.
    Armed = 2,
    TakingOff = 3,
    /// In the air, the autopilot holding position; waiting for `start`.
    Hovering = 4,
    /// Streaming hold setpoints before asking for OFFBOARD / GUIDED.
    Starting = 5,
    /// External control: flying to the slot.
    Forming = 6,
    /// External control: flying the formation.
    Formation = 7,
    Landing = 8,
}

impl Phase {
    pub fn from_u8(v: u8) -> Option<Self> {
        use Phase::*;
        [Idle, Arming, Armed, TakingOff, Hovering, Starting, Forming, Formation, Landing].get(v as usize).copied()
    }

    pub fn name(self) -> &'static str {
        use Phase::*;
        match self {
            Idle => "idle",
            Arming => "arming",
            Armed => "armed",
            TakingOff => "taking-off",
            Hovering => "hovering",
            Starting => "starting",
            Forming => "forming",
            Formation => "formation",
            Landing => "landing",
        }
    }

    /// Whether the daemon streams setpoints in this phase.
    pub fn streams(self) -> bool {
        matches!(self, Phase::Starting | Phase::Forming | Phase::Formation)
    }
}

/// A flight-sequence command (`stencil swarm …`), param1 of [`CMD_FLIGHT`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Request {
    Arm = 1,
    Takeoff = 2,
    Start = 3,
    Land = 4,
}

impl Request {
    pub fn from_param(p: f32) -> Option<Self> {
        [Request::Arm, Request::Takeoff, Request::Start, Request::Land].into_iter().find(|r| *r as u8 as f32 == p)
    }
}

impl std::str::FromStr for Request {
    type Err = UnknownRequest;
    fn from_str(s: &str) -> Result<Self, UnknownRequest> {
        match s {
            "arm" => Ok(Request::Arm),
            "takeoff" => Ok(Request::Takeoff),
            "start" => Ok(Request::Start),
            "land" => Ok(Request::Land),
            _ => Err(UnknownRequest(s.to_string())),
        }
    }
}

/// A name that is no flight command (`stencil swarm NAME`).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown flight command {0:?}: arm, takeoff, start or land")]
pub struct UnknownRequest(pub String);

/// Who issued a command and its identifier there: the key of at-most-once delivery. Relays
/// keep it, so every copy of one command has the same key however it travelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CommandKey {
    pub origin: u8,
    pub id: u16,
}

/// What a command asks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Fly this model; `seq` orders model commands ([`SEQ_NEXT`]: after the one held).
    Model {
        seq: u16,
        model: Model,
    },
    Flight(Request),
}

/// A swarm command as it travels: COMMAND_LONG with
/// - model: param1 model (0 floppy, 1 rigid), param2 seq, param3 origin, param4 id;
/// - flight: param1 request (1–4), param2 id, param3 origin.
///
/// Origin 0 means "the sender" (the header's system id); id 0 means "this frame" (one derived
/// from the frame's sequence byte, [`FRAME_IDS`]), so MAVProxy's `long USER_1 1` still works.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Command {
    pub key: CommandKey,
    pub order: Order,
    /// target_system: 0 = every daemon.
    pub target: u8,
}

/// Why a frame that claims to be a command was not taken as one.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum Malformed {
    #[error("model command param1 {0} is neither 0 (floppy) nor 1 (rigid)")]
    Model(f32),
    #[error("flight command param1 {0} is not 1 arm, 2 takeoff, 3 start or 4 land")]
    Flight(f32),
    #[error("{field} {value} is not an integer in 0…{max}")]
    Integer { field: &'static str, value: f32, max: u32 },
}

fn integer(field: &'static str, value: f32, max: u32) -> Result<u32, Malformed> {
    let ok = value.is_finite() && value.fract() == 0.0 && (0.0..=max as f32).contains(&value);
    ok.then_some(value as u32).ok_or(Malformed::Integer { field, value, max })
}

impl Command {
    pub fn model(key: CommandKey, seq: u16, model: Model) -> Self {
        Self { key, order: Order::Model { seq, model }, target: 0 }
    }

    pub fn flight(key: CommandKey, req: Request) -> Self {
        Self { key, order: Order::Flight(req), target: 0 }
    }

    pub fn encode(&self) -> MavMessage {
        let (command, p1, p2, p4) = match self.order {
            Order::Model { seq, model } => {
                (CMD_SET_MODEL, (model == Model::Rigid) as u8 as f32, seq as f32, self.key.id as f32)
            }
            Order::Flight(r) => (CMD_FLIGHT, r as u8 as f32, self.key.id as f32, 0.0),
        };
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p1,
            param2: p2,
            param3: self.key.origin as f32,
            param4: p4,
            command,
            target_system: self.target,
            target_component: 0,
            ..Default::default()
        })
    }

    /// The command in a COMMAND_LONG (`None`: not one of ours).
    pub fn decode(h: &MavHeader, c: &COMMAND_LONG_DATA) -> Option<Result<Self, Malformed>> {
        if c.command != CMD_SET_MODEL && c.command != CMD_FLIGHT {
            return None;
        }
        Some(Self::decode_ours(h, c))
    }

    fn decode_ours(h: &MavHeader, c: &COMMAND_LONG_DATA) -> Result<Self, Malformed> {
        let origin = match integer("param3 (origin)", c.param3, 255)? as u8 {
            0 => h.system_id as u8,
            o => o,
        };
        // A frame's own identity, for senders that give no id: each frame is its own command.
        let frame_id = FRAME_IDS | h.sequence as u16;
        let order = if c.command == CMD_SET_MODEL {
            let model = if c.param1 == 0.0 {
                Model::Floppy
            } else if c.param1 == 1.0 {
                Model::Rigid
            } else {
                return Err(Malformed::Model(c.param1));
            };
            let seq = integer("param2 (sequence)", c.param2, u16::MAX as u32)? as u16;
            let id = integer("param4 (id)", c.param4, u16::MAX as u32)? as u16;
            let id = if id != 0 {
                id
            } else if seq != SEQ_NEXT {
                seq
            } else {
                frame_id
            };
            return Ok(Self {
                key: CommandKey { origin, id },
                order: Order::Model { seq, model },
                target: c.target_system,
            });
        } else {
            Order::Flight(Request::from_param(c.param1).ok_or(Malformed::Flight(c.param1))?)
        };
        let id = match integer("param2 (id)", c.param2, u16::MAX as u32)? as u16 {
            0 => frame_id,
            id => id,
        };
        Ok(Self { key: CommandKey { origin, id }, order, target: c.target_system })
    }

    /// The same command, to be relayed to everyone: explicit origin and id.
    pub fn relayed(&self) -> Self {
        Self { target: 0, ..*self }
    }

    pub fn for_system(&self, sysid: u8) -> bool {
        self.target == 0 || self.target == sysid
    }
}

/// The status a daemon's HEARTBEAT carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Beat {
    pub model: Model,
    pub seq: u16,
    pub phase: Phase,
    /// Holding position (the force cannot be computed, or the own position is not trusted).
    pub holding: bool,
    /// The autopilot link is up.
    pub fcu_link: bool,
}

impl Beat {
    pub fn custom_mode(&self) -> u32 {
        let model = if self.model == Model::Rigid { BEAT_RIGID } else { 0 };
        let flags = if self.holding { BEAT_HOLDING } else { 0 } | if self.fcu_link { BEAT_LINK } else { 0 };
        model | (self.phase as u32) << BEAT_PHASE_SHIFT | flags | (self.seq as u32) << BEAT_SEQ_SHIFT
    }

    pub fn heartbeat(&self) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: self.custom_mode(),
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    /// A daemon's status from its HEARTBEAT (None: not a daemon's heartbeat).
    pub fn decode(hb: &HEARTBEAT_DATA) -> Option<Self> {
        if hb.mavtype != MavType::MAV_TYPE_ONBOARD_CONTROLLER {
            return None;
        }
        let c = hb.custom_mode;
        Some(Self {
            model: if c & BEAT_RIGID != 0 { Model::Rigid } else { Model::Floppy },
            seq: (c >> BEAT_SEQ_SHIFT) as u16,
            phase: Phase::from_u8(((c >> BEAT_PHASE_SHIFT) & 0xF) as u8)?,
            holding: c & BEAT_HOLDING != 0,
            fcu_link: c & BEAT_LINK != 0,
        })
    }
}

/// A ground station's HEARTBEAT: subscribes it to the daemon's status.
pub fn ground_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// |F|/m (the setpoint before clamping, m s⁻²), χ_i (m²) and X (m²) as a DEBUG_VECT.
pub fn forces(time_usec: u64, force: f64, chi: f64, x: f64) -> MavMessage {
    MavMessage::DEBUG_VECT(DEBUG_VECT_DATA {
        time_usec,
        x: force as f32,
        y: chi as f32,
        z: x as f32,
        name: FORCES_NAME.into(),
    })
}

/// The autopilot's mode as a daemon reports it: NAMED_VALUE_INT `px4_mode` / `apm_mode` with the
/// autopilot's own HEARTBEAT custom_mode.
pub fn autopilot_mode(time_boot_ms: u32, flavour: Flavour, custom_mode: u32) -> MavMessage {
    let name = match flavour {
        Flavour::Px4 => PX4_MODE_NAME,
        Flavour::ArduPilot => APM_MODE_NAME,
    };
    MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA { time_boot_ms, value: custom_mode as i32, name: name.into() })
}

/// The (flavour, custom_mode) of an autopilot mode report (None: another NAMED_VALUE_INT).
pub fn decode_autopilot_mode(m: &NAMED_VALUE_INT_DATA) -> Option<(Flavour, u32)> {
    let flavour = match m.name.to_str().ok()? {
        PX4_MODE_NAME => Flavour::Px4,
        APM_MODE_NAME => Flavour::ArduPilot,
        _ => return None,
    };
    Some((flavour, m.value as u32))
}

/// The autopilot's battery as a daemon reports it: BATTERY_STATUS id 0 with the pack voltage in
/// cell 0 (the standard's form for a battery whose cells are not monitored).
pub fn battery(b: &Battery) -> MavMessage {
    let (voltages, current_battery, battery_remaining) = b.to_fields();
    MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
        current_consumed: -1,
        energy_consumed: -1,
        temperature: i16::MAX,
        voltages,
        current_battery,
        id: 0,
        battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
        mavtype: MavBatteryType::MAV_BATTERY_TYPE_UNKNOWN,
        battery_remaining,
        ..Default::default()
    })
}

/// What a BATTERY_STATUS says of battery 0 (None: another battery, or nothing known).
pub fn decode_battery(m: &BATTERY_STATUS_DATA) -> Option<Battery> {
    (m.id == 0).then(|| Battery::from_fields(&m.voltages, m.current_battery, m.battery_remaining))?
}

/// NAMED_VALUE_INT name of a daemon's arm-refusal number (the STATUSTEXT after it is the text).
pub const REFUSAL_NAME: &str = "arm_refuse";

/// An autopilot's arm refusal as a daemon repeats it: NAMED_VALUE_INT `arm_refuse` with the
/// refusal's number `n` (so repeats of one refusal are told from the next), then STATUSTEXT
/// (warning) with the autopilot's own text (at most 50 bytes). (STATUSTEXT's own `id` is a
/// MAVLink 2 extension the lean daemon build does not have.)
pub fn refusal(time_boot_ms: u32, n: u16, text: &str) -> [MavMessage; 2] {
    let mut end = text.len().min(50);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    [
        MavMessage::NAMED_VALUE_INT(NAMED_VALUE_INT_DATA { time_boot_ms, value: n as i32, name: REFUSAL_NAME.into() }),
        MavMessage::STATUSTEXT(STATUSTEXT_DATA {
            severity: MavSeverity::MAV_SEVERITY_WARNING,
            text: text[..end].into(),
            ..Default::default()
        }),
    ]
}

/// The number of a refusal report (None: another NAMED_VALUE_INT).
pub fn decode_refusal_number(m: &NAMED_VALUE_INT_DATA) -> Option<u16> {
    m.name.to_str().ok().filter(|n| *n == REFUSAL_NAME).map(|_| m.value as u16)
}

/// A daemon's STATUSTEXT: the text of its last refusal report.
pub fn decode_text(m: &STATUSTEXT_DATA) -> String {
    m.text.to_str().unwrap_or("").trim_end_matches('\0').to_string()
}

/// A position report in the swarm's local NED frame, extrapolated by the sender to the send time.
pub fn state(time_boot_ms: u32, position_ned: [f64; 3], velocity_ned: [f64; 3]) -> MavMessage {
    let [x, y, z] = position_ned.map(|c| c as f32);
    let [vx, vy, vz] = velocity_ned.map(|c| c as f32);
    MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { time_boot_ms, x, y, z, vx, vy, vz })
}

/// A peer's position report: the sender's clock and its horizontal (north, east) state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateReport {
    pub time_boot_ms: u32,
    pub position: Point<2>,
    pub velocity: Point<2>,
}

pub fn state_report(p: &LOCAL_POSITION_NED_DATA) -> StateReport {
    StateReport {
        time_boot_ms: p.time_boot_ms,
        position: Point::<2>::new(p.x as f64, p.y as f64),
        velocity: Point::<2>::new(p.vx as f64, p.vy as f64),
    }
}

/// The message a daemon asks its peers for at the full rate (`mesh.far`): LOCAL_POSITION_NED.
pub const REPORT_MESSAGE_ID: f32 = 32.0;

/// A daemon's request to the daemon of system `target`: "send me every position report" (at
/// `interval_us`, the full rate) for the lease (`mesh.far.lease_s`); renewed while needed, not
/// acknowledged (the reports are the answer). MAV_CMD_SET_MESSAGE_INTERVAL, param7 = 1 (to the
/// requester), as the standard asks a component for a stream.
pub fn rate_request(target: u8, interval_us: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system: target,
        target_component: COMPONENT,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        param1: REPORT_MESSAGE_ID,
        param2: interval_us,
        param7: 1.0,
        ..Default::default()
    })
}

/// The answer to a command, to the ground station that sent it.
pub fn ack(command: MavCmd, accepted: bool) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result: if accepted { MavResult::MAV_RESULT_ACCEPTED } else { MavResult::MAV_RESULT_DENIED },
        ..Default::default()
    })
}

/// A frame heard on the mesh, by what it means to a daemon.
#[derive(Clone, Debug, PartialEq)]
pub enum Inbound {
    State(StateReport),
    Beat(Beat),
    /// A ground station's HEARTBEAT (a status subscription).
    Subscribe,
    Command(Command),
    /// A peer asks for every position report ([`rate_request`]).
    RateRequest,
    /// One of our commands, but not well formed.
    BadCommand(Malformed),
    /// Anything else (ignored).
    Other,
}

/// What a frame means; `me` is the hearing daemon's system id (commands for others are Other).
pub fn classify(h: &MavHeader, msg: &MavMessage, me: u8) -> Inbound {
    match msg {
        MavMessage::LOCAL_POSITION_NED(p) => Inbound::State(state_report(p)),
        MavMessage::HEARTBEAT(hb) if hb.mavtype == MavType::MAV_TYPE_GCS => Inbound::Subscribe,
        MavMessage::HEARTBEAT(hb) => Beat::decode(hb).map_or(Inbound::Other, Inbound::Beat),
        MavMessage::COMMAND_LONG(c)
            if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                && c.target_system == me
                && c.target_component == COMPONENT
                && c.param1 == REPORT_MESSAGE_ID
                && c.param2 > 0.0 =>
        {
            Inbound::RateRequest
        }
        MavMessage::COMMAND_LONG(c) => match Command::decode(h, c) {
            None => Inbound::Other,
            Some(Err(e)) => Inbound::BadCommand(e),
            Some(Ok(cmd)) if cmd.for_system(me) && (c.target_component == 0 || c.target_component == COMPONENT) => {
                Inbound::Command(cmd)
            }
            Some(Ok(_)) => Inbound::Other,
        },
        _ => Inbound::Other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hdr(sysid: u32, sequence: u8) -> MavHeader {
        MavHeader { system_id: sysid, component_id: GROUND_COMPONENT, sequence }
    }

    fn decode(h: &MavHeader, m: &MavMessage) -> Result<Command, Malformed> {
        let MavMessage::COMMAND_LONG(c) = m else { panic!("not a command") };
        Command::decode(h, c).expect("one of ours")
    }

    #[test]
    fn heartbeat_status_round_trips() {
        let b = Beat { model: Model::Rigid, seq: 4321, phase: Phase::Formation, holding: true, fcu_link: true };
        let MavMessage::HEARTBEAT(hb) = b.heartbeat() else { unreachable!() };
        assert_eq!(Beat::decode(&hb), Some(b));
        let gcs = HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_GCS, ..hb };
        assert_eq!(Beat::decode(&gcs), None);
        assert_eq!(classify(&hdr(255, 0), &ground_heartbeat(), 3), Inbound::Subscribe);
    }

    #[test]
    fn commands_round_trip_with_origin_and_id() {
        let key = CommandKey { origin: 250, id: 40_000 };
        for c in [Command::model(key, 65_535, Model::Rigid), Command::flight(key, Request::Land)] {
            assert_eq!(decode(&hdr(7, 3), &c.encode()), Ok(c), "a relay (sender 7) keeps the origin");
        }
    }

    #[test]
    fn bare_commands_take_the_sender_as_origin_and_the_frame_as_id() {
        let bare =
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { param1: 1.0, command: CMD_SET_MODEL, ..Default::default() });
        let a = decode(&hdr(255, 9), &bare).unwrap();
        assert_eq!(a.key, CommandKey { origin: 255, id: FRAME_IDS | 9 });
        assert_eq!(a.order, Order::Model { seq: SEQ_NEXT, model: Model::Rigid });
        assert_ne!(decode(&hdr(255, 10), &bare).unwrap().key, a.key, "another frame, another command");
    }

    #[test]
    fn malformed_commands_are_named_and_foreign_targets_ignored() {
        let MavMessage::COMMAND_LONG(mut c) =
            Command::model(CommandKey { origin: 255, id: 1 }, 5, Model::Floppy).encode()
        else {
            unreachable!()
        };
        c.param1 = 0.5;
        assert_eq!(Command::decode(&hdr(255, 0), &c), Some(Err(Malformed::Model(0.5))));
        c.param1 = 0.0;
        for bad in [2.5, -1.0, 70_000.0, f32::NAN] {
            c.param2 = bad;
            assert!(matches!(Command::decode(&hdr(255, 0), &c), Some(Err(Malformed::Integer { .. }))), "{bad}");
        }
        c.param2 = 5.0;
        c.target_system = 9;
        assert_eq!(classify(&hdr(255, 0), &MavMessage::COMMAND_LONG(c.clone()), 4), Inbound::Other);
        c.target_system = 4;
        assert!(matches!(classify(&hdr(255, 0), &MavMessage::COMMAND_LONG(c), 4), Inbound::Command(_)));
    }

    #[test]
    fn a_rate_request_is_for_its_target_only() {
        let r = rate_request(4, 50_000.0);
        assert_eq!(classify(&hdr(3, 0), &r, 4), Inbound::RateRequest);
        assert_eq!(classify(&hdr(3, 0), &r, 5), Inbound::Other, "for another daemon");
        let MavMessage::COMMAND_LONG(mut c) = r else { unreachable!() };
        c.param1 = 33.0;
        assert_eq!(classify(&hdr(3, 0), &MavMessage::COMMAND_LONG(c.clone()), 4), Inbound::Other);
        c.param1 = REPORT_MESSAGE_ID;
        c.param2 = -1.0;
        assert_eq!(classify(&hdr(3, 0), &MavMessage::COMMAND_LONG(c), 4), Inbound::Other, "a stop: leases lapse");
    }

    #[test]
    fn autopilot_reports_round_trip() {
        let MavMessage::NAMED_VALUE_INT(m) = autopilot_mode(5, Flavour::Px4, (4 << 16) | (3 << 24)) else {
            unreachable!()
        };
        assert_eq!(decode_autopilot_mode(&m), Some((Flavour::Px4, (4 << 16) | (3 << 24))));
        let MavMessage::NAMED_VALUE_INT(m) = autopilot_mode(5, Flavour::ArduPilot, 4) else { unreachable!() };
        assert_eq!(decode_autopilot_mode(&m), Some((Flavour::ArduPilot, 4)));
        let other = NAMED_VALUE_INT_DATA { name: "rpm".into(), ..m };
        assert_eq!(decode_autopilot_mode(&other), None);
        let b = Battery { voltage_v: Some(15.8), current_a: None, remaining_pct: Some(64) };
        let MavMessage::BATTERY_STATUS(s) = battery(&b) else { unreachable!() };
        assert_eq!(decode_battery(&s), Some(b));
        assert_eq!(decode_battery(&BATTERY_STATUS_DATA { id: 1, ..s }), None, "another battery");
        let [MavMessage::NAMED_VALUE_INT(n), MavMessage::STATUSTEXT(t)] =
            refusal(9, 7, "Arm: Battery 1 below minimum arming voltage")
        else {
            unreachable!()
        };
        assert_eq!(decode_refusal_number(&n), Some(7));
        assert_eq!(decode_autopilot_mode(&n), None);
        assert_eq!(decode_text(&t), "Arm: Battery 1 below minimum arming voltage");
    }

    #[test]
    fn a_state_report_keeps_the_senders_clock() {
        let MavMessage::LOCAL_POSITION_NED(p) = state(1234, [1.5, -2.0, -10.0], [0.25, 0.0, 0.0]) else {
            unreachable!()
        };
        let r = state_report(&p);
        assert_eq!(r.time_boot_ms, 1234);
        assert_eq!((r.position, r.velocity), (Point::<2>::new(1.5, -2.0), Point::<2>::new(0.25, 0.0)));
    }
}
