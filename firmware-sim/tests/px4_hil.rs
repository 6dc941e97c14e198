//! `px4-hil` over real TCP on loopback, with a client playing PX4's side of `simulator_mavlink`:
//! byte-exact MAVLink 2 HIL messages, the lock-step rules (PX4's clock is the sensor time
//! stamps; no new sensors before the answer once locked), a reconnecting instance, and a
//! closed-loop hover through the interface with an in-test controller; and the sensors as PX4's
//! `sensors` module judges them (no stale fields, the field PX4's magnetic model expects).

use mavlink::dialects::ardupilotmega::*;
use mavlink::MavHeader;
use std::io::Write;
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;
use stencil_sim::json_physics::JsonPhysicsConfig;
use stencil_sim::px4_hil::noise::NoiseParams;
use stencil_sim::px4_hil::protocol::MagField;
use stencil_sim::px4_hil::server::{serve, ServeOptions};
use stencil_sim::px4_hil::sim::Sensors;

fn start(vehicles: usize, duration: f64, truth: Option<std::path::PathBuf>, noise: NoiseParams) -> Vec<SocketAddr> {
    let mut cfg = JsonPhysicsConfig { vehicles, ..Default::default() };
    cfg.imu.gyro_noise = 0.0;
    cfg.imu.accel_noise = 0.0;
    cfg.truth.path = truth;
    let sensors = Sensors { noise, ..Default::default() };
    let opts = ServeOptions { port_base: 0, duration: Some(duration), sensors, ..Default::default() };
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || serve(&cfg, &opts, |a| tx.send(a.to_vec()).unwrap()).expect("serve"));
    rx.recv_timeout(Duration::from_secs(10)).expect("bound")
}

/// PX4's end of one connection.
struct Px4 {
    r: mavlink::MavlinkReader<TcpStream>,
    w: TcpStream,
}

impl Px4 {
    fn connect(a: SocketAddr) -> Self {
        let w = TcpStream::connect(a).unwrap();
        w.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        Self { r: mavlink::MavlinkReader::new(w.try_clone().unwrap()), w }
    }

    fn recv(&mut self) -> Option<(MavHeader, MavMessage)> {
        self.r.read_message::<MavMessage>(mavlink::MavlinkVersion::V2).ok()
    }

    /// The next HIL_SENSOR, with whatever came with it before.
    fn sensor(&mut self) -> (HIL_SENSOR_DATA, Vec<MavMessage>) {
        let mut others = Vec::new();
        loop {
            match self.recv().expect("a message") {
                (_, MavMessage::HIL_SENSOR(s)) => return (s, others),
                (_, m) => others.push(m),
            }
        }
    }

    fn controls(&mut self, time_usec: u64, armed: bool, c: [f32; 4]) {
        let mut controls = [0.0f32; 16];
        controls[..4].copy_from_slice(&c);
        let m = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec,
            controls,
            mode: if armed {
                MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            } else {
                MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            },
            flags: HilActuatorControlsFlags::from_bits_truncate(1),
        });
        let mut buf = Vec::new();
        let h = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        mavlink::write_v2_msg(&mut buf, h, &m).unwrap();
        self.w.write_all(&buf).unwrap();
    }
}

#[test]
fn hil_messages_are_byte_exact_and_lock_stepped_and_an_instance_can_reconnect() {
    let eps = start(2, 60.0, None, NoiseParams::ZERO);
    let mut px4 = Px4::connect(eps[0]);
    // Raw bytes of the first frame: MAVLink 2, HIL_SENSOR (107), payload 65 bytes (common.xml).
    let mut head = [0u8; 10];
    std::io::Read::read_exact(&mut px4.w, &mut head).unwrap();
    assert_eq!(head[0], 0xFD, "MAVLink 2");
    assert_eq!(u32::from_le_bytes([head[7], head[8], head[9], 0]), 107);
    assert!(head[1] as usize <= 65, "payload {} (trailing zeros truncated)", head[1]);
    let mut rest = vec![0u8; head[1] as usize + 2];
    std::io::Read::read_exact(&mut px4.w, &mut rest).unwrap();
    let frame: Vec<u8> = head.iter().chain(&rest).copied().collect();
    let (_, m) = mavlink::MavlinkReader::new(&frame[..])
        .read_message::<MavMessage>(mavlink::MavlinkVersion::V2)
        .expect("CRC and layout");
    let MavMessage::HIL_SENSOR(first) = m else { panic!("{m:?}") };
    assert_eq!(first.time_usec, 4000, "PX4's clock starts one step in");
    assert!((first.zacc + 9.80665).abs() < 1e-3 && first.fields_updated.bits() == 0x1bff);

    // Booting (no controls yet): sensors keep coming, paced at the wall clock, 4 ms apart.
    let mut last = first.time_usec;
    let mut gps = 0;
    for _ in 0..30 {
        let (s, others) = px4.sensor();
        assert_eq!(s.time_usec, last + 4000, "strictly one step apart");
        last = s.time_usec;
        gps += others.iter().filter(|m| matches!(m, MavMessage::HIL_GPS(_))).count();
    }
    assert_eq!(gps, 2, "HIL_GPS with the first sensors, then at 10 Hz (step 25)");
    // Locked by the first controls: nothing new until the next answer.
    px4.controls(last, false, [0.0; 4]);
    let mut queued = 0;
    px4.w.set_read_timeout(Some(Duration::from_millis(300))).unwrap();
    while let Some((_, m)) = px4.recv() {
        if let MavMessage::HIL_SENSOR(s) = m {
            // At most the one the answer released (and any sent before it arrived).
            assert_eq!(s.time_usec, last + 4000 * (queued + 1));
            queued += 1;
        }
    }
    assert!(queued <= 3, "{queued} sensors without answers: not lock-stepped");
    last += 4000 * queued;
    for _ in 0..100 {
        px4.controls(last, false, [0.0; 4]);
        let (s, _) = px4.sensor();
        assert_eq!(s.time_usec, last + 4000);
        last = s.time_usec;
    }
    // Instance 2 connects: its clock starts at one step; instance 1 is not held up by its boot.
    let mut px4b = Px4::connect(eps[1]);
    px4b.w.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    assert_eq!(px4b.sensor().0.time_usec, 4000);
    px4.w.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    px4.controls(last, false, [0.0; 4]);
    let (s, _) = px4.sensor();
    assert_eq!(s.time_usec, last + 4000);
    // Instance 1 restarts (a new connection): a new clock and its vehicle back at rest.
    drop(px4);
    let mut again = Px4::connect(eps[0]);
    let (s, _) = again.sensor();
    assert!(s.time_usec <= 8000, "restarted clock: {}", s.time_usec);
    drop(px4b);
}

/// An in-test flight controller on HIL_SENSOR alone: attitude from integrated gyro, altitude
/// from the barometer's pressure altitude, PD on attitude, PID on altitude, quad-X mixing in
/// PX4's output order (FR CCW, RL CCW, FL CW, RR CW).
struct Controller {
    q: nalgebra::UnitQuaternion<f64>,
    alt0: Option<f64>,
    alt_prev: f64,
    vz: f64,
    integ: f64,
}

impl Controller {
    fn update(&mut self, s: &HIL_SENSOR_DATA, target: f64) -> [f32; 4] {
        let dt = 0.004;
        let w = nalgebra::Vector3::new(s.xgyro as f64, s.ygyro as f64, s.zgyro as f64);
        self.q *= nalgebra::UnitQuaternion::from_scaled_axis(w * dt);
        let (roll, pitch, _) = self.q.euler_angles();
        let alt0 = *self.alt0.get_or_insert(s.pressure_alt as f64);
        let h = s.pressure_alt as f64 - alt0;
        self.vz += ((h - self.alt_prev) / dt - self.vz) * 0.1;
        self.alt_prev = h;
        let e = target - h;
        self.integ += e * dt;
        let thrust = 0.45 + (1.0 * e - 1.2 * self.vz + 0.15 * self.integ) / 27.0;
        let r = -(0.16 * roll + 0.04 * w.x);
        let p = -(0.16 * pitch + 0.04 * w.y);
        let y = -0.05 * w.z;
        let c = [thrust - r + p + y, thrust + r - p + y, thrust + r + p - y, thrust - r - p - y];
        c.map(|v| v.clamp(0.0, 1.0) as f32)
    }
}

#[test]
fn an_in_test_controller_hovers_through_the_interface() {
    let dir = std::env::temp_dir().join(format!("px4-hil-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let truth = dir.join("truth.jsonl");
    let eps = start(1, 25.0, Some(truth.clone()), NoiseParams::default());
    let mut px4 = Px4::connect(eps[0]);
    let mut ctl = Controller { q: Default::default(), alt0: None, alt_prev: 0.0, vz: 0.0, integ: 0.0 };
    while let Some((_, m)) = px4.recv() {
        if let MavMessage::HIL_SENSOR(s) = m {
            let c = ctl.update(&s, 5.0);
            px4.controls(s.time_usec, true, c);
        }
    }
    let text = std::fs::read_to_string(&truth).unwrap();
    let states: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|v| v["kind"] == "state")
        .collect();
    assert!(states.len() > 100, "{} states", states.len());
    let late: Vec<&serde_json::Value> = states.iter().filter(|v| v["t"].as_f64().unwrap() > 20.0).collect();
    assert!(!late.is_empty());
    for v in &late {
        let veh = &v["vehicles"][0];
        let z = veh["pos"][2].as_f64().unwrap();
        let (roll, pitch) = (veh["att"][0].as_f64().unwrap(), veh["att"][1].as_f64().unwrap());
        assert!((z + 5.0).abs() < 0.5, "hovering at 5 m: z {z} at t {}", v["t"]);
        assert!(roll.abs() < 0.1 && pitch.abs() < 0.1, "level: {roll} {pitch}");
        assert_eq!(veh["mode"], "px4");
        assert_eq!(veh["armed"], true);
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// PX4's `DataValidator` staleness rule (modules/sensors/data_validator): a count of values equal
/// to the previous one within 1e-6, run over the axes of each sample in turn and reset by any
/// that differs; the sensor is stale once the count exceeds the threshold (100; the
/// magnetometer's voter 1000).
struct Staleness {
    last: Option<Vec<f32>>,
    count: u32,
    max: u32,
}

impl Staleness {
    fn new() -> Self {
        Self { last: None, count: 0, max: 0 }
    }

    fn put(&mut self, v: &[f32]) {
        if let Some(last) = &self.last {
            for (a, b) in last.iter().zip(v) {
                self.count = if (a - b).abs() < 1e-6 { self.count + 1 } else { 0 };
                self.max = self.max.max(self.count);
            }
        }
        self.last = Some(v.to_vec());
    }
}

/// 4 s at rest through the interface (lock-stepped, disarmed): each sensor's longest run of
/// repeats as PX4 counts it, and the mean magnetometer reading.
fn at_rest(noise: NoiseParams) -> ([u32; 4], [f64; 3]) {
    let eps = start(1, 30.0, None, noise);
    let mut px4 = Px4::connect(eps[0]);
    let mut v = [Staleness::new(), Staleness::new(), Staleness::new(), Staleness::new()];
    let mut mag = [0.0; 3];
    let n = 1000;
    for _ in 0..n {
        let (s, _) = px4.sensor();
        v[0].put(&[s.xacc, s.yacc, s.zacc]);
        v[1].put(&[s.xgyro, s.ygyro, s.zgyro]);
        v[2].put(&[s.xmag, s.ymag, s.zmag]);
        v[3].put(&[s.abs_pressure]);
        for (m, x) in mag.iter_mut().zip([s.xmag, s.ymag, s.zmag]) {
            *m += x as f64 / n as f64;
        }
        px4.controls(s.time_usec, false, [0.0; 4]);
    }
    (v.map(|s| s.max), mag)
}

#[test]
fn px4s_sensors_module_would_keep_every_sensor_and_the_field_is_its_magnetic_models() {
    // Real PX4 on noiseless sensors dropped its magnetometer after 1.36 s and never armed
    // ("heading estimate not stable"): the rule that caught it.
    let (runs, _) = at_rest(NoiseParams::ZERO);
    assert!(runs[2] > 1000 && runs[3] > 100, "noiseless at rest: stale, as PX4 saw it ({runs:?})");
    let (runs, mag) = at_rest(NoiseParams::default());
    assert!(runs.iter().all(|r| *r < 10), "with noise no sensor repeats: {runs:?}");
    // Level, nose north: the mean reading is PX4's WMM field at its default home (0.48239 G,
    // inclination 63.157°, declination 3.406°; the noise averages to < 1 mG over 1000 samples).
    let b = MagField::PX4_DEFAULT_HOME.ned();
    for (m, e) in mag.iter().zip(b.iter()) {
        assert!((m - e).abs() < 0.004, "{mag:?} against {b:?}");
    }
    let declination = mag[1].atan2(mag[0]).to_degrees();
    assert!((declination - 3.406).abs() < 0.5, "{declination}°");
}
