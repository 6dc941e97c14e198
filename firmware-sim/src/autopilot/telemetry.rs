//! Telemetry messages built from what the autopilot believes (its estimate, mode, health). Pure.

use crate::vehicle::estimate::Estimate;
use crate::vehicle::G;
use mavlink::dialects::ardupilotmega::*;
use serde::{Deserialize, Serialize};

pub const HEARTBEAT: u32 = 0;
pub const SYS_STATUS: u32 = 1;
pub const GPS_RAW_INT: u32 = 24;
pub const ATTITUDE: u32 = 30;
pub const LOCAL_POSITION_NED: u32 = 32;
pub const GLOBAL_POSITION_INT: u32 = 33;
pub const VFR_HUD: u32 = 74;
pub const ALTITUDE: u32 = 141;
pub const BATTERY_STATUS: u32 = 147;
pub const AUTOPILOT_VERSION: u32 = 148;
pub const EKF_STATUS_REPORT: u32 = 193;
pub const HOME_POSITION: u32 = 242;
pub const EXTENDED_SYS_STATE: u32 = 245;

/// SYS_STATUS sensor bits both SITLs report for a healthy quad, and those that stay unhealthy until
/// the estimate is ready (GPS, absolute pressure… : 0x20 | 0x4000 | 0x20_0000 | 0x1000_0000).
pub const SENSORS: u32 = 0x1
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
pub const NOT_READY: u32 = 0x20 | 0x4000 | 0x20_0000 | 0x1000_0000;

/// Message names accepted in configuration (`[autopilot.rates]`).
pub const NAMES: &[(&str, u32)] = &[
    ("HEARTBEAT", HEARTBEAT),
    ("SYS_STATUS", SYS_STATUS),
    ("GPS_RAW_INT", GPS_RAW_INT),
    ("ATTITUDE", ATTITUDE),
    ("LOCAL_POSITION_NED", LOCAL_POSITION_NED),
    ("GLOBAL_POSITION_INT", GLOBAL_POSITION_INT),
    ("VFR_HUD", VFR_HUD),
    ("ALTITUDE", ALTITUDE),
    ("BATTERY_STATUS", BATTERY_STATUS),
    ("EKF_STATUS_REPORT", EKF_STATUS_REPORT),
    ("HOME_POSITION", HOME_POSITION),
    ("EXTENDED_SYS_STATE", EXTENDED_SYS_STATE),
];

pub fn id_of(name: &str) -> Option<u32> {
    NAMES.iter().find(|(n, _)| *n == name).map(|&(_, id)| id)
}

/// Geodetic origin of the local frame (home).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Home {
    /// Degrees.
    pub lat: f64,
    /// Degrees.
    pub lon: f64,
    /// Metres above mean sea level.
    pub alt: f64,
}

impl Default for Home {
    fn default() -> Self {
        // PX4 SITL's default home (Zürich Irchel park).
        Self { lat: 47.397742, lon: 8.545594, alt: 488.0 }
    }
}

const EARTH_RADIUS: f64 = 6_378_137.0;

impl Home {
    /// (lat, lon) in degrees of a local north/east offset (equirectangular, fine over kilometres).
    pub fn geodetic(&self, north: f64, east: f64) -> (f64, f64) {
        let lat = self.lat + (north / EARTH_RADIUS).to_degrees();
        let lon = self.lon + (east / (EARTH_RADIUS * self.lat.to_radians().cos())).to_degrees();
        (lat, lon)
    }
}

/// Everything a telemetry message is built from, captured once per tick.
#[derive(Clone, Debug)]
pub struct Snapshot {
    pub now: f64,
    pub est: Estimate,
    pub home: Home,
    pub heartbeat: HEARTBEAT_DATA,
    /// SYS_STATUS present/enabled/health bitmasks.
    pub sensors: (u32, u32, u32),
    pub landed_state: MavLandedState,
    /// Position estimate usable (after the readiness delay).
    pub position_ok: bool,
    /// Throttle in percent for VFR_HUD.
    pub throttle: u16,
    /// Home offset (NED) of the vehicle's spawn point, m: LOCAL_POSITION_NED is relative to it.
    pub origin: nalgebra::Vector3<f64>,
    pub flight_sw_version: u32,
    pub sysid: u8,
    pub battery: super::battery::Battery,
    /// BATTERY_STATUS with a voltage per cell (PX4) or the pack's in cell 0 (ArduPilot).
    pub battery_per_cell: bool,
}

fn sensors(b: u32) -> MavSysStatusSensor {
    MavSysStatusSensor::from_bits_truncate(b)
}

/// Roll and pitch the airframe needs to deliver thrust acceleration `acc` at heading `yaw`.
pub fn attitude(acc: &nalgebra::Vector3<f64>, yaw: f64) -> (f64, f64) {
    let (s, c) = yaw.sin_cos();
    let fwd = c * acc.x + s * acc.y;
    let right = -s * acc.x + c * acc.y;
    let up = (G - acc.z).max(0.1);
    let pitch = -(fwd / up).atan();
    let roll = (right * pitch.cos() / up).atan();
    (roll, pitch)
}

/// The message `id` from `s`, or None when this autopilot would not send it now.
pub fn build(id: u32, s: &Snapshot) -> Option<MavMessage> {
    status(id, s).or_else(|| global(id, s)).or_else(|| local(id, s))
}

/// What the vehicle says of itself: heartbeat, health, battery, landed state, EKF, version.
fn status(id: u32, s: &Snapshot) -> Option<MavMessage> {
    Some(match id {
        HEARTBEAT => MavMessage::HEARTBEAT(s.heartbeat.clone()),
        SYS_STATUS => {
            let (voltage_battery, current_battery, battery_remaining) = s.battery.sys_status_fields();
            MavMessage::SYS_STATUS(SYS_STATUS_DATA {
                onboard_control_sensors_present: sensors(s.sensors.0),
                onboard_control_sensors_enabled: sensors(s.sensors.1),
                onboard_control_sensors_health: sensors(s.sensors.2),
                load: 200,
                voltage_battery,
                current_battery,
                battery_remaining,
                ..Default::default()
            })
        }
        BATTERY_STATUS => {
            let (_, current_battery, battery_remaining) = s.battery.sys_status_fields();
            MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                current_consumed: (s.battery.consumed_ah * 1e3).round() as i32,
                energy_consumed: -1,
                temperature: i16::MAX,
                voltages: s.battery.cell_voltages(s.battery_per_cell),
                current_battery,
                id: 0,
                battery_function: MavBatteryFunction::MAV_BATTERY_FUNCTION_ALL,
                mavtype: MavBatteryType::MAV_BATTERY_TYPE_LIPO,
                battery_remaining,
                ..Default::default()
            })
        }
        EXTENDED_SYS_STATE => MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: s.landed_state,
        }),
        EKF_STATUS_REPORT => {
            // Healthy ArduPilot EKF: attitude, velocities, positions (rel/abs/vert/AGL) and predicted
            // positions, 0x37f; never EKF_CONST_POS_MODE (0x80), which means no usable position.
            let ok = if s.position_ok { 0x37f } else { 0 };
            MavMessage::EKF_STATUS_REPORT(EKF_STATUS_REPORT_DATA {
                velocity_variance: 0.02,
                pos_horiz_variance: 0.02,
                pos_vert_variance: 0.02,
                compass_variance: 0.02,
                terrain_alt_variance: 0.0,
                flags: EkfStatusFlags::from_bits_truncate(ok),
                ..Default::default()
            })
        }
        AUTOPILOT_VERSION => MavMessage::AUTOPILOT_VERSION(AUTOPILOT_VERSION_DATA {
            capabilities: MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MISSION_INT,
            flight_sw_version: s.flight_sw_version,
            uid: 0x5354_454e_0000_0000 | s.sysid as u64,
            ..Default::default()
        }),
        _ => return None,
    })
}

/// The estimate on the globe: GPS fix, global position, home.
fn global(id: u32, s: &Snapshot) -> Option<MavMessage> {
    let ms = (s.now * 1e3) as u32;
    let e = &s.est;
    let (lat, lon) = s.home.geodetic(e.pos.x, e.pos.y);
    let alt_rel = -e.pos.z;
    let speed = (e.vel.x * e.vel.x + e.vel.y * e.vel.y).sqrt();
    let heading_deg = e.yaw.to_degrees().rem_euclid(360.0);
    Some(match id {
        GPS_RAW_INT => MavMessage::GPS_RAW_INT(GPS_RAW_INT_DATA {
            time_usec: (s.now * 1e6) as u64,
            lat: (lat * 1e7) as i32,
            lon: (lon * 1e7) as i32,
            alt: ((s.home.alt + alt_rel) * 1e3) as i32,
            eph: 70,
            epv: 100,
            vel: (speed * 100.0) as u16,
            cog: (e.vel.y.atan2(e.vel.x).to_degrees().rem_euclid(360.0) * 100.0) as u16,
            fix_type: GpsFixType::GPS_FIX_TYPE_3D_FIX,
            satellites_visible: 16,
            ..Default::default()
        }),
        GLOBAL_POSITION_INT if s.position_ok => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: ms,
            lat: (lat * 1e7) as i32,
            lon: (lon * 1e7) as i32,
            alt: ((s.home.alt + alt_rel) * 1e3) as i32,
            relative_alt: (alt_rel * 1e3) as i32,
            vx: (e.vel.x * 100.0) as i16,
            vy: (e.vel.y * 100.0) as i16,
            vz: (e.vel.z * 100.0) as i16,
            hdg: (heading_deg * 100.0) as u16,
        }),
        HOME_POSITION if s.position_ok => {
            let (hlat, hlon) = s.home.geodetic(s.origin.x, s.origin.y);
            MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: (hlat * 1e7) as i32,
                longitude: (hlon * 1e7) as i32,
                altitude: (s.home.alt * 1e3) as i32,
                q: [1.0, 0.0, 0.0, 0.0],
                time_usec: (s.now * 1e6) as u64,
                ..Default::default()
            })
        }
        _ => return None,
    })
}

/// The estimate in the local frame: attitude, position and velocity, altitude, HUD.
fn local(id: u32, s: &Snapshot) -> Option<MavMessage> {
    let ms = (s.now * 1e3) as u32;
    let e = &s.est;
    let alt_rel = -e.pos.z;
    let rel = e.pos - s.origin;
    let speed = (e.vel.x * e.vel.x + e.vel.y * e.vel.y).sqrt();
    let heading_deg = e.yaw.to_degrees().rem_euclid(360.0);
    Some(match id {
        ATTITUDE => {
            let (roll, pitch) = attitude(&e.acc, e.yaw);
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: ms,
                roll: roll as f32,
                pitch: pitch as f32,
                yaw: e.yaw as f32,
                ..Default::default()
            })
        }
        LOCAL_POSITION_NED if s.position_ok => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: ms,
            x: rel.x as f32,
            y: rel.y as f32,
            z: rel.z as f32,
            vx: e.vel.x as f32,
            vy: e.vel.y as f32,
            vz: e.vel.z as f32,
        }),
        ALTITUDE if s.position_ok => MavMessage::ALTITUDE(ALTITUDE_DATA {
            time_usec: (s.now * 1e6) as u64,
            altitude_monotonic: (s.home.alt + alt_rel) as f32,
            altitude_amsl: (s.home.alt + alt_rel) as f32,
            altitude_local: alt_rel as f32,
            altitude_relative: alt_rel as f32,
            altitude_terrain: f32::NAN,
            bottom_clearance: f32::NAN,
        }),
        VFR_HUD => MavMessage::VFR_HUD(VFR_HUD_DATA {
            airspeed: speed as f32,
            groundspeed: speed as f32,
            alt: (s.home.alt + alt_rel) as f32,
            climb: -e.vel.z as f32,
            heading: heading_deg as i16,
            throttle: s.throttle,
        }),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_acceleration_pitches_nose_down() {
        let (roll, pitch) = attitude(&nalgebra::Vector3::new(G, 0.0, 0.0), 0.0);
        assert!(roll.abs() < 1e-12);
        assert!((pitch + std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        let (roll, _) = attitude(&nalgebra::Vector3::new(G, 0.0, 0.0), std::f64::consts::FRAC_PI_2);
        assert!(roll < -0.5, "facing east, north acceleration is a roll to the left: {roll}");
    }

    #[test]
    fn geodetic_offsets() {
        let h = Home::default();
        let (lat, lon) = h.geodetic(111.0, 0.0);
        assert!((lat - h.lat - 0.000997).abs() < 1e-5);
        assert_eq!(lon, h.lon);
    }
}
