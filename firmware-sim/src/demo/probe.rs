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

/// The widest 95 % interval of S_F's slope that still measures it: twice the verdict's ±0.1.
pub const MEASURING_WIDTH: f64 = 2.0 * stencil::probe::verdict::TOLERANCE;
/// The fewest bootstrap blocks whose interval is trusted: with fewer, the resampled series
/// repeats a handful of blocks and the interval comes out too narrow.
pub const MEASURING_BLOCKS: f64 = 10.0;

/// Prints whether the flight's own window measured S_F's slope: its interval (from
/// `probe/summary.json`) no wider than [`MEASURING_WIDTH`] over at least [`MEASURING_BLOCKS`].
pub fn window_note(out: &Path, window_s: f64) {
    let text = std::fs::read_to_string(out.join("probe").join("summary.json")).unwrap_or_default();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
    let b = &v["reading"]["s_f"];
    let (Some(lo), Some(hi), Some(blocks)) =
        (b["slope_ci"]["lo"].as_f64(), b["slope_ci"]["hi"].as_f64(), b["blocks"].as_f64())
    else {
        println!("  this flight's settled rigid window ({window_s:.0} s) gave no slope interval: too short to be a measurement");
        return;
    };
    let enough = hi - lo <= MEASURING_WIDTH && blocks >= MEASURING_BLOCKS;
    println!(
        "  this flight's settled rigid window: {window_s:.0} s, S_F slope 95 % [{lo:.3}, {hi:.3}], {:.3} wide over {blocks:.1} blocks: {}",
        hi - lo,
        if enough {
            "long enough to be a measurement".to_string()
        } else {
            format!("too short to be a measurement (a reading needs ≤ {MEASURING_WIDTH:.1} wide, the verdict's ±0.1 twice, over ≥ {MEASURING_BLOCKS:.0} blocks)")
        }
    );
}
