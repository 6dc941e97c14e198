//! `stencil-sim demo`: the localhost swarm demo. Starts `stencil-sim run` with N vehicles in
//! wind, N `stencil daemon` processes on loopback, and flies the whole sequence through the
//! real command-line tools (`stencil swarm arm|takeoff|start|land`, `stencil mode rigid`):
//! floppy, then rigid, then land. Judged from the simulator's ground truth; writes
//! `summary.json` and SVG pictures to `--out`.

mod judge;
mod plots;

use std::io::{BufRead, BufReader};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::Model;

use crate::autopilot::Flavour;
use crate::sim::config::{SimConfig, WindConfig};

/// Arguments of `stencil-sim demo`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of vehicles (and daemons).
    #[arg(long, default_value_t = 16)]
    pub vehicles: usize,
    /// Seconds flown in each mode (floppy, then rigid).
    #[arg(long, default_value_t = 30.0)]
    pub duration: f64,
    /// R.m.s. speed of the turbulent wind, m/s.
    #[arg(long, default_value_t = 0.5)]
    pub speed: f64,
    /// Seed of the synthetic wind's realisation (the random angles of eq. S2 and the λ draws).
    #[arg(long, default_value_t = 2026)]
    pub wind_seed: u64,
    /// Output directory (summary.json, pictures, logs, ground truth).
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value = "px4")]
    pub autopilot: Flavour,
    /// A `stencil-sim run` configuration whose plant, estimate and wind are used.
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Ring radius R_s, m.
    #[arg(long, default_value_t = 8.0)]
    pub radius: f64,
    /// h_X of Model A (floppy), per unit mass, s⁻².
    #[arg(long, default_value_t = -0.5, allow_hyphen_values = true)]
    pub h_floppy: f64,
    /// h_X of Model B (rigid), per unit mass, s⁻².
    #[arg(long, default_value_t = -0.3, allow_hyphen_values = true)]
    pub h_rigid: f64,
    /// Non-affine velocity damping of Model A, s⁻¹ (`control.damping`; 0 = the paper's force).
    #[arg(long, default_value_t = 0.5)]
    pub damping_floppy: f64,
    /// Non-affine velocity damping of Model B, s⁻¹.
    #[arg(long, default_value_t = 0.5)]
    pub damping_rigid: f64,
    /// Formation altitude, m.
    #[arg(long, default_value_t = 10.0)]
    pub altitude: f64,
    /// Ground spacing of the vehicles' spawn grid, m (each has its own home and local frame).
    #[arg(long, default_value_t = 5.0)]
    pub spacing: f64,
    /// What flies the slots: the non-affine force, or the baseline of per-drone absolute
    /// position hold (the autopilot holding each fixed slot).
    #[arg(long, value_enum, default_value = "stencil")]
    pub law: Law,
    /// After the flight, fly the same swarm in the same wind with position hold, judge both over
    /// the same time windows, and write `comparison.json` (docs/results.md).
    #[arg(long)]
    pub compare: bool,
    /// How the daemons' mesh is wired on this machine.
    #[arg(long, value_enum, default_value = "fanout")]
    pub mesh: MeshKind,
    /// Fly an unsigned mesh (by default the demo makes a key with `stencil keygen` and every
    /// daemon and ground command signs with it).
    #[arg(long)]
    pub unsigned: bool,
}

/// `--mesh`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum MeshKind {
    /// Each daemon on its own loopback port, sending to every peer (no set-up, no root).
    Fanout,
    /// One multicast group (239.255.42.1) on a shared port, as between hosts on a radio
    /// network: one send per report. Needs an interface with multicast and a route for
    /// 224.0.0.0/4 — e.g. run the demo inside `unshare -rn` with `lo` set up (docs/deploy.md).
    Multicast,
}

/// Where the daemons bind and send.
pub struct MeshPlan {
    pub binds: Vec<std::net::SocketAddr>,
    pub send_to: Vec<std::net::SocketAddr>,
    pub shared: bool,
}

impl MeshPlan {
    fn new(kind: MeshKind, n: usize) -> Result<Self> {
        Ok(match kind {
            MeshKind::Fanout => {
                let a: Vec<std::net::SocketAddr> =
                    reserve_ports(n)?.into_iter().map(|p| std::net::SocketAddr::from(([127, 0, 0, 1], p))).collect();
                Self { binds: a.clone(), send_to: a, shared: false }
            }
            MeshKind::Multicast => {
                let p = reserve_ports(1)?[0];
                Self {
                    binds: vec![std::net::SocketAddr::from(([0, 0, 0, 0], p)); n],
                    send_to: vec![std::net::SocketAddr::from(([239, 255, 42, 1], p))],
                    shared: true,
                }
            }
        })
    }
}

/// `--law`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Law {
    Stencil,
    PositionHold,
}

impl Law {
    fn toml(self) -> &'static str {
        match self {
            Law::Stencil => "stencil",
            Law::PositionHold => "position_hold",
        }
    }
}

/// The demo's wind when no `--sim-config` names one: the paper's synthetic turbulent field
/// (eqs. S1–S5) in SI, scaled from the paper's set-up: box ζ = 20 R_s, N_k = 200 modes down to
/// η = ζ/N_k, C = 0.5 m^(4/3) s⁻², λ re-drawn from N(1, 0.25) with the *accumulated* phase (U
/// continuous in time, as real wind is), and V₀ chosen so that the r.m.s. wind speed
/// √(V₀² Σ E(kₙ)Δkₙ) is `speed` m/s. The field's origin (a special point of the literal S2)
/// is put at the box corner, away from the swarm.
fn demo_wind(speed: f64, radius: f64, seed: u64) -> WindConfig {
    use crate::wind::synthetic::{delta_k, PhaseMode};
    use crate::wind::SyntheticParams;
    let zeta = 20.0 * radius;
    let base = SyntheticParams {
        v0: 1.0,
        c: 0.5,
        n_modes: 200,
        zeta,
        phase: PhaseMode::Accumulated,
        seed,
        offset: [zeta / 2.0, zeta / 2.0],
        ..SyntheticParams::default()
    };
    let k = base.wavenumbers();
    let variance: f64 = k.iter().zip(delta_k(&k)).map(|(k, dk)| base.c * k.powf(-5.0 / 3.0) * dk).sum();
    WindConfig::Synthetic { params: SyntheticParams { v0: speed / variance.sqrt(), ..base }, realisation: 0 }
}

/// Kills the children (by their ids) when the demo ends, however it ends.
struct Children(Vec<Child>);

impl Drop for Children {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn binaries() -> Result<(PathBuf, PathBuf)> {
    let me = std::env::current_exe().context("where is this executable?")?;
    let dir = me.parent().context("executable has no directory")?;
    let stencil = dir.join("stencil");
    if !stencil.exists() {
        bail!("{} not found: build both binaries with `cargo build --release --workspace`", stencil.display());
    }
    Ok((stencil, me))
}

/// `n` free loopback UDP ports *below* the kernel's ephemeral range: a port taken from that
/// range and released could be handed to another socket (a daemon's autopilot link binds an
/// ephemeral port) before its daemon binds it. Each is tested by binding it.
fn reserve_ports(n: usize) -> Result<Vec<u16>> {
    let range = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range").unwrap_or_default();
    let low: u16 = range.split_whitespace().next().and_then(|v| v.parse().ok()).unwrap_or(32768);
    let span = low.saturating_sub(20_000).max(1);
    // A different start per process, so that demos running side by side rarely meet.
    let mut p = 20_000 + (std::process::id() % span as u32) as u16;
    let mut out = Vec::with_capacity(n);
    for _ in 0..span {
        if out.len() == n {
            break;
        }
        if UdpSocket::bind(("127.0.0.1", p)).is_ok() {
            out.push(p);
        }
        p = if p + 1 >= low { 20_000 } else { p + 1 };
    }
    if out.len() < n {
        bail!("only {} free UDP ports between 20000 and {low}", out.len());
    }
    Ok(out)
}

/// The mesh's signing: the key file (relative to the swarm file) and the daemons' state folder.
pub struct Signing {
    pub key_file: PathBuf,
    pub state_dir: PathBuf,
}

/// The swarm file the daemons fly (a ring of `n` on loopback mesh ports).
pub fn swarm_toml(
    a: &Args,
    law: Law,
    mesh: &MeshPlan,
    signing: Option<&Signing>,
    origin: (f64, f64, f64),
    centre: [f64; 2],
) -> String {
    let peers: Vec<String> = mesh.send_to.iter().map(|p| format!("\"{p}\"")).collect();
    let signed =
        signing.map_or(String::new(), |s| format!("key_file = {:?}\nstate_dir = {:?}\n", s.key_file, s.state_dir));
    format!(
        r#"# Written by `stencil-sim demo`.
[swarm]
name = "demo-ring{n}"
model = "floppy"

[pattern]
shape = "ring"
bots = {n}
radius = {r}

[floppy]
h_x = {hf}

[rigid]
h_x = {hr}

[limits]
max_horizontal_accel = 3.0
max_vertical_accel = 2.0
altitude = {alt}
geofence_radius = 200.0

[mesh]
bind = "{bind0}"
send_to = [{peers}]
shared_port = {shared}
rate_hz = 20.0
stale_after_s = 0.5
{signed}
[control]
rate_hz = 50.0
mass_kg = 1.0
centre = [{c0}, {c1}]
law = "{law}"
damping = {{ floppy = {cf}, rigid = {cr} }}

[fcu]
link = "udpin:127.0.0.1:14540"
heartbeat_timeout_s = 3.0
swarm_origin = {{ lat = {lat}, lon = {lon}, alt = {halt} }}
"#,
        n = a.vehicles,
        r = a.radius,
        hf = a.h_floppy,
        hr = a.h_rigid,
        alt = a.altitude,
        bind0 = mesh.binds[0],
        shared = mesh.shared,
        peers = peers.join(", "),
        c0 = centre[0],
        c1 = centre[1],
        law = law.toml(),
        cf = a.damping_floppy,
        cr = a.damping_rigid,
        lat = origin.0,
        lon = origin.1,
        halt = origin.2,
    )
}

fn status(stencil: &Path, swarm: &Path) -> Vec<serde_json::Value> {
    let out = Command::new(stencil).args(["status", "--once", "--json", "--config"]).arg(swarm).output();
    out.ok().and_then(|o| serde_json::from_slice::<Vec<serde_json::Value>>(&o.stdout).ok()).unwrap_or_default()
}

fn count_phase(rows: &[serde_json::Value], phase: &str) -> usize {
    rows.iter().filter(|r| r["phase"] == phase).count()
}

/// A fresh swarm key from `stencil keygen` (the operator's tool), replacing an old demo's.
fn new_key(stencil: &Path, path: &Path) -> Result<()> {
    if path.exists() {
        std::fs::remove_file(path).with_context(|| format!("removing the old key {}", path.display()))?;
    }
    let o = Command::new(stencil).arg("keygen").arg("--out").arg(path).output()?;
    if !o.status.success() {
        bail!("stencil keygen failed: {}", String::from_utf8_lossy(&o.stderr).trim());
    }
    Ok(())
}

/// Runs `stencil swarm CMD` until every daemon accepts (the autopilots may not be ready yet).
fn swarm_cmd(stencil: &Path, swarm: &Path, cmd: &str, timeout: Duration) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let o = Command::new(stencil).args(["swarm", cmd, "--timeout", "2", "--config"]).arg(swarm).output()?;
        if o.status.success() {
            println!("  stencil swarm {cmd}: {}", String::from_utf8_lossy(&o.stdout).trim());
            return Ok(());
        }
        if t0.elapsed() > timeout {
            bail!("stencil swarm {cmd} failed: {}", String::from_utf8_lossy(&o.stderr).trim());
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

fn wait_phase(stencil: &Path, swarm: &Path, phase: &str, n: usize, timeout: Duration) -> Result<()> {
    let t0 = Instant::now();
    loop {
        let rows = status(stencil, swarm);
        let k = count_phase(&rows, phase);
        let xs: Vec<f64> = rows.iter().filter_map(|r| r["x"].as_f64()).collect();
        let x = xs.iter().sum::<f64>() / xs.len().max(1) as f64;
        println!("  [{:5.1} s] {k}/{n} {phase}   X (daemons' view) = {x:.4} m²", t0.elapsed().as_secs_f64());
        if k == n {
            return Ok(());
        }
        if t0.elapsed() > timeout {
            bail!("only {k} of {n} daemons reached {phase} in {timeout:?}");
        }
    }
}

/// Flies for `secs`, printing progress from the mesh every few seconds.
fn fly(stencil: &Path, swarm: &Path, secs: f64, n: usize) {
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < secs {
        let rows = status(stencil, swarm);
        let xs: Vec<f64> = rows.iter().filter_map(|r| r["x"].as_f64()).collect();
        let hold = rows.iter().filter(|r| r["holding"] == true).count();
        println!(
            "  [{:5.1} s] {}/{n} in formation, {hold} holding, X (daemons' view) = {:.4} m²",
            t0.elapsed().as_secs_f64(),
            count_phase(&rows, "formation"),
            xs.iter().sum::<f64>() / xs.len().max(1) as f64
        );
        std::thread::sleep(Duration::from_secs(2));
    }
}

/// The simulator's clock now (the last state line of the truth file).
fn truth_time(path: &Path) -> f64 {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    text.lines()
        .rev()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find_map(|v| (v["kind"] == "state").then(|| v["t"].as_f64()).flatten())
        .unwrap_or(0.0)
}

/// CPU seconds and resident memory of each child process, sampled at two moments.
#[derive(Clone, Debug, Default, serde::Serialize)]
struct ProcReport {
    /// Wall seconds between the two samples.
    wall_s: f64,
    /// Percent of one core per daemon over that time: mean and max.
    daemon_cpu_percent_mean: f64,
    daemon_cpu_percent_max: f64,
    /// Each daemon's, in slot order.
    daemon_cpu_percent: Vec<f64>,
    /// Resident memory per daemon at the end (VmRSS), MiB: mean and max.
    daemon_rss_mib_mean: f64,
    daemon_rss_mib_max: f64,
    /// The simulator (all vehicles), percent of one core.
    sim_cpu_percent: f64,
    /// Simulated seconds per wall second over the same time (1 = real time).
    sim_realtime_factor: f64,
}

fn cpu_of(children: &Children) -> Vec<Option<f64>> {
    children.0.iter().map(|c| super::procstat::cpu_seconds(&c.id().to_string())).collect()
}

fn proc_report(children: &Children, cpu0: &[Option<f64>], wall_s: f64, sim_s: f64) -> ProcReport {
    let cpu1 = cpu_of(children);
    let pct: Vec<f64> =
        cpu0.iter().zip(&cpu1).map(|(a, b)| b.zip(*a).map_or(f64::NAN, |(b, a)| 100.0 * (b - a) / wall_s)).collect();
    let rss: Vec<f64> = children.0[1..]
        .iter()
        .filter_map(|c| super::procstat::memory_bytes(&c.id().to_string(), "VmRSS"))
        .map(|b| b as f64 / (1024.0 * 1024.0))
        .collect();
    let daemons = &pct[1..];
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let max = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(*x));
    ProcReport {
        wall_s,
        daemon_cpu_percent_mean: mean(daemons),
        daemon_cpu_percent_max: max(daemons),
        daemon_cpu_percent: daemons.to_vec(),
        daemon_rss_mib_mean: mean(&rss),
        daemon_rss_mib_max: max(&rss),
        sim_cpu_percent: pct[0],
        sim_realtime_factor: sim_s / wall_s,
    }
}

/// What one flight left behind for judging.
struct Flown {
    /// Simulator times: formation reached, mode command, end of the flight.
    t_floppy: f64,
    t_switch: f64,
    t_end: f64,
    samples: Vec<judge::Sample>,
    stats: Vec<serde_json::Value>,
    mode_line: serde_json::Value,
    unix_switch: f64,
    landed: bool,
    procs: ProcReport,
    cfg: SimConfig,
}

/// Runs the simulator and N daemons flying `law`, the whole command sequence, into `out`. With
/// `until`, keeps flying after the rigid phase until the simulator's clock reaches it.
fn fly_swarm(a: &Args, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
    let (stencil, sim) = binaries()?;
    std::fs::create_dir_all(out)?;
    let truth = out.join("truth.jsonl");
    let mut cfg = match &a.sim_config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig { wind: demo_wind(a.speed, a.radius, a.wind_seed), ..Default::default() },
    };
    cfg.vehicles = a.vehicles;
    cfg.spacing = a.spacing;
    cfg.autopilot.flavour = a.autopilot;
    cfg.autopilot.readiness_delay = cfg.autopilot.readiness_delay.min(2.0);
    cfg.endpoints.onboard_bind = "127.0.0.1".into();
    cfg.endpoints.onboard_port = 0;
    cfg.endpoints.onboard_remote_port = 0;
    cfg.endpoints.gcs = false;
    cfg.truth.path = Some(truth.clone());
    cfg.truth.rate_hz = 10.0;
    cfg.validate()?;
    std::fs::write(out.join("sim.toml"), toml::to_string(&cfg)?)?;
    let home = cfg.autopilot.home;
    let n = a.vehicles;

    println!("flying {n} vehicles with {law:?} ({:?}), output in {}", a.autopilot, out.display());
    let mut children = Children(Vec::new());
    let mut simc = Command::new(&sim)
        .args(["run", "--config"])
        .arg(out.join("sim.toml"))
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(out.join("sim.log"))?)
        .spawn()
        .context("starting stencil-sim run")?;
    let stdout = simc.stdout.take().context("sim stdout")?;
    children.0.push(simc);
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
    // Mesh ports only now, while the simulator holds its own: a port reserved (and released)
    // earlier could be handed to one of the simulator's sockets.
    let mesh = MeshPlan::new(a.mesh, n)?;
    let swarm_path = out.join("swarm.toml");
    let signing = (!a.unsigned).then(|| Signing { key_file: "swarm.key".into(), state_dir: out.join("state") });
    if let Some(s) = &signing {
        new_key(&stencil, &out.join(&s.key_file))?;
    }
    let toml = swarm_toml(a, law, &mesh, signing.as_ref(), (home.lat, home.lon, home.alt), grid_centre(n, a.spacing));
    std::fs::write(&swarm_path, toml)?;
    let budget = 6.0 * a.duration + 300.0;
    for (i, p) in ports.iter().enumerate() {
        let c = Command::new(&stencil)
            .args(["daemon", "--slot", &i.to_string(), "--fcu-link", &format!("udpout:127.0.0.1:{p}")])
            .args(["--mesh-bind", &mesh.binds[i].to_string(), "--duration", &budget.to_string()])
            .arg("--stats")
            .arg(out.join(format!("stats-{i}.json")))
            .arg("--config")
            .arg(&swarm_path)
            .env("RUST_LOG", "info")
            .stderr(std::fs::File::create(out.join(format!("daemon-{i}.log")))?)
            .spawn()
            .context("starting stencil daemon")?;
        children.0.push(c);
    }
    println!("started {n} daemons; arming (waits for the autopilots' readiness)");
    swarm_cmd(&stencil, &swarm_path, "arm", Duration::from_secs(30))?;
    swarm_cmd(&stencil, &swarm_path, "takeoff", Duration::from_secs(10))?;
    wait_phase(&stencil, &swarm_path, "hovering", n, Duration::from_secs(40))?;
    swarm_cmd(&stencil, &swarm_path, "start", Duration::from_secs(10))?;
    wait_phase(&stencil, &swarm_path, "formation", n, Duration::from_secs(90))?;
    let t_floppy = truth_time(&truth);
    let (wall0, cpu0) = (Instant::now(), cpu_of(&children));
    println!("flying floppy (Model A) for {} s", a.duration);
    fly(&stencil, &swarm_path, a.duration, n);
    let t_switch = truth_time(&truth);
    let unix_switch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH)?.as_secs_f64();
    let o = Command::new(&stencil).args(["mode", "rigid", "--config"]).arg(&swarm_path).output()?;
    let mode_line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
    println!("  stencil mode rigid: {}", String::from_utf8_lossy(&o.stdout).trim());
    println!("flying rigid (Model B) for {} s", a.duration);
    fly(&stencil, &swarm_path, a.duration, n);
    if let Some(t) = until {
        let left = t - truth_time(&truth);
        if left > 0.0 {
            fly(&stencil, &swarm_path, left + 0.5, n);
        }
    }
    let t_end = truth_time(&truth);
    let procs = proc_report(&children, &cpu0, wall0.elapsed().as_secs_f64(), t_end - t_floppy);
    swarm_cmd(&stencil, &swarm_path, "land", Duration::from_secs(10))?;
    let landed = wait_phase(&stencil, &swarm_path, "idle", n, Duration::from_secs(60)).is_ok();
    std::thread::sleep(Duration::from_millis(1500));
    drop(children);
    let samples = judge::samples(&std::fs::read_to_string(&truth)?, n);
    let stats = (0..n)
        .filter_map(|i| std::fs::read_to_string(out.join(format!("stats-{i}.json"))).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect();
    Ok(Flown { t_floppy, t_switch, t_end, samples, stats, mode_line, unix_switch, landed, procs, cfg })
}

/// Start of the settled rigid window: 10 s after the switch, or half the rigid phase if shorter.
fn settle_from(f: &Flown) -> f64 {
    f.t_switch + (0.5 * (f.t_end - f.t_switch)).min(10.0)
}

/// The centre of the spawn grid (north, east), where the ring is flown.
fn grid_centre(n: usize, spacing: f64) -> [f64; 2] {
    let far = (0..n)
        .map(|i| crate::sim::world::spawn(i, n, spacing))
        .fold([0.0f64; 2], |m, p| [m[0].max(p.x), m[1].max(p.y)]);
    [far[0] / 2.0, far[1] / 2.0]
}

/// The fixed slot places in the swarm frame (ring around the grid centre).
fn slots(swarm: &stencil::formation::Swarm<2>, centre: [f64; 2]) -> Vec<stencil::formation::Point<2>> {
    let c = stencil::formation::Point::<2>::new(centre[0], centre[1]);
    swarm.formation(Model::Floppy).reference().iter().map(|r| r + c).collect()
}

fn sum_stat(stats: &[serde_json::Value], k: &str) -> u64 {
    stats.iter().filter_map(|s| s[k].as_u64()).sum()
}

/// Live sense-to-setpoint latency over all daemons: count, the median of the daemons' p50, the
/// worst daemon's p99 and max, µs.
fn latency_of(stats: &[serde_json::Value]) -> serde_json::Value {
    let l: Vec<&serde_json::Value> = stats.iter().map(|s| &s["sense_to_setpoint"]).collect();
    let mut p50: Vec<f64> = l.iter().filter_map(|v| v["p50_us"].as_f64()).collect();
    p50.sort_by(f64::total_cmp);
    let worst = |k: &str| l.iter().filter_map(|v| v[k].as_f64()).fold(0.0f64, f64::max);
    serde_json::json!({
        "count": l.iter().filter_map(|v| v["count"].as_u64()).sum::<u64>(),
        "p50_us_median_daemon": p50.get(p50.len() / 2).copied().unwrap_or(f64::NAN),
        "p99_us_worst_daemon": worst("p99_us"),
        "max_us_worst_daemon": worst("max_us"),
    })
}

pub fn main(a: Args) -> Result<()> {
    if a.vehicles < 5 {
        bail!("--vehicles must be at least 5 (a ring's Ω needs i±2)");
    }
    if !(a.spacing.is_finite() && a.spacing >= 0.0) {
        bail!("--spacing must be ≥ 0 m");
    }
    std::fs::create_dir_all(&a.out)?;
    let out = a.out.canonicalize()?;
    let n = a.vehicles;
    println!(
        "stencil-sim demo: {n} vehicles ({:?}), {:.2} m/s r.m.s. wind, R_s = {} m, h_X floppy {} rigid {} s⁻², law {:?}",
        a.autopilot, a.speed, a.radius, a.h_floppy, a.h_rigid, a.law
    );
    let f = fly_swarm(&a, a.law, &out, None)?;
    let (_, any) = SwarmFile::open(&out.join("swarm.toml"))?;
    let AnySwarm::D2(swarm) = any else { bail!("the demo flies a 2-D ring") };
    let slot_pts = slots(&swarm, grid_centre(n, a.spacing));

    // ---- judge from the ground truth
    let (floppy, sf) = judge::phase(&swarm, Model::Floppy, &slot_pts, &f.samples, f.t_floppy, f.t_switch);
    // The first second after the command is the switch itself; judge rigid flight after it.
    let (rigid, sr) = judge::phase(&swarm, Model::Rigid, &slot_pts, &f.samples, f.t_switch + 1.0, f.t_end);
    // And the rigid flight after the switch transient (the sheared floppy ring made round).
    let (settled, _) = judge::phase(&swarm, Model::Rigid, &slot_pts, &f.samples, settle_from(&f), f.t_end);
    // From the moment `stencil mode` first sent the command (it listens 0.7 s before, to learn
    // the current sequence number) to the last daemon's switch, on the wall clock.
    let unix_switch = f.mode_line["sent_unix"].as_f64().unwrap_or(f.unix_switch);
    let switch_times: Vec<f64> = f
        .stats
        .iter()
        .filter_map(|s| {
            s["model_switches_unix"].as_array()?.iter().filter_map(|e| e[1].as_f64()).find(|t| *t >= unix_switch - 0.05)
        })
        .collect();
    let mode_switch_s =
        (switch_times.len() == n).then(|| switch_times.iter().fold(0.0f64, |m, t| m.max(t - unix_switch).max(0.0)));
    let accel_mean = (floppy.accel_mean * floppy.samples as f64 + rigid.accel_mean * rigid.samples as f64)
        / (floppy.samples + rigid.samples).max(1) as f64;
    let sum = |k: &str| sum_stat(&f.stats, k);
    let summary = serde_json::json!({
        "vehicles": n,
        "autopilot": format!("{:?}", a.autopilot),
        "law": a.law.toml(),
        "wind": f.cfg.wind,
        "radius_m": a.radius,
        "h_x": { "floppy": a.h_floppy, "rigid": a.h_rigid },
        "damping": { "floppy": a.damping_floppy, "rigid": a.damping_rigid },
        "phases": { "floppy": floppy, "rigid": rigid, "rigid_settled": settled },
        "x_mean": { "floppy": floppy.x_mean, "rigid": rigid.x_mean },
        "x_max": { "floppy": floppy.x_max, "rigid": rigid.x_max },
        "tangles": floppy.tangles + rigid.tangles,
        "mode_switch_s": mode_switch_s,
        "mode_command": f.mode_line,
        "accel_mean": accel_mean,
        "accel_max": floppy.accel_max.max(rigid.accel_max),
        "setpoints_clamped": sum("setpoints_clamped"),
        "setpoints_sent": sum("setpoints_sent"),
        "hold_ticks": sum("hold_ticks"),
        "stale_neighbour_events": sum("stale_neighbour_events"),
        "mesh_unknown_system": sum("mesh_unknown_system"),
        "mesh_malformed": sum("mesh_malformed"),
        "sense_to_setpoint": latency_of(&f.stats),
        "processes": f.procs,
        "landed": f.landed,
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    pictures(&out, &f, (sf, sr))?;

    // ---- the verdict
    let switch_ok = mode_switch_s.is_some_and(|s| s <= 1.0);
    let ok = floppy.tangles + rigid.tangles == 0 && switch_ok && f.landed;
    println!("\n================ stencil-sim demo: verdict ================");
    println!("vehicles {n}, law {:?}, wind {:.2} m/s r.m.s., judged from the simulator's ground truth", a.law, a.speed);
    print_phases(&[("A", &floppy), ("B", &rigid), ("B settled", &settled)]);
    println!("mode switch: all {n} rigid within {:?} s of `stencil mode rigid` (target ≤ 1 s)", mode_switch_s);
    println!(
        "setpoints clamped {} of {}, stale-neighbour events {}, landed: {}",
        sum("setpoints_clamped"),
        sum("setpoints_sent"),
        sum("stale_neighbour_events"),
        f.landed
    );
    let l = &summary["sense_to_setpoint"];
    println!(
        "sense-to-setpoint: p50 {:.0} µs (median daemon), p99 {:.0} µs (worst daemon); CPU per daemon {:.2} % mean, {:.2} % max; RSS {:.1} MiB max; simulator real-time factor {:.4}",
        l["p50_us_median_daemon"].as_f64().unwrap_or(f64::NAN),
        l["p99_us_worst_daemon"].as_f64().unwrap_or(f64::NAN),
        f.procs.daemon_cpu_percent_mean,
        f.procs.daemon_cpu_percent_max,
        f.procs.daemon_rss_mib_max,
        f.procs.sim_realtime_factor
    );
    println!("files: summary.json trajectories.svg ring.svg x_t.svg truth.jsonl daemon-*.log in {}", out.display());
    let mut ok_all = ok;
    if a.compare {
        ok_all &= compare(&a, &out, &swarm, &slot_pts, &f, [&floppy, &rigid, &settled])?;
    }
    println!("VERDICT: {}", if ok_all { "PASS — the ring held in both modes" } else { "FAIL — see above" });
    if !ok_all {
        bail!("demo verdict: FAIL");
    }
    Ok(())
}

fn print_phases(rows: &[(&str, &judge::PhaseStats)]) {
    println!(
        "phase            model   samples   X mean (m²)   X max (m²)  tangles  |a| mean  |a| max (m/s²)  |a·v| (W/kg)  slot r.m.s. (m)"
    );
    for (name, p) in rows {
        println!(
            "{:<16} {:<7} {:>7}   {:>11.5}   {:>10.5}  {:>7}  {:>8.3}  {:>7.3}         {:>8.3}      {:>8.2}",
            name, p.model, p.samples, p.x_mean, p.x_max, p.tangles, p.accel_mean, p.accel_max, p.power_mean, p.slot_rms
        );
    }
}

/// Flies the baseline (position hold) in the same wind, judges it over the Stencil flight's own
/// time windows, writes `comparison.json`. True when the baseline flew without tangles.
fn compare(
    a: &Args,
    out: &Path,
    swarm: &stencil::formation::Swarm<2>,
    slot_pts: &[stencil::formation::Point<2>],
    f: &Flown,
    stencil_phases: [&judge::PhaseStats; 3],
) -> Result<bool> {
    println!("\n---- the same swarm in the same wind with per-drone position hold");
    let h = fly_swarm(a, Law::PositionHold, &out.join("position-hold"), Some(f.t_end))?;
    let hold_formation = h.t_floppy;
    let w0 = f.t_floppy.max(hold_formation);
    let (hf, _) = judge::phase(swarm, Model::Floppy, slot_pts, &h.samples, w0, f.t_switch);
    let (hr, _) = judge::phase(swarm, Model::Rigid, slot_pts, &h.samples, f.t_switch + 1.0, f.t_end);
    let (hs, _) = judge::phase(swarm, Model::Rigid, slot_pts, &h.samples, settle_from(f), f.t_end);
    let cmp = serde_json::json!({
        "note": "Both flights judged from the simulator's ground truth over the same simulator-time windows (the same wind). X of both models, r.m.s. distance from the fixed slots, and the horizontal thrust effort.",
        "windows": { "floppy": [w0, f.t_switch], "rigid": [f.t_switch + 1.0, f.t_end], "rigid_settled": [settle_from(f), f.t_end] },
        "stencil": { "floppy": stencil_phases[0], "rigid": stencil_phases[1], "rigid_settled": stencil_phases[2] },
        "position_hold": { "floppy_window": hf, "rigid_window": hr, "rigid_settled_window": hs },
        "position_hold_processes": h.procs,
        "position_hold_landed": h.landed,
    });
    std::fs::write(out.join("comparison.json"), serde_json::to_string_pretty(&cmp)?)?;
    println!("\n================ Stencil against per-drone position hold ================");
    println!(
        "window [{w0:.1}, {:.1}] s (floppy) and [{:.1}, {:.1}] s (rigid), the same wind",
        f.t_switch,
        f.t_switch + 1.0,
        f.t_end
    );
    println!("X columns are X of the model in the row's label (A: Model A's measure, B: Model B's).");
    print_phases(&[
        ("Stencil", stencil_phases[0]),
        ("hold", &hf),
        ("Stencil", stencil_phases[1]),
        ("hold", &hr),
        ("Stencil settled", stencil_phases[2]),
        ("hold", &hs),
    ]);
    println!("written: {}", out.join("comparison.json").display());
    Ok(hf.tangles + hr.tangles == 0 && h.landed)
}

/// X(t) of a phase: (simulator time, X).
type XSeries = Vec<(f64, f64)>;

fn pictures(out: &Path, f: &Flown, (sf, sr): (XSeries, XSeries)) -> Result<()> {
    let flown: Vec<judge::Sample> = f.samples.iter().filter(|s| s.t >= f.t_floppy && s.t <= f.t_end).cloned().collect();
    let mut wind = crate::sim::world::wind_field(&f.cfg.wind).map_err(anyhow::Error::msg)?;
    wind.advance(f.t_end);
    let at = |t: f64| f.samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()));
    let snaps: Vec<(String, &judge::Sample)> = [
        ("floppy start", f.t_floppy),
        ("before switch", f.t_switch),
        ("rigid +5 s", f.t_switch + 5.0),
        ("rigid end", f.t_end),
    ]
    .iter()
    .filter_map(|(l, t)| at(*t).map(|s| (format!("{l} (t = {:.0} s)", s.t), s)))
    .collect();
    let pics = [
        plots::trajectories(&out.join("trajectories.svg"), &flown, wind.as_ref()),
        plots::snapshots(&out.join("ring.svg"), &snaps),
        plots::x_of_t(&out.join("x_t.svg"), &[("floppy".into(), sf), ("rigid".into(), sr)], Some(f.t_switch)),
    ];
    for p in pics {
        if let Err(e) = p {
            eprintln!("picture failed: {e}");
        }
    }
    Ok(())
}
