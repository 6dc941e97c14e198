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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::dns::DnsParams;
    use proptest::prelude::*;

    fn small_dns() -> Dns {
        let p = DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, ..DnsParams::seed_paper() };
        let mut d = Dns::new(p).unwrap();
        d.set_random_spectrum(2, 1.0, 10.0, -5.0 / 3.0, 1e-2);
        d
    }

    #[test]
    fn frozen_keeps_the_flow_evolving_moves_it() {
        let scale = SiScale { length_m: 10.0, time_s: 2.0 };
        let pts = vec![Point::<2>::new(3.0, 7.0), Point::<2>::new(-40.0, 12.5)];
        let mut frozen = DnsWind::new(small_dns(), Evolution::Frozen, scale, 2);
        let mut evolving = DnsWind::new(small_dns(), Evolution::Evolving, scale, 2);
        let mut a0 = vec![Point::<2>::zeros(); 2];
        frozen.velocity(&pts, &mut a0);
        frozen.advance(4.0);
        evolving.advance(4.0);
        let (mut a1, mut b1) = (vec![Point::<2>::zeros(); 2], vec![Point::<2>::zeros(); 2]);
        frozen.velocity(&pts, &mut a1);
        evolving.velocity(&pts, &mut b1);
        assert_eq!(a0, a1);
        assert!((a1[0] - b1[0]).norm() > 1e-6 * a1[0].norm());
        assert_eq!(frozen.time(), 4.0);
        // 4 s of wind time is 2 DNS time units.
        assert!((evolving.dns().time() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn si_scaling_of_velocity_and_vorticity() {
        let d = small_dns();
        let unit = DnsWind::new(d.clone(), Evolution::Frozen, SiScale::default(), 2);
        let scale = SiScale::matching(100.0, 5.0, 0.2);
        assert!((scale.velocity() - 25.0).abs() < 1e-12);
        let si = DnsWind::new(d, Evolution::Frozen, scale, 2);
        let p_dns = [Point::<2>::new(1.0, 2.0)];
        let p_si = [p_dns[0] * scale.length_m];
        let (mut u0, mut u1) = ([Point::<2>::zeros()], [Point::<2>::zeros()]);
        unit.velocity(&p_dns, &mut u0);
        si.velocity(&p_si, &mut u1);
        assert!((u1[0] - u0[0] * scale.velocity()).norm() < 1e-12 * u1[0].norm());
        let (mut w0, mut w1) = ([0.0], [0.0]);
        unit.vorticity(&p_dns, &mut w0);
        si.vorticity(&p_si, &mut w1);
        assert!((w1[0] - w0[0] / scale.time_s).abs() < 1e-12 * w1[0].abs());
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        /// The box is periodic: shifting a point by whole box lengths leaves U unchanged.
        #[test]
        fn periodic_in_the_box(x in -50.0f64..50.0, y in -50.0f64..50.0, i in -3i32..3, j in -3i32..3) {
            let w = DnsWind::new(small_dns(), Evolution::Frozen, SiScale::default(), 2);
            let l = std::f64::consts::TAU;
            let (mut a, mut b) = ([Point::<2>::zeros()], [Point::<2>::zeros()]);
            w.velocity(&[Point::<2>::new(x, y)], &mut a);
            w.velocity(&[Point::<2>::new(x + i as f64 * l, y + j as f64 * l)], &mut b);
            prop_assert!((a[0] - b[0]).norm() < 1e-9 * (1.0 + a[0].norm()));
        }
    }
}
