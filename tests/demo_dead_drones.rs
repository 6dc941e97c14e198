//! Dead drones, end to end (issue 11, item 2): the localhost demo with 8 vehicles kills two
//! adjacent daemons (SIGKILL) a third into the floppy phase, leaving their vehicles hovering in
//! the ring. The six survivors must re-slot into the ring of six, keep at least
//! `limits.min_separation` (2 m) from everyone including the dead drones, never tangle, and
//! land; `stencil swarm land` names the two silent drones. Judged from the demo's summary.json
//! (simulator ground truth).

mod rig;

use std::process::Command;
use std::time::Duration;

#[test]
fn survivors_reslot_keep_clear_of_the_dead_and_land() {
    let (_, sim) = rig::bins();
    let dir = rig::demo::fresh_dir("dead");
    let mut cmd = Command::new(&sim);
    cmd.args(["demo", "--no-probe-flight", "--vehicles", "8", "--kill-daemons", "2", "--duration", "27", "--out"])
        .arg(&dir);
    let rig::demo::Flown { status, summary: s, out } = rig::demo::fly(cmd, &dir, Duration::from_secs(300));
    assert!(status.success(), "demo verdict FAIL: {s}\n{out}");
    assert_eq!(s["killed_slots"], serde_json::json!([1, 2]));
    let reslot = s["reslot_s"].as_f64().unwrap_or_else(|| panic!("never re-slotted: {s}"));
    assert!(reslot < 15.0, "re-slotted only after {reslot} s");
    assert!(s["reslots"].as_u64().is_some_and(|r| r >= 6), "every survivor re-slotted: {}", s["reslots"]);
    let closest = s["min_separation_m"].as_f64().unwrap();
    assert!(closest >= 2.0, "two vehicles came within {closest} m");
    assert_eq!(s["tangles"], 0);
    assert_eq!(s["landed"], true);
    // The waiting `stencil swarm land` names the drones that did not land: exactly the dead.
    assert!(
        out.contains("the killed daemons [2, 3] did not answer"),
        "`stencil swarm land` named the dead drones:\n{out}"
    );
    eprintln!("re-slotted in {reslot:.1} s, closest approach {closest:.2} m");
    let _ = std::fs::remove_dir_all(&dir);
}
