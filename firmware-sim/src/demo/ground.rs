//! The demo as the operator flies it: the real `stencil` ground tools as child processes,
//! their JSON output read into the ground station's typed rows; and the ground's recording of
//! the mesh (`stencil record`, or `stencil view` with `--view`) while the swarm flies.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use stencil::ground::Row;

use super::error::{DemoError, Result};
use super::processes::{output, Children};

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
        std::fs::remove_file(path).map_err(|e| DemoError::at(format!("removing the old key {}", path.display()), e))?;
    }
    let mut cmd = Command::new(stencil);
    cmd.arg("keygen").arg("--out").arg(path);
    let o = output(cmd)?;
    if !o.status.success() {
        let why = format!("stencil keygen failed: {}", String::from_utf8_lossy(&o.stderr).trim());
        return Err(DemoError::Process(why));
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
        Err(DemoError::Process(format!("stencil swarm {cmd}: not every drone got there")))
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
    Err(DemoError::Process(format!("stencil swarm {cmd} failed: {}", String::from_utf8_lossy(&o.stderr).trim())))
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

/// Starts the ground recorder (`stencil record`) or, with `view`, the live view on
/// 127.0.0.1:`view` that also records; prints the view's URL. The returned children end when
/// dropped.
pub fn start_recorder(stencil: &Path, view: Option<u16>, out: &Path) -> Result<Children> {
    let mut ground = Children::default();
    let swarm = out.join("swarm.toml");
    let log = std::fs::File::create(out.join("ground.log"))?;
    let mut cmd = Command::new(stencil);
    match view {
        Some(port) => {
            cmd.args(["view", "--listen", &format!("127.0.0.1:{port}"), "--config"])
                .arg(&swarm)
                .arg("--wind")
                .arg(out.join("wind.json"))
                .arg("--record")
                .arg(out.join("flight.jsonl"))
                .stdout(Stdio::piped());
        }
        None => {
            cmd.args(["record", "--config"])
                .arg(&swarm)
                .arg("--out")
                .arg(out.join("flight.jsonl"))
                .stdout(Stdio::null());
        }
    }
    cmd.stderr(log).env("RUST_LOG", "info");
    let child = ground.spawn(cmd, if view.is_some() { "stencil view" } else { "stencil record" })?;
    if view.is_some() {
        let stdout = child.stdout.take().ok_or_else(|| DemoError::Process("stencil view's stdout".into()))?;
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line)?;
        if line.trim().is_empty() {
            let log = std::fs::read_to_string(out.join("ground.log")).unwrap_or_default();
            return Err(DemoError::Process(format!("stencil view did not start: {}", log.trim())));
        }
        println!("  {}", line.trim());
        println!("  open it in a browser to watch the swarm (live view, docs/view.md)");
    }
    Ok(ground)
}
