//! The synthetic multi-scale turbulent field of the seed's Supplement §1, eqs. S1–S5.
//!
//! U(r, t) = V₀ Σₙ [Aₙ cos(kₙ·r + ωₙt) + Bₙ sin(kₙ·r + ωₙt)] (eq. S1) with
//! Aₙ = aₙ(cos φₙ, −sin φₙ), Bₙ = bₙ(−cos φₙ, sin φₙ), kₙ = kₙ(sin φₙ, cos φₙ) (eq. S2),
//! |aₙ|² = |bₙ|² = E(kₙ)Δkₙ, E(k) = C k^(−5/3) (eqs. S3–S4), kₙ linear / algebraic / geometric
//! between 2π/ζ and 2π/η (eq. S5), ωₙ = λ √(kₙ³ E(kₙ)).
//!
//! Evaluation. With aₙ = bₙ > 0 (the literal reading) Aₙ and Bₙ are parallel, Bₙ = −Aₙ, so each
//! mode is êₙ aₙ (cos ψ − sin ψ) = êₙ aₙ √2 cos(ψ + π/4), êₙ = (cos φₙ, −sin φₙ) ⟂ kₙ: one cosine
//! per mode and point — an exact rewrite of S1, not an approximation. The modes are stored
//! struct-of-arrays in `f64x4` lanes (padding lanes carry zero weight) and the cosine is an own
//! polynomial (`cos_pi4`, the angle in half-turns) on four lanes at a time.
//!
//! SIMD is chosen at run time, not by a global `target-cpu`: `multiversion` compiles the
//! per-point kernels and the phase update for x86-64 with AVX2 + FMA and for the build's own
//! target, and the first call picks one by CPU detection (cached). Results are deterministic per
//! machine; the AVX2 path gives the same bits as the former `target-cpu=x86-64-v3` build; the
//! baseline rounds differently (no FMA, another order of the lane sum; see `kernel_paths_agree`).
//!
//! Note U is not periodic in the box L: the directions k̂ₙ are random, so kₙ·L is no multiple of 2π.

use std::f64::consts::{FRAC_PI_4, PI, SQRT_2, TAU};

use multiversion::multiversion;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use stencil::formation::Point;
use wide::f64x4;

use super::WindField;

/// How the wavenumber magnitudes kₙ are spread between k₁ = 2π/ζ and k_{N_k} = 2π/η (eq. S5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KDistribution {
    /// kₙ = k₁ + (n − 1)(k_{N_k} − k₁)/(N_k − 1); equal to the paper's n k₁ when η = ζ/N_k.
    #[default]
    Linear,
    /// kₙ = k₁ n^α, α = ln(ζ/η)/ln N_k.
    Algebraic,
    /// kₙ = k₁ α^(n−1), α = (ζ/η)^(1/(N_k−1)).
    Geometric,
}

/// How the time phase of each mode is advanced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PhaseMode {
    /// The literal S1: phase = λ ω⁰ₙ t with the current λ — jumps whenever λ is re-drawn.
    /// Default, for reproducing the figures.
    #[default]
    Literal,
    /// phase += λ ω⁰ₙ δt each step: U stays continuous in time (for flying the demo).
    Accumulated,
}

/// The random unsteadiness factor λ of ωₙ = λ √(kₙ³ E(kₙ)) (Supplement §1: re-drawn every 20th
/// step from a Gaussian of mean 1 and standard deviation 0.25).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LambdaSpec {
    pub mean: f64,
    pub std: f64,
    /// Re-draw every `period` steps; 0 keeps λ = `mean` constant (the paper's movies).
    pub period: u64,
}

impl Default for LambdaSpec {
    fn default() -> Self {
        Self { mean: 1.0, std: 0.25, period: 20 }
    }
}

impl LambdaSpec {
    /// λ fixed at `value`.
    pub fn constant(value: f64) -> Self {
        Self { mean: value, std: 0.0, period: 0 }
    }
}

/// Parameters of the synthetic field, in the paper's units (lengths in ring radii R_s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SyntheticParams {
    /// V₀, the dimensionless strength.
    pub v0: f64,
    /// C of E(k) = C k^(−5/3).
    pub c: f64,
    /// N_k, the number of modes.
    pub n_modes: usize,
    /// ζ, the largest length scale (the paper: the box L = 20 R_s).
    pub zeta: f64,
    /// η, the smallest length scale; default ζ/N_k, so that linear kₙ = n k₁ as in the paper.
    #[serde(default)]
    pub eta: Option<f64>,
    #[serde(default)]
    pub distribution: KDistribution,
    #[serde(default)]
    pub lambda: LambdaSpec,
    #[serde(default)]
    pub phase: PhaseMode,
    /// Seed of the realisations; realisation r uses ChaCha8 stream r of this seed.
    pub seed: u64,
    /// Where the bots' coordinate origin sits in the field's frame: U_bots(r) = U_S1(r + offset).
    /// The experiments put the ring (centred on 0) at the box centre, offset = (L/2, L/2).
    #[serde(default)]
    pub offset: [f64; 2],
    /// Option (not in the paper): an extra uniform random spatial phase per mode. The literal S2
    /// has none, so every mode has phase π/4 + ωₙt at the field's origin and the ensemble is not
    /// homogeneous (its mean ⟨U⟩(r) ∝ Σ aₙ J₁(kₙ|r|) ≠ 0 near the origin). Default false.
    #[serde(default)]
    pub random_phase: bool,
}

impl Default for SyntheticParams {
    /// The paper's field: V₀ = 1, C = 0.5, N_k = 500, ζ = L = 20 R_s, linear kₙ.
    fn default() -> Self {
        Self {
            v0: 1.0,
            c: 0.5,
            n_modes: 500,
            zeta: 20.0,
            eta: None,
            distribution: KDistribution::Linear,
            lambda: LambdaSpec::default(),
            phase: PhaseMode::Literal,
            seed: 0,
            offset: [0.0, 0.0],
            random_phase: false,
        }
    }
}

/// A parameter that failed validation.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("synthetic wind: {what} must be {rule}, got {got}")]
pub struct ParamError {
    pub what: &'static str,
    pub rule: &'static str,
    pub got: String,
}

impl SyntheticParams {
    /// η actually used.
    pub fn eta(&self) -> f64 {
        self.eta.unwrap_or(self.zeta / self.n_modes as f64)
    }

    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |what, rule, got: String| Err(ParamError { what, rule, got });
        if !(self.v0.is_finite() && self.v0 >= 0.0) {
            return bad("V0", "finite and >= 0", self.v0.to_string());
        }
        if !(self.c.is_finite() && self.c > 0.0) {
            return bad("C", "finite and > 0", self.c.to_string());
        }
        if self.n_modes < 1 {
            return bad("N_k", ">= 1", self.n_modes.to_string());
        }
        let eta = self.eta();
        if !(self.zeta.is_finite() && eta > 0.0 && (eta < self.zeta || (self.n_modes == 1 && eta <= self.zeta))) {
            return bad("zeta, eta", "finite with 0 < eta < zeta", format!("zeta {}, eta {eta}", self.zeta));
        }
        let l = &self.lambda;
        if !(l.mean.is_finite() && l.std.is_finite() && l.std >= 0.0) {
            return bad("lambda", "finite mean and std >= 0", format!("{l:?}"));
        }
        Ok(())
    }

    /// The wavenumber magnitudes kₙ, n = 1..N_k (eq. S5).
    pub fn wavenumbers(&self) -> Vec<f64> {
        let n = self.n_modes;
        let k1 = TAU / self.zeta;
        let kn = TAU / self.eta();
        if n == 1 {
            return vec![k1];
        }
        let ratio = self.zeta / self.eta();
        (1..=n)
            .map(|i| match self.distribution {
                KDistribution::Linear => k1 + (i - 1) as f64 * (kn - k1) / (n - 1) as f64,
                KDistribution::Algebraic => k1 * (i as f64).powf(ratio.ln() / (n as f64).ln()),
                KDistribution::Geometric => k1 * ratio.powf((i - 1) as f64 / (n - 1) as f64),
            })
            .collect()
    }
}

/// Δkₙ of eq. S4 for sorted kₙ (a single mode gets Δk = k₁).
pub fn delta_k(k: &[f64]) -> Vec<f64> {
    let n = k.len();
    if n == 1 {
        return vec![k[0]];
    }
    (0..n)
        .map(|i| match i {
            0 => (k[1] - k[0]) / 2.0,
            i if i == n - 1 => (k[n - 1] - k[n - 2]) / 2.0,
            i => (k[i + 1] - k[i - 1]) / 2.0,
        })
        .collect()
}

/// E(k) = C k^(−5/3).
pub fn kolmogorov(c: f64, k: f64) -> f64 {
    c * k.powf(-5.0 / 3.0)
}

/// 1.5·2⁵²: adding it rounds |y| < 2⁵¹ to the nearest integer, which then sits in the low
/// mantissa bits (bit 0 = its parity); subtracting it again gives the integer as an f64.
const ROUND_MAGIC: f64 = 6755399441055744.0;
/// cos(π r) ≈ Σ cⱼ (r²)ʲ on |r| ≤ 1/2, highest power first (Horner): the degree-7 Chebyshev fit
/// in s = r² on [0, 1/4] (mpmath `chebyfit`, 40 digits), max error 1.9e−15 (2.1e−15 evaluated
/// in f64).
const COS_PI_POLY: [f64; 8] = [
    -0.0001004164642205389,
    0.0019278700526981333,
    -0.025806531975921563,
    0.23533058831317874,
    -1.3352627661817635,
    4.058712126333295,
    -4.934802200543686,
    0.9999999999999981,
];

/// cos(π h) of four lanes, h in half-turns (|h| < 2⁵¹): n = round(h), r = h − n ∈ [−½, ½]
/// (exact: Sterbenz), cos(π h) = (−1)ⁿ cos(π r) with cos(π r) from [`COS_PI_POLY`]. The
/// polynomial's 2e−15 is the only error: the reduction is exact, and forming h costs one
/// rounding (≈ 1.1e−16·|ψ| in radians), as forming ψ itself did with the former radian argument
/// and its two-part π. Taking the angle in half-turns saves the reduction's multiply and two
/// FMAs (the per-mode kₙ/π and phases/π are stored instead; `fast_cosine_matches_libm`).
/// Mul/add/FMA and a sign flip only: vectorises on any x86-64 level, unlike `wide`'s `sin_cos`,
/// whose quadrant logic falls back to scalar code without SSE4.1 (the bench `wind` measured
/// 95 M mode-evals/s with it on the baseline target). `avx2::cos_pi4` is the same sequence of
/// operations in AVX2 + FMA (the sign taken from the rounded integer's low bit).
#[inline(always)]
fn cos_pi4(h: f64x4) -> f64x4 {
    let magic = f64x4::splat(ROUND_MAGIC);
    let t = h + magic;
    let r = h - (t - magic);
    let s = r * r;
    let mut p = f64x4::splat(COS_PI_POLY[0]);
    for &c in &COS_PI_POLY[1..] {
        p = p.mul_add(s, f64x4::splat(c));
    }
    let (t, p) = (t.to_array(), p.to_array());
    f64x4::from(std::array::from_fn::<f64, 4, _>(|l| f64::from_bits(p[l].to_bits() ^ (t[l].to_bits() << 63))))
}

/// The per-mode lanes that the per-point kernels read (struct-of-arrays, 4 modes per group;
/// padding lanes have zero weight).
#[derive(Clone, Debug)]
struct Modes {
    /// kₙ/π (the kernels take the angle in half-turns, see [`cos_pi4`]).
    kx: Vec<f64x4>,
    ky: Vec<f64x4>,
    /// Weight of cos(ψ + π/4) in U_x: √2 V₀ aₙ êₙ,x.
    wx: Vec<f64x4>,
    wy: Vec<f64x4>,
    /// Vorticity weight √2 V₀ aₙ kₙ (of sin(ψ + π/4), with sign: Γ = Σ wΓ sin).
    wg: Vec<f64x4>,
    /// (Current time phase of each mode plus π/4 plus the spatial phase, wrapped to [0, 2π)) / π.
    phase: Vec<f64x4>,
}

/// U at each point with `wide`'s `f64x4` as compiled for the build's target (SSE2 on a plain
/// x86-64 build, NEON on aarch64): the baseline path.
#[inline]
fn velocity_baseline(m: &Modes, points: &[Point<2>], out: &mut [Point<2>]) {
    for (p, o) in points.iter().zip(out.iter_mut()) {
        let (x, y) = (f64x4::splat(p.x), f64x4::splat(p.y));
        let (mut ux, mut uy) = (f64x4::ZERO, f64x4::ZERO);
        for ((((kx, ky), ph), wx), wy) in m.kx.iter().zip(&m.ky).zip(&m.phase).zip(&m.wx).zip(&m.wy) {
            let c = cos_pi4(kx.mul_add(x, ky.mul_add(y, *ph)));
            ux = wx.mul_add(c, ux);
            uy = wy.mul_add(c, uy);
        }
        *o = Point::<2>::new(ux.reduce_add(), uy.reduce_add());
    }
}

/// Γ at each point: Σ √2 V₀ aₙ kₙ sin(ψₙ + π/4) (baseline path).
#[inline]
fn vorticity_baseline(m: &Modes, points: &[Point<2>], out: &mut [f64]) {
    for (p, o) in points.iter().zip(out.iter_mut()) {
        let (x, y) = (f64x4::splat(p.x), f64x4::splat(p.y));
        let mut w = f64x4::ZERO;
        for (((kx, ky), ph), wg) in m.kx.iter().zip(&m.ky).zip(&m.phase).zip(&m.wg) {
            // sin θ = cos(θ − π/2)
            let s = cos_pi4(kx.mul_add(x, ky.mul_add(y, *ph)) - f64x4::splat(0.5));
            w = wg.mul_add(s, w);
        }
        *o = w.reduce_add();
    }
}

/// The AVX2 + FMA path. `wide` selects its implementation by compile-time
/// `cfg(target_feature)`, so the baseline functions above, compiled into a
/// `#[target_feature(enable = "avx2,fma")]` clone, would still run two SSE2 halves with an
/// unfused `mul_add`; and LLVM's autovectoriser did not turn plain `[f64; 4]` loops into ymm code
/// reliably (it left them scalar or xmm). So these kernels use `std::arch` intrinsics — safe to
/// call inside functions compiled with the features, and these functions are safe to call only
/// from such functions, i.e. from the dispatcher's AVX2 clone. They repeat the baseline's
/// operations in the same order with what `wide` does under `target-cpu=x86-64-v3` (fused
/// multiply-adds, its horizontal sum), so this path gives the same bits as that former build.
/// A build with AVX2 + FMA enabled for the whole crate (`-C target-cpu=…`) does not need this
/// module: there `wide` itself compiles to these instructions, and Rust would not let the
/// dispatcher's default version call `#[target_feature]` functions safely (globally enabled
/// features do not count).
#[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
mod avx2 {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_castpd256_pd128, _mm256_castpd_si256, _mm256_castsi256_pd,
        _mm256_extractf128_pd, _mm256_fmadd_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_set_pd, _mm256_setzero_pd,
        _mm256_slli_epi64, _mm256_sub_pd, _mm256_xor_pd, _mm_add_pd, _mm_add_sd, _mm_cvtsd_f64, _mm_unpackhi_pd,
    };

    use stencil::formation::Point;
    use wide::f64x4;

    use super::{Modes, COS_PI_POLY, ROUND_MAGIC};

    #[inline]
    #[target_feature(enable = "avx,avx2,fma")]
    fn load(v: f64x4) -> __m256d {
        let [a, b, c, d] = v.to_array();
        _mm256_set_pd(d, c, b, a)
    }

    /// (l₀ + l₂) + (l₁ + l₃), as `wide`'s AVX `reduce_add`.
    #[inline]
    #[target_feature(enable = "avx,avx2,fma")]
    fn reduce_add(v: __m256d) -> f64 {
        let lo = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd::<1>(v));
        _mm_cvtsd_f64(_mm_add_sd(lo, _mm_unpackhi_pd(lo, lo)))
    }

    /// `super::cos_pi4` in AVX2 + FMA.
    #[inline]
    #[target_feature(enable = "avx,avx2,fma")]
    pub(super) fn cos_pi4(h: __m256d) -> __m256d {
        let magic = _mm256_set1_pd(ROUND_MAGIC);
        let t = _mm256_add_pd(h, magic);
        let r = _mm256_sub_pd(h, _mm256_sub_pd(t, magic));
        let s = _mm256_mul_pd(r, r);
        let mut p = _mm256_set1_pd(COS_PI_POLY[0]);
        for &c in &COS_PI_POLY[1..] {
            p = _mm256_fmadd_pd(p, s, _mm256_set1_pd(c));
        }
        // (−1)ⁿ: n's parity is t's lowest mantissa bit; move it to the sign bit.
        _mm256_xor_pd(p, _mm256_castsi256_pd(_mm256_slli_epi64::<63>(_mm256_castpd_si256(t))))
    }

    /// Two points per pass: their two Horner chains are independent, so the FMA units are
    /// not left waiting on one chain's latency (each point's operations, hence its bits, are
    /// those of the one-point loop).
    #[target_feature(enable = "avx,avx2,fma")]
    pub(super) fn velocity(m: &Modes, points: &[Point<2>], out: &mut [Point<2>]) {
        let pairs = points.len() / 2;
        for (p, o) in points.chunks_exact(2).zip(out.chunks_exact_mut(2)) {
            let (xa, ya) = (_mm256_set1_pd(p[0].x), _mm256_set1_pd(p[0].y));
            let (xb, yb) = (_mm256_set1_pd(p[1].x), _mm256_set1_pd(p[1].y));
            let (mut uxa, mut uya) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            let (mut uxb, mut uyb) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            for ((((kx, ky), ph), wx), wy) in m.kx.iter().zip(&m.ky).zip(&m.phase).zip(&m.wx).zip(&m.wy) {
                let (kx, ky, ph) = (load(*kx), load(*ky), load(*ph));
                let ca = cos_pi4(_mm256_fmadd_pd(kx, xa, _mm256_fmadd_pd(ky, ya, ph)));
                let cb = cos_pi4(_mm256_fmadd_pd(kx, xb, _mm256_fmadd_pd(ky, yb, ph)));
                let (wx, wy) = (load(*wx), load(*wy));
                uxa = _mm256_fmadd_pd(wx, ca, uxa);
                uya = _mm256_fmadd_pd(wy, ca, uya);
                uxb = _mm256_fmadd_pd(wx, cb, uxb);
                uyb = _mm256_fmadd_pd(wy, cb, uyb);
            }
            o[0] = Point::<2>::new(reduce_add(uxa), reduce_add(uya));
            o[1] = Point::<2>::new(reduce_add(uxb), reduce_add(uyb));
        }
        velocity_one(m, &points[2 * pairs..], &mut out[2 * pairs..]);
    }

    /// One point per pass (the odd point left over by [`velocity`]).
    #[target_feature(enable = "avx,avx2,fma")]
    fn velocity_one(m: &Modes, points: &[Point<2>], out: &mut [Point<2>]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            let (x, y) = (_mm256_set1_pd(p.x), _mm256_set1_pd(p.y));
            let (mut ux, mut uy) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            for ((((kx, ky), ph), wx), wy) in m.kx.iter().zip(&m.ky).zip(&m.phase).zip(&m.wx).zip(&m.wy) {
                let c = cos_pi4(_mm256_fmadd_pd(load(*kx), x, _mm256_fmadd_pd(load(*ky), y, load(*ph))));
                ux = _mm256_fmadd_pd(load(*wx), c, ux);
                uy = _mm256_fmadd_pd(load(*wy), c, uy);
            }
            *o = Point::<2>::new(reduce_add(ux), reduce_add(uy));
        }
    }

    #[target_feature(enable = "avx,avx2,fma")]
    pub(super) fn vorticity(m: &Modes, points: &[Point<2>], out: &mut [f64]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            let (x, y) = (_mm256_set1_pd(p.x), _mm256_set1_pd(p.y));
            let mut w = _mm256_setzero_pd();
            for (((kx, ky), ph), wg) in m.kx.iter().zip(&m.ky).zip(&m.phase).zip(&m.wg) {
                let psi = _mm256_fmadd_pd(load(*kx), x, _mm256_fmadd_pd(load(*ky), y, load(*ph)));
                let s = cos_pi4(_mm256_sub_pd(psi, _mm256_set1_pd(0.5)));
                w = _mm256_fmadd_pd(load(*wg), s, w);
            }
            *o = reduce_add(w);
        }
    }

    /// `cos_pi4` on an array, for the tests.
    #[cfg(test)]
    #[target_feature(enable = "avx,avx2,fma")]
    pub(super) fn cos_pi4_array(x: [f64; 4]) -> [f64; 4] {
        let c = cos_pi4(_mm256_set_pd(x[3], x[2], x[1], x[0]));
        let (lo, hi) = (_mm256_castpd256_pd128(c), _mm256_extractf128_pd::<1>(c));
        let high = |v| _mm_cvtsd_f64(_mm_unpackhi_pd(v, v));
        [_mm_cvtsd_f64(lo), high(lo), _mm_cvtsd_f64(hi), high(hi)]
    }
}

// The run-time dispatch. `multiversion` compiles each function below once for x86-64 with
// AVX2 + FMA and once for the build's own target, detects the CPU on the first call
// (`is_x86_feature_detected!`) and caches the choice in a static; its generated dispatcher holds
// the only `unsafe` (calling a `#[target_feature]` clone after detecting the features).
// `match_target!` compiles the `avx2::` arm only into the AVX2 clone, where calling those
// functions is safe. On other architectures only the baseline exists. A build with AVX2 + FMA
// enabled statically (`-C target-cpu=…`) skips the detection and runs the baseline functions,
// which `wide` then compiles to the same AVX2 + FMA operations. Keep the target lists equal.

#[multiversion(targets("x86_64+avx+avx2+fma"))]
fn velocity_dispatch(m: &Modes, points: &[Point<2>], out: &mut [Point<2>]) {
    #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
    multiversion::target::match_target! {
        "x86_64+avx+avx2+fma" => avx2::velocity(m, points, out),
        _ => velocity_baseline(m, points, out),
    }
    #[cfg(not(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma")))))]
    velocity_baseline(m, points, out)
}

#[multiversion(targets("x86_64+avx+avx2+fma"))]
fn vorticity_dispatch(m: &Modes, points: &[Point<2>], out: &mut [f64]) {
    #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
    multiversion::target::match_target! {
        "x86_64+avx+avx2+fma" => avx2::vorticity(m, points, out),
        _ => vorticity_baseline(m, points, out),
    }
    #[cfg(not(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma")))))]
    vorticity_baseline(m, points, out)
}

/// The per-step phase update of `advance`: θₙ = wrap(λ ω⁰ₙ t) (literal) or wrap(θₙ + λ ω⁰ₙ δt)
/// (accumulated, `step` = δt), phaseₙ = (θₙ + phase0ₙ)/π (half-turns). The same `wide` code on both paths, without
/// FMA, so the phases are bit-identical; it is dispatched only so that `floor` compiles to one
/// instruction (x86-64 without SSE4.1 has none: there `wide` calls libm's `floor` per lane).
#[multiversion(targets("x86_64+avx+avx2+fma"))]
fn update_phases(
    theta: &mut [f64x4],
    omega0: &[f64x4],
    phase0: &[f64x4],
    phase: &mut [f64x4],
    lambda: f64,
    step: f64,
    accumulated: bool,
) {
    let (lambda, step, tau) = (f64x4::splat(lambda), f64x4::splat(step), f64x4::splat(TAU));
    let inv_pi = f64x4::splat(1.0 / PI);
    let wrap = |a: f64x4| a - (a / tau).floor() * tau;
    for (th, w0) in theta.iter_mut().zip(omega0) {
        *th = if accumulated { wrap(*th + lambda * *w0 * step) } else { wrap(lambda * *w0 * step) };
    }
    for ((ph, th), p0) in phase.iter_mut().zip(theta.iter()).zip(phase0) {
        *ph = (*th + *p0) * inv_pi;
    }
}

/// Which wind kernel this machine runs: `"x86_64+avx2+fma"` or `"baseline"` (`wide` as compiled
/// for the build's target: SSE2 on a plain x86-64 build, NEON on aarch64).
#[multiversion(targets("x86_64+avx+avx2+fma"))]
pub fn simd_path() -> &'static str {
    multiversion::target::match_target! {
        "x86_64+avx+avx2+fma" => "x86_64+avx2+fma",
        _ => "baseline",
    }
}

/// One realisation of the synthetic field (one draw of the φₙ), with its clock and λ.
#[derive(Clone, Debug)]
pub struct Synthetic {
    params: SyntheticParams,
    rng: ChaCha8Rng,
    lambda: f64,
    time: f64,
    step: u64,
    modes: Modes,
    /// ω⁰ₙ = √(kₙ³ E(kₙ)); ωₙ = λ ω⁰ₙ.
    omega0: Vec<f64x4>,
    /// The constant part of `phase`: π/4 + spatial phase.
    phase0: Vec<f64x4>,
    /// λ ω⁰ₙ t accumulated (for the accumulated phase mode), wrapped.
    theta: Vec<f64x4>,
    /// Per mode (unpadded): kₙ, aₙ, φₙ — for tests and diagnostics.
    k: Vec<f64>,
    amplitude: Vec<f64>,
    phi: Vec<f64>,
}

impl Synthetic {
    /// Realisation `realisation` of the field at t = 0.
    pub fn new(params: &SyntheticParams, realisation: u64) -> Result<Self, ParamError> {
        params.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        rng.set_stream(realisation);
        let k = params.wavenumbers();
        let dk = delta_k(&k);
        let phi: Vec<f64> = (0..k.len()).map(|_| rng.random_range(0.0..TAU)).collect();
        // Constant spatial phase of each mode: kₙ·offset (+ the optional random phase).
        let spatial: Vec<f64> = (0..k.len())
            .map(|i| {
                let shift = k[i] * (phi[i].sin() * params.offset[0] + phi[i].cos() * params.offset[1]);
                let extra = if params.random_phase { rng.random_range(0.0..TAU) } else { 0.0 };
                (shift + extra).rem_euclid(TAU)
            })
            .collect();
        let amplitude: Vec<f64> = k.iter().zip(&dk).map(|(&k, &d)| (kolmogorov(params.c, k) * d).sqrt()).collect();
        let groups = k.len().div_ceil(4);
        let lane = |f: &dyn Fn(usize) -> f64| -> Vec<f64x4> {
            (0..groups)
                .map(|g| {
                    let v: [f64; 4] = std::array::from_fn(|l| {
                        let i = 4 * g + l;
                        if i < k.len() {
                            f(i)
                        } else {
                            0.0
                        }
                    });
                    f64x4::from(v)
                })
                .collect()
        };
        let w = |i: usize| SQRT_2 * params.v0 * amplitude[i];
        let kx = lane(&|i| k[i] * phi[i].sin() / PI);
        let ky = lane(&|i| k[i] * phi[i].cos() / PI);
        let wx = lane(&|i| w(i) * phi[i].cos());
        let wy = lane(&|i| -w(i) * phi[i].sin());
        let wg = lane(&|i| w(i) * k[i]);
        let omega0 = lane(&|i| (k[i].powi(3) * kolmogorov(params.c, k[i])).sqrt());
        let phase0 = lane(&|i| FRAC_PI_4 + spatial[i]);
        let mut field = Self {
            params: params.clone(),
            rng,
            lambda: params.lambda.mean,
            time: 0.0,
            step: 0,
            modes: Modes { kx, ky, wx, wy, wg, phase: phase0.iter().map(|p| *p * f64x4::splat(1.0 / PI)).collect() },
            omega0,
            phase0,
            theta: vec![f64x4::ZERO; groups],
            k,
            amplitude,
            phi,
        };
        field.draw_lambda();
        Ok(field)
    }

    pub fn params(&self) -> &SyntheticParams {
        &self.params
    }

    /// The current λ.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    pub fn n_modes(&self) -> usize {
        self.k.len()
    }

    /// kₙ, n = 1..N_k.
    pub fn wavenumbers(&self) -> &[f64] {
        &self.k
    }

    /// aₙ = bₙ = √(E(kₙ)Δkₙ) (eq. S3; without V₀).
    pub fn amplitudes(&self) -> &[f64] {
        &self.amplitude
    }

    /// The random angles φₙ of eq. S2.
    pub fn angles(&self) -> &[f64] {
        &self.phi
    }

    fn draw_lambda(&mut self) {
        let l = self.params.lambda;
        if l.period > 0 && l.std > 0.0 {
            // std > 0 and finite was validated.
            self.lambda = Normal::new(l.mean, l.std).map(|n| n.sample(&mut self.rng)).unwrap_or(l.mean);
        }
    }

    /// U at one point.
    #[inline]
    pub fn velocity_at(&self, p: &Point<2>) -> Point<2> {
        let mut out = [Point::<2>::zeros()];
        velocity_dispatch(&self.modes, std::slice::from_ref(p), &mut out);
        out[0]
    }

    /// Γ = ∂ₓU_y − ∂_yUₓ at one point: Σ √2 V₀ aₙ kₙ sin(ψₙ + π/4).
    pub fn vorticity_at(&self, p: &Point<2>) -> f64 {
        let mut out = [0.0];
        vorticity_dispatch(&self.modes, std::slice::from_ref(p), &mut out);
        out[0]
    }
}

impl WindField for Synthetic {
    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, dt: f64) {
        self.step += 1;
        self.time += dt;
        let period = self.params.lambda.period;
        if period > 0 && self.step % period == 0 {
            self.draw_lambda();
        }
        let (step, accumulated) = match self.params.phase {
            PhaseMode::Literal => (self.time, false),
            PhaseMode::Accumulated => (dt, true),
        };
        update_phases(
            &mut self.theta,
            &self.omega0,
            &self.phase0,
            &mut self.modes.phase,
            self.lambda,
            step,
            accumulated,
        );
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        velocity_dispatch(&self.modes, points, out);
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        vorticity_dispatch(&self.modes, points, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The direct sum of eq. S1 with Aₙ, Bₙ, kₙ of eq. S2 at the field's current time phase.
    fn literal_s1(f: &Synthetic, p: &Point<2>, t_phase: &[f64]) -> Point<2> {
        let v0 = f.params.v0;
        let mut u = Point::<2>::zeros();
        for (n, &tp) in t_phase.iter().enumerate() {
            let (a, phi, k) = (f.amplitude[n], f.phi[n], f.k[n]);
            let big_a = Point::<2>::new(phi.cos(), -phi.sin()) * a;
            let big_b = Point::<2>::new(-phi.cos(), phi.sin()) * a;
            let kv = Point::<2>::new(phi.sin(), phi.cos()) * k;
            let psi = kv.dot(p) + tp;
            u += (big_a * psi.cos() + big_b * psi.sin()) * v0;
        }
        u
    }

    /// U at one point by the baseline kernel and by the dispatched one (the AVX2 + FMA kernel on a
    /// CPU that has them).
    fn velocity_paths(f: &Synthetic, p: &Point<2>) -> [(&'static str, Point<2>); 2] {
        let mut out = [Point::<2>::zeros()];
        velocity_baseline(&f.modes, std::slice::from_ref(p), &mut out);
        [("baseline", out[0]), (simd_path(), f.velocity_at(p))]
    }

    #[test]
    fn vectorised_field_equals_the_literal_sum() {
        let params = SyntheticParams { n_modes: 37, v0: 0.7, ..Default::default() };
        let mut f = Synthetic::new(&params, 3).unwrap();
        for _ in 0..45 {
            f.advance(0.01);
        }
        let t_phase: Vec<f64> = (0..f.n_modes())
            .map(|n| {
                let ph: [f64; 4] = f.theta[n / 4].into();
                ph[n % 4]
            })
            .collect();
        for p in [Point::<2>::new(0.3, -1.2), Point::<2>::new(7.0, 2.5)] {
            let slow = literal_s1(&f, &p, &t_phase);
            for (path, fast) in velocity_paths(&f, &p) {
                assert!((fast - slow).norm() < 1e-12 * (1.0 + slow.norm()), "{path}: {fast} vs {slow}");
            }
        }
        // Literal phase is λ ω⁰ t with the current λ (re-drawn at step 40).
        let w0: [f64; 4] = f.omega0[0].into();
        let expected = (f.lambda() * w0[0] * f.time()).rem_euclid(TAU);
        assert!((t_phase[0] - expected).abs() < 1e-9);
    }

    /// The dispatched kernel (two points per pass on AVX2) gives, for an odd batch, the same
    /// bits as evaluating each point alone (the one-point pass).
    #[test]
    fn a_batch_equals_its_points_one_by_one() {
        let params = SyntheticParams { n_modes: 61, ..Default::default() };
        let mut f = Synthetic::new(&params, 5).unwrap();
        f.advance(0.37);
        let pts: Vec<Point<2>> =
            (0..33).map(|i| Point::<2>::new(0.31 * i as f64 - 4.0, 1.7 - 0.13 * i as f64)).collect();
        let mut batch = vec![Point::<2>::zeros(); pts.len()];
        f.velocity(&pts, &mut batch);
        for (p, b) in pts.iter().zip(&batch) {
            assert_eq!(f.velocity_at(p), *b, "{} at {p}", simd_path());
        }
    }

    /// `cos_pi4` by the path this CPU runs (same targets as `velocity_dispatch`).
    #[multiversion(targets("x86_64+avx+avx2+fma"))]
    fn cos_pi4_dispatched(x: [f64; 4]) -> [f64; 4] {
        #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
        multiversion::target::match_target! {
            "x86_64+avx+avx2+fma" => avx2::cos_pi4_array(x),
            _ => cos_pi4(f64x4::from(x)).to_array(),
        }
        #[cfg(not(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma")))))]
        cos_pi4(f64x4::from(x)).to_array()
    }

    /// cos(π h) by libm on the exactly reduced half-turn h − 2·round(h/2) ∈ [−1, 1].
    fn cos_pi_libm(h: f64) -> f64 {
        (PI * (h - 2.0 * (h / 2.0).round())).cos()
    }

    #[test]
    fn fast_cosine_matches_libm() {
        let baseline = |x: [f64; 4]| cos_pi4(f64x4::from(x)).to_array();
        for (path, cos) in [("baseline", baseline as fn([f64; 4]) -> [f64; 4]), (simd_path(), cos_pi4_dispatched)] {
            // Half-turns up to 3·10³ (angles up to 10⁴ rad), and just around the reduction's
            // branch points h = n ± ½ (where r reaches ±½ and n changes).
            let mut worst: f64 = 0.0;
            for i in -20000..20000 {
                let h = i as f64 * 0.0233 + 0.0393;
                let hs = [h, -h, h * 7.0, i as f64 + 0.5 - 1e-12 * i as f64];
                for (got, h) in cos(hs).iter().zip(hs) {
                    worst = worst.max((got - cos_pi_libm(h)).abs());
                }
            }
            assert!(worst < 4e-15, "{path}: worst error {worst}");
            // In radians through the kernel's own conversion (the stored kₙ/π): the one
            // rounding of h adds ≈ 1e−16·|x|, so < 1e−12 for |x| ≲ 10⁴.
            let mut rad: f64 = 0.0;
            for i in -20000..20000 {
                let x = i as f64 * 0.0731 + 0.1234;
                rad = rad.max((cos([x / PI, 0.0, 0.0, 0.0])[0] - x.cos()).abs());
            }
            assert!(rad < 1e-12, "{path}: worst error {rad} in radians");
        }
    }

    /// Whether this CPU can run the AVX2 + FMA clone (what `multiversion` detects).
    fn cpu_has_avx2_fma() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// The baseline and the dispatched (AVX2 + FMA, where the CPU has it) kernels on the same
    /// field and points. They differ only in rounding (FMA's single rounding, the order of the
    /// four-lane sum) — about one ulp of ψ (|ψ| ≲ 2·10³ here) per mode, in a sum of 500 modes —
    /// so they must agree to 1e−13 · (1 + |U|) for U and 1e−13 · (1 + Σ|wΓ|) for Γ (measured on
    /// this project's x86-64 machine: 3.6e−15 and 1.7e−15). Without AVX2 + FMA the dispatched
    /// kernel is the baseline, bit for bit.
    #[test]
    fn kernel_paths_agree() {
        let avx2 = cpu_has_avx2_fma();
        assert_eq!(simd_path(), if avx2 { "x86_64+avx2+fma" } else { "baseline" });
        let mut f = Synthetic::new(&SyntheticParams { offset: [10.0, 10.0], ..Default::default() }, 4).unwrap();
        (0..1000).for_each(|_| f.advance(0.01));
        let points: Vec<Point<2>> =
            (0..64).map(|i| Point::<2>::new((i as f64 * 0.37).sin() * 3.0, (i as f64 * 0.73).cos() * 3.0)).collect();
        let weight: f64 = f.modes.wg.iter().map(|w| w.to_array().iter().map(|v| v.abs()).sum::<f64>()).sum();
        let (mut u_base, mut g_base) = (vec![Point::<2>::zeros(); points.len()], vec![0.0; points.len()]);
        velocity_baseline(&f.modes, &points, &mut u_base);
        vorticity_baseline(&f.modes, &points, &mut g_base);
        let (mut u, mut g) = (vec![Point::<2>::zeros(); points.len()], vec![0.0; points.len()]);
        f.velocity(&points, &mut u);
        f.vorticity(&points, &mut g);
        let (mut worst_u, mut worst_g): (f64, f64) = (0.0, 0.0);
        for (i, p) in points.iter().enumerate() {
            // The batch calls of the trait and the per-point ones take the same path.
            assert_eq!((u[i], g[i]), (f.velocity_at(p), f.vorticity_at(p)), "at {p}");
            worst_u = worst_u.max((u[i] - u_base[i]).norm() / (1.0 + u_base[i].norm()));
            worst_g = worst_g.max((g[i] - g_base[i]).abs() / (1.0 + weight));
        }
        if avx2 {
            assert!(worst_u < 1e-13 && worst_g < 1e-13, "AVX2 vs baseline: U {worst_u:e}, Γ {worst_g:e}");
        } else {
            assert_eq!((u, g), (u_base, g_base));
        }
    }

    #[test]
    fn linear_default_is_n_k1_and_other_distributions_hit_both_ends() {
        let p = SyntheticParams::default();
        let k = p.wavenumbers();
        let k1 = TAU / 20.0;
        assert!(k.iter().enumerate().all(|(i, &kn)| (kn - (i + 1) as f64 * k1).abs() < 1e-9));
        for d in [KDistribution::Algebraic, KDistribution::Geometric] {
            let q = SyntheticParams { distribution: d, eta: Some(0.1), n_modes: 50, ..Default::default() };
            let k = q.wavenumbers();
            assert!((k[0] - k1).abs() < 1e-12 && (k[49] - TAU / 0.1).abs() < 1e-9, "{d:?}");
            assert!(k.windows(2).all(|w| w[1] > w[0]));
        }
    }

    #[test]
    fn lambda_is_redrawn_only_at_the_period_and_constant_option_holds() {
        let mut f = Synthetic::new(&SyntheticParams::default(), 0).unwrap();
        let mut seen = vec![f.lambda()];
        for s in 1..=60 {
            f.advance(0.001);
            if s % 20 != 0 {
                assert_eq!(f.lambda(), *seen.last().unwrap(), "step {s}");
            } else {
                seen.push(f.lambda());
            }
        }
        assert!(seen.windows(2).all(|w| w[0] != w[1]));
        let params = SyntheticParams { lambda: LambdaSpec::constant(1.0), ..Default::default() };
        let mut f = Synthetic::new(&params, 0).unwrap();
        (0..100).for_each(|_| f.advance(0.001));
        assert_eq!(f.lambda(), 1.0);
    }

    /// Largest one-step change of U at a point over steps 19901..=20000 (five λ re-draws).
    fn largest_step_change(phase: PhaseMode) -> f64 {
        let mut f = Synthetic::new(&SyntheticParams { phase, ..Default::default() }, 1).unwrap();
        let p = Point::<2>::new(0.3, 0.2);
        (0..19900).for_each(|_| f.advance(0.001));
        let mut prev = f.velocity_at(&p);
        let mut worst: f64 = 0.0;
        for _ in 19900..20000 {
            f.advance(0.001);
            let u = f.velocity_at(&p);
            worst = worst.max((u - prev).norm());
            prev = u;
        }
        worst
    }

    #[test]
    fn literal_phase_jumps_at_a_redraw_and_accumulated_stays_smooth() {
        // Literal: the phase jumps by Δλ ω⁰ₙ t, which grows with t (here t ≈ 20).
        let (lit, acc) = (largest_step_change(PhaseMode::Literal), largest_step_change(PhaseMode::Accumulated));
        assert!(lit > 0.3 && acc < 0.05, "literal {lit}, accumulated {acc}");
    }

    #[test]
    fn offset_shifts_the_frame() {
        let base = SyntheticParams { n_modes: 50, ..Default::default() };
        let shifted = SyntheticParams { offset: [10.0, -4.0], ..base.clone() };
        let (mut a, mut b) = (Synthetic::new(&base, 2).unwrap(), Synthetic::new(&shifted, 2).unwrap());
        (0..7).for_each(|_| {
            a.advance(0.01);
            b.advance(0.01);
        });
        let p = Point::<2>::new(0.5, 0.25);
        let q = p + Point::<2>::new(10.0, -4.0);
        assert!((a.velocity_at(&q) - b.velocity_at(&p)).norm() < 1e-10);
        assert!((a.vorticity_at(&q) - b.vorticity_at(&p)).abs() < 1e-9);
    }

    #[test]
    fn realisations_differ_and_repeat() {
        let p = SyntheticParams::default();
        let (a, b, a2) =
            (Synthetic::new(&p, 0).unwrap(), Synthetic::new(&p, 1).unwrap(), Synthetic::new(&p, 0).unwrap());
        assert_eq!(a.angles(), a2.angles());
        assert_ne!(a.angles(), b.angles());
    }

    #[test]
    fn rejects_bad_parameters() {
        assert!(Synthetic::new(&SyntheticParams { c: -1.0, ..Default::default() }, 0).is_err());
        assert!(Synthetic::new(&SyntheticParams { eta: Some(30.0), ..Default::default() }, 0).is_err());
        assert!(Synthetic::new(&SyntheticParams { n_modes: 0, ..Default::default() }, 0).is_err());
    }
}
