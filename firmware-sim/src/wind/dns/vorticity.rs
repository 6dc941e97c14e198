//! Eq. S19: ∂_t Γ + U·∇Γ = −ν_i ∇⁻⁴Γ − ν_u ∇¹⁶Γ + f_Γ, pseudo-spectral on a 2π-periodic square.
//!
//! Fourier–Galerkin with the 2/3 rule (|kx|, |ky| ≤ ⌊n/3⌋), the linear damping
//! L(k) = ν_i/k⁴ + ν_u k¹⁶ integrated exactly by an integrating factor, and classical RK4 for
//! the advection and the forcing (IF-RK4, the default), or optionally Kutta's third-order RK
//! (IF-RK3: three right-hand sides per step instead of four, see [`TimeScheme`]). Velocity from the stream function: Γ̂ = k² ψ̂,
//! u = ∂_y ψ, v = −∂_x ψ. The time step is taken from a ladder dt_max·2^(−m/4) as the largest
//! rung satisfying the CFL limit (so the exponentials are recomputed only when the rung changes).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use rustfft::num_complex::Complex64;

use super::fft2::{Fft2, Fft2Scratch, PairScratch};
use super::forcing::{add_forcing, add_noise, reseed_empty_shell};
use super::ops::{derive, derive_row, Deriv, Ops};
use super::params::{DnsParams, ForcingNorm, ParamsError};

/// The explicit Runge–Kutta scheme under the integrating factor.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TimeScheme {
    /// Classical RK4 (four right-hand sides per step). The default (fidelity).
    #[default]
    IfRk4,
    /// Kutta's third-order RK, c = (0, ½, 1), a₂₁ = ½, a₃₁ = −1, a₃₂ = 2, b = (⅙, ⅔, ⅙): three
    /// right-hand sides per step, a quarter less work per step. Its stability interval on the
    /// imaginary axis is √3 instead of RK4's 2√2, so the advective CFL limit is scaled by
    /// √3/(2√2) (the same margin as RK4 at the same `cfl`).
    IfRk3,
}

impl TimeScheme {
    /// Factor on `DnsParams::cfl` (see [`TimeScheme::IfRk3`]).
    fn cfl_factor(self) -> f64 {
        match self {
            TimeScheme::IfRk4 => 1.0,
            TimeScheme::IfRk3 => 3f64.sqrt() / 8f64.sqrt(),
        }
    }
}

/// Mutable work buffers of one right-hand-side evaluation.
#[derive(Clone, Debug)]
struct Work {
    spec_tmp: Vec<Complex64>,
    spec_work: Vec<Complex64>,
    scratch: Fft2Scratch,
    pair: PairScratch,
}

/// Stage buffers of IF-RK4.
#[derive(Clone, Debug)]
struct Stages {
    a: Vec<Complex64>,
    b: Vec<Complex64>,
    c: Vec<Complex64>,
    d: Vec<Complex64>,
    y: Vec<Complex64>,
}

/// Cached integrating factors e^{−L h/2}, e^{−L h} for one step h.
#[derive(Clone, Debug)]
struct Factors {
    h: f64,
    half: Vec<f64>,
    full: Vec<f64>,
}

/// The DNS state and its solver.
#[derive(Clone, Debug)]
pub struct Dns {
    params: DnsParams,
    fft: Fft2,
    ops: Ops,
    omega: Vec<Complex64>,
    time: f64,
    steps: u64,
    work: Work,
    stages: Stages,
    factors: Option<Factors>,
    scheme: TimeScheme,
    /// Steps at whose start the literal forcing's shell was empty and was re-seeded.
    shell_reseeds: u64,
}

/// Result of one right-hand-side evaluation.
#[derive(Clone, Copy, Debug)]
struct RhsInfo {
    /// max over the grid of |u| + |v|.
    speed: f64,
    /// Forcing growth rate f̂_k/Γ̂_k (0 if off).
    forcing_rate: f64,
}

impl Dns {
    /// A fresh run: random-phase vorticity on the forcing shell with Σ_shell|Γ̂|² = f_0 (so the
    /// initial forcing rate is 1), or on the shell with Σ|Γ̂|² = 1 if f_0 = 0.
    pub fn new(params: DnsParams) -> Result<Self, ParamsError> {
        let mut dns = Self::zero(params)?;
        let mut rng = ChaCha8Rng::seed_from_u64(dns.params.seed);
        let normal = Normal::new(0.0, 1.0).expect("unit normal");
        for &(idx, _, _) in &dns.ops.shell {
            dns.omega[idx] = Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng));
        }
        dns.symmetrise();
        let s = dns.shell_sum();
        let target = if dns.params.f0 > 0.0 { dns.params.f0 } else { 1.0 };
        if s > 0.0 {
            let scale = (target / s).sqrt();
            dns.omega.iter_mut().for_each(|c| *c *= scale);
        }
        Ok(dns)
    }

    /// Replaces Γ̂ by random phases on all dealiased modes with k_lo ≤ |k| ≤ k_hi, with the
    /// spectrum E(k) ∝ k^slope and total energy `energy` (tests; alternative initial states).
    pub fn set_random_spectrum(&mut self, seed: u64, k_lo: f64, k_hi: f64, slope: f64, energy: f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).expect("unit normal");
        let n = self.ops.n;
        for (i, c) in self.omega.iter_mut().enumerate() {
            let ik2 = self.ops.inv_k2[i];
            let k = if ik2 > 0.0 { 1.0 / ik2.sqrt() } else { 0.0 };
            let (kx, q) = (i / n, i % n);
            let upper = kx > 0 || self.ops.ky[q] > 0.0;
            *c = if ik2 > 0.0 && k >= k_lo && k <= k_hi && upper {
                // E(k) ≈ π k |Γ̂|²/k² per shell, so |Γ̂|² ∝ k^(slope + 1).
                let a = k.powf(0.5 * (slope + 1.0));
                Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng)) * a
            } else {
                Complex64::default()
            };
        }
        // Fill the kx = 0 Hermitian partners.
        for q in 1..n / 2 {
            self.omega[n - q] = self.omega[q].conj();
        }
        let e = self.energy();
        if e > 0.0 {
            let s = (energy / e).sqrt();
            self.omega.iter_mut().for_each(|c| *c *= s);
        }
    }

    /// All-zero vorticity (set it with [`Dns::omega_mut`]).
    pub fn zero(params: DnsParams) -> Result<Self, ParamsError> {
        params.validate()?;
        let n = params.n;
        let fft = Fft2::new(n);
        let ops = Ops::new(&params);
        let sl = fft.spec_len();
        let zc = vec![Complex64::default(); sl];
        Ok(Self {
            params,
            fft,
            ops,
            omega: zc.clone(),
            time: 0.0,
            steps: 0,
            work: Work {
                spec_tmp: zc.clone(),
                spec_work: zc.clone(),
                scratch: Fft2Scratch::default(),
                pair: PairScratch::default(),
            },
            stages: Stages { a: zc.clone(), b: zc.clone(), c: zc.clone(), d: zc.clone(), y: zc },
            factors: None,
            scheme: TimeScheme::default(),
            shell_reseeds: 0,
        })
    }

    /// Restores a saved state (see `state_file`).
    pub(crate) fn from_parts(
        params: DnsParams,
        omega: Vec<Complex64>,
        time: f64,
        steps: u64,
        h_cached: Option<f64>,
    ) -> Result<Self, ParamsError> {
        let mut d = Self::zero(params)?;
        assert_eq!(omega.len(), d.omega.len(), "spectral length checked by the caller");
        d.omega = omega;
        d.time = time;
        d.steps = steps;
        if let Some(h) = h_cached {
            d.factors = Some(d.make_factors(h));
        }
        Ok(d)
    }

    pub fn params(&self) -> &DnsParams {
        &self.params
    }
    pub fn time(&self) -> f64 {
        self.time
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Γ̂ in the transposed half-plane layout of [`Fft2`] (normalised: Γ(x) = Σ Γ̂_k e^{ik·x}).
    pub fn omega(&self) -> &[Complex64] {
        &self.omega
    }
    /// Mutable Γ̂ (callers keep Hermitian symmetry of the kx = 0 row; see [`Dns::symmetrise`]).
    pub fn omega_mut(&mut self) -> &mut [Complex64] {
        &mut self.omega
    }
    /// The time scheme (IF-RK4 unless set; not stored in state files).
    pub fn scheme(&self) -> TimeScheme {
        self.scheme
    }
    /// Chooses the time scheme for the following steps.
    pub fn set_scheme(&mut self, scheme: TimeScheme) {
        self.scheme = scheme;
    }
    /// The step size the integrating factors are cached for.
    pub fn cached_step(&self) -> Option<f64> {
        self.factors.as_ref().map(|f| f.h)
    }
    pub fn fft(&self) -> &Fft2 {
        &self.fft
    }
    pub(crate) fn ops(&self) -> &Ops {
        &self.ops
    }

    /// Projects Γ̂ on the dealiased set and enforces Γ̂(0, −ky) = conj Γ̂(0, ky), Γ̂(0) = 0.
    pub fn symmetrise(&mut self) {
        let (n, kmax) = (self.ops.n, self.ops.kmax);
        for (idx, c) in self.omega.iter_mut().enumerate() {
            let (kx, q) = (idx / n, idx % n);
            if kx > kmax || self.ops.keep_q[q] == 0.0 {
                *c = Complex64::default();
            }
        }
        self.omega[0] = Complex64::default();
        for q in 1..n / 2 {
            let a = self.omega[q];
            let b = self.omega[n - q];
            let m = 0.5 * (a + b.conj());
            self.omega[q] = m;
            self.omega[n - q] = m.conj();
        }
    }

    /// Kinetic energy per unit area, E = ½⟨|U|²⟩ = ½ Σ_k |Γ̂_k|²/k².
    pub fn energy(&self) -> f64 {
        self.weighted_sum(|i| self.ops.inv_k2[i])
    }

    /// Enstrophy Z = ½⟨Γ²⟩ = ½ Σ_k |Γ̂_k|².
    pub fn enstrophy(&self) -> f64 {
        self.weighted_sum(|i| if self.ops.inv_k2[i] > 0.0 { 1.0 } else { 0.0 })
    }

    fn weighted_sum(&self, f: impl Fn(usize) -> f64 + Sync) -> f64 {
        let n = self.ops.n;
        0.5 * self
            .omega
            .par_chunks(n)
            .enumerate()
            .map(|(kx, row)| {
                let w = self.ops.weight(kx);
                row.iter().enumerate().map(|(q, c)| w * c.norm_sqr() * f(kx * n + q)).sum::<f64>()
            })
            .sum::<f64>()
    }

    /// Σ over the full forcing shell of |Γ̂_k|².
    /// Steps at whose start the forcing shell was below the literal forcing's floor and was
    /// re-seeded with random phases (see `forcing::shell_norm`; 0 in a forced, spun-up flow).
    pub fn shell_reseeds(&self) -> u64 {
        self.shell_reseeds
    }

    /// Σ_shell |Γ̂_k|² (full plane), the literal forcing's normaliser.
    pub fn shell_enstrophy(&self) -> f64 {
        self.shell_sum()
    }

    /// The guard of the literal forcing: re-seeds an empty shell before a step.
    fn guard_shell(&mut self) {
        if reseed_empty_shell(&self.ops, &self.params, &mut self.omega, self.steps) {
            self.shell_reseeds += 1;
            if self.shell_reseeds == 1 {
                tracing::warn!(
                    step = self.steps,
                    time = self.time,
                    "DNS forcing shell empty: re-seeded with random phases"
                );
            }
        }
    }

    fn shell_sum(&self) -> f64 {
        self.ops.shell.iter().map(|&(i, w, _)| w * self.omega[i].norm_sqr()).sum()
    }

    /// Grid spacing 2π/n.
    pub fn dx(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.ops.n as f64
    }

    fn make_factors(&self, h: f64) -> Factors {
        let half = self.ops.lin.par_iter().map(|l| (-l * 0.5 * h).exp()).collect();
        let full = self.ops.lin.par_iter().map(|l| (-l * h).exp()).collect();
        Factors { h, half, full }
    }

    /// Advances one step no longer than `h_limit` (and the CFL / ladder step). Returns the step taken.
    pub fn step_at_most(&mut self, h_limit: f64) -> f64 {
        self.guard_shell();
        let Self { fft, ops, work, stages, omega, params, .. } = self;
        let info = rhs(fft, ops, params, omega, &mut stages.a, work);
        let dx = 2.0 * std::f64::consts::PI / ops.n as f64;
        let mut h = ladder_step(params, info, dx, self.scheme.cfl_factor());
        if h > h_limit {
            h = h_limit;
        }
        if let Some(f) = &self.factors {
            if (h - f.h).abs() <= 1e-12 * f.h {
                h = f.h;
            }
        }
        if self.factors.as_ref().map(|f| f.h) != Some(h) {
            self.factors = Some(self.make_factors(h));
        }
        self.finish_step(h);
        h
    }

    /// Advances one step of exactly `h` (no CFL check; for tests and benchmarks).
    pub fn step_fixed(&mut self, h: f64) {
        self.guard_shell();
        let Self { fft, ops, work, stages, omega, params, .. } = self;
        rhs(fft, ops, params, omega, &mut stages.a, work);
        if self.factors.as_ref().map(|f| f.h) != Some(h) {
            self.factors = Some(self.make_factors(h));
        }
        self.finish_step(h);
    }

    /// Advances to time `t_end` (the last step is shortened to land on it).
    pub fn advance_to(&mut self, t_end: f64) {
        while t_end - self.time > 1e-12 * t_end.abs().max(1.0) {
            let remaining = t_end - self.time;
            self.step_at_most(remaining);
        }
    }

    /// The remaining stages given stage a = N(Γ) already in `stages.a`, then the noise of the
    /// random-phase forcing and the clock.
    fn finish_step(&mut self, h: f64) {
        match self.scheme {
            TimeScheme::IfRk4 => self.finish_rk4(h),
            TimeScheme::IfRk3 => self.finish_rk3(h),
        }
        if self.params.forcing == ForcingNorm::RandomPhase {
            add_noise(&self.ops, &self.params, &mut self.omega, h, self.steps);
        }
        self.time += h;
        self.steps += 1;
    }

    /// IF-RK3 (Kutta) stages 2–3 and the update. Only the dealiased rows kx ≤ kmax are updated.
    fn finish_rk3(&mut self, h: f64) {
        let Self { fft, ops, work, stages, omega, params, factors, .. } = self;
        let f = factors.as_ref().expect("factors set");
        let live = (ops.kmax + 1) * ops.n;
        let (eh, ef) = (&f.half[..live], &f.full[..live]);
        let hh = 0.5 * h;
        // y = E_h (Γ + h/2 a)
        par_zip(&mut stages.y[..live], &omega[..live], &stages.a[..live], eh, |y, g, a, e| *y = (g + a * hh) * e);
        rhs(fft, ops, params, &stages.y, &mut stages.b, work);
        // y = E (Γ − h a) + 2h E_h b
        let (a, b) = (&stages.a, &stages.b);
        stages.y[..live].par_iter_mut().zip(omega[..live].par_iter()).enumerate().for_each(|(i, (y, g))| {
            *y = (g - a[i] * h) * ef[i] + b[i] * (2.0 * h * eh[i]);
        });
        rhs(fft, ops, params, &stages.y, &mut stages.c, work);
        // Γ ← E Γ + h/6 (E a + 4 E_h b + c)
        let h6 = h / 6.0;
        let c = &stages.c;
        omega[..live].par_iter_mut().enumerate().for_each(|(i, g)| {
            *g = *g * ef[i] + (a[i] * ef[i] + b[i] * (4.0 * eh[i]) + c[i]) * h6;
        });
    }

    /// IF-RK4 stages 2–4 and the update. Only the dealiased rows kx ≤ kmax are updated (the
    /// others of Γ̂ and of every stage are zero).
    // Its second stage is IF-RK3's (E_h (Γ + h/2 a)): written out in each, so that each scheme
    // reads as its own tableau.
    fn finish_rk4(&mut self, h: f64) {
        let Self { fft, ops, work, stages, omega, params, factors, .. } = self;
        let f = factors.as_ref().expect("factors set");
        let live = (ops.kmax + 1) * ops.n;
        let (eh, ef) = (&f.half[..live], &f.full[..live]);
        let hh = 0.5 * h;
        // y = E_h (Γ + h/2 a)
        par_zip(&mut stages.y[..live], &omega[..live], &stages.a[..live], eh, |y, g, a, e| *y = (g + a * hh) * e);
        rhs(fft, ops, params, &stages.y, &mut stages.b, work);
        // y = E_h Γ + h/2 b
        par_zip(&mut stages.y[..live], &omega[..live], &stages.b[..live], eh, |y, g, b, e| *y = g * e + b * hh);
        rhs(fft, ops, params, &stages.y, &mut stages.c, work);
        // y = E Γ + h E_h c
        stages.y[..live]
            .par_iter_mut()
            .zip(omega[..live].par_iter())
            .zip(stages.c[..live].par_iter())
            .enumerate()
            .for_each(|(i, ((y, g), c))| {
                *y = g * ef[i] + c * (h * eh[i]);
            });
        rhs(fft, ops, params, &stages.y, &mut stages.d, work);
        // Γ ← E Γ + h/6 (E a + 2 E_h (b + c) + d)
        let h6 = h / 6.0;
        let (a, b, c, d) = (&stages.a, &stages.b, &stages.c, &stages.d);
        omega[..live].par_iter_mut().enumerate().for_each(|(i, g)| {
            *g = *g * ef[i] + (a[i] * ef[i] + (b[i] + c[i]) * (2.0 * eh[i]) + d[i]) * h6;
        });
    }

    /// Velocity (u, v) and vorticity on the n×n grid (physical layout of [`Fft2`]).
    pub fn grid_fields(&mut self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = self.ops.n;
        let mut u = vec![0.0; n * n];
        let mut v = vec![0.0; n * n];
        let mut g = vec![0.0; n * n];
        let Self { fft, ops, work, omega, .. } = self;
        derive(ops, omega, &mut work.spec_tmp, Deriv::U);
        fft.inverse(&work.spec_tmp, &mut u, ops.kmax, &mut work.spec_work, &mut work.scratch);
        derive(ops, omega, &mut work.spec_tmp, Deriv::V);
        fft.inverse(&work.spec_tmp, &mut v, ops.kmax, &mut work.spec_work, &mut work.scratch);
        fft.inverse(omega, &mut g, ops.kmax, &mut work.spec_work, &mut work.scratch);
        (u, v, g)
    }
}

fn par_zip(
    y: &mut [Complex64],
    g: &[Complex64],
    s: &[Complex64],
    e: &[f64],
    f: impl Fn(&mut Complex64, Complex64, Complex64, f64) + Sync,
) {
    y.par_iter_mut()
        .zip(g.par_iter())
        .zip(s.par_iter())
        .zip(e.par_iter())
        .for_each(|(((y, g), s), e)| f(y, *g, *s, *e));
}

/// The largest rung dt_max·2^(−m/4) within the CFL (`cfl_factor`·cfl) and forcing-rate limits.
fn ladder_step(p: &DnsParams, info: RhsInfo, dx: f64, cfl_factor: f64) -> f64 {
    let mut limit = p.dt_max;
    if info.speed > 0.0 {
        limit = limit.min(cfl_factor * p.cfl * dx / info.speed);
    }
    if info.forcing_rate > 0.0 {
        limit = limit.min(0.5 / info.forcing_rate);
    }
    let m = (4.0 * (p.dt_max / limit).log2()).ceil().max(0.0);
    p.dt_max * (-m / 4.0).exp2()
}

/// out = −(U·∇Γ)^ dealiased + f̂_Γ, for the vorticity `omega`.
///
/// The advection uses the 2-D identity U·∇Γ = (∂_xx − ∂_yy)(uv) + ∂_x∂_y(v² − u²) (curl of
/// ∇·(U⊗U)): 2 inverse + 2 forward transforms instead of 4 + 1. With 2/3 dealiasing the products
/// are exact, so this is the same Galerkin term as the advective form, to round-off.
fn rhs(fft: &Fft2, ops: &Ops, p: &DnsParams, omega: &[Complex64], out: &mut [Complex64], w: &mut Work) -> RhsInfo {
    let km = ops.kmax;
    let speed = fft.products(
        |kx, row| derive_row(ops, omega, kx, row, Deriv::U),
        |kx, row| derive_row(ops, omega, kx, row, Deriv::V),
        |u, v, uv, vv_uu| {
            // No data-dependent branch in the loop (`f64::max` instead of `if s > m`).
            let mut m = 0.0f64;
            for (((a, b), uv), vv_uu) in u.iter().zip(v).zip(uv.iter_mut()).zip(vv_uu.iter_mut()) {
                m = m.max(a.abs() + b.abs());
                *uv = a * b;
                *vv_uu = b * b - a * a;
            }
            m
        },
        |kx, p1, p2, row| {
            let kx = kx as f64;
            for (q, c) in row.iter_mut().enumerate() {
                let ky = ops.ky[q];
                *c = (p1[q] * (kx * kx - ky * ky) + p2[q] * (kx * ky)) * ops.keep_q[q];
            }
        },
        out,
        km,
        &mut w.pair,
    );
    out[0] = Complex64::default();
    let forcing_rate = add_forcing(ops, p, omega, out);
    RhsInfo { speed, forcing_rate }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Γ̂ at t = 0.4 from the same forced, damped, developed 32² field, with `scheme` at step `h`.
    fn run(scheme: TimeScheme, h: f64) -> Vec<Complex64> {
        let p =
            DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, forcing: ForcingNorm::Literal, ..DnsParams::seed_paper() };
        let mut d = Dns::zero(p).unwrap();
        d.set_random_spectrum(11, 1.0, 10.0, -5.0 / 3.0, 0.5);
        d.set_scheme(scheme);
        let steps = (0.4 / h).round() as usize;
        for _ in 0..steps {
            d.step_fixed(h);
        }
        assert_eq!(d.shell_reseeds(), 0);
        d.omega().to_vec()
    }

    fn distance(a: &[Complex64], b: &[Complex64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).norm_sqr()).sum::<f64>().sqrt()
    }

    /// Both schemes converge to the same solution at their orders: halving h divides the error
    /// by ≈ 8 (IF-RK3) and ≈ 16 (IF-RK4), against IF-RK4 at h = 0.00125.
    #[test]
    fn rk3_and_rk4_converge_to_the_same_flow_at_their_orders() {
        let reference = run(TimeScheme::IfRk4, 0.00125);
        let size = distance(&reference, &vec![Complex64::default(); reference.len()]);
        for (scheme, order) in [(TimeScheme::IfRk3, 3.0), (TimeScheme::IfRk4, 4.0)] {
            let errs: Vec<f64> = [0.04, 0.02, 0.01].iter().map(|&h| distance(&run(scheme, h), &reference)).collect();
            let rates: Vec<f64> = errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
            println!("{scheme:?}: errors {errs:?} (|Γ̂| {size:.3e}), observed orders {rates:?}");
            for r in &rates {
                assert!((r - order).abs() < 0.5, "{scheme:?}: observed order {r}, expected {order}");
            }
            assert!(errs[2] < 1e-4 * size, "{scheme:?}: error {} at h = 0.01", errs[2]);
        }
    }

    #[test]
    fn rk3_takes_a_proportionally_smaller_cfl_step() {
        let p = DnsParams { n: 32, k_inj: 8.0, cfl: 0.8, dt_max: 10.0, ..DnsParams::seed_paper() };
        let mut steps = Vec::new();
        for scheme in [TimeScheme::IfRk4, TimeScheme::IfRk3] {
            let mut d = Dns::zero(p.clone()).unwrap();
            d.set_random_spectrum(2, 1.0, 10.0, -5.0 / 3.0, 1.0);
            d.set_scheme(scheme);
            steps.push(d.step_at_most(f64::INFINITY));
        }
        // Ladder rungs are 2^(1/4) apart: the ratio √3/√8 = 0.61 lands within one rung.
        let ratio = steps[1] / steps[0];
        assert!(ratio < 0.62 * 2f64.powf(0.25) && ratio > 0.61 / 2f64.powf(0.25), "{steps:?}");
    }
}
