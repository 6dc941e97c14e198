//! In-process flights repeat exactly (issue 14, item 1): the demo's 16-drone flight in one
//! process on the simulator's clock, flown twice with the same seeds, writes the same
//! summary.json and the same ground truth (every line after the start line, which names the
//! output folder), byte for byte (different swarm keys: the key
//! signs frames, it decides nothing).

use std::path::{Path, PathBuf};
use std::process::Command;

fn fly(dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let _ = std::fs::remove_dir_all(dir);
    let o = Command::new(env!("CARGO_BIN_EXE_stencil-sim"))
        .args(["demo", "--in-process", "--vehicles", "16", "--duration", "12", "--wind-seed", "7", "--out"])
        .arg(dir)
        .output()
        .expect("stencil-sim runs");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "in-process demo failed:\n{text}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(text.contains("VERDICT: PASS"), "{text}");
    let truth = std::fs::read_to_string(dir.join("truth.jsonl")).unwrap();
    // The start line names the configuration, with the output path in it; the rest is the flight.
    let flight = truth.split_once('\n').expect("a start line").1.as_bytes().to_vec();
    (std::fs::read(dir.join("summary.json")).unwrap(), flight)
}

#[test]
fn an_in_process_flight_repeats_bit_for_bit() {
    let base: PathBuf = std::env::temp_dir().join(format!("stencil-inproc-det-{}", std::process::id()));
    let (a, b) = (base.with_extension("a"), base.with_extension("b"));
    let (sa, ta) = fly(&a);
    let (sb, tb) = fly(&b);
    let summary: serde_json::Value = serde_json::from_slice(&sa).unwrap();
    assert_eq!(summary["vehicles"], 16);
    assert!(summary["phases"]["floppy"]["samples"].as_u64().unwrap() >= 100, "{summary}");
    assert!(ta.len() > 1_000_000, "the ground truth of a 16-drone flight at 10 Hz");
    assert!(sa == sb, "summary.json differs between two flights of one seed");
    assert!(ta == tb, "truth.jsonl differs between two flights of one seed");
    let _ = std::fs::remove_dir_all(a);
    let _ = std::fs::remove_dir_all(b);
}
