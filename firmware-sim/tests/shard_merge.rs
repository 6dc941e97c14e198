//! `experiment … --shard I/N` and `stencil-sim merge`: for every batch experiment, three shards
//! merged give the unsharded run's summary (the `result` object) and figures, bit for bit; an
//! incomplete or mixed set of shards is refused with a clear error. Tiny sizes, real binary.

use std::path::{Path, PathBuf};
use std::process::Command;

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stencil-sim"))
}

fn run(cmd: &mut Command) -> std::process::Output {
    let out = cmd.env("RUST_LOG", "warn").output().expect("stencil-sim runs");
    assert!(out.status.success(), "{cmd:?} failed: {}", String::from_utf8_lossy(&out.stderr));
    out
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("stencil-shard-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).unwrap()
}

/// Runs `args` whole and as 3 shards, merges, and compares result and figures byte for byte.
fn check(name: &str, args: &[&str]) {
    check_command("experiment", name, args)
}

/// [`check`] for the batch subcommand `sub` (`experiment` or `regime`).
fn check_command(sub: &str, name: &str, args: &[&str]) {
    let dir = scratch(name);
    let whole = dir.join("whole");
    run(sim().arg(sub).args(args).arg("--out").arg(&whole));
    let shards = dir.join("shards");
    for i in 0..3 {
        run(sim().arg(sub).args(args).args(["--shard", &format!("{i}/3"), "--out"]).arg(&shards));
    }
    assert!(!shards.join("summary.json").exists(), "{name}: a shard writes no summary");
    let merged = dir.join("merged");
    run(sim().arg("merge").arg(&shards).arg("--out").arg(&merged));
    let (a, b) = (summary(&whole), summary(&merged));
    assert_eq!(a["experiment"], b["experiment"]);
    assert_eq!(b["shards"], 3, "{name}: the merge says how many shards it merged");
    // serde_json's float printing round-trips exactly: equal text is equal bits.
    let (ra, rb) = (a["result"].to_string(), b["result"].to_string());
    assert!(ra.len() > 50, "{name}: a result to compare ({ra})");
    assert!(ra == rb, "{name}: merged result differs from the whole run's");
    let figures: Vec<String> = a["figures"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap().rsplit('/').next().unwrap().into())
        .collect();
    assert!(!figures.is_empty(), "{name}: figures to compare");
    for f in figures.iter().filter(|f| f.ends_with(".svg")) {
        let (x, y) = (std::fs::read(whole.join(f)).unwrap(), std::fs::read(merged.join(f)).unwrap());
        assert!(x == y, "{name}: figure {f} differs");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

const TINY: &[&str] = &["--ensembles", "3", "--steps", "200", "--modes", "20", "--threads", "2"];

fn with(name: &str, extra: &[&str]) -> Vec<String> {
    [name].iter().chain(TINY).chain(extra).map(|s| s.to_string()).collect()
}

fn check_with(name: &str, extra: &[&str]) {
    let args = with(name, extra);
    check(name, &args.iter().map(String::as_str).collect::<Vec<_>>());
}

/// The regime map: 4 jobs (2 points × 2 realisations), each two in-process flights.
#[test]
fn regime_shards_merge_to_the_whole_run() {
    check_command(
        "regime",
        "regime",
        &[
            "--x",
            "length=2,10",
            "--y",
            "wind=1",
            "--no-lines",
            "--realisations",
            "2",
            "--duration",
            "6",
            "--threads",
            "2",
        ],
    );
}

#[test]
fn scaling_shards_merge_to_the_whole_run() {
    check_with("scaling", &["--quick"]);
}

#[test]
fn power_shards_merge_to_the_whole_run() {
    // 30 realisations: blocks of ≤ 25 between the reported counts (4, 8, 16, 30) → 4 jobs a case.
    check("power", &["power", "--quick", "--ensembles", "30", "--steps", "100", "--modes", "10", "--threads", "2"]);
}

#[test]
fn harmonic_shards_merge_to_the_whole_run() {
    check_with("harmonic", &["--quick"]);
}

#[test]
fn structure_shards_merge_to_the_whole_run() {
    check_with("structure", &["--quick"]);
}

#[test]
fn modes_shards_merge_to_the_whole_run() {
    check("modes", &["modes", "--quick", "--ensembles", "2", "--steps", "100", "--threads", "2", "--bootstrap", "20"]);
}

#[test]
fn snapshots_shards_merge_to_the_whole_run() {
    check("snapshots", &["snapshots", "--quick", "--steps", "100", "--modes", "20"]);
}

#[test]
fn incomplete_or_mixed_shards_are_refused() {
    let dir = scratch("refused");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let base = ["experiment", "scaling", "--quick", "--ensembles", "2", "--steps", "50", "--modes", "10"];
    for i in [0, 2] {
        run(sim().args(base).args(["--shard", &format!("{i}/3"), "--out"]).arg(&a));
    }
    run(sim().args(base).args(["--seed", "9", "--shard", "1/3", "--out"]).arg(&b));
    let merge = |inputs: &[&Path]| sim().arg("merge").args(inputs).arg("--out").arg(dir.join("m")).output().unwrap();
    let missing = merge(&[&a]);
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(missing.status.code(), Some(1), "{err}");
    assert!(err.contains("shards missing: [1]"), "{err}");
    assert!(!err.contains("stack backtrace"), "{err}");
    let mixed = merge(&[&a, &b]);
    let err = String::from_utf8_lossy(&mixed.stderr);
    assert!(!mixed.status.success() && err.contains("configuration differs"), "{err}");
    assert!(!dir.join("m").join("summary.json").exists(), "nothing written from a refused merge");
    let bad = sim().args(base).args(["--shard", "3/3"]).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("0 ≤ I < N"));
    let _ = std::fs::remove_dir_all(&dir);
}
