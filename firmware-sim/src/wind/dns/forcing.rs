//! The forcing f_Γ of eq. S19 on the shell k_inj (and the random-phase option).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rustfft::num_complex::Complex64;

use super::ops::Ops;
use super::params::{DnsParams, ForcingNorm};

/// The normaliser of the literal (or exact-energy) forcing and its floor, `None` if that
/// forcing is off (f₀ = 0, no shell, or the random-phase option).
///
/// Literal S19: s = Σ_shell |Γ̂_k|², rate f̂_k/Γ̂_k = f₀/s. Read literally this diverges as the
/// shell empties (and is undefined on an empty shell). **Guard:** the normaliser is floored at
/// s_min = f₀·dt_max (the enstrophy the forcing injects in one largest step), so the rate never
/// exceeds 1/dt_max; and a shell found below s_min at the start of a step is re-seeded with
/// random phases up to s_min ([`reseed_empty_shell`], counted by `Dns::shell_reseeds`). For the
/// exact-energy option the same holds with s = Σ_shell |Γ̂_k|²/k² and s_min = ε_inj·dt_max. In a
/// forced flow s ≫ s_min, so neither acts (the seed run starts at s = f₀ = s_min/dt_max).
pub(crate) fn shell_norm(ops: &Ops, p: &DnsParams, omega: &[Complex64]) -> Option<(f64, f64)> {
    if p.f0 == 0.0 || ops.shell.is_empty() {
        return None;
    }
    match p.forcing {
        ForcingNorm::RandomPhase => None,
        ForcingNorm::Literal => {
            Some((ops.shell.iter().map(|&(i, w, _)| w * omega[i].norm_sqr()).sum(), p.f0 * p.dt_max))
        }
        ForcingNorm::ExactEnergy => {
            Some((ops.shell.iter().map(|&(i, w, k2)| w * omega[i].norm_sqr() / k2).sum(), p.eps_inj() * p.dt_max))
        }
    }
}

/// Adds f̂_Γ on the shell; returns its rate f̂_k/Γ̂_k (at most 1/dt_max, see [`shell_norm`]).
pub(crate) fn add_forcing(ops: &Ops, p: &DnsParams, omega: &[Complex64], out: &mut [Complex64]) -> f64 {
    let Some((s, floor)) = shell_norm(ops, p, omega) else {
        return 0.0;
    };
    let numerator = if p.forcing == ForcingNorm::Literal { p.f0 } else { p.eps_inj() };
    let rate = numerator / s.max(floor);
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

/// If the forcing shell's normaliser is below its floor (an empty or nearly empty shell, where
/// the literal forcing is undefined or stiff), adds random-phase vorticity on the shell (seeded
/// by `p.seed` and `step`) and rescales the shell so that the normaliser equals the floor.
/// Returns whether it did.
pub(crate) fn reseed_empty_shell(ops: &Ops, p: &DnsParams, omega: &mut [Complex64], step: u64) -> bool {
    let Some((s, floor)) = shell_norm(ops, p, omega) else {
        return false;
    };
    if s >= floor {
        return false;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(p.seed ^ 0x5e11);
    rng.set_stream(step);
    let normal = Normal::new(0.0, std::f64::consts::FRAC_1_SQRT_2).expect("normal");
    // Per-entry amplitude of a shell with normaliser `floor`.
    let mean_w: f64 = match p.forcing {
        ForcingNorm::ExactEnergy => ops.shell.iter().map(|&(_, w, k2)| w / k2).sum(),
        _ => ops.shell.iter().map(|&(_, w, _)| w).sum(),
    };
    let amp = (floor / mean_w).sqrt();
    let n = ops.n;
    for &(i, _, _) in &ops.shell {
        omega[i] += Complex64::new(normal.sample(&mut rng), normal.sample(&mut rng)) * amp;
    }
    let (s_new, _) = shell_norm(ops, p, omega).expect("forcing on");
    let scale = (floor / s_new).sqrt();
    for &(i, _, _) in &ops.shell {
        omega[i] *= scale;
        if i < n {
            omega[n - i] = omega[i].conj();
        }
    }
    true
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

#[cfg(test)]
mod tests {
    use super::super::{Dns, DnsParams, ForcingNorm};

    fn literal32() -> DnsParams {
        DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, forcing: ForcingNorm::Literal, ..DnsParams::seed_paper() }
    }

    #[test]
    fn an_empty_or_nearly_empty_forcing_shell_is_reseeded_and_does_not_blow_up() {
        for start in [0.0, 1e-150] {
            let p = literal32();
            let mut dns = Dns::zero(p.clone()).unwrap();
            // Vorticity only on the shell, tiny (or none): the literal rate f₀/Σ|Γ̂|² is 1e299 (∞).
            if start > 0.0 {
                let (n, kinj) = (p.n, p.k_inj as usize);
                dns.omega_mut()[kinj * n] = rustfft::num_complex::Complex64::new(start, 0.0);
            }
            for _ in 0..20 {
                dns.step_fixed(0.01);
            }
            let e = dns.energy();
            assert!(e.is_finite() && e > 0.0, "start {start}: energy {e}");
            assert_eq!(dns.shell_reseeds(), 1, "start {start}: reseeded once, then the forcing feeds the shell");
            // After the reseed the shell enstrophy grows as the literal forcing says: 2 f₀ per unit time.
            let s = dns.shell_enstrophy();
            let floor = p.f0 * p.dt_max;
            assert!(s > floor && s < floor + 2.0 * p.f0 * 0.2 * 1.01, "start {start}: shell {s}, floor {floor}");
        }
    }

    #[test]
    fn a_populated_shell_is_left_alone_and_forced_at_the_literal_rate() {
        let mut dns = Dns::new(literal32()).unwrap();
        // Dns::new puts Σ_shell|Γ̂|² = f₀ on the shell (rate 1): far above the floor f₀·dt_max.
        let s0 = dns.shell_enstrophy();
        assert!((s0 - 0.05).abs() < 1e-12);
        dns.step_fixed(0.001);
        assert_eq!(dns.shell_reseeds(), 0);
        // One step: d/dt Σ|Γ̂|² = 2 f₀ from the forcing (the nonlinear and viscous terms are small here).
        let ds = dns.shell_enstrophy() - s0;
        assert!((ds / (2.0 * 0.05 * 0.001) - 1.0).abs() < 0.05, "Δs = {ds}");
    }
}
