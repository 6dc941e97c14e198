//! Velocity and vorticity of the DNS at off-grid points.
//!
//! The fields are evaluated on a grid refined `refine`× by zero-padding the (band-limited)
//! spectrum — exact at the refined nodes — and interpolated between nodes by tensor-product cubic
//! Lagrange (4×4 nodes). [`exact`] evaluates the Fourier sum itself at the points, the reference
//! the interpolation is measured against (tests; docs/physics.md (the DNS section)).

use std::f64::consts::TAU;
use std::sync::OnceLock;

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::fft2::{wavenumber, Fft2, Fft2Scratch};
use super::ops::{Deriv, Ops};
use super::vorticity::Dns;

/// Point batches at least this large are interpolated in parallel.
pub const PAR_POINTS: usize = 4096;

/// Fields (u, v, Γ) sampled on an m×m grid, m = refine·n. u and v are resampled at every
/// [`Refined::update`]; Γ only when first asked for ([`Refined::vorticity`]), from a copy of the
/// snapshot's Γ̂ — the swarms read U only, and each resampling is a transform on the m² grid.
#[derive(Clone, Debug)]
pub struct Refined {
    refine: usize,
    m: usize,
    fft: Option<Fft2>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    g: OnceLock<Vec<f64>>,
    /// Γ̂ of the snapshot, rows kx ≤ kmax of the n-grid layout.
    omega: Vec<Complex64>,
    n: usize,
    kmax: usize,
    work: Vec<Complex64>,
    scratch: Fft2Scratch,
}

impl Refined {
    /// Empty sampler for refinement factor `refine` (≥ 1); fill with [`Refined::update`].
    pub fn new(refine: usize) -> Self {
        Self {
            refine: refine.max(1),
            m: 0,
            fft: None,
            u: Vec::new(),
            v: Vec::new(),
            g: OnceLock::new(),
            omega: Vec::new(),
            n: 0,
            kmax: 0,
            work: Vec::new(),
            scratch: Fft2Scratch::default(),
        }
    }

    pub fn refine(&self) -> usize {
        self.refine
    }

    /// Resamples u, v of `dns` on the refined grid (Γ on demand, see [`Refined::g`]).
    pub fn update(&mut self, dns: &Dns) {
        let n = dns.params().n;
        let m = n * self.refine;
        if self.m != m {
            let f = Fft2::new(m);
            self.work = vec![Complex64::default(); f.spec_len()];
            self.u = vec![0.0; m * m];
            self.v = self.u.clone();
            self.fft = Some(f);
            self.m = m;
        }
        let ops = dns.ops();
        let kmax = ops.kmax;
        (self.n, self.kmax) = (n, kmax);
        let live = (kmax + 1) * n;
        self.omega.resize(live, Complex64::default());
        self.omega.copy_from_slice(&dns.omega()[..live]);
        self.g = OnceLock::new();
        let fft = self.fft.as_ref().expect("planned");
        for (which, dst) in [(Deriv::U, &mut self.u), (Deriv::V, &mut self.v)] {
            fft.inverse_from(
                |kx, row| {
                    pad_row(n, m, kmax, &self.omega[kx * n..(kx + 1) * n], row);
                    derive_row_in_place(ops, kx, m, row, which);
                },
                dst,
                kmax,
                &mut self.work,
                &mut self.scratch,
            );
        }
    }

    /// Γ on the refined grid (transformed at the first call after an update, on the calling
    /// thread: inside the `OnceLock` initialisation a rayon join could steal a task that calls
    /// this again and deadlock).
    pub fn g(&self) -> &[f64] {
        self.g.get_or_init(|| {
            let (n, m, kmax) = (self.n, self.m, self.kmax);
            let fft = self.fft.as_ref().expect("updated before use");
            let mut g = vec![0.0; m * m];
            let mut work = vec![Complex64::default(); fft.spec_len()];
            let omega = &self.omega;
            fft.inverse_from_sequential(
                |kx, row| pad_row(n, m, kmax, &omega[kx * n..(kx + 1) * n], row),
                &mut g,
                kmax,
                &mut work,
                &mut Fft2Scratch::default(),
            );
            g
        })
    }

    /// Velocity at `points` (DNS units, any real coordinates; the box is periodic).
    pub fn velocity(&self, points: &[[f64; 2]], out: &mut [[f64; 2]]) {
        self.velocity_blend(None, points, out);
    }

    /// (1 − w)·U_self + w·U_later at `points`, with `later = Some((other, w))` (two snapshots on
    /// the same grid: one stencil per point serves both); U_self with `None`. Batches smaller
    /// than [`PAR_POINTS`] run on the calling thread (a swarm's lookup inside a parallel run).
    pub fn velocity_blend(&self, later: Option<(&Refined, f64)>, points: &[[f64; 2]], out: &mut [[f64; 2]]) {
        let m = self.m;
        let one = |p: &[f64; 2]| {
            let st = Stencil::new(p[0], p[1], m);
            let a = [st.apply(&self.u, m), st.apply(&self.v, m)];
            match later {
                Some((b, w)) if w > 0.0 => {
                    debug_assert_eq!(b.m, m);
                    let b = [st.apply(&b.u, m), st.apply(&b.v, m)];
                    [a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1])]
                }
                _ => a,
            }
        };
        if points.len() < PAR_POINTS {
            out.iter_mut().zip(points).for_each(|(o, p)| *o = one(p));
        } else {
            out.par_iter_mut().zip(points.par_iter()).for_each(|(o, p)| *o = one(p));
        }
    }

    /// Vorticity at `points`.
    pub fn vorticity(&self, points: &[[f64; 2]], out: &mut [f64]) {
        let g = self.g();
        out.par_iter_mut().zip(points.par_iter()).for_each(|(o, p)| {
            *o = Stencil::new(p[0], p[1], self.m).apply(g, self.m);
        });
    }
}

/// Row kx of the zero-padded spectrum: the n-grid row `src`'s dealiased entries at the same
/// (kx, ky) on the m grid, zero elsewhere.
fn pad_row(n: usize, m: usize, kmax: usize, src: &[Complex64], row: &mut [Complex64]) {
    row.iter_mut().for_each(|c| *c = Complex64::default());
    for (q, c) in src.iter().enumerate() {
        let ky = wavenumber(q, n);
        if ky.unsigned_abs() as usize <= kmax {
            row[ky.rem_euclid(m as i64) as usize] = *c;
        }
    }
}

/// Applies the spectral factor of `which` (u or v from Γ̂, as `ops::derive`) to a padded row kx on
/// the m grid, in place.
fn derive_row_in_place(ops: &Ops, kx: usize, m: usize, row: &mut [Complex64], which: Deriv) {
    let n = ops.n;
    let kxf = kx as f64;
    for (qm, c) in row.iter_mut().enumerate() {
        let ky = wavenumber(qm, m);
        if ky.unsigned_abs() as usize > ops.kmax {
            continue;
        }
        let q = ky.rem_euclid(n as i64) as usize;
        let ik2 = ops.inv_k2[kx * n + q];
        let ik = match which {
            Deriv::U => ops.ky[q] * ik2,
            Deriv::V => -kxf * ik2,
            _ => unreachable!("velocity components only"),
        };
        *c = Complex64::new(-c.im * ik, c.re * ik);
    }
}

/// The 4×4 cubic-Lagrange stencil around one point.
struct Stencil {
    ix: [usize; 4],
    iy: [usize; 4],
    wx: [f64; 4],
    wy: [f64; 4],
}

impl Stencil {
    fn new(x: f64, y: f64, m: usize) -> Self {
        let (ix, wx) = axis(x, m);
        let (iy, wy) = axis(y, m);
        Self { ix, iy, wx, wy }
    }

    fn apply(&self, f: &[f64], m: usize) -> f64 {
        let mut s = 0.0;
        for (jy, wy) in self.iy.iter().zip(&self.wy) {
            let row = &f[jy * m..(jy + 1) * m];
            let r: f64 = self.ix.iter().zip(&self.wx).map(|(i, w)| w * row[*i]).sum();
            s += wy * r;
        }
        s
    }
}

/// Node indices i−1..i+2 (periodic) and cubic Lagrange weights for coordinate `x` on an m grid.
fn axis(x: f64, m: usize) -> ([usize; 4], [f64; 4]) {
    let s = x.rem_euclid(TAU) / TAU * m as f64;
    let i0 = s.floor();
    let t = s - i0;
    let i0 = i0 as i64;
    let idx = [-1i64, 0, 1, 2].map(|d| (i0 + d).rem_euclid(m as i64) as usize);
    let w = [
        -t * (t - 1.0) * (t - 2.0) / 6.0,
        (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0,
        -(t + 1.0) * t * (t - 2.0) / 2.0,
        (t + 1.0) * t * (t - 1.0) / 6.0,
    ];
    (idx, w)
}

/// Exact Fourier-sum velocity of `dns` at `points` (cost ∝ modes × points; the reference).
pub fn exact(dns: &Dns, points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let ops = dns.ops();
    let (n, kmax) = (ops.n, ops.kmax);
    let om = dns.omega();
    points
        .par_iter()
        .map(|p| {
            let ex: Vec<Complex64> = (0..=kmax).map(|kx| Complex64::cis(kx as f64 * p[0])).collect();
            let ey: Vec<Complex64> = (0..n).map(|q| Complex64::cis(wavenumber(q, n) as f64 * p[1])).collect();
            let (mut u, mut v) = (0.0, 0.0);
            for (kx, exk) in ex.iter().enumerate() {
                let w = ops.weight(kx);
                let (mut su, mut sv) = (Complex64::default(), Complex64::default());
                for (q, eyq) in ey.iter().enumerate() {
                    let i = kx * n + q;
                    let psi = om[i] * ops.inv_k2[i] * eyq;
                    su += psi * ops.ky[q];
                    sv += psi * kx as f64;
                }
                // u = Σ i ky ψ̂ e^{ik·x}, v = Σ −i kx ψ̂ e^{ik·x}; Re(i z) = −Im z.
                u += w * (-(su * exk).im);
                v += w * (sv * exk).im;
            }
            [u, v]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::dns::DnsParams;

    /// Γ at a refined-grid node from the Fourier sum, Γ(x) = Σ Γ̂_k e^{ik·x} (half plane, weighted).
    fn exact_vorticity(dns: &Dns, p: [f64; 2]) -> f64 {
        let ops = dns.ops();
        let n = ops.n;
        let mut s = 0.0;
        for kx in 0..=ops.kmax {
            for q in 0..n {
                let k = [kx as f64, ops.ky[q]];
                let e = Complex64::cis(k[0] * p[0] + k[1] * p[1]);
                s += ops.weight(kx) * (dns.omega()[kx * n + q] * e).re;
            }
        }
        s
    }

    /// Many tasks of a 4-thread pool ask for the same snapshot's vorticity at once: the first
    /// transforms Γ, the others wait for it (no deadlock, one answer).
    #[test]
    fn concurrent_vorticity_requests_share_one_transform() {
        let mut d = Dns::zero(DnsParams::scaled(32)).unwrap();
        d.set_random_spectrum(5, 1.0, 10.0, -5.0 / 3.0, 1e-2);
        let mut r = Refined::new(2);
        r.update(&d);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
        let node = [[TAU * 3.0 / 64.0, TAU * 10.0 / 64.0]];
        let got: Vec<f64> = pool.install(|| {
            (0..64)
                .into_par_iter()
                .map(|_| {
                    let mut w = [0.0];
                    r.vorticity(&node, &mut w);
                    w[0]
                })
                .collect()
        });
        let want = exact_vorticity(&d, node[0]);
        assert!(got.iter().all(|&w| w == got[0]), "one transform, one answer");
        assert!((got[0] - want).abs() < 1e-12 * want.abs().max(1.0), "{} vs {want}", got[0]);
    }

    #[test]
    fn vorticity_is_transformed_on_demand_and_follows_each_update() {
        let mut d = Dns::zero(DnsParams::scaled(32)).unwrap();
        d.set_random_spectrum(3, 1.0, 10.0, -5.0 / 3.0, 1e-2);
        let mut r = Refined::new(2);
        r.update(&d);
        assert!(r.g.get().is_none(), "an update transforms u and v only");
        let node = [[TAU * 7.0 / 64.0, TAU * 45.0 / 64.0]];
        let mut w = [0.0];
        r.vorticity(&node, &mut w);
        let want = exact_vorticity(&d, node[0]);
        assert!((w[0] - want).abs() < 1e-12 * want.abs().max(1.0), "{} vs {want}", w[0]);
        // The next snapshot's Γ, not the cached one.
        for _ in 0..5 {
            d.step_fixed(0.05);
        }
        r.update(&d);
        r.vorticity(&node, &mut w);
        let want2 = exact_vorticity(&d, node[0]);
        assert!((want2 - want).abs() > 1e-6, "the flow moved");
        assert!((w[0] - want2).abs() < 1e-12 * want2.abs().max(1.0), "{} vs {want2}", w[0]);
    }
}
