//! `stencil-sim campaign` end to end on the emulated ArduPilot (the backend CI can fly): two
//! shards of one realisation each, a resumed shard that flies nothing, a refused output folder
//! of another campaign, and the merge — judged from the flights' ground truth, paired against
//! the autopilot's own position hold over Stencil's windows. Each command takes
//! /tmp/flight.lock (`flock`): the flights are real time, with 5 daemons each.

mod rig;

use std::path::{Path, PathBuf};
use std::process::Command;

fn campaign(sim: &Path, args: &[&str]) -> (bool, String) {
    let o = Command::new("flock")
        .arg("/tmp/flight.lock")
        .arg(sim)
        .args(["campaign", "--backend", "emulated-ardupilot", "--guid-options", "32", "--vehicles", "5"])
        .args(["--point", "5,1", "--realisations", "2", "--duration", "6"])
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("flock (util-linux) runs the campaign");
    let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    (o.status.success(), text)
}

fn summary(dir: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str::<serde_json::Value>(&s).unwrap()["result"].clone()
}

fn flight_json(dir: &Path) -> PathBuf {
    let job = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.is_dir())
        .expect("a job folder");
    job.join("hold").join("flight.json")
}

#[test]
fn a_sharded_resumed_and_merged_campaign_pairs_stencil_with_position_hold() {
    let (_, sim) = rig::bins();
    let root = std::env::temp_dir().join(format!("stencil-campaign-e2e-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (a, b, merged) = (root.join("a"), root.join("b"), root.join("merged"));
    let s = |p: &Path| p.to_str().unwrap().to_string();
    for (shard, dir) in [("0/2", &a), ("1/2", &b)] {
        let (ok, out) = campaign(&sim, &["--shard", shard, "--out", &s(dir)]);
        assert!(ok, "shard {shard}:\n{out}");
        let sm = summary(dir);
        assert_eq!(sm["groups"][0]["flown"], 1, "shard {shard}: one realisation judged\n{out}");
        assert_eq!(sm["missing"].as_array().unwrap().len(), 1);
    }
    // Resumed: the finished job is not flown again.
    let before = std::fs::metadata(flight_json(&a)).unwrap().modified().unwrap();
    let (ok, out) = campaign(&sim, &["--shard", "0/2", "--out", &s(&a)]);
    assert!(ok && out.contains("already flown") && !out.contains("of the campaign)"), "resume flew again:\n{out}");
    assert_eq!(std::fs::metadata(flight_json(&a)).unwrap().modified().unwrap(), before);
    // Another campaign's folder is refused before anything flies.
    let (ok, out) = campaign(&sim, &["--seed", "7", "--out", &s(&a)]);
    assert!(!ok && out.contains("another campaign"), "{out}");

    let o = Command::new(&sim).args(["campaign", "--out", &s(&merged), "--merge", &s(&a), &s(&b)]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let g = &summary(&merged)["groups"][0];
    assert_eq!((g["flown"].as_u64(), g["planned"].as_u64()), (Some(2), Some(2)), "{g:#}");
    for window in ["floppy", "settled"] {
        for ratio in ["x_ratio", "accel_ratio", "accel_sq_ratio"] {
            let c = &g[window][ratio];
            let (m, lo, hi) = (c["mean"].as_f64().unwrap(), c["lo"].as_f64().unwrap(), c["hi"].as_f64().unwrap());
            assert!(m > 0.0 && lo <= m && m <= hi && c["n"] == 2, "{window} {ratio}: {c}");
        }
        // Both laws pushed against the wind: effort on both sides of the ratio.
        assert!(g[window]["hold"]["accel_mean"]["mean"].as_f64().unwrap() > 0.0, "{g:#}");
    }
    let closest = g["closest_stencil_m"]["mean"].as_f64().unwrap();
    assert!(closest > 1.0 && closest < 20.0, "closest approach {closest} m");
    let table = std::fs::read_to_string(merged.join("summary.md")).unwrap();
    assert!(table.contains("| emulated-ardupilot-g32 | 5 | 1 | 2 |"), "{table}");
    assert!(merged.join("ratios_emulated-ardupilot-g32.svg").exists());
    let _ = std::fs::remove_dir_all(&root);
}
