//! Printing and summarising a judged flight: the phase table, the daemons' own counters.

use super::judge::PhaseStats;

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
pub fn soak(h: &[super::flight::Health]) -> serde_json::Value {
    let per_hour = |f: &dyn Fn(&super::flight::Health) -> f64| {
        3600.0 * slope(&h.iter().map(|s| (s.wall_s, f(s))).collect::<Vec<_>>())
    };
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
