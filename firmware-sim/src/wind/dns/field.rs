//! [`DnsWind`]: the DNS behind the [`WindField`] trait, in SI units, frozen or evolving.

use serde::{Deserialize, Serialize};
use stencil::formation::Point;

use super::interp::Refined;
use super::vorticity::Dns;
use crate::wind::WindField;

/// Whether the flow evolves alongside the swarm or stays a frozen snapshot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Evolution {
    /// `advance` integrates eq. S19 to the new time.
    #[default]
    Evolving,
    /// `advance` moves only the clock.
    Frozen,
}

/// Maps DNS units (box 2π) to SI: x_SI = length_m · x, t_SI = time_s · t, U_SI = U·length_m/time_s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiScale {
    /// Metres per DNS length unit.
    pub length_m: f64,
    /// Seconds per DNS time unit.
    pub time_s: f64,
}

impl Default for SiScale {
    /// The identity (paper-reproduction runs work in DNS units).
    fn default() -> Self {
        Self { length_m: 1.0, time_s: 1.0 }
    }
}

impl SiScale {
    /// A box of side `box_m` metres whose r.m.s. velocity `u_rms_dns` (DNS units) becomes
    /// `u_rms_m_s`.
    pub fn matching(box_m: f64, u_rms_m_s: f64, u_rms_dns: f64) -> Self {
        let length_m = box_m / std::f64::consts::TAU;
        Self { length_m, time_s: length_m * u_rms_dns / u_rms_m_s }
    }

    /// Metres per second per DNS velocity unit.
    pub fn velocity(&self) -> f64 {
        self.length_m / self.time_s
    }
}

/// The DNS flow as a wind field (positions, velocities and time in SI via [`SiScale`]).
#[derive(Clone, Debug)]
pub struct DnsWind {
    dns: Dns,
    sampler: Refined,
    evolution: Evolution,
    scale: SiScale,
    t0_dns: f64,
    time: f64,
}

impl DnsWind {
    /// Wraps `dns` (its current time becomes wind time 0). `refine` is the spectral refinement of
    /// the interpolation grid (2 recommended; see `interp`).
    pub fn new(dns: Dns, evolution: Evolution, scale: SiScale, refine: usize) -> Self {
        let mut sampler = Refined::new(refine);
        sampler.update(&dns);
        let t0_dns = dns.time();
        Self { dns, sampler, evolution, scale, t0_dns, time: 0.0 }
    }

    pub fn dns(&self) -> &Dns {
        &self.dns
    }
    pub fn scale(&self) -> SiScale {
        self.scale
    }
    pub fn evolution(&self) -> Evolution {
        self.evolution
    }

    /// Boxed, for code that takes `Box<dyn WindField>`.
    pub fn boxed(self) -> Box<dyn WindField> {
        Box::new(self)
    }

    fn to_dns(&self, points: &[Point<2>]) -> Vec<[f64; 2]> {
        let s = 1.0 / self.scale.length_m;
        points.iter().map(|p| [p.x * s, p.y * s]).collect()
    }
}

impl WindField for DnsWind {
    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, dt: f64) {
        self.time += dt;
        if self.evolution == Evolution::Evolving {
            self.dns.advance_to(self.t0_dns + self.time / self.scale.time_s);
            self.sampler.update(&self.dns);
        }
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        let p = self.to_dns(points);
        let mut v = vec![[0.0; 2]; p.len()];
        self.sampler.velocity(&p, &mut v);
        let s = self.scale.velocity();
        for (o, v) in out.iter_mut().zip(&v) {
            *o = Point::<2>::new(v[0] * s, v[1] * s);
        }
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        let p = self.to_dns(points);
        self.sampler.vorticity(&p, &mut out[..p.len()]);
        let s = 1.0 / self.scale.time_s;
        out[..p.len()].iter_mut().for_each(|w| *w *= s);
    }
}
