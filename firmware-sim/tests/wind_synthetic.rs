//! Physics checks of the synthetic field (eqs. S1–S5, S16): seeded and deterministic.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stencil::formation::Point;
use stencil_sim::wind::synthetic::{delta_k, kolmogorov, KDistribution};
use stencil_sim::wind::{Synthetic, SyntheticParams, WindField};

/// Least-squares slope and intercept of y on x.
fn fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    (sxy / sxx, my - sxy / sxx * mx)
}

#[test]
fn divergence_vanishes_by_central_differences() {
    let mut f = Synthetic::new(&SyntheticParams::default(), 7).unwrap();
    (0..33).for_each(|_| f.advance(0.001));
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let h = 1e-5;
    for _ in 0..50 {
        let p = Point::<2>::new(rng.random_range(-10.0..10.0), rng.random_range(-10.0..10.0));
        let ux = |d: f64| f.velocity_at(&(p + Point::<2>::new(d, 0.0))).x;
        let uy = |d: f64| f.velocity_at(&(p + Point::<2>::new(0.0, d))).y;
        let (dux, duy) = ((ux(h) - ux(-h)) / (2.0 * h), (uy(h) - uy(-h)) / (2.0 * h));
        // The gradient's scale: each term alone is O(Σ aₙkₙ) ~ 10; the sum cancels to FD noise.
        let scale = dux.abs() + duy.abs() + 1.0;
        assert!((dux + duy).abs() < 1e-6 * scale, "div U = {} at {p:?} (terms {dux}, {duy})", dux + duy);
        // The vorticity the field reports is ∂ₓU_y − ∂_yUₓ.
        let vy = |d: f64| f.velocity_at(&(p + Point::<2>::new(d, 0.0))).y;
        let vx = |d: f64| f.velocity_at(&(p + Point::<2>::new(0.0, d))).x;
        let curl = (vy(h) - vy(-h)) / (2.0 * h) - (vx(h) - vx(-h)) / (2.0 * h);
        assert!((curl - f.vorticity_at(&p)).abs() < 1e-5 * (1.0 + curl.abs()));
    }
}

#[test]
fn mode_spectrum_has_exponent_minus_five_thirds() {
    // The realised modes' energy density E(kₙ) = aₙ²/Δkₙ (eqs. S3, S4), interior modes.
    let f = Synthetic::new(&SyntheticParams::default(), 0).unwrap();
    let (k, a) = (f.wavenumbers(), f.amplitudes());
    let dk = delta_k(k);
    let n = k.len();
    let lx: Vec<f64> = k[1..n - 1].iter().map(|k| k.ln()).collect();
    let ly: Vec<f64> = (1..n - 1).map(|i| (a[i] * a[i] / dk[i]).ln()).collect();
    let (slope, _) = fit(&lx, &ly);
    assert!((slope + 5.0 / 3.0).abs() < 0.05, "spectral exponent {slope}");
}

/// S_L(r) = ⟨((U(x + r) − U(x))·r̂)²⟩ over random points, directions and realisations.
fn longitudinal_structure(params: &SyntheticParams, radii: &[f64], realisations: u64, samples: usize) -> Vec<f64> {
    let mut s = vec![0.0; radii.len()];
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for r in 0..realisations {
        let f = Synthetic::new(params, r).unwrap();
        for _ in 0..samples {
            let x = Point::<2>::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0));
            let th: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let e = Point::<2>::new(th.cos(), th.sin());
            let u0 = f.velocity_at(&x);
            for (si, &d) in s.iter_mut().zip(radii) {
                *si += (f.velocity_at(&(x + e * d)) - u0).dot(&e).powi(2);
            }
        }
    }
    s.iter().map(|v| v / (realisations as usize * samples) as f64).collect()
}

#[test]
fn measured_structure_function_has_the_two_thirds_law() {
    // A wide inertial range (geometric kₙ, ζ/η = 10⁵) so that r ∈ [0.1, 1] is far from both ends;
    // S₂ ∝ r^(2/3) is the real-space form of E ∝ k^(−5/3).
    let params = SyntheticParams {
        n_modes: 300,
        zeta: 1000.0,
        eta: Some(0.01),
        distribution: KDistribution::Geometric,
        ..Default::default()
    };
    let radii: Vec<f64> = (0..6).map(|i| 0.1 * 10f64.powf(i as f64 / 5.0)).collect();
    let s = longitudinal_structure(&params, &radii, 40, 200);
    let lx: Vec<f64> = radii.iter().map(|r| r.ln()).collect();
    let ly: Vec<f64> = s.iter().map(|v| v.ln()).collect();
    let (slope, _) = fit(&lx, &ly);
    assert!((slope - 2.0 / 3.0).abs() < 0.05, "structure-function exponent {slope} (spectral {})", -1.0 - slope);
}

/// Space-time average of |U|² over random points in a large box, several realisations.
fn mean_square(params: &SyntheticParams, realisations: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (mut sum, mut n) = (0.0, 0usize);
    for r in 0..realisations {
        let mut f = Synthetic::new(params, r).unwrap();
        for _ in 0..4 {
            for _ in 0..500 {
                let p = Point::<2>::new(rng.random_range(-200.0..200.0), rng.random_range(-200.0..200.0));
                sum += f.velocity_at(&p).norm_squared();
                n += 1;
            }
            (0..250).for_each(|_| f.advance(0.001));
        }
    }
    sum / n as f64
}

#[test]
fn variance_matches_the_mode_sum_and_the_s16_integral() {
    // ⟨|U|²⟩ = V₀² Σ E(kₙ)Δkₙ exactly in expectation (each mode contributes 2aₙ²·½).
    let params = SyntheticParams { v0: 0.8, ..Default::default() };
    let k = params.wavenumbers();
    let sum: f64 = k.iter().zip(delta_k(&k)).map(|(&k, d)| kolmogorov(params.c, k) * d).sum::<f64>() * 0.64;
    let measured = mean_square(&params, 8);
    assert!((measured / sum - 1.0).abs() < 0.03, "⟨|U|²⟩ {measured} vs V₀²ΣEΔk {sum}");
    // S16's integral V₀² ∫ E dk = V₀² (3/2) C (k₁^(−2/3) − k_N^(−2/3)) in closed form. The paper's
    // linear spacing (Δk₁ = k₁/2, a rectangle rule on a k^(−5/3) integrand) gives 1.084× it.
    let integral = |p: &SyntheticParams| {
        let k = p.wavenumbers();
        p.v0 * p.v0 * 1.5 * p.c * (k[0].powf(-2.0 / 3.0) - k[k.len() - 1].powf(-2.0 / 3.0))
    };
    let ratio = sum / integral(&params);
    assert!((ratio - 1.084).abs() < 0.01, "linear: ΣEΔk / ∫E dk = {ratio}");
    // With fine geometric spacing the sum is the integral, and so is the measured variance.
    let fine = SyntheticParams { n_modes: 2000, eta: Some(0.04), distribution: KDistribution::Geometric, ..params };
    let kf = fine.wavenumbers();
    let fine_sum: f64 = kf.iter().zip(delta_k(&kf)).map(|(&k, d)| kolmogorov(fine.c, k) * d).sum::<f64>() * 0.64;
    assert!((fine_sum / integral(&fine) - 1.0).abs() < 0.002, "geometric: ΣEΔk {fine_sum} vs ∫ {}", integral(&fine));
    // The literal S2 has no random spatial phase, so the ensemble is not homogeneous: near the
    // field's origin ⟨U⟩ ≠ 0 and ⟨|U|²⟩ is raised; with many close geometric modes that bias
    // survives the box average (+4 % here). The `random_phase` option removes it.
    let homogeneous = SyntheticParams { random_phase: true, ..fine.clone() };
    let measured = mean_square(&homogeneous, 8);
    assert!((measured / integral(&fine) - 1.0).abs() < 0.03, "{measured} vs ∫ {}", integral(&fine));
}
