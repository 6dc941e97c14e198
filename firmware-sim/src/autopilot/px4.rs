//! PX4 multicopter as seen over MAVLink: commander's arming and mode rules, offboard with its
//! signal-loss failsafe, AUTO.TAKEOFF / AUTO.LOITER / AUTO.LAND, auto-disarm. Pure.

use super::control::{Axis, Gains, Target};
use super::params::{Encoding, Param, ParamTable};
use super::telemetry::{self as tm, Snapshot};
use super::{setpoint, Autopilot, AutopilotConfig, Command, Core, Dest, EventKind, Outbox};
use crate::vehicle::estimate::Estimate;
use crate::vehicle::{Actuation, G};
use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use nalgebra::Vector3;

/// PX4 main modes (`px4_custom_mode.h`).
pub const MAIN_MANUAL: u8 = 1;
pub const MAIN_ALTCTL: u8 = 2;
pub const MAIN_POSCTL: u8 = 3;
pub const MAIN_AUTO: u8 = 4;
pub const MAIN_ACRO: u8 = 5;
pub const MAIN_OFFBOARD: u8 = 6;
pub const MAIN_STABILIZED: u8 = 7;
/// AUTO sub modes.
pub const SUB_TAKEOFF: u8 = 2;
pub const SUB_LOITER: u8 = 3;
pub const SUB_LAND: u8 = 6;

/// PX4's force-arm/disarm magic number (COMPONENT_ARM_DISARM param2).
pub const FORCE_MAGIC: f32 = 21196.0;

/// Setpoints must have been arriving faster than this many Hz for OFFBOARD to be accepted.
pub const OFFBOARD_MIN_RATE_HZ: f64 = 2.0;

/// The navigation states emulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Posctl,
    Offboard,
    Hold,
    Takeoff,
    Land,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Posctl => "POSCTL",
            Mode::Offboard => "OFFBOARD",
            Mode::Hold => "AUTO.LOITER",
            Mode::Takeoff => "AUTO.TAKEOFF",
            Mode::Land => "AUTO.LAND",
        }
    }

    /// (main_mode, sub_mode).
    pub fn custom(self) -> (u8, u8) {
        match self {
            Mode::Posctl => (MAIN_POSCTL, 0),
            Mode::Offboard => (MAIN_OFFBOARD, 0),
            Mode::Hold => (MAIN_AUTO, SUB_LOITER),
            Mode::Takeoff => (MAIN_AUTO, SUB_TAKEOFF),
            Mode::Land => (MAIN_AUTO, SUB_LAND),
        }
    }
}

/// HEARTBEAT.custom_mode: main mode in bits 16–23, sub mode in bits 24–31.
pub fn custom_mode(main: u8, sub: u8) -> u32 {
    ((main as u32) << 16) | ((sub as u32) << 24)
}

fn param(name: &'static str, value: f64) -> Param {
    Param { name, value, kind: MavParamType::MAV_PARAM_TYPE_REAL32 }
}

fn int_param(name: &'static str, value: f64) -> Param {
    Param { name, value, kind: MavParamType::MAV_PARAM_TYPE_INT32 }
}

/// PX4's defaults for the parameters that matter here.
pub fn default_params(sysid: u8) -> ParamTable {
    ParamTable::new(
        Encoding::Bytewise,
        vec![
            param("COM_OF_LOSS_T", 1.0),
            int_param("COM_OBL_RC_ACT", 0.0),
            param("COM_DISARM_LAND", 2.0),
            param("COM_DISARM_PRFLT", 10.0),
            param("MIS_TAKEOFF_ALT", 2.5),
            param("MPC_ACC_HOR_MAX", 5.0),
            param("MPC_ACC_HOR", 3.0),
            param("MPC_ACC_UP_MAX", 4.0),
            param("MPC_ACC_DOWN_MAX", 3.0),
            param("MPC_XY_VEL_MAX", 12.0),
            param("MPC_Z_VEL_MAX_UP", 3.0),
            param("MPC_Z_VEL_MAX_DN", 1.5),
            param("MPC_TKO_SPEED", 1.5),
            param("MPC_LAND_SPEED", 0.7),
            param("MPC_TILTMAX_AIR", 45.0),
            param("MPC_XY_P", 0.95),
            param("MPC_XY_VEL_P_ACC", 1.8),
            param("MPC_XY_VEL_I_ACC", 0.4),
            param("MPC_Z_P", 1.0),
            param("MPC_Z_VEL_P_ACC", 4.0),
            param("MPC_Z_VEL_I_ACC", 2.0),
            int_param("NAV_DLL_ACT", 0.0),
            int_param("MAV_SYS_ID", sysid as f64),
            int_param("MAV_COMP_ID", 1.0),
            int_param("SYS_AUTOSTART", 10015.0),
        ],
    )
}

/// Onboard-link default rates (PX4 `MAVLINK_MODE_ONBOARD`), Hz. GPS_RAW_INT is "unlimited" there
/// (every GPS sample); 10 Hz here.
pub const ONBOARD_RATES: &[(u32, f64)] = &[
    (tm::HEARTBEAT, 1.0),
    (tm::SYS_STATUS, 5.0),
    (tm::EXTENDED_SYS_STATE, 5.0),
    (tm::ATTITUDE, 100.0),
    (tm::LOCAL_POSITION_NED, 30.0),
    (tm::GLOBAL_POSITION_INT, 50.0),
    (tm::GPS_RAW_INT, 10.0),
    (tm::HOME_POSITION, 0.5),
    (tm::ALTITUDE, 10.0),
    (tm::VFR_HUD, 10.0),
];

/// GCS-link default rates (PX4 `MAVLINK_MODE_NORMAL`), Hz.
pub const GCS_RATES: &[(u32, f64)] = &[
    (tm::HEARTBEAT, 1.0),
    (tm::SYS_STATUS, 1.0),
    (tm::EXTENDED_SYS_STATE, 1.0),
    (tm::ATTITUDE, 15.0),
    (tm::LOCAL_POSITION_NED, 1.0),
    (tm::GLOBAL_POSITION_INT, 5.0),
    (tm::GPS_RAW_INT, 1.0),
    (tm::HOME_POSITION, 0.5),
    (tm::ALTITUDE, 1.0),
    (tm::VFR_HUD, 4.0),
];

/// SYS_STATUS sensor bits PX4 reports for a healthy SITL quad, and those that stay unhealthy until
/// the estimate is ready.
const SENSORS: u32 = 0x1
    | 0x2
    | 0x4
    | 0x8
    | 0x20
    | 0x400
    | 0x800
    | 0x1000
    | 0x2000
    | 0x4000
    | 0x8000
    | 0x20_0000
    | 0x200_0000
    | 0x1000_0000;
const NOT_READY: u32 = 0x20 | 0x4000 | 0x20_0000 | 0x1000_0000;

/// One emulated PX4.
#[derive(Debug)]
pub struct Px4 {
    core: Core,
    mode: Mode,
    hold: Target,
    offboard: Option<Target>,
    last_sp: f64,
    prev_sp: f64,
    takeoff_z: f64,
    flown: bool,
    gains: Gains,
    last_reject: Option<(&'static str, f64)>,
}

impl Px4 {
    pub fn new(cfg: &AutopilotConfig, index: usize, links: usize, origin: Vector3<f64>) -> Result<Self, String> {
        let core = Core::new(cfg, index, default_params((index + 1) as u8), ONBOARD_RATES, GCS_RATES, links, origin)?;
        let gains = gains(&core.params);
        Ok(Self {
            hold: Target::hold(origin),
            core,
            mode: Mode::Hold,
            offboard: None,
            last_sp: f64::NEG_INFINITY,
            prev_sp: f64::NEG_INFINITY,
            takeoff_z: origin.z,
            flown: false,
            gains,
            last_reject: None,
        })
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    fn p(&self, name: &str) -> f64 {
        self.core.params.value(name)
    }

    fn set_mode(&mut self, now: f64, mode: Mode, reason: &'static str) {
        if mode != self.mode {
            let from = self.mode.name();
            self.core.event(now, EventKind::Mode { from, to: mode.name(), reason });
        }
        if matches!(mode, Mode::Hold | Mode::Posctl | Mode::Land) {
            let e = &self.core.est;
            let z = if mode == Mode::Land { e.pos.z } else { e.pos.z.min(self.core.origin.z) };
            self.hold = Target { yaw: Some(e.yaw), ..Target::hold(Vector3::new(e.pos.x, e.pos.y, z)) };
        }
        self.mode = mode;
    }

    fn offboard_signal(&self, now: f64) -> bool {
        let gap = 1.0 / OFFBOARD_MIN_RATE_HZ;
        now - self.last_sp <= gap && self.last_sp - self.prev_sp <= gap
    }

    /// DO_SET_MODE / SET_MODE with PX4 main and sub mode.
    fn request_mode(&mut self, now: f64, main: u8, sub: u8) -> MavResult {
        let mode = match (main, sub) {
            (MAIN_POSCTL, _) => Mode::Posctl,
            (MAIN_OFFBOARD, _) => Mode::Offboard,
            (MAIN_AUTO, SUB_LOITER) => Mode::Hold,
            (MAIN_AUTO, SUB_TAKEOFF) => Mode::Takeoff,
            (MAIN_AUTO, SUB_LAND) => Mode::Land,
            // Manual modes need an RC link, which SITL without a joystick does not have.
            (MAIN_MANUAL | MAIN_ALTCTL | MAIN_ACRO | MAIN_STABILIZED, _) => return MavResult::MAV_RESULT_DENIED,
            _ => return MavResult::MAV_RESULT_UNSUPPORTED,
        };
        if mode == self.mode {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        match mode {
            Mode::Offboard if !self.offboard_signal(now) => return MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            Mode::Posctl | Mode::Hold | Mode::Takeoff | Mode::Land if !self.core.ready => {
                return MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            }
            Mode::Takeoff => self.takeoff_z = self.core.origin.z - self.p("MIS_TAKEOFF_ALT"),
            _ => {}
        }
        self.set_mode(now, mode, "command");
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn command(&mut self, now: f64, c: &Command) -> MavResult {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = c.params[1] == FORCE_MAGIC;
                if c.params[0] >= 0.5 {
                    if self.core.armed {
                        MavResult::MAV_RESULT_ACCEPTED
                    } else if !self.core.ready && !force {
                        // Preflight checks fail until the estimator has converged.
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    } else if self.mode == Mode::Offboard && !self.offboard_signal(now) {
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    } else {
                        self.flown = false;
                        self.core.set_armed(now, true, "command");
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                } else if !self.core.armed {
                    MavResult::MAV_RESULT_ACCEPTED
                } else if !self.core.est.landed && !force {
                    MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                } else {
                    self.core.set_armed(now, false, "command");
                    MavResult::MAV_RESULT_ACCEPTED
                }
            }
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if (c.params[0] as u32) & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as u32 == 0 {
                    return MavResult::MAV_RESULT_UNSUPPORTED;
                }
                self.request_mode(now, c.params[1] as u8, c.params[2] as u8)
            }
            MavCmd::MAV_CMD_NAV_TAKEOFF => {
                if !self.core.ready {
                    return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
                }
                // param7: AMSL altitude; NaN → MIS_TAKEOFF_ALT above home.
                let alt = c.params[6] as f64;
                let rel = if alt.is_finite() { alt - self.core.home.alt } else { self.p("MIS_TAKEOFF_ALT") };
                self.takeoff_z = self.core.origin.z - rel.max(1.0);
                self.set_mode(now, Mode::Takeoff, "command");
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_NAV_LAND => {
                if !self.core.ready {
                    return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
                }
                self.set_mode(now, Mode::Land, "command");
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        }
    }

    fn snapshot(&self, now: f64) -> Snapshot {
        let c = &self.core;
        let (main, sub) = self.mode.custom();
        let mut base = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_GUIDED_ENABLED;
        base |= if self.mode == Mode::Posctl {
            MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        } else {
            MavModeFlag::MAV_MODE_FLAG_AUTO_ENABLED
        };
        if c.armed {
            base |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        let health = if c.ready { SENSORS } else { SENSORS & !NOT_READY };
        let landed_state = match (c.est.landed, self.mode) {
            (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (false, Mode::Takeoff) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            (false, Mode::Land) => MavLandedState::MAV_LANDED_STATE_LANDING,
            _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        };
        Snapshot {
            now,
            est: c.est,
            home: c.home,
            heartbeat: HEARTBEAT_DATA {
                custom_mode: custom_mode(main, sub),
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: base,
                system_status: if c.armed { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
                mavlink_version: 3,
            },
            sensors: (SENSORS, SENSORS, health),
            landed_state,
            position_ok: c.ready,
            throttle: if c.armed { 50 } else { 0 },
            origin: c.origin,
            flight_sw_version: (1 << 24) | (15 << 16) | 0xff,
            sysid: c.sysid,
        }
    }

    fn target(&self) -> Option<Target> {
        let est = &self.core.est;
        match self.mode {
            Mode::Offboard => self.offboard,
            Mode::Hold | Mode::Posctl if !est.landed => Some(self.hold),
            Mode::Takeoff if self.core.armed => {
                let mut t = self.hold;
                t.axes[2] = Axis::hold(self.takeoff_z);
                Some(t)
            }
            Mode::Land if !est.landed => {
                let mut t = self.hold;
                t.axes[2] = Axis { pos: None, vel: Some(self.p("MPC_LAND_SPEED")), acc: None };
                Some(t)
            }
            _ => None,
        }
    }
}

/// The controller gains and limits from PX4's parameters (SI units).
fn gains(p: &ParamTable) -> Gains {
    Gains {
        xy_p: p.value("MPC_XY_P"),
        xy_vel_p: p.value("MPC_XY_VEL_P_ACC"),
        xy_vel_i: p.value("MPC_XY_VEL_I_ACC"),
        z_p: p.value("MPC_Z_P"),
        z_vel_p: p.value("MPC_Z_VEL_P_ACC"),
        z_vel_i: p.value("MPC_Z_VEL_I_ACC"),
        vel_max_xy: p.value("MPC_XY_VEL_MAX"),
        vel_max_up: p.value("MPC_Z_VEL_MAX_UP"),
        vel_max_down: p.value("MPC_Z_VEL_MAX_DN"),
        acc_max_xy: G * p.value("MPC_TILTMAX_AIR").to_radians().tan(),
        acc_max_z: p.value("MPC_ACC_UP_MAX").max(p.value("MPC_ACC_DOWN_MAX")),
    }
}

impl Autopilot for Px4 {
    fn handle(&mut self, now: f64, link: usize, from: &MavHeader, msg: &MavMessage, out: &mut Outbox) {
        let snap = self.snapshot(now);
        if self.core.handle_common(now, link, from, msg, &snap, out) {
            if matches!(msg, MavMessage::PARAM_SET(_)) {
                self.gains = gains(&self.core.params);
            }
            return;
        }
        match msg {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m)
                if self.core.addressed(m.target_system, m.target_component) =>
            {
                match setpoint::px4(m, &self.core.est, self.core.origin) {
                    Ok(t) => {
                        self.prev_sp = self.last_sp;
                        self.last_sp = now;
                        self.offboard = Some(t);
                    }
                    Err(reason) => {
                        // One event per reason per second, not one per message.
                        if self.last_reject.is_none_or(|(r, t)| r != reason || now - t >= 1.0) {
                            self.last_reject = Some((reason, now));
                            self.core.event(now, EventKind::SetpointRejected { reason });
                        }
                    }
                }
            }
            MavMessage::SET_MODE(m) if m.target_system == self.core.sysid => {
                let r = if m.base_mode.bits() & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() == 0 {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else {
                    self.request_mode(now, (m.custom_mode >> 16) as u8, (m.custom_mode >> 24) as u8)
                };
                self.core.ack(now, link, from, MavCmd::MAV_CMD_DO_SET_MODE, r, out);
            }
            _ => {
                if let Some(c) = Command::from_message(msg) {
                    if self.core.addressed(c.target_system, c.target_component) {
                        let r = self.command(now, &c);
                        self.core.ack(now, link, from, c.command, r, out);
                        if r == MavResult::MAV_RESULT_ACCEPTED && c.command == MavCmd::MAV_CMD_DO_SET_MODE {
                            // A mode change is visible at once, as PX4 sends a heartbeat on change.
                            let snap = self.snapshot(now);
                            out.push(Dest::All, MavMessage::HEARTBEAT(snap.heartbeat));
                        }
                    }
                }
            }
        }
    }

    fn update(&mut self, now: f64, dt: f64, est: &Estimate) -> Actuation {
        self.core.tick(now, est);
        let c = &self.core;
        if c.armed && !est.landed {
            self.flown = true;
        }
        // Offboard signal loss → Hold (COM_OBL_RC_ACT without RC degrades to Hold).
        if self.mode == Mode::Offboard && now - self.last_sp > self.p("COM_OF_LOSS_T") {
            self.set_mode(now, Mode::Hold, "offboard_loss");
        }
        if self.mode == Mode::Takeoff && !est.landed && (est.pos.z - self.takeoff_z).abs() < 0.15 {
            self.set_mode(now, Mode::Hold, "takeoff_complete");
            self.hold.axes[2] = Axis::hold(self.takeoff_z);
        }
        // Auto-disarm on the ground.
        if let (true, Some(t_landed)) = (self.core.armed, self.core.landed_at) {
            let since = now - t_landed.max(self.core.armed_at);
            let limit = if self.flown { self.p("COM_DISARM_LAND") } else { self.p("COM_DISARM_PRFLT") };
            if limit > 0.0 && since > limit {
                let reason = if self.flown { "landed" } else { "preflight_timeout" };
                self.core.set_armed(now, false, reason);
            }
        }
        if !self.core.armed {
            return Actuation::OFF;
        }
        let Some(target) = self.target() else {
            // Armed on the ground, idling.
            self.core.ctl.reset();
            return Actuation { motors_on: true, acc: Vector3::new(0.0, 0.0, 1.0), yaw: None, yaw_rate: 0.0 };
        };
        let mut g = self.gains;
        if self.mode == Mode::Takeoff {
            g.vel_max_up = self.p("MPC_TKO_SPEED");
        }
        let acc = self.core.ctl.update(dt, &g, est, &target);
        Actuation { motors_on: true, acc, yaw: target.yaw, yaw_rate: target.yaw_rate.unwrap_or(0.0) }
    }

    fn emit(&mut self, now: f64, out: &mut Outbox) {
        let snap = self.snapshot(now);
        self.core.emit(now, &snap, out);
    }

    fn drain_events(&mut self, out: &mut Vec<super::Event>) {
        out.append(&mut self.core.events);
    }

    fn mode_name(&self) -> &'static str {
        self.mode.name()
    }

    fn is_armed(&self) -> bool {
        self.core.armed
    }
}
