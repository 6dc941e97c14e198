//! The messages of PX4's `simulator_mavlink` (HIL) interface, as pure functions of a vehicle's
//! state: HIL_SENSOR (IMU, magnetometer, barometer), HIL_GPS, HIL_STATE_QUATERNION (ground truth
//! for PX4's `*_groundtruth` topics), and the motor commands in PX4's HIL_ACTUATOR_CONTROLS.
//! Units as the MAVLink definitions (common.xml) and `SimulatorMavlink.cpp` read them.

use mavlink::dialects::ardupilotmega::{
    HilSensorUpdatedFlags, MavMessage, MavModeFlag, HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA,
    HIL_STATE_QUATERNION_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::{UnitQuaternion, Vector3};

pub use super::noise::SensorErrors;

/// `SimulatorMavlink.hpp` `SensorSource`: which HIL_SENSOR fields are fresh.
pub const ACCEL: u32 = 0b111;
pub const GYRO: u32 = 0b111_000;
pub const MAG: u32 = 0b111_000_000;
pub const BARO: u32 = 0b1_1010_0000_0000;

/// Earth's magnetic field as PX4 expects it: EKF2 and the arming checks compare the
/// magnetometer with PX4's World Magnetic Model tables (`lib/world_magnetic_model`, bilinear on a
/// 10° grid) at the GPS position, so the simulated field must be the table's, not the true WMM.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagField {
    /// East of true north, deg.
    pub declination_deg: f64,
    /// Below the horizontal, deg.
    pub inclination_deg: f64,
    pub strength_gauss: f64,
}

impl MagField {
    /// PX4 master's tables (WMM-2020, dated 2024.41) at PX4's default SITL home, 47.397742 N
    /// 8.545594 E: `get_mag_declination_degrees` etc. evaluated there, and the same inclination and
    /// strength that PX4 reports as `estimator_status.mag_inclination_ref_deg` / `_strength_ref_gs`.
    /// Good within a few kilometres of that home (the table changes by ~0.1° per 10 km there).
    pub const PX4_DEFAULT_HOME: Self =
        Self { declination_deg: 3.40561, inclination_deg: 63.15720, strength_gauss: 0.482387 };

    /// The field in NED, gauss.
    pub fn ned(&self) -> Vector3<f64> {
        let (d, i) = (self.declination_deg.to_radians(), self.inclination_deg.to_radians());
        let h = self.strength_gauss * i.cos();
        Vector3::new(h * d.cos(), h * d.sin(), self.strength_gauss * i.sin())
    }
}

/// Sea-level pressure (hPa) and the ISA lapse (K/m) for the barometer.
const P0_HPA: f64 = 1013.25;
const T0_K: f64 = 288.15;
const LAPSE: f64 = 0.0065;
/// Specific gas constant of dry air, J/(kg K), for the barometer's altitude per pascal.
const R_AIR: f64 = 287.05;

/// A vehicle as the HIL messages describe it: NED position from home, m; NED velocity, m/s;
/// attitude body (FRD) → NED; body rates, rad/s; specific force in body axes, m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub attitude: UnitQuaternion<f64>,
    pub rate: Vector3<f64>,
    pub specific_force: Vector3<f64>,
}

/// Home (latitude, longitude in degrees, altitude AMSL in metres): the emulated autopilots' type.
pub use crate::autopilot::telemetry::Home;

/// PX4's `CONSTANTS_RADIUS_OF_EARTH` (lib/geo), the sphere PX4 projects HIL_GPS back onto for
/// its local frame; the emulated autopilots' `Home::geodetic` keeps WGS-84's equatorial radius.
const PX4_EARTH_RADIUS: f64 = 6_371_000.0;

/// (lat, lon, alt AMSL) of a NED offset from `home` on PX4's sphere (equirectangular; fine over
/// kilometres).
pub fn geodetic(home: &Home, ned: &Vector3<f64>) -> (f64, f64, f64) {
    let lat = home.lat + (ned.x / PX4_EARTH_RADIUS).to_degrees();
    let lon = home.lon + (ned.y / (PX4_EARTH_RADIUS * home.lat.to_radians().cos())).to_degrees();
    (lat, lon, home.alt - ned.z)
}

/// HIL_SENSOR at `time_usec`: the true specific force, rates and field plus the sample's
/// errors `e` (body FRD), the ISA pressure at the vehicle's altitude plus `e.baro_pa` (and the
/// pressure altitude that pressure means).
pub fn sensor(time_usec: u64, k: &Kinematics, e: &SensorErrors, field: &MagField, home: &Home) -> HIL_SENSOR_DATA {
    let accel = k.specific_force + e.accel;
    let gyro = k.rate + e.gyro;
    let mag = k.attitude.inverse_transform_vector(&field.ned()) + e.mag;
    let alt = home.alt - k.position.z;
    let temp_k = T0_K - LAPSE * alt;
    let pressure_pa = P0_HPA * 100.0 * (temp_k / T0_K).powf(5.255_88) + e.baro_pa;
    let density = pressure_pa / (R_AIR * temp_k);
    HIL_SENSOR_DATA {
        time_usec,
        xacc: accel.x as f32,
        yacc: accel.y as f32,
        zacc: accel.z as f32,
        xgyro: gyro.x as f32,
        ygyro: gyro.y as f32,
        zgyro: gyro.z as f32,
        xmag: mag.x as f32,
        ymag: mag.y as f32,
        zmag: mag.z as f32,
        abs_pressure: (pressure_pa / 100.0) as f32,
        diff_pressure: 0.0,
        pressure_alt: (alt - e.baro_pa / (density * crate::multicopter::GRAVITY)) as f32,
        temperature: (temp_k - 273.15) as f32,
        fields_updated: HilSensorUpdatedFlags::from_bits_truncate(ACCEL | GYRO | MAG | BARO),
        id: 0,
    }
}

fn cm_s(v: f64) -> i16 {
    (v * 100.0).round().clamp(i16::MIN as f64, i16::MAX as f64) as i16
}

/// HIL_GPS: a 3-D fix with 10 satellites, eph/epv 0.3/0.4 m (the values PX4's own simulators send).
pub fn gps(time_usec: u64, k: &Kinematics, home: &Home) -> HIL_GPS_DATA {
    let (lat, lon, alt) = geodetic(home, &k.position);
    let v = k.velocity;
    let ground = v.xy().norm();
    let cog = if ground > 0.05 { v.y.atan2(v.x).to_degrees().rem_euclid(360.0) } else { 0.0 };
    HIL_GPS_DATA {
        time_usec,
        fix_type: 3,
        lat: (lat * 1e7).round() as i32,
        lon: (lon * 1e7).round() as i32,
        alt: (alt * 1e3).round() as i32,
        eph: 30,
        epv: 40,
        vel: (ground * 100.0).round().min(u16::MAX as f64 - 1.0) as u16,
        vn: cm_s(v.x),
        ve: cm_s(v.y),
        vd: cm_s(v.z),
        cog: (cog * 100.0).round() as u16 % 36000,
        satellites_visible: 10,
        id: 0,
        yaw: 0,
    }
}

/// HIL_STATE_QUATERNION: the true state (PX4 publishes it as ground truth only).
pub fn state(time_usec: u64, k: &Kinematics, home: &Home) -> HIL_STATE_QUATERNION_DATA {
    let (lat, lon, alt) = geodetic(home, &k.position);
    let q = k.attitude.quaternion();
    let mg = |a: f64| (a / crate::multicopter::GRAVITY * 1e3).round().clamp(-32768.0, 32767.0) as i16;
    let speed = (k.velocity.norm() * 100.0).round().min(u16::MAX as f64) as u16;
    HIL_STATE_QUATERNION_DATA {
        time_usec,
        attitude_quaternion: [q.w as f32, q.i as f32, q.j as f32, q.k as f32],
        rollspeed: k.rate.x as f32,
        pitchspeed: k.rate.y as f32,
        yawspeed: k.rate.z as f32,
        lat: (lat * 1e7).round() as i32,
        lon: (lon * 1e7).round() as i32,
        alt: (alt * 1e3).round() as i32,
        vx: cm_s(k.velocity.x),
        vy: cm_s(k.velocity.y),
        vz: cm_s(k.velocity.z),
        ind_airspeed: speed,
        true_airspeed: speed,
        xacc: mg(k.specific_force.x),
        yacc: mg(k.specific_force.y),
        zacc: mg(k.specific_force.z),
    }
}

/// HIL_ACTUATOR_CONTROLS.flags bit 0: PX4 runs lock-stepped (`ENABLE_LOCKSTEP_SCHEDULER`).
pub const FLAG_LOCKSTEP: u64 = 1;

/// What PX4 asks of the motors in one HIL_ACTUATOR_CONTROLS.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motors {
    /// PX4's time of the answer (its clock: the last HIL_SENSOR's time), µs.
    pub time_usec: u64,
    pub armed: bool,
    pub lockstep: bool,
    /// Motor commands 0..1 on outputs 1..4 (`PWM_MAIN_FUNC1..4` = Motor 1..4), clamped; zero
    /// when disarmed (PX4 sends zeros then).
    pub thrust: [f64; 4],
}

impl Motors {
    pub fn from_message(m: &HIL_ACTUATOR_CONTROLS_DATA) -> Self {
        let armed = m.mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        let mut thrust = [0.0; 4];
        if armed {
            for (t, c) in thrust.iter_mut().zip(&m.controls) {
                *t = if c.is_finite() { (*c as f64).clamp(0.0, 1.0) } else { 0.0 };
            }
        }
        Self { time_usec: m.time_usec, armed, lockstep: m.flags.bits() & FLAG_LOCKSTEP != 0, thrust }
    }

    /// The PWM our multicopter takes for these commands: PX4 none_iris' motor outputs 1..4 are
    /// rotors 0..3 of `CA_ROTOR*` (front-right CCW, rear-left CCW, front-left CW, rear-right CW) —
    /// the order and spin of `multicopter::frame` quad-X — and a command c maps to
    /// `pwm_min + c (pwm_max − pwm_min)`.
    pub fn pwm(&self, pwm_min: f64, pwm_max: f64) -> Vec<u16> {
        if !self.armed {
            return vec![pwm_min.round() as u16; 4];
        }
        self.thrust.iter().map(|c| (pwm_min + c * (pwm_max - pwm_min)).round() as u16).collect()
    }
}

/// The simulator's MAVLink identity on the HIL link (PX4 ignores it; jMAVSim and Gazebo use 1/200).
pub const HEADER: MavHeader = MavHeader { system_id: 1, component_id: 200, sequence: 0 };

/// One MAVLink 2 frame of `msg` with sequence `seq`.
pub fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let mut buf = Vec::with_capacity(300);
    let h = MavHeader { sequence: seq, ..HEADER };
    mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, h, msg).expect("writing into a Vec cannot fail");
    buf
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::HilActuatorControlsFlags;

    fn level_at(z: f64) -> Kinematics {
        Kinematics {
            position: Vector3::new(0.0, 0.0, z),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate: Vector3::zeros(),
            specific_force: Vector3::new(0.0, 0.0, -crate::multicopter::GRAVITY),
        }
    }

    const FIELD: MagField = MagField::PX4_DEFAULT_HOME;

    fn exact(k: &Kinematics) -> HIL_SENSOR_DATA {
        sensor(4000, k, &SensorErrors::default(), &FIELD, &Home::default())
    }

    #[test]
    fn sensor_at_rest_reads_gravity_the_field_and_the_isa_pressure() {
        let s = exact(&level_at(0.0));
        assert_eq!(s.time_usec, 4000);
        assert!((s.zacc + 9.80665).abs() < 1e-5, "FRD: at rest the IMU reads −g on z");
        assert!((s.zmag - 0.430409).abs() < 1e-5 && (s.xmag - 0.217434).abs() < 1e-5, "level, nose north");
        // ISA at 488 m: 956.0 hPa.
        assert!((s.abs_pressure - 956.0).abs() < 0.3, "{}", s.abs_pressure);
        assert_eq!(s.fields_updated.bits(), 0x1bff);
        let up = exact(&level_at(-100.0));
        assert!((s.abs_pressure - up.abs_pressure - 11.2).abs() < 0.3, "100 m up: −11.2 hPa");
        assert!((up.pressure_alt - 588.0).abs() < 1e-3);
    }

    #[test]
    fn the_field_is_px4s_world_magnetic_model_at_its_default_home() {
        // What PX4 master itself computed at 47.397742 N 8.545594 E (its `geo_mag_declination`
        // lookup, and `estimator_status.mag_inclination_ref_deg` / `mag_strength_ref_gs` of a
        // real PX4 on px4-hil): the field we send must agree with it, or EKF2's heading and
        // inclination checks see an error that is ours.
        let b = FIELD.ned();
        let strength = b.norm();
        let inclination = b.z.atan2(b.xy().norm()).to_degrees();
        let declination = b.y.atan2(b.x).to_degrees();
        assert!((strength - 0.48239).abs() < 1e-5, "{strength}");
        assert!((inclination - 63.15720).abs() < 1e-4, "{inclination}");
        assert!((declination - 3.40561).abs() < 1e-4, "{declination}");
    }

    #[test]
    fn errors_add_to_each_field_and_the_baro_altitude_follows_its_pressure() {
        let k = level_at(0.0);
        let e = SensorErrors {
            gyro: Vector3::new(0.01, 0.0, 0.0),
            accel: Vector3::new(0.0, 0.1, 0.0),
            mag: Vector3::new(0.0, 0.0, 0.02),
            baro_pa: 11.0,
        };
        let (s, n) = (exact(&k), sensor(4000, &k, &e, &FIELD, &Home::default()));
        assert_eq!((n.xgyro - s.xgyro, n.yacc - s.yacc), (0.01, 0.1));
        assert!((n.zmag - s.zmag - 0.02).abs() < 1e-6);
        assert!((n.abs_pressure - s.abs_pressure - 0.11).abs() < 1e-4);
        // 11 Pa at 488 m (ρ 1.17 kg/m³): about a metre lower.
        assert!((s.pressure_alt - n.pressure_alt - 0.96).abs() < 0.02, "{}", s.pressure_alt - n.pressure_alt);
    }

    #[test]
    fn yawed_east_the_field_turns_in_body_axes() {
        let mut k = level_at(0.0);
        k.attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let s = exact(&k);
        // Nose east: magnetic north (3.4° east of true north) is on the left (−y body).
        assert!(s.ymag < -0.2 && (s.xmag - 0.0129).abs() < 0.001, "{:?}", (s.xmag, s.ymag));
    }

    #[test]
    fn gps_and_state_use_the_units_of_common_xml() {
        let mut k = level_at(-10.0);
        k.position.x = 111.195; // 0.001° north
        k.velocity = Vector3::new(0.0, 2.0, -0.5);
        let h = Home::default();
        let g = gps(1_000_000, &k, &h);
        assert_eq!((g.fix_type, g.satellites_visible), (3, 10));
        assert_eq!(g.lat, 473_987_420);
        assert_eq!(g.alt, 498_000, "mm AMSL");
        assert_eq!((g.vn, g.ve, g.vd, g.vel, g.cog), (0, 200, -50, 200, 9000));
        let s = state(1_000_000, &k, &h);
        assert_eq!((s.vy, s.vz, s.zacc), (200, -50, -1000));
        assert_eq!(s.attitude_quaternion, [1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn actuator_controls_map_px4_outputs_to_our_quad_x_motors() {
        let armed = MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        let mut m = HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: 8000,
            mode: armed,
            flags: HilActuatorControlsFlags::from_bits_truncate(1),
            ..Default::default()
        };
        m.controls[..4].copy_from_slice(&[0.25, 0.5, 0.75, 1.5]);
        let motors = Motors::from_message(&m);
        assert!(motors.armed && motors.lockstep);
        assert_eq!(motors.thrust, [0.25, 0.5, 0.75, 1.0], "clamped to 0..1");
        assert_eq!(motors.pwm(1000.0, 2000.0), vec![1250, 1500, 1750, 2000]);
        m.mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        assert_eq!(Motors::from_message(&m).pwm(1000.0, 2000.0), vec![1000; 4], "disarmed: off");
        // Output k drives rotor k of PX4's none_iris (CA_ROTOR*): FR CCW, RL CCW, FL CW, RR CW.
        let frame = crate::multicopter::frame::motors(crate::multicopter::FrameKind::X, 1.0);
        let px4: [(f64, f64, f64); 4] =
            [(0.1515, 0.245, 1.0), (-0.1515, -0.1875, 1.0), (0.1515, -0.245, -1.0), (-0.1515, 0.1875, -1.0)];
        for (m, (px, py, ccw)) in frame.iter().zip(px4) {
            assert_eq!(m.position.x.signum(), px.signum());
            assert_eq!(m.position.y.signum(), py.signum());
            assert_eq!(m.yaw_factor, ccw, "KM > 0: counter-clockwise");
        }
    }

    #[test]
    fn frames_are_mavlink_2_with_the_crc_extra_of_common_xml() {
        let f = frame(&MavMessage::HIL_SENSOR(HIL_SENSOR_DATA { time_usec: 1, ..Default::default() }), 7);
        assert_eq!(f[0], 0xFD, "MAVLink 2 magic");
        assert_eq!((f[4], f[5], f[6]), (7, 1, 200), "seq, sysid, compid");
        assert_eq!(u32::from_le_bytes([f[7], f[8], f[9], 0]), 107, "HIL_SENSOR id");
        let (_, back) =
            mavlink::MavlinkReader::new(&f[..]).read_message::<MavMessage>(MavlinkVersion::V2).expect("decodes");
        assert!(matches!(back, MavMessage::HIL_SENSOR(s) if s.time_usec == 1));
    }
}
