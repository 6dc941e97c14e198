//! The demo as the operator flies it: the real `stencil` ground tools as child processes,
//! their JSON output read into the ground station's typed rows.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use stencil::ground::Row;

use super::processes::output;

/// One `stencil status --once --json` (empty if it failed or printed nothing usable).
pub fn status(stencil: &Path, swarm: &Path) -> Vec<Row> {
    let mut cmd = Command::new(stencil);
    cmd.args(["status", "--once", "--json", "--config"]).arg(swarm);
    let out = output(cmd);
    out.ok().and_then(|o| serde_json::from_slice::<Vec<Row>>(&o.stdout).ok()).unwrap_or_default()
}

pub fn count_phase(rows: &[Row], phase: &str) -> usize {
    rows.iter().filter(|r| r.phase.as_deref() == Some(phase)).count()
}

/// Mean X over the daemons that report one.
pub fn mean_x(rows: &[Row]) -> f64 {
    let xs: Vec<f64> = rows.iter().filter_map(|r| r.x.map(f64::from)).collect();
    xs.iter().sum::<f64>() / xs.len().max(1) as f64
}

/// A fresh swarm key from `stencil keygen` (the operator's tool), replacing an old demo's.
pub fn new_key(stencil: &Path, path: &Path) -> Result<()> {
    if path.exists() {
        std::fs::remove_file(path).map_err(|e| anyhow::anyhow!("removing the old key {}: {e}", path.display()))?;
    }
    let mut cmd = Command::new(stencil);
    cmd.arg("keygen").arg("--out").arg(path);
    let o = output(cmd)?;
    if !o.status.success() {
        bail!("stencil keygen failed: {}", String::from_utf8_lossy(&o.stderr).trim());
    }
    Ok(())
}

/// Runs `stencil swarm CMD` once, as a script would: it waits until every drone is there
/// (armed; hovering at altitude; in formation; landed and disarmed) and fails naming the drones
/// that are not. No retries.
pub fn swarm_cmd(stencil: &Path, swarm: &Path, cmd: &str, timeout: Duration) -> Result<()> {
    if swarm_cmd_without(stencil, swarm, cmd, timeout, &[])? {
        Ok(())
    } else {
        bail!("stencil swarm {cmd}: not every drone got there")
    }
}

/// As [`swarm_cmd`], but the daemons of `gone` (system ids, killed on purpose) are expected to
/// be silent: true when every other drone reached the command's goal. An error when the tool
/// failed otherwise (a drone that is not gone refused, or did not get there).
pub fn swarm_cmd_without(stencil: &Path, swarm: &Path, cmd: &str, timeout: Duration, gone: &[u8]) -> Result<bool> {
    let t0 = Instant::now();
    let mut tool = Command::new(stencil);
    tool.args(["swarm", cmd, "--timeout", &format!("{}", timeout.as_secs_f64()), "--config"]).arg(swarm);
    let o = output(tool)?;
    let out = String::from_utf8_lossy(&o.stdout);
    let r: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or("")).unwrap_or_default();
    let missed: Vec<u8> = r["drones"]
        .as_array()
        .map(|d| {
            d.iter().filter(|d| d["reached"] != true).filter_map(|d| d["sysid"].as_u64()).map(|s| s as u8).collect()
        })
        .unwrap_or_default();
    println!("  stencil swarm {cmd}: {} in {:.1} s", r["goal"].as_str().unwrap_or("?"), t0.elapsed().as_secs_f64());
    if o.status.success() {
        return Ok(true);
    }
    let only_gone = !gone.is_empty() && !missed.is_empty() && missed.iter().all(|s| gone.contains(s));
    if only_gone {
        println!("    (the killed daemons {missed:?} did not answer, as expected)");
        return Ok(true);
    }
    bail!("stencil swarm {cmd} failed: {}", String::from_utf8_lossy(&o.stderr).trim())
}

/// Flies for `secs`, printing progress from the mesh every few seconds; `each` runs after
/// every print with the seconds flown (the demo's scheduled faults).
pub fn fly(stencil: &Path, swarm: &Path, secs: f64, n: usize, mut each: impl FnMut(f64)) {
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < secs {
        let rows = status(stencil, swarm);
        let hold = rows.iter().filter(|r| r.holding).count();
        println!(
            "  [{:5.1} s] {}/{n} in formation, {hold} holding, X (daemons' view) = {:.4} m²",
            t0.elapsed().as_secs_f64(),
            count_phase(&rows, "formation"),
            mean_x(&rows)
        );
        each(t0.elapsed().as_secs_f64());
        std::thread::sleep(Duration::from_secs(2));
    }
}
