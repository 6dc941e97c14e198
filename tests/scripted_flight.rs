//! A scripted flight, as an operator's shell script would fly it (issue 12, item 5): the real
//! simulator and 8 daemons, then `stencil swarm arm && takeoff && start && land`, each run once
//! with no retries. Each command must wait until every drone is there (armed; hovering at
//! altitude; in formation; landed and disarmed), print every drone's outcome, and exit 0.
//! Loopback only; signed mesh.

mod rig;

use rig::Rig;

#[test]
fn arm_takeoff_start_land_each_once_without_retries() {
    let rig = Rig::start("scripted", true);
    for (cmd, goal) in [("arm", "armed"), ("takeoff", "hovering"), ("start", "formation"), ("land", "idle")] {
        let t0 = std::time::Instant::now();
        let (ok, out) = rig.cli(&["swarm", cmd, "--timeout", "90"]);
        assert!(ok, "`stencil swarm {cmd}` failed: {out}");
        let r: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or("")).expect("one JSON line");
        assert_eq!(r["goal"], goal);
        let drones = r["drones"].as_array().unwrap();
        assert_eq!(drones.len(), 8);
        assert!(drones.iter().all(|d| d["reached"] == true && d["phase"] == goal), "{r}");
        eprintln!("stencil swarm {cmd}: all 8 {goal} in {:.1} s", t0.elapsed().as_secs_f64());
    }
}
