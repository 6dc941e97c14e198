//! The venv's tools (made by `.ci/setup`): its python running tests/python/pymavlink_gcs.py, a
//! pymavlink ground station, and MAVProxy. Missing is a failure, not a skip: README's test
//! command runs `.ci/setup` first.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use super::wait::{until, POLL};

/// `.venv/bin/NAME`, which must exist.
pub fn venv_bin(name: &str) -> PathBuf {
    let bin = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin").join(name);
    assert!(
        bin.exists(),
        "{} is missing: run `.ci/setup` (README's test command does) to install pymavlink and MAVProxy",
        bin.display()
    );
    bin
}

/// Runs tests/python/pymavlink_gcs.py as a ground station on 127.0.0.1:`port` for vehicle
/// `sysid`, waiting up to `companion_wait_s` for the companion's HEARTBEAT; returns the JSON
/// line it printed last (with `error` when it gave up) and its stderr. Bounded: the script is
/// killed after 60 s.
pub fn gcs(port: u16, sysid: u8, companion_wait_s: f64) -> (serde_json::Value, String) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/pymavlink_gcs.py");
    let mut child = Command::new(venv_bin("python"))
        .arg(&script)
        .args([port.to_string(), sysid.to_string(), companion_wait_s.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let exited = until(Duration::from_secs(60), POLL, || child.try_wait().unwrap().is_some(), |&e| e);
    if !exited {
        let _ = child.kill();
        panic!("pymavlink_gcs.py exceeded 60 s");
    }
    let o = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let last = stdout.lines().last().unwrap_or_else(|| panic!("no output; stderr: {stderr}"));
    let v = serde_json::from_str(last).unwrap_or_else(|_| panic!("{stdout}"));
    (v, stderr)
}

/// What [`gcs`] printed says the ground station saw vehicle `sysid`'s companion floppy, got its
/// ACCEPTED COMMAND_ACK for "rigid" and then its HEARTBEAT reporting rigid.
pub fn assert_switched_rigid(v: &serde_json::Value, stderr: &str, sysid: u8) {
    assert!(v.get("error").is_none(), "pymavlink: {v}\nstderr: {stderr}");
    assert_eq!(v["companion_type"], 18, "MAV_TYPE_ONBOARD_CONTROLLER: {v}");
    assert_eq!((v["rigid_before"].as_u64(), v["rigid_after"].as_u64()), (Some(0), Some(1)), "{v}");
    assert_eq!(v["ack_result"], 0, "MAV_RESULT_ACCEPTED: {v}");
    assert_eq!(v["ack_from"], serde_json::json!([sysid, 191]), "{v}");
}
