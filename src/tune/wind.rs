//! The wind's covariance at the slots, and its share on each of the stencil's modes. Isotropic,
//! incompressible 2-D turbulence: per-component variance U_rms²/2, longitudinal correlation
//! f(r) = exp(−(r/ℓ)^(2/3)) — the Kolmogorov structure function D_LL ∝ r^(2/3) at small r —
//! and, by incompressibility in 2-D, transverse correlation g = d(r f)/dr = f (1 − ⅔ (r/ℓ)^(2/3)).
//! The integral length L = ∫ f dr = ℓ Γ(5/2). The same question as `stencil-sim`'s
//! `regime::share` (how much of the wind each model has to fight), answered from a spectrum
//! instead of a realisation. Pure.

use nalgebra::{DMatrix, DVector};

use crate::formation::Point;

/// Γ(5/2) = 3√π/4: L = ℓ Γ(5/2) for f = exp(−(r/ℓ)^(2/3)).
const GAMMA_5_2: f64 = 1.329_340_388_179_137;

/// The 2N × 2N covariance ⟨U_iα U_jβ⟩ (m² s⁻²) of the wind at `slots` (x then y per slot).
pub fn covariance(slots: &[Point<2>], rms: f64, integral_length: f64) -> DMatrix<f64> {
    let n = slots.len();
    let ell = integral_length / GAMMA_5_2;
    let var = rms * rms / 2.0;
    let mut c = DMatrix::zeros(2 * n, 2 * n);
    for i in 0..n {
        for j in 0..n {
            let d = slots[j] - slots[i];
            let r = d.norm();
            let x = (r / ell).powf(2.0 / 3.0);
            let f = (-x).exp();
            let g = f * (1.0 - 2.0 / 3.0 * x);
            let e = if r > 0.0 { d / r } else { Point::<2>::zeros() };
            for a in 0..2 {
                for b in 0..2 {
                    let delta = if a == b { 1.0 } else { 0.0 };
                    c[(2 * i + a, 2 * j + b)] = var * (g * delta + (f - g) * e[a] * e[b]);
                }
            }
        }
    }
    c
}

/// eᵀ C e: the wind's variance on the unit mode vector `e`.
pub fn on_mode(c: &DMatrix<f64>, e: &DVector<f64>) -> f64 {
    (e.transpose() * c * e)[(0, 0)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Pattern;

    #[test]
    fn variance_at_a_point_and_decorrelation_far_away() {
        let pts = [Point::<2>::new(0.0, 0.0), Point::<2>::new(1e4, 0.0)];
        let c = covariance(&pts, 2.0, 40.0);
        assert!((c[(0, 0)] - 2.0).abs() < 1e-12 && (c[(1, 1)] - 2.0).abs() < 1e-12);
        assert!(c[(0, 2)].abs() < 1e-6 && c[(1, 3)].abs() < 1e-6);
        assert!(c.clone().symmetric_eigen().eigenvalues.min() > -1e-9, "positive semi-definite");
    }

    #[test]
    fn the_mean_wind_dominates_a_small_ring_and_the_rest_shrinks_with_l() {
        // Uniform translation carries nearly all the variance when L ≫ R_s; the non-uniform
        // remainder scales as (R_s/L)^(2/3) (the structure function at the ring's size).
        let p = Pattern::ring(16, 8.0).unwrap();
        let total = |l: f64| {
            let c = covariance(p.points(), 1.0, l);
            let t = DVector::from_iterator(32, (0..16).flat_map(|_| [1.0, 0.0])) / 4.0;
            1.0 - 2.0 * on_mode(&c, &t) / c.trace()
        };
        let (r1, r2) = (total(80.0), total(640.0));
        assert!(r1 < 0.5 && r2 < r1);
        let slope = (r2 / r1).ln() / 8f64.ln();
        assert!((slope + 2.0 / 3.0).abs() < 0.1, "slope {slope}");
    }
}
