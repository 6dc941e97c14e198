//! The demo as the operator flies it: the real `stencil` ground tools as child processes,
//! their JSON output read into the ground station's typed rows.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use stencil::ground::Row;

/// One `stencil status --once --json` (empty if it failed or printed nothing usable).
pub fn status(stencil: &Path, swarm: &Path) -> Vec<Row> {
    let out = Command::new(stencil).args(["status", "--once", "--json", "--config"]).arg(swarm).output();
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
    let o = Command::new(stencil).arg("keygen").arg("--out").arg(path).output()?;
    if !o.status.success() {
        bail!("stencil keygen failed: {}", String::from_utf8_lossy(&o.stderr).trim());
    }
    Ok(())
}

/// Runs `stencil swarm CMD` until every daemon accepts (the autopilots may not be ready yet).
pub fn swarm_cmd(stencil: &Path, swarm: &Path, cmd: &str, timeout: Duration) -> Result<()> {
    swarm_cmd_without(stencil, swarm, cmd, timeout, &[])
}

/// As [`swarm_cmd`], but the daemons of `gone` (system ids, killed on purpose) are expected
/// to be named silent, and every other daemon to accept.
pub fn swarm_cmd_without(stencil: &Path, swarm: &Path, cmd: &str, timeout: Duration, gone: &[u8]) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let o = Command::new(stencil).args(["swarm", cmd, "--timeout", "2", "--config"]).arg(swarm).output()?;
        let line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
        let silent: Vec<u8> = serde_json::from_value(line["silent"].clone()).unwrap_or_default();
        let refused = line["refused"].as_array().map_or(1, Vec::len);
        let only_gone = !gone.is_empty() && refused == 0 && silent == gone;
        if o.status.success() || only_gone {
            println!("  stencil swarm {cmd}: {}", String::from_utf8_lossy(&o.stdout).trim());
            return Ok(());
        }
        if t0.elapsed() > timeout {
            bail!("stencil swarm {cmd} failed: {}", String::from_utf8_lossy(&o.stderr).trim());
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// Waits until `n` daemons report `phase`.
pub fn wait_phase(stencil: &Path, swarm: &Path, phase: &str, n: usize, timeout: Duration) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let rows = status(stencil, swarm);
        let k = count_phase(&rows, phase);
        println!(
            "  [{:5.1} s] {k}/{n} {phase}   X (daemons' view) = {:.4} m²",
            t0.elapsed().as_secs_f64(),
            mean_x(&rows)
        );
        if k == n {
            return Ok(());
        }
        if t0.elapsed() > timeout {
            bail!("only {k} of {n} daemons reached {phase} in {timeout:?}");
        }
    }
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
