//! The localhost demo through a lossy, delaying mesh relay (`stencil-sim demo --mesh-loss 0.3
//! --mesh-delay 0.2`: each daemon → daemon copy lost with p = 0.3, the others delayed U[0, 200]
//! ms) against the same swarm in the same wind without the relay. Judged from each demo's
//! summary.json (simulator ground truth): no tangle, and the floppy and settled-rigid X at most
//! twice the loss-free flight's. A loss-free X below the sensing floor (0.008 m²: N_Ω = 4
//! squared position errors of σ = 0.02 m, ×5, as `tests/daemon_e2e.rs` and docs/physics.md) is
//! taken at the floor: below it, two flights that reach formation at different moments (and so
//! meet different wind) differ by sensing noise, not by the mesh (0.0049–0.0125 m² loss-free
//! between runs).

/// X that sensing alone can produce, m² (docs/physics.md, "The bound the end-to-end test uses").
const X_FLOOR: f64 = 0.008;

mod rig;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

fn demo(sim: &Path, dir: &Path, extra: &[&str]) -> serde_json::Value {
    let _ = std::fs::remove_dir_all(dir);
    let mut cmd = Command::new(sim);
    cmd.args(["demo", "--no-probe-flight", "--vehicles", "8", "--duration", "20", "--wind-seed", "7", "--out"])
        .arg(dir)
        .args(extra);
    let rig::demo::Flown { status, summary: s, .. } = rig::demo::fly(cmd, dir, Duration::from_secs(300));
    assert!(status.success(), "demo {extra:?}: verdict FAIL: {s}");
    assert_eq!(s["tangles"], 0, "demo {extra:?}");
    assert_eq!(s["landed"], true, "demo {extra:?}");
    s
}

fn x(s: &serde_json::Value, phase: &str) -> f64 {
    s["phases"][phase]["x_mean"].as_f64().unwrap_or_else(|| panic!("no {phase} X in {s}"))
}

#[test]
fn thirty_percent_loss_and_200_ms_delay_keep_the_ring_within_twice_the_loss_free_x() {
    let (_, sim) = rig::bins();
    let base = rig::demo::fresh_dir("faults");
    let t0 = Instant::now();
    let free = demo(&sim, &base.with_extension("free"), &[]);
    assert!(free["mesh_faults"]["relay"].is_null(), "no relay without loss or delay: {}", free["mesh_faults"]);
    let lossy =
        demo(&sim, &base.with_extension("lossy"), &["--mesh-loss", "0.3", "--mesh-delay", "0.2", "--mesh-seed", "11"]);

    let m = &lossy["mesh_faults"];
    assert_eq!(
        (m["loss"].as_f64(), m["delay_s"].as_f64(), m["seed"].as_u64()),
        (Some(0.3), Some(0.2), Some(11)),
        "{m}"
    );
    let r = &m["relay"];
    let (fwd, drop, recv) =
        (r["forwarded"].as_u64().unwrap(), r["dropped"].as_u64().unwrap(), r["received"].as_u64().unwrap());
    assert_eq!(r["foreign"], 0, "only the daemons send to the relay: {r}");
    // 8 daemons at 20 Hz for well over a minute: thousands of datagrams, 7 copies each.
    assert!(recv > 5_000, "{r}");
    let copies = fwd + drop + r["pending"].as_u64().unwrap();
    assert_eq!(copies, 7 * recv, "a copy to every other daemon: {r}");
    let lost = drop as f64 / (fwd + drop) as f64;
    assert!((lost - 0.3).abs() < 0.02, "dropped fraction {lost}: {r}");

    let ratios = [
        ("floppy", x(&lossy, "floppy") / x(&free, "floppy").max(X_FLOOR)),
        ("rigid_settled", x(&lossy, "rigid_settled") / x(&free, "rigid_settled").max(X_FLOOR)),
    ];
    eprintln!(
        "X at 30 % loss + U[0, 200] ms over loss-free: {ratios:?} (floppy {} vs {}, settled rigid {} vs {} m²); both flights {:.0} s",
        x(&lossy, "floppy"),
        x(&free, "floppy"),
        x(&lossy, "rigid_settled"),
        x(&free, "rigid_settled"),
        t0.elapsed().as_secs_f64()
    );
    eprintln!("mesh_faults: {m}");
    for (phase, q) in ratios {
        assert!(q <= 2.0, "{phase} X at 30 % loss is {q:.2}× the loss-free flight's");
    }
    for d in ["free", "lossy"] {
        let dir = base.with_extension(d);
        let _ = std::fs::remove_file(format!("{}.log", dir.display()));
        let _ = std::fs::remove_dir_all(dir);
    }
}
