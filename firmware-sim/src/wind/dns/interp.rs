//! Velocity and vorticity of the DNS at off-grid points.
//!
//! The fields are evaluated on a grid refined `refine`× by zero-padding the (band-limited)
//! spectrum — exact at the refined nodes — and interpolated between nodes by tensor-product cubic
//! Lagrange (4×4 nodes). [`exact`] evaluates the Fourier sum itself at the points, the reference
//! the interpolation is measured against (tests; docs/physics.md (the DNS section)).

use std::f64::consts::TAU;

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::fft2::{wavenumber, Fft2, Fft2Scratch};
use super::ops::{derive, Deriv};
use super::vorticity::Dns;

/// Point batches at least this large are interpolated in parallel.
pub const PAR_POINTS: usize = 4096;

/// Fields (u, v, Γ) sampled on an m×m grid, m = refine·n.
#[derive(Clone, Debug)]
pub struct Refined {
    refine: usize,
    m: usize,
    fft: Option<Fft2>,
    pub u: Vec<f64>,
    pub v: Vec<f64>,
    pub g: Vec<f64>,
    spec: Vec<Complex64>,
    padded: Vec<Complex64>,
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
            g: Vec::new(),
            spec: Vec::new(),
            padded: Vec::new(),
            work: Vec::new(),
            scratch: Fft2Scratch::default(),
        }
    }

    pub fn refine(&self) -> usize {
        self.refine
    }

    /// Resamples u, v, Γ of `dns` on the refined grid.
    pub fn update(&mut self, dns: &Dns) {
        let n = dns.params().n;
        let m = n * self.refine;
        if self.m != m {
            let f = Fft2::new(m);
            self.spec = vec![Complex64::default(); dns.fft().spec_len()];
            self.padded = vec![Complex64::default(); f.spec_len()];
            self.work = self.padded.clone();
            self.u = vec![0.0; m * m];
            self.v = self.u.clone();
            self.g = self.u.clone();
            self.fft = Some(f);
            self.m = m;
        }
        let ops = dns.ops();
        let kmax = ops.kmax;
        let fft = self.fft.as_ref().expect("planned");
        for (which, dst) in [(Some(Deriv::U), &mut self.u), (Some(Deriv::V), &mut self.v), (None, &mut self.g)] {
            let src: &[Complex64] = match which {
                Some(d) => {
                    derive(ops, dns.omega(), &mut self.spec, d);
                    &self.spec
                }
                None => dns.omega(),
            };
            // Zero-pad: same (kx, ky) on the larger grid.
            self.padded.iter_mut().for_each(|c| *c = Complex64::default());
            for kx in 0..=kmax {
                for q in 0..n {
                    let ky = wavenumber(q, n);
                    if ky.unsigned_abs() as usize > kmax {
                        continue;
                    }
                    let qm = ky.rem_euclid(m as i64) as usize;
                    self.padded[kx * m + qm] = src[kx * n + q];
                }
            }
            fft.inverse(&self.padded, dst, kmax, &mut self.work, &mut self.scratch);
        }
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
        out.par_iter_mut().zip(points.par_iter()).for_each(|(o, p)| {
            *o = Stencil::new(p[0], p[1], self.m).apply(&self.g, self.m);
        });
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
