//! Parallel 2-D real FFT on an N×N 2π-periodic grid (`realfft` rows, `rustfft` columns, `rayon`).
//!
//! Layouts:
//! - physical: `f[j * n + i]` = f(x_i, y_j), x_i = 2π i / n (row j is one y).
//! - spectral (transposed, so the column transforms are contiguous):
//!   `F[kx * n + q]` for `kx ∈ 0..=n/2`, `q ∈ 0..n` with ky = q (q < n/2) or q − n.
//!
//! Normalisation: f(x) = Σ_k F_k e^{i k·x}, i.e. `forward` divides by n². Transforms may be pruned
//! to the rows `kx ≤ kx_keep` (the rest are zero after 2/3 dealiasing), which saves a third of the
//! column work.

use std::sync::Arc;

use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

/// Rows per rayon task in the row/column passes.
const CHUNK_ROWS: usize = 16;

/// FFT plans for one grid size.
#[derive(Clone)]
pub struct Fft2 {
    n: usize,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    col_fwd: Arc<dyn Fft<f64>>,
    col_inv: Arc<dyn Fft<f64>>,
}

impl std::fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fft2").field("n", &self.n).finish()
    }
}

/// Working memory for one transform (the row-major half spectrum).
#[derive(Clone, Debug, Default)]
pub struct Fft2Scratch {
    rows: Vec<Complex64>,
}

impl Fft2 {
    /// Plans for an `n`×`n` grid (`n` even).
    pub fn new(n: usize) -> Self {
        let mut rp = RealFftPlanner::<f64>::new();
        let mut cp = FftPlanner::<f64>::new();
        Self {
            n,
            r2c: rp.plan_fft_forward(n),
            c2r: rp.plan_fft_inverse(n),
            col_fwd: cp.plan_fft_forward(n),
            col_inv: cp.plan_fft_inverse(n),
        }
    }

    /// Grid size n.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Number of kx rows in the spectral layout, n/2 + 1.
    pub fn nkx(&self) -> usize {
        self.n / 2 + 1
    }

    /// Length of a spectral array.
    pub fn spec_len(&self) -> usize {
        self.nkx() * self.n
    }

    /// Physical field → spectrum (normalised), computing only rows `kx ≤ kx_keep`; other rows are
    /// set to zero. `phys` is used as scratch (garbage afterwards).
    pub fn forward(&self, phys: &mut [f64], spec: &mut [Complex64], kx_keep: usize, s: &mut Fft2Scratch) {
        let (n, nkx) = (self.n, self.nkx());
        s.rows.resize(n * nkx, Complex64::default());
        let r2c = &self.r2c;
        phys.par_chunks_mut(n * CHUNK_ROWS).zip(s.rows.par_chunks_mut(nkx * CHUNK_ROWS)).for_each_init(
            || r2c.make_scratch_vec(),
            |scr, (inp, out)| {
                for (a, b) in inp.chunks_mut(n).zip(out.chunks_mut(nkx)) {
                    r2c.process_with_scratch(a, b, scr).expect("r2c lengths");
                }
            },
        );
        let keep = kx_keep.min(nkx - 1) + 1;
        let scale = 1.0 / (n * n) as f64;
        let (live, dead) = spec.split_at_mut(keep * n);
        dead.par_iter_mut().for_each(|c| *c = Complex64::default());
        let rows = &s.rows;
        let col = &self.col_fwd;
        live.par_chunks_mut(n * CHUNK_ROWS).enumerate().for_each_init(
            || vec![Complex64::default(); col.get_inplace_scratch_len()],
            |scr, (ci, out)| {
                let kx0 = ci * CHUNK_ROWS;
                transpose_into(rows, nkx, kx0, out, n);
                col.process_with_scratch(out, scr);
                out.iter_mut().for_each(|c| *c *= scale);
            },
        );
    }

    /// Spectrum → physical field. Only rows `kx ≤ kx_keep` of `spec` are read (the rest must be
    /// zero). `spec` is left untouched; `work` is a spectral-sized buffer used as scratch.
    pub fn inverse(
        &self,
        spec: &[Complex64],
        phys: &mut [f64],
        kx_keep: usize,
        work: &mut [Complex64],
        s: &mut Fft2Scratch,
    ) {
        let n = self.n;
        self.inverse_from(|kx, w| w.copy_from_slice(&spec[kx * n..(kx + 1) * n]), phys, kx_keep, work, s);
    }

    /// As [`Fft2::inverse`], with the spectral rows produced by `fill(kx, row)` (rows
    /// `kx ≤ kx_keep`; the others are zero) — fuses spectral pre-multiplication into the transform.
    pub fn inverse_from(
        &self,
        fill: impl Fn(usize, &mut [Complex64]) + Sync,
        phys: &mut [f64],
        kx_keep: usize,
        work: &mut [Complex64],
        s: &mut Fft2Scratch,
    ) {
        let (n, nkx) = (self.n, self.nkx());
        let keep = kx_keep.min(nkx - 1) + 1;
        let col = &self.col_inv;
        work[..keep * n].par_chunks_mut(n * CHUNK_ROWS).enumerate().for_each_init(
            || vec![Complex64::default(); col.get_inplace_scratch_len()],
            |scr, (ci, w)| {
                for (d, row) in w.chunks_mut(n).enumerate() {
                    fill(ci * CHUNK_ROWS + d, row);
                }
                col.process_with_scratch(w, scr);
            },
        );
        s.rows.resize(n * nkx, Complex64::default());
        let work = &work[..keep * n];
        let c2r = &self.c2r;
        s.rows.par_chunks_mut(nkx * CHUNK_ROWS).zip(phys.par_chunks_mut(n * CHUNK_ROWS)).enumerate().for_each_init(
            || c2r.make_scratch_vec(),
            |scr, (ci, (rows, out))| {
                let j0 = ci * CHUNK_ROWS;
                let nj = rows.len() / nkx;
                // Blocked transpose of the chunk's columns j0..j0+nj.
                for kx in 0..keep {
                    for (dj, v) in work[kx * n + j0..kx * n + j0 + nj].iter().enumerate() {
                        rows[dj * nkx + kx] = *v;
                    }
                }
                for (row, o) in rows.chunks_mut(nkx).zip(out.chunks_mut(n)) {
                    row[keep..].iter_mut().for_each(|r| *r = Complex64::default());
                    // Real-signal constraints (round-off only: the kx = 0 row is Hermitian).
                    row[0].im = 0.0;
                    row[nkx - 1].im = 0.0;
                    c2r.process_with_scratch(row, o, scr).expect("c2r lengths");
                }
            },
        );
    }
}

/// Copies rows kx0.. of the transposed layout out of the row-major half spectrum `rows`
/// (`rows[j * nkx + kx]`) into `out[(kx - kx0) * n + j]`.
fn transpose_into(rows: &[Complex64], nkx: usize, kx0: usize, out: &mut [Complex64], n: usize) {
    let m = out.len() / n;
    for j in 0..n {
        let src = &rows[j * nkx + kx0..j * nkx + kx0 + m];
        for (d, v) in src.iter().enumerate() {
            out[d * n + j] = *v;
        }
    }
}

/// Signed wavenumber of spectral column index `q` on an `n` grid.
pub fn wavenumber(q: usize, n: usize) -> i64 {
    if q < n / 2 {
        q as i64
    } else {
        q as i64 - n as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_single_mode() {
        let n = 32;
        let f = Fft2::new(n);
        let mut s = Fft2Scratch::default();
        let (kx, ky) = (3usize, -5i64);
        let mut phys: Vec<f64> = (0..n * n)
            .map(|idx| {
                let (i, j) = (idx % n, idx / n);
                let (x, y) = (
                    2.0 * std::f64::consts::PI * i as f64 / n as f64,
                    2.0 * std::f64::consts::PI * j as f64 / n as f64,
                );
                (kx as f64 * x + ky as f64 * y).cos()
            })
            .collect();
        let orig = phys.clone();
        let mut spec = vec![Complex64::default(); f.spec_len()];
        f.forward(&mut phys, &mut spec, n / 2, &mut s);
        // cos = (e^{ik·x} + e^{-ik·x})/2: coefficient 1/2 at (kx, ky) in the half plane.
        let q = (ky + n as i64) as usize;
        for (idx, c) in spec.iter().enumerate() {
            let want = if idx == kx * n + q { 0.5 } else { 0.0 };
            assert!((c.re - want).abs() < 1e-14 && c.im.abs() < 1e-14, "idx {idx}: {c}");
        }
        let mut work = spec.clone();
        let mut back = vec![0.0; n * n];
        f.inverse(&spec, &mut back, n / 2, &mut work, &mut s);
        for (a, b) in back.iter().zip(&orig) {
            assert!((a - b).abs() < 1e-13);
        }
    }

    #[test]
    fn wavenumbers() {
        assert_eq!(wavenumber(0, 8), 0);
        assert_eq!(wavenumber(3, 8), 3);
        assert_eq!(wavenumber(4, 8), -4);
        assert_eq!(wavenumber(7, 8), -1);
    }
}
