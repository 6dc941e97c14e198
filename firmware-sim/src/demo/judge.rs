//! Judging a flight from the simulator's ground truth (`--truth` JSON lines): the pattern
//! error X(t) of the model flown, tangles (the ring's angular order broken), the delivered
//! acceleration. Pure: lines in, numbers out.

use serde::Serialize;
use stencil::formation::{Model, Point, Swarm};

/// One ground-truth state sample: time and every vehicle's horizontal position, velocity and
/// delivered horizontal thrust acceleration (beyond hover), in slot order.
#[derive(Clone, Debug)]
pub struct Sample {
    pub t: f64,
    pub pos: Vec<Point<2>>,
    pub vel: Vec<Point<2>>,
    pub acc: Vec<Point<2>>,
}

/// Parses `state` lines (vehicles are system ids 1..=N, slot = id − 1).
pub fn samples(text: &str, n: usize) -> Vec<Sample> {
    let mut out = Vec::new();
    for line in text.lines() {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else { continue };
        if v["kind"] != "state" {
            continue;
        }
        let (Some(t), Some(vs)) = (v["t"].as_f64(), v["vehicles"].as_array()) else { continue };
        if vs.len() != n {
            continue;
        }
        let mut pos = vec![Point::<2>::zeros(); n];
        let mut vel = vec![Point::<2>::zeros(); n];
        let mut acc = vec![Point::<2>::zeros(); n];
        for veh in vs {
            let id = veh["id"].as_u64().unwrap_or(0) as usize;
            if id == 0 || id > n {
                continue;
            }
            let xy = |k: &str, missing: f64| {
                let v = &veh[k];
                Point::<2>::new(v[0].as_f64().unwrap_or(missing), v[1].as_f64().unwrap_or(missing))
            };
            pos[id - 1] = xy("pos", f64::NAN);
            vel[id - 1] = xy("vel", 0.0);
            acc[id - 1] = xy("acc", 0.0);
        }
        out.push(Sample { t, pos, vel, acc });
    }
    out
}

impl Sample {
    /// The sample of the vehicles in `slots` only, in that order.
    pub fn subset(&self, slots: &[usize]) -> Sample {
        let pick = |v: &[Point<2>]| slots.iter().map(|&i| v[i]).collect();
        Sample { t: self.t, pos: pick(&self.pos), vel: pick(&self.vel), acc: pick(&self.acc) }
    }
}

/// The closest two vehicles came over `[t0, t1]`: (distance, m; simulator time), or None if
/// no sample falls in the window.
pub fn closest_approach(samples: &[Sample], t0: f64, t1: f64) -> Option<(f64, f64)> {
    samples
        .iter()
        .filter(|s| s.t >= t0 && s.t <= t1)
        .flat_map(|s| {
            let n = s.pos.len();
            (0..n).flat_map(move |i| (i + 1..n).map(move |j| ((s.pos[i] - s.pos[j]).norm(), s.t)))
        })
        .filter(|(d, _)| d.is_finite())
        .min_by(|a, b| a.0.total_cmp(&b.0))
}

/// How long after `t_kill` the survivors' X (of `series`, time-ordered) fell to `threshold`
/// for good (until the series ends), s; None if it never settled.
pub fn settle_time(series: &[(f64, f64)], t_kill: f64, threshold: f64) -> Option<f64> {
    let last_above = series.iter().rposition(|&(_, x)| x > threshold || x.is_nan());
    let settled_from = match last_above {
        None => series.first()?.0,
        Some(i) => series.get(i + 1)?.0,
    };
    Some((settled_from - t_kill).max(0.0))
}

/// X of `model` at these positions (Model B: ghosts by the best rigid fit, as the daemons do):
/// the ground's own measure, so the truth and the recorded flight are judged alike.
pub use stencil::probe::snapshot::x_of;

/// Whether the ring's cyclic angular order around its centroid differs from the slot order.
pub fn tangled(pos: &[Point<2>]) -> bool {
    let n = pos.len() as f64;
    let c: Point<2> = pos.iter().sum::<Point<2>>() / n;
    let mut order: Vec<(f64, usize)> = pos.iter().enumerate().map(|(i, p)| ((p.y - c.y).atan2(p.x - c.x), i)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let len = order.len();
    (0..len).any(|k| order[(k + 1) % len].1 != (order[k].1 + 1) % len)
}

/// One flight phase's verdict numbers.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PhaseStats {
    pub model: String,
    pub t_start: f64,
    pub t_end: f64,
    pub samples: usize,
    pub x_mean: f64,
    pub x_max: f64,
    /// Samples whose angular order is broken, and how many separate episodes.
    pub tangled_samples: usize,
    pub tangles: usize,
    /// Horizontal thrust acceleration |a| per vehicle-sample, m/s².
    pub accel_mean: f64,
    pub accel_max: f64,
    /// Mean square |a|², m² s⁻⁴ (the usual quadratic control-effort measure per unit mass).
    pub accel_sq_mean: f64,
    /// Mean mechanical power of the horizontal thrust, |a·v| per unit mass, W/kg (energy spent
    /// per second per kilogram, counting braking as spent).
    pub power_mean: f64,
    /// X of Model A and of Model B at the same samples, whatever was flown, m².
    pub x_floppy_mean: f64,
    pub x_rigid_mean: f64,
    /// R.m.s. distance of each vehicle from its fixed slot in the swarm frame, m.
    pub slot_rms: f64,
    /// The ring's radius (mean distance from the centroid), m: at the first and last sample,
    /// and its extremes over the phase.
    pub radius_start: f64,
    pub radius_end: f64,
    pub radius_min: f64,
    pub radius_max: f64,
}

/// Mean distance of the vehicles from their centroid, m.
pub fn radius(pos: &[Point<2>]) -> f64 {
    let n = pos.len().max(1) as f64;
    let c: Point<2> = pos.iter().sum::<Point<2>>() / n;
    pos.iter().map(|p| (p - c).norm()).sum::<f64>() / n
}

/// The verdict numbers of `model`'s flight over `[t0, t1]`; `slots` are the fixed slot places
/// (swarm frame) for the absolute-position error. Also returns X(t) of `model`.
pub fn phase(
    swarm: &Swarm<2>,
    model: Model,
    slots: &[Point<2>],
    samples: &[Sample],
    t0: f64,
    t1: f64,
) -> (PhaseStats, Vec<(f64, f64)>) {
    let mut s = PhaseStats {
        model: model.to_string(),
        t_start: t0,
        t_end: t1,
        radius_min: f64::INFINITY,
        ..Default::default()
    };
    let mut series = Vec::new();
    let mut was = false;
    let (mut asum, mut asq, mut psum, mut dsq, mut an) = (0.0, 0.0, 0.0, 0.0, 0usize);
    for smp in samples.iter().filter(|s| s.t >= t0 && s.t <= t1) {
        let (xa, xb) = (x_of(swarm, Model::Floppy, &smp.pos), x_of(swarm, Model::Rigid, &smp.pos));
        let x = if model == Model::Floppy { xa } else { xb };
        series.push((smp.t, x));
        let r = radius(&smp.pos);
        if s.samples == 0 {
            s.radius_start = r;
        }
        s.radius_end = r;
        s.radius_min = s.radius_min.min(r);
        s.radius_max = s.radius_max.max(r);
        s.samples += 1;
        s.x_mean += x;
        s.x_floppy_mean += xa;
        s.x_rigid_mean += xb;
        s.x_max = s.x_max.max(x);
        let t = tangled(&smp.pos);
        s.tangled_samples += t as usize;
        s.tangles += (t && !was) as usize;
        was = t;
        for (i, a) in smp.acc.iter().enumerate() {
            let m = a.norm();
            asum += m;
            asq += m * m;
            psum += a.dot(&smp.vel[i]).abs();
            dsq += slots.get(i).map_or(0.0, |q| (smp.pos[i] - q).norm_squared());
            an += 1;
            s.accel_max = s.accel_max.max(m);
        }
    }
    if s.samples > 0 {
        let k = s.samples as f64;
        s.x_mean /= k;
        s.x_floppy_mean /= k;
        s.x_rigid_mean /= k;
    }
    if an > 0 {
        let k = an as f64;
        s.accel_mean = asum / k;
        s.accel_sq_mean = asq / k;
        s.power_mean = psum / k;
        s.slot_rms = (dsq / k).sqrt();
    }
    (s, series)
}

#[cfg(test)]
mod tests {
    use super::*;
    use stencil::formation::swarm::{FloppySpec, RigidSpec};
    use stencil::formation::Pattern;

    #[test]
    fn a_ring_is_untangled_and_has_no_non_affinity_until_two_bots_swap() {
        let p = Pattern::ring(8, 5.0).unwrap();
        let s = Swarm::new(&p, &FloppySpec { h_x: -1.0, neighbours: None }, &RigidSpec::with_h_x(-1.0), Model::Floppy)
            .unwrap();
        let mut pos: Vec<Point<2>> = p.points().iter().map(|q| q * 1.3 + Point::<2>::new(10.0, -4.0)).collect();
        assert!(!tangled(&pos));
        assert!(x_of(&s, Model::Floppy, &pos) < 1e-12, "an affine image costs nothing in Model A");
        assert!(x_of(&s, Model::Rigid, &pos) > 0.1, "a dilation is non-affine to the rigid ghosts");
        pos.swap(2, 3);
        assert!(tangled(&pos));
        assert!(x_of(&s, Model::Floppy, &pos) > 0.1);
    }

    #[test]
    fn closest_approach_and_settle_time_follow_from_the_samples() {
        let smp = |t: f64, d: f64| Sample {
            t,
            pos: vec![Point::<2>::zeros(), Point::<2>::new(d, 0.0), Point::<2>::new(0.0, 10.0)],
            vel: vec![Point::<2>::zeros(); 3],
            acc: vec![Point::<2>::zeros(); 3],
        };
        let s = [smp(0.0, 3.0), smp(1.0, 1.5), smp(2.0, 4.0)];
        assert_eq!(closest_approach(&s, 0.0, 2.0), Some((1.5, 1.0)));
        assert_eq!(closest_approach(&s, 1.5, 2.0), Some((4.0, 2.0)));
        assert_eq!(s[1].subset(&[2, 0]).pos, vec![Point::<2>::new(0.0, 10.0), Point::<2>::zeros()]);
        let series = [(10.0, 5.0), (11.0, 0.5), (12.0, 2.0), (13.0, 0.4), (14.0, 0.3)];
        assert_eq!(settle_time(&series, 10.0, 1.0), Some(3.0));
        assert_eq!(settle_time(&series[..3], 10.0, 1.0), None, "above the threshold at the end");
    }

    #[test]
    fn phase_numbers_follow_from_the_samples() {
        let p = Pattern::ring(8, 5.0).unwrap();
        let s = Swarm::new(&p, &FloppySpec { h_x: -1.0, neighbours: None }, &RigidSpec::with_h_x(-1.0), Model::Floppy)
            .unwrap();
        let slots = p.points().to_vec();
        // The ring 3 m east of its slots, every vehicle at v = (0, 2) with a = (0.5, 0) → |a·v| = 0.
        let shifted: Vec<Point<2>> = slots.iter().map(|q| q + Point::<2>::new(0.0, 3.0)).collect();
        let smp = |t: f64, a: Point<2>| Sample {
            t,
            pos: shifted.clone(),
            vel: vec![Point::<2>::new(0.0, 2.0); 8],
            acc: vec![a; 8],
        };
        let samples =
            [smp(0.0, Point::<2>::new(0.5, 0.0)), smp(1.0, Point::<2>::new(0.0, 1.5)), smp(9.0, Point::<2>::zeros())];
        let (st, series) = phase(&s, Model::Rigid, &slots, &samples, 0.0, 1.0);
        assert_eq!((st.samples, series.len(), st.tangles), (2, 2, 0));
        assert!((st.slot_rms - 3.0).abs() < 1e-12);
        assert!((st.accel_mean - 1.0).abs() < 1e-12 && (st.accel_max - 1.5).abs() < 1e-12);
        assert!((st.accel_sq_mean - (0.25 + 2.25) / 2.0).abs() < 1e-12);
        assert!((st.power_mean - 1.5).abs() < 1e-12, "only the second sample's a is along v");
        assert!(st.x_floppy_mean < 1e-12 && st.x_rigid_mean < 1e-12, "a translation is affine and rigid");
    }
}
