//! The localhost demo with a *multicast* mesh (one shared port, one send per report, as between
//! hosts on a radio network), inside a network namespace this test creates (`unshare -rn`: a
//! user + network namespace, no root needed, no traffic leaves it), with `lo` given multicast
//! and a route for 224.0.0.0/4. Judged from the demo's summary.json (simulator ground truth).

mod rig;

use std::process::Command;
use std::time::Duration;

#[test]
fn eight_daemons_fly_over_a_multicast_mesh_in_a_private_network_namespace() {
    let (_, sim) = rig::bins();
    let dir = rig::demo::fresh_dir("mcast");
    let script = "set -e; ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"";
    // unshare (util-linux) runs the demo in its own network namespace.
    let mut cmd = Command::new("unshare");
    cmd.args(["-rn", "sh", "-c", script, "sh"]).arg(&sim);
    cmd.args(["demo", "--no-probe-flight", "--vehicles", "8", "--duration", "8", "--mesh", "multicast", "--out"])
        .arg(&dir);
    let rig::demo::Flown { status, summary: s, .. } = rig::demo::fly(cmd, &dir, Duration::from_secs(240));
    assert!(status.success(), "demo verdict FAIL: {s}");
    assert_eq!(s["tangles"], 0);
    assert!(s["mode_switch_s"].as_f64().is_some_and(|t| t <= 1.0), "{}", s["mode_switch_s"]);
    assert_eq!(s["landed"], true);
    assert_eq!(s["stale_neighbour_events"], 0, "every report arrived over the group");
    // Each daemon heard the others over the group (own frames come back and are not counted).
    let swarm = std::fs::read_to_string(dir.join("swarm.toml")).unwrap();
    assert!(swarm.contains("239.255.42.1") && swarm.contains("shared_port = true"), "{swarm}");
    let heard: Vec<u64> = (0..8)
        .map(|i| std::fs::read_to_string(dir.join(format!("stats-{i}.json"))).unwrap())
        .map(|t| serde_json::from_str::<serde_json::Value>(&t).unwrap()["mesh_in"].as_u64().unwrap())
        .collect();
    assert!(heard.iter().all(|&h| h > 1000), "mesh frames heard per daemon: {heard:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
