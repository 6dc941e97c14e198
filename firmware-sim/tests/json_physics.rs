//! `json-physics` end to end on loopback, without ArduPilot: a test client speaks the SITL side of
//! the JSON protocol (servo packets out, one JSON line back), checks the replies as ArduPilot's
//! own parser reads them, the lock-step across instances, resends and resets; a small in-test
//! attitude/thrust controller hovers the 6-DoF model through the interface in wind and turbulence.
//! Every server binds ephemeral ports (never 9002).

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;
use stencil_sim::json_physics::config::{turbulent_wind, JsonPhysicsConfig};
use stencil_sim::json_physics::protocol::{ServoPacket, State};
use stencil_sim::json_physics::{serve, ServeOptions, ServeStats};
use stencil_sim::multicopter::{MotorModel, MulticopterParams, GRAVITY};
use stencil_sim::sim::config::WindConfig;

const G: f64 = GRAVITY;

fn config(vehicles: usize) -> JsonPhysicsConfig {
    let mut c = JsonPhysicsConfig { vehicles, ..Default::default() };
    c.endpoints.bind = "127.0.0.1".into();
    c.endpoints.port_base = 0;
    c.validate().unwrap();
    c
}

/// Starts the server on its own thread; returns the instances' addresses and the final counters.
fn start(cfg: JsonPhysicsConfig, duration: f64) -> (Vec<SocketAddr>, std::thread::JoinHandle<ServeStats>) {
    let (tx, rx) = std::sync::mpsc::channel();
    let h = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
        rt.block_on(serve(cfg, ServeOptions { duration: Some(duration) }, |a| tx.send(a.to_vec()).unwrap())).unwrap()
    });
    (rx.recv_timeout(Duration::from_secs(10)).expect("server bound"), h)
}

/// The SITL side of one instance.
struct Sitl {
    sock: UdpSocket,
    to: SocketAddr,
    frame: u32,
    rate: u16,
}

impl Sitl {
    fn new(to: SocketAddr, rate: u16) -> Self {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        Self { sock, to, frame: 0, rate }
    }

    fn send(&self, pwm: [u16; 4]) {
        let mut all = vec![1000u16; 16];
        all[..4].copy_from_slice(&pwm);
        let p = ServoPacket { frame_rate: self.rate, frame_count: self.frame, pwm: all };
        self.sock.send_to(&p.encode(), self.to).unwrap();
    }

    fn recv_raw(&self) -> Option<String> {
        let mut buf = [0u8; 4096];
        match self.sock.recv(&mut buf) {
            Ok(n) => Some(String::from_utf8(buf[..n].to_vec()).unwrap()),
            Err(_) => None,
        }
    }

    fn recv(&self) -> State {
        let raw = self.recv_raw().expect("a reply");
        ardupilot_parse(&raw)
    }

    /// One frame: servo packet out, state back.
    fn step(&mut self, pwm: [u16; 4]) -> State {
        self.send(pwm);
        let s = self.recv();
        self.frame += 1;
        s
    }

    /// Expects no reply within `ms` milliseconds.
    fn silent_for(&self, ms: u64) -> bool {
        self.sock.set_read_timeout(Some(Duration::from_millis(ms))).unwrap();
        let r = self.recv_raw();
        self.sock.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        r.is_none()
    }
}

/// Reads a reply the way `SIM_JSON.cpp` does: the text between the last two newlines; each key
/// found with `strstr` after its section, the value right after `"key":`, vectors with
/// `sscanf("[%f, %f, %f]")`. Also checks it against a real JSON parse.
fn ardupilot_parse(raw: &str) -> State {
    assert!(raw.starts_with('\n') && raw.ends_with('\n'), "framing: {raw:?}");
    assert_eq!(raw.matches('\n').count(), 2, "one line: {raw:?}");
    let line = raw.trim_matches('\n');
    let value_at = |section: &str, key: &str| -> &str {
        let s = if section.is_empty() { 1 } else { line.find(section).expect(section) + section.len() + 1 };
        let k = s + line[s..].find(key).unwrap_or_else(|| panic!("{section}/{key} in {line}"));
        &line[k + key.len() + 2..]
    };
    let vector = |section: &str, key: &str, n: usize| -> Vec<f64> {
        let v = value_at(section, key);
        assert!(v.starts_with('['), "{key}: {v}");
        let body = &v[1..v.find(']').unwrap()];
        let xs: Vec<f64> = body.split(',').map(|x| x.trim().parse::<f32>().unwrap() as f64).collect();
        assert_eq!(xs.len(), n, "{key}");
        xs
    };
    let ts = value_at("", "timestamp");
    let ts: f64 = ts[..ts.find([',', '}']).unwrap()].parse().unwrap();
    let gyro = vector("imu", "gyro", 3);
    let accel = vector("imu", "accel_body", 3);
    let position = vector("", "position", 3);
    let velocity = vector("", "velocity", 3);
    let quaternion = vector("", "quaternion", 4);
    let parsed = State::decode(raw).expect("valid JSON");
    let near = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-5 * y.abs().max(1.0));
    assert!((ts - parsed.timestamp).abs() < 1e-9);
    assert!(near(&gyro, &parsed.imu.gyro) && near(&accel, &parsed.imu.accel_body));
    assert!(near(&position, &parsed.position) && near(&velocity, &parsed.velocity));
    assert!(near(&quaternion, &parsed.quaternion));
    parsed
}

#[test]
fn replies_are_sitl_json_lines_and_the_world_waits_for_every_instance() {
    let (addrs, server) = start(config(2), 0.05);
    let (mut a, mut b) = (Sitl::new(addrs[0], 1000), Sitl::new(addrs[1], 1000));
    a.send([1000; 4]);
    assert!(a.silent_for(300), "the world must wait for instance 1 to join");
    // SITL resends the same frame after a second without an answer: still nothing.
    a.send([1000; 4]);
    assert!(a.silent_for(100));
    b.send([1000; 4]);
    let (sa, sb) = (a.recv(), b.recv());
    a.frame += 1;
    b.frame += 1;
    assert!((sa.timestamp - 0.001).abs() < 1e-12 && (sb.timestamp - 0.001).abs() < 1e-12);
    assert_eq!(sa.position, [0.0, 0.0, 0.0]);
    assert_eq!(sb.position, [0.0, 5.0, 0.0], "instance 1 spawns 5 m east");
    assert_eq!(sa.imu.accel_body, [0.0, 0.0, -G], "at rest the accelerometer reads −g");
    assert_eq!(sa.quaternion, [1.0, 0.0, 0.0, 0.0]);
    // Instance 1 runs ahead by one frame: it is answered only when instance 0 has sent too.
    b.send([1000; 4]);
    assert!(b.silent_for(200));
    a.send([1000; 4]);
    let (sa, sb) = (a.recv(), b.recv());
    assert!((sa.timestamp - 0.002).abs() < 1e-12 && (sb.timestamp - sa.timestamp).abs() < 1e-15);
    a.frame += 1;
    b.frame += 1;
    for _ in 0..48 {
        a.send([1000; 4]);
        b.send([1000; 4]);
        a.recv();
        b.recv();
        a.frame += 1;
        b.frame += 1;
    }
    let stats = server.join().unwrap();
    assert_eq!(stats.frames, 50, "{stats:?}");
    assert_eq!(stats.joins, 2);
    assert_eq!(stats.waiting_repeats, 1);
}

#[test]
fn a_repeated_frame_is_answered_again_unchanged_and_a_backwards_frame_count_resets_the_vehicle() {
    let (addrs, server) = start(config(1), 3.0);
    let mut s = Sitl::new(addrs[0], 400);
    // Full-ish throttle for 1 s: the vehicle climbs.
    let mut last = s.step([1800; 4]);
    for _ in 0..400 {
        last = s.step([1800; 4]);
    }
    assert!(last.position[2] < -1.0 && last.velocity[2] < 0.0, "{last:?}");
    // The same frame count again (SITL's resend): the same bytes, the world does not move.
    s.frame -= 1;
    s.send([1800; 4]);
    let again = s.recv_raw().unwrap();
    assert_eq!(State::decode(&again).unwrap(), last);
    s.frame += 1;
    let next = s.step([1800; 4]);
    assert!((next.timestamp - last.timestamp - 0.0025).abs() < 1e-9);
    // SITL restarted: its frames count from 0 again → the vehicle is back at rest at its spawn,
    // its timestamps start again from one step.
    s.frame = 0;
    let reset = s.step([1000; 4]);
    assert_eq!(reset.position, [0.0, 0.0, 0.0]);
    assert_eq!(reset.velocity, [0.0, 0.0, 0.0]);
    assert!((reset.timestamp - 0.0025).abs() < 1e-12, "{}", reset.timestamp);
    // Malformed datagrams are counted and dropped; the next good frame is answered.
    s.sock.send_to(b"not a servo packet", s.to).unwrap();
    s.sock.send_to(&[0u8; 40], s.to).unwrap();
    let ok = s.step([1000; 4]);
    assert!((ok.timestamp - 0.005).abs() < 1e-12);
    // 404 world frames so far; the server stops after 3 s = 1200.
    for _ in 404..1200 {
        s.step([1000; 4]);
    }
    let stats = server.join().unwrap();
    assert_eq!((stats.malformed, stats.resets, stats.resends), (2, 1, 1), "{stats:?}");
}

/// A small cascaded controller: position PD (+ altitude I) → thrust vector → attitude (geometric
/// SO(3) PD) → torques → quad-X mixer → PWM, from the JSON state alone.
struct Hover {
    target: Vector3<f64>,
    integral: Vector3<f64>,
    motor: MotorModel,
    full_thrust: f64,
    mass: f64,
    inertia: Vector3<f64>,
    arm: f64,
}

impl Hover {
    fn new(target: Vector3<f64>) -> Self {
        let p = MulticopterParams::default();
        let motor = p.motor_model();
        Self {
            target,
            integral: Vector3::zeros(),
            full_thrust: motor.thrust(1.0, 0.0),
            motor,
            mass: p.mass,
            inertia: p.moments_of_inertia(),
            arm: p.diagonal_size / 2f64.sqrt(),
        }
    }

    fn pwm(&mut self, s: &State, dt: f64) -> [u16; 4] {
        let p = Vector3::from(s.position);
        let v = Vector3::from(s.velocity);
        let q = s.quaternion;
        let att = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        let w = Vector3::from(s.imu.gyro);
        let e = self.target - p;
        self.integral = (self.integral + e * dt).map(|x| x.clamp(-3.0, 3.0));
        let mut acc = 1.2 * e - 2.0 * v + 0.4 * self.integral;
        acc.z = 3.0 * e.z - 3.0 * v.z + 1.0 * self.integral.z;
        let xy = acc.xy().norm();
        if xy > 4.0 {
            acc.x *= 4.0 / xy;
            acc.y *= 4.0 / xy;
        }
        acc.z = acc.z.clamp(-4.0, 4.0);
        // Thrust force in NED: m (a − g); the body's −z axis must point along it.
        let f = self.mass * (acc - Vector3::new(0.0, 0.0, G));
        let b3 = -f.normalize();
        let b1c = Vector3::new(1.0, 0.0, 0.0);
        let b2 = b3.cross(&b1c).normalize();
        let b1 = b2.cross(&b3);
        let rd = Matrix3::from_columns(&[b1, b2, b3]);
        let r = att.to_rotation_matrix().into_inner();
        let er_m = 0.5 * (rd.transpose() * r - r.transpose() * rd);
        let er = Vector3::new(er_m[(2, 1)], er_m[(0, 2)], er_m[(1, 0)]);
        let alpha = -225.0 * er - 30.0 * w;
        let torque = alpha.component_mul(&self.inertia);
        // Collective along the current body axis.
        let collective = f.dot(&(r * Vector3::new(0.0, 0.0, -1.0))).max(0.0);
        let t0 = collective / 4.0;
        let dr = torque.x / (4.0 * self.arm);
        let dp = torque.y / (4.0 * self.arm);
        let dy = torque.z / (4.0 * 0.05 * 0.35 * 0.55);
        // Servo 1 FR CCW, 2 BL CCW, 3 FL CW, 4 BR CW.
        let t = [t0 - dr + dp + dy, t0 + dr - dp + dy, t0 + dr + dp - dy, t0 - dr - dp - dy];
        t.map(|ti| {
            let c = self.motor.command_for_fraction((ti / self.full_thrust).clamp(0.0, 1.0));
            self.motor.pwm_for_command(c).round().clamp(1000.0, 2000.0) as u16
        })
    }
}

/// Flies `n` instances with the in-test controller for `seconds`; returns each vehicle's last state
/// and its worst errors over the last `hold` seconds.
fn fly(cfg: JsonPhysicsConfig, seconds: f64, hold: f64, altitude: f64) -> Vec<(State, f64, f64)> {
    let n = cfg.vehicles;
    let spacing = cfg.spacing;
    let (addrs, server) = start(cfg, seconds);
    let rate = 400u16;
    let dt = 1.0 / rate as f64;
    let mut sitl: Vec<Sitl> = addrs.iter().map(|a| Sitl::new(*a, rate)).collect();
    let mut ctl: Vec<Hover> = (0..n)
        .map(|i| {
            let s = stencil_sim::sim::world::spawn(i, n, spacing);
            Hover::new(Vector3::new(s.x, s.y, -altitude))
        })
        .collect();
    let mut pwm = vec![[1000u16; 4]; n];
    let mut worst = vec![(0.0f64, 0.0f64); n];
    let mut last: Vec<Option<State>> = vec![None; n];
    let frames = (seconds / dt).round() as usize;
    for _ in 0..frames {
        for (s, p) in sitl.iter().zip(&pwm) {
            s.send(*p);
        }
        for i in 0..n {
            let st = sitl[i].recv();
            sitl[i].frame += 1;
            pwm[i] = ctl[i].pwm(&st, dt);
            if st.timestamp > seconds - hold {
                let e = ctl[i].target - Vector3::from(st.position);
                worst[i].0 = worst[i].0.max(e.xy().norm());
                worst[i].1 = worst[i].1.max(e.z.abs());
            }
            last[i] = Some(st);
        }
    }
    server.join().unwrap();
    last.into_iter().zip(worst).map(|(s, (h, v))| (s.unwrap(), h, v)).collect()
}

#[test]
fn a_controller_in_the_test_hovers_the_6dof_model_through_the_json_interface() {
    let mut cfg = config(1);
    cfg.wind = WindConfig::Uniform { velocity: [0.0, 3.0] };
    let r = fly(cfg, 12.0, 4.0, 5.0);
    let (s, horizontal, vertical) = &r[0];
    // Measured (deterministic: the lock-step makes the flight independent of timing): 0.066 m, 0.132 m.
    assert!(*horizontal < 0.3 && *vertical < 0.2, "worst errors: {horizontal} m, {vertical} m; {s:?}");
    // Holding station in a 3 m/s east wind: leaning into it (roll left, negative).
    assert!(s.attitude[0] < -0.02, "roll {}", s.attitude[0]);
    // The accelerometer sees about one g of thrust along body −z.
    let a = Vector3::from(s.imu.accel_body);
    assert!((a.norm() - G).abs() < 0.3 && a.z < -9.0, "{a}");
}

#[test]
fn two_vehicles_hover_in_one_turbulent_field_and_feel_different_winds() {
    let mut cfg = config(2);
    cfg.spacing = 40.0;
    cfg.wind = turbulent_wind(1.5, 200.0, 7);
    cfg.imu.gyro_noise = 0.002;
    cfg.imu.accel_noise = 0.05;
    let dir = tempfile::tempdir().unwrap();
    let truth = dir.path().join("truth.jsonl");
    cfg.truth.path = Some(truth.clone());
    cfg.truth.rate_hz = 10.0;
    let r = fly(cfg, 10.0, 4.0, 4.0);
    // Measured: worst 0.32 m horizontally, 0.38 m vertically over the last 4 s.
    for (s, horizontal, vertical) in &r {
        assert!(*horizontal < 1.0 && *vertical < 0.6, "worst errors: {horizontal} m, {vertical} m; {s:?}");
    }
    let lines: Vec<serde_json::Value> = BufReader::new(std::fs::File::open(&truth).unwrap())
        .lines()
        .map(|l| serde_json::from_str(&l.unwrap()).unwrap())
        .collect();
    assert_eq!(lines[0]["kind"], "start");
    assert_eq!(lines.iter().filter(|l| l["kind"] == "event" && l["event"] == "joined").count(), 2);
    let states: Vec<_> = lines.iter().filter(|l| l["kind"] == "state").collect();
    assert!(states.len() >= 99 && states.len() <= 101, "{}", states.len());
    let last = states.last().unwrap();
    let wind =
        |i: usize| [last["vehicles"][i]["wind"][0].as_f64().unwrap(), last["vehicles"][i]["wind"][1].as_f64().unwrap()];
    let (w0, w1) = (wind(0), wind(1));
    assert!(((w0[0] - w1[0]).powi(2) + (w0[1] - w1[1]).powi(2)).sqrt() > 0.1, "{w0:?} {w1:?}");
    assert!(last["vehicles"][0]["armed"].as_bool().unwrap());
    assert!(last["vehicles"][1]["thrust"].as_f64().unwrap() > 20.0);
}

#[test]
fn the_binary_serves_prints_its_endpoints_and_counters_and_refuses_bad_options() {
    let bin = env!("CARGO_BIN_EXE_stencil-sim");
    let out = std::process::Command::new(bin).args(["json-physics", "--vehicles", "0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("vehicles = 0") && !err.contains("Stack backtrace"), "{err}");

    let mut child = std::process::Command::new(bin)
        .args(["json-physics", "--vehicles", "1", "--port-base", "0", "--duration", "0.5", "--frame", "plus"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    let addr: SocketAddr = v["endpoints"][0]["addr"].as_str().unwrap().parse().unwrap();
    let mut s = Sitl::new(addr, 1200);
    for _ in 0..600 {
        s.step([1000; 4]);
    }
    line.clear();
    stdout.read_line(&mut line).unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(v["stats"]["frames"], 600);
    assert!(child.wait().unwrap().success());
}
