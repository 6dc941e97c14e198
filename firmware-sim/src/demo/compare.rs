//! `--compare`: the same swarm in the same wind with per-drone position hold, judged over the
//! Stencil flight's own time windows (`comparison.json`, docs/results.md).

use std::path::Path;

use stencil::formation::Model;

use super::error::Result;
use super::flown::Flown;
use super::fly::fly;
use super::judge::{self, PhaseStats};
use super::options::{Law, Options};
use super::report::print_phases;
use super::verdict::Verdict;

/// Flies the baseline (position hold) in the same wind, judges it over the Stencil flight's own
/// time windows, writes `comparison.json`. True when the baseline flew without tangles.
pub fn compare(a: &Options, out: &Path, f: &Flown, v: &Verdict) -> Result<bool> {
    let (swarm, slot_pts) = (&v.swarm, &v.slot_pts[..]);
    let stencil_phases = [&v.floppy, &v.rigid, &v.settled];
    println!("\n---- the same swarm in the same wind with per-drone position hold");
    let h = fly(a, Law::PositionHold, &out.join("position-hold"), Some(f.t_end))?;
    let hold_formation = h.t_floppy;
    let w0 = f.t_floppy.max(hold_formation);
    let (hf, _) = judge::phase(swarm, Model::Floppy, slot_pts, &h.samples, w0, f.t_switch);
    let (hr, _) = judge::phase(swarm, Model::Rigid, slot_pts, &h.samples, f.t_switch + 1.0, f.t_end);
    let (hs, _) = judge::phase(swarm, Model::Rigid, slot_pts, &h.samples, f.settled_from(), f.t_end);
    let cmp = serde_json::json!({
        "note": "Both flights judged from the simulator's ground truth over the same simulator-time windows (the same wind). X of both models, r.m.s. distance from the fixed slots, and the horizontal thrust effort.",
        "windows": { "floppy": [w0, f.t_switch], "rigid": [f.t_switch + 1.0, f.t_end], "rigid_settled": [f.settled_from(), f.t_end] },
        "stencil": { "floppy": stencil_phases[0], "rigid": stencil_phases[1], "rigid_settled": stencil_phases[2] },
        "position_hold": { "floppy_window": hf, "rigid_window": hr, "rigid_settled_window": hs },
        "position_hold_processes": h.procs,
        "position_hold_landed": h.landed,
    });
    std::fs::write(out.join("comparison.json"), serde_json::to_string_pretty(&cmp)?)?;
    print_comparison(w0, f, stencil_phases, [&hf, &hr, &hs]);
    println!("written: {}", out.join("comparison.json").display());
    Ok(hf.tangles + hr.tangles == 0 && h.landed)
}

/// The comparison's table: each of Stencil's phases above the baseline's over the same window.
fn print_comparison(w0: f64, f: &Flown, stencil: [&PhaseStats; 3], hold: [&PhaseStats; 3]) {
    println!("\n================ Stencil against per-drone position hold ================");
    println!(
        "window [{w0:.1}, {:.1}] s (floppy) and [{:.1}, {:.1}] s (rigid), the same wind",
        f.t_switch,
        f.t_switch + 1.0,
        f.t_end
    );
    println!("X columns are X of the model in the row's label (A: Model A's measure, B: Model B's).");
    print_phases(&[
        ("Stencil", stencil[0]),
        ("hold", hold[0]),
        ("Stencil", stencil[1]),
        ("hold", hold[1]),
        ("Stencil settled", stencil[2]),
        ("hold", hold[2]),
    ]);
}
