//! Printing and summarising a judged flight: the phase table, the daemons' own counters.

use super::judge::PhaseStats;

/// The phase table of the verdict.
pub fn print_phases(rows: &[(&str, &PhaseStats)]) {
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
