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
        self.inverse_from_split(fill, phys, kx_keep, work, s, 1);
    }

    // The public entry points differ only in the split they pass to `inverse_from_split`: one
    // signature each, so that callers name the threading they need.
    /// [`Fft2::inverse_from`] on the calling thread only (same bits): for callers that hold a
    /// lock or a `OnceLock` initialisation, where a rayon join could make this thread steal a
    /// task that waits on the same lock.
    pub fn inverse_from_sequential(
        &self,
        fill: impl Fn(usize, &mut [Complex64]) + Sync,
        phys: &mut [f64],
        kx_keep: usize,
        work: &mut [Complex64],
        s: &mut Fft2Scratch,
    ) {
        self.inverse_from_split(fill, phys, kx_keep, work, s, usize::MAX);
    }

    /// The inverse transform with rayon splitting no finer than `min_len` chunks per task
    /// (`usize::MAX`: no split, so no join).
    fn inverse_from_split(
        &self,
        fill: impl Fn(usize, &mut [Complex64]) + Sync,
        phys: &mut [f64],
        kx_keep: usize,
        work: &mut [Complex64],
        s: &mut Fft2Scratch,
        min_len: usize,
    ) {
        let (n, nkx) = (self.n, self.nkx());
        let keep = kx_keep.min(nkx - 1) + 1;
        let col = &self.col_inv;
        work[..keep * n].par_chunks_mut(n * CHUNK_ROWS).enumerate().with_min_len(min_len).for_each_init(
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
        s.rows
            .par_chunks_mut(nkx * CHUNK_ROWS)
            .zip(phys.par_chunks_mut(n * CHUNK_ROWS))
            .enumerate()
            .with_min_len(min_len)
            .for_each_init(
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

/// Buffers of [`Fft2::products`]: the two fields' column-transformed spectra (kx rows) and the
/// two products' half spectra in row blocks, plus per-task scratch.
#[derive(Clone, Debug, Default)]
pub struct PairScratch {
    cols_a: Vec<Complex64>,
    cols_b: Vec<Complex64>,
    blocks_p: Vec<Complex64>,
    blocks_q: Vec<Complex64>,
    /// Per task of the row pass: the c2r/r2c scratch, the block's half-spectrum rows of both
    /// fields, four physical rows.
    row_scr: Vec<Complex64>,
    row_half: Vec<Complex64>,
    row_phys: Vec<f64>,
    /// Per task of the column passes: the column FFT's scratch and the two gathered kx rows.
    col_scr: Vec<Complex64>,
    col_tp: Vec<Complex64>,
    col_tq: Vec<Complex64>,
}

/// Physical rows per task of the fused row pass (two c2r, the products, two r2c: ≈ 90 KB at
/// 512²); also the run length of the blocked transposes (8 complex = two cache lines).
const FUSED_ROWS: usize = 8;

impl Fft2 {
    /// Spectral rows per task of a column pass over `keep` rows: an even split over the pool.
    fn col_chunk(keep: usize) -> usize {
        let tasks = 8 * rayon::current_num_threads().max(1);
        keep.div_ceil(tasks).max(1)
    }

    /// The pseudo-spectral product of two fields in one sweep over memory: a, b = inverse
    /// transforms of the spectral rows `fill_a(kx, row)`, `fill_b(kx, row)` (kx ≤ kx_keep, the
    /// others zero); per physical row, `point(a, b, p, q)` forms two product rows (and returns a
    /// value whose maximum over rows is returned); then P, Q = forward transforms (normalised),
    /// and `combine(kx, P_row, Q_row, out_row)` writes the output's spectral rows kx ≤ kx_keep
    /// (the other rows of `out` are not touched). Equal, to round-off, to [`Fft2::inverse_from`]
    /// twice, the pointwise products and [`Fft2::forward`] twice, without the physical fields
    /// ever leaving a task's cache.
    ///
    /// The transposes between the column and row passes move runs of [`FUSED_ROWS`] complex
    /// numbers: the products' half spectra are stored per block of physical rows
    /// (`blocks[b][kx][dj]`), which the row pass owns and the last column pass gathers.
    ///
    /// One long function on purpose: the three passes are one loop nest over the same task-local
    /// scratch (the point of the fusion); split into functions, each would take the whole set of
    /// buffers again.
    #[allow(clippy::too_many_arguments)]
    pub fn products(
        &self,
        fill_a: impl Fn(usize, &mut [Complex64]) + Sync,
        fill_b: impl Fn(usize, &mut [Complex64]) + Sync,
        point: impl Fn(&[f64], &[f64], &mut [f64], &mut [f64]) -> f64 + Sync,
        combine: impl Fn(usize, &[Complex64], &[Complex64], &mut [Complex64]) + Sync,
        out: &mut [Complex64],
        kx_keep: usize,
        s: &mut PairScratch,
    ) -> f64 {
        let (n, nkx) = (self.n, self.nkx());
        let keep = kx_keep.min(nkx - 1) + 1;
        for v in [&mut s.cols_a, &mut s.cols_b, &mut s.blocks_p, &mut s.blocks_q] {
            v.resize(keep * n, Complex64::default());
        }
        let cc = Self::col_chunk(keep);
        // Per-task buffers, kept between calls (no allocation in a step).
        let col_tasks = keep.div_ceil(cc);
        let col_len = self.col_inv.get_inplace_scratch_len().max(self.col_fwd.get_inplace_scratch_len()).max(1);
        let row_tasks = n.div_ceil(FUSED_ROWS);
        let (c2r, r2c) = (&self.c2r, &self.r2c);
        let (c2r_len, r2c_len) = (c2r.get_scratch_len(), r2c.get_scratch_len());
        let row_len = c2r_len.max(r2c_len).max(1);
        s.col_scr.resize(col_tasks * col_len, Complex64::default());
        s.col_tp.resize(col_tasks * cc * n, Complex64::default());
        s.col_tq.resize(col_tasks * cc * n, Complex64::default());
        s.row_scr.resize(row_tasks * row_len, Complex64::default());
        s.row_half.resize(row_tasks * 2 * FUSED_ROWS * nkx, Complex64::default());
        s.row_phys.resize(row_tasks * 4 * n, 0.0);
        // 1. Column (ky) inverse transforms of both fields.
        let col = &self.col_inv;
        s.cols_a
            .par_chunks_mut(n * cc)
            .zip(s.cols_b.par_chunks_mut(n * cc))
            .zip(s.col_scr.par_chunks_mut(col_len))
            .enumerate()
            .for_each(|(ci, ((wa, wb), scr))| {
                for (d, (ra, rb)) in wa.chunks_mut(n).zip(wb.chunks_mut(n)).enumerate() {
                    fill_a(ci * cc + d, ra);
                    fill_b(ci * cc + d, rb);
                }
                let scr = &mut scr[..col.get_inplace_scratch_len()];
                col.process_with_scratch(wa, scr);
                col.process_with_scratch(wb, scr);
            });
        // 2. Per block of physical rows: gather, c2r both, products, r2c both, store the block.
        let (ca, cb) = (&s.cols_a[..], &s.cols_b[..]);
        let max = s
            .blocks_p
            .par_chunks_mut(keep * FUSED_ROWS)
            .zip(s.blocks_q.par_chunks_mut(keep * FUSED_ROWS))
            .zip(s.row_scr.par_chunks_mut(row_len))
            .zip(s.row_half.par_chunks_mut(2 * FUSED_ROWS * nkx))
            .zip(s.row_phys.par_chunks_mut(4 * n))
            .enumerate()
            .map(|(bi, ((((bp, bq), scr), half), phys))| {
                let j0 = bi * FUSED_ROWS;
                let nb = bp.len() / keep;
                let (ha, hb) = half.split_at_mut(FUSED_ROWS * nkx);
                for (src, h) in [(ca, &mut *ha), (cb, &mut *hb)] {
                    for kx in 0..keep {
                        for (dj, v) in src[kx * n + j0..kx * n + j0 + nb].iter().enumerate() {
                            h[dj * nkx + kx] = *v;
                        }
                    }
                }
                let (a, rest) = phys.split_at_mut(n);
                let (b, rest) = rest.split_at_mut(n);
                let (p, q) = rest.split_at_mut(n);
                let mut m = f64::NEG_INFINITY;
                for dj in 0..nb {
                    for (h, dst) in [(&mut *ha, &mut *a), (&mut *hb, &mut *b)] {
                        let row = &mut h[dj * nkx..(dj + 1) * nkx];
                        row[keep..].iter_mut().for_each(|r| *r = Complex64::default());
                        // Real-signal constraints (round-off only: the kx = 0 row is Hermitian).
                        row[0].im = 0.0;
                        row[nkx - 1].im = 0.0;
                        c2r.process_with_scratch(row, dst, &mut scr[..c2r_len]).expect("c2r lengths");
                    }
                    m = m.max(point(a, b, p, q));
                    // The r2c outputs reuse the gathered rows (consumed above).
                    let (ra, rb) = (&mut ha[dj * nkx..(dj + 1) * nkx], &mut hb[dj * nkx..(dj + 1) * nkx]);
                    r2c.process_with_scratch(p, ra, &mut scr[..r2c_len]).expect("r2c lengths");
                    r2c.process_with_scratch(q, rb, &mut scr[..r2c_len]).expect("r2c lengths");
                }
                for (h, blk) in [(&*ha, &mut *bp), (&*hb, &mut *bq)] {
                    for kx in 0..keep {
                        for (dj, o) in blk[kx * nb..(kx + 1) * nb].iter_mut().enumerate() {
                            *o = h[dj * nkx + kx];
                        }
                    }
                }
                m
            })
            .reduce(|| f64::NEG_INFINITY, f64::max);
        // 3. Column (ky) forward transforms of both products and the spectral combination.
        let (bp, bq) = (&s.blocks_p[..], &s.blocks_q[..]);
        let col = &self.col_fwd;
        let scale = 1.0 / (n * n) as f64;
        out[..keep * n]
            .par_chunks_mut(n * cc)
            .zip(s.col_scr.par_chunks_mut(col_len))
            .zip(s.col_tp.par_chunks_mut(n * cc))
            .zip(s.col_tq.par_chunks_mut(n * cc))
            .enumerate()
            .for_each(|(ci, (((o, scr), tp), tq))| {
                let kx0 = ci * cc;
                let rows = o.len() / n;
                let (tp, tq) = (&mut tp[..rows * n], &mut tq[..rows * n]);
                gather_blocks(bp, keep, n, kx0, tp);
                gather_blocks(bq, keep, n, kx0, tq);
                let scr = &mut scr[..col.get_inplace_scratch_len()];
                col.process_with_scratch(tp, scr);
                col.process_with_scratch(tq, scr);
                for (d, orow) in o.chunks_mut(n).enumerate() {
                    let (prow, qrow) = (&mut tp[d * n..(d + 1) * n], &mut tq[d * n..(d + 1) * n]);
                    prow.iter_mut().chain(qrow.iter_mut()).for_each(|c| *c *= scale);
                    combine(kx0 + d, prow, qrow, orow);
                }
            });
        max
    }
}

/// Copies the kx rows kx0.. (as many as `out` holds, each of length n) out of the row blocks
/// `blocks` (block b holds physical rows j0 = b·FUSED_ROWS.., as `[kx][dj]` over `keep` rows).
fn gather_blocks(blocks: &[Complex64], keep: usize, n: usize, kx0: usize, out: &mut [Complex64]) {
    let m = out.len() / n;
    for (bi, blk) in blocks.chunks(keep * FUSED_ROWS).enumerate() {
        let (j0, nb) = (bi * FUSED_ROWS, blk.len() / keep);
        for d in 0..m {
            let kx = kx0 + d;
            copy_run(&mut out[d * n + j0..d * n + j0 + nb], &blk[kx * nb..(kx + 1) * nb]);
        }
    }
}

/// `dst.copy_from_slice(src)` for the transposes' runs: a full run of [`FUSED_ROWS`] is copied
/// as one fixed-size array, inline (`copy_from_slice` of a run-time length calls `memmove`, and
/// at 128 bytes per call the call was 10 % of a single-thread 512² step in `perf`).
#[inline(always)]
fn copy_run(dst: &mut [Complex64], src: &[Complex64]) {
    match (<&mut [Complex64; FUSED_ROWS]>::try_from(&mut *dst), <&[Complex64; FUSED_ROWS]>::try_from(src)) {
        (Ok(d), Ok(s)) => *d = *s,
        _ => dst.copy_from_slice(src),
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
    fn fused_products_equal_the_separate_transforms() {
        // 36 is not a multiple of the row block: the last block is partial.
        for n in [32usize, 36] {
            let f = Fft2::new(n);
            let keep = n / 3;
            let mut s = Fft2Scratch::default();
            let mut spec = |seed: u64| {
                let mut phys: Vec<f64> =
                    (0..n * n).map(|i| ((i as u64 * 2654435761 + seed * 97) % 1000) as f64 / 500.0 - 1.0).collect();
                let mut sp = vec![Complex64::default(); f.spec_len()];
                f.forward(&mut phys, &mut sp, keep, &mut s);
                sp
            };
            let (sa, sb) = (spec(1), spec(2));
            let combine = |kx: usize, p: &[Complex64], q: &[Complex64], o: &mut [Complex64]| {
                for (i, c) in o.iter_mut().enumerate() {
                    *c = p[i] * (kx as f64 + 1.0) + q[i] * Complex64::new(0.0, 1.0 + i as f64);
                }
            };
            let point = |a: &[f64], b: &[f64], p: &mut [f64], q: &mut [f64]| {
                let mut m = f64::NEG_INFINITY;
                for i in 0..a.len() {
                    p[i] = a[i] * b[i];
                    q[i] = b[i] * b[i] - a[i] * a[i];
                    m = m.max(a[i].abs() + b[i].abs());
                }
                m
            };
            // Separate: two inverse transforms, the products, two forward transforms.
            let mut work = vec![Complex64::default(); f.spec_len()];
            let (mut a, mut b) = (vec![0.0; n * n], vec![0.0; n * n]);
            f.inverse(&sa, &mut a, keep, &mut work, &mut s);
            f.inverse(&sb, &mut b, keep, &mut work, &mut s);
            let (mut p, mut q) = (vec![0.0; n * n], vec![0.0; n * n]);
            let want_max = point(&a, &b, &mut p, &mut q);
            let (mut sp, mut sq) = (vec![Complex64::default(); f.spec_len()], vec![Complex64::default(); f.spec_len()]);
            f.forward(&mut p, &mut sp, keep, &mut s);
            f.forward(&mut q, &mut sq, keep, &mut s);
            let mut want = vec![Complex64::default(); f.spec_len()];
            for kx in 0..=keep {
                let r = kx * n..(kx + 1) * n;
                combine(kx, &sp[r.clone()], &sq[r.clone()], &mut want[r]);
            }
            // Fused.
            let mut got = vec![Complex64::new(7.0, 7.0); f.spec_len()];
            let mut ps = PairScratch::default();
            for _ in 0..2 {
                let max = f.products(
                    |kx, row| row.copy_from_slice(&sa[kx * n..(kx + 1) * n]),
                    |kx, row| row.copy_from_slice(&sb[kx * n..(kx + 1) * n]),
                    point,
                    combine,
                    &mut got,
                    keep,
                    &mut ps,
                );
                assert!((max - want_max).abs() < 1e-12, "n {n}: max {max} vs {want_max}");
                let scale = want.iter().map(|c| c.norm()).fold(0.0, f64::max);
                for (i, (g, w)) in got.iter().zip(&want).enumerate().take((keep + 1) * n) {
                    assert!((g - w).norm() < 1e-13 * scale, "n {n}, index {i}: {g} vs {w}");
                }
                // Rows above kx_keep are not touched.
                assert!(got[(keep + 1) * n..].iter().all(|c| *c == Complex64::new(7.0, 7.0)));
            }
        }
    }

    #[test]
    fn the_sequential_inverse_gives_the_same_bits() {
        let n = 64;
        let f = Fft2::new(n);
        let mut s = Fft2Scratch::default();
        let mut phys: Vec<f64> = (0..n * n).map(|i| ((i * 7919) % 257) as f64 / 128.0 - 1.0).collect();
        let mut spec = vec![Complex64::default(); f.spec_len()];
        f.forward(&mut phys, &mut spec, n / 3, &mut s);
        let mut work = spec.clone();
        let fill = |kx: usize, row: &mut [Complex64]| row.copy_from_slice(&spec[kx * n..(kx + 1) * n]);
        let (mut a, mut b) = (vec![0.0; n * n], vec![1.0; n * n]);
        f.inverse_from(fill, &mut a, n / 3, &mut work, &mut s);
        f.inverse_from_sequential(fill, &mut b, n / 3, &mut work, &mut Fft2Scratch::default());
        assert_eq!(a, b);
    }

    #[test]
    fn wavenumbers() {
        assert_eq!(wavenumber(0, 8), 0);
        assert_eq!(wavenumber(3, 8), 3);
        assert_eq!(wavenumber(4, 8), -4);
        assert_eq!(wavenumber(7, 8), -1);
    }
}
