//! The longitudinal structure function of a vector field sampled at the bots:
//! S(r) = ⟨((V_i − V_j)·r̂_ij)²⟩ over every pair (i, j) in log-spaced bins of r = |r_ij|, and the
//! slope of log S against log r (the paper's claim for Model B at the optimal |h_X|: S_F ∝ S_U ∝
//! r^(2/3)). Pure.

use serde::Serialize;

use crate::formation::Point;

/// Pair statistics in `bins` log-spaced bins over [r_min, r_max].
#[derive(Clone, Debug)]
pub struct Structure {
    r_min: f64,
    r_max: f64,
    sum: Vec<f64>,
    count: Vec<u64>,
    r_sum: Vec<f64>,
    /// Samples (configurations) added.
    pub samples: u64,
}

/// One bin of an estimate.
#[derive(Clone, Debug, Serialize, serde::Deserialize, PartialEq)]
pub struct Bin {
    /// Mean pair distance in the bin, m.
    pub r: f64,
    /// ⟨((V_i − V_j)·r̂)²⟩ (units of V squared).
    pub s: f64,
    pub pairs: u64,
}

/// The estimate: bins with pairs, and the fitted power law S ≈ a r^slope.
#[derive(Clone, Debug, Default, Serialize, serde::Deserialize, PartialEq)]
pub struct Estimate {
    pub bins: Vec<Bin>,
    /// Least-squares slope of log S on log r over the bins with pairs (None: fewer than 2 bins).
    pub slope: Option<f64>,
    /// Its prefactor a, so that S ≈ a r^slope.
    pub prefactor: Option<f64>,
    /// The paper's regression error against the 2/3 law,
    /// E = ⟨(1 − S r^(−2/3) / ⟨S r^(−2/3)⟩_r)²⟩_r.
    pub error_two_thirds: Option<f64>,
    pub samples: u64,
}

impl Structure {
    pub fn new(r_min: f64, r_max: f64, bins: usize) -> Self {
        let bins = bins.max(1);
        Self {
            r_min: r_min.max(1e-9),
            r_max: r_max.max(r_min * 1.0001 + 1e-9),
            sum: vec![0.0; bins],
            count: vec![0; bins],
            r_sum: vec![0.0; bins],
            samples: 0,
        }
    }

    /// The bin of pair distance `r` (None: outside the range).
    pub fn bin(&self, r: f64) -> Option<usize> {
        if !(r >= self.r_min && r <= self.r_max) {
            return None;
        }
        let n = self.sum.len();
        let f = (r / self.r_min).ln() / (self.r_max / self.r_min).ln();
        Some(((f * n as f64) as usize).min(n - 1))
    }

    /// Adds one configuration: positions and the field's vectors at them (None: unknown).
    pub fn add(&mut self, pos: &[Option<Point<2>>], v: &[Option<Point<2>>]) {
        let mut any = false;
        for i in 0..pos.len() {
            let (Some(pi), Some(vi)) = (pos[i], v.get(i).copied().flatten()) else { continue };
            for (j, pj) in pos.iter().enumerate().skip(i + 1) {
                let (Some(pj), Some(vj)) = (*pj, v.get(j).copied().flatten()) else { continue };
                let d = pj - pi;
                let r = d.norm();
                let Some(b) = self.bin(r) else { continue };
                let l = (vj - vi).dot(&(d / r));
                if !l.is_finite() {
                    continue;
                }
                self.sum[b] += l * l;
                self.count[b] += 1;
                self.r_sum[b] += r;
                any = true;
            }
        }
        self.samples += any as u64;
    }

    /// Per bin: Σ l², pair count, Σ r (the sums the estimate divides; `bootstrap` resamples them).
    pub fn sums(&self) -> (&[f64], &[u64], &[f64]) {
        (&self.sum, &self.count, &self.r_sum)
    }

    /// Replaces the sums (Σ l², count, Σ r per bin) and the configurations counted.
    pub fn set_sums(&mut self, sums: &[(f64, u64, f64)], samples: u64) {
        for (b, (s, c, r)) in sums.iter().enumerate().take(self.sum.len()) {
            (self.sum[b], self.count[b], self.r_sum[b]) = (*s, *c, *r);
        }
        self.samples = samples;
    }

    /// An empty accumulator with the same bins.
    pub fn empty_like(&self) -> Self {
        Self::new(self.r_min, self.r_max, self.sum.len())
    }

    pub fn estimate(&self) -> Estimate {
        let bins: Vec<Bin> = (0..self.sum.len())
            .filter(|&b| self.count[b] > 0)
            .map(|b| {
                let k = self.count[b] as f64;
                Bin { r: self.r_sum[b] / k, s: self.sum[b] / k, pairs: self.count[b] }
            })
            .collect();
        let (slope, prefactor) = fit_power_law(&bins);
        Estimate { error_two_thirds: two_thirds_error(&bins), bins, slope, prefactor, samples: self.samples }
    }
}

/// Least-squares fit of log s = log a + slope · log r over bins with s > 0.
pub fn fit_power_law(bins: &[Bin]) -> (Option<f64>, Option<f64>) {
    let pts: Vec<(f64, f64)> = bins.iter().filter(|b| b.s > 0.0 && b.r > 0.0).map(|b| (b.r.ln(), b.s.ln())).collect();
    if pts.len() < 2 {
        return (None, None);
    }
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return (None, None);
    }
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    (Some(slope), Some((my - slope * mx).exp()))
}

/// The paper's E (Fig. 4 inset) against r^(2/3).
pub fn two_thirds_error(bins: &[Bin]) -> Option<f64> {
    let c: Vec<f64> = bins.iter().filter(|b| b.r > 0.0).map(|b| b.s * b.r.powf(-2.0 / 3.0)).collect();
    if c.is_empty() {
        return None;
    }
    let mean = c.iter().sum::<f64>() / c.len() as f64;
    if mean <= 0.0 {
        return None;
    }
    Some(c.iter().map(|x| (1.0 - x / mean).powi(2)).sum::<f64>() / c.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear field V = 2 r: ((V_i − V_j)·r̂)² = 4 r², slope 2 and prefactor 4 (up to the
    /// bins' averaging: ⟨4 r²⟩ over a bin is not 4 ⟨r⟩²).
    #[test]
    fn a_power_law_field_gives_its_slope() {
        let pos: Vec<Option<Point<2>>> = (0..10).map(|i| Some(Point::<2>::new(1.5f64.powi(i), 0.3))).collect();
        let v: Vec<Option<Point<2>>> = pos.iter().map(|p| p.map(|p| 2.0 * p)).collect();
        let mut s = Structure::new(0.1, 100.0, 8);
        s.add(&pos, &v);
        let e = s.estimate();
        assert!((e.slope.unwrap() - 2.0).abs() < 0.05, "{e:?}");
        assert!((e.prefactor.unwrap() - 4.0).abs() < 0.2, "{e:?}");
        assert_eq!(e.samples, 1);
    }

    #[test]
    fn transverse_increments_and_unknown_bots_count_nothing() {
        let pos = vec![Some(Point::<2>::new(0.0, 0.0)), Some(Point::<2>::new(1.0, 0.0)), None];
        // V perpendicular to r̂: longitudinal increment 0.
        let v = vec![Some(Point::<2>::new(0.0, 0.0)), Some(Point::<2>::new(0.0, 5.0)), Some(Point::<2>::new(9.0, 9.0))];
        let mut s = Structure::new(0.5, 2.0, 4);
        s.add(&pos, &v);
        let e = s.estimate();
        assert_eq!(e.bins.len(), 1);
        assert_eq!((e.bins[0].pairs, e.bins[0].s), (1, 0.0));
    }

    #[test]
    fn the_two_thirds_error_vanishes_on_the_two_thirds_law() {
        let bins: Vec<Bin> =
            [1.0, 2.0, 4.0, 8.0].iter().map(|&r| Bin { r, s: 3.0 * f64::powf(r, 2.0 / 3.0), pairs: 1 }).collect();
        assert!(two_thirds_error(&bins).unwrap() < 1e-24);
        let (slope, _) = fit_power_law(&bins);
        assert!((slope.unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }
}
