//! Printing and summarising a judged flight: `summary.json`, the verdict's lines, the phase
//! table, the daemons' own counters.

use super::flown::{Flown, Health, Speed};
use super::judge::PhaseStats;
use super::options::Options;
use super::verdict::Verdict;

/// `summary.json` of the flight `f`, judged `v`.
pub fn summary(a: &Options, f: &Flown, v: &Verdict) -> serde_json::Value {
    let (floppy, rigid) = (&v.floppy, &v.rigid);
    let closest = v.closest;
    let accel_mean = (floppy.accel_mean * floppy.samples as f64 + rigid.accel_mean * rigid.samples as f64)
        / (floppy.samples + rigid.samples).max(1) as f64;
    let sum = |k: &str| sum_stat(&f.stats, k);
    serde_json::json!({
        "vehicles": a.vehicles,
        "autopilot": format!("{:?}", a.autopilot),
        "law": a.law.toml(),
        "wind": f.cfg.wind,
        "radius_m": a.radius,
        "h_x": { "floppy": a.h_floppy, "rigid": a.h_rigid },
        "damping": { "floppy": a.damping_floppy, "rigid": a.damping_rigid },
        "phases": { "floppy": floppy, "rigid": rigid, "rigid_settled": v.settled },
        "x_mean": { "floppy": floppy.x_mean, "rigid": rigid.x_mean },
        "x_max": { "floppy": floppy.x_max, "rigid": rigid.x_max },
        "tangles": floppy.tangles + rigid.tangles,
        "min_separation_m": closest.map(|c| c.0),
        "min_separation_at_s": closest.map(|c| c.1),
        "min_separation_limit_m": v.min_sep_limit,
        "killed_slots": f.killed,
        "t_kill": f.t_kill,
        "floppy_before_kill": v.before_kill,
        "reslot_s": v.reslot_s,
        "reslot_threshold_m2": v.reslot_threshold,
        "reslots": sum("reslots"),
        "mode_switch_s": v.mode_switch_s,
        "mode_switch_resolution_s": v.mode_switch_tick_s,
        "mode_confirmed_s": v.mode_confirmed_s,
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
        "soak": soak(&f.health),
        "landed": f.landed,
        "mesh_faults": {
            "loss": a.mesh_loss,
            "delay_s": a.mesh_delay,
            "seed": a.mesh_seed,
            "relay": f.relay,
            "mesh_signature_refused": sum("mesh_signature_refused"),
            "mesh_rejected_reports": sum("mesh_rejected_reports"),
        },
    })
}

/// The verdict's lines: the phases, the mode switch, the closest approach, the re-slotting,
/// the daemons' counters, the relay's and the processes' numbers (`summary` is
/// [`summary`]'s).
pub fn print_verdict(a: &Options, f: &Flown, v: &Verdict, summary: &serde_json::Value) {
    println!("\n================ stencil-sim demo: verdict ================");
    println!(
        "vehicles {}, law {:?}, wind {:.2} m/s r.m.s., judged from the simulator's ground truth",
        a.vehicles, a.law, a.speed
    );
    print_phases(&[("A", &v.floppy), ("B", &v.rigid), ("B settled", &v.settled)]);
    let m = v.survivors.len();
    match v.mode_switch_s {
        Some(s) => println!(
            "mode switch: all {m} rigid within {s:.3} s of `stencil mode rigid` (the daemons' dates, ± one control tick = {:.3} s; target ≤ 1 s)",
            v.mode_switch_tick_s
        ),
        None => println!("mode switch: not every daemon reported the switch to rigid (target: all {m} within 1 s)"),
    }
    match v.mode_confirmed_s {
        Some(c) => println!("  `stencil mode` measured {c:.3} s from its first send to the last confirmation (status heartbeats at 2 Hz)"),
        None => println!("  `stencil mode` did not hear every daemon confirm"),
    }
    if let Some((d, t)) = v.closest {
        let verdict = if v.clear() { "ok" } else { "TOO CLOSE" };
        println!(
            "closest approach of any two vehicles: {d:.2} m at t = {t:.1} s (limits.min_separation {} m): {verdict}",
            v.min_sep_limit
        );
    }
    if let Some(t) = f.t_kill {
        match v.reslot_s {
            Some(r) => println!("killed {:?} at t = {t:.1} s: the {m} survivors re-slotted within {r:.1} s", f.killed),
            None => {
                println!("killed {:?} at t = {t:.1} s: the {m} survivors did NOT settle into the ring of {m}", f.killed)
            }
        }
    }
    let sum = |k: &str| sum_stat(&f.stats, k);
    println!(
        "setpoints clamped {} of {}, stale-neighbour events {}, landed: {}",
        sum("setpoints_clamped"),
        sum("setpoints_sent"),
        sum("stale_neighbour_events"),
        f.landed
    );
    print_relay_and_processes(a, f, &summary["sense_to_setpoint"]);
}

/// The relay's counters (`--mesh-loss`, `--mesh-delay`) and the processes' CPU, memory and
/// latency `l` (a flight over sockets).
fn print_relay_and_processes(a: &Options, f: &Flown, l: &serde_json::Value) {
    let sum = |k: &str| sum_stat(&f.stats, k);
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
        println!(
            "per control tick (mean daemon): {:.2} wake-ups (kernel), {:.2} shell wake-ups, {:.2} socket system calls (the runtime's epoll_wait and empty reads not counted)",
            p.daemon_wakeups_per_tick, p.daemon_shell_wakeups_per_tick, p.daemon_io_calls_per_tick
        );
    }
}

/// How fast an in-process flight went.
pub fn print_speed(s: &Speed) {
    println!(
        "in-process: {:.1} simulated s in {:.2} wall s, {:.1}× real time (speed.json)",
        s.sim_s, s.wall_s, s.factor
    );
}

/// The phase table of the verdict.
pub fn print_phases(rows: &[(&str, &PhaseStats)]) {
    println!(
        "phase            model   samples   X mean (m²)   X max (m²)  tangles  |a| mean  |a| max (m/s²)  |a·v| (W/kg)  slot r.m.s. (m)  radius start→end [min, max] (m)"
    );
    for (name, p) in rows {
        println!(
            "{:<16} {:<7} {:>7}   {:>11.5}   {:>10.5}  {:>7}  {:>8.3}  {:>7.3}         {:>8.3}      {:>8.2}     {:.2}→{:.2} [{:.2}, {:.2}]",
            name,
            p.model,
            p.samples,
            p.x_mean,
            p.x_max,
            p.tangles,
            p.accel_mean,
            p.accel_max,
            p.power_mean,
            p.slot_rms,
            p.radius_start,
            p.radius_end,
            p.radius_min,
            p.radius_max
        );
    }
}

/// A counter summed over every daemon's stats file.
pub fn sum_stat(stats: &[serde_json::Value], k: &str) -> u64 {
    stats.iter().filter_map(|s| s[k].as_u64()).sum()
}

/// Live sense-to-setpoint latency over all daemons: count, the median of the daemons' p50, the
/// worst daemon's p99 and max, µs.
pub fn latency_of(stats: &[serde_json::Value]) -> serde_json::Value {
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

/// Least-squares slope of y over x (0 with fewer than two distinct x).
pub fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let sxx: f64 = points.iter().map(|(x, _)| (x - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|(x, y)| (x - mx) * (y - my)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        0.0
    }
}

/// The soak's evidence: RSS and stale-neighbour events over the flight, with their slopes per
/// hour.
pub fn soak(h: &[Health]) -> serde_json::Value {
    let per_hour = |f: &dyn Fn(&Health) -> f64| 3600.0 * slope(&h.iter().map(|s| (s.wall_s, f(s))).collect::<Vec<_>>());
    serde_json::json!({
        "samples": h,
        "rss_mib_mean_slope_per_hour": per_hour(&|s| s.rss_mib_mean),
        "rss_mib_max_slope_per_hour": per_hour(&|s| s.rss_mib_max),
        "stale_neighbour_events_per_hour": per_hour(&|s| s.stale_neighbour_events as f64),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_line_and_of_a_constant() {
        assert!((slope(&[(0.0, 1.0), (1.0, 3.0), (2.0, 5.0)]) - 2.0).abs() < 1e-12);
        assert_eq!(slope(&[(0.0, 4.0), (10.0, 4.0)]), 0.0);
        assert_eq!(slope(&[(1.0, 4.0)]), 0.0);
    }
}
