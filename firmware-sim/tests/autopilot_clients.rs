//! Real clients from PyPI (installed into .venv by .ci/setup) against the `stencil-sim run`
//! binary on loopback. The flights are judged from the simulator's ground truth.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The venv's python. Missing is a failure, not a skip: README's test command runs
/// `.ci/setup` first, which makes it.
fn venv_python() -> PathBuf {
    let py = root().join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run `.ci/setup` (README's test command does) to install the real clients",
        py.display()
    );
    py
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

struct Killer(Child);
impl Drop for Killer {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn sim(args: &[String]) -> Killer {
    let child = Command::new(env!("CARGO_BIN_EXE_stencil-sim"))
        .arg("run")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start stencil-sim");
    Killer(child)
}

/// One vehicle whose onboard link streams to the client on `port`, no GCS link, for `secs`,
/// its ground truth in `truth`, and `extra` flags.
fn one_vehicle(port: u16, secs: u32, truth: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = ["--vehicles=1", "--bind=127.0.0.1", "--listen-port=0", "--remote=127.0.0.1"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    a.push(format!("--remote-port={port}"));
    a.extend(["--no-gcs", "--readiness-delay=1"].iter().map(|s| s.to_string()));
    a.push(format!("--duration={secs}"));
    a.push(format!("--truth={}", truth.display()));
    a.extend(extra.iter().map(|s| s.to_string()));
    a
}

/// Runs a python script with a deadline; returns its last stdout line as JSON.
fn python(py: &Path, args: &[String], deadline: Duration) -> serde_json::Value {
    let mut child = Command::new(py).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let end = Instant::now() + deadline;
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if Instant::now() > end {
            let _ = child.kill();
            panic!("python {args:?} exceeded {deadline:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let (mut o, mut e) = (String::new(), String::new());
    child.stdout.take().unwrap().read_to_string(&mut o).unwrap();
    child.stderr.take().unwrap().read_to_string(&mut e).unwrap();
    let last = o.lines().last().unwrap_or_else(|| panic!("no output; stderr: {e}"));
    let v: serde_json::Value = serde_json::from_str(last).unwrap_or_else(|_| panic!("{o}\n{e}"));
    assert!(v.get("error").is_none(), "client failed: {v}\nstderr: {e}");
    v
}

fn truth(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

/// v(t), x(t) of dv/dt = −γv + a(1 − e^{−t/τ}) from rest (the commanded step through the lag).
fn expected(gamma: f64, tau: f64, a: f64, t: f64) -> (f64, f64) {
    let (mut v, mut x, dt) = (0.0, 0.0, 1e-4);
    for k in 0..(t / dt) as usize {
        let ad = a * (1.0 - (-(k as f64 * dt) / tau).exp());
        v += (-gamma * v + ad) * dt;
        x += v * dt;
    }
    (v, x)
}

#[test]
fn pymavlink_arm_takeoff_offboard_acceleration_and_loss_fallback() {
    let py = venv_python();
    let port = free_udp_port();
    let truth_path = std::env::temp_dir().join(format!("stencil-pymavlink-{}.jsonl", std::process::id()));
    let _sim = sim(&one_vehicle(port, 120, &truth_path, &["--truth-rate=50"]));
    let script = root().join("firmware-sim/tests/python/pymavlink_flight.py");
    let (acc, secs) = (1.0, 4.0);
    let out = python(
        &py,
        &[script.display().to_string(), port.to_string(), acc.to_string(), secs.to_string()],
        Duration::from_secs(90),
    );
    assert_eq!(out["autopilot"], 12, "MAV_AUTOPILOT_PX4");
    assert_eq!(out["type"], 2, "MAV_TYPE_QUADROTOR");
    assert_eq!(out["sysid"], 1);
    for k in ["arm", "takeoff", "offboard"] {
        assert_eq!(out[k], 0, "{k} accepted");
    }
    assert_eq!(out["armed"], true);
    assert_eq!(out["fallback"], "AUTO.RTL", "offboard loss without RC: Return, as PX4 master");

    let lines = truth(&truth_path);
    let cfg = &lines[0]["config"]["plant"];
    let (gamma, tau) = (cfg["gamma"].as_f64().unwrap(), cfg["tau"].as_f64().unwrap());
    // The OFFBOARD stretch: first state with the commanded acceleration until the last setpoint.
    let t_last = out["t_last_setpoint"].as_f64().unwrap();
    let enter = lines
        .iter()
        .find(|l| l["event"] == "mode" && l["to"] == "OFFBOARD")
        .and_then(|l| l["t"].as_f64())
        .expect("OFFBOARD event");
    let states: Vec<&serde_json::Value> = lines
        .iter()
        .filter(|l| l["kind"] == "state")
        .filter(|l| (enter..=t_last).contains(&l["t"].as_f64().unwrap()))
        .collect();
    let (first, last) = (states[0]["vehicles"][0].clone(), states[states.len() - 1]["vehicles"][0].clone());
    let dur = states[states.len() - 1]["t"].as_f64().unwrap() - states[0]["t"].as_f64().unwrap();
    let f = |v: &serde_json::Value, k: &str, i: usize| v[k][i].as_f64().unwrap();
    let (v_exp, x_exp) = expected(gamma, tau, acc, dur);
    let dx = f(&last, "pos", 0) - f(&first, "pos", 0);
    let dy = f(&last, "pos", 1) - f(&first, "pos", 1);
    eprintln!(
        "offboard {dur:.2} s: dx {dx:.3} m (expected {x_exp:.3}), v {:.3} (expected {v_exp:.3})",
        f(&last, "vel", 0)
    );
    assert!(f(&first, "vel", 0).abs() < 0.1, "started from rest");
    assert!((dx - x_exp).abs() < 0.15 * x_exp, "north displacement {dx} vs {x_exp}");
    assert!((f(&last, "vel", 0) - v_exp).abs() < 0.1 * v_exp, "speed against drag");
    assert!(dy.abs() < 0.05, "no east motion: {dy}");
    assert!((f(&last, "acc", 0) - acc).abs() < 0.05, "delivered acceleration");
    assert!((f(&last, "pos", 2) + 2.5).abs() < 0.2, "altitude held");
    // Offboard loss on time (COM_OF_LOSS_T = 1 s).
    let loss = lines
        .iter()
        .find(|l| l["event"] == "mode" && l["reason"] == "offboard_loss")
        .and_then(|l| l["t"].as_f64())
        .expect("offboard_loss");
    assert!((0.9..1.3).contains(&(loss - t_last)), "fallback {} s after the last setpoint", loss - t_last);
    let _ = std::fs::remove_file(truth_path);
}

#[test]
fn mavsdk_connect_telemetry_arm_takeoff_offboard_acceleration_land() {
    let py = venv_python();
    let (port, grpc) = (free_udp_port(), free_tcp_port());
    let truth_path = std::env::temp_dir().join(format!("stencil-mavsdk-{}.jsonl", std::process::id()));
    let _sim = sim(&one_vehicle(port, 150, &truth_path, &[]));
    let script = root().join("firmware-sim/tests/python/mavsdk_flight.py");
    let out =
        python(&py, &[script.display().to_string(), port.to_string(), grpc.to_string()], Duration::from_secs(100));
    eprintln!("mavsdk: {out}");
    for k in ["connected", "health_ok", "armed", "offboard", "landed"] {
        assert_eq!(out[k], true, "{k}: {out}");
    }
    assert!((out["lat"].as_f64().unwrap() - 47.397742).abs() < 1e-3);
    assert!(out["took_off"].as_f64().unwrap() > 2.7);
    // Ground truth: moved east under +1 m/s² east, and OFFBOARD was entered and left.
    let lines = truth(&truth_path);
    let east: Vec<f64> = lines
        .iter()
        .filter(|l| l["kind"] == "state" && l["vehicles"][0]["mode"] == "OFFBOARD")
        .map(|l| l["vehicles"][0]["pos"][1].as_f64().unwrap())
        .collect();
    assert!(east.len() > 50, "OFFBOARD samples: {}", east.len());
    eprintln!("mavsdk: east displacement in OFFBOARD (ground truth) {:.2} m", east.last().unwrap() - east[0]);
    assert!(east.last().unwrap() - east[0] > 2.0, "east displacement {}", east.last().unwrap() - east[0]);
    let last = lines.iter().rev().find(|l| l["kind"] == "state").unwrap();
    assert_eq!(last["vehicles"][0]["landed"], true, "landed at the end");
    let _ = std::fs::remove_file(truth_path);
}
