//! Dead drones, end to end (issue 11, item 2): the localhost demo with 8 vehicles kills two
//! adjacent daemons (SIGKILL) a third into the floppy phase, leaving their vehicles hovering in
//! the ring. The six survivors must re-slot into the ring of six, keep at least
//! `limits.min_separation` (2 m) from everyone including the dead drones, never tangle, and
//! land; `stencil swarm land` names the two silent drones. Judged from the demo's summary.json
//! (simulator ground truth).

use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

#[test]
fn survivors_reslot_keep_clear_of_the_dead_and_land() {
    let stencil = PathBuf::from(env!("CARGO_BIN_EXE_stencil"));
    let sim = stencil.with_file_name("stencil-sim");
    assert!(sim.exists(), "{} is missing: run `cargo test --workspace --release`", sim.display());
    let dir = std::env::temp_dir().join(format!("stencil-demo-dead-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let log = std::env::temp_dir().join(format!("stencil-demo-dead-{}.log", std::process::id()));
    let mut child = Command::new(&sim)
        .args(["demo", "--vehicles", "8", "--kill-daemons", "2", "--duration", "27", "--out"])
        .arg(&dir)
        .stdout(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(300);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("the demo did not finish in 300 s");
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json")).unwrap();
    let out = std::fs::read_to_string(&log).unwrap();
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
