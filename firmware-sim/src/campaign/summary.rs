//! A campaign's numbers: what one flight left behind, one job's two flights judged over the
//! same windows (the regime map's metrics, [`crate::regime::sweep::metrics`], plus the
//! closest approach), and per backend and point the means with 95 % intervals and the paired
//! Stencil/hold ratios ([`crate::regime::stats::Ci`]). Pure: records and samples in, numbers
//! out.

use serde::{Deserialize, Serialize};
use stencil::formation::{Model, Point as P2, Swarm};

use super::plan::{Backend, Config, Milestones, Point, Windows};
use crate::demo::judge::{self, Sample};
use crate::regime::share;
use crate::regime::stats::Ci;
use crate::regime::sweep::metrics;
use crate::regime::{Judged, Metrics, MetricsCi};

/// What one flight cost: wall and simulated seconds from formation to the end, and percent of
/// one core of the physics, and per vehicle of its firmware and its daemon.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    pub wall_s: f64,
    pub sim_s: f64,
    pub physics_cpu_percent: f64,
    /// Mean over the vehicles (0 for the emulated autopilots, which run inside the physics).
    pub firmware_cpu_percent: f64,
    pub daemon_cpu_percent: f64,
}

/// What one flight left behind (`flight.json`, written last: a flight with one is finished).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightRecord {
    /// `stencil` or `position_hold`.
    pub law: String,
    pub milestones: Milestones,
    /// Share of the daemons' setpoints clamped to the limits.
    pub clamped: f64,
    pub landed: bool,
    pub cost: Cost,
}

/// One job's two flights judged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub job: usize,
    pub windows: Windows,
    pub stencil: Judged,
    pub hold: Judged,
    /// The closest two vehicles came over both windows, m.
    pub closest_stencil_m: f64,
    pub closest_hold_m: f64,
    /// The wind's non-affine share at the slots over Model A's window, its non-rigid share
    /// over Model B's, and √⟨|U|²⟩ at the slots, m/s.
    pub share_floppy: f64,
    pub share_rigid: f64,
    pub wind_at_ring: f64,
    pub cost_stencil: Cost,
    pub cost_hold: Cost,
}

/// A job's flights with their ground truth, and the ring they flew.
pub struct Flights<'a> {
    pub stencil: (&'a FlightRecord, &'a [Sample]),
    pub hold: (&'a FlightRecord, &'a [Sample]),
    pub swarm: &'a Swarm<2>,
    /// The fixed slot places in the truth's frame.
    pub slots: &'a [P2<2>],
}

/// Judges job `job`'s two flights over Stencil's windows; the wind's shares over them.
pub fn judge_job(job: usize, f: &Flights<'_>, shares: (share::Instant, share::Instant)) -> Outcome {
    let w = Windows::of(&f.stencil.0.milestones, &f.hold.0.milestones);
    let judged = |(r, s): (&FlightRecord, &[Sample])| Judged {
        floppy: metrics(f.swarm, Model::Floppy, f.slots, s, w.floppy.0, w.floppy.1),
        rigid: metrics(f.swarm, Model::Rigid, f.slots, s, w.settled.0, w.settled.1),
        clamped: r.clamped,
    };
    let closest = |s: &[Sample]| judge::closest_approach(s, w.floppy.0, w.settled.1).map_or(f64::NAN, |c| c.0);
    let (sa, sb) = shares;
    Outcome {
        job,
        windows: w,
        stencil: judged(f.stencil),
        hold: judged(f.hold),
        closest_stencil_m: closest(f.stencil.1),
        closest_hold_m: closest(f.hold.1),
        share_floppy: sa.floppy,
        share_rigid: sb.rigid,
        wind_at_ring: ((sa.total + sb.total) / (2 * f.slots.len().max(1)) as f64).sqrt(),
        cost_stencil: f.stencil.0.cost,
        cost_hold: f.hold.0.cost,
    }
}

/// One model's window, Stencil against the autopilot's position hold.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Compare {
    pub stencil: MetricsCi,
    pub hold: MetricsCi,
    /// Paired per realisation, Stencil over hold (geometric means): X of the window's model,
    /// mean |a|, mean |a|².
    pub x_ratio: Ci,
    pub accel_ratio: Ci,
    pub accel_sq_ratio: Ci,
    /// Realisations in which Stencil's X was below hold's.
    pub x_better: usize,
}

fn compare(os: &[&Outcome], pick: fn(&Judged) -> Metrics) -> Compare {
    let s: Vec<Metrics> = os.iter().map(|o| pick(&o.stencil)).collect();
    let h: Vec<Metrics> = os.iter().map(|o| pick(&o.hold)).collect();
    let ratio = |f: fn(&Metrics) -> f64| Ci::ratio(&s.iter().zip(&h).map(|(s, h)| f(s) / f(h)).collect::<Vec<_>>());
    Compare {
        stencil: MetricsCi::of(&s),
        hold: MetricsCi::of(&h),
        x_ratio: ratio(|m| m.x_m2),
        accel_ratio: ratio(|m| m.accel_mean),
        accel_sq_ratio: ratio(|m| m.accel_sq_mean),
        x_better: s.iter().zip(&h).filter(|(s, h)| s.x_m2 < h.x_m2).count(),
    }
}

/// Mean costs per flight over a group's flights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CostSummary {
    pub wall_s: f64,
    /// Simulated over wall seconds (1 = real time).
    pub realtime_factor: f64,
    pub physics_cpu_percent: f64,
    pub firmware_cpu_percent_per_vehicle: f64,
    pub daemon_cpu_percent_per_vehicle: f64,
}

fn cost_summary(os: &[&Outcome]) -> CostSummary {
    let c: Vec<Cost> = os.iter().flat_map(|o| [o.cost_stencil, o.cost_hold]).collect();
    let mean = |f: fn(&Cost) -> f64| c.iter().map(f).sum::<f64>() / c.len().max(1) as f64;
    CostSummary {
        wall_s: mean(|c| c.wall_s),
        realtime_factor: mean(|c| c.sim_s) / mean(|c| c.wall_s),
        physics_cpu_percent: mean(|c| c.physics_cpu_percent),
        firmware_cpu_percent_per_vehicle: mean(|c| c.firmware_cpu_percent),
        daemon_cpu_percent_per_vehicle: mean(|c| c.daemon_cpu_percent),
    }
}

/// One backend at one point over its realisations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Group {
    pub backend: Backend,
    pub point: Point,
    /// Realisations planned and judged.
    pub planned: usize,
    pub flown: usize,
    /// Model A over the floppy window, Model B over the settled rigid window.
    pub floppy: Compare,
    pub settled: Compare,
    pub closest_stencil_m: Ci,
    pub closest_hold_m: Ci,
    pub closest_ratio: Ci,
    pub share_floppy: Ci,
    pub share_rigid: Ci,
    pub wind_at_ring: Ci,
    pub cost: CostSummary,
}

/// The campaign's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub groups: Vec<Group>,
    /// Jobs not (yet) judged, by index.
    pub missing: Vec<usize>,
}

/// The summary of the judged `outcomes` (any order, each job at most once).
pub fn summarise(c: &Config, outcomes: &[Outcome]) -> Summary {
    let mut groups = Vec::new();
    for (pi, point) in c.points.iter().enumerate() {
        for (bi, backend) in c.backends.iter().enumerate() {
            let first = (pi * c.backends.len() + bi) * c.realisations;
            let mut os: Vec<&Outcome> =
                outcomes.iter().filter(|o| (first..first + c.realisations).contains(&o.job)).collect();
            os.sort_by_key(|o| o.job);
            let ci = |f: fn(&Outcome) -> f64| Ci::of(&os.iter().map(|o| f(o)).collect::<Vec<_>>());
            let closest: Vec<f64> = os.iter().map(|o| o.closest_stencil_m / o.closest_hold_m).collect();
            groups.push(Group {
                backend: *backend,
                point: *point,
                planned: c.realisations,
                flown: os.len(),
                floppy: compare(&os, |j| j.floppy),
                settled: compare(&os, |j| j.rigid),
                closest_stencil_m: ci(|o| o.closest_stencil_m),
                closest_hold_m: ci(|o| o.closest_hold_m),
                closest_ratio: Ci::ratio(&closest),
                share_floppy: ci(|o| o.share_floppy),
                share_rigid: ci(|o| o.share_rigid),
                wind_at_ring: ci(|o| o.wind_at_ring),
                cost: cost_summary(&os),
            });
        }
    }
    let missing = (0..c.jobs()).filter(|j| !outcomes.iter().any(|o| o.job == *j)).collect();
    Summary { config: c.clone(), groups, missing }
}

fn ci(c: &Ci) -> String {
    if c.lo.is_finite() && c.hi.is_finite() {
        format!("{:.3} [{:.3}, {:.3}]", c.mean, c.lo, c.hi)
    } else {
        format!("{:.3}", c.mean)
    }
}

/// The summary as a Markdown table: per backend and point, Stencil/hold ratios with their 95 %
/// intervals and the absolute numbers behind them.
pub fn table(s: &Summary) -> String {
    let mut t = String::from(
        "| backend | L/R_s | U_rms (m/s) | n | X_A ratio | X_B ratio (settled) | mean \\|a\\| ratio A | mean \\|a\\| ratio B | ⟨\\|a\\|²⟩ ratio A | ⟨\\|a\\|²⟩ ratio B | X_B better | tangles S/H | closest S/H (m) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for g in &s.groups {
        let tangles = |c: &Compare| (c.stencil.tangles, c.hold.tangles);
        let (ta, th) = tangles(&g.floppy);
        let (tb, tbh) = tangles(&g.settled);
        t += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {}/{} | {}+{} / {}+{} | {:.2} / {:.2} |\n",
            g.backend.name(),
            g.point.l_over_r,
            g.point.wind_rms_m_s,
            g.flown,
            ci(&g.floppy.x_ratio),
            ci(&g.settled.x_ratio),
            ci(&g.floppy.accel_ratio),
            ci(&g.settled.accel_ratio),
            ci(&g.floppy.accel_sq_ratio),
            ci(&g.settled.accel_sq_ratio),
            g.settled.x_better,
            g.flown,
            ta,
            tb,
            th,
            tbh,
            g.closest_stencil_m.mean,
            g.closest_hold_m.mean,
        );
    }
    t += "\n| backend | L/R_s | U_rms | law | X_A (m²) | X_B settled (m²) | mean \\|a\\| A / B (m s⁻²) | ⟨\\|a\\|²⟩ A / B (m² s⁻⁴) |\n|---|---|---|---|---|---|---|---|\n";
    for g in &s.groups {
        for (law, a, b) in
            [("Stencil", &g.floppy.stencil, &g.settled.stencil), ("hold", &g.floppy.hold, &g.settled.hold)]
        {
            t += &format!(
                "| {} | {} | {} | {law} | {} | {} | {:.3} / {:.3} | {:.3} / {:.3} |\n",
                g.backend.name(),
                g.point.l_over_r,
                g.point.wind_rms_m_s,
                ci(&a.x_m2),
                ci(&b.x_m2),
                a.accel_mean.mean,
                b.accel_mean.mean,
                a.accel_sq_mean.mean,
                b.accel_sq_mean.mean,
            );
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::demo::judge::Sample;
    use stencil::formation::Pattern;

    fn record(law: &str, m: Milestones) -> FlightRecord {
        FlightRecord { law: law.into(), milestones: m, clamped: 0.0, landed: true, cost: Cost::default() }
    }

    /// Ground truth of a ring held at its slots, every vehicle pushed by a constant `a` along
    /// x and displaced radially by `wobble` on odd slots (inwards when negative) (a non-rigid error of known size).
    fn samples(slots: &[P2<2>], a: f64, wobble: f64, t1: f64) -> Vec<Sample> {
        let c = slots.iter().sum::<P2<2>>() / slots.len() as f64;
        (0..=(t1 * 2.0) as usize)
            .map(|k| Sample {
                t: k as f64 * 0.5,
                pos: slots.iter().enumerate().map(|(i, p)| p + (p - c).normalize() * wobble * (i % 2) as f64).collect(),
                vel: vec![P2::<2>::zeros(); slots.len()],
                acc: vec![P2::<2>::new(a, 0.0); slots.len()],
            })
            .collect()
    }

    #[test]
    fn a_job_is_judged_over_stencils_windows_and_groups_pair_their_flights() {
        let ring = Pattern::ring(6, 8.0).unwrap();
        let spec: stencil::config::SwarmFile = toml::from_str(
            "[swarm]\nmodel = \"floppy\"\n[pattern]\nshape = \"ring\"\nbots = 6\nradius = 8.0\n[floppy]\nh_x = -0.5\n[rigid]\nh_x = -0.3\n",
        )
        .unwrap();
        let swarm = Swarm::new(&ring, &spec.floppy, &spec.rigid, Model::Floppy).unwrap();
        let slots: Vec<P2<2>> = ring.points().to_vec();
        let st = record("stencil", Milestones { t_floppy: 10.0, t_switch: 40.0, t_end: 70.0 });
        let ho = record("position_hold", Milestones { t_floppy: 12.0, t_switch: 42.0, t_end: 70.2 });
        let (ss, hs) = (samples(&slots, 0.2, 0.0, 72.0), samples(&slots, 0.4, -0.3, 72.0));
        let f = Flights { stencil: (&st, &ss), hold: (&ho, &hs), swarm: &swarm, slots: &slots };
        let o = judge_job(0, &f, Default::default());
        assert_eq!(o.windows.floppy, (12.0, 40.0));
        assert!((o.stencil.floppy.accel_mean - 0.2).abs() < 1e-12 && (o.hold.rigid.accel_mean - 0.4).abs() < 1e-12);
        assert!(o.stencil.rigid.x_m2 < 1e-12 && o.hold.rigid.x_m2 > 1e-3, "{:?}", (o.stencil.rigid, o.hold.rigid));
        assert!(o.closest_hold_m < o.closest_stencil_m);
        let c = Config { vehicles: 6, realisations: 2, ..Config::default() };
        let mut o2 = o.clone();
        o2.job = 1;
        o2.stencil.floppy.accel_mean = 0.1;
        let s = summarise(&c, &[o2, o.clone()]);
        let g = &s.groups[0];
        assert_eq!((g.flown, s.missing.len()), (2, 0));
        // Ratios 0.5 and 0.25: geometric mean √⅛.
        assert!((g.floppy.accel_ratio.mean - 0.125f64.sqrt()).abs() < 1e-12);
        assert!((g.settled.accel_ratio.mean - 0.5).abs() < 1e-12 && g.settled.x_better == 2);
        let only = summarise(&c, &[o]);
        assert_eq!((only.groups[0].flown, only.missing.clone()), (1, vec![1]));
        assert!(table(&only).contains("| arducopter-g32 | 5 | 1 | 1 |"), "{}", table(&only));
    }
}
