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
    #[arg(long, default_value_t = -0.15, allow_hyphen_values = true)]
    pub h_floppy: f64,
    /// h_X of Model B (rigid), per unit mass, s⁻².
    #[arg(long, default_value_t = -0.1, allow_hyphen_values = true)]
    pub h_rigid: f64,
    /// Formation altitude, m.
    #[arg(long, default_value_t = 10.0)]
    pub altitude: f64,
}

/// The demo's wind when no `--sim-config` names one: the paper's synthetic turbulent field
/// (eqs. S1–S5) in SI, scaled from the paper's set-up: box ζ = 20 R_s, N_k = 200 modes down to
/// η = ζ/N_k, C = 0.5 m^(4/3) s⁻², λ re-drawn from N(1, 0.25) with the *accumulated* phase (U
/// continuous in time, as real wind is), and V₀ chosen so that the r.m.s. wind speed
/// √(V₀² Σ E(kₙ)Δkₙ) is `speed` m/s. The field's origin (a special point of the literal S2)
/// is put at the box corner, away from the swarm.
fn demo_wind(speed: f64, radius: f64) -> WindConfig {
    use crate::wind::synthetic::{delta_k, PhaseMode};
    use crate::wind::SyntheticParams;
    let zeta = 20.0 * radius;
    let base = SyntheticParams {
        v0: 1.0,
        c: 0.5,
        n_modes: 200,
        zeta,
        phase: PhaseMode::Accumulated,
        seed: 2026,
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

/// `n` free loopback UDP ports (bound to port 0, then released).
fn reserve_ports(n: usize) -> Result<Vec<u16>> {
    let socks: Vec<UdpSocket> = (0..n).map(|_| UdpSocket::bind("127.0.0.1:0")).collect::<Result<_, _>>()?;
    Ok(socks.iter().map(|s| s.local_addr().map(|a| a.port())).collect::<Result<_, _>>()?)
}

/// The swarm file the daemons fly (a ring of `n` on loopback mesh ports).
pub fn swarm_toml(a: &Args, mesh_ports: &[u16], origin: (f64, f64, f64)) -> String {
    let peers: Vec<String> = mesh_ports.iter().map(|p| format!("\"127.0.0.1:{p}\"")).collect();
    let centre = 0.0;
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
bind = "127.0.0.1:{p0}"
send_to = [{peers}]
rate_hz = 20.0
stale_after_s = 0.5

[control]
rate_hz = 50.0
mass_kg = 1.0
centre = [{centre}, {centre}]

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
        p0 = mesh_ports[0],
        peers = peers.join(", "),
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

pub fn main(a: Args) -> Result<()> {
    if a.vehicles < 5 {
        bail!("--vehicles must be at least 5 (a ring's Ω needs i±2)");
    }
    let (stencil, sim) = binaries()?;
    std::fs::create_dir_all(&a.out)?;
    let out = a.out.canonicalize()?;
    let truth = out.join("truth.jsonl");
    let mut cfg = match &a.sim_config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig { wind: demo_wind(a.speed, a.radius), ..Default::default() },
    };
    cfg.vehicles = a.vehicles;
    // WORKAROUND (simulator): `stencil-sim run` flies LOCAL_NED position setpoints relative to
    // home while it reports LOCAL_POSITION_NED relative to each spawn point; with every vehicle
    // spawned at home the two agree. The daemons still place each local frame by HOME_POSITION.
    cfg.spacing = 0.0;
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
    let mesh_ports = reserve_ports(a.vehicles)?;
    let swarm_path = out.join("swarm.toml");
    std::fs::write(&swarm_path, swarm_toml(&a, &mesh_ports, (home.lat, home.lon, home.alt)))?;
    let (file, any) = SwarmFile::open(&swarm_path)?;
    let AnySwarm::D2(swarm) = any else { bail!("the demo flies a 2-D ring") };
    let n = a.vehicles;

    println!(
        "stencil-sim demo: {n} vehicles ({:?}), wind {:?}, R_s = {} m, h_X floppy {} rigid {} s⁻²",
        a.autopilot, cfg.wind, a.radius, a.h_floppy, a.h_rigid
    );
    println!("  output in {}", out.display());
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
    let budget = 4.0 * a.duration + 240.0;
    for (i, p) in ports.iter().enumerate() {
        let c = Command::new(&stencil)
            .args(["daemon", "--slot", &i.to_string(), "--fcu-link", &format!("udpout:127.0.0.1:{p}")])
            .args(["--mesh-bind", &format!("127.0.0.1:{}", mesh_ports[i]), "--duration", &budget.to_string()])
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
    wait_phase(&stencil, &swarm_path, "formation", n, Duration::from_secs(60))?;
    let t_floppy = truth_time(&truth);
    println!("flying floppy (Model A) for {} s", a.duration);
    fly(&stencil, &swarm_path, a.duration, n);
    let t_switch = truth_time(&truth);
    let unix_switch = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH)?.as_secs_f64();
    let o = Command::new(&stencil).args(["mode", "rigid", "--config"]).arg(&swarm_path).output()?;
    let mode_line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
    println!("  stencil mode rigid: {}", String::from_utf8_lossy(&o.stdout).trim());
    println!("flying rigid (Model B) for {} s", a.duration);
    fly(&stencil, &swarm_path, a.duration, n);
    let t_end = truth_time(&truth);
    swarm_cmd(&stencil, &swarm_path, "land", Duration::from_secs(10))?;
    let landed = wait_phase(&stencil, &swarm_path, "idle", n, Duration::from_secs(60)).is_ok();
    std::thread::sleep(Duration::from_millis(1500));
    drop(children);

    // ---- judge from the ground truth
    let text = std::fs::read_to_string(&truth)?;
    let samples = judge::samples(&text, n);
    let (floppy, sf) = judge::phase(&swarm, Model::Floppy, &samples, t_floppy, t_switch);
    // The first second after the command is the switch itself; judge rigid flight after it.
    let (rigid, sr) = judge::phase(&swarm, Model::Rigid, &samples, t_switch + 1.0, t_end);
    let stats: Vec<serde_json::Value> = (0..n)
        .filter_map(|i| std::fs::read_to_string(out.join(format!("stats-{i}.json"))).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect();
    let sum = |k: &str| stats.iter().filter_map(|s| s[k].as_u64()).sum::<u64>();
    // From the moment `stencil mode` first sent the command (it listens 0.7 s before, to learn
    // the current sequence number) to the last daemon's switch, on the wall clock.
    let unix_switch = mode_line["sent_unix"].as_f64().unwrap_or(unix_switch);
    let switch_times: Vec<f64> = stats
        .iter()
        .filter_map(|s| {
            s["model_switches_unix"].as_array()?.iter().filter_map(|e| e[1].as_f64()).find(|t| *t >= unix_switch - 0.05)
        })
        .collect();
    let mode_switch_s =
        (switch_times.len() == n).then(|| switch_times.iter().fold(0.0f64, |m, t| m.max(t - unix_switch).max(0.0)));
    let accel_mean = (floppy.accel_mean * floppy.samples as f64 + rigid.accel_mean * rigid.samples as f64)
        / (floppy.samples + rigid.samples).max(1) as f64;
    let summary = serde_json::json!({
        "vehicles": n,
        "autopilot": format!("{:?}", a.autopilot),
        "wind": cfg.wind,
        "radius_m": a.radius,
        "h_x": { "floppy": a.h_floppy, "rigid": a.h_rigid },
        "phases": { "floppy": floppy, "rigid": rigid },
        "x_mean": { "floppy": floppy.x_mean, "rigid": rigid.x_mean },
        "x_max": { "floppy": floppy.x_max, "rigid": rigid.x_max },
        "tangles": floppy.tangles + rigid.tangles,
        "mode_switch_s": mode_switch_s,
        "mode_command": mode_line,
        "accel_mean": accel_mean,
        "accel_max": floppy.accel_max.max(rigid.accel_max),
        "setpoints_clamped": sum("setpoints_clamped"),
        "setpoints_sent": sum("setpoints_sent"),
        "hold_ticks": sum("hold_ticks"),
        "stale_neighbour_events": sum("stale_neighbour_events"),
        "mesh_unknown_system": sum("mesh_unknown_system"),
        "mesh_malformed": sum("mesh_malformed"),
        "landed": landed,
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;

    let flown: Vec<judge::Sample> = samples.iter().filter(|s| s.t >= t_floppy && s.t <= t_end).cloned().collect();
    let mut wind = crate::sim::world::wind_field(&cfg.wind).map_err(anyhow::Error::msg)?;
    wind.advance(t_end);
    let pics = [
        plots::trajectories(&out.join("trajectories.svg"), &flown, wind.as_ref()),
        {
            let at = |t: f64| samples.iter().min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()));
            let snaps: Vec<(String, &judge::Sample)> = [
                ("floppy start", t_floppy),
                ("before switch", t_switch),
                ("rigid +5 s", t_switch + 5.0),
                ("rigid end", t_end),
            ]
            .iter()
            .filter_map(|(l, t)| at(*t).map(|s| (format!("{l} (t = {:.0} s)", s.t), s)))
            .collect();
            plots::snapshots(&out.join("ring.svg"), &snaps)
        },
        plots::x_of_t(&out.join("x_t.svg"), &[("floppy".into(), sf), ("rigid".into(), sr)], Some(t_switch)),
    ];
    for p in pics {
        if let Err(e) = p {
            eprintln!("picture failed: {e}");
        }
    }
    let _ = file;

    // ---- the verdict
    let switch_ok = mode_switch_s.is_some_and(|s| s <= 1.0);
    let ok = floppy.tangles + rigid.tangles == 0 && switch_ok && landed;
    println!("\n================ stencil-sim demo: verdict ================");
    println!("vehicles {n}, wind {:?}, judged from the simulator's ground truth", cfg.wind);
    println!("phase    model   samples   X mean (m²)   X max (m²)  tangles  |a| mean  |a| max (m/s²)");
    for p in [&floppy, &rigid] {
        println!(
            "{:<8} {:<7} {:>7}   {:>11.5}   {:>10.5}  {:>7}  {:>8.3}  {:>7.3}",
            if p.model == "floppy" { "A" } else { "B" },
            p.model,
            p.samples,
            p.x_mean,
            p.x_max,
            p.tangles,
            p.accel_mean,
            p.accel_max
        );
    }
    println!("mode switch: all {n} rigid within {:?} s of `stencil mode rigid` (target ≤ 1 s)", mode_switch_s);
    println!(
        "setpoints clamped {} of {}, stale-neighbour events {}, landed: {landed}",
        sum("setpoints_clamped"),
        sum("setpoints_sent"),
        sum("stale_neighbour_events")
    );
    println!("files: summary.json trajectories.svg ring.svg x_t.svg truth.jsonl daemon-*.log in {}", out.display());
    println!("VERDICT: {}", if ok { "PASS — the ring held in both modes" } else { "FAIL — see above" });
    if !ok {
        bail!("demo verdict: FAIL");
    }
    Ok(())
}
