//! Error bars for a structure function measured along one flight: the moving-block bootstrap.
//! The configurations a swarm samples are correlated in time (the ring drifts through the
//! same eddies for seconds), so resampling single configurations would understate the
//! spread; resampling blocks of consecutive configurations, each longer than the samples'
//! correlation time, keeps that correlation (Künsch 1989). The block length comes from the
//! data: the integrated autocorrelation time of every bin's per-configuration mean, the
//! largest over the bins. Pure and seeded: the same series and seed give the same intervals.

use serde::Serialize;

use super::structure::{fit_power_law, two_thirds_error, Bin, Estimate, Structure};
use crate::formation::Point;

/// Resamples drawn, and the default seed of the draws.
pub const RESAMPLES: usize = 1000;
pub const SEED: u64 = 25;
/// The intervals' coverage.
pub const LEVEL: f64 = 0.95;

/// A structure function kept configuration by configuration (time `t`, per-bin sums).
#[derive(Clone, Debug)]
pub struct Series {
    total: Structure,
    t: Vec<f64>,
    /// Per configuration, per bin: Σ l², pair count, Σ r.
    rows: Vec<Vec<(f64, u64, f64)>>,
    /// Per bin, a noise floor subtracted from S before the fit (empty: none; [`Series::with_floor`]).
    floor: Vec<f64>,
}

/// A closed interval [lo, hi].
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains(&self, x: f64) -> bool {
        self.lo <= x && x <= self.hi
    }
}

/// One bin with its interval.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct BinCi {
    pub r: f64,
    pub s: f64,
    pub pairs: u64,
    pub ci: Interval,
}

/// The estimate with its moving-block bootstrap intervals, and how they were made.
#[derive(Clone, Debug, Serialize)]
pub struct Bootstrapped {
    pub bins: Vec<BinCi>,
    pub slope: Option<f64>,
    pub slope_ci: Option<Interval>,
    pub prefactor: Option<f64>,
    /// Configurations in the series, and their mean spacing (s).
    pub samples: usize,
    pub dt_s: f64,
    /// Integrated autocorrelation time of the per-configuration S (s): the largest over bins.
    pub correlation_time_s: f64,
    /// Block length, configurations and seconds.
    pub block: usize,
    pub block_s: f64,
    /// Effective independent blocks: samples / block.
    pub blocks: f64,
    pub resamples: usize,
    pub seed: u64,
    pub level: f64,
}

impl Series {
    pub fn new(r_min: f64, r_max: f64, bins: usize) -> Self {
        Self { total: Structure::new(r_min, r_max, bins), t: Vec::new(), rows: Vec::new(), floor: Vec::new() }
    }

    /// Adds the configuration at time `t` (s): positions and the field's vectors at them.
    pub fn add(&mut self, t: f64, pos: &[Option<Point<2>>], v: &[Option<Point<2>>]) {
        let mut one = self.total.empty_like();
        one.add(pos, v);
        if one.samples == 0 {
            return;
        }
        self.total.add(pos, v);
        let (s, c, r) = one.sums();
        self.rows.push(s.iter().zip(c).zip(r).map(|((s, c), r)| (*s, *c, *r)).collect());
        self.t.push(t);
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Subtracts a noise floor, given as (r, S) points each placed in its bin, from every bin's
    /// S in the estimate and in every resample (an instrument noise measured apart, e.g. the
    /// probe's calm-air flight: noise independent of the flow adds its own structure function).
    /// Bins left ≤ 0 drop out of the fit.
    pub fn with_floor(mut self, floor: &[(f64, f64)]) -> Self {
        self.floor = vec![0.0; self.bins()];
        for (r, s) in floor {
            if let Some(b) = self.total.bin(*r) {
                self.floor[b] = *s;
            }
        }
        self
    }

    fn floor_of(&self, b: usize) -> f64 {
        self.floor.get(b).copied().unwrap_or(0.0)
    }

    /// The point estimate (the same as a [`Structure`] fed the same configurations, less the floor).
    pub fn estimate(&self) -> Estimate {
        let est = self.total.estimate();
        if self.floor.is_empty() {
            return est;
        }
        let (_, count, _) = self.total.sums();
        let used = (0..count.len()).filter(|&b| count[b] > 0);
        let bins: Vec<Bin> =
            est.bins.iter().zip(used).map(|(x, b)| Bin { s: x.s - self.floor_of(b), ..x.clone() }).collect();
        let (slope, prefactor) = fit_power_law(&bins);
        Estimate { error_two_thirds: two_thirds_error(&bins), bins, slope, prefactor, samples: est.samples }
    }

    /// The first `n` configurations only (window-length studies).
    pub fn prefix(&self, n: usize) -> Self {
        let mut total = self.total.empty_like();
        let n = n.min(self.len());
        let rows = self.rows[..n].to_vec();
        let sums: Vec<(f64, u64, f64)> = (0..self.bins()).map(|b| sum_bin(rows.iter(), b)).collect();
        total.set_sums(&sums, n as u64);
        Self { total, t: self.t[..n].to_vec(), rows, floor: self.floor.clone() }
    }

    fn bins(&self) -> usize {
        self.total.sums().0.len()
    }

    /// Moving-block bootstrap of the bins and the slope (`RESAMPLES` draws, `seed`).
    pub fn bootstrap(&self, seed: u64) -> Bootstrapped {
        let est = self.estimate();
        let n = self.len();
        let dt = if n > 1 { (self.t[n - 1] - self.t[0]) / (n - 1) as f64 } else { 0.0 };
        let tau = (0..self.bins()).map(|b| integrated_time(&self.bin_series(b))).fold(1.0f64, f64::max);
        // Blocks of ≥ one integrated time, and at least 3 of them (fewer gives no spread).
        let block = (tau.ceil() as usize).clamp(1, (n / 3).max(1));
        let mut rng = SplitMix(seed);
        let mut per_bin: Vec<Vec<f64>> = vec![Vec::with_capacity(RESAMPLES); est.bins.len()];
        let mut slopes = Vec::with_capacity(RESAMPLES);
        let idx: Vec<usize> = (0..self.bins()).filter(|&b| self.rows.iter().any(|r| r[b].1 > 0)).collect();
        for _ in 0..if n > 1 { RESAMPLES } else { 0 } {
            let picks = block_draw(&mut rng, n, block);
            let sums: Vec<(f64, u64, f64)> =
                idx.iter().map(|&b| sum_bin(picks.iter().map(|&i| &self.rows[i]), b)).collect();
            let bins: Vec<Bin> = sums
                .iter()
                .zip(&idx)
                .filter(|(s, _)| s.1 > 0)
                .map(|(s, &b)| Bin { r: s.2 / s.1 as f64, s: s.0 / s.1 as f64 - self.floor_of(b), pairs: s.1 })
                .collect();
            for (k, (s, &b)) in sums.iter().zip(&idx).enumerate() {
                if s.1 > 0 {
                    per_bin[k].push(s.0 / s.1 as f64 - self.floor_of(b));
                }
            }
            if let (Some(m), _) = fit_power_law(&bins) {
                slopes.push(m);
            }
        }
        let bins = est
            .bins
            .iter()
            .zip(per_bin.iter_mut())
            .map(|(b, draws)| BinCi {
                r: b.r,
                s: b.s,
                pairs: b.pairs,
                ci: percentile_interval(draws).unwrap_or(Interval { lo: b.s, hi: b.s }),
            })
            .collect();
        Bootstrapped {
            bins,
            slope: est.slope,
            slope_ci: percentile_interval(&mut slopes),
            prefactor: est.prefactor,
            samples: n,
            dt_s: dt,
            correlation_time_s: tau * dt,
            block,
            block_s: block as f64 * dt,
            blocks: n as f64 / block as f64,
            resamples: slopes.len(),
            seed,
            level: LEVEL,
        }
    }

    /// Bin `b`'s per-configuration mean (configurations without a pair in it left out).
    fn bin_series(&self, b: usize) -> Vec<f64> {
        self.rows.iter().filter(|r| r[b].1 > 0).map(|r| r[b].0 / r[b].1 as f64).collect()
    }
}

fn sum_bin<'a>(rows: impl Iterator<Item = &'a Vec<(f64, u64, f64)>>, b: usize) -> (f64, u64, f64) {
    rows.fold((0.0, 0, 0.0), |a, r| (a.0 + r[b].0, a.1 + r[b].1, a.2 + r[b].2))
}

/// Indices of one moving-block resample of `n` configurations: blocks of `block` consecutive
/// indices with uniform random starts, concatenated and cut to `n`.
pub fn block_draw(rng: &mut SplitMix, n: usize, block: usize) -> Vec<usize> {
    let block = block.clamp(1, n.max(1));
    let starts = n + 1 - block;
    let mut out = Vec::with_capacity(n + block);
    while out.len() < n {
        let s = rng.below(starts);
        out.extend(s..s + block);
    }
    out.truncate(n);
    out
}

/// The integrated autocorrelation time of `x`, in samples: 1 + 2 Σ_k ρ_k, summed while ρ_k > 0
/// (the initial positive sequence; 1 for white noise, ≈ 2τ/Δt for an exponential correlation
/// of time τ ≫ Δt). 1 for a constant or too short series.
pub fn integrated_time(x: &[f64]) -> f64 {
    let n = x.len();
    if n < 4 {
        return 1.0;
    }
    let m = x.iter().sum::<f64>() / n as f64;
    let c0 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n as f64;
    if c0.is_nan() || c0 <= 0.0 {
        return 1.0;
    }
    let mut g = 1.0;
    for k in 1..n / 2 {
        let ck = (0..n - k).map(|i| (x[i] - m) * (x[i + k] - m)).sum::<f64>() / n as f64;
        let rho = ck / c0;
        if rho <= 0.0 {
            break;
        }
        g += 2.0 * rho;
    }
    g
}

/// The central `LEVEL` percentile interval of the draws (None: no finite draw).
fn percentile_interval(draws: &mut Vec<f64>) -> Option<Interval> {
    draws.retain(|v| v.is_finite());
    if draws.is_empty() {
        return None;
    }
    draws.sort_by(f64::total_cmp);
    let q = |p: f64| draws[((p * (draws.len() - 1) as f64).round() as usize).min(draws.len() - 1)];
    let a = (1.0 - LEVEL) / 2.0;
    Some(Interval { lo: q(a), hi: q(1.0 - a) })
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small seeded generator, enough for resampling.
#[derive(Clone, Debug)]
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in 0..n (n ≥ 1).
    pub fn below(&mut self, n: usize) -> usize {
        ((self.next_u64() as u128 * n.max(1) as u128) >> 64) as usize
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A standard normal draw (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = 1.0 - self.unit();
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::super::known_slope::{Field, Flight};
    use super::*;
    use proptest::prelude::*;

    /// Flow plus white noise independent of it: the noise's own (flat) structure function
    /// flattens the slope; a floor measured on a noise-only flight of the same ring (the probe's
    /// calm-air flight) restores it, in the estimate and in the resamples.
    #[test]
    fn a_floor_measured_apart_restores_the_slope_that_independent_noise_flattened() {
        for seed in [2u64, 7] {
            let flow = Field::new(2.0 / 3.0, 0.5, seed);
            let fl = Flight { bots: 24, radius: 12.0, samples: 400, dt: 0.5, tau: 5.0, seed };
            let (truth, noisy) = fl.fly(&flow, 1.0, 0.15, None);
            let calm = Flight { seed: seed + 100, ..fl }.fly(&flow, 0.0, 0.15, None).1.estimate();
            let floor: Vec<(f64, f64)> = calm.bins.iter().map(|b| (b.r, b.s)).collect();
            let t = truth.estimate().slope.unwrap();
            let raw = noisy.estimate().slope.unwrap();
            let fixed = noisy.clone().with_floor(&floor);
            let b = fixed.bootstrap(SEED);
            assert!(t - raw > 0.15, "seed {seed}: raw {raw} truth {t}");
            assert!((b.slope.unwrap() - t).abs() < 0.05, "seed {seed}: {:?} truth {t}", b.slope);
            assert!(b.slope_ci.unwrap().contains(t), "seed {seed}: {:?} truth {t}", b.slope_ci);
            assert_eq!(fixed.prefix(100).bootstrap(SEED).samples, 100);
        }
        // No floor: the same numbers as without the call.
        let flow = Field::new(2.0 / 3.0, 0.5, 1);
        let s = Flight { bots: 12, radius: 5.0, samples: 50, dt: 0.5, tau: 2.0, seed: 1 }.fly(&flow, 1.0, 0.0, None).0;
        assert_eq!(s.clone().with_floor(&[]).estimate().slope, s.estimate().slope);
    }

    #[test]
    fn the_interval_narrows_with_the_window_and_the_block_follows_the_correlation_time() {
        let flow = Field::new(2.0 / 3.0, 0.5, 3);
        let run = |samples: usize, tau: f64| {
            let f = Flight { bots: 20, radius: 8.0, samples, dt: 0.5, tau, seed: 5 };
            f.fly(&flow, 1.0, 0.0, None).0.bootstrap(SEED)
        };
        let (short, long) = (run(60, 3.0), run(600, 3.0));
        let width = |b: &Bootstrapped| b.slope_ci.map(|i| i.hi - i.lo).unwrap();
        assert!(width(&long) < 0.6 * width(&short), "{} vs {}", width(&long), width(&short));
        // AR(1) amplitudes with τ = 3 s sampled every 0.5 s: 1 + 2Σρ ≈ 2τ/Δt ≈ 12 samples
        // (of the squared increments: fewer); white amplitudes: about one.
        let white = run(600, 0.05);
        assert!(long.correlation_time_s > 2.0 && long.correlation_time_s < 8.0, "{long:?}");
        assert!(white.block <= 2, "{white:?}");
        assert!(long.block > 2 * white.block);
        assert_eq!(long.resamples, RESAMPLES);
        for b in &long.bins {
            assert!(b.ci.lo <= b.s && b.s <= b.ci.hi, "{b:?}");
        }
    }

    #[test]
    fn a_prefix_is_the_same_as_a_shorter_series() {
        let flow = Field::new(0.5, 0.5, 9);
        let f = Flight { bots: 12, radius: 5.0, samples: 50, dt: 0.5, tau: 1.0, seed: 2 };
        let (s, _) = f.fly(&flow, 1.0, 0.0, None);
        let g = Flight { samples: 20, ..f };
        let (short, _) = g.fly(&flow, 1.0, 0.0, None);
        let (a, b) = (s.prefix(20).estimate(), short.estimate());
        assert_eq!(a.bins.len(), b.bins.len());
        for (x, y) in a.bins.iter().zip(&b.bins) {
            // Summed per configuration, then over them: the same up to rounding.
            assert!(x.pairs == y.pairs && (x.s / y.s - 1.0).abs() < 1e-12 && (x.r / y.r - 1.0).abs() < 1e-12);
        }
        assert_eq!(a.samples, b.samples);
        assert_eq!(s.prefix(20).len(), 20);
    }

    #[test]
    fn integrated_time_of_white_and_correlated_noise() {
        let mut rng = SplitMix(4);
        let white: Vec<f64> = (0..4000).map(|_| rng.normal()).collect();
        assert!((integrated_time(&white) - 1.0).abs() < 0.2, "{}", integrated_time(&white));
        let rho: f64 = 0.9;
        let mut x = 0.0;
        let ar: Vec<f64> = (0..20000)
            .map(|_| {
                x = rho * x + (1.0 - rho * rho).sqrt() * rng.normal();
                x
            })
            .collect();
        // (1 + ρ)/(1 − ρ) = 19.
        let g = integrated_time(&ar);
        assert!((g - 19.0).abs() < 4.0, "{g}");
        assert_eq!(integrated_time(&[1.0; 50]), 1.0);
    }

    proptest! {
        #[test]
        fn a_block_draw_is_n_indices_in_runs_of_the_block(n in 1usize..300, block in 1usize..40, seed in any::<u64>()) {
            let mut rng = SplitMix(seed);
            let d = block_draw(&mut rng, n, block);
            prop_assert_eq!(d.len(), n);
            prop_assert!(d.iter().all(|&i| i < n));
            let b = block.min(n);
            for chunk in d.chunks(b) {
                for w in chunk.windows(2) {
                    prop_assert_eq!(w[1], w[0] + 1);
                }
            }
        }

        #[test]
        fn intervals_are_ordered_and_seeded(seed in 0u64..1000, samples in 8usize..60, zeta in 0.1f64..1.5) {
            let flow = Field::new(zeta, 0.5, seed);
            let f = Flight { bots: 8, radius: 4.0, samples, dt: 0.5, tau: 1.0, seed };
            let (s, _) = f.fly(&flow, 1.0, 0.0, None);
            let (a, b) = (s.bootstrap(seed), s.bootstrap(seed));
            prop_assert_eq!(a.slope_ci, b.slope_ci);
            let ci = a.slope_ci.unwrap();
            prop_assert!(ci.lo <= ci.hi);
            prop_assert!(a.block >= 1 && a.block <= samples);
            prop_assert!(integrated_time(&s.bin_series(0)) >= 1.0);
            for bin in &a.bins {
                prop_assert!(bin.ci.lo <= bin.ci.hi && bin.ci.lo >= 0.0);
            }
        }

        #[test]
        fn split_mix_below_stays_in_range(n in 1usize..1_000_000, seed in any::<u64>()) {
            let mut rng = SplitMix(seed);
            for _ in 0..20 {
                prop_assert!(rng.below(n) < n);
                let u = rng.unit();
                prop_assert!((0.0..1.0).contains(&u));
            }
        }
    }
}
