//! `stencil-sim demo`: the localhost swarm demo. Starts `stencil-sim run` with N vehicles in
//! wind, N `stencil daemon` processes on loopback, and flies the whole sequence through the
//! real command-line tools (`stencil swarm arm|takeoff|start|land`, `stencil mode rigid`):
//! floppy, then rigid, then land. Judged from the simulator's ground truth; writes
//! `summary.json` and SVG pictures to `--out`.

pub(crate) mod flight;
mod ground;
pub mod in_process;
pub(crate) mod judge;
mod plots;
mod probe;
pub mod probe_flight;
mod processes;
mod relay;
mod report;
mod swarm_file;
mod wind;

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use stencil::config::{AnySwarm, ControlLaw, SwarmFile};
use stencil::formation::Model;

use crate::autopilot::Flavour;
use flight::{fly_swarm, grid_centre, Flown};
use report::{latency_of, print_phases, sum_stat};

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
    /// Serve the live view (`stencil view`, with the simulator's true vorticity under the
    /// swarm) on 127.0.0.1:PORT (default 8080) and print its URL (docs/view.md).
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8080")]
    pub view: Option<u16>,
    /// Kill this many daemons (slots 1…K, SIGKILL) a third into the floppy phase: their
    /// vehicles hover where they were; the survivors re-slot and keep clear of them.
    #[arg(long, default_value_t = 0)]
    pub kill_daemons: usize,
    /// Seconds flown rigid (default: `--duration`).
    #[arg(long)]
    pub rigid_duration: Option<f64>,
    /// Model A's hold on the ring's affine mode: stiffness, s⁻² (`control.affine_hold`).
    #[arg(long, default_value_t = 0.01)]
    pub affine_k: f64,
    /// … and damping of the affine velocity field, s⁻¹.
    #[arg(long, default_value_t = 0.3)]
    pub affine_c: f64,
    /// Drop each daemon → daemon mesh datagram with this probability (0 … 1), independently
    /// per copy, in a relay between the daemons (`--mesh fanout`; ground tools are not relayed).
    #[arg(long, default_value_t = 0.0)]
    pub mesh_loss: f64,
    /// Delay each relayed copy by a uniform random time in [0, S] s (copies may be reordered).
    #[arg(long, default_value_t = 0.0)]
    pub mesh_delay: f64,
    /// Seed of the relay's loss and delay draws (the same seed, the same fates).
    #[arg(long, default_value_t = 1)]
    pub mesh_seed: u64,
    /// Give every vehicle a GCS link (its autopilot's second MAVLink link, as PX4 SITL's)
    /// streaming to 127.0.0.1:`--gcs-port`, so QGroundControl or MAVProxy on this host can
    /// watch the demo, see every daemon (component 191, routed by the autopilots) and command
    /// the swarm through an autopilot (configs/qgc/MavlinkActions.json; docs/deploy.md).
    #[arg(long)]
    pub gcs: bool,
    /// Where the GCS links stream (QGroundControl and MAVProxy listen on 14550).
    #[arg(long, default_value_t = 14550, requires = "gcs")]
    pub gcs_port: u16,
    /// Fly in this process on the simulator's clock, as fast as the machine goes: the real
    /// daemon cores and autopilot emulation joined by in-memory links (signed mesh frames),
    /// the ground's commands scripted (docs/firmware-sim.md, "In-process flights").
    #[arg(long)]
    pub in_process: bool,
    /// With --in-process: simulator seconds before the ground's first command (to line the
    /// flight's phases up in time with a real-time one, whose tools start later).
    #[arg(long, default_value_t = 0.0)]
    pub start_after: f64,
    /// Report at this rate (Hz) to the peers a daemon does not need at the full 20 Hz: its
    /// stencil support and near vehicles ask for every report (`mesh.far`, docs/protocol.md;
    /// fan-out only). For large swarms: a report's sends grow with N, not N².
    #[arg(long, value_name = "HZ")]
    pub mesh_far_rate: Option<f64>,
    /// Fly the probe flight: 24 drones, R_s = 12 m, 10 s floppy, 300 s rigid where those flags
    /// are left at their defaults (docs/view.md, "A probe flight").
    #[arg(long)]
    pub probe: bool,
    /// With --in-process: the probe's A_sat from a calibration flight (S_U = S_F/(A_sat γ²)).
    #[arg(long)]
    pub probe_a_sat: Option<f64>,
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

impl From<Law> for ControlLaw {
    fn from(l: Law) -> Self {
        match l {
            Law::Stencil => ControlLaw::Stencil,
            Law::PositionHold => ControlLaw::PositionHold,
        }
    }
}

/// One flight of `law`: over sockets (child processes) or `--in-process`.
fn fly(a: &Args, law: Law, out: &Path, until: Option<f64>) -> Result<Flown> {
    if a.in_process {
        in_process::fly_in_process(a, law, out, until)
    } else {
        fly_swarm(a, law, out, until)
    }
}

/// Start of the settled rigid window: 10 s after the switch, or half the rigid phase if shorter.
fn settle_from(f: &Flown) -> f64 {
    f.t_switch + (0.5 * (f.t_end - f.t_switch)).min(10.0)
}

/// The fixed slot places in the swarm frame (ring around the grid centre).
fn slots(swarm: &stencil::formation::Swarm<2>, centre: [f64; 2]) -> Vec<stencil::formation::Point<2>> {
    let c = stencil::formation::Point::<2>::new(centre[0], centre[1]);
    swarm.formation(Model::Floppy).reference().iter().map(|r| r + c).collect()
}

pub fn main(mut a: Args) -> Result<()> {
    if a.probe {
        probe_flight::apply(&mut a);
    }
    if !(5..=254).contains(&a.vehicles) {
        bail!("--vehicles must be 5 … 254 (a ring's Ω needs i±2; MAVLink has 254 vehicle ids), got {}", a.vehicles);
    }
    if a.kill_daemons > 0 && a.vehicles - a.kill_daemons.min(a.vehicles) < 5 {
        bail!("--kill-daemons {} leaves fewer than 5 of {} vehicles: a ring needs 5", a.kill_daemons, a.vehicles);
    }
    let impairment = relay::Impairment::from_flags(a.mesh_loss, a.mesh_delay, a.mesh_seed)?;
    if impairment.is_some() && a.mesh != MeshKind::Fanout {
        bail!("--mesh-loss and --mesh-delay relay a fan-out mesh: use them with --mesh fanout");
    }
    if a.in_process && (a.view.is_some() || a.kill_daemons > 0 || impairment.is_some() || a.mesh != MeshKind::Fanout) {
        bail!("--in-process flies the plain demo: no --view, --kill-daemons, --mesh-loss/--mesh-delay or --mesh multicast");
    }
    processes::end_children_on_signals()?;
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
    let f = fly(&a, a.law, &out, None)?;
    let (_, any) = SwarmFile::open(&out.join("swarm.toml"))?;
    let AnySwarm::D2(swarm) = any else { bail!("the demo flies a 2-D ring") };
    let slot_pts = slots(&swarm, grid_centre(n, a.spacing));

    // ---- judge from the ground truth
    // With killed daemons the survivors are judged as the ring they re-slot into, from the kill.
    let survivors: Vec<usize> = (0..n).filter(|s| !f.killed.contains(s)).collect();
    let (jswarm, jsamples, jslots) = match f.t_kill {
        Some(_) => {
            let file = SwarmFile::load(&out.join("swarm.toml"))?;
            let ring = stencil::formation::Pattern::ring(survivors.len(), a.radius)?;
            let s = stencil::formation::Swarm::new(&ring, &file.floppy, &file.rigid, Model::Floppy)?;
            let samples: Vec<judge::Sample> = f.samples.iter().map(|x| x.subset(&survivors)).collect();
            (s, samples, survivors.iter().map(|&i| slot_pts[i]).collect())
        }
        None => (swarm.clone(), f.samples.clone(), slot_pts.clone()),
    };
    let floppy_from = f.t_kill.unwrap_or(f.t_floppy);
    let (floppy, sf) = judge::phase(&jswarm, Model::Floppy, &jslots, &jsamples, floppy_from, f.t_switch);
    let before_kill = f.t_kill.map(|t| judge::phase(&swarm, Model::Floppy, &slot_pts, &f.samples, f.t_floppy, t).0);
    // The first second after the command is the switch itself; judge rigid flight after it.
    let (rigid, sr) = judge::phase(&jswarm, Model::Rigid, &jslots, &jsamples, f.t_switch + 1.0, f.t_end);
    // And the rigid flight after the switch transient (the sheared floppy ring made round).
    let (settled, _) = judge::phase(&jswarm, Model::Rigid, &jslots, &jsamples, settle_from(&f), f.t_end);
    let min_sep_limit = SwarmFile::load(&out.join("swarm.toml"))?.limits.map_or(0.0, |l| l.min_separation);
    let closest = judge::closest_approach(&f.samples, f.t_floppy, f.t_end);
    // Re-slotted: the survivors' X (ring of N − K) down to 5× the floppy X before the kill (or
    // 1e-4 R_s² if that was smaller) and staying there.
    let reslot_threshold = before_kill.as_ref().map(|b| (5.0 * b.x_mean).max(1e-4 * a.radius * a.radius));
    let reslot_s = f.t_kill.zip(reslot_threshold).and_then(|(t, thr)| judge::settle_time(&sf, t, thr));
    // From the moment `stencil mode` first sent the command (it listens 0.7 s before, to learn
    // the current sequence number) to the last daemon's switch, on the wall clock.
    let unix_switch = f.mode_line["sent_unix"].as_f64().unwrap_or(f.unix_switch);
    let switch_times: Vec<f64> = f
        .stats
        .iter()
        .filter(|s| s["slot"].as_u64().is_some_and(|slot| survivors.contains(&(slot as usize))))
        .filter_map(|s| {
            s["model_switches_unix"].as_array()?.iter().filter_map(|e| e[1].as_f64()).find(|t| *t >= unix_switch - 0.05)
        })
        .collect();
    let mode_switch_s = (switch_times.len() == survivors.len())
        .then(|| switch_times.iter().fold(0.0f64, |m, t| m.max(t - unix_switch).max(0.0)));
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
        "min_separation_m": closest.map(|c| c.0),
        "min_separation_at_s": closest.map(|c| c.1),
        "min_separation_limit_m": min_sep_limit,
        "killed_slots": f.killed,
        "t_kill": f.t_kill,
        "floppy_before_kill": before_kill,
        "reslot_s": reslot_s,
        "reslot_threshold_m2": reslot_threshold,
        "reslots": sum("reslots"),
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
        "soak": report::soak(&f.health),
        "landed": f.landed,
        "mesh_faults": {
            "loss": a.mesh_loss,
            "delay_s": a.mesh_delay,
            "seed": a.mesh_seed,
            "relay": f.relay,
            "mesh_signature_refused": sum("mesh_signature_refused"),
            "mesh_rejected_reports": sum("mesh_rejected_reports"),
        },
    });
    std::fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?)?;
    pictures(&out, &f, (sf, sr))?;

    // ---- the verdict
    let switch_ok = mode_switch_s.is_some_and(|s| s <= 1.0);
    let clear = closest.is_some_and(|c| c.0 >= min_sep_limit);
    let reslotted = f.t_kill.is_none() || reslot_s.is_some();
    let ok = floppy.tangles + rigid.tangles == 0 && switch_ok && f.landed && clear && reslotted;
    println!("\n================ stencil-sim demo: verdict ================");
    println!("vehicles {n}, law {:?}, wind {:.2} m/s r.m.s., judged from the simulator's ground truth", a.law, a.speed);
    print_phases(&[("A", &floppy), ("B", &rigid), ("B settled", &settled)]);
    let m = survivors.len();
    match mode_switch_s {
        Some(s) => println!("mode switch: all {m} rigid within {s:.3} s of `stencil mode rigid` (target ≤ 1 s)"),
        None => println!("mode switch: not every daemon reported the switch to rigid (target: all {m} within 1 s)"),
    }
    if let Some((d, t)) = closest {
        let verdict = if clear { "ok" } else { "TOO CLOSE" };
        println!("closest approach of any two vehicles: {d:.2} m at t = {t:.1} s (limits.min_separation {min_sep_limit} m): {verdict}");
    }
    if let Some(t) = f.t_kill {
        match reslot_s {
            Some(r) => println!("killed {:?} at t = {t:.1} s: the {m} survivors re-slotted within {r:.1} s", f.killed),
            None => {
                println!("killed {:?} at t = {t:.1} s: the {m} survivors did NOT settle into the ring of {m}", f.killed)
            }
        }
    }
    println!(
        "setpoints clamped {} of {}, stale-neighbour events {}, landed: {}",
        sum("setpoints_clamped"),
        sum("setpoints_sent"),
        sum("stale_neighbour_events"),
        f.landed
    );
    if let Some(r) = &f.relay {
        let copies = (r.forwarded + r.dropped).max(1);
        println!(
            "mesh relay (loss {}, delay U[0, {}] s, seed {}): {} datagrams in, {} copies forwarded, {} dropped ({:.1} %); daemons refused {} frames by signing (reordered), {} reports",
            a.mesh_loss,
            a.mesh_delay,
            a.mesh_seed,
            r.received,
            r.forwarded,
            r.dropped,
            100.0 * r.dropped as f64 / copies as f64,
            sum("mesh_signature_refused"),
            sum("mesh_rejected_reports")
        );
    }
    let l = &summary["sense_to_setpoint"];
    if let Some(p) = &f.procs {
        println!(
        "sense-to-setpoint: p50 {:.0} µs (median daemon), p99 {:.0} µs (worst daemon); CPU per daemon {:.2} % mean, {:.2} % max; RSS {:.1} MiB max; simulator real-time factor {:.4}",
        l["p50_us_median_daemon"].as_f64().unwrap_or(f64::NAN),
        l["p99_us_worst_daemon"].as_f64().unwrap_or(f64::NAN),
        p.daemon_cpu_percent_mean,
        p.daemon_cpu_percent_max,
        p.daemon_rss_mib_max,
        p.sim_realtime_factor
    );
    }
    if let Some(s) = &f.speed {
        println!(
            "in-process: {:.1} simulated s in {:.2} wall s, {:.1}× real time (speed.json)",
            s.sim_s, s.wall_s, s.factor
        );
        std::fs::write(out.join("speed.json"), serde_json::to_string_pretty(s)?)?;
    }
    println!(
        "files: summary.json trajectories.svg/.png ring.svg/.png x_t.svg/.png flight.jsonl probe/ truth.jsonl daemon-*.log in {}",
        out.display()
    );
    if !a.in_process {
        probe::analyze_flight(&out, &f, settle_from(&f));
    } else if let Err(e) = probe_flight::analyze_in_process(&out, &f, settle_from(&f), a.probe_a_sat) {
        eprintln!("probe: {e:#}");
    }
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
    let h = fly(a, Law::PositionHold, &out.join("position-hold"), Some(f.t_end))?;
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
