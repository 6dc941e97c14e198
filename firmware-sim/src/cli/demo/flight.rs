//! One flight of the demo: the simulator and N daemons as child processes, the whole command
//! sequence through the real ground tools, and what the flight left behind for judging.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use stencil::config::GeoPoint;

use super::ground::{fly, new_key, swarm_cmd, swarm_cmd_without};
use super::processes::{binaries, cpu_of, proc_report, reserve_ports, Children, ProcReport};
use super::relay::{Impairment, Relay, RelayCounters};
use super::swarm_file::{swarm_file, write, MeshPlan, Signing};
use super::{judge, Args, Law, MeshKind};
use crate::autopilot::Flavour;
use crate::sim::config::SimConfig;

/// What one flight left behind for judging.
pub struct Flown {
    /// Simulator times: formation reached, mode command, end of the flight.
    pub t_floppy: f64,
    pub t_switch: f64,
    pub t_end: f64,
    pub samples: Vec<judge::Sample>,
    pub stats: Vec<serde_json::Value>,
    pub mode_line: serde_json::Value,
    pub unix_switch: f64,
    pub landed: bool,
    /// The processes' CPU and memory (a flight over sockets; None in-process).
    pub procs: Option<ProcReport>,
    pub cfg: SimConfig,
    /// Slots whose daemons were killed (`--kill-daemons`), and when (simulator time).
    pub killed: Vec<usize>,
    pub t_kill: Option<f64>,
    /// The daemons over the flight, about once a minute (a soak's evidence).
    pub health: Vec<Health>,
    /// The mesh relay's counters (`--mesh-loss`, `--mesh-delay`).
    pub relay: Option<RelayCounters>,
    /// How fast an in-process flight went (None over sockets: real time).
    pub speed: Option<Speed>,
}

/// Simulated seconds flown, the wall seconds they took, and their ratio.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Speed {
    pub sim_s: f64,
    pub wall_s: f64,
    pub factor: f64,
}

/// One sample of the daemons' health in flight.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Health {
    /// Wall seconds since formation was reached.
    pub wall_s: f64,
    /// Resident memory per live daemon, MiB: mean and max.
    pub rss_mib_mean: f64,
    pub rss_mib_max: f64,
    /// Stale-neighbour events so far, summed over the daemons' stats files.
    pub stale_neighbour_events: u64,
}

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

/// The simulator configuration of a flight: `--sim-config` or the demo's wind, with the
/// demo's vehicles, autopilot flavour, loopback endpoints and ground-truth file.
pub fn sim_config(a: &Args, truth: &Path) -> Result<SimConfig> {
    let mut cfg = match &a.sim_config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig { wind: super::wind::demo_wind(a.speed, a.radius, a.wind_seed), ..Default::default() },
    };
    cfg.vehicles = a.vehicles;
    cfg.spacing = a.spacing;
    cfg.autopilot.flavour = a.autopilot;
    cfg.autopilot.readiness_delay = cfg.autopilot.readiness_delay.min(2.0);
    // As docs/deploy.md advises: a drone whose daemon died holds where the survivors expect it
    // (PX4's default without RC is Return, straight through the ring).
    if a.autopilot == Flavour::Px4 {
        cfg.autopilot.params.entry("COM_OBL_RC_ACT".into()).or_insert(5.0);
    }
    cfg.endpoints.onboard_bind = "127.0.0.1".into();
    cfg.endpoints.onboard_port = 0;
    cfg.endpoints.onboard_remote_port = 0;
    // The GCS links (`--gcs`) bind ephemeral loopback ports (printed at start) and stream to
    // `--gcs-port` until a ground station speaks, then answer it.
    cfg.endpoints.gcs = a.gcs;
    cfg.endpoints.gcs_bind = "127.0.0.1".into();
    cfg.endpoints.gcs_port = 0;
    cfg.endpoints.gcs_remote = "127.0.0.1".into();
    cfg.endpoints.gcs_remote_port = a.gcs_port;
    cfg.truth.path = Some(truth.to_path_buf());
    cfg.truth.rate_hz = 10.0;
    cfg.validate()?;
    Ok(cfg)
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
    let stdout = simc.stdout.take().context("sim stdout")?;
    let mut line = String::new();
    BufReader::new(stdout).read_line(&mut line)?;
    let eps: serde_json::Value = serde_json::from_str(&line).context("the simulator's endpoints line")?;
    let ports: Vec<u16> = eps["endpoints"]
        .as_array()
        .context("endpoints")?
        .iter()
        .filter_map(|e| e["onboard"].as_str()?.rsplit(':').next()?.parse().ok())
        .collect();
    if ports.len() != n {
        bail!("the simulator reported {} endpoints for {n} vehicles", ports.len());
    }
    let gcs: Vec<&str> =
        eps["endpoints"].as_array().context("endpoints")?.iter().filter_map(|e| e["gcs"].as_str()).collect();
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

/// The centre of the spawn grid (north, east), where the ring is flown.
pub fn grid_centre(n: usize, spacing: f64) -> [f64; 2] {
    let far = (0..n)
        .map(|i| crate::sim::world::spawn(i, n, spacing))
        .fold([0.0f64; 2], |m, p| [m[0].max(p.x), m[1].max(p.y)]);
    [far[0] / 2.0, far[1] / 2.0]
}

/// Runs the simulator and N daemons flying `law`, the whole command sequence, into `out`. With
/// `until`, keeps flying after the rigid phase until the simulator's clock reaches it.
pub fn fly_swarm(a: &Args, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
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
    let _ground = super::probe::start_ground(&stencil, a.view, out, &mut children)?;
    println!("started {n} daemons; arming (waits for the autopilots' readiness)");
    // As an operator's script flies it: each command once, each waits until every drone is there.
    swarm_cmd(&stencil, &swarm_path, "arm", Duration::from_secs(60))?;
    swarm_cmd(&stencil, &swarm_path, "takeoff", Duration::from_secs(60))?;
    swarm_cmd(&stencil, &swarm_path, "start", Duration::from_secs(120))?;
    let t_floppy = truth_time(&truth);
    let (wall0, cpu0) = (Instant::now(), cpu_of(&children));
    println!("flying floppy (Model A) for {} s", a.duration);
    let killed: Vec<usize> = (1..=a.kill_daemons).collect();
    let mut t_kill = None;
    let mut samples_h = vec![health(&children, out, n, 0.0)];
    fly(&stencil, &swarm_path, a.duration, n, |flown| {
        if flown - samples_h.last().map_or(0.0, |h| h.wall_s) >= HEALTH_EVERY {
            samples_h.push(health(&children, out, n, wall0.elapsed().as_secs_f64()));
        }
        if t_kill.is_none() && !killed.is_empty() && flown >= a.duration / 3.0 {
            for &s in &killed {
                children.kill(1 + s);
            }
            t_kill = Some(truth_time(&truth));
            println!("  killed the daemons of slots {killed:?} (their vehicles hover where they were)");
        }
    });
    let t_switch = truth_time(&truth);
    let unix_switch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH)?.as_secs_f64();
    let mut mode = Command::new(&stencil);
    mode.args(["mode", "rigid", "--config"]).arg(&swarm_path);
    let o = super::processes::output(mode)?;
    let mode_line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
    println!("  stencil mode rigid: {}", String::from_utf8_lossy(&o.stdout).trim());
    let rigid_s = a.rigid_duration.unwrap_or(a.duration);
    println!("flying rigid (Model B) for {rigid_s} s");
    let floppy_wall = wall0.elapsed().as_secs_f64();
    fly(&stencil, &swarm_path, rigid_s, n, |flown| {
        if floppy_wall + flown - samples_h.last().map_or(0.0, |h| h.wall_s) >= HEALTH_EVERY {
            samples_h.push(health(&children, out, n, wall0.elapsed().as_secs_f64()));
        }
    });
    samples_h.push(health(&children, out, n, wall0.elapsed().as_secs_f64()));
    if let Some(t) = until {
        let left = t - truth_time(&truth);
        if left > 0.0 {
            fly(&stencil, &swarm_path, left + 0.5, n, |_| {});
        }
    }
    let t_end = truth_time(&truth);
    let procs = proc_report(&children, &cpu0, wall0.elapsed().as_secs_f64(), t_end - t_floppy);
    let gone: Vec<u8> = killed.iter().map(|s| *s as u8 + 1).collect();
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
    Ok(Flown {
        t_floppy,
        t_switch,
        t_end,
        samples,
        stats,
        mode_line,
        unix_switch,
        landed,
        procs: Some(procs),
        cfg,
        killed,
        t_kill,
        health: samples_h,
        relay,
        speed: None,
    })
}
