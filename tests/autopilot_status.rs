//! What `stencil status` and `stencil swarm arm` say of the autopilots (issue 12, item 5 and the
//! refusal text): the real simulator (emulated PX4 / ArduPilot with their battery telemetry),
//! 8 real daemons, the real ground tools, loopback only, signed mesh.
//! - PX4: every drone's row has its position, altitude, the autopilot's mode by PX4's name and
//!   its battery (voltage, remaining %); the table names every unit.
//! - ArduPilot refusing to arm (BATT_ARM_VOLT above the pack's voltage): `stencil swarm arm`
//!   exits non-zero and names each drone with ArduPilot's own text.

mod rig;

use rig::wait::{until, POLL};
use rig::{Rig, N};
use std::time::Duration;

fn rows(rig: &Rig) -> Vec<serde_json::Value> {
    let (_, out) = rig.cli(&["status", "--once", "--json"]);
    serde_json::from_str(out.trim()).unwrap_or_default()
}

/// Status rows once every drone reports its position, its autopilot's mode and battery (or the
/// deadline).
fn rows_with_autopilot(rig: &Rig, deadline: Duration) -> Vec<serde_json::Value> {
    until(
        deadline,
        POLL,
        || rows(rig),
        |r| {
            r.len() == N
                && r.iter().all(|r| {
                    r["autopilot_mode"].is_string() && r["battery_v"].is_number() && r["altitude_m"].is_number()
                })
        },
    )
}

#[test]
fn status_shows_each_drones_position_mode_and_battery() {
    let _one = rig::one_at_a_time();
    let rig = Rig::start("status-px4", true);
    let r = rows_with_autopilot(&rig, Duration::from_secs(20));
    assert_eq!(r.len(), N, "heard {} of {N}: {r:?}", r.len());
    for row in &r {
        // On the ground, disarmed: PX4 holds in AUTO.LOITER; a full 4S pack (16.8 V at rest).
        assert_eq!(row["autopilot"], "px4", "{row}");
        assert_eq!(row["autopilot_mode"], "AUTO.LOITER", "{row}");
        let v = row["battery_v"].as_f64().unwrap();
        assert!((16.5..=16.8).contains(&v), "battery {v} V: {row}");
        assert_eq!(row["battery_pct"], 100, "{row}");
        let alt = row["altitude_m"].as_f64().expect("altitude");
        assert!(alt.abs() < 0.5, "on the ground: {alt} m: {row}");
        assert_eq!(row["position"].as_array().map(Vec::len), Some(3), "{row}");
    }
    let (ok, table) = rig.cli(&["status", "--once"]);
    assert!(ok, "{table}");
    let header = table.lines().next().unwrap_or("");
    for col in ["north_m", "east_m", "alt_m", "fcu_mode", "batt_V", "batt_%", "|F|_m/s²", "chi_m²", "X_m²"] {
        assert!(header.contains(col), "{col} missing in {header}");
    }
    let loiter = table.lines().filter(|l| l.contains("AUTO.LOITER") && l.contains("16.")).count();
    assert_eq!(loiter, N, "every drone's line has its mode and battery:\n{table}");
    // Flying draws the battery down: armed and airborne, the mode and current change.
    let (ok, out) = rig.cli(&["swarm", "arm", "--timeout", "30"]);
    assert!(ok, "arm: {out}");
    let (ok, out) = rig.cli(&["swarm", "takeoff", "--timeout", "60"]);
    assert!(ok, "takeoff: {out}");
    let flying = until(
        Duration::from_secs(15),
        POLL,
        || rows(&rig),
        |r| {
            r.len() == N
                && r.iter().all(|row| {
                    row["altitude_m"].as_f64().is_some_and(|a| a > 4.0)
                        && row["battery_a"].as_f64().is_some_and(|a| a > 5.0)
                        && row["battery_v"].as_f64().is_some_and(|v| v < 16.2)
                })
        },
    );
    for row in &flying {
        assert!(row["altitude_m"].as_f64().is_some_and(|a| a > 4.0), "at altitude: {row}");
        assert!(row["battery_a"].as_f64().is_some_and(|a| a > 5.0), "hover current: {row}");
        assert!(row["battery_v"].as_f64().is_some_and(|v| v < 16.2), "the pack sags under load: {row}");
    }
    eprintln!("hovering: {}", serde_json::to_string(&flying[0]).unwrap());
    let (ok, out) = rig.cli(&["swarm", "land", "--timeout", "60"]);
    assert!(ok, "land: {out}");
}

#[test]
fn arm_names_each_drone_with_the_autopilots_refusal() {
    let _one = rig::one_at_a_time();
    let ardupilot =
        "[autopilot]\nflavour = \"ardupilot\"\nreadiness_delay = 1.0\n[autopilot.params]\nBATT_ARM_VOLT = 17.0\n";
    let rig = Rig::start_with("status-refusal", true, ardupilot, false);
    let r = rows_with_autopilot(&rig, Duration::from_secs(20));
    assert!(r.iter().all(|row| row["autopilot"] == "ardupilot"), "{r:?}");
    let o = std::process::Command::new(&rig.stencil)
        .args(["swarm", "arm", "--timeout", "8", "--config"])
        .arg(&rig.swarm)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "arm must fail: {stdout}");
    let res: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap_or("")).expect("one JSON line");
    let drones = res["drones"].as_array().unwrap();
    assert_eq!(drones.len(), N);
    for d in drones {
        assert_eq!(d["reached"], false, "{d}");
        assert_eq!(d["refusal"], "Arm: Battery 1 below minimum arming voltage", "{d}");
    }
    assert!(stderr.contains("the autopilot said \"Arm: Battery 1 below minimum arming voltage\""), "{stderr}");
    // The status table says it too, and the mode the daemons asked for (GUIDED) by name. One
    // `status --once` listens a second and the daemons report refusals at 1 Hz: look again
    // until the table has them (bounded).
    let said = |t: &String| t.contains("autopilot refusals:") && t.contains("GUIDED");
    let table = until(Duration::from_secs(10), POLL, || rig.cli(&["status", "--once"]).1, said);
    assert!(table.contains("autopilot refusals:") && table.contains("GUIDED"), "{table}");
    eprintln!("{}", stderr.trim());
}
