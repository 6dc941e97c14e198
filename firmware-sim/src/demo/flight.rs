//! One flight of the demo: the simulator and N daemons as child processes, the whole command
//! sequence through the real ground tools, and what the flight left behind for judging.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use stencil::config::GeoPoint;

use super::error::{DemoError, Result};
use super::flown::{Flown, Health};
use super::ground::{fly, new_key, start_recorder, swarm_cmd, swarm_cmd_without};
use super::judge;
use super::options::{Law, MeshKind, Options};
use super::processes::{binaries, costs_of, cpu_of, proc_report, reserve_ports, Children, ProcReport};
use super::relay::{Impairment, Relay};
use super::sim_config::{grid_centre, sim_config};
use super::swarm_file::{swarm_file, write, MeshPlan, Signing};
use crate::sim::config::SimConfig;

/// Seconds between health samples.
const HEALTH_EVERY: f64 = 60.0;

fn health(children: &Children, out: &Path, n: usize, wall_s: f64) -> Health {
    let rss = super::processes::rss_of(children);
    let stale = (0..n)
        .filter_map(|i| std::fs::read_to_string(out.join(format!("stats-{i}.json"))).ok())
        .filter_map(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .filter_map(|v| v["stale_neighbour_events"].as_u64())
        .sum();
    Health {
        wall_s,
        rss_mib_mean: rss.iter().sum::<f64>() / rss.len().max(1) as f64,
        rss_mib_max: rss.iter().fold(0.0f64, |m, x| m.max(*x)),
        stale_neighbour_events: stale,
    }
}

impl MeshPlan {
    fn new(kind: MeshKind, n: usize) -> Result<Self> {
        use std::net::SocketAddr;
        Ok(match kind {
            MeshKind::Fanout => {
                let a: Vec<SocketAddr> =
                    reserve_ports(n)?.into_iter().map(|p| SocketAddr::from(([127, 0, 0, 1], p))).collect();
                Self { binds: a.clone(), send_to: a, shared: false }
            }
            MeshKind::Multicast => {
                let p = reserve_ports(1)?[0];
                Self {
                    binds: vec![SocketAddr::from(([0, 0, 0, 0], p)); n],
                    send_to: vec![SocketAddr::from(([239, 255, 42, 1], p))],
                    shared: true,
                }
            }
        })
    }
}

/// Starts `stencil-sim run` and reads the onboard UDP port of every vehicle from its first line.
fn start_simulator(sim: &Path, out: &Path, n: usize, view: bool, children: &mut Children) -> Result<Vec<u16>> {
    let mut cmd = Command::new(sim);
    cmd.args(["run", "--config"]).arg(out.join("sim.toml"));
    if view {
        cmd.arg("--view").arg(out.join("wind.json"));
    }
    cmd.stdout(Stdio::piped()).stderr(std::fs::File::create(out.join("sim.log"))?);
    let simc = children.spawn(cmd, "stencil-sim run")?;
    let stdout = simc.stdout.take().ok_or_else(|| DemoError::Process("sim stdout".into()))?;
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line)?;
    let no_endpoints = || DemoError::Process(format!("the simulator's endpoints line: {}", line.trim()));
    let eps: serde_json::Value = serde_json::from_str(&line).map_err(|_| no_endpoints())?;
    let endpoints = eps["endpoints"].as_array().ok_or_else(no_endpoints)?;
    let ports: Vec<u16> =
        endpoints.iter().filter_map(|e| e["onboard"].as_str()?.rsplit(':').next()?.parse().ok()).collect();
    if ports.len() != n {
        return Err(DemoError::Process(format!("the simulator reported {} endpoints for {n} vehicles", ports.len())));
    }
    let gcs: Vec<&str> = endpoints.iter().filter_map(|e| e["gcs"].as_str()).collect();
    if !gcs.is_empty() {
        // `--gcs`: where a ground station can reach each vehicle's autopilot directly.
        println!("GCS links (vehicle 1 … {n}): {}", gcs.join(" "));
    }
    Ok(ports)
}

/// Starts daemon `i` on its vehicle's port, with the swarm file `config`.
#[allow(clippy::too_many_arguments)]
fn start_daemon(
    stencil: &Path,
    out: &Path,
    config: &Path,
    i: usize,
    fcu_port: u16,
    mesh: &MeshPlan,
    budget_s: f64,
    children: &mut Children,
) -> Result<()> {
    let mut cmd = Command::new(stencil);
    cmd.args(["daemon", "--slot", &i.to_string(), "--fcu-link", &format!("udpout:127.0.0.1:{fcu_port}")])
        .args(["--mesh-bind", &mesh.binds[i].to_string(), "--duration", &budget_s.to_string()])
        .arg("--stats")
        .arg(out.join(format!("stats-{i}.json")))
        .arg("--config")
        .arg(config)
        .env("RUST_LOG", "info")
        .stderr(std::fs::File::create(out.join(format!("daemon-{i}.log")))?);
    children.spawn(cmd, "stencil daemon")?;
    Ok(())
}

/// The simulator's clock now (the last state line of the truth file).
pub fn truth_time(path: &Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .rev()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| (v["kind"] == "state").then(|| v["t"].as_f64()).flatten())
        .unwrap_or(0.0)
}

/// A flight's processes once started: the simulator and daemons (`children`, the simulator
/// first), the ground's recorder, the relay, and where the flight's files are.
struct Rig {
    stencil: std::path::PathBuf,
    children: Children,
    /// Ends when dropped, after the flight's own children.
    recorder: Children,
    relay: Option<Relay>,
    swarm_path: std::path::PathBuf,
    truth: std::path::PathBuf,
    cfg: SimConfig,
}

/// What the command sequence left behind before landing.
struct Sequence {
    t_floppy: f64,
    t_switch: f64,
    t_end: f64,
    mode_line: serde_json::Value,
    unix_switch: f64,
    procs: ProcReport,
    killed: Vec<usize>,
    t_kill: Option<f64>,
    health: Vec<Health>,
}

/// Runs the simulator and N daemons flying `law`, the whole command sequence, into `out`. With
/// `until`, keeps flying after the rigid phase until the simulator's clock reaches it.
pub fn fly_swarm(a: &Options, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
    let mut rig = start(a, law, out)?;
    let seq = fly_sequence(a, &mut rig, out, until)?;
    land(a, rig, seq, out)
}

/// Starts the simulator, the mesh relay (with loss or delay), the daemons and the ground's
/// recorder.
fn start(a: &Options, law: Law, out: &Path) -> Result<Rig> {
    let (stencil, sim) = binaries()?;
    std::fs::create_dir_all(out)?;
    let truth = out.join("truth.jsonl");
    let cfg = sim_config(a, &truth)?;
    std::fs::write(out.join("sim.toml"), toml::to_string(&cfg)?)?;
    let home = cfg.autopilot.home;
    let n = a.vehicles;

    println!("flying {n} vehicles with {law:?} ({:?}), output in {}", a.autopilot, out.display());
    let mut children = Children::default();
    let ports = start_simulator(&sim, out, n, a.view.is_some(), &mut children)?;
    // Mesh ports only now, while the simulator holds its own: a port reserved (and released)
    // earlier could be handed to one of the simulator's sockets.
    let mesh = MeshPlan::new(a.mesh, n)?;
    let swarm_path = out.join("swarm.toml");
    let signing = (!a.unsigned).then(|| Signing { key_file: "swarm.key".into(), state_dir: out.join("state") });
    if let Some(s) = &signing {
        new_key(&stencil, &out.join(&s.key_file))?;
    }
    let origin = GeoPoint { lat: home.lat, lon: home.lon, alt: home.alt };
    write(&swarm_file(a, law, &mesh, signing.as_ref(), origin, grid_centre(n, a.spacing)), &swarm_path)?;
    // With loss or delay, the daemons send to the relay (their own swarm file) while the
    // ground tools still reach each daemon's own address (swarm.toml).
    let impairment = Impairment::from_flags(a.mesh_loss, a.mesh_delay, a.mesh_seed)?;
    let relay = impairment.map(|imp| Relay::start(mesh.binds.clone(), imp)).transpose()?;
    let daemon_swarm = match &relay {
        Some(r) => {
            let via = MeshPlan { binds: mesh.binds.clone(), send_to: vec![r.addr()], shared: false };
            let path = out.join("swarm-daemons.toml");
            write(&swarm_file(a, law, &via, signing.as_ref(), origin, grid_centre(n, a.spacing)), &path)?;
            println!(
                "mesh relay on {}: each daemon → daemon copy lost with p = {}, delayed U[0, {}] s (seed {})",
                r.addr(),
                a.mesh_loss,
                a.mesh_delay,
                a.mesh_seed
            );
            path
        }
        None => swarm_path.clone(),
    };
    let budget = 6.0 * a.duration + 300.0;
    for (i, p) in ports.iter().enumerate() {
        start_daemon(&stencil, out, &daemon_swarm, i, *p, &mesh, budget, &mut children)?;
    }
    let recorder = start_recorder(&stencil, a.view, out)?;
    Ok(Rig { stencil, children, recorder, relay, swarm_path, truth, cfg })
}

/// The operator's sequence: arm, take off, start (floppy) with the scheduled kills, `stencil
/// mode rigid`, rigid, and on until `until`; the daemons' health about once a minute.
fn fly_sequence(a: &Options, rig: &mut Rig, out: &Path, until: Option<f64>) -> Result<Sequence> {
    let (stencil, swarm_path, truth, n) = (&rig.stencil, &rig.swarm_path, &rig.truth, a.vehicles);
    println!("started {n} daemons; arming (waits for the autopilots' readiness)");
    // As an operator's script flies it: each command once, each waits until every drone is there.
    swarm_cmd(stencil, swarm_path, "arm", Duration::from_secs(60))?;
    swarm_cmd(stencil, swarm_path, "takeoff", Duration::from_secs(60))?;
    swarm_cmd(stencil, swarm_path, "start", Duration::from_secs(120))?;
    let t_floppy = truth_time(truth);
    let children = &mut rig.children;
    let (wall0, cpu0, costs0) = (Instant::now(), cpu_of(children), costs_of(children, out));
    println!("flying floppy (Model A) for {} s", a.duration);
    let killed: Vec<usize> = (1..=a.kill_daemons).collect();
    let mut t_kill = None;
    let mut samples_h = vec![health(children, out, n, 0.0)];
    fly(stencil, swarm_path, a.duration, n, |flown| {
        if flown - samples_h.last().map_or(0.0, |h| h.wall_s) >= HEALTH_EVERY {
            samples_h.push(health(children, out, n, wall0.elapsed().as_secs_f64()));
        }
        if t_kill.is_none() && !killed.is_empty() && flown >= a.duration / 3.0 {
            for &s in &killed {
                children.kill(1 + s);
            }
            t_kill = Some(truth_time(truth));
            println!("  killed the daemons of slots {killed:?} (their vehicles hover where they were)");
        }
    });
    let (t_switch, unix_switch, mode_line) = switch_to_rigid(stencil, swarm_path, truth)?;
    let rigid_s = a.rigid_s();
    println!("flying rigid (Model B) for {rigid_s} s");
    let floppy_wall = wall0.elapsed().as_secs_f64();
    fly(stencil, swarm_path, rigid_s, n, |flown| {
        if floppy_wall + flown - samples_h.last().map_or(0.0, |h| h.wall_s) >= HEALTH_EVERY {
            samples_h.push(health(children, out, n, wall0.elapsed().as_secs_f64()));
        }
    });
    samples_h.push(health(children, out, n, wall0.elapsed().as_secs_f64()));
    if let Some(t) = until {
        let left = t - truth_time(truth);
        if left > 0.0 {
            fly(stencil, swarm_path, left + 0.5, n, |_| {});
        }
    }
    let t_end = truth_time(truth);
    let procs = proc_report(children, (&cpu0, &costs0), out, wall0.elapsed().as_secs_f64(), t_end - t_floppy);
    Ok(Sequence { t_floppy, t_switch, t_end, mode_line, unix_switch, procs, killed, t_kill, health: samples_h })
}

/// `stencil mode rigid`, as the operator types it: the simulator's time and the wall clock
/// (Unix seconds) just before, and the tool's JSON line.
fn switch_to_rigid(stencil: &Path, swarm_path: &Path, truth: &Path) -> Result<(f64, f64, serde_json::Value)> {
    let t_switch = truth_time(truth);
    let unix_switch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_err(|e| DemoError::Process(format!("the wall clock: {e}")))?
        .as_secs_f64();
    let mut mode = Command::new(stencil);
    mode.args(["mode", "rigid", "--config"]).arg(swarm_path);
    let o = super::processes::output(mode)?;
    let mode_line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
    println!("  stencil mode rigid: {}", String::from_utf8_lossy(&o.stdout).trim());
    Ok((t_switch, unix_switch, mode_line))
}

/// Lands the swarm (the killed daemons expected silent), ends the processes and reads what
/// the flight left behind.
fn land(a: &Options, rig: Rig, seq: Sequence, out: &Path) -> Result<Flown> {
    let Rig { stencil, children, recorder, relay, swarm_path, truth, cfg } = rig;
    let n = a.vehicles;
    let gone: Vec<u8> = seq.killed.iter().map(|s| *s as u8 + 1).collect();
    let landed = swarm_cmd_without(&stencil, &swarm_path, "land", Duration::from_secs(90), &gone).unwrap_or_else(|e| {
        println!("  {e:#}");
        false
    });
    std::thread::sleep(Duration::from_millis(1500));
    drop(children);
    let relay = relay.map(Relay::finish);
    let samples = judge::samples(&std::fs::read_to_string(&truth)?, n);
    let stats = (0..n)
        .filter_map(|i| std::fs::read_to_string(out.join(format!("stats-{i}.json"))).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect();
    drop(recorder);
    Ok(Flown {
        t_floppy: seq.t_floppy,
        t_switch: seq.t_switch,
        t_end: seq.t_end,
        samples,
        stats,
        mode_line: seq.mode_line,
        unix_switch: seq.unix_switch,
        landed,
        procs: Some(seq.procs),
        cfg,
        killed: seq.killed,
        t_kill: seq.t_kill,
        health: seq.health,
        relay,
        speed: None,
    })
}
