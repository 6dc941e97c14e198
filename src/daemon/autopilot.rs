//! The autopilot session: who the autopilot is and whether to believe it. It locks onto the
//! roster's (system, component) and the first address that spoke for it, and ignores and counts
//! every other source until the link is lost; it tracks the HEARTBEAT (flavour, armed, mode,
//! link supervision), asks for the streams the daemon flies by, reads readiness, places the
//! vehicle's local frame in the swarm frame from HOME_POSITION — frozen once armed — and keeps
//! the own position only when it is finite, newer on the autopilot's clock and reachable from
//! the last one. It also encodes everything the daemon sends the autopilot. Pure: `now` (s,
//! monotonic) is passed in.

use std::net::SocketAddr;

use mavlink::dialects::ardupilotmega as apm;
use mavlink::MavHeader;

use super::flight::{Action, FcuView};
use super::frame::FrameOffset;
use super::settings::Settings;
use crate::fcu::battery::Battery;
use crate::fcu::flavour::{self, Flavour, FlightMode};
use crate::mesh::peers::Plausibility;

/// Where a frame on the link came from (`None`: a serial port, one source by construction).
pub type Source = Option<SocketAddr>;

/// After a refused own position, the drone holds for this long, s.
pub const FAULT_HOLD_S: f64 = 1.0;
/// A HOME_POSITION that moves the frame by less than this is the same home, m.
const HOME_SAME_M: f64 = 0.05;
/// Type masks of SET_POSITION_TARGET_LOCAL_NED (bits: 0–2 position, 3–5 velocity, 6–8
/// acceleration ignored, 10 yaw, 11 yaw rate ignored).
pub const MASK_ACCEL: u16 = 0b111 | 0b111 << 3 | 1024 | 2048;
pub const MASK_POSITION: u16 = 0b111 << 3 | 0b111 << 6 | 1024 | 2048;
/// Horizontal velocity and acceleration, vertical acceleration (PX4 reads each axis on its own).
pub const MASK_VELOCITY_ACCEL: u16 = 0b111 | 0b100 << 3 | 1024 | 2048;
/// Message ids the daemon asks for.
const MSG_SYS_STATUS: u32 = 1;
const MSG_GPS_RAW_INT: u32 = 24;
const MSG_LOCAL_POSITION_NED: u32 = 32;
const MSG_EKF_STATUS_REPORT: u32 = 193;
/// The battery (status reports to the ground): asked for with the readiness streams at
/// [`BATTERY_RATE_HZ`]; an autopilot that denies it still reports battery 0 in SYS_STATUS.
const MSG_BATTERY_STATUS: u32 = 147;
const BATTERY_RATE_HZ: f64 = 1.0;
const MSG_HOME_POSITION: u32 = 242;
/// The autopilot's landed state, which the flight sequence decides take-off by: never turned
/// off (even if `fcu.unused_streams` names it), asked for with the readiness streams.
const MSG_EXTENDED_SYS_STATE: u32 = 245;
/// Seconds between repeats of unanswered stream requests.
const REQUEST_EVERY: f64 = 2.0;
/// Seconds between log lines about a vehicle on the link that is not the roster's.
const FOREIGN_LOG_EVERY: f64 = 30.0;
/// A STATUSTEXT this recent explains a refusal, s.
const TEXT_EXPLAINS_S: f64 = 1.0;

/// The own vehicle's state in the swarm frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Own {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
}

/// Why the own position is not usable now.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NoOwn {
    /// No trusted position yet, or it is stale, or the link is down.
    Unknown,
    /// A position was refused less than [`FAULT_HOLD_S`] ago: hold, and say why.
    Fault(&'static str),
}

/// A trusted LOCAL_POSITION_NED (local frame), when it arrived and the autopilot's clock.
#[derive(Clone, Copy, Debug)]
struct Sample {
    pos: [f64; 3],
    vel: [f64; 3],
    at: f64,
    boot_ms: u32,
}

/// What the session counted (copied into the daemon's stats).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub frames_in: u64,
    pub foreign_frames: u64,
    pub rejected_positions: u64,
    pub home_changes_ignored: u64,
    pub home_refused: u64,
    pub link_losses: u64,
    pub reconnects: u64,
}

/// What a frame from the link did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Heard {
    /// The frame came from the locked autopilot.
    pub trusted: bool,
    /// A trusted own position arrived (the control tick runs on it).
    pub position: bool,
    /// The link came up (first heartbeat or reconnect).
    pub link_up: bool,
    /// The autopilot refused to arm: its STATUSTEXT explaining why (e.g. ArduPilot's
    /// `PreArm: …`), or the result when it said nothing.
    pub arm_refusal: Option<String>,
    pub out: Vec<apm::MavMessage>,
}

pub struct Autopilot {
    sysid: u8,
    component: u8,
    timeout: f64,
    control_rate: f64,
    readiness_rate: f64,
    unused_streams: Vec<u32>,
    swarm_origin: Option<crate::config::GeoPoint>,
    altitude: f64,
    plausible: Plausibility,
    stale_after: f64,
    source: Option<Source>,
    flavour: Option<Flavour>,
    up: bool,
    ever_up: bool,
    last_heartbeat: f64,
    armed: bool,
    mode: Option<FlightMode>,
    custom_mode: u32,
    /// Battery 0 from SYS_STATUS and from BATTERY_STATUS (which knows more when both come).
    battery_sys: Option<Battery>,
    battery_status: Option<Battery>,
    px4_ready: bool,
    ekf: Option<apm::EKF_STATUS_REPORT_DATA>,
    gps_fix: Option<apm::GpsFixType>,
    local: Option<Sample>,
    fault: Option<(f64, &'static str)>,
    offset: Option<FrameOffset>,
    home_alt_m: Option<f64>,
    streams_set: bool,
    stream_batch: usize,
    streams_accepted: usize,
    streams_denied: usize,
    last_request: f64,
    landed: Option<bool>,
    home_local_z: Option<f64>,
    /// The last STATUSTEXT and when (the first 50 bytes of a long one: its chunk ids are not
    /// joined).
    last_text: Option<(f64, String)>,
    arm_refused_at: Option<f64>,
    last_foreign_log: f64,
    pub counters: Counters,
}

impl Autopilot {
    pub fn new(s: &Settings) -> Self {
        Self {
            sysid: s.sysid,
            component: s.fcu_component,
            timeout: s.fcu_timeout,
            control_rate: s.control_rate,
            readiness_rate: s.readiness_rate,
            unused_streams: s.unused_streams.iter().copied().filter(|&id| id != MSG_EXTENDED_SYS_STATE).collect(),
            swarm_origin: s.swarm_origin,
            altitude: s.limits.altitude,
            plausible: s.plausibility(),
            stale_after: s.stale_after,
            source: None,
            flavour: None,
            up: false,
            ever_up: false,
            last_heartbeat: 0.0,
            armed: false,
            mode: None,
            custom_mode: 0,
            battery_sys: None,
            battery_status: None,
            px4_ready: false,
            ekf: None,
            gps_fix: None,
            local: None,
            fault: None,
            offset: None,
            home_alt_m: None,
            streams_set: false,
            stream_batch: 0,
            streams_accepted: 0,
            streams_denied: 0,
            last_request: f64::NEG_INFINITY,
            landed: None,
            home_local_z: None,
            last_text: None,
            arm_refused_at: None,
            last_foreign_log: f64::NEG_INFINITY,
            counters: Counters::default(),
        }
    }

    pub fn up(&self) -> bool {
        self.up
    }

    pub fn flavour(&self) -> Option<Flavour> {
        self.flavour
    }

    pub fn streams_set(&self) -> bool {
        self.streams_set
    }

    /// The address the session is locked onto (the shell sends only there).
    pub fn source(&self) -> Option<Source> {
        self.source
    }

    /// Whether a frame from `from` with header `h` is the autopilot's: the roster's (system,
    /// component), from the locked address (the first to speak, until the link is lost).
    fn admit(&mut self, now: f64, from: Source, h: &MavHeader) -> bool {
        let ours = h.system_id == self.sysid as u32 && h.component_id == self.component;
        let lock_free = !self.up && self.source.is_some_and(|_| now - self.last_heartbeat > self.timeout);
        if lock_free {
            self.source = None;
        }
        let admitted = ours && self.source.is_none_or(|s| s == from);
        if admitted {
            self.source = Some(from);
        } else {
            self.counters.foreign_frames += 1;
        }
        admitted
    }

    /// A frame from the link.
    pub fn on_frame(&mut self, now: f64, from: Source, h: &MavHeader, msg: &apm::MavMessage) -> Heard {
        let mut heard = Heard::default();
        if !self.admit(now, from, h) {
            self.log_foreign(now, from, h, msg);
            return heard;
        }
        heard.trusted = true;
        self.counters.frames_in += 1;
        match msg {
            apm::MavMessage::HEARTBEAT(hb) => heard.link_up = self.heartbeat(now, hb, &mut heard.out),
            apm::MavMessage::LOCAL_POSITION_NED(p) => heard.position = self.position(now, p),
            apm::MavMessage::HOME_POSITION(hp) => self.home(hp),
            apm::MavMessage::SYS_STATUS(st) => {
                self.px4_ready = flavour::px4_ready(st);
                self.battery_sys =
                    Battery::from_fields(&[st.voltage_battery], st.current_battery, st.battery_remaining);
            }
            apm::MavMessage::BATTERY_STATUS(b) if b.id == 0 => {
                self.battery_status = Battery::from_fields(&b.voltages, b.current_battery, b.battery_remaining);
            }
            apm::MavMessage::EKF_STATUS_REPORT(e) => self.ekf = Some(e.clone()),
            apm::MavMessage::GPS_RAW_INT(g) => self.gps_fix = Some(g.fix_type),
            apm::MavMessage::EXTENDED_SYS_STATE(e) => {
                self.landed = match e.landed_state {
                    apm::MavLandedState::MAV_LANDED_STATE_ON_GROUND => Some(true),
                    apm::MavLandedState::MAV_LANDED_STATE_UNDEFINED => None,
                    _ => Some(false),
                }
            }
            apm::MavMessage::STATUSTEXT(t) => {
                let text = t.text.to_str().unwrap_or("").trim_end_matches('\0').to_string();
                tracing::info!(sysid = self.sysid, severity = ?t.severity, text = %text, "autopilot says");
                self.last_text = Some((now, text));
            }
            apm::MavMessage::COMMAND_ACK(a) => heard.arm_refusal = self.ack(now, a),
            _ => {}
        }
        heard
    }

    /// An autopilot's COMMAND_ACK; an arm refusal's explanation when it is one.
    fn ack(&mut self, now: f64, a: &apm::COMMAND_ACK_DATA) -> Option<String> {
        use apm::MavResult::*;
        let refused = !matches!(a.result, MAV_RESULT_ACCEPTED | MAV_RESULT_IN_PROGRESS);
        if a.command == apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            // The ack does not say which message: the batch is done when all are answered. A
            // denied stream (ArduPilot has no ALTITUDE stream) is an answer too: tolerated.
            self.streams_accepted += 1;
            if refused {
                self.streams_denied += 1;
            }
            if !self.streams_set && self.streams_accepted >= self.stream_batch {
                self.streams_set = true;
                if self.streams_denied > 0 {
                    tracing::info!(
                        sysid = self.sysid,
                        denied = self.streams_denied,
                        of = self.stream_batch,
                        "the autopilot refused some stream requests (streams it does not have): not asked again"
                    );
                }
            }
        }
        let text = self.last_text.as_ref().filter(|(at, _)| now - at <= TEXT_EXPLAINS_S).map(|(_, t)| t.as_str());
        tracing::debug!(command = ?a.command, result = ?a.result, "autopilot ack");
        if refused && a.command == apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM {
            self.arm_refused_at = Some(now);
            tracing::warn!(sysid = self.sysid, result = ?a.result, text = text.unwrap_or(""), "the autopilot refused to arm");
            let said = text.map_or_else(|| format!("arm refused: {:?}", a.result), str::to_string);
            return Some(said);
        } else if refused && a.command != apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            tracing::warn!(sysid = self.sysid, command = ?a.command, result = ?a.result, text = text.unwrap_or(""), "the autopilot refused a command");
        }
        None
    }

    /// A vehicle on the link that is not the roster's (e.g. every ArduPilot left at system id 1
    /// because a defaults file still says SYSID_THISMAV): said, at most every
    /// [`FOREIGN_LOG_EVERY`] s, instead of being ignored without a word.
    fn log_foreign(&mut self, now: f64, from: Source, h: &MavHeader, msg: &apm::MavMessage) {
        let apm::MavMessage::HEARTBEAT(hb) = msg else { return };
        let ours = h.system_id == self.sysid as u32 && h.component_id == self.component;
        if ours || Flavour::detect(hb).is_none() || now - self.last_foreign_log < FOREIGN_LOG_EVERY {
            return;
        }
        self.last_foreign_log = now;
        let from = from.map_or_else(|| "serial".to_string(), |a| a.to_string());
        tracing::warn!(
            heard_sysid = h.system_id,
            heard_component = h.component_id,
            expected_sysid = self.sysid,
            expected_component = self.component,
            %from,
            "an autopilot that is not this drone's (system id not the roster's): ignored"
        );
    }

    fn heartbeat(&mut self, now: f64, hb: &apm::HEARTBEAT_DATA, out: &mut Vec<apm::MavMessage>) -> bool {
        let Some(flavour) = Flavour::detect(hb) else { return false };
        let came_up = !self.up;
        if came_up {
            if self.ever_up {
                self.counters.reconnects += 1;
                tracing::info!(sysid = self.sysid, "autopilot link back");
            } else {
                tracing::info!(sysid = self.sysid, ?flavour, "autopilot found");
            }
            self.up = true;
            self.ever_up = true;
            self.streams_set = false;
            self.last_request = f64::NEG_INFINITY;
        }
        self.flavour = Some(flavour);
        self.last_heartbeat = now;
        self.armed = flavour::armed(hb);
        self.mode = Some(flavour.mode(hb.custom_mode));
        self.custom_mode = hb.custom_mode;
        self.request_streams(now, out);
        came_up
    }

    /// Takes an own position if it is believable; says whether it did.
    fn position(&mut self, now: f64, p: &apm::LOCAL_POSITION_NED_DATA) -> bool {
        let pos = [p.x, p.y, p.z].map(f64::from);
        let vel = [p.vx, p.vy, p.vz].map(f64::from);
        let verdict = self.judge(&pos, &vel, p.time_boot_ms);
        match verdict {
            Ok(true) => {
                self.local = Some(Sample { pos, vel, at: now, boot_ms: p.time_boot_ms });
                true
            }
            Ok(false) => false,
            Err(why) => {
                self.counters.rejected_positions += 1;
                if self.fault.is_none_or(|(at, _)| now - at >= FAULT_HOLD_S) {
                    tracing::warn!(sysid = self.sysid, why, x = p.x, y = p.y, z = p.z, "own position refused: holding");
                }
                self.fault = Some((now, why));
                false
            }
        }
    }

    /// Ok(true) take it, Ok(false) a harmless repeat, Err(why) a fault.
    fn judge(&self, pos: &[f64; 3], vel: &[f64; 3], boot_ms: u32) -> Result<bool, &'static str> {
        if !pos.iter().chain(vel).all(|c| c.is_finite()) {
            return Err("not finite");
        }
        if vel[0].hypot(vel[1]).hypot(vel[2]) > self.plausible.max_speed {
            return Err("velocity above limits.max_speed");
        }
        if let Some(o) = self.offset {
            let s = o.to_swarm(*pos);
            if !self.plausible.inside_fence([s[0], s[1]]) {
                return Err("outside the geofence");
            }
        }
        let Some(last) = self.local else { return Ok(true) };
        if boot_ms == last.boot_ms {
            return if *pos == last.pos { Ok(false) } else { Err("time_boot_ms repeated with another position") };
        }
        if boot_ms < last.boot_ms {
            return Err("time_boot_ms went backwards");
        }
        let dt = (boot_ms - last.boot_ms) as f64 * 1e-3;
        if !self.plausible.reachable(&last.pos, pos, dt) {
            return Err("moved faster than limits.max_speed");
        }
        Ok(true)
    }

    fn home(&mut self, hp: &apm::HOME_POSITION_DATA) {
        self.home_alt_m = Some(hp.altitude as f64 * 1e-3);
        if hp.z.is_finite() {
            self.home_local_z = Some(hp.z as f64);
        }
        let offset = match &self.swarm_origin {
            Some(o) => FrameOffset::from_home(o, hp.latitude, hp.longitude, hp.altitude, [hp.x, hp.y, hp.z]),
            None => FrameOffset::IDENTITY,
        };
        if !offset.ned.iter().all(|c| c.is_finite()) {
            return;
        }
        // A local frame whose origin lies outside the geofence would turn every slot into a
        // setpoint that far away (found by the `fcu` fuzz target: 1 500 km): refused, and the
        // drone stays not ready.
        let far = offset.ned.iter().map(|c| c.abs()).fold(0.0, f64::max);
        if far > self.plausible.fence_radius {
            self.counters.home_refused += 1;
            tracing::warn!(
                sysid = self.sysid,
                offset_m = far,
                "HOME_POSITION outside the geofence of the swarm origin: refused"
            );
            return;
        }
        match self.offset {
            Some(held) if self.armed => {
                let moved = (0..3).map(|i| (held.ned[i] - offset.ned[i]).powi(2)).sum::<f64>().sqrt();
                if moved > HOME_SAME_M {
                    self.counters.home_changes_ignored += 1;
                    tracing::warn!(sysid = self.sysid, moved_m = moved, "HOME_POSITION changed in flight: not applied");
                }
            }
            _ => self.offset = Some(offset),
        }
    }

    /// Link supervision and stream requests (the status tick); true when the link was just lost.
    pub fn tick(&mut self, now: f64, out: &mut Vec<apm::MavMessage>) -> bool {
        if self.up && now - self.last_heartbeat > self.timeout {
            self.lose();
            self.counters.link_losses += 1;
            tracing::warn!(sysid = self.sysid, "autopilot link lost: its own failsafe acts; reconnecting");
            return true;
        }
        if self.up {
            self.request_streams(now, out);
        }
        false
    }

    /// The session's state from the autopilot, forgotten: the link counts as down until the
    /// next HEARTBEAT (which asks for the streams again).
    fn lose(&mut self) {
        self.up = false;
        self.local = None;
        self.landed = None;
        self.battery_sys = None;
        self.battery_status = None;
    }

    /// The autopilot restarted (its time went back, `fcu.clock = "autopilot"`): what it said
    /// before is void, as after a lost link (its positions start again from a new
    /// `time_boot_ms`, its streams must be asked for again); true if the link was up.
    pub fn restarted(&mut self) -> bool {
        let was_up = self.up;
        self.lose();
        self.fault = None;
        self.counters.link_losses += was_up as u64;
        was_up
    }

    /// Asks for LOCAL_POSITION_NED at the control rate, the readiness streams, turns the unused
    /// streams off, and asks for HOME_POSITION, until answered.
    fn request_streams(&mut self, now: f64, out: &mut Vec<apm::MavMessage>) {
        if now - self.last_request < REQUEST_EVERY || (self.streams_set && self.offset.is_some()) {
            return;
        }
        self.last_request = now;
        if !self.streams_set {
            let set = |id: u32, us: f64| [id as f32, us as f32, 0.0, 0.0, 0.0, 0.0, 0.0];
            let readiness: &[u32] = if self.readiness_rate > 0.0 {
                &[MSG_SYS_STATUS, MSG_GPS_RAW_INT, MSG_EKF_STATUS_REPORT, MSG_EXTENDED_SYS_STATE]
            } else {
                &[]
            };
            let battery = (self.readiness_rate > 0.0).then(|| set(MSG_BATTERY_STATUS, 1e6 / BATTERY_RATE_HZ));
            let batch: Vec<[f32; 7]> = std::iter::once(set(MSG_LOCAL_POSITION_NED, 1e6 / self.control_rate))
                .chain(readiness.iter().map(|&id| set(id, 1e6 / self.readiness_rate)))
                .chain(battery)
                .chain(self.unused_streams.iter().map(|&id| set(id, -1.0)))
                .collect();
            self.stream_batch = batch.len();
            self.streams_accepted = 0;
            self.streams_denied = 0;
            for p in batch {
                out.push(self.command(apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, p));
            }
        }
        if self.offset.is_none() {
            let p = [MSG_HOME_POSITION as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
            out.push(self.command(apm::MavCmd::MAV_CMD_REQUEST_MESSAGE, p));
        }
    }

    /// The own state in the swarm frame, extrapolated to `now`.
    pub fn own(&self, now: f64) -> Result<Own, NoOwn> {
        if let Some((at, why)) = self.fault {
            if now - at < FAULT_HOLD_S {
                return Err(NoOwn::Fault(why));
            }
        }
        let (Some(s), Some(offset)) = (self.local, self.offset) else { return Err(NoOwn::Unknown) };
        let age = now - s.at;
        if !(self.up && (0.0..=self.stale_after).contains(&age)) {
            return Err(NoOwn::Unknown);
        }
        let local = [0, 1, 2].map(|i| s.pos[i] + s.vel[i] * age);
        Ok(Own { pos: offset.to_swarm(local), vel: s.vel })
    }

    /// What the ground is told of the autopilot while the link is up: its flavour, its
    /// HEARTBEAT custom_mode, and battery 0 if it reports one (BATTERY_STATUS, each field it
    /// lacks from SYS_STATUS).
    pub fn report(&self) -> Option<(Flavour, u32, Option<Battery>)> {
        let flavour = self.flavour.filter(|_| self.up)?;
        let battery = match (self.battery_status, self.battery_sys) {
            (Some(b), sys) => Some(b.or(sys)),
            (None, sys) => sys,
        };
        Some((flavour, self.custom_mode, battery))
    }

    /// The last trusted position in the swarm frame (where to hold after a fault).
    pub fn last_trusted(&self) -> Option<[f64; 3]> {
        Some(self.offset?.to_swarm(self.local?.pos))
    }

    /// What the flight sequence needs to know.
    pub fn view(&self, now: f64) -> Option<FcuView> {
        let flavour = self.flavour.filter(|_| self.up)?;
        let ready = match flavour {
            Flavour::Px4 => self.px4_ready,
            Flavour::ArduPilot => match (&self.ekf, self.gps_fix) {
                (Some(e), Some(fix)) => flavour::ardupilot_ready(e, fix),
                _ => false,
            },
        } && self.offset.is_some();
        Some(FcuView {
            flavour,
            ready,
            armed: self.armed,
            mode: self.mode.unwrap_or(FlightMode::Other(u32::MAX)),
            height: self.own(now).ok().map(|o| -o.pos[2]),
            landed: self.landed,
            above_home: match (self.local, self.home_local_z) {
                (Some(s), Some(hz)) if self.up => Some(hz - s.pos[2]),
                _ => None,
            },
            arm_refused_at: self.arm_refused_at,
        })
    }

    fn command(&self, command: apm::MavCmd, p: [f32; 7]) -> apm::MavMessage {
        crate::fcu::command::long(self.sysid, self.component, command, p)
    }

    /// The autopilot command for a step of the flight sequence.
    pub fn action(&self, action: Action) -> Option<apm::MavMessage> {
        let flavour = self.flavour?;
        Some(match action {
            Action::Arm => self.command(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]),
            Action::Takeoff => {
                let alt = self.altitude;
                let offset_down = self.offset.map_or(0.0, |o| o.ned[2]);
                let p7 = match (flavour, &self.swarm_origin, self.home_alt_m) {
                    // PX4: AMSL altitude. ArduPilot: above home.
                    (Flavour::Px4, Some(o), _) => o.alt + alt,
                    (Flavour::Px4, None, Some(home)) => home + alt,
                    (Flavour::Px4, None, None) => f64::NAN,
                    (Flavour::ArduPilot, _, _) => alt + offset_down,
                };
                self.command(apm::MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., f32::NAN, f32::NAN, f32::NAN, p7 as f32])
            }
            Action::SetMode(m) => {
                let p = flavour.set_mode_params(m)?;
                self.command(apm::MavCmd::MAV_CMD_DO_SET_MODE, [p[0], p[1], p[2], 0., 0., 0., 0.])
            }
        })
    }

    fn target(&self, mask: u16, pos: [f64; 3], acc: [f64; 3]) -> apm::MavMessage {
        self.target_with_velocity(mask, pos, [0.0; 2], acc)
    }

    fn target_with_velocity(&self, mask: u16, pos: [f64; 3], vel: [f64; 2], acc: [f64; 3]) -> apm::MavMessage {
        apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            x: pos[0] as f32,
            y: pos[1] as f32,
            z: pos[2] as f32,
            vx: vel[0] as f32,
            vy: vel[1] as f32,
            afx: acc[0] as f32,
            afy: acc[1] as f32,
            afz: acc[2] as f32,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(mask),
            target_system: self.sysid,
            target_component: self.component,
            coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    }

    /// A position setpoint; `swarm` in the swarm frame, sent in the vehicle's local frame.
    pub fn position_setpoint(&self, swarm: [f64; 3]) -> apm::MavMessage {
        let local = self.offset.unwrap_or(FrameOffset::IDENTITY).to_local(swarm);
        self.target(MASK_POSITION, local, [0.0; 3])
    }

    /// An acceleration setpoint (frame-independent: every local frame is NED-aligned).
    pub fn accel_setpoint(&self, a: [f64; 3]) -> apm::MavMessage {
        self.target(MASK_ACCEL, [0.0; 3], a)
    }

    /// An acceleration setpoint with the horizontal velocity it implies (both NED, frame-independent
    /// like the acceleration): PX4 closes its velocity loop on `v` with `a` as feed-forward.
    pub fn velocity_accel_setpoint(&self, v: [f64; 2], a: [f64; 3]) -> apm::MavMessage {
        self.target_with_velocity(MASK_VELOCITY_ACCEL, [0.0; 3], v, a)
    }

    /// The companion's HEARTBEAT to the autopilot, with the daemon's status word
    /// (`mesh::protocol::Beat::custom_mode`) for ground stations that see it routed.
    pub fn companion_heartbeat(custom_mode: u32) -> apm::MavMessage {
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode,
            mavtype: apm::MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: apm::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::SwarmFile;

    const TOML: &str =
        "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 8\nradius = 5.0\n[floppy]\nh_x = -1.0\n\
        [rigid]\nh_x = -1.0\n[limits]\nmax_horizontal_accel = 3.0\naltitude = 10.0\ngeofence_radius = 100.0\n\
        [mesh]\nbind = \"127.0.0.1:15000\"\nsend_to = [\"127.0.0.1:15001\"]\n[control]\nmass_kg = 1.0\n\
        [fcu]\nlink = \"udpin:127.0.0.1:14540\"\nswarm_origin = { lat = 0.0, lon = 0.0, alt = 0.0 }\n";

    fn session() -> Autopilot {
        let f = SwarmFile::parse(TOML, std::path::Path::new("t.toml")).unwrap();
        Autopilot::new(&Settings::from_file(&f, 8, 2).unwrap())
    }

    fn from(port: u16) -> Source {
        Some(SocketAddr::from(([127, 0, 0, 1], port)))
    }

    fn hdr(sysid: u32, component: u8) -> MavHeader {
        MavHeader { system_id: sysid, component_id: component, sequence: 0 }
    }

    fn hb(armed: bool) -> apm::MavMessage {
        let mut base = apm::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base |= apm::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        apm::MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            autopilot: apm::MavAutopilot::MAV_AUTOPILOT_PX4,
            mavtype: apm::MavType::MAV_TYPE_QUADROTOR,
            base_mode: base,
            ..Default::default()
        })
    }

    fn lpn(ms: u32, x: f32) -> apm::MavMessage {
        apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x,
            z: -10.0,
            ..Default::default()
        })
    }

    fn home(x: f32) -> apm::MavMessage {
        apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA { x, ..Default::default() })
    }

    /// A session locked onto 127.0.0.1:1, armed, at x = 1 m.
    fn flying() -> Autopilot {
        let mut a = session();
        let me = hdr(3, 1);
        assert!(a.on_frame(0.0, from(1), &me, &hb(false)).link_up);
        a.on_frame(0.0, from(1), &me, &home(0.0));
        a.on_frame(0.1, from(1), &me, &hb(true));
        assert!(a.on_frame(0.1, from(1), &me, &lpn(100, 1.0)).position);
        a
    }

    #[test]
    fn frames_from_other_ids_or_addresses_are_ignored_and_counted() {
        let mut a = flying();
        assert!(!a.on_frame(0.2, from(1), &hdr(4, 1), &hb(false)).trusted, "another system");
        assert!(!a.on_frame(0.2, from(1), &hdr(3, 2), &hb(false)).trusted, "another component");
        assert!(!a.on_frame(0.2, from(9), &hdr(3, 1), &hb(false)).trusted, "right ids, another address");
        assert!(!a.on_frame(0.2, from(9), &hdr(3, 1), &home(500.0)).trusted);
        assert_eq!(a.counters.foreign_frames, 4);
        assert!(a.view(0.2).unwrap().armed, "the spoofed disarmed heartbeat changed nothing");
        assert_eq!(a.own(0.2).unwrap().pos[0], 1.0);
    }

    #[test]
    fn a_lost_link_frees_the_lock_for_a_restarted_autopilot() {
        let mut a = flying();
        assert!(a.tick(5.0, &mut Vec::new()), "no heartbeat for 3 s: lost");
        assert!(a.on_frame(5.1, from(7), &hdr(3, 1), &hb(true)).link_up, "a new address after the loss");
        assert_eq!(a.source(), Some(from(7)));
        assert!(a.on_frame(5.2, from(7), &hdr(3, 1), &lpn(5, 1.0)).position, "a rebooted clock after a loss");
    }

    #[test]
    fn impossible_own_positions_are_refused_and_the_drone_holds() {
        let mut a = flying();
        let me = hdr(3, 1);
        for (t, m, why) in [
            (0.12, lpn(120, 1e30), "outside the geofence"),
            (0.14, lpn(140, 21.0), "moved faster than limits.max_speed"),
            (0.16, lpn(90, 1.0), "time_boot_ms went backwards"),
            (0.18, lpn(100, 1.5), "time_boot_ms repeated with another position"),
        ] {
            assert!(!a.on_frame(t, from(1), &me, &m).position);
            assert_eq!(a.own(t), Err(NoOwn::Fault(why)));
        }
        assert_eq!(a.counters.rejected_positions, 4);
        assert_eq!(a.last_trusted().unwrap()[0], 1.0);
        assert!(a.on_frame(0.3, from(1), &me, &lpn(300, 1.1)).position, "a believable one is taken");
        assert!(a.own(0.3).is_err(), "still holding for FAULT_HOLD_S");
        a.on_frame(1.2, from(1), &me, &lpn(1200, 1.2));
        assert!((a.own(1.2).unwrap().pos[0] - 1.2).abs() < 1e-6);
    }

    #[test]
    fn home_is_frozen_once_armed() {
        let mut a = flying();
        a.on_frame(0.2, from(1), &hdr(3, 1), &home(11.4));
        assert_eq!(a.counters.home_changes_ignored, 1);
        assert_eq!(a.own(0.2).unwrap().pos[0], 1.0, "the frame did not move");
        let mut far = session();
        far.on_frame(0.0, from(1), &hdr(3, 1), &hb(false));
        far.on_frame(0.0, from(1), &hdr(3, 1), &home(1.5e6));
        assert_eq!(far.counters.home_refused, 1);
        assert!(!far.view(0.0).unwrap().ready, "no frame, not ready");
        let mut b = session();
        b.on_frame(0.0, from(1), &hdr(3, 1), &hb(false));
        b.on_frame(0.0, from(1), &hdr(3, 1), &home(0.0));
        b.on_frame(0.1, from(1), &hdr(3, 1), &home(2.0));
        b.on_frame(0.1, from(1), &hdr(3, 1), &lpn(100, 1.0));
        assert_eq!(b.own(0.1).unwrap().pos[0], -1.0, "on the ground a new home is applied");
    }

    fn ack(command: apm::MavCmd, result: apm::MavResult) -> apm::MavMessage {
        apm::MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA { command, result, ..Default::default() })
    }

    #[test]
    fn denied_stream_requests_complete_the_batch_and_are_not_sent_again() {
        let mut a = session();
        let me = hdr(3, 1);
        let heard = a.on_frame(0.0, from(1), &me, &hb(false));
        let requests = heard
            .out
            .iter()
            .filter(|m| matches!(m, apm::MavMessage::COMMAND_LONG(c) if c.command == apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
            .count();
        assert!(requests >= 2);
        a.on_frame(0.0, from(1), &me, &home(0.0));
        // ArduPilot denies ALTITUDE (no such stream), accepts the rest.
        for i in 0..requests {
            let r = if i == 3 { apm::MavResult::MAV_RESULT_DENIED } else { apm::MavResult::MAV_RESULT_ACCEPTED };
            a.on_frame(0.1, from(1), &me, &ack(apm::MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, r));
        }
        assert!(a.streams_set());
        let mut out = Vec::new();
        a.tick(5.0, &mut out);
        assert!(out.is_empty(), "nothing re-sent: {out:?}");
    }

    #[test]
    fn an_arm_refusal_is_seen_with_the_autopilots_text_and_takeoff_reads_its_own_state() {
        let mut a = session();
        let me = hdr(3, 1);
        a.on_frame(0.0, from(1), &me, &hb(false));
        // Home 0.5 m above the swarm origin (local z of home −0.5 m with the vehicle on it).
        a.on_frame(
            0.0,
            from(1),
            &me,
            &apm::MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA { z: -0.5, ..Default::default() }),
        );
        a.on_frame(
            0.1,
            from(1),
            &me,
            &apm::MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: 100,
                z: -0.5,
                ..Default::default()
            }),
        );
        let v = a.view(0.1).unwrap();
        assert_eq!((v.above_home, v.on_ground()), (Some(0.0), Some(true)));
        a.on_frame(
            0.2,
            from(1),
            &me,
            &apm::MavMessage::EXTENDED_SYS_STATE(apm::EXTENDED_SYS_STATE_DATA {
                landed_state: apm::MavLandedState::MAV_LANDED_STATE_IN_AIR,
                ..Default::default()
            }),
        );
        assert_eq!(a.view(0.2).unwrap().on_ground(), Some(false), "the landed state wins");
        let text = apm::MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA {
            severity: apm::MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "PreArm: Need Position Estimate".into(),
            ..Default::default()
        });
        a.on_frame(0.3, from(1), &me, &text);
        assert_eq!(a.last_text.as_ref().map(|(_, t)| t.as_str()), Some("PreArm: Need Position Estimate"));
        let heard = a.on_frame(
            0.3,
            from(1),
            &me,
            &ack(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, apm::MavResult::MAV_RESULT_FAILED),
        );
        assert_eq!(a.view(0.3).unwrap().arm_refused_at, Some(0.3));
        assert_eq!(heard.arm_refusal.as_deref(), Some("PreArm: Need Position Estimate"), "the text explains it");
        let silent = a.on_frame(
            5.0,
            from(1),
            &me,
            &ack(apm::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, apm::MavResult::MAV_RESULT_DENIED),
        );
        assert_eq!(silent.arm_refusal.as_deref(), Some("arm refused: MAV_RESULT_DENIED"), "no text: the result");
    }

    #[test]
    fn mode_and_battery_are_reported_from_sys_status_and_battery_status() {
        let mut a = flying();
        let me = hdr(3, 1);
        let (flavour, _, battery) = a.report().unwrap();
        assert_eq!((flavour, battery), (Flavour::Px4, None), "an autopilot that sends no battery");
        let sys = apm::MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
            voltage_battery: 16_100,
            current_battery: 1_230,
            battery_remaining: 91,
            ..Default::default()
        });
        a.on_frame(0.2, from(1), &me, &sys);
        let b = a.report().unwrap().2.unwrap();
        assert_eq!((b.voltage_v, b.current_a, b.remaining_pct), (Some(16.1), Some(12.3), Some(91)));
        let mut cells = [u16::MAX; 10];
        cells[..4].copy_from_slice(&[4000; 4]);
        let status = apm::MavMessage::BATTERY_STATUS(apm::BATTERY_STATUS_DATA {
            voltages: cells,
            current_battery: -1,
            battery_remaining: 90,
            ..Default::default()
        });
        a.on_frame(0.3, from(1), &me, &status);
        let b = a.report().unwrap().2.unwrap();
        assert_eq!((b.voltage_v, b.current_a, b.remaining_pct), (Some(16.0), Some(12.3), Some(90)), "{b:?}");
        assert!(a.tick(5.0, &mut Vec::new()), "link lost");
        assert_eq!(a.report(), None, "nothing reported of an autopilot that is gone");
    }

    #[test]
    fn an_autopilot_with_another_system_id_is_logged_at_most_every_30_s() {
        let mut a = session();
        let apm1 = hdr(1, 1);
        a.on_frame(0.0, from(1), &apm1, &hb(false));
        assert_eq!(a.last_foreign_log, 0.0, "logged at once");
        a.on_frame(10.0, from(1), &apm1, &hb(false));
        assert_eq!(a.last_foreign_log, 0.0, "not again within 30 s");
        a.on_frame(31.0, from(1), &apm1, &hb(false));
        assert_eq!(a.last_foreign_log, 31.0);
    }
}
