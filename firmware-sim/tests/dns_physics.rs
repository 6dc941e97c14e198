//! Physics checks of the eq. S19 solver (`wind::dns`).

use rustfft::num_complex::Complex64;
use stencil_sim::wind::dns::fft2::{wavenumber, Fft2Scratch};
use stencil_sim::wind::dns::interp::{exact, Refined};
use stencil_sim::wind::dns::{Dns, DnsParams, ForcingNorm};

fn base(n: usize) -> DnsParams {
    DnsParams {
        n,
        nu_hypo: 0.0,
        nu_hyper: 0.0,
        k_inj: 10.0,
        f0: 0.0,
        cfl: 0.5,
        dt_max: 0.05,
        ..DnsParams::seed_paper()
    }
}

/// Inviscid, unforced: energy and enstrophy are invariants of the truncated (Galerkin) system, so
/// they drift only by the RK4 time error, which falls as dt⁴ (RK4 damps oscillations by O(dt⁵)
/// per step).
#[test]
fn inviscid_energy_and_enstrophy_conserved_over_many_eddy_times() {
    let run = |cfl: f64| {
        let mut d = Dns::zero(DnsParams { cfl, ..base(64) }).unwrap();
        d.set_random_spectrum(7, 1.0, 12.0, -5.0 / 3.0, 0.5);
        let (e0, z0) = (d.energy(), d.enstrophy());
        // Eddy time of the vorticity field: 1/Γ_rms = 1/sqrt(2Z).
        let t_eddy = 1.0 / (2.0 * z0).sqrt();
        d.advance_to(50.0 * t_eddy);
        let (de, dz) = ((d.energy() - e0) / e0, (d.enstrophy() - z0) / z0);
        println!("cfl {cfl}: t_eddy = {t_eddy:.4}, steps = {}, dE/E = {de:.3e}, dZ/Z = {dz:.3e}", d.steps());
        assert!(d.steps() > 200, "the flow must actually be integrated ({} steps)", d.steps());
        (de, dz)
    };
    let (de1, dz1) = run(0.4);
    let (de2, dz2) = run(0.2);
    let (de3, dz3) = run(0.1);
    assert!(de3.abs() < 1e-7 && dz3.abs() < 1e-5, "{de3:e} {dz3:e}");
    // Fourth order: halving dt divides the drift by ~16.
    for (a, b) in [(de1, de2), (de2, de3), (dz1, dz2), (dz2, dz3)] {
        assert!(a.abs() / b.abs() > 10.0, "drift not converging at 4th order: {a:e} → {b:e}");
    }
}

/// A single Fourier mode (with its conjugate) is a steady Euler solution: under S19 without
/// forcing it decays exactly as e^{−(ν_i/k⁴ + ν_u k¹⁶) t}.
#[test]
fn single_mode_decays_at_its_dissipation_rate() {
    let p = DnsParams { nu_hypo: 0.5, nu_hyper: 1e-14, ..base(64) };
    for (kx, ky) in [(3usize, 4i64), (0, 5), (7, -2)] {
        let mut d = Dns::zero(p.clone()).unwrap();
        let n = 64;
        let q = ky.rem_euclid(n as i64) as usize;
        let a0 = Complex64::new(0.3, -0.2);
        d.omega_mut()[kx * n + q] = a0;
        if kx == 0 {
            d.omega_mut()[n - q] = a0.conj();
        }
        let k2 = (kx * kx) as f64 + (ky * ky) as f64;
        let rate = p.nu_hypo / (k2 * k2) + p.nu_hyper * k2.powi(8);
        let t = 3.7;
        d.advance_to(t);
        let want = a0 * (-rate * d.time()).exp();
        let got = d.omega()[kx * n + q];
        let rel = (got - want).norm() / want.norm();
        println!("k = ({kx},{ky}) rate {rate:.4e}, steps {}, rel err {rel:.2e}", d.steps());
        assert!(rel < 1e-12, "mode ({kx},{ky}): {got} vs {want}");
        let others: f64 =
            d.omega().iter().enumerate().filter(|(i, _)| *i != kx * n + q && *i != n - q).map(|(_, c)| c.norm()).sum();
        assert!(others < 1e-14, "energy leaked to other modes: {others:e}");
    }
}

/// The grid velocity, transformed back, has zero spectral divergence to round-off.
#[test]
fn velocity_is_divergence_free() {
    let mut d = Dns::zero(base(64)).unwrap();
    d.set_random_spectrum(3, 1.0, 20.0, -5.0 / 3.0, 1.0);
    let (mut u, mut v, _) = d.grid_fields();
    let n = 64;
    let fft = d.fft().clone();
    let mut su = vec![Complex64::default(); fft.spec_len()];
    let mut sv = su.clone();
    let mut s = Fft2Scratch::default();
    fft.forward(&mut u, &mut su, n / 2, &mut s);
    fft.forward(&mut v, &mut sv, n / 2, &mut s);
    let (mut div, mut grad) = (0.0f64, 0.0f64);
    for kx in 0..=n / 2 {
        for q in 0..n {
            let ky = wavenumber(q, n) as f64;
            let i = kx * n + q;
            div = div.max((su[i] * kx as f64 + sv[i] * ky).norm());
            grad = grad.max((su[i] * kx as f64).norm());
        }
    }
    println!("max |k·Û| = {div:.2e}, max |kx û| = {grad:.2e}");
    assert!(grad > 0.1);
    assert!(div < 1e-14 * grad.max(1.0), "divergence {div:e}");
}

/// Without dissipation the forcing alone changes E: the nonlinear term only redistributes it.
/// ExactEnergy injects ε = f_0/k_inj²; the literal S19 normalisation injects f_0⟨k⁻²⟩_shell.
#[test]
fn forcing_injects_energy_at_f0_over_kinj_squared() {
    for norm in [ForcingNorm::ExactEnergy, ForcingNorm::Literal] {
        let p = DnsParams { f0: 0.05, k_inj: 12.0, forcing: norm, ..base(64) };
        let mut d = Dns::new(p.clone()).unwrap();
        d.set_random_spectrum(5, 2.0, 15.0, -5.0 / 3.0, 1e-3);
        let e0 = d.energy();
        let t = 2.0;
        d.advance_to(t);
        let rate = (d.energy() - e0) / t;
        let eps = p.eps_inj();
        println!("{norm:?}: dE/dt = {rate:.6e}, f0/k_inj² = {eps:.6e}");
        match norm {
            ForcingNorm::ExactEnergy => assert!((rate / eps - 1.0).abs() < 1e-4, "{rate} vs {eps}"),
            ForcingNorm::RandomPhase => unreachable!(),
            ForcingNorm::Literal => {
                let (lo, hi) = (p.f0 / (p.k_inj + 0.5).powi(2), p.f0 / (p.k_inj - 0.5).powi(2));
                assert!(rate > lo && rate < hi, "{rate} not in [{lo}, {hi}]");
            }
        }
    }
}

/// Cubic interpolation on the 2× spectrally refined grid against the exact Fourier sum, for a
/// field with the DNS's spectrum shape (k^(−5/3) up to the dealiasing cut-off).
#[test]
fn interpolation_matches_exact_spectral_sum() {
    let n = 64;
    let mut d = Dns::zero(base(n)).unwrap();
    d.set_random_spectrum(11, 1.0, 21.0, -5.0 / 3.0, 1.0);
    let pts: Vec<[f64; 2]> = (0..200)
        .map(|i| {
            [
                (i as f64 * 0.7548776662) % 1.0 * std::f64::consts::TAU,
                (i as f64 * 0.5698402910) % 1.0 * std::f64::consts::TAU,
            ]
        })
        .collect();
    let reference = exact(&d, &pts);
    let rms = |a: &[[f64; 2]]| (a.iter().map(|v| v[0] * v[0] + v[1] * v[1]).sum::<f64>() / a.len() as f64).sqrt();
    let u_rms = rms(&reference);
    let mut errs = Vec::new();
    for refine in [1, 2, 4] {
        let mut r = Refined::new(refine);
        r.update(&d);
        let mut out = vec![[0.0; 2]; pts.len()];
        r.velocity(&pts, &mut out);
        let diff: Vec<[f64; 2]> = out.iter().zip(&reference).map(|(a, b)| [a[0] - b[0], a[1] - b[1]]).collect();
        let e = rms(&diff) / u_rms;
        println!("refine {refine}: rms error / u_rms = {e:.3e}");
        errs.push(e);
    }
    // Fourth-order interpolation: each doubling of the grid divides the error by ~16.
    assert!(errs[1] < errs[0] / 8.0 && errs[2] < errs[1] / 8.0, "{errs:?}");
    assert!(errs[1] < 1e-2, "{errs:?}");
    // At a grid node the refined grid is exact.
    let node = [[2.0 * std::f64::consts::PI * 5.0 / n as f64, 2.0 * std::f64::consts::PI * 17.0 / n as f64]];
    let mut r = Refined::new(2);
    r.update(&d);
    let mut out = [[0.0; 2]];
    r.velocity(&node, &mut out);
    let ex = exact(&d, &node)[0];
    assert!((out[0][0] - ex[0]).abs() < 1e-12 && (out[0][1] - ex[1]).abs() < 1e-12, "{out:?} vs {ex:?}");
}

/// The advection term against a hand-computed case: ψ = cos x + cos 2y gives Γ = cos x + 4 cos 2y
/// and U·∇Γ = −6 sin x sin 2y, so ∂_tΓ = 6 sin x sin 2y = (3/2)[e^{i(x−2y)} − e^{i(x+2y)}] + c.c.
#[test]
fn advection_term_matches_analytic_jacobian() {
    let n = 32;
    let mut d = Dns::zero(DnsParams { k_inj: 5.0, ..base(n) }).unwrap();
    {
        let om = d.omega_mut();
        // cos x → ½ at (1, 0); 4 cos 2y → 2 at (0, ±2).
        om[n] = Complex64::new(0.5, 0.0);
        om[2] = Complex64::new(2.0, 0.0);
        om[n - 2] = Complex64::new(2.0, 0.0);
    }
    let h = 1e-5;
    d.step_fixed(h);
    let rate = |kx: usize, ky: i64| (d.omega()[kx * n + ky.rem_euclid(n as i64) as usize]) / h;
    let (a, b) = (rate(1, -2), rate(1, 2));
    println!("dΓ̂(1,−2)/dt = {a}, dΓ̂(1,2)/dt = {b}");
    assert!((a - Complex64::new(1.5, 0.0)).norm() < 1e-4, "{a}");
    assert!((b - Complex64::new(-1.5, 0.0)).norm() < 1e-4, "{b}");
}

/// The random-phase option injects ε = f_0/k_inj² on average (ν = 0: E grows by ε t up to the
/// noise's sampling error), and its noise depends only on (seed, step), so runs are reproducible.
#[test]
fn random_phase_forcing_injects_eps_on_average() {
    let p = DnsParams { f0: 0.05, k_inj: 12.0, forcing: ForcingNorm::RandomPhase, ..base(64) };
    let mut d = Dns::zero(p.clone()).unwrap();
    d.set_random_spectrum(5, 2.0, 15.0, -5.0 / 3.0, 1e-3);
    let mut d2 = d.clone();
    let e0 = d.energy();
    let t = 20.0;
    d.advance_to(t);
    d2.advance_to(t);
    let rate = (d.energy() - e0) / t;
    println!("random phase: dE/dt = {rate:.4e}, eps = {:.4e}, steps {}", p.eps_inj(), d.steps());
    assert!((rate / p.eps_inj() - 1.0).abs() < 0.1, "{rate}");
    assert_eq!(d.energy().to_bits(), d2.energy().to_bits());
}
