//! The regime map's wind: the synthetic field of eqs. S1–S5 in SI, set by its r.m.s. speed and
//! its integral length L. Modes are geometric from the largest scale ζ down to η = R_s/4 (below
//! the neighbour spacing of every ring we fly), so the sub-ring scales are there at every L; a
//! random spatial phase per mode makes the ensemble homogeneous (the literal S2's origin is a
//! special point), and the phase accumulates (U continuous in time, as real wind is).

use crate::sim::config::WindConfig;
use crate::wind::synthetic::{delta_k, KDistribution, PhaseMode};
use crate::wind::SyntheticParams;

/// Modes of the regime's field.
pub const MODES: usize = 200;

/// The 2-D longitudinal integral scale L = ∫f(r)dr = 2 Σ Eₙ Δkₙ/kₙ / Σ Eₙ Δkₙ of a field's
/// discrete spectrum E(k) = C k^(−5/3), m (f the longitudinal velocity correlation).
pub fn integral_length(p: &SyntheticParams) -> f64 {
    let k = p.wavenumbers();
    let (mut num, mut den) = (0.0, 0.0);
    for (k, dk) in k.iter().zip(delta_k(&k)) {
        let e = k.powf(-5.0 / 3.0) * dk;
        num += e / k;
        den += e;
    }
    2.0 * num / den
}

fn params(zeta: f64, radius: f64, seed: u64) -> SyntheticParams {
    SyntheticParams {
        v0: 1.0,
        c: 0.5,
        n_modes: MODES,
        zeta,
        eta: Some(radius / 4.0),
        distribution: KDistribution::Geometric,
        phase: PhaseMode::Accumulated,
        seed,
        offset: [0.0, 0.0],
        random_phase: true,
        ..SyntheticParams::default()
    }
}

/// The field with integral length `l` m and r.m.s. speed `rms` m/s (√⟨|U|²⟩) for a ring of
/// radius `radius` m: ζ found by bisection on L(ζ), which grows monotonically with ζ.
pub fn field(rms: f64, l: f64, radius: f64, seed: u64) -> WindConfig {
    let (mut lo, mut hi) = ((radius / 2.0).ln(), (1e4 * l.max(radius)).ln());
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if integral_length(&params(mid.exp(), radius, seed)) < l {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let p = params((0.5 * (lo + hi)).exp(), radius, seed);
    let k = p.wavenumbers();
    let unit: f64 = k.iter().zip(delta_k(&k)).map(|(k, dk)| p.c * k.powf(-5.0 / 3.0) * dk).sum::<f64>().sqrt();
    WindConfig::Synthetic { params: SyntheticParams { v0: rms / unit, ..p }, realisation: 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::wind_field;
    use stencil::formation::Point;

    #[test]
    fn the_field_has_the_asked_length_and_speed() {
        for (l, rms) in [(4.0, 0.5), (40.0, 2.0), (160.0, 5.0)] {
            let WindConfig::Synthetic { params, .. } = field(rms, l, 8.0, 1) else { panic!("synthetic") };
            assert!((integral_length(&params) / l - 1.0).abs() < 1e-6, "L {l}");
            assert!(params.zeta > params.eta(), "ζ above η at L = {l}");
            // √⟨|U|²⟩ over space and realisations: the asked speed within sampling error.
            let pts: Vec<Point<2>> =
                (0..400).map(|i| Point::<2>::new((i % 20) as f64 * 3.7 * l, (i / 20) as f64 * 3.1 * l)).collect();
            let mut u = vec![Point::<2>::zeros(); pts.len()];
            let mut ms = 0.0;
            for r in 0..5 {
                let w = wind_field(&WindConfig::Synthetic {
                    params: SyntheticParams { seed: r, ..params.clone() },
                    realisation: 0,
                })
                .unwrap();
                w.velocity(&pts, &mut u);
                ms += u.iter().map(|p| p.norm_squared()).sum::<f64>() / (5 * pts.len()) as f64;
            }
            assert!((ms.sqrt() / rms - 1.0).abs() < 0.15, "rms {} for {rms}", ms.sqrt());
        }
    }
}
