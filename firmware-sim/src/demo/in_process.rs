//! `stencil-sim demo --in-process`: the demo's flight with the simulator and every daemon in
//! this process ([`crate::inproc`]), on the simulator's clock, as fast as the machine goes.
//! Same simulator configuration, swarm file and command sequence as the flight over sockets;
//! what it leaves behind is the same [`Flown`], judged by the same code.

use std::io::Write;
use std::path::Path;
use std::time::Instant;

use stencil::config::{GeoPoint, SwarmFile};

use super::error::{DemoError, Result};
use super::flown::{Flown, Speed};
use super::judge;
use super::options::{Law, Options};
use super::sim_config::{grid_centre, sim_config};
use super::swarm_file::{swarm_file, write, MeshPlan, Signing};
use crate::inproc::flight::{horizontal, MESH_PORT};
use crate::inproc::{InProcess, Script};
use crate::sim::config::SimConfig;
use crate::sim::truth::Line;

/// The in-process flight of `law` as the demo would fly it, ready to step: the simulator
/// configuration, swarm file (written to `out` with its key) and the ground's script.
pub fn prepare(a: &Options, law: Law, out: &Path, until: Option<f64>) -> Result<(InProcess, SimConfig)> {
    std::fs::create_dir_all(out)?;
    let cfg = sim_config(a, &out.join("truth.jsonl"))?;
    prepare_with(a, law, out, until, cfg)
}

/// [`prepare`] with the simulator configuration `cfg` (its wind, plant and estimate) instead
/// of the one the demo's arguments make.
pub fn prepare_with(
    a: &Options,
    law: Law,
    out: &Path,
    until: Option<f64>,
    cfg: SimConfig,
) -> Result<(InProcess, SimConfig)> {
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("sim.toml"), toml::to_string(&cfg)?)?;
    let n = a.vehicles;
    // The mesh addresses only name the in-memory queues; nothing is bound.
    let addrs: Vec<_> = (0..n).map(|i| std::net::SocketAddr::from(([127, 0, 0, 1], MESH_PORT + i as u16))).collect();
    let mesh = MeshPlan { binds: addrs.clone(), send_to: addrs, shared: false };
    let signing = (!a.unsigned).then(|| Signing { key_file: "swarm.key".into(), state_dir: out.join("state") });
    if let Some(s) = &signing {
        let hex = stencil::ground::new_key_hex().map_err(|e| DemoError::config("a swarm key", e))?;
        std::fs::write(out.join(&s.key_file), format!("{hex}\n"))?;
    }
    let home = cfg.autopilot.home;
    let origin = GeoPoint { lat: home.lat, lon: home.lon, alt: home.alt };
    let swarm_path = out.join("swarm.toml");
    write(&swarm_file(a, law, &mesh, signing.as_ref(), origin, grid_centre(n, a.spacing)), &swarm_path)?;
    let (file, _) = SwarmFile::open(&swarm_path).map_err(DemoError::lib)?;
    let key = file.mesh_key().map_err(DemoError::lib)?;
    let script = Script { floppy_s: a.duration, rigid_s: a.rigid_s(), until, start_after_s: a.start_after };
    Ok((InProcess::new(&cfg, &file, key, script).map_err(DemoError::lib)?, cfg))
}

/// Flies `law` in-process into `out` (swarm.toml, swarm.key, sim.toml, truth.jsonl); with
/// `until`, keeps flying after the rigid phase until the simulator's clock reaches it.
pub fn fly_in_process(a: &Options, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
    let n = a.vehicles;
    let truth_path = out.join("truth.jsonl");
    println!("flying {n} vehicles with {law:?} ({:?}) in-process, on the simulator's clock", a.autopilot);
    let (mut flight, cfg) = prepare(a, law, out, until)?;
    let wall0 = Instant::now();
    // The whole sequence fits in the demo's own timeouts; this bound only stops a runaway.
    let limit = 400.0 + 2.0 * a.duration + a.rigid_s() + until.unwrap_or(0.0);
    flight.run(limit);
    let wall_s = wall0.elapsed().as_secs_f64();
    let sim_s = flight.time();
    if let Some(why) = flight.ground().failure() {
        return Err(DemoError::Flight(format!("in-process flight: {why}")));
    }
    let m = flight.ground().milestones.clone();
    let (Some(t_floppy), Some(t_switch), Some(t_end), Some(mode)) = (m.t_floppy, m.t_switch, m.t_end, m.mode) else {
        return Err(DemoError::Flight(format!("in-process flight: the sequence did not finish by t = {sim_s:.1} s")));
    };
    let speed = Speed { sim_s, wall_s, factor: sim_s / wall_s.max(1e-9) };
    println!(
        "  flown: {sim_s:.1} simulated s in {wall_s:.2} wall s ({:.1}× real time); formation at t = {t_floppy:.1} s, rigid at {t_switch:.1} s, end {t_end:.1} s, landed: {}",
        speed.factor, m.landed
    );
    let stats = flight.stats();
    let (states, events) = flight.truth();
    write_truth(&truth_path, &cfg, states, events)?;
    let samples = states
        .iter()
        .map(|s| {
            let (pos, vel, acc) = horizontal(s);
            judge::Sample { t: s.t, pos, vel, acc }
        })
        .collect();
    let unix_switch = mode.sent_unix;
    Ok(Flown {
        t_floppy,
        t_switch,
        t_end,
        samples,
        stats,
        mode_line: serde_json::to_value(&mode)?,
        unix_switch,
        landed: m.landed,
        procs: None,
        cfg,
        killed: Vec::new(),
        t_kill: None,
        health: Vec::new(),
        relay: None,
        speed: Some(speed),
    })
}

/// The ground truth as `stencil-sim run` writes it: the start line, then state and event
/// lines in time order.
fn write_truth(
    path: &Path,
    cfg: &SimConfig,
    states: &[crate::inproc::TruthSample],
    events: &[(u8, crate::autopilot::Event)],
) -> Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    let flavour = format!("{:?}", cfg.autopilot.flavour).to_lowercase();
    writeln!(
        w,
        "{}",
        Line::Start { vehicles: cfg.vehicles, flavour: &flavour, physics_hz: cfg.physics_hz, config: cfg }.to_json()
    )?;
    let mut e = events.iter().peekable();
    for s in states {
        while let Some((id, ev)) = e.next_if(|(_, ev)| ev.t <= s.t) {
            writeln!(w, "{}", Line::Event { t: ev.t, id: *id, event: &ev.kind }.to_json())?;
        }
        writeln!(w, "{}", Line::State { t: s.t, vehicles: &s.vehicles }.to_json())?;
    }
    for (id, ev) in e {
        writeln!(w, "{}", Line::Event { t: ev.t, id: *id, event: &ev.kind }.to_json())?;
    }
    w.flush().map_err(|e| DemoError::at(format!("writing {}", path.display()), e))?;
    Ok(())
}
