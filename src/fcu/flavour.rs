//! PX4 or ArduPilot, told apart by the autopilot's HEARTBEAT, and each one's conventions:
//! mode encoding (HEARTBEAT custom_mode, MAV_CMD_DO_SET_MODE parameters) and readiness.

use mavlink::dialects::ardupilotmega::{
    EkfStatusFlags, GpsFixType, MavAutopilot, MavModeFlag, MavSysStatusSensor, EKF_STATUS_REPORT_DATA, HEARTBEAT_DATA,
    SYS_STATUS_DATA,
};

/// Which autopilot firmware the FCU runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Flavour {
    Px4,
    ArduPilot,
}

/// The modes the daemon uses, in firmware-neutral terms.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlightMode {
    /// PX4 OFFBOARD / ArduCopter GUIDED: the companion computer's setpoints are flown.
    External,
    /// PX4 AUTO.LOITER (HOLD) / ArduCopter LOITER (BRAKE on request).
    Hold,
    /// PX4 AUTO.TAKEOFF (ArduCopter takes off in GUIDED).
    Takeoff,
    /// PX4 AUTO.LAND / ArduCopter LAND.
    Land,
    /// PX4 POSCTL / ArduCopter LOITER as flown by a pilot.
    Position,
    /// Anything else, with the raw custom_mode.
    Other(u32),
}

// PX4's px4_custom_mode: main mode in bits 16–23, sub mode in bits 24–31.
const PX4_MAIN_POSCTL: u32 = 3;
const PX4_MAIN_AUTO: u32 = 4;
const PX4_MAIN_OFFBOARD: u32 = 6;
const PX4_AUTO_TAKEOFF: u32 = 2;
const PX4_AUTO_LOITER: u32 = 3;
const PX4_AUTO_LAND: u32 = 6;
// ArduCopter's flight mode numbers.
const COPTER_GUIDED: u32 = 4;
const COPTER_LOITER: u32 = 5;
const COPTER_LAND: u32 = 9;

impl Flavour {
    /// From the autopilot field of a HEARTBEAT; `None` for anything else (a GCS, a camera).
    pub fn detect(hb: &HEARTBEAT_DATA) -> Option<Self> {
        match hb.autopilot {
            MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Flavour::Px4),
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Flavour::ArduPilot),
            _ => None,
        }
    }

    /// The firmware's name, as status reports say it.
    pub fn name(self) -> &'static str {
        match self {
            Flavour::Px4 => "px4",
            Flavour::ArduPilot => "ardupilot",
        }
    }

    /// The mode a HEARTBEAT's custom_mode reports.
    pub fn mode(self, custom_mode: u32) -> FlightMode {
        match self {
            Flavour::Px4 => match ((custom_mode >> 16) & 0xFF, custom_mode >> 24) {
                (PX4_MAIN_OFFBOARD, _) => FlightMode::External,
                (PX4_MAIN_POSCTL, _) => FlightMode::Position,
                (PX4_MAIN_AUTO, PX4_AUTO_LOITER) => FlightMode::Hold,
                (PX4_MAIN_AUTO, PX4_AUTO_TAKEOFF) => FlightMode::Takeoff,
                (PX4_MAIN_AUTO, PX4_AUTO_LAND) => FlightMode::Land,
                _ => FlightMode::Other(custom_mode),
            },
            Flavour::ArduPilot => match custom_mode {
                COPTER_GUIDED => FlightMode::External,
                COPTER_LOITER => FlightMode::Hold,
                COPTER_LAND => FlightMode::Land,
                other => FlightMode::Other(other),
            },
        }
    }

    /// MAV_CMD_DO_SET_MODE parameters (param1 base mode, param2, param3) for a mode, if the
    /// firmware has it. ArduCopter has no take-off mode: it takes off in GUIDED.
    pub fn set_mode_params(self, mode: FlightMode) -> Option<[f32; 3]> {
        let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
        match (self, mode) {
            (Flavour::Px4, FlightMode::External) => Some([custom, PX4_MAIN_OFFBOARD as f32, 0.0]),
            (Flavour::Px4, FlightMode::Position) => Some([custom, PX4_MAIN_POSCTL as f32, 0.0]),
            (Flavour::Px4, FlightMode::Hold) => Some([custom, PX4_MAIN_AUTO as f32, PX4_AUTO_LOITER as f32]),
            (Flavour::Px4, FlightMode::Takeoff) => Some([custom, PX4_MAIN_AUTO as f32, PX4_AUTO_TAKEOFF as f32]),
            (Flavour::Px4, FlightMode::Land) => Some([custom, PX4_MAIN_AUTO as f32, PX4_AUTO_LAND as f32]),
            (Flavour::ArduPilot, FlightMode::External | FlightMode::Takeoff) => {
                Some([custom, COPTER_GUIDED as f32, 0.0])
            }
            (Flavour::ArduPilot, FlightMode::Hold | FlightMode::Position) => Some([custom, COPTER_LOITER as f32, 0.0]),
            (Flavour::ArduPilot, FlightMode::Land) => Some([custom, COPTER_LAND as f32, 0.0]),
            (_, FlightMode::Other(_)) => None,
        }
    }
}

/// PX4's main modes (`px4_custom_mode.h`, `PX4_CUSTOM_MAIN_MODE_*`), from 1.
const PX4_MAIN_NAMES: [&str; 10] =
    ["MANUAL", "ALTCTL", "POSCTL", "AUTO", "ACRO", "OFFBOARD", "STABILIZED", "RATTITUDE", "SIMPLE", "TERMINATION"];
/// PX4's AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`), from 1.
const PX4_AUTO_NAMES: [&str; 10] =
    ["READY", "TAKEOFF", "LOITER", "MISSION", "RTL", "LAND", "RTGS", "FOLLOW_TARGET", "PRECLAND", "VTOL_TAKEOFF"];
/// ArduCopter's mode numbers (`Mode::Number`, ArduCopter/mode.h), from 0; "" where unused.
const COPTER_NAMES: [&str; 29] = [
    "STABILIZE",
    "ACRO",
    "ALT_HOLD",
    "AUTO",
    "GUIDED",
    "LOITER",
    "RTL",
    "CIRCLE",
    "",
    "LAND",
    "",
    "DRIFT",
    "",
    "SPORT",
    "FLIP",
    "AUTOTUNE",
    "POSHOLD",
    "BRAKE",
    "THROW",
    "AVOID_ADSB",
    "GUIDED_NOGPS",
    "SMART_RTL",
    "FLOWHOLD",
    "FOLLOW",
    "ZIGZAG",
    "SYSTEMID",
    "AUTOROTATE",
    "AUTO_RTL",
    "TURTLE",
];

impl Flavour {
    /// The name the firmware gives the mode of a HEARTBEAT's custom_mode: PX4 `MAIN` or
    /// `MAIN.SUB` (`OFFBOARD`, `AUTO.LOITER`, `POSCTL.ORBIT`), ArduCopter's mode name (`GUIDED`,
    /// `LAND`); an unknown number as `mode N` (PX4: the raw custom_mode in hex).
    pub fn mode_name(self, custom_mode: u32) -> String {
        match self {
            Flavour::Px4 => {
                let (main, sub) = ((custom_mode >> 16) & 0xFF, custom_mode >> 24);
                let Some(m) = main.checked_sub(1).and_then(|i| PX4_MAIN_NAMES.get(i as usize)) else {
                    return format!("mode 0x{custom_mode:08x}");
                };
                let sub_name = match main {
                    PX4_MAIN_AUTO => sub.checked_sub(1).and_then(|i| PX4_AUTO_NAMES.get(i as usize)).copied(),
                    PX4_MAIN_POSCTL => ["", "ORBIT", "SLOW"].get(sub as usize).copied(),
                    _ => Some(""),
                };
                match sub_name {
                    Some("") => m.to_string(),
                    Some(s) => format!("{m}.{s}"),
                    None => format!("{m}.{sub}"),
                }
            }
            Flavour::ArduPilot => match COPTER_NAMES.get(custom_mode as usize) {
                Some(n) if !n.is_empty() => n.to_string(),
                _ => format!("mode {custom_mode}"),
            },
        }
    }
}

/// Whether the HEARTBEAT says the motors are armed.
pub fn armed(hb: &HEARTBEAT_DATA) -> bool {
    hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}

/// PX4: the position estimate is usable when SYS_STATUS says GPS is present, enabled and healthy,
/// the attitude estimate (AHRS) healthy, no estimate PX4 requires is missing or failing, and the
/// pre-arm checks passed (what MAVSDK's `health` reads).
///
/// PX4 master (`mavlink/streams/SYS_STATUS.hpp::fillOutComponent`) sets a health bit when the
/// component has no error or warning, the present bit only when the component reports itself
/// present, and the enabled bit when present *or* unhealthy ("required, but missing"). The
/// attitude estimate never reports itself present, so a healthy PX4 master says AHRS in the
/// health word only (present 0x300402f, enabled 0x301402f, health 0x1320c83f), and a failing
/// one says it as enabled-but-not-healthy. Older PX4 and the emulation set all three words; both
/// read the same here.
pub fn px4_ready(s: &SYS_STATUS_DATA) -> bool {
    use MavSysStatusSensor as S;
    let gps = S::MAV_SYS_STATUS_SENSOR_GPS;
    let estimates = gps | S::MAV_SYS_STATUS_AHRS | S::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL;
    let (present, enabled, health) =
        (s.onboard_control_sensors_present, s.onboard_control_sensors_enabled, s.onboard_control_sensors_health);
    let failing = (enabled & estimates).difference(health);
    present.contains(gps)
        && enabled.contains(gps)
        && health.contains(gps | S::MAV_SYS_STATUS_AHRS | S::MAV_SYS_STATUS_PREARM_CHECK)
        && failing.is_empty()
}

/// ArduPilot: the EKF reports attitude, horizontal velocity and relative/absolute horizontal and
/// absolute vertical position, is not in constant-position mode, and GPS has a 3-D fix.
pub fn ardupilot_ready(ekf: &EKF_STATUS_REPORT_DATA, gps_fix: GpsFixType) -> bool {
    let need = EkfStatusFlags::EKF_ATTITUDE
        | EkfStatusFlags::EKF_VELOCITY_HORIZ
        | EkfStatusFlags::EKF_POS_HORIZ_REL
        | EkfStatusFlags::EKF_POS_HORIZ_ABS
        | EkfStatusFlags::EKF_POS_VERT_ABS;
    ekf.flags.contains(need)
        && !ekf.flags.contains(EkfStatusFlags::EKF_CONST_POS_MODE)
        && (gps_fix as u32) >= GpsFixType::GPS_FIX_TYPE_3D_FIX as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hb(autopilot: MavAutopilot, custom_mode: u32, base: MavModeFlag) -> HEARTBEAT_DATA {
        HEARTBEAT_DATA { autopilot, custom_mode, base_mode: base, ..HEARTBEAT_DATA::default() }
    }

    #[test]
    fn px4_modes_decode_from_main_and_sub_mode_bytes() {
        let px4 = Flavour::detect(&hb(MavAutopilot::MAV_AUTOPILOT_PX4, 0, MavModeFlag::empty())).unwrap();
        assert_eq!(px4, Flavour::Px4);
        assert_eq!(px4.mode(6 << 16), FlightMode::External);
        assert_eq!(px4.mode((4 << 16) | (3 << 24)), FlightMode::Hold);
        assert_eq!(px4.mode((4 << 16) | (6 << 24)), FlightMode::Land);
        assert_eq!(px4.mode(3 << 16), FlightMode::Position);
        assert_eq!(px4.set_mode_params(FlightMode::Hold), Some([1.0, 4.0, 3.0]));
    }

    #[test]
    fn ardupilot_modes_are_copter_mode_numbers() {
        let ap = Flavour::detect(&hb(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 4, MavModeFlag::empty())).unwrap();
        assert_eq!(ap.mode(4), FlightMode::External);
        assert_eq!(ap.mode(17), FlightMode::Other(17), "BRAKE");
        assert_eq!(ap.set_mode_params(FlightMode::Takeoff), Some([1.0, 4.0, 0.0]), "takes off in GUIDED");
        assert_eq!(Flavour::detect(&hb(MavAutopilot::MAV_AUTOPILOT_INVALID, 0, MavModeFlag::empty())), None);
    }

    #[test]
    fn mode_names_are_the_firmwares_own() {
        assert_eq!(Flavour::Px4.mode_name(6 << 16), "OFFBOARD");
        assert_eq!(Flavour::Px4.mode_name((4 << 16) | (3 << 24)), "AUTO.LOITER");
        assert_eq!(Flavour::Px4.mode_name((4 << 16) | (6 << 24)), "AUTO.LAND");
        assert_eq!(Flavour::Px4.mode_name((3 << 16) | (1 << 24)), "POSCTL.ORBIT");
        assert_eq!(Flavour::Px4.mode_name((4 << 16) | (42 << 24)), "AUTO.42");
        assert_eq!(Flavour::Px4.mode_name(0), "mode 0x00000000");
        assert_eq!(Flavour::ArduPilot.mode_name(4), "GUIDED");
        assert_eq!(Flavour::ArduPilot.mode_name(17), "BRAKE");
        assert_eq!(Flavour::ArduPilot.mode_name(8), "mode 8", "unused number");
        assert_eq!(Flavour::ArduPilot.mode_name(1000), "mode 1000");
    }

    #[test]
    fn armed_is_the_safety_armed_bit() {
        let h = hb(MavAutopilot::MAV_AUTOPILOT_PX4, 0, MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        assert!(armed(&h));
        assert!(!armed(&hb(MavAutopilot::MAV_AUTOPILOT_PX4, 0, MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)));
    }

    fn sys_status(present: u32, enabled: u32, health: u32) -> SYS_STATUS_DATA {
        let bits = MavSysStatusSensor::from_bits_truncate;
        SYS_STATUS_DATA {
            onboard_control_sensors_present: bits(present),
            onboard_control_sensors_enabled: bits(enabled),
            onboard_control_sensors_health: bits(health),
            ..SYS_STATUS_DATA::default()
        }
    }

    /// The words a healthy PX4 master SIH sends ("Ready for takeoff"), as received.
    const MASTER: (u32, u32, u32) = (0x0300_402f, 0x0301_402f, 0x1320_c83f);

    #[test]
    fn px4_master_ready_with_ahrs_in_health_only() {
        assert!(px4_ready(&sys_status(MASTER.0, MASTER.1, MASTER.2)));
    }

    #[test]
    fn px4_master_with_a_failing_estimate_is_not_ready() {
        let (p, e, h) = MASTER;
        // Attitude estimate failing: PX4 clears its health bit and sets it enabled.
        assert!(!px4_ready(&sys_status(p, e | 0x20_0000, h & !0x20_0000)), "AHRS failing");
        assert!(!px4_ready(&sys_status(p, e, h & !0x20_0000)), "AHRS not healthy");
        assert!(!px4_ready(&sys_status(p, e, h & !0x20)), "GPS unhealthy");
        assert!(!px4_ready(&sys_status(p & !0x20, e & !0x20, h)), "no GPS");
        assert!(!px4_ready(&sys_status(p, e, h & !0x4000)), "local position estimate failing");
        assert!(!px4_ready(&sys_status(p, e, h & !0x1000_0000)), "pre-arm checks not passed");
        // A failing sensor the estimate does not need (RC, present nowhere) does not matter.
        assert!(px4_ready(&sys_status(p, e | 0x1_0000, h & !0x1_0000)));
    }

    #[test]
    fn readiness_needs_every_flag() {
        let ok = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS | MavSysStatusSensor::MAV_SYS_STATUS_AHRS;
        let mut s = SYS_STATUS_DATA {
            onboard_control_sensors_present: ok,
            onboard_control_sensors_enabled: ok,
            onboard_control_sensors_health: ok,
            ..SYS_STATUS_DATA::default()
        };
        assert!(!px4_ready(&s), "pre-arm checks not yet passed");
        s.onboard_control_sensors_health |= MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
        assert!(px4_ready(&s), "older PX4: AHRS in all three words");
        let good = EkfStatusFlags::EKF_ATTITUDE
            | EkfStatusFlags::EKF_VELOCITY_HORIZ
            | EkfStatusFlags::EKF_POS_HORIZ_REL
            | EkfStatusFlags::EKF_POS_HORIZ_ABS
            | EkfStatusFlags::EKF_POS_VERT_ABS;
        let ekf = EKF_STATUS_REPORT_DATA { flags: good, ..EKF_STATUS_REPORT_DATA::default() };
        assert!(ardupilot_ready(&ekf, GpsFixType::GPS_FIX_TYPE_3D_FIX));
        assert!(!ardupilot_ready(&ekf, GpsFixType::GPS_FIX_TYPE_2D_FIX));
        let cpm = EKF_STATUS_REPORT_DATA { flags: good | EkfStatusFlags::EKF_CONST_POS_MODE, ..ekf };
        assert!(!ardupilot_ready(&cpm, GpsFixType::GPS_FIX_TYPE_3D_FIX));
    }
}
