//! The forces' breathing mode, and why the probe leaves it out. In flight, Model B's forces carry
//! a uniform radial part (the pattern's isotropic dilation mode d_i = p_i − c) 100–250 times the
//! power of the wind's own projection on that mode, and realisation-dependent (docs/results.md,
//! "The probe's breathing mode and its noise floor"; it is not the spin's centripetal term: its
//! correlation with −ω² is |ρ| ≤ 0.2). Its contribution to S_F grows as r² (a uniform radial f₀ on
//! a ring of radius R gives ((F_i − F_j)·r̂_ij)² = f₀² (r/R)²), so it steepens the slope by a
//! flight-dependent amount. The flow cannot drive that mode linearly: for an incompressible
//! planar flow the flux through the ring, ∮ U·n dl = ∫ ∇·U dA, vanishes, so the wind's own
//! projection on d is zero up to the ring's discreteness. Removing the projection of F on d
//! therefore removes a term that is not the wind's and keeps the wind's. Pure.

use crate::formation::Point;

/// The forces with their projection on the dilation mode of the known bots removed:
/// F_i − α (p_i − c), α = Σ F_j·(p_j − c) / Σ |p_j − c|² over the bots with both a position and
/// a force (c their centroid); the others stay None. Fewer than 3 such bots: unchanged.
pub fn without_breathing(pos: &[Option<Point<2>>], f: &[Option<Point<2>>]) -> Vec<Option<Point<2>>> {
    let known: Vec<(Point<2>, Point<2>)> = pos.iter().zip(f).filter_map(|(p, f)| Some(((*p)?, (*f)?))).collect();
    if known.len() < 3 {
        return f.to_vec();
    }
    let c = known.iter().fold(Point::<2>::zeros(), |s, (p, _)| s + p) / known.len() as f64;
    let (num, den) = known.iter().fold((0.0, 0.0), |(n, d), (p, f)| (n + f.dot(&(p - c)), d + (p - c).norm_squared()));
    if den <= 0.0 {
        return f.to_vec();
    }
    let alpha = num / den;
    pos.iter().zip(f).map(|(p, f)| Some(f.as_ref()? - alpha * (p.as_ref()? - c))).collect()
}

/// The breathing mode's amplitude α (s⁻², force per metre from the centroid) of `f` at `pos`.
pub fn breathing(pos: &[Option<Point<2>>], f: &[Option<Point<2>>]) -> Option<f64> {
    let known: Vec<(Point<2>, Point<2>)> = pos.iter().zip(f).filter_map(|(p, f)| Some(((*p)?, (*f)?))).collect();
    if known.len() < 3 {
        return None;
    }
    let c = known.iter().fold(Point::<2>::zeros(), |s, (p, _)| s + p) / known.len() as f64;
    let (num, den) = known.iter().fold((0.0, 0.0), |(n, d), (p, f)| (n + f.dot(&(p - c)), d + (p - c).norm_squared()));
    (den > 0.0).then(|| num / den)
}

#[cfg(test)]
mod tests {
    use super::super::bootstrap::{Series, SplitMix};
    use super::super::known_slope::{Field, Flight};
    use super::*;

    fn ring(n: usize, r: f64) -> Vec<Option<Point<2>>> {
        (0..n)
            .map(|i| {
                let th = std::f64::consts::TAU * i as f64 / n as f64;
                Some(Point::<2>::new(3.0 + r * th.cos(), -1.0 + r * th.sin()))
            })
            .collect()
    }

    #[test]
    fn a_pure_dilation_is_removed_and_a_rotation_and_a_shear_are_kept() {
        let pos = ring(12, 5.0);
        let c = Point::<2>::new(3.0, -1.0);
        let dil: Vec<Option<Point<2>>> = pos.iter().map(|p| p.map(|p| -0.7 * (p - c))).collect();
        assert!((breathing(&pos, &dil).unwrap() + 0.7).abs() < 1e-12);
        for f in without_breathing(&pos, &dil) {
            assert!(f.unwrap().norm() < 1e-12);
        }
        // A rotation and a pure shear have no projection on the dilation: unchanged.
        let other: Vec<Option<Point<2>>> = pos
            .iter()
            .map(|p| p.map(|p| Point::<2>::new(-(p - c).y, (p - c).x) * 0.3 + Point::<2>::new((p - c).x, -(p - c).y)))
            .collect();
        let both: Vec<Option<Point<2>>> = other.iter().zip(&dil).map(|(a, b)| Some(a.unwrap() + b.unwrap())).collect();
        for (g, o) in without_breathing(&pos, &both).iter().zip(&other) {
            assert!((g.unwrap() - o.unwrap()).norm() < 1e-12);
        }
    }

    #[test]
    fn unknown_bots_stay_unknown_and_too_few_leave_the_forces_alone() {
        let mut pos = ring(6, 2.0);
        pos[2] = None;
        let f: Vec<Option<Point<2>>> = (0..6).map(|i| Some(Point::<2>::new(i as f64, 1.0))).collect();
        let g = without_breathing(&pos, &f);
        assert!(g[2].is_none() && g.iter().filter(|x| x.is_some()).count() == 5);
        let two = vec![Some(Point::<2>::new(0.0, 0.0)), Some(Point::<2>::new(1.0, 0.0)), None];
        let f2 = vec![Some(Point::<2>::new(1.0, 2.0)); 3];
        assert_eq!(without_breathing(&two, &f2), f2);
        assert!(breathing(&two, &f2).is_none());
    }

    /// Property (seeded, deterministic): forces = 2 × a field of known slope plus a breathing
    /// term of random amplitude (an AR(1) in time, as the measured breathing). The raw S_F is
    /// steepened well past the truth; with the mode removed it reads the truth's slope.
    #[test]
    fn removing_a_random_breathing_term_restores_the_slope_of_a_known_field() {
        for seed in [3u64, 11, 29] {
            let flow = Field::new(2.0 / 3.0, 0.5, seed).solenoidal();
            let fl = Flight { bots: 24, radius: 12.0, samples: 300, dt: 0.5, tau: 5.0, seed };
            let mut rng = SplitMix(seed ^ 0xB4EA);
            let (lo, hi) = fl.range();
            let (mut truth, mut raw, mut fixed) =
                (Series::new(lo, hi, 10), Series::new(lo, hi, 10), Series::new(lo, hi, 10));
            let mut a = 0.0;
            fl.fly_with(&flow, 2.0, 0.0, None, |t, p, u, f| {
                // The breathing term: α of r.m.s. 0.02 s⁻², correlated over ≈ 5 s.
                a = 0.9 * a + 0.44 * 0.02 * rng.normal();
                let c = p.iter().flatten().fold(Point::<2>::zeros(), |s, q| s + q) / p.len() as f64;
                let fb: Vec<Option<Point<2>>> =
                    p.iter().zip(f).map(|(q, f)| Some(f.unwrap() + a * (q.unwrap() - c))).collect();
                truth.add(t, p, u);
                raw.add(t, p, &fb);
                fixed.add(t, p, &without_breathing(p, &fb));
            });
            let t = truth.estimate().slope.unwrap();
            let (r, x) = (raw.estimate().slope.unwrap(), fixed.estimate().slope.unwrap());
            assert!(r - t > 0.2, "seed {seed}: raw {r} truth {t}");
            assert!((x - t).abs() < 0.1, "seed {seed}: fixed {x} truth {t}");
        }
    }
}
