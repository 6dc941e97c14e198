//! The demo's wind when no `--sim-config` names one.

use crate::sim::config::WindConfig;
use crate::wind::synthetic::{delta_k, PhaseMode};
use crate::wind::SyntheticParams;

/// The paper's synthetic turbulent field (eqs. S1–S5) in SI, scaled from the paper's set-up:
/// box ζ = 20 R_s, N_k = 200 modes down to η = ζ/N_k, C = 0.5 m^(4/3) s⁻², λ re-drawn from
/// N(1, 0.25) with the *accumulated* phase (U continuous in time, as real wind is), and V₀
/// chosen so that the r.m.s. wind speed √(V₀² Σ E(kₙ)Δkₙ) is `speed` m/s. The field's origin (a
/// special point of the literal S2) is put at the box corner, away from the swarm.
pub fn demo_wind(speed: f64, radius: f64, seed: u64) -> WindConfig {
    let zeta = 20.0 * radius;
    let base = SyntheticParams {
        v0: 1.0,
        c: 0.5,
        n_modes: 200,
        zeta,
        phase: PhaseMode::Accumulated,
        seed,
        offset: [zeta / 2.0, zeta / 2.0],
        ..SyntheticParams::default()
    };
    WindConfig::Synthetic { params: SyntheticParams { v0: speed / unit_rms(&base), ..base }, realisation: 0 }
}

/// R.m.s. speed of the field at V₀ = 1: √(Σ E(kₙ)Δkₙ) with E(k) = C k^(−5/3) (eq. S3).
fn unit_rms(p: &SyntheticParams) -> f64 {
    let k = p.wavenumbers();
    k.iter().zip(delta_k(&k)).map(|(k, dk)| p.c * k.powf(-5.0 / 3.0) * dk).sum::<f64>().sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn v0_scales_the_rms_speed_linearly() {
        let (WindConfig::Synthetic { params: a, .. }, WindConfig::Synthetic { params: b, .. }) =
            (demo_wind(0.5, 8.0, 1), demo_wind(2.0, 8.0, 1))
        else {
            panic!("the demo's wind is synthetic")
        };
        assert!((b.v0 / a.v0 - 4.0).abs() < 1e-12);
        assert!((a.v0 * unit_rms(&a) - 0.5).abs() < 1e-12);
    }
}
