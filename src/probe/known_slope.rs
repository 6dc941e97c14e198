//! Test data with a known slope: a random 2-D vector field whose longitudinal structure
//! function is S(r) ∝ r^ζ between the scales of its modes (random Fourier modes, log-spaced
//! wavenumbers k with variance ∝ k^(−ζ) per band), each mode's amplitude an AR(1) process in
//! time (correlation time τ), sampled by a ring of bots. Tests only.

use super::bootstrap::{Series, SplitMix};
use crate::formation::Point;

/// The field: modes (wavevector, direction of the vector, variance).
pub struct Field {
    modes: Vec<(Point<2>, Point<2>, f64)>,
    seed: u64,
}

impl Field {
    /// ζ the slope, `rms` the r.m.s. of one component, `seed` the modes' draw.
    pub fn new(zeta: f64, rms: f64, seed: u64) -> Self {
        let mut rng = SplitMix(seed);
        let (k0, k1, bands, per): (f64, f64, usize, usize) = (1.0 / 200.0, 20.0, 48, 8);
        let mut modes = Vec::new();
        for b in 0..bands {
            let k = k0 * (k1 / k0).powf((b as f64 + rng.unit()) / bands as f64);
            for _ in 0..per {
                let (a, d) = (std::f64::consts::TAU * rng.unit(), std::f64::consts::TAU * rng.unit());
                modes.push((
                    Point::<2>::new(k * a.cos(), k * a.sin()),
                    Point::<2>::new(d.cos(), d.sin()),
                    k.powf(-zeta),
                ));
            }
        }
        let total: f64 = modes.iter().map(|m| m.2).sum();
        for m in &mut modes {
            // Each mode is c cos + s sin with c, s of variance σ²: half the variance per component.
            m.2 *= rms * rms / total;
        }
        Self { modes, seed }
    }

    /// The same modes with each vector turned perpendicular to its wavevector: divergence-free,
    /// as the paper's synthetic wind and the DNS (the probe's breathing correction assumes it).
    pub fn solenoidal(mut self) -> Self {
        for m in &mut self.modes {
            let k = m.0.norm();
            m.1 = Point::<2>::new(-m.0.y / k, m.0.x / k);
        }
        self
    }
}

/// A flight: `bots` on a ring of `radius`, `samples` configurations `dt` apart, the field's
/// amplitudes decorrelating in `tau`; `seed` the bots' jitter and the amplitudes' path.
pub struct Flight {
    pub bots: usize,
    pub radius: f64,
    pub samples: usize,
    pub dt: f64,
    pub tau: f64,
    pub seed: u64,
}

impl Flight {
    /// (truth: the flow at the bots, forces: `gain` × the flow — or × `other` field, flown with
    /// the same path — plus white noise of r.m.s. `noise` per component), in the bins a
    /// 24-chord ring spans.
    pub fn fly(&self, flow: &Field, gain: f64, noise: f64, other: Option<&Field>) -> (Series, Series) {
        let (lo, hi) = self.range();
        let (mut truth, mut forces) = (Series::new(lo, hi, 10), Series::new(lo, hi, 10));
        self.fly_with(flow, gain, noise, other, |t, pos, u, f| {
            truth.add(t, pos, u);
            forces.add(t, pos, f);
        });
        (truth, forces)
    }

    /// The bins' range: from 0.7 × the neighbours' chord to 2.6 R.
    pub fn range(&self) -> (f64, f64) {
        let chord = 2.0 * self.radius * (std::f64::consts::PI / self.bots as f64).sin();
        (0.7 * chord, 2.6 * self.radius)
    }

    /// The same flight, each configuration handed to `each(t, positions, flow, forces)`.
    pub fn fly_with(
        &self,
        flow: &Field,
        gain: f64,
        noise: f64,
        other: Option<&Field>,
        mut each: impl FnMut(f64, &[Option<Point<2>>], &[Option<Point<2>>], &[Option<Point<2>>]),
    ) {
        let mut rng = SplitMix(self.seed ^ flow.seed.rotate_left(17));
        let forced = other.unwrap_or(flow);
        let rho = (-self.dt / self.tau).exp();
        let amp = |f: &Field, rng: &mut SplitMix| -> Vec<(f64, f64)> {
            f.modes.iter().map(|m| (m.2.sqrt() * rng.normal(), m.2.sqrt() * rng.normal())).collect()
        };
        let mut a = amp(flow, &mut rng);
        let mut b = if other.is_some() { amp(forced, &mut rng) } else { a.clone() };
        for k in 0..self.samples {
            let pos: Vec<Option<Point<2>>> = (0..self.bots)
                .map(|i| {
                    let th = std::f64::consts::TAU * i as f64 / self.bots as f64;
                    let j = 0.05 * self.radius;
                    Some(Point::<2>::new(
                        self.radius * th.cos() + j * rng.normal(),
                        self.radius * th.sin() + j * rng.normal(),
                    ))
                })
                .collect();
            let at = |f: &Field, c: &[(f64, f64)], p: &Point<2>| {
                f.modes.iter().zip(c).fold(Point::<2>::zeros(), |s, (m, (cc, ss))| {
                    let ph = m.0.dot(p);
                    s + m.1 * (cc * ph.cos() + ss * ph.sin())
                })
            };
            let u: Vec<Option<Point<2>>> = pos.iter().map(|p| p.map(|p| at(flow, &a, &p))).collect();
            let f: Vec<Option<Point<2>>> = pos
                .iter()
                .map(|p| p.map(|p| gain * at(forced, &b, &p) + noise * Point::<2>::new(rng.normal(), rng.normal())))
                .collect();
            let t = k as f64 * self.dt;
            each(t, &pos, &u, &f);
            let s = (1.0 - rho * rho).sqrt();
            for (c, m) in a.iter_mut().zip(&flow.modes) {
                *c = (rho * c.0 + s * m.2.sqrt() * rng.normal(), rho * c.1 + s * m.2.sqrt() * rng.normal());
            }
            if other.is_some() {
                for (c, m) in b.iter_mut().zip(&forced.modes) {
                    *c = (rho * c.0 + s * m.2.sqrt() * rng.normal(), rho * c.1 + s * m.2.sqrt() * rng.normal());
                }
            } else {
                b.clone_from(&a);
            }
        }
    }
}
