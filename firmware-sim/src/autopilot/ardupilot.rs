//! ArduPilot Copter as seen over MAVLink: mode numbers, arming rules, GUIDED with its sub-modes,
//! guided timeout and GUID_OPTIONS, takeoff, LAND, BRAKE, LOITER, auto-disarm, data streams. Pure.

use super::control::{Axis, Gains, Target};
use super::params::{Encoding, Param, ParamTable};
use super::setpoint::{self, Guided};
use super::telemetry::{self as tm, Snapshot};
use super::{Autopilot, AutopilotConfig, Command, Core, EventKind, Outbox};
use crate::vehicle::estimate::Estimate;
use crate::vehicle::{Actuation, G};
use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use nalgebra::Vector3;

/// ArduCopter mode numbers (`Mode::Number`).
pub const STABILIZE: u32 = 0;
pub const ALT_HOLD: u32 = 2;
pub const AUTO: u32 = 3;
pub const GUIDED: u32 = 4;
pub const LOITER: u32 = 5;
pub const RTL: u32 = 6;
pub const LAND: u32 = 9;
pub const BRAKE: u32 = 17;

/// GUID_OPTIONS bits.
pub const DO_NOT_STABILIZE_POSITION_XY: u32 = 1 << 4;
pub const DO_NOT_STABILIZE_VELOCITY_XY: u32 = 1 << 5;

/// Modes emulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Stabilize,
    Guided,
    Loiter,
    Land,
    Brake,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Stabilize => "STABILIZE",
            Mode::Guided => "GUIDED",
            Mode::Loiter => "LOITER",
            Mode::Land => "LAND",
            Mode::Brake => "BRAKE",
        }
    }
    pub fn number(self) -> u32 {
        match self {
            Mode::Stabilize => STABILIZE,
            Mode::Guided => GUIDED,
            Mode::Loiter => LOITER,
            Mode::Land => LAND,
            Mode::Brake => BRAKE,
        }
    }
    fn from_number(n: u32) -> Option<Self> {
        Some(match n {
            STABILIZE => Mode::Stabilize,
            GUIDED => Mode::Guided,
            LOITER => Mode::Loiter,
            LAND => Mode::Land,
            BRAKE => Mode::Brake,
            _ => return None,
        })
    }
    fn needs_position(self) -> bool {
        matches!(self, Mode::Guided | Mode::Loiter | Mode::Brake)
    }
    fn allows_arming(self) -> bool {
        matches!(self, Mode::Stabilize | Mode::Guided | Mode::Loiter)
    }
}

/// ArduCopter's defaults for the parameters that matter here (their units: cm, cm/s, cdeg).
pub fn default_params(sysid: u8) -> ParamTable {
    use MavParamType::*;
    ParamTable::new(
        Encoding::CCast,
        vec![
            Param::real("GUID_TIMEOUT", 3.0),
            Param::int("GUID_OPTIONS", 0.0, MAV_PARAM_TYPE_INT32),
            Param::int("ANGLE_MAX", 3000.0, MAV_PARAM_TYPE_INT16),
            Param::real("WPNAV_SPEED", 1000.0),
            Param::real("WPNAV_SPEED_UP", 250.0),
            Param::real("WPNAV_SPEED_DN", 150.0),
            Param::real("WPNAV_ACCEL", 250.0),
            Param::real("PSC_POSXY_P", 1.0),
            Param::real("PSC_VELXY_P", 2.0),
            Param::real("PSC_VELXY_I", 1.0),
            Param::real("PSC_POSZ_P", 1.0),
            Param::real("PSC_VELZ_P", 5.0),
            Param::real("PSC_VELZ_I", 2.0),
            // LAND: ArduCopter/Parameters.cpp — LAND_SPEED = LAND_SPEED (config.h: 50 cm/s),
            // LAND_SPEED_HIGH = 0 (0: WPNAV_SPEED_DN), LAND_ALT_LOW = 1000 cm (ParametersG2);
            // WPNAV_ACCEL_Z = 100 cm/s² (AC_WPNav.cpp), the vertical accel limit of the descent.
            Param::int("LAND_SPEED", 50.0, MAV_PARAM_TYPE_INT16),
            Param::int("LAND_SPEED_HIGH", 0.0, MAV_PARAM_TYPE_INT16),
            Param::int("LAND_ALT_LOW", 1000.0, MAV_PARAM_TYPE_INT16),
            Param::real("WPNAV_ACCEL_Z", 100.0),
            Param::int("DISARM_DELAY", 10.0, MAV_PARAM_TYPE_INT8),
            // AP_BattMonitor_Params: arming refused below this pack voltage (V; 0 = no check).
            Param::real("BATT_ARM_VOLT", 0.0),
            // ArduPilot 4.7 moved SYSID_THISMAV into the MAV_ namespace (GCS.cpp `MAV_SYSID`;
            // ArduCopter/Parameters.cpp converts a stored old value once, "Added: Mar-2025 for
            // ArduPilot-4.7"); the old name itself no longer exists.
            Param::int("MAV_SYSID", sysid as f64, MAV_PARAM_TYPE_INT16),
            Param::int("FRAME_CLASS", 1.0, MAV_PARAM_TYPE_INT8),
            Param::int("FRAME_TYPE", 1.0, MAV_PARAM_TYPE_INT8),
        ],
    )
}

/// Parameter names ArduPilot 4.7 renamed (Parameters.cpp's `gcs_conversion_info`): only a value
/// stored by an older firmware is converted; the old name in a defaults file or a PARAM_SET is
/// unknown, and ArduPilot skips it (GCS_Param.cpp `handle_param_set`: no answer).
pub const RENAMED: &[&str] = &["SYSID_THISMAV", "SYSID_MYGCS", "TELEM_DELAY"];

/// The message ids this emulation streams that ArduPilot has an `ap_message` for
/// (GCS_Common.cpp `mavlink_id_to_ap_message_id`). ALTITUDE (141) is not one of them.
pub const STREAMABLE: &[u32] = &[
    tm::HEARTBEAT,
    tm::SYS_STATUS,
    tm::GPS_RAW_INT,
    tm::ATTITUDE,
    tm::LOCAL_POSITION_NED,
    tm::GLOBAL_POSITION_INT,
    tm::VFR_HUD,
    tm::AUTOPILOT_VERSION,
    tm::BATTERY_STATUS,
    tm::EKF_STATUS_REPORT,
    tm::HOME_POSITION,
    tm::EXTENDED_SYS_STATE,
];

/// What SITL prints when SET_MESSAGE_INTERVAL names an id without an `ap_message` (and denies it).
fn no_ap_message(id: u32) -> String {
    format!("No ap_message for mavlink id ({id})")
}

/// ArduCopter's `sqrt_controller` (AP_Math/control.cpp): a rate demand that reaches `error` with
/// gain `p` near it and acceleration `lim` further away, no faster than `error / dt`.
fn sqrt_controller(error: f64, p: f64, lim: f64, dt: f64) -> f64 {
    let v = if lim <= 0.0 {
        error * p
    } else if p <= 0.0 {
        error.signum() * (2.0 * lim * error.abs()).sqrt()
    } else {
        let linear = lim / (p * p);
        if error.abs() > linear {
            error.signum() * (2.0 * lim * (error.abs() - linear / 2.0)).sqrt()
        } else {
            error * p
        }
    };
    if dt > 0.0 {
        v.clamp(-error.abs() / dt, error.abs() / dt)
    } else {
        v
    }
}

/// Default stream rates (SRx_ groups), Hz: EXT_STAT 2, POSITION 3, EXTRA1 4, EXTRA2 4, EXTRA3 3
/// (EKF_STATUS_REPORT and BATTERY_STATUS are EXTRA3's, GCS_Common.cpp `STREAM_EXTRA3_msgs`).
pub const RATES: &[(u32, f64)] = &[
    (tm::HEARTBEAT, 1.0),
    (tm::SYS_STATUS, 2.0),
    (tm::GPS_RAW_INT, 2.0),
    (tm::GLOBAL_POSITION_INT, 3.0),
    (tm::LOCAL_POSITION_NED, 3.0),
    (tm::ATTITUDE, 4.0),
    (tm::VFR_HUD, 4.0),
    (tm::EKF_STATUS_REPORT, 3.0),
    (tm::BATTERY_STATUS, 3.0),
    (tm::EXTENDED_SYS_STATE, 3.0),
];

/// REQUEST_DATA_STREAM groups → message ids.
fn stream_group(id: u8) -> &'static [u32] {
    match id {
        2 => &[tm::SYS_STATUS, tm::GPS_RAW_INT],
        6 => &[tm::GLOBAL_POSITION_INT, tm::LOCAL_POSITION_NED],
        10 => &[tm::ATTITUDE],
        11 => &[tm::VFR_HUD],
        12 => &[tm::EKF_STATUS_REPORT, tm::BATTERY_STATUS, tm::EXTENDED_SYS_STATE],
        _ => &[],
    }
}

/// GUIDED's current sub-mode.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Sub {
    Pos(Vector3<f64>),
    PosVel(Vector3<f64>, Vector3<f64>),
    Vel(Vector3<f64>),
    VelAccel(Vector3<f64>, Vector3<f64>),
    /// Acceleration with the kinematic path the position controller tracks.
    Accel {
        acc: Vector3<f64>,
        pos: Vector3<f64>,
        vel: Vector3<f64>,
    },
}

/// One emulated ArduCopter.
#[derive(Debug)]
pub struct ArduPilot {
    core: Core,
    mode: Mode,
    hold: Target,
    sub: Sub,
    sub_updated: f64,
    takeoff_z: Option<f64>,
}

impl ArduPilot {
    pub fn new(
        cfg: &AutopilotConfig,
        index: usize,
        links: usize,
        origin: Vector3<f64>,
    ) -> Result<Self, super::AutopilotError> {
        let mut core = Core::new(cfg, index, default_params((index + 1) as u8), RATES, RATES, links, origin)?;
        core.streamable = Some((STREAMABLE, no_ap_message));
        Ok(Self {
            core,
            mode: Mode::Stabilize,
            hold: Target::hold(origin),
            sub: Sub::Pos(origin),
            sub_updated: 0.0,
            takeoff_z: None,
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    fn p(&self, name: &str) -> f64 {
        self.core.params.value(name)
    }

    fn options(&self) -> u32 {
        self.p("GUID_OPTIONS") as u32
    }

    fn gains(&self) -> Gains {
        Gains {
            xy_p: self.p("PSC_POSXY_P"),
            xy_vel_p: self.p("PSC_VELXY_P"),
            xy_vel_i: self.p("PSC_VELXY_I"),
            z_p: self.p("PSC_POSZ_P"),
            z_vel_p: self.p("PSC_VELZ_P"),
            z_vel_i: self.p("PSC_VELZ_I"),
            vel_max_xy: self.p("WPNAV_SPEED") / 100.0,
            vel_max_up: self.p("WPNAV_SPEED_UP") / 100.0,
            vel_max_down: self.p("WPNAV_SPEED_DN") / 100.0,
            acc_max_xy: G * (self.p("ANGLE_MAX") / 100.0).to_radians().tan(),
            acc_max_z: 5.0,
        }
    }

    /// The stopping point: hold here.
    fn stop_here(&mut self) {
        let e = &self.core.est;
        self.hold = Target { yaw: Some(e.yaw), ..Target::hold(e.pos) };
        self.sub = Sub::Pos(e.pos);
    }

    fn set_mode(&mut self, now: f64, mode: Mode, reason: &'static str) {
        if mode != self.mode {
            self.core.event(now, EventKind::Mode { from: self.mode.name(), to: mode.name(), reason });
        }
        self.mode = mode;
        self.takeoff_z = None;
        self.stop_here();
    }

    /// Texts as ArduCopter's `Copter::set_mode` prints them (mode.cpp: `notify_no_such_mode`,
    /// `mode_change_failed` → "Mode change to %s failed: %s").
    fn request_mode(&mut self, now: f64, number: u32) -> MavResult {
        let Some(mode) = Mode::from_number(number) else {
            if number <= 27 {
                // A real mode this emulation lacks (AUTO, RTL…): ours, not ArduPilot's refusal.
                self.core.text(MavSeverity::MAV_SEVERITY_WARNING, format!("Mode {number} not emulated"));
                return MavResult::MAV_RESULT_UNSUPPORTED;
            }
            self.core.text(MavSeverity::MAV_SEVERITY_WARNING, format!("No such mode {number}"));
            return MavResult::MAV_RESULT_FAILED;
        };
        if mode.needs_position() && !self.core.ready {
            let text = format!("Mode change to {} failed: requires position", mode.name());
            self.core.text(MavSeverity::MAV_SEVERITY_WARNING, text);
            return MavResult::MAV_RESULT_FAILED;
        }
        if mode == Mode::Stabilize && !self.core.est.landed {
            // Without an RC throttle STABILIZE would drop the vehicle. (Emulation's own refusal:
            // real ArduCopter would switch and fall.)
            self.core.text(MavSeverity::MAV_SEVERITY_WARNING, "Mode change to STABILIZE failed: no RC throttle");
            return MavResult::MAV_RESULT_FAILED;
        }
        if mode != self.mode {
            self.set_mode(now, mode, "command");
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    /// Arms or disarms with ArduCopter's texts (AP_Arming_Copter.cpp: "Arming motors",
    /// "Disarming motors").
    fn set_armed(&mut self, now: f64, armed: bool, reason: &'static str) {
        let text = if armed { "Arming motors" } else { "Disarming motors" };
        self.core.set_armed_saying(now, armed, reason, text);
    }

    fn guided_setpoint(&mut self, now: f64, m: &SET_POSITION_TARGET_LOCAL_NED_DATA) {
        if self.mode != Mode::Guided {
            return;
        }
        let (g, yaw, yaw_rate) = match setpoint::ardupilot(m, &self.core.est, self.core.origin) {
            Ok(v) => v,
            Err(reason) => {
                self.core.reject_setpoint(now, reason);
                return;
            }
        };
        let gains = self.gains();
        let clamp_v = |v: Vector3<f64>| {
            let h = (v.x * v.x + v.y * v.y).sqrt();
            let k = if h > gains.vel_max_xy { gains.vel_max_xy / h } else { 1.0 };
            Vector3::new(v.x * k, v.y * k, v.z.clamp(-gains.vel_max_up, gains.vel_max_down))
        };
        let clamp_a = |a: Vector3<f64>| {
            let h = (a.x * a.x + a.y * a.y).sqrt();
            let k = if h > gains.acc_max_xy { gains.acc_max_xy / h } else { 1.0 };
            Vector3::new(a.x * k, a.y * k, a.z.clamp(-gains.acc_max_z, gains.acc_max_z))
        };
        let e = self.core.est;
        self.sub = match g {
            Guided::Pos(p) => Sub::Pos(p),
            Guided::PosVel(p, v) => Sub::PosVel(p, clamp_v(v)),
            Guided::Vel(v) => Sub::Vel(clamp_v(v)),
            Guided::VelAccel(v, a) => Sub::VelAccel(clamp_v(v), clamp_a(a)),
            Guided::Accel(a) => match self.sub {
                // Continue the kinematic path already being tracked.
                Sub::Accel { pos, vel, .. } => Sub::Accel { acc: clamp_a(a), pos, vel },
                _ => Sub::Accel { acc: clamp_a(a), pos: e.pos, vel: e.vel },
            },
            Guided::Stop => {
                self.core.event(now, EventKind::SetpointRejected { reason: "guided re-initialised (stop)" });
                Sub::Pos(e.pos)
            }
        };
        self.takeoff_z = None;
        self.hold.yaw = yaw.or(self.hold.yaw);
        self.hold.yaw_rate = yaw_rate;
        if yaw.is_none() && yaw_rate.is_some() {
            self.hold.yaw = None;
        }
        self.sub_updated = now;
    }

    /// LAND's descent rate (down, m/s) as `Mode::land_run_vertical_control` (mode.cpp) demands it:
    /// a sqrt controller towards LAND_ALT_LOW above ground, limited between LAND_SPEED_HIGH (0:
    /// WPNAV_SPEED_DN) and LAND_SPEED — fast to ~10 m, then 0.5 m/s to touchdown: ≈ 21 s from 10 m
    /// in this plant (the real SITL took ≈ 23 s), ≈ 28 s from 20 m.
    fn land_descent_rate(&self, dt: f64) -> f64 {
        let height = self.core.origin.z - self.core.est.pos.z;
        let alt_low = self.p("LAND_ALT_LOW").max(100.0) / 100.0;
        let slow = self.p("LAND_SPEED").abs() / 100.0;
        let high = self.p("LAND_SPEED_HIGH");
        let fast = if high > 0.0 { high / 100.0 } else { self.p("WPNAV_SPEED_DN") / 100.0 }.max(slow);
        let climb = sqrt_controller(alt_low - height, self.p("PSC_POSZ_P"), self.p("WPNAV_ACCEL_Z") / 100.0, dt);
        -climb.clamp(-fast, -slow)
    }

    fn guided_target(&mut self, now: f64, dt: f64) -> Target {
        let timeout = self.p("GUID_TIMEOUT");
        let expired = now - self.sub_updated > timeout;
        let opts = self.options();
        let mut t = self.hold;
        let set = |t: &mut Target, p: Option<Vector3<f64>>, v: Option<Vector3<f64>>, a: Option<Vector3<f64>>| {
            for i in 0..3 {
                t.axes[i] = Axis { pos: p.map(|p| p[i]), vel: v.map(|v| v[i]), acc: a.map(|a| a[i]) };
            }
        };
        match &mut self.sub {
            Sub::Pos(p) => set(&mut t, Some(*p), None, None),
            Sub::PosVel(p, v) => {
                if expired {
                    *v = Vector3::zeros();
                }
                *p += *v * dt;
                set(&mut t, Some(*p), Some(*v), None);
            }
            Sub::Vel(v) => {
                if expired {
                    *v = Vector3::zeros();
                }
                set(&mut t, None, Some(*v), None);
            }
            Sub::VelAccel(v, a) => {
                if expired {
                    *v = Vector3::zeros();
                    *a = Vector3::zeros();
                }
                set(&mut t, None, Some(*v), Some(*a));
            }
            Sub::Accel { .. } if expired && opts & DO_NOT_STABILIZE_VELOCITY_XY == 0 => {
                // Timeout: velocity and acceleration targets zeroed; the controller brakes to rest.
                self.sub = Sub::Vel(Vector3::zeros());
                set(&mut t, None, Some(Vector3::zeros()), None);
            }
            Sub::Accel { acc, pos, vel } => {
                if expired {
                    *acc = Vector3::zeros();
                    *vel = Vector3::zeros();
                }
                *vel += *acc * dt;
                *pos += *vel * dt;
                set(&mut t, Some(*pos), Some(*vel), Some(*acc));
                if opts & DO_NOT_STABILIZE_VELOCITY_XY != 0 {
                    // Velocity error zeroed → position error has no effect either: feed-forward only.
                    for ax in t.axes.iter_mut().take(2) {
                        ax.pos = None;
                        ax.vel = None;
                    }
                } else if opts & DO_NOT_STABILIZE_POSITION_XY != 0 {
                    for ax in t.axes.iter_mut().take(2) {
                        ax.pos = None;
                    }
                }
            }
        }
        t
    }
}

impl Autopilot for ArduPilot {
    fn handle(&mut self, now: f64, link: usize, from: &MavHeader, msg: &MavMessage, out: &mut Outbox) {
        let snap = self.snapshot(now);
        if self.core.handle_common(now, link, from, msg, &snap, out) {
            return;
        }
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
                if self.core.addressed(m.target_system, m.target_component) =>
            {
                self.guided_setpoint(now, m);
            }
            MavMessage::SET_MODE(m) if m.target_system == self.core.sysid => {
                let r = self.request_mode(now, m.custom_mode);
                self.core.flush_texts(out);
                self.core.ack(now, link, from, MavCmd::MAV_CMD_DO_SET_MODE, r, out);
            }
            MavMessage::REQUEST_DATA_STREAM(m) if self.core.addressed(m.target_system, m.target_component) => {
                let hz = if m.start_stop == 0 { 0.0 } else { m.req_message_rate as f64 };
                let sid = m.req_stream_id as u8;
                let groups: Vec<u8> = if sid == 0 { vec![2, 6, 10, 11, 12] } else { vec![sid] };
                for g in groups {
                    for &id in stream_group(g) {
                        self.core.streams[link].set_rate(id, hz, now);
                    }
                }
            }
            _ => self.handle_command(now, link, from, msg, out),
        }
    }

    fn update(&mut self, now: f64, dt: f64, est: &Estimate) -> Actuation {
        self.core.tick(now, est);
        if let Some(z) = self.takeoff_z {
            if !est.landed && (est.pos.z - z).abs() < 0.15 {
                self.takeoff_z = None;
            }
        }
        // LAND disarms once the land detector has seen the ground for LAND_DETECTOR_TRIGGER_SEC
        // (config.h: 1 s); otherwise Copter::auto_disarm_check after DISARM_DELAY s (default 10).
        let limit = if self.mode == Mode::Land && self.core.flown { 1.0 } else { self.p("DISARM_DELAY") };
        let reason = if self.core.flown { "landed" } else { "auto_disarm" };
        if self.core.auto_disarm(now, limit, reason) {
            self.core.text(MavSeverity::MAV_SEVERITY_INFO, "Disarming motors");
        }
        if !self.core.armed {
            return Actuation::OFF;
        }
        let mut g = self.gains();
        let target = match self.mode {
            Mode::Guided if self.takeoff_z.is_some() || !est.landed => Some(self.guided_target(now, dt)),
            Mode::Loiter | Mode::Brake if !est.landed => Some(self.hold),
            Mode::Land if !est.landed => {
                let mut t = self.hold;
                t.axes[2] = Axis { pos: None, vel: Some(self.land_descent_rate(dt)), acc: None };
                Some(t)
            }
            _ => None,
        };
        let Some(target) = target else {
            return self.core.idle();
        };
        if self.mode == Mode::Brake {
            g.xy_vel_p *= 2.0;
        }
        self.core.fly(dt, &g, est, &target)
    }

    super::core_access!();

    fn snapshot(&self, now: f64) -> Snapshot {
        let c = &self.core;
        let mut base = MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if c.armed && self.mode != Mode::Stabilize {
            base |= MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        }
        let landed_state = match (c.est.landed, self.mode) {
            (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (false, Mode::Land) => MavLandedState::MAV_LANDED_STATE_LANDING,
            (false, _) if self.takeoff_z.is_some() => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        };
        let heartbeat = c.heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, self.mode.number(), base);
        c.snapshot(now, heartbeat, landed_state, (4 << 24) | (5 << 16) | (7 << 8) | 0xff)
    }

    // Parallel to px4.rs's `command` on purpose: each branch mirrors its own firmware's handler
    // (AP_Arming, Copter::set_mode against PX4's commander), whose checks, texts and results
    // differ in every branch; only the custom-mode flag test is alike.
    fn command(&mut self, now: f64, c: &Command) -> MavResult {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = c.params[1] == 2989.0 || c.params[1] == 21196.0;
                if c.params[0] >= 0.5 {
                    if self.core.armed {
                        MavResult::MAV_RESULT_ACCEPTED
                    } else if !self.mode.allows_arming() && !force {
                        // AP_Arming_Copter::mandatory_checks, run while arming: "Arm: " prefix.
                        let text = format!("Arm: {} mode not armable", self.mode.name());
                        self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, text);
                        MavResult::MAV_RESULT_FAILED
                    } else if !self.core.ready && !force {
                        // AP_Arming_Copter: `check_failed(…, "Need Position Estimate")`, pre-arm.
                        self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, "PreArm: Need Position Estimate");
                        MavResult::MAV_RESULT_FAILED
                    } else if self.p("BATT_ARM_VOLT") > 0.0
                        && self.core.battery.voltage() < self.p("BATT_ARM_VOLT")
                        && !force
                    {
                        // AP_Arming::battery_checks while arming ("Arm: " prefix), AP_BattMonitor's
                        // "Battery %d below minimum arming voltage".
                        let text = "Arm: Battery 1 below minimum arming voltage";
                        self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, text);
                        MavResult::MAV_RESULT_FAILED
                    } else {
                        self.set_armed(now, true, "command");
                        self.stop_here();
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                } else if !self.core.est.landed && !force {
                    MavResult::MAV_RESULT_FAILED
                } else {
                    self.set_armed(now, false, "command");
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if (c.params[0] as u32) & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as u32 == 0 {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                }
                self.request_mode(now, c.params[1] as u32)
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                let alt = c.params[6] as f64;
                if self.mode != Mode::Guided || !self.core.armed || !self.core.est.landed || !alt.is_finite() {
                    return MavResult::MAV_RESULT_FAILED;
                }
                let z = self.core.origin.z - alt.max(0.0);
                self.takeoff_z = Some(z);
                let p = self.core.est.pos;
                self.sub = Sub::Pos(Vector3::new(p.x, p.y, z));
                self.sub_updated = now;
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                self.set_mode(now, Mode::Land, "command");
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    fn mode_name(&self) -> &'static str {
        self.mode.name()
    }
}
