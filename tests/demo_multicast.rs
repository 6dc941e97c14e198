//! The localhost demo with a *multicast* mesh (one shared port, one send per report, as between
//! hosts on a radio network), inside a network namespace this test creates (`unshare -rn`: a
//! user + network namespace, no root needed, no traffic leaves it), with `lo` given multicast
//! and a route for 224.0.0.0/4. Judged from the demo's summary.json (simulator ground truth).

use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;

#[test]
fn eight_daemons_fly_over_a_multicast_mesh_in_a_private_network_namespace() {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(sim.exists(), "{} is missing: run `cargo test --workspace --release`", sim.display());
    let dir = std::env::temp_dir().join(format!("stencil-demo-mcast-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let script = "set -e; ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo; exec \"$@\"";
    let mut child = Command::new("unshare")
        .args(["-rn", "sh", "-c", script, "sh"])
        .arg(&sim)
        .args(["demo", "--vehicles", "8", "--duration", "8", "--mesh", "multicast", "--out"])
        .arg(&dir)
        .stdout(std::fs::File::create(std::env::temp_dir().join("stencil-demo-mcast.log")).unwrap())
        .stderr(std::process::Stdio::inherit())
        .spawn()
        .expect("unshare (util-linux) runs the demo in its own network namespace");
    // Bounded: the demo itself has deadlines on every wait; this is the outer one.
    let deadline = std::time::Instant::now() + Duration::from_secs(240);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("the multicast demo did not finish in 240 s");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("the demo wrote summary.json");
    let s: serde_json::Value = serde_json::from_str(&text).unwrap();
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
