//! Judging a flight from the simulator's ground truth (`--truth` JSON lines): the pattern
//! error X(t) of the model flown, tangles (the ring's angular order broken), the delivered
//! acceleration. Pure: lines in, numbers out.

use serde::Serialize;
use stencil::formation::{Ghosts, Model, Point, Swarm};

/// One ground-truth state sample: time and every vehicle's horizontal position and delivered
/// horizontal acceleration, in slot order.
#[derive(Clone, Debug)]
pub struct Sample {
    pub t: f64,
    pub pos: Vec<Point<2>>,
    pub acc: Vec<f64>,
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
        let mut acc = vec![0.0; n];
        for veh in vs {
            let id = veh["id"].as_u64().unwrap_or(0) as usize;
            if id == 0 || id > n {
                continue;
            }
            let p = &veh["pos"];
            pos[id - 1] = Point::<2>::new(p[0].as_f64().unwrap_or(f64::NAN), p[1].as_f64().unwrap_or(f64::NAN));
            let a = &veh["acc"];
            acc[id - 1] = a[0].as_f64().unwrap_or(0.0).hypot(a[1].as_f64().unwrap_or(0.0));
        }
        out.push(Sample { t, pos, acc });
    }
    out
}

/// X of `model` at these positions (Model B: ghosts by the best rigid fit, as the daemons do).
pub fn x_of(swarm: &Swarm<2>, model: Model, pos: &[Point<2>]) -> f64 {
    let f = swarm.formation(model);
    let ghosts = match model {
        Model::Floppy => Vec::new(),
        Model::Rigid => Ghosts::fit(f.reference(), f.ghost_reference(), pos).positions,
    };
    f.total_non_affinity(pos, &ghosts) / pos.len() as f64
}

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
    pub accel_mean: f64,
    pub accel_max: f64,
    /// Mean square delivered horizontal acceleration (a control-energy rate per unit mass).
    pub accel_sq_mean: f64,
}

pub fn phase(swarm: &Swarm<2>, model: Model, samples: &[Sample], t0: f64, t1: f64) -> (PhaseStats, Vec<(f64, f64)>) {
    let mut s = PhaseStats { model: model.to_string(), t_start: t0, t_end: t1, ..Default::default() };
    let mut series = Vec::new();
    let mut was = false;
    let (mut asum, mut asq, mut an) = (0.0, 0.0, 0usize);
    for smp in samples.iter().filter(|s| s.t >= t0 && s.t <= t1) {
        let x = x_of(swarm, model, &smp.pos);
        series.push((smp.t, x));
        s.samples += 1;
        s.x_mean += x;
        s.x_max = s.x_max.max(x);
        let t = tangled(&smp.pos);
        s.tangled_samples += t as usize;
        s.tangles += (t && !was) as usize;
        was = t;
        for a in &smp.acc {
            asum += a;
            asq += a * a;
            an += 1;
            s.accel_max = s.accel_max.max(*a);
        }
    }
    if s.samples > 0 {
        s.x_mean /= s.samples as f64;
    }
    if an > 0 {
        s.accel_mean = asum / an as f64;
        s.accel_sq_mean = asq / an as f64;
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
}
