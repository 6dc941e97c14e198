//! One campaign flight over processes: the backend's physics and autopilots, N `stencil
//! daemon`s, the ground's recorder, and the operator's sequence through the real ground tools
//! (`stencil swarm arm | takeoff | start`, floppy, `stencil mode rigid`, rigid, on to `until`,
//! `stencil swarm land`), as the demo flies it ([`crate::demo::ground`],
//! [`crate::demo::processes`]). Leaves `flight.json` last: a folder with one is finished.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use super::backend::{Setup, Simulator, Started};
use super::plan::{Config, Job, Milestones};
use super::summary::{Cost, FlightRecord};
use super::CampaignError;
use crate::demo::flight::truth_time;
use crate::demo::ground::{fly, start_recorder, swarm_cmd, swarm_cmd_without};
use crate::demo::processes::{binaries, cpu_of, output, reserve_ports, Children};
use crate::demo::sim_config::grid_centre;
use crate::demo::swarm_file::{swarm_file, write, MeshPlan};
use crate::demo::{Law, Options};

/// Spawn grid spacing of every backend, m.
pub const SPACING_M: f64 = 5.0;

/// Seconds the autopilots get to become ready to arm (real ArduCopter's EKF: ~40 s).
const ARM_WITHIN_S: f64 = 180.0;

/// The demo's options for the campaign's ring and gains (the swarm file is the demo's).
pub fn demo_options(c: &Config) -> Options {
    Options {
        vehicles: c.vehicles,
        radius: c.radius_m,
        h_floppy: c.h_floppy,
        h_rigid: c.h_rigid,
        damping_floppy: c.damping_per_s,
        damping_rigid: c.damping_per_s,
        affine_c: c.affine_damping_per_s,
        altitude: c.altitude_m,
        spacing: SPACING_M,
        unsigned: true,
        duration: c.floppy_s,
        rigid_duration: Some(c.rigid_s),
        ..Options::default()
    }
}

/// The wind of `job`: the regime map's field at the job's point and seed.
pub fn wind_of(c: &Config, job: &Job) -> crate::sim::config::WindConfig {
    crate::regime::wind::field(job.point.wind_rms_m_s, job.point.l_over_r * c.radius_m, c.radius_m, job.seed)
}

/// Flies `law` for `job` into `dir` on `sim`; with `until`, on until the world's clock reaches
/// it (the hold flight covers Stencil's windows). Writes and returns the flight's record.
pub fn fly_one(
    c: &Config,
    job: &Job,
    law: Law,
    dir: &Path,
    until: Option<f64>,
    sim: &dyn Simulator,
) -> Result<FlightRecord, CampaignError> {
    let (stencil, sim_bin) = binaries()?;
    std::fs::create_dir_all(dir)
        .map_err(|e| CampaignError::Io { what: format!("creating {}", dir.display()), source: e })?;
    let n = c.vehicles;
    let mut children = Children::default();
    // The firmware's links and the mesh: one reservation, so that no port is in both.
    let ports = reserve_ports(2 * n)?;
    let (link_ports, mesh_ports) = ports.split_at(n);
    let wind = wind_of(c, job);
    let setup = Setup { dir, vehicles: n, spacing: SPACING_M, wind, seed: job.seed, sim: &sim_bin, link_ports };
    let started = sim.start(&setup, &mut children)?;
    let swarm = dir.join("swarm.toml");
    start_daemons(c, law, dir, (&started, mesh_ports), &stencil, until, &mut children)?;
    let recorder = start_recorder(&stencil, None, dir)?;
    let truth = dir.join("truth.jsonl");
    arm(&stencil, &swarm)?;
    swarm_cmd(&stencil, &swarm, "takeoff", Duration::from_secs(60))?;
    swarm_cmd(&stencil, &swarm, "start", Duration::from_secs(120))?;
    let t_floppy = truth_time(&truth);
    let (wall0, cpu0) = (Instant::now(), cpu_of(&children));
    println!("  {law:?}: floppy (Model A) for {} s from t = {t_floppy:.1} s", c.floppy_s);
    fly(&stencil, &swarm, c.floppy_s, n, |_| {});
    let t_switch = truth_time(&truth);
    let mut mode = Command::new(&stencil);
    mode.args(["mode", "rigid", "--config"]).arg(&swarm);
    let o = output(mode).map_err(|e| CampaignError::Io { what: "stencil mode rigid".into(), source: e })?;
    println!("  stencil mode rigid: {}", String::from_utf8_lossy(&o.stdout).trim());
    fly(&stencil, &swarm, c.rigid_s, n, |_| {});
    if let Some(t) = until {
        let left = t - truth_time(&truth);
        if left > 0.0 {
            fly(&stencil, &swarm, left + 0.5, n, |_| {});
        }
    }
    let t_end = truth_time(&truth);
    let cost = cost(&children, &cpu0, &started, wall0.elapsed().as_secs_f64(), t_end - t_floppy);
    let landed = swarm_cmd_without(&stencil, &swarm, "land", Duration::from_secs(90), &[]).unwrap_or_else(|e| {
        println!("  {e:#}");
        false
    });
    std::thread::sleep(Duration::from_millis(1500));
    drop(children);
    drop(recorder);
    let record = FlightRecord {
        law: law.toml().into(),
        milestones: Milestones { t_floppy, t_switch, t_end },
        clamped: clamped(dir, n),
        landed,
        cost,
    };
    let path = dir.join("flight.json");
    std::fs::write(&path, serde_json::to_string_pretty(&record)?)
        .map_err(|e| CampaignError::Io { what: format!("writing {}", path.display()), source: e })?;
    Ok(record)
}

/// Writes the swarm file (the demo's, on a fresh loopback mesh) and starts one daemon per
/// vehicle on its autopilot link.
fn start_daemons(
    c: &Config,
    law: Law,
    dir: &Path,
    (started, mesh_ports): (&Started, &[u16]),
    stencil: &Path,
    until: Option<f64>,
    children: &mut Children,
) -> Result<(), CampaignError> {
    let n = c.vehicles;
    let binds: Vec<std::net::SocketAddr> =
        mesh_ports.iter().map(|p| std::net::SocketAddr::from(([127, 0, 0, 1], *p))).collect();
    let mesh = MeshPlan { binds: binds.clone(), send_to: binds, shared: false };
    let swarm = dir.join("swarm.toml");
    write(&swarm_file(&demo_options(c), law, &mesh, None, started.origin, grid_centre(n, SPACING_M)), &swarm)?;
    let budget = ARM_WITHIN_S + 300.0 + c.floppy_s + c.rigid_s + until.unwrap_or(0.0);
    for (i, link) in started.links.iter().enumerate() {
        let log = dir.join(format!("daemon-{i}.log"));
        let log = std::fs::File::create(&log)
            .map_err(|e| CampaignError::Io { what: format!("creating {}", log.display()), source: e })?;
        let mut cmd = Command::new(stencil);
        cmd.args(["daemon", "--slot", &i.to_string(), "--fcu-link", link])
            .args(["--mesh-bind", &mesh.binds[i].to_string(), "--duration", &budget.to_string()])
            .arg("--stats")
            .arg(dir.join(format!("stats-{i}.json")))
            .arg("--config")
            .arg(&swarm)
            .env("RUST_LOG", "info")
            .stderr(log);
        children.spawn(cmd, "stencil daemon")?;
    }
    Ok(())
}

/// `stencil swarm arm`, retried until every autopilot is ready (real firmware's estimators
/// take tens of seconds after boot; the tool refuses until then).
fn arm(stencil: &Path, swarm: &Path) -> Result<(), CampaignError> {
    let t0 = Instant::now();
    loop {
        match swarm_cmd(stencil, swarm, "arm", Duration::from_secs(20)) {
            Ok(()) => return Ok(()),
            Err(e) if t0.elapsed().as_secs_f64() < ARM_WITHIN_S => {
                println!("  not armed yet ({e:#}); retrying");
                std::thread::sleep(Duration::from_secs(3));
            }
            Err(e) => return Err(CampaignError::Flight(format!("not armed within {ARM_WITHIN_S} s: {e:#}"))),
        }
    }
}

/// Percent of one core since `cpu0`: the physics (child 0), per vehicle its firmware (the next
/// `firmware_processes`) and its daemon (the rest).
fn cost(children: &Children, cpu0: &[Option<f64>], started: &Started, wall_s: f64, sim_s: f64) -> Cost {
    let cpu1 = cpu_of(children);
    let pct: Vec<f64> =
        cpu0.iter().zip(&cpu1).map(|(a, b)| b.zip(*a).map_or(f64::NAN, |(b, a)| 100.0 * (b - a) / wall_s)).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let k = started.firmware_processes;
    Cost {
        wall_s,
        sim_s,
        physics_cpu_percent: pct.first().copied().unwrap_or(f64::NAN),
        firmware_cpu_percent: if k == 0 { 0.0 } else { mean(&pct[1..=k]) },
        daemon_cpu_percent: mean(&pct[1 + k..]),
    }
}

/// Share of the daemons' setpoints clamped to the limits (their stats files in `dir`).
fn clamped(dir: &Path, n: usize) -> f64 {
    let stats: Vec<serde_json::Value> = (0..n)
        .filter_map(|i| std::fs::read_to_string(dir.join(format!("stats-{i}.json"))).ok())
        .filter_map(|t| serde_json::from_str(&t).ok())
        .collect();
    let sum = |k: &str| stats.iter().filter_map(|s| s[k].as_f64()).sum::<f64>();
    sum("setpoints_clamped") / sum("setpoints_sent").max(1.0)
}
