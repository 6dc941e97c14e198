//! The demo's ground recording and the turbulence probe: `stencil view` (with `--view`) or
//! `stencil record` hears the mesh into `flight.jsonl` while the swarm flies; afterwards
//! `stencil analyze` turns it into S_F(r), compared with the simulator's Eulerian S_U of the
//! same flight (`probe/summary.json`, docs/view.md).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{bail, Context, Result};

use super::flight::Flown;
use super::processes::Children;

/// Starts the ground recorder (`stencil record`) or, with `view`, the live view on
/// 127.0.0.1:`view` that also records; prints the view's URL. The returned children end when
/// dropped.
pub fn start_ground(stencil: &Path, view: Option<u16>, out: &Path, _flight: &mut Children) -> Result<Children> {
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
        let stdout = child.stdout.take().context("stencil view's stdout")?;
        let mut line = String::new();
        BufReader::new(stdout).read_line(&mut line)?;
        if line.trim().is_empty() {
            let log = std::fs::read_to_string(out.join("ground.log")).unwrap_or_default();
            bail!("stencil view did not start: {}", log.trim());
        }
        println!("  {}", line.trim());
        println!("  open it in a browser to watch the swarm (live view, docs/view.md)");
    }
    Ok(ground)
}

/// Runs `stencil analyze` on the recorded flight with the simulator's truth over the settled
/// rigid window, into `probe/`; prints its lines. A failure is reported, not fatal.
pub fn analyze_flight(out: &Path, f: &Flown, settled_from: f64) {
    let Ok((stencil, _)) = super::processes::binaries() else { return };
    let mut cmd = Command::new(&stencil);
    cmd.arg("analyze")
        .arg(out.join("flight.jsonl"))
        .arg("--out")
        .arg(out.join("probe"))
        .args(["--gamma", &f.cfg.plant.gamma.to_string()])
        .arg("--truth")
        .arg(out.join("truth.jsonl"))
        .args(["--truth-window", &format!("{settled_from},{}", f.t_end)]);
    let o = super::processes::output(cmd);
    match o {
        Ok(o) if o.status.success() => {
            println!("\n---- the swarm as a turbulence probe (stencil analyze flight.jsonl; truth over [{settled_from:.1}, {:.1}] s)", f.t_end);
            print!("{}", String::from_utf8_lossy(&o.stdout));
        }
        Ok(o) => eprintln!("stencil analyze failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
        Err(e) => eprintln!("stencil analyze: {e}"),
    }
}
