//! Autopilot emulation as a companion computer sees it over MAVLink: PX4 and ArduPilot Copter
//! state machines. Pure: each takes `(now, link, header, message)` and returns the messages to send;
//! `update` runs mode logic, failsafes and the position controller once per physics tick.

// Real autopilots still honour the deprecated messages clients send (SET_MODE, REQUEST_DATA_STREAM).
#![allow(deprecated)]

pub mod ardupilot;
pub mod battery;
pub mod control;
pub mod params;
pub mod px4;
pub mod routing;
pub mod rtl;
pub mod setpoint;
pub mod streams;
pub mod telemetry;

use crate::vehicle::estimate::Estimate;
use crate::vehicle::Actuation;
use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use streams::StreamSet;
use telemetry::{Home, Snapshot};

/// Which autopilot is emulated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    #[default]
    Px4,
    Ardupilot,
}

impl Flavour {
    pub const ALL: [Flavour; 2] = [Flavour::Px4, Flavour::Ardupilot];

    /// The name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Flavour::Px4 => "px4",
            Flavour::Ardupilot => "ardupilot",
        }
    }
}

/// Autopilot options (config `[autopilot]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    pub flavour: Flavour,
    /// Seconds after start before the position estimate is usable (real SITLs: ~10–30 s). Until
    /// then arming is refused and no position is reported.
    pub readiness_delay: f64,
    pub home: Home,
    /// Parameter overrides by name (must exist in the flavour's table).
    pub params: BTreeMap<String, f64>,
    /// Stream rate overrides in Hz for the onboard link (0 = off), by message name.
    pub rates: BTreeMap<String, f64>,
    /// The flight battery (docs/firmware-sim.md, "Battery").
    pub battery: battery::BatteryConfig,
}

/// Where a message goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dest {
    All,
    Link(usize),
}

/// Messages to send.
#[derive(Debug, Default)]
pub struct Outbox {
    pub msgs: Vec<(Dest, MavMessage)>,
    /// Frames of others passed on to link `.0`, with their own header ([`routing`]).
    pub forwards: Vec<(usize, MavHeader, MavMessage)>,
}

impl Outbox {
    pub fn push(&mut self, dest: Dest, msg: MavMessage) {
        self.msgs.push((dest, msg));
    }
}

/// Something the ground truth should record.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum EventKind {
    Ready,
    Mode { from: &'static str, to: &'static str, reason: &'static str },
    Armed,
    Disarmed { reason: &'static str },
    Command { command: u32, result: &'static str },
    Param { name: &'static str, old: f64, new: f64 },
    SetpointRejected { reason: &'static str },
}

/// A timestamped event.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Event {
    pub t: f64,
    #[serde(flatten)]
    pub kind: EventKind,
}

/// A command from COMMAND_LONG or COMMAND_INT.
#[derive(Clone, Copy, Debug)]
pub struct Command {
    pub command: MavCmd,
    pub params: [f32; 7],
    pub target_system: u8,
    pub target_component: u8,
}

impl Command {
    pub fn from_message(msg: &MavMessage) -> Option<Self> {
        match msg {
            MavMessage::COMMAND_LONG(c) => Some(Self {
                command: c.command,
                params: [c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7],
                target_system: c.target_system,
                target_component: c.target_component,
            }),
            MavMessage::COMMAND_INT(c) => Some(Self {
                command: c.command,
                params: [c.param1, c.param2, c.param3, c.param4, c.x as f32 * 1e-7, c.y as f32 * 1e-7, c.z],
                target_system: c.target_system,
                target_component: c.target_component,
            }),
            _ => None,
        }
    }
}

/// One emulated autopilot.
/// The accessors of the shared [`Core`] that every flavour implements alike (its `core` field).
macro_rules! core_access {
    () => {
        fn core(&self) -> &Core {
            &self.core
        }

        fn core_mut(&mut self) -> &mut Core {
            &mut self.core
        }
    };
}
use core_access;

pub trait Autopilot: Send {
    /// A frame received on `link`: passed on to the links its target was seen on
    /// ([`routing`]), then handled.
    fn receive(&mut self, now: f64, link: usize, header: &MavHeader, msg: &MavMessage, out: &mut Outbox) {
        for to in self.core_mut().routes.forward(link, header, msg) {
            out.forwards.push((to, *header, msg.clone()));
        }
        self.handle(now, link, header, msg, out);
    }
    /// Handles one message received on `link`.
    fn handle(&mut self, now: f64, link: usize, header: &MavHeader, msg: &MavMessage, out: &mut Outbox);
    /// Mode logic, failsafes and the controller for one tick of `dt`, given the latest estimate.
    fn update(&mut self, now: f64, dt: f64, est: &Estimate) -> Actuation;
    /// What both flavours share.
    fn core(&self) -> &Core;
    fn core_mut(&mut self) -> &mut Core;
    /// Everything telemetry is built from, now.
    fn snapshot(&self, now: f64) -> Snapshot;
    /// The current mode's name.
    fn mode_name(&self) -> &'static str;
    /// Executes a command addressed to this autopilot (not the shared ones of `handle_common`).
    fn command(&mut self, now: f64, c: &Command) -> MavResult;
    /// The tail of `handle` both flavours share: a COMMAND_LONG / COMMAND_INT for this autopilot
    /// executed and acknowledged (its STATUSTEXTs first, a HEARTBEAT on an accepted mode change).
    fn handle_command(&mut self, now: f64, link: usize, from: &MavHeader, msg: &MavMessage, out: &mut Outbox) {
        let Some(c) = Command::from_message(msg) else { return };
        if !self.core().addressed(c.target_system, c.target_component) {
            return;
        }
        let r = self.command(now, &c);
        let hb = self.snapshot(now).heartbeat;
        let core = self.core_mut();
        core.flush_texts(out);
        core.ack(now, link, from, c.command, r, out);
        if r == MavResult::MAV_RESULT_ACCEPTED && c.command == MavCmd::MAV_CMD_DO_SET_MODE {
            out.push(Dest::All, MavMessage::HEARTBEAT(hb));
        }
    }
    /// Appends the streamed messages (and queued STATUSTEXTs) due at `now`.
    fn emit(&mut self, now: f64, out: &mut Outbox) {
        let snap = self.snapshot(now);
        self.core_mut().emit(now, &snap, out);
    }
    /// Moves recorded events to `out`.
    fn drain_events(&mut self, out: &mut Vec<Event>) {
        out.append(&mut self.core_mut().events);
    }
    fn is_armed(&self) -> bool {
        self.core().armed
    }
}

/// A new autopilot for vehicle `index` (system id index + 1) with `links` links; `origin` is the
/// vehicle's spawn point (NED from home).
pub fn new(
    cfg: &AutopilotConfig,
    index: usize,
    links: usize,
    origin: nalgebra::Vector3<f64>,
) -> Result<Box<dyn Autopilot>, AutopilotError> {
    Ok(match cfg.flavour {
        Flavour::Px4 => Box::new(px4::Px4::new(cfg, index, links, origin)?),
        Flavour::Ardupilot => Box::new(ardupilot::ArduPilot::new(cfg, index, links, origin)?),
    })
}

/// Why an autopilot cannot be made from its configuration (`[autopilot]`).
#[derive(Debug, thiserror::Error)]
pub enum AutopilotError {
    #[error("vehicle index {0}: MAVLink system ids end at 255")]
    Index(usize),
    #[error(transparent)]
    Battery(#[from] battery::BatteryError),
    #[error("unknown parameter {name} for {flavour:?}")]
    UnknownParam { name: String, flavour: Flavour },
    #[error("unknown stream {0}")]
    UnknownStream(String),
}

/// What both flavours share: identity, parameters, streams, arming, estimate, events.
#[derive(Debug)]
pub struct Core {
    pub sysid: u8,
    pub compid: u8,
    pub params: params::ParamTable,
    pub streams: Vec<StreamSet>,
    pub home: Home,
    pub origin: nalgebra::Vector3<f64>,
    pub ready_at: f64,
    pub ready: bool,
    pub armed: bool,
    pub armed_at: f64,
    pub landed_at: Option<f64>,
    /// Airborne since the last arming (auto-disarm after a landing differs from one before).
    pub flown: bool,
    pub est: Estimate,
    pub ctl: control::Controller,
    pub battery: battery::Battery,
    /// BATTERY_STATUS with one voltage per cell (PX4) or the pack's in cell 0 (ArduPilot).
    pub battery_per_cell: bool,
    last_tick: Option<f64>,
    pub events: Vec<Event>,
    /// Message ids MAV_CMD_SET_MESSAGE_INTERVAL may set, with the STATUSTEXT a refusal prints
    /// (None: any id). ArduPilot denies ids it has no `ap_message` for; PX4 streams by name.
    pub streamable: Option<Streamable>,
    /// When the last SetpointRejected event was recorded, per reason: one per second, not one
    /// per message.
    last_reject: Option<(&'static str, f64)>,
    /// STATUSTEXTs not sent yet (queued where no outbox is at hand, e.g. by `update`).
    pending: Vec<(MavSeverity, String)>,
    text_id: u16,
    due: Vec<u32>,
    /// Who was heard on which link, and where frames for others go.
    pub routes: routing::Routes,
}

/// Message ids a flavour can stream, and the STATUSTEXT it prints when asked for another.
pub type Streamable = (&'static [u32], fn(u32) -> String);

/// MAVLink FTP opcodes and NAK errors (mavlink.io/en/services/ftp.html) that matter here.
pub mod ftp {
    pub const TERMINATE_SESSION: u8 = 1;
    pub const RESET_SESSIONS: u8 = 2;
    pub const READ_FILE: u8 = 5;
    pub const WRITE_FILE: u8 = 7;
    pub const BURST_READ_FILE: u8 = 15;
    pub const ACK: u8 = 128;
    pub const NAK: u8 = 129;
    pub const ERR_FAIL_ERRNO: u8 = 2;
    pub const ERR_INVALID_SESSION: u8 = 4;
    pub const ERR_UNKNOWN_COMMAND: u8 = 7;
    pub const ENOENT: u8 = 2;
}

impl Core {
    pub fn new(
        cfg: &AutopilotConfig,
        index: usize,
        mut params: params::ParamTable,
        onboard: &[(u32, f64)],
        gcs: &[(u32, f64)],
        links: usize,
        origin: nalgebra::Vector3<f64>,
    ) -> Result<Self, AutopilotError> {
        if index >= 255 {
            return Err(AutopilotError::Index(index));
        }
        cfg.battery.validate()?;
        for (name, &v) in &cfg.params {
            if cfg.flavour == Flavour::Ardupilot && ardupilot::RENAMED.contains(&name.as_str()) {
                // As ArduPilot 4.7+ loading a defaults file: a name it no longer has is skipped.
                tracing::warn!(param = %name, "renamed in ArduPilot 4.7 (SYSID_THISMAV → MAV_SYSID): ignored");
                continue;
            }
            if !params.set(name, v) {
                return Err(AutopilotError::UnknownParam { name: name.clone(), flavour: cfg.flavour });
            }
        }
        let mut streams: Vec<StreamSet> =
            (0..links).map(|l| StreamSet::new(if l == 0 { onboard } else { gcs })).collect();
        for (name, &hz) in &cfg.rates {
            let id = telemetry::id_of(name).ok_or_else(|| AutopilotError::UnknownStream(name.clone()))?;
            if let Some(s) = streams.first_mut() {
                s.set_rate(id, hz, 0.0);
            }
        }
        let sysid = (index + 1) as u8;
        let routes = match cfg.flavour {
            Flavour::Ardupilot => routing::Routes::ardupilot(sysid, 1, links),
            Flavour::Px4 => {
                let on = |name: &str| params.get(name).is_some_and(|v| v != 0.0);
                let forwarding = (0..links).map(|l| on(px4::forward_param(l))).collect();
                routing::Routes::px4(sysid, 1, forwarding, on("MAV_HB_FORW_EN"))
            }
        };
        Ok(Self {
            sysid,
            compid: 1,
            params,
            streams,
            home: cfg.home,
            origin,
            ready_at: cfg.readiness_delay.max(0.0),
            ready: false,
            armed: false,
            armed_at: 0.0,
            landed_at: Some(0.0),
            flown: false,
            est: Estimate { pos: origin, landed: true, ..Default::default() },
            ctl: control::Controller::default(),
            battery: battery::Battery::new(cfg.battery),
            battery_per_cell: false,
            last_tick: None,
            events: Vec::new(),
            streamable: None,
            last_reject: None,
            pending: Vec::new(),
            text_id: 0,
            due: Vec::new(),
            routes,
        })
    }

    /// Queues a STATUSTEXT for every link (both autopilots send their texts to all GCS channels);
    /// sent before the next COMMAND_ACK or with the next streams, whichever is first.
    pub fn text(&mut self, severity: MavSeverity, text: impl Into<String>) {
        self.pending.push((severity, text.into()));
    }

    /// Sends the queued STATUSTEXTs; one longer than 50 bytes in chunks of one nonzero `id`
    /// (MAVLink 2's STATUSTEXT extension, as both autopilots send long texts).
    pub fn flush_texts(&mut self, out: &mut Outbox) {
        for (severity, text) in std::mem::take(&mut self.pending) {
            let bytes = text.as_bytes();
            if bytes.len() <= 50 {
                out.push(
                    Dest::All,
                    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                        severity,
                        text: text.as_str().into(),
                        ..Default::default()
                    }),
                );
                continue;
            }
            self.text_id = self.text_id.wrapping_add(1).max(1);
            // A final chunk shorter than 50 bytes (empty if need be) ends the text.
            let n = bytes.len() / 50 + 1;
            for k in 0..n {
                let chunk = &bytes[(k * 50).min(bytes.len())..((k + 1) * 50).min(bytes.len())];
                let mut t = [0u8; 50];
                t[..chunk.len()].copy_from_slice(chunk);
                out.push(
                    Dest::All,
                    MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                        severity,
                        text: mavlink::types::CharArray::new(t),
                        id: self.text_id,
                        chunk_seq: k as u8,
                    }),
                );
            }
        }
    }

    /// Records a rejected setpoint: one event per reason per second, not one per message.
    pub fn reject_setpoint(&mut self, now: f64, reason: &'static str) {
        if self.last_reject.is_none_or(|(r, t)| r != reason || now - t >= 1.0) {
            self.last_reject = Some((reason, now));
            self.event(now, EventKind::SetpointRejected { reason });
        }
    }

    /// Auto-disarm on the ground: disarms `limit` s (≤ 0: never) after the later of touchdown and
    /// arming. Returns true when it disarmed.
    pub fn auto_disarm(&mut self, now: f64, limit: f64, reason: &'static str) -> bool {
        let (true, Some(t_landed)) = (self.armed, self.landed_at) else { return false };
        if limit > 0.0 && now - t_landed.max(self.armed_at) > limit {
            self.set_armed(now, false, reason);
            return true;
        }
        false
    }

    /// A MAVLink FTP request answered as by an autopilot without a file system behind FTP (PX4
    /// without an SD card): session resets are acknowledged, reads and writes have no session,
    /// everything naming a path fails with ENOENT — at once, so a GCS falls back without waiting
    /// for its FTP time-outs.
    pub fn ftp_nak(&self, from: &MavHeader, m: &FILE_TRANSFER_PROTOCOL_DATA, out: &mut Outbox, link: usize) {
        let req = &m.payload;
        let opcode = req[3];
        let mut payload = [0u8; 251];
        let seq = u16::from_le_bytes([req[0], req[1]]).wrapping_add(1);
        payload[..2].copy_from_slice(&seq.to_le_bytes());
        payload[2] = req[2];
        payload[5] = opcode;
        match opcode {
            ftp::TERMINATE_SESSION | ftp::RESET_SESSIONS => payload[3] = ftp::ACK,
            ftp::READ_FILE | ftp::WRITE_FILE | ftp::BURST_READ_FILE => {
                payload[3] = ftp::NAK;
                payload[4] = 1;
                payload[12] = ftp::ERR_INVALID_SESSION;
            }
            3..=14 => {
                payload[3] = ftp::NAK;
                payload[4] = 2;
                payload[12] = ftp::ERR_FAIL_ERRNO;
                payload[13] = ftp::ENOENT;
            }
            _ => {
                payload[3] = ftp::NAK;
                payload[4] = 1;
                payload[12] = ftp::ERR_UNKNOWN_COMMAND;
            }
        }
        out.push(
            Dest::Link(link),
            MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA {
                target_network: 0,
                target_system: from.system_id as u8,
                target_component: from.component_id,
                payload,
            }),
        );
    }

    pub fn event(&mut self, t: f64, kind: EventKind) {
        self.events.push(Event { t, kind });
    }

    /// Whether a message addressed to `(system, component)` is for this autopilot.
    pub fn addressed(&self, system: u8, component: u8) -> bool {
        (system == 0 || system == self.sysid) && (component == 0 || component == self.compid)
    }

    /// Sends COMMAND_ACK to the sender on `link` and records it.
    pub fn ack(&mut self, now: f64, link: usize, from: &MavHeader, cmd: MavCmd, result: MavResult, out: &mut Outbox) {
        out.push(
            Dest::Link(link),
            MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: cmd,
                result,
                target_system: from.system_id as u8,
                target_component: from.component_id,
                ..Default::default()
            }),
        );
        let name: &'static str = match result {
            MavResult::MAV_RESULT_ACCEPTED => "accepted",
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED => "temporarily_rejected",
            MavResult::MAV_RESULT_DENIED => "denied",
            MavResult::MAV_RESULT_UNSUPPORTED => "unsupported",
            MavResult::MAV_RESULT_FAILED => "failed",
            _ => "other",
        };
        self.event(now, EventKind::Command { command: cmd as u32, result: name });
    }

    pub fn set_armed(&mut self, now: f64, armed: bool, reason: &'static str) {
        if armed == self.armed {
            return;
        }
        self.armed = armed;
        if armed {
            self.armed_at = now;
            self.flown = false;
            self.ctl.reset();
            self.event(now, EventKind::Armed);
        } else {
            self.event(now, EventKind::Disarmed { reason });
        }
    }

    /// Arms or disarms, printing the flavour's `text` when the state changes.
    pub fn set_armed_saying(&mut self, now: f64, armed: bool, reason: &'static str, text: &str) {
        if armed != self.armed {
            self.text(MavSeverity::MAV_SEVERITY_INFO, text);
        }
        self.set_armed(now, armed, reason);
    }

    /// A quadrotor's HEARTBEAT from `autopilot` in `custom_mode` with the flavour's `base` mode
    /// flags: SAFETY_ARMED and the ACTIVE state added while armed, as both firmwares do.
    pub fn heartbeat(&self, autopilot: MavAutopilot, custom_mode: u32, base: MavModeFlag) -> HEARTBEAT_DATA {
        let armed = if self.armed { MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED } else { MavModeFlag::empty() };
        HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode: base | armed,
            system_status: if self.armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
            mavlink_version: 3,
        }
    }

    /// The snapshot of what both flavours report alike, with the flavour's heartbeat, landed
    /// state and firmware version.
    pub fn snapshot(&self, now: f64, heartbeat: HEARTBEAT_DATA, landed_state: MavLandedState, sw: u32) -> Snapshot {
        let health = if self.ready { telemetry::SENSORS } else { telemetry::SENSORS & !telemetry::NOT_READY };
        Snapshot {
            now,
            est: self.est,
            home: self.home,
            heartbeat,
            sensors: (telemetry::SENSORS, telemetry::SENSORS, health),
            landed_state,
            position_ok: self.ready,
            throttle: if self.armed { 50 } else { 0 },
            origin: self.origin,
            flight_sw_version: sw,
            sysid: self.sysid,
            battery: self.battery,
            battery_per_cell: self.battery_per_cell,
        }
    }

    /// Armed on the ground, idling: motors on, no thrust to speak of, the controller reset.
    pub fn idle(&mut self) -> Actuation {
        self.ctl.reset();
        Actuation { motors_on: true, acc: nalgebra::Vector3::new(0.0, 0.0, 1.0), yaw: None, yaw_rate: 0.0 }
    }

    /// The position controller towards `target`.
    pub fn fly(&mut self, dt: f64, g: &control::Gains, est: &Estimate, target: &control::Target) -> Actuation {
        let acc = self.ctl.update(dt, g, est, target);
        Actuation { motors_on: true, acc, yaw: target.yaw, yaw_rate: target.yaw_rate.unwrap_or(0.0) }
    }

    /// Readiness and landed bookkeeping at the start of a tick.
    pub fn tick(&mut self, now: f64, est: &Estimate) {
        self.est = *est;
        let dt = self.last_tick.map_or(0.0, |t| now - t);
        self.last_tick = Some(now);
        let load = self.battery.load(self.armed, est);
        self.battery.step(dt, load);
        if self.armed && !est.landed {
            self.flown = true;
        }
        if !self.ready && now >= self.ready_at {
            self.ready = true;
            self.event(now, EventKind::Ready);
        }
        match (est.landed, self.landed_at) {
            (true, None) => self.landed_at = Some(now),
            (false, Some(_)) => self.landed_at = None,
            _ => {}
        }
    }

    /// Handles what both flavours answer alike: parameters, message intervals, message requests.
    /// Returns true when `msg` was consumed.
    pub fn handle_common(
        &mut self,
        now: f64,
        link: usize,
        from: &MavHeader,
        msg: &MavMessage,
        snap: &Snapshot,
        out: &mut Outbox,
    ) -> bool {
        match msg {
            MavMessage::PARAM_REQUEST_LIST(m) if self.addressed(m.target_system, m.target_component) => {
                let mut v = Vec::new();
                self.params.list(&mut v);
                out.msgs.extend(v.into_iter().map(|m| (Dest::Link(link), m)));
            }
            MavMessage::PARAM_REQUEST_READ(m) if self.addressed(m.target_system, m.target_component) => {
                if let Some(v) = self.params.read(m.param_index, params::param_name(&m.param_id[..])) {
                    out.push(Dest::Link(link), v);
                }
            }
            MavMessage::PARAM_SET(m) if self.addressed(m.target_system, m.target_component) => {
                let (outcome, echo) =
                    self.params.handle_set(params::param_name(&m.param_id[..]), m.param_type, m.param_value);
                if let params::SetOutcome::Changed { name, old, new } = outcome {
                    self.event(now, EventKind::Param { name, old, new });
                }
                if let Some(v) = echo {
                    // PARAM_VALUE after a change goes to every link.
                    out.push(Dest::All, v);
                }
            }
            _ => {
                let Some(c) = Command::from_message(msg) else { return false };
                if !self.addressed(c.target_system, c.target_component) {
                    return true;
                }
                match c.command {
                    MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                        let id = c.params[0] as u32;
                        if let Some((_, text)) = self.streamable.filter(|(ids, _)| !ids.contains(&id)) {
                            self.text(MavSeverity::MAV_SEVERITY_INFO, text(id));
                            self.flush_texts(out);
                            self.ack(now, link, from, c.command, MavResult::MAV_RESULT_DENIED, out);
                            return true;
                        }
                        let ok = c.params[0] >= 0.0 && self.streams[link].set_interval_us(id, c.params[1], now);
                        let r = if ok { MavResult::MAV_RESULT_ACCEPTED } else { MavResult::MAV_RESULT_DENIED };
                        self.ack(now, link, from, c.command, r, out);
                    }
                    MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                        let id = c.params[0].max(0.0) as u16;
                        self.ack(now, link, from, c.command, MavResult::MAV_RESULT_ACCEPTED, out);
                        out.push(
                            Dest::Link(link),
                            MavMessage::MESSAGE_INTERVAL(MESSAGE_INTERVAL_DATA {
                                message_id: id,
                                interval_us: self.streams[link].interval_us(id as u32),
                            }),
                        );
                    }
                    MavCmd::MAV_CMD_REQUEST_MESSAGE | MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                        let id = if c.command == MavCmd::MAV_CMD_REQUEST_MESSAGE {
                            c.params[0].max(0.0) as u32
                        } else {
                            telemetry::AUTOPILOT_VERSION
                        };
                        match telemetry::build(id, snap) {
                            Some(m) => {
                                self.ack(now, link, from, c.command, MavResult::MAV_RESULT_ACCEPTED, out);
                                out.push(Dest::Link(link), m);
                            }
                            None => self.ack(now, link, from, c.command, MavResult::MAV_RESULT_DENIED, out),
                        }
                    }
                    _ => return false,
                }
            }
        }
        true
    }

    /// Streams due at `now` on every link.
    pub fn emit(&mut self, now: f64, snap: &Snapshot, out: &mut Outbox) {
        self.flush_texts(out);
        for link in 0..self.streams.len() {
            self.due.clear();
            self.streams[link].due(now, &mut self.due);
            for &id in &self.due {
                if let Some(m) = telemetry::build(id, snap) {
                    out.push(Dest::Link(link), m);
                }
            }
        }
    }
}
