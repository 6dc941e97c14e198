//! The solver's immutable wavenumber tables and spectral derivatives, shared by the solver
//! ([`super::vorticity`]), its forcing ([`super::forcing`]) and the interpolation
//! ([`super::interp`]). Kept apart so that none of those modules imports another's internals.

use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::fft2::wavenumber;
use super::params::DnsParams;

/// Precomputed wavenumber tables (immutable during a run).
#[derive(Clone, Debug)]
pub(crate) struct Ops {
    pub n: usize,
    /// Dealiasing cut-off ⌊n/3⌋.
    pub kmax: usize,
    /// ky of each spectral column q.
    pub ky: Vec<f64>,
    /// 1/k² (0 at k = 0 and outside the dealiased set), per spectral index.
    pub inv_k2: Vec<f64>,
    /// Damping rate L(k) per spectral index (0 outside the dealiased set).
    pub lin: Vec<f64>,
    /// Dealiasing mask (1 kept, 0 dropped) per spectral column q (the kx cut is by row).
    pub keep_q: Vec<f64>,
    /// Forcing shell: (spectral index, full-plane multiplicity 2 (the entry and its Hermitian
    /// partner), |k|²). For kx = 0 only ky > 0 is listed; its partner is at index n − q.
    pub shell: Vec<(usize, f64, f64)>,
}

impl Ops {
    pub(crate) fn new(p: &DnsParams) -> Self {
        let n = p.n;
        let kmax = n / 3;
        let nkx = n / 2 + 1;
        let ky: Vec<f64> = (0..n).map(|q| wavenumber(q, n) as f64).collect();
        let keep_q: Vec<f64> =
            (0..n).map(|q| if wavenumber(q, n).unsigned_abs() as usize <= kmax { 1.0 } else { 0.0 }).collect();
        let mut inv_k2 = vec![0.0; nkx * n];
        let mut lin = vec![0.0; nkx * n];
        let mut shell = Vec::new();
        for kx in 0..=kmax {
            for q in 0..n {
                let idx = kx * n + q;
                let k2 = (kx * kx) as f64 + ky[q] * ky[q];
                if keep_q[q] == 0.0 || k2 == 0.0 {
                    continue;
                }
                inv_k2[idx] = 1.0 / k2;
                lin[idx] = p.nu_hypo / (k2 * k2) + p.nu_hyper * k2.powi(8);
                let k = k2.sqrt();
                // Half plane: kx = 0 with ky < 0 duplicates ky > 0 (Hermitian); count ky > 0 only.
                if k >= p.k_inj - 0.5 * p.shell_width && k < p.k_inj + 0.5 * p.shell_width && (kx > 0 || ky[q] > 0.0) {
                    shell.push((idx, 2.0, k2));
                }
            }
        }
        Self { n, kmax, ky, inv_k2, lin, keep_q, shell }
    }

    /// Full-plane weight of a spectral row kx (Hermitian pairs counted twice).
    #[inline]
    pub fn weight(&self, kx: usize) -> f64 {
        if kx == 0 || kx == self.n / 2 {
            1.0
        } else {
            2.0
        }
    }
}

#[derive(Clone, Copy)]
pub(crate) enum Deriv {
    U,
    V,
    /// ∂_x Γ.
    GradX,
    /// ∂_y Γ.
    GradY,
}

/// out = the spectral field `which` of Γ̂ (on the rows kx ≤ kmax).
pub(crate) fn derive(ops: &Ops, omega: &[Complex64], out: &mut [Complex64], which: Deriv) {
    let n = ops.n;
    let rows = (ops.kmax + 1) * n;
    out[..rows].par_chunks_mut(n).enumerate().for_each(|(kx, o)| derive_row(ops, omega, kx, o, which));
}

/// One spectral row kx of the field `which`.
#[inline]
pub(crate) fn derive_row(ops: &Ops, omega: &[Complex64], kx: usize, o: &mut [Complex64], which: Deriv) {
    let n = ops.n;
    let g = &omega[kx * n..(kx + 1) * n];
    let kxf = kx as f64;
    let ik2 = &ops.inv_k2[kx * n..(kx + 1) * n];
    for q in 0..n {
        let ik = match which {
            Deriv::U => ops.ky[q] * ik2[q],
            Deriv::V => -kxf * ik2[q],
            // Inside the dealiased set only (where 1/k² is set, or k = 0 where Γ̂ = 0).
            Deriv::GradX => kxf * ik2[q].signum(),
            Deriv::GradY => ops.ky[q] * ik2[q].signum(),
        };
        // multiply by i·ik
        o[q] = Complex64::new(-g[q].im * ik, g[q].re * ik);
    }
}
