//! The whole demo: check the options, fly, judge from the ground truth, write `summary.json`
//! and the pictures, print the verdict, read the probe, and compare with position hold.

use std::path::Path;

use super::error::{Chain, DemoError, Result};
use super::flown::Flown;
use super::options::{MeshKind, Options};
use super::{compare, fly, plots, probe, probe_flight, processes, relay, report, verdict};

/// Flies the demo of `a` into `a.out` and prints its verdict; true when it passed. An error
/// when it could not be flown or judged.
pub fn run(mut a: Options) -> Result<bool> {
    if a.probe {
        probe_flight::apply(&mut a);
    }
    check(&a)?;
    processes::end_children_on_signals()?;
    std::fs::create_dir_all(&a.out)?;
    let out = a.out.canonicalize()?;
    println!(
        "stencil-sim demo: {} vehicles ({:?}), {:.2} m/s r.m.s. wind, R_s = {} m, h_X floppy {} rigid {} s⁻², law {:?}",
        a.vehicles, a.autopilot, a.speed, a.radius, a.h_floppy, a.h_rigid, a.law
    );
    let f = fly::fly(&a, a.law, &out, None)?;
    let v = verdict::judge(&a, &out, &f)?;
    let summary = report::summary(&a, &f, &v);
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    plots::pictures(&out, &f, &v.series)?;
    report::print_verdict(&a, &f, &v, &summary);
    if let Some(s) = &f.speed {
        report::print_speed(s);
        std::fs::write(out.join("speed.json"), serde_json::to_string_pretty(s)?)?;
    }
    println!(
        "files: summary.json trajectories.svg/.png ring.svg/.png x_t.svg/.png flight.jsonl probe/ truth.jsonl daemon-*.log in {}",
        out.display()
    );
    read_probe(&a, &out, &f);
    let mut ok = v.passed(&f);
    if a.compare {
        ok &= compare::compare(&a, &out, &f, &v)?;
    }
    println!("VERDICT: {}", if ok { "PASS — the ring held in both modes" } else { "FAIL — see above" });
    Ok(ok)
}

/// The options the demo flies, or why not.
fn check(a: &Options) -> Result<()> {
    let bad = |why: String| Err(DemoError::Options(why));
    if !(5..=254).contains(&a.vehicles) {
        return bad(format!(
            "--vehicles must be 5 … 254 (a ring's Ω needs i±2; MAVLink has 254 vehicle ids), got {}",
            a.vehicles
        ));
    }
    if a.kill_daemons > 0 && a.vehicles - a.kill_daemons.min(a.vehicles) < 5 {
        return bad(format!(
            "--kill-daemons {} leaves fewer than 5 of {} vehicles: a ring needs 5",
            a.kill_daemons, a.vehicles
        ));
    }
    let impairment = relay::Impairment::from_flags(a.mesh_loss, a.mesh_delay, a.mesh_seed)?;
    if impairment.is_some() && a.mesh != MeshKind::Fanout {
        return bad("--mesh-loss and --mesh-delay relay a fan-out mesh: use them with --mesh fanout".into());
    }
    if a.in_process && (a.view.is_some() || a.kill_daemons > 0 || impairment.is_some() || a.mesh != MeshKind::Fanout) {
        return bad(
            "--in-process flies the plain demo: no --view, --kill-daemons, --mesh-loss/--mesh-delay or --mesh multicast"
                .into(),
        );
    }
    if !(a.spacing.is_finite() && a.spacing >= 0.0) {
        return bad("--spacing must be ≥ 0 m".into());
    }
    Ok(())
}

/// The swarm as a turbulence probe over the settled rigid window: `stencil analyze` on the
/// ground's recording, or (in-process) read from the truth. After a flight over sockets (not
/// itself a probe flight), the probe recipe flown in-process beside it. A failure is reported,
/// not fatal.
fn read_probe(a: &Options, out: &Path, f: &Flown) {
    if !a.in_process {
        probe::analyze_flight(out, f, f.settled_from());
        probe::window_note(out, f.t_end - f.settled_from());
        if a.probe_flight && !a.probe {
            if let Err(e) = probe_flight::fly_beside(a, out) {
                eprintln!("probe flight: {}", Chain(&e));
            }
        }
    } else if let Err(e) =
        probe_flight::analyze_in_process(out, f, f.settled_from(), a.probe_a_sat, a.probe_floor.as_deref())
    {
        eprintln!("probe: {}", Chain(&e));
    }
}
