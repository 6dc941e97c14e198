//! The in-process flight flies as the real one does (issue 14, item 1): the 16-drone demo
//! over sockets in real time (16 `stencil daemon` processes, `stencil-sim run`, the ground
//! tools) and `stencil-sim demo --in-process` (the same daemon core and autopilot emulation in
//! one process on the simulator's clock) in the same wind seed give the same pattern error X
//! (floppy, settled rigid) and thrust effort (mean |a|, |a|², every phase) to within measured
//! tolerances. Both flights
//! take /tmp/flight.lock (`flock`), so no other flight or benchmark shares their cores.
//!
//! The tolerances are from measured spreads (docs/firmware-sim.md, "In-process against real
//! time"): X of the steady phases within 2× the measured real-time spread, effort within 10 %
//! (mean |a|) and 20 % (|a|²).

mod rig;

use std::path::Path;
use std::process::Command;

/// Seconds flown in each model, and the wind seed.
const DURATION: &str = "20";
const SEED: &str = "2026";
/// Largest relative difference allowed, |a − b| / mean(a, b) (docs/firmware-sim.md, measured:
/// two real-time flights differ by 15 % in floppy X; the in-process flight by 16 % and 13 % in
/// floppy and settled rigid X, ≤ 6 % in mean |a|, ≤ 14 % in |a|²).
const TOL_X: f64 = 0.3;
const TOL_EFFORT: f64 = 0.1;

fn demo(sim: &Path, dir: &Path, extra: &[&str]) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(dir);
    let log = dir.with_extension("log");
    let status = Command::new("flock")
        .arg("/tmp/flight.lock")
        .arg(sim)
        .args(["demo", "--no-probe-flight", "--vehicles", "16", "--duration", DURATION, "--wind-seed", SEED, "--out"])
        .arg(dir)
        .args(extra)
        .stdout(std::fs::File::create(&log).unwrap())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("flock (util-linux) runs the demo");
    let out = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(status.success(), "demo {extra:?} failed:\n{out}");
    let s = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&s).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / (0.5 * (a + b)).max(1e-12)
}

#[test]
fn in_process_flight_gives_the_real_time_x_and_effort() {
    let (_, sim) = rig::bins();
    let base = std::env::temp_dir().join(format!("stencil-inproc-eq-{}", std::process::id()));
    let real = demo(&sim, &base.with_extension("real"), &[]);
    let inproc = demo(&sim, &base.with_extension("inproc"), &["--in-process"]);
    for s in [&real, &inproc] {
        assert_eq!(s["tangles"], 0, "{s}");
        assert_eq!(s["landed"], true, "{s}");
    }
    let mut report = Vec::new();
    // X over the whole rigid phase is the switch transient's, set by the wind at the switch
    // instant (one sample of the realisation): only its effort is compared.
    for phase in ["floppy", "rigid", "rigid_settled"] {
        let (r, i) = (&real["phases"][phase], &inproc["phases"][phase]);
        let x = (phase != "rigid").then_some(("x_mean", TOL_X));
        for (k, tol) in x.into_iter().chain([("accel_mean", TOL_EFFORT), ("accel_sq_mean", 2.0 * TOL_EFFORT)]) {
            let (a, b) = (r[k].as_f64().unwrap(), i[k].as_f64().unwrap());
            report.push(format!("{phase}.{k}: real {a:.5} in-process {b:.5} ({:.1} %)", 100.0 * rel(a, b)));
            assert!(rel(a, b) <= tol, "{phase} {k}: real time {a}, in-process {b} (tolerance {tol})\n{report:#?}");
        }
    }
    eprintln!("{}", report.join("\n"));
    for d in ["real", "inproc"] {
        let dir = base.with_extension(d);
        let _ = std::fs::remove_file(dir.with_extension("log"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
