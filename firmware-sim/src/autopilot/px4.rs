//! PX4 multicopter as seen over MAVLink: commander's arming and mode rules, offboard with its
//! signal-loss failsafe, AUTO.TAKEOFF / AUTO.LOITER / AUTO.LAND, auto-disarm. Pure.

use super::control::{Axis, Gains, Target};
use super::params::{Encoding, Param, ParamTable};
use super::rtl::{Rtl, RtlParams};
use super::telemetry::{self as tm, Snapshot};
use super::{setpoint, Autopilot, AutopilotConfig, Command, Core, EventKind, Outbox};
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
pub const SUB_RTL: u8 = 5;
pub const SUB_LAND: u8 = 6;

/// PX4's force-arm/disarm magic number (COMPONENT_ARM_DISARM param2).
pub const FORCE_MAGIC: f32 = 21196.0;

/// The navigation states emulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Posctl,
    Offboard,
    Hold,
    Takeoff,
    Land,
    Rtl,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Posctl => "POSCTL",
            Mode::Offboard => "OFFBOARD",
            Mode::Hold => "AUTO.LOITER",
            Mode::Takeoff => "AUTO.TAKEOFF",
            Mode::Land => "AUTO.LAND",
            Mode::Rtl => "AUTO.RTL",
        }
    }

    /// The name commander uses in its texts.
    pub fn px4_name(self) -> &'static str {
        match self {
            Mode::Posctl => "Position",
            Mode::Offboard => "Offboard",
            Mode::Hold => "Hold",
            Mode::Takeoff => "Takeoff",
            Mode::Land => "Land",
            Mode::Rtl => "Return",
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
            Mode::Rtl => (MAIN_AUTO, SUB_RTL),
        }
    }
}

/// HEARTBEAT.custom_mode: main mode in bits 16–23, sub mode in bits 24–31.
pub fn custom_mode(main: u8, sub: u8) -> u32 {
    ((main as u32) << 16) | ((sub as u32) << 24)
}

/// PX4's defaults for the parameters that matter here.
/// The forwarding parameter of the simulator's link `link`. PX4 SITL numbers its MAVLink
/// instances in start order: 0 the GCS link (18570 + i), 1 the onboard link (14580 + i) —
/// the simulator's links 1 and 0. Read at start, as PX4 reads it at boot.
pub fn forward_param(link: usize) -> &'static str {
    match link {
        0 => "MAV_1_FORWARD",
        _ => "MAV_0_FORWARD",
    }
}

pub fn default_params(sysid: u8) -> ParamTable {
    ParamTable::new(
        Encoding::Bytewise,
        vec![
            Param::real("COM_OF_LOSS_T", 1.0),
            Param::int("COM_OBL_RC_ACT", 0.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::real("COM_DISARM_LAND", 2.0),
            Param::real("COM_DISARM_PRFLT", 10.0),
            Param::real("MIS_TAKEOFF_ALT", 2.5),
            Param::real("MPC_ACC_HOR_MAX", 5.0),
            Param::real("MPC_ACC_HOR", 3.0),
            Param::real("MPC_ACC_UP_MAX", 4.0),
            Param::real("MPC_ACC_DOWN_MAX", 3.0),
            Param::real("MPC_XY_VEL_MAX", 12.0),
            Param::real("MPC_Z_VEL_MAX_UP", 3.0),
            Param::real("MPC_Z_VEL_MAX_DN", 1.5),
            Param::real("MPC_TKO_SPEED", 1.5),
            Param::real("MPC_LAND_SPEED", 0.7),
            Param::real("MPC_TILTMAX_AIR", 45.0),
            Param::real("MPC_XY_P", 0.95),
            Param::real("MPC_XY_VEL_P_ACC", 1.8),
            Param::real("MPC_XY_VEL_I_ACC", 0.4),
            Param::real("MPC_Z_P", 1.0),
            Param::real("MPC_Z_VEL_P_ACC", 4.0),
            Param::real("MPC_Z_VEL_I_ACC", 2.0),
            Param::int("NAV_DLL_ACT", 0.0, MavParamType::MAV_PARAM_TYPE_INT32),
            // RC loss: Return (commander_params.c); also what offboard loss becomes without RC.
            Param::int("NAV_RCL_ACT", 2.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::real("RTL_RETURN_ALT", 30.0),
            Param::real("RTL_DESCEND_ALT", 10.0),
            Param::real("RTL_MIN_DIST", 10.0),
            Param::int("RTL_CONE_ANG", 45.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::real("NAV_ACC_RAD", 2.0),
            Param::int("MAV_SYS_ID", sysid as f64, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::int("MAV_COMP_ID", 1.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::int("SYS_AUTOSTART", 10015.0, MavParamType::MAV_PARAM_TYPE_INT32),
            // Forwarding between MAVLink instances: on for both, as PX4 SITL starts them with
            // `-f` (px4-rc.mavlink); heartbeats forwarded (PX4's default).
            Param::int("MAV_0_FORWARD", 1.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::int("MAV_1_FORWARD", 1.0, MavParamType::MAV_PARAM_TYPE_INT32),
            Param::int("MAV_HB_FORW_EN", 1.0, MavParamType::MAV_PARAM_TYPE_INT32),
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
    (tm::BATTERY_STATUS, 0.5),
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
    (tm::BATTERY_STATUS, 0.5),
];

/// SYS_STATUS present/enabled/health words as PX4 master sends them from a quad without RC
/// (`mavlink/streams/SYS_STATUS.hpp`, read from SIH "Ready for takeoff"): the attitude estimate
/// (AHRS, ATTITUDE_STABILIZATION) never reports itself present, so it is in the health word only;
/// RC is required but missing (enabled, not healthy). Until the estimate is usable, GPS, the local
/// position estimate and the pre-arm check are unhealthy.
pub fn sys_status(ready: bool) -> (u32, u32, u32) {
    const PRESENT: u32 = 0x0300_402f;
    const ENABLED: u32 = 0x0301_402f;
    const HEALTH: u32 = 0x1320_c83f;
    const NOT_READY: u32 = 0x20 | 0x4000 | 0x1000_0000;
    (PRESENT, ENABLED, if ready { HEALTH } else { HEALTH & !NOT_READY })
}

/// One emulated PX4.
#[derive(Debug)]
pub struct Px4 {
    core: Core,
    mode: Mode,
    hold: Target,
    offboard: Option<Target>,
    last_sp: f64,
    takeoff_z: f64,
    gains: Gains,
    rtl: Option<Rtl>,
}

impl Px4 {
    pub fn new(
        cfg: &AutopilotConfig,
        index: usize,
        links: usize,
        origin: Vector3<f64>,
    ) -> Result<Self, super::AutopilotError> {
        let mut core =
            Core::new(cfg, index, default_params((index + 1) as u8), ONBOARD_RATES, GCS_RATES, links, origin)?;
        core.battery_per_cell = true;
        let gains = gains(&core.params);
        Ok(Self {
            hold: Target::hold(origin),
            core,
            mode: Mode::Hold,
            offboard: None,
            last_sp: f64::NEG_INFINITY,
            takeoff_z: origin.z,
            gains,
            rtl: None,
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
        if mode == Mode::Rtl && self.mode != Mode::Rtl {
            let p = self.rtl_params();
            self.rtl = Some(Rtl::start(&p, self.core.origin, self.core.est.pos));
        }
        if matches!(mode, Mode::Hold | Mode::Posctl | Mode::Land) {
            let e = &self.core.est;
            let z = if mode == Mode::Land { e.pos.z } else { e.pos.z.min(self.core.origin.z) };
            self.hold = Target { yaw: Some(e.yaw), ..Target::hold(Vector3::new(e.pos.x, e.pos.y, z)) };
        }
        self.mode = mode;
    }

    /// PX4 master's offboard signal (`OffboardChecks`): a setpoint within the last COM_OF_LOSS_T
    /// (no rate of its own; older PX4 documented "> 2 Hz").
    fn offboard_signal(&self, now: f64) -> bool {
        now - self.last_sp <= self.p("COM_OF_LOSS_T")
    }

    /// Arms or disarms with commander's texts ("Armed by external command", "Disarmed by …").
    fn set_armed(&mut self, now: f64, armed: bool, reason: &'static str) {
        let text = match (armed, reason) {
            (true, _) => "Armed by external command",
            (false, "landed") => "Disarmed by landing",
            (false, "preflight_timeout") => "Disarmed by auto preflight disarming",
            (false, _) => "Disarmed by external command",
        };
        self.core.set_armed_saying(now, armed, reason, text);
    }

    /// A refused mode switch, as commander reports it.
    fn refuse_mode(&mut self, name: &str, r: MavResult) -> MavResult {
        self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, format!("Switching to {name} is currently not available"));
        r
    }

    /// DO_SET_MODE / SET_MODE with PX4 main and sub mode.
    fn request_mode(&mut self, now: f64, main: u8, sub: u8) -> MavResult {
        let mode = match (main, sub) {
            (MAIN_POSCTL, _) => Mode::Posctl,
            (MAIN_OFFBOARD, _) => Mode::Offboard,
            (MAIN_AUTO, SUB_LOITER) => Mode::Hold,
            (MAIN_AUTO, SUB_TAKEOFF) => Mode::Takeoff,
            (MAIN_AUTO, SUB_LAND) => Mode::Land,
            (MAIN_AUTO, SUB_RTL) => Mode::Rtl,
            // Manual modes need an RC link, which SITL without a joystick does not have.
            (MAIN_MANUAL | MAIN_ALTCTL | MAIN_ACRO | MAIN_STABILIZED, _) => {
                return self.refuse_mode("manual mode (no RC)", MavResult::MAV_RESULT_DENIED)
            }
            _ => return MavResult::MAV_RESULT_UNSUPPORTED,
        };
        if mode == self.mode {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        // PX4 master (`UserModeIntention::change`) takes any mode while disarmed, OFFBOARD
        // without a setpoint stream included (arming is then refused in it); armed, the mode
        // must be able to run. Once armed in OFFBOARD, losing the stream is the failsafe's
        // (`update`).
        match mode {
            Mode::Offboard if self.core.armed && !self.offboard_signal(now) => {
                return self.refuse_mode("Offboard", MavResult::MAV_RESULT_TEMPORARILY_REJECTED)
            }
            Mode::Posctl | Mode::Hold | Mode::Takeoff | Mode::Land | Mode::Rtl if !self.core.ready => {
                return self.refuse_mode(mode.px4_name(), MavResult::MAV_RESULT_TEMPORARILY_REJECTED)
            }
            Mode::Takeoff => self.takeoff_z = self.core.origin.z - self.p("MIS_TAKEOFF_ALT"),
            _ => {}
        }
        self.set_mode(now, mode, "command");
        MavResult::MAV_RESULT_ACCEPTED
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

    fn rtl_params(&self) -> RtlParams {
        RtlParams {
            return_alt: self.p("RTL_RETURN_ALT"),
            descend_alt: self.p("RTL_DESCEND_ALT"),
            min_dist: self.p("RTL_MIN_DIST"),
            cone_deg: self.p("RTL_CONE_ANG"),
            acc_rad: self.p("NAV_ACC_RAD"),
        }
    }

    /// The mode offboard loss leads to (failsafe.cpp `checkModeFallback`): COM_OBL_RC_ACT, whose
    /// manual choices (0–2: Position, Altitude, Stabilized) become NAV_RCL_ACT without RC —
    /// which the emulation never has. None: stay (NAV_RCL_ACT 0, disabled).
    fn offboard_loss_mode(&self) -> Option<Mode> {
        let act = self.p("COM_OBL_RC_ACT") as i64;
        let rc_loss = |a: i64| match a {
            0 => None,
            1 => Some(Mode::Hold),
            3 => Some(Mode::Land),
            _ => Some(Mode::Rtl),
        };
        match act {
            0..=2 => rc_loss(self.p("NAV_RCL_ACT") as i64),
            4 => Some(Mode::Land),
            5 => Some(Mode::Hold),
            _ => Some(Mode::Rtl),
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
                        self.last_sp = now;
                        self.offboard = Some(t);
                    }
                    Err(reason) => self.core.reject_setpoint(now, reason),
                }
            }
            MavMessage::SET_MODE(m) if m.target_system == self.core.sysid => {
                let r = if m.base_mode.bits() & MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() == 0 {
                    MavResult::MAV_RESULT_UNSUPPORTED
                } else {
                    self.request_mode(now, (m.custom_mode >> 16) as u8, (m.custom_mode >> 24) as u8)
                };
                self.core.flush_texts(out);
                self.core.ack(now, link, from, MavCmd::MAV_CMD_DO_SET_MODE, r, out);
            }
            // MAVLink FTP: answered at once as PX4 without an SD card does.
            MavMessage::FILE_TRANSFER_PROTOCOL(m) if self.core.addressed(m.target_system, m.target_component) => {
                self.core.ftp_nak(from, m, out, link);
            }
            _ => self.handle_command(now, link, from, msg, out),
        }
    }

    fn update(&mut self, now: f64, dt: f64, est: &Estimate) -> Actuation {
        self.core.tick(now, est);
        // Offboard signal loss (never streamed counts): the failsafe acts only when armed.
        if self.mode == Mode::Offboard && self.core.armed && now - self.last_sp > self.p("COM_OF_LOSS_T") {
            if let Some(m) = self.offboard_loss_mode() {
                self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, "Failsafe activated: no offboard signal");
                self.set_mode(now, m, "offboard_loss");
            }
        }
        if self.mode == Mode::Takeoff && !est.landed && (est.pos.z - self.takeoff_z).abs() < 0.15 {
            self.set_mode(now, Mode::Hold, "takeoff_complete");
            self.hold.axes[2] = Axis::hold(self.takeoff_z);
        }
        // Auto-disarm on the ground.
        let limit = if self.core.flown { self.p("COM_DISARM_LAND") } else { self.p("COM_DISARM_PRFLT") };
        let reason = if self.core.flown { "landed" } else { "preflight_timeout" };
        if self.core.auto_disarm(now, limit, reason) {
            let text = if self.core.flown { "Disarmed by landing" } else { "Disarmed by auto preflight disarming" };
            self.core.text(MavSeverity::MAV_SEVERITY_INFO, text);
        }
        if !self.core.armed {
            return Actuation::OFF;
        }
        let (rp, land_speed) = (self.rtl_params(), self.p("MPC_LAND_SPEED"));
        let target = match (self.mode, self.rtl.as_mut()) {
            (Mode::Rtl, Some(rtl)) if !est.landed => Some(rtl.step(&rp, est.pos, land_speed)),
            (Mode::Rtl, _) => None,
            _ => self.target(),
        };
        let Some(target) = target else {
            return self.core.idle();
        };
        let mut g = self.gains;
        if self.mode == Mode::Takeoff {
            g.vel_max_up = self.p("MPC_TKO_SPEED");
        }
        self.core.fly(dt, &g, est, &target)
    }

    super::core_access!();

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
        let landed_state = match (c.est.landed, self.mode) {
            (true, _) => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            (false, Mode::Takeoff) => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            (false, Mode::Land) => MavLandedState::MAV_LANDED_STATE_LANDING,
            _ => MavLandedState::MAV_LANDED_STATE_IN_AIR,
        };
        let heartbeat = c.heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, custom_mode(main, sub), base);
        let mut snap = c.snapshot(now, heartbeat, landed_state, (1 << 24) | (15 << 16) | 0xff);
        snap.sensors = sys_status(c.ready);
        snap
    }

    // Parallel to ardupilot.rs's `command` on purpose (commander's checks and texts).
    fn command(&mut self, now: f64, c: &Command) -> MavResult {
        match c.command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => {
                let force = c.params[1] == FORCE_MAGIC;
                if c.params[0] >= 0.5 {
                    if self.core.armed {
                        MavResult::MAV_RESULT_ACCEPTED
                    } else if (!self.core.ready || (self.mode == Mode::Offboard && !self.offboard_signal(now)))
                        && !force
                    {
                        // Preflight checks fail until the estimator has converged (commander).
                        let text = "Arming denied: Resolve system health failures first";
                        self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, text);
                        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                    } else {
                        self.set_armed(now, true, "command");
                        MavResult::MAV_RESULT_ACCEPTED
                    }
                } else if !self.core.armed {
                    MavResult::MAV_RESULT_ACCEPTED
                } else if !self.core.est.landed && !force {
                    self.core.text(MavSeverity::MAV_SEVERITY_CRITICAL, "Disarming denied: not landed");
                    MavResult::MAV_RESULT_TEMPORARILY_REJECTED
                } else {
                    self.set_armed(now, false, "command");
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
                    return self.refuse_mode("Takeoff", MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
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
                    return self.refuse_mode("Land", MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
                }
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
