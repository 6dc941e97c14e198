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
///
/// Evolving: the solver takes its own CFL steps; between the two snapshots bracketing the wind's
/// time the fields are interpolated linearly in time (so a swarm stepping faster than the DNS
/// costs only interpolation, and a slower one costs the DNS steps in between).
#[derive(Clone, Debug)]
pub struct DnsWind {
    dns: Dns,
    prev: Refined,
    next: Refined,
    t_prev: f64,
    t_next: f64,
    evolution: Evolution,
    scale: SiScale,
    t0_dns: f64,
    time: f64,
}

impl DnsWind {
    /// Wraps `dns` (its current time becomes wind time 0). `refine` is the spectral refinement of
    /// the interpolation grid (2 recommended; see `interp`).
    pub fn new(mut dns: Dns, evolution: Evolution, scale: SiScale, refine: usize) -> Self {
        let mut prev = Refined::new(refine);
        prev.update(&dns);
        let t0_dns = dns.time();
        let mut next = prev.clone();
        if evolution == Evolution::Evolving {
            dns.step_at_most(f64::INFINITY);
            next.update(&dns);
        }
        let t_next = dns.time();
        Self { dns, prev, next, t_prev: t0_dns, t_next, evolution, scale, t0_dns, time: 0.0 }
    }

    /// Loads a spun-up state (`stencil-sim dns spinup --out FILE`) and wraps it; with `expect`, the
    /// file's physical parameters must match.
    pub fn from_state_file(
        path: &std::path::Path,
        expect: Option<&super::DnsParams>,
        evolution: Evolution,
        scale: SiScale,
        refine: usize,
    ) -> Result<Self, super::state_file::StateFileError> {
        Ok(Self::new(super::state_file::load(path, expect)?, evolution, scale, refine))
    }

    /// The solver (when evolving it runs up to one step ahead of the wind's clock).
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

    /// Time-interpolation weight of the later snapshot.
    fn weight(&self) -> f64 {
        if self.evolution == Evolution::Frozen || self.t_next <= self.t_prev {
            return 0.0;
        }
        let t = self.t0_dns + self.time / self.scale.time_s;
        ((t - self.t_prev) / (self.t_next - self.t_prev)).clamp(0.0, 1.0)
    }
}

impl WindField for DnsWind {
    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, dt: f64) {
        self.time += dt;
        if self.evolution == Evolution::Evolving {
            let t = self.t0_dns + self.time / self.scale.time_s;
            while t > self.t_next {
                std::mem::swap(&mut self.prev, &mut self.next);
                self.t_prev = self.t_next;
                self.dns.step_at_most(f64::INFINITY);
                self.next.update(&self.dns);
                self.t_next = self.dns.time();
            }
        }
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        let p = self.to_dns(points);
        let mut a = vec![[0.0; 2]; p.len()];
        self.prev.velocity_blend(Some((&self.next, self.weight())), &p, &mut a);
        let s = self.scale.velocity();
        for (o, v) in out.iter_mut().zip(&a) {
            *o = Point::<2>::new(v[0] * s, v[1] * s);
        }
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        let p = self.to_dns(points);
        let out = &mut out[..p.len()];
        self.prev.vorticity(&p, out);
        let w = self.weight();
        if w > 0.0 {
            let mut b = vec![0.0; p.len()];
            self.next.vorticity(&p, &mut b);
            out.iter_mut().zip(&b).for_each(|(a, b)| *a += w * (b - *a));
        }
        let s = 1.0 / self.scale.time_s;
        out.iter_mut().for_each(|w| *w *= s);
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
        // 4 s of wind time is 2 DNS time units; the solver is at most one step ahead.
        let t = evolving.dns().time();
        assert!((2.0..2.0 + evolving.dns().params().dt_max + 1e-12).contains(&t), "{t}");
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

#[cfg(test)]
mod time_interp_tests {
    use super::*;
    use crate::wind::dns::DnsParams;

    /// The evolving wind's field depends only on its time, not on how the swarm stepped there:
    /// 37 small steps and one jump give the same (time-interpolated) field.
    #[test]
    fn evolving_wind_interpolates_between_snapshots() {
        let p = DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, dt_max: 0.05, ..DnsParams::seed_paper() };
        let mut d = Dns::new(p).unwrap();
        d.set_random_spectrum(4, 1.0, 10.0, -5.0 / 3.0, 1e-2);
        let mut a = DnsWind::new(d.clone(), Evolution::Evolving, SiScale::default(), 2);
        let mut b = DnsWind::new(d, Evolution::Evolving, SiScale::default(), 2);
        for _ in 0..37 {
            a.advance(0.003);
        }
        b.advance(37.0 * 0.003);
        let pts = [Point::<2>::new(1.0, 2.0), Point::<2>::new(4.0, 0.5)];
        let (mut ua, mut ub) = ([Point::<2>::zeros(); 2], [Point::<2>::zeros(); 2]);
        a.velocity(&pts, &mut ua);
        b.velocity(&pts, &mut ub);
        for (x, y) in ua.iter().zip(&ub) {
            assert!((x - y).norm() < 1e-12 * x.norm(), "{x} vs {y}");
        }
    }
}
