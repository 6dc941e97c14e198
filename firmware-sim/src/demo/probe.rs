//! The turbulence probe of a flight over sockets: the ground recorded the mesh into
//! `flight.jsonl` while the swarm flew ([`super::ground::start_recorder`]); afterwards
//! `stencil analyze` turns it into S_F(r), compared with the simulator's Eulerian S_U of the
//! same flight (`probe/summary.json`, docs/view.md).

use std::path::Path;
use std::process::Command;

use super::flown::Flown;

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
