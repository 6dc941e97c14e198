//! The forcing f_Γ of eq. S19 on the shell k_inj (and the random-phase option).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rustfft::num_complex::Complex64;

use super::params::{DnsParams, ForcingNorm};
use super::vorticity::Ops;

/// Adds f̂_Γ on the shell; returns its rate f̂_k/Γ̂_k.
pub(crate) fn add_forcing(ops: &Ops, p: &DnsParams, omega: &[Complex64], out: &mut [Complex64]) -> f64 {
    if p.f0 == 0.0 || ops.shell.is_empty() {
        return 0.0;
    }
    let rate = match p.forcing {
        ForcingNorm::RandomPhase => return 0.0,
        ForcingNorm::Literal => {
            let s: f64 = ops.shell.iter().map(|&(i, w, _)| w * omega[i].norm_sqr()).sum();
            if s > 0.0 {
                p.f0 / s
            } else {
                0.0
            }
        }
        ForcingNorm::ExactEnergy => {
            let s: f64 = ops.shell.iter().map(|&(i, w, k2)| w * omega[i].norm_sqr() / k2).sum();
            if s > 0.0 {
                p.eps_inj() / s
            } else {
                0.0
            }
        }
    };
    let n = ops.n;
    for &(i, _, _) in &ops.shell {
        out[i] += omega[i] * rate;
        if i < n {
            // kx = 0 row: keep the Hermitian partner consistent.
            out[n - i] += omega[n - i] * rate;
        }
    }
    rate
}

/// White-noise forcing increment on the shell for the step starting at step number `step`:
/// ΔΓ̂_k = √h σ ξ_k, ⟨|ξ_k|²⟩ = 1, σ² = 2ε / Σ_full k⁻² so that ⟨ΔE⟩ = ε h.
pub(crate) fn add_noise(ops: &Ops, p: &DnsParams, omega: &mut [Complex64], h: f64, step: u64) {
    if p.f0 == 0.0 || ops.shell.is_empty() {
        return;
    }
    let sum_inv_k2: f64 = ops.shell.iter().map(|&(_, w, k2)| w / k2).sum();
    let amp = (2.0 * p.eps_inj() / sum_inv_k2 * h).sqrt();
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed);
    rng.set_stream(step);
    let normal = Normal::new(0.0, std::f64::consts::FRAC_1_SQRT_2).expect("normal");
    let n = ops.n;
    for &(i, _, _) in &ops.shell {
        let xi = Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng));
        omega[i] += xi * amp;
        if i < n {
            omega[n - i] = omega[i].conj();
        }
    }
}
