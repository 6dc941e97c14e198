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
//! struct-of-arrays in `f64x4` lanes (padding lanes carry zero weight) and the cosine is the
//! `wide` crate's vectorised `sin_cos`.
//!
//! Note U is not periodic in the box L: the directions k̂ₙ are random, so kₙ·L is no multiple of 2π.

use std::f64::consts::{FRAC_PI_4, SQRT_2, TAU};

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

const TAU_HI: f64 = f64::from_bits(TAU.to_bits() & !0xFFFFF);
const TAU_LO: f64 = TAU - TAU_HI;
/// 1.5·2⁵²: adding and subtracting it rounds |y| < 2⁵¹ to the nearest integer.
const ROUND_MAGIC: f64 = 6755399441055744.0;
/// (−1)ʲ/(2j)!, j = 13 … 0: the Taylor series of cos to x²⁶ (truncation < 3e−16 on [−π, π]).
const COS_TAYLOR: [f64; 14] = {
    let mut c = [0.0; 14];
    let mut j = 0;
    let mut fact = 1.0;
    while j < 14 {
        if j > 0 {
            fact *= ((2 * j - 1) * (2 * j)) as f64;
        }
        c[13 - j] = if j % 2 == 0 { 1.0 / fact } else { -1.0 / fact };
        j += 1;
    }
    c
};

/// cos of four lanes, |x| < 2⁵⁰: x reduced to [−π, π] by a two-part 2π (Cody–Waite), then a
/// 14-term Taylor polynomial in Horner form. Only mul/add/FMA: vectorises on any x86-64 level,
/// unlike `wide`'s `sin_cos`, whose quadrant logic falls back to scalar code without SSE4.1
/// (the bench `wind` measured 95 M mode-evals/s with it on the baseline target).
#[inline(always)]
fn cos4(x: f64x4) -> f64x4 {
    let magic = f64x4::splat(ROUND_MAGIC);
    let n = (x * f64x4::splat(1.0 / TAU) + magic) - magic;
    let r = (-n).mul_add(f64x4::splat(TAU_HI), x);
    let r = (-n).mul_add(f64x4::splat(TAU_LO), r);
    let r2 = r * r;
    let mut p = f64x4::splat(COS_TAYLOR[0]);
    for &c in &COS_TAYLOR[1..] {
        p = p.mul_add(r2, f64x4::splat(c));
    }
    p
}

/// One realisation of the synthetic field (one draw of the φₙ), with its clock and λ.
#[derive(Clone, Debug)]
pub struct Synthetic {
    params: SyntheticParams,
    rng: ChaCha8Rng,
    lambda: f64,
    time: f64,
    step: u64,
    // Struct-of-arrays, 4 modes per lane group; padding lanes have zero weight.
    kx: Vec<f64x4>,
    ky: Vec<f64x4>,
    /// Weight of cos(ψ + π/4) in U_x: √2 V₀ aₙ êₙ,x.
    wx: Vec<f64x4>,
    wy: Vec<f64x4>,
    /// Vorticity weight √2 V₀ aₙ kₙ (of sin(ψ + π/4), with sign: Γ = Σ wΓ sin).
    wg: Vec<f64x4>,
    /// ω⁰ₙ = √(kₙ³ E(kₙ)); ωₙ = λ ω⁰ₙ.
    omega0: Vec<f64x4>,
    /// Current time phase of each mode plus π/4 plus the spatial phase (wrapped to [0, 2π)).
    phase: Vec<f64x4>,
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
        let kx = lane(&|i| k[i] * phi[i].sin());
        let ky = lane(&|i| k[i] * phi[i].cos());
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
            kx,
            ky,
            wx,
            wy,
            wg,
            omega0,
            phase: phase0.clone(),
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
        let (x, y) = (f64x4::splat(p.x), f64x4::splat(p.y));
        let (mut ux, mut uy) = (f64x4::ZERO, f64x4::ZERO);
        for g in 0..self.kx.len() {
            let psi = self.kx[g].mul_add(x, self.ky[g].mul_add(y, self.phase[g]));
            let c = cos4(psi);
            ux = self.wx[g].mul_add(c, ux);
            uy = self.wy[g].mul_add(c, uy);
        }
        Point::<2>::new(ux.reduce_add(), uy.reduce_add())
    }

    /// Γ = ∂ₓU_y − ∂_yUₓ at one point: Σ √2 V₀ aₙ kₙ sin(ψₙ + π/4).
    pub fn vorticity_at(&self, p: &Point<2>) -> f64 {
        let (x, y) = (f64x4::splat(p.x), f64x4::splat(p.y));
        let mut w = f64x4::ZERO;
        for g in 0..self.kx.len() {
            let psi = self.kx[g].mul_add(x, self.ky[g].mul_add(y, self.phase[g]));
            // sin θ = cos(θ − π/2)
            let s = cos4(psi - f64x4::splat(std::f64::consts::FRAC_PI_2));
            w = self.wg[g].mul_add(s, w);
        }
        w.reduce_add()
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
        let lambda = f64x4::splat(self.lambda);
        let tau = f64x4::splat(TAU);
        let wrap = |a: f64x4| a - (a / tau).floor() * tau;
        match self.params.phase {
            PhaseMode::Literal => {
                let t = f64x4::splat(self.time);
                for (th, w0) in self.theta.iter_mut().zip(&self.omega0) {
                    *th = wrap(lambda * *w0 * t);
                }
            }
            PhaseMode::Accumulated => {
                let dt = f64x4::splat(dt);
                for (th, w0) in self.theta.iter_mut().zip(&self.omega0) {
                    *th = wrap(*th + lambda * *w0 * dt);
                }
            }
        }
        for ((ph, th), p0) in self.phase.iter_mut().zip(&self.theta).zip(&self.phase0) {
            *ph = *th + *p0;
        }
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            *o = self.velocity_at(p);
        }
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            *o = self.vorticity_at(p);
        }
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
            let (fast, slow) = (f.velocity_at(&p), literal_s1(&f, &p, &t_phase));
            assert!((fast - slow).norm() < 1e-12 * (1.0 + slow.norm()), "{fast} vs {slow}");
        }
        // Literal phase is λ ω⁰ t with the current λ (re-drawn at step 40).
        let w0: [f64; 4] = f.omega0[0].into();
        let expected = (f.lambda() * w0[0] * f.time()).rem_euclid(TAU);
        assert!((t_phase[0] - expected).abs() < 1e-9);
    }

    #[test]
    fn fast_cosine_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in -20000..20000 {
            let x = i as f64 * 0.0731 + 0.1234;
            let c: [f64; 4] = cos4(f64x4::from([x, -x, x * 7.0, x + 1e-3])).into();
            for (got, want) in c.iter().zip([x.cos(), (-x).cos(), (x * 7.0).cos(), (x + 1e-3).cos()]) {
                worst = worst.max((got - want).abs());
            }
        }
        assert!(worst < 1e-12, "worst error {worst}");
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
