//! How far the DNS flow is from a steady Euler flow, and where its energy goes (the literal
//! S19 forcing's shell, docs/results.md "Fig. S7").

use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use serde::Serialize;

use super::ops::{derive, Deriv};
use super::vorticity::Dns;

/// Grid statistics of the advection term U·∇Γ of eq. S19.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EulerCheck {
    /// ⟨|U·∇Γ|⟩ / ⟨|U| |∇Γ|⟩ over the grid (0: U ⟂ ∇Γ everywhere, a steady Euler flow).
    pub alignment: f64,
    /// rms(U·∇Γ) / rms(|U| |∇Γ|).
    pub alignment_rms: f64,
    /// `alignment` of the forcing shell's part of the flow alone (U and Γ from the shell's Γ̂).
    pub shell_alignment: f64,
    /// Fraction of the energy on the forcing shell.
    pub shell_energy_fraction: f64,
    /// Energy dissipation rates −dE/dt of the hypo- and hyper-viscous terms (Σ_k L(k)|Γ̂_k|²/k²
    /// over the full plane for each part of L), and of both on the forcing shell.
    pub dissipation_hypo: f64,
    pub dissipation_hyper: f64,
    pub dissipation_on_shell: f64,
    /// ε_inj of the parameters.
    pub injection: f64,
}

/// The advection and dissipation diagnostics of the current state.
pub fn euler_check(dns: &Dns) -> EulerCheck {
    let (ops, om) = (dns.ops(), dns.omega());
    let (whole, whole_rms) = alignment(dns, om);
    let mut shell = vec![Complex64::default(); om.len()];
    for &(i, _, _) in &ops.shell {
        shell[i] = om[i];
        if i < ops.n {
            shell[ops.n - i] = om[ops.n - i];
        }
    }
    let e_shell: f64 = ops.shell.iter().map(|&(i, w, k2)| 0.5 * w * om[i].norm_sqr() / k2).sum();
    let (hypo, hyper, on_shell) = dissipation(dns);
    EulerCheck {
        alignment: whole,
        alignment_rms: whole_rms,
        shell_alignment: alignment(dns, &shell).0,
        shell_energy_fraction: e_shell / dns.energy(),
        dissipation_hypo: hypo,
        dissipation_hyper: hyper,
        dissipation_on_shell: on_shell,
        injection: dns.params().eps_inj(),
    }
}

/// (⟨|U·∇Γ|⟩/⟨|U||∇Γ|⟩, rms(U·∇Γ)/rms(|U||∇Γ|)) of the flow with vorticity spectrum `om`.
fn alignment(dns: &Dns, om: &[Complex64]) -> (f64, f64) {
    let n = dns.params().n;
    let fields: Vec<Vec<f64>> = [Deriv::U, Deriv::V, Deriv::GradX, Deriv::GradY]
        .into_iter()
        .map(|d| {
            let mut spec = vec![Complex64::default(); dns.fft().spec_len()];
            let (mut work, mut out) = (spec.clone(), vec![0.0; n * n]);
            derive(dns.ops(), om, &mut spec, d);
            let mut scratch = Default::default();
            dns.fft().inverse(&spec, &mut out, dns.ops().kmax, &mut work, &mut scratch);
            out
        })
        .collect();
    let (u, v, gx, gy) = (&fields[0], &fields[1], &fields[2], &fields[3]);
    let (a, b, a2, b2) = (0..n * n)
        .into_par_iter()
        .map(|i| {
            let adv = u[i] * gx[i] + v[i] * gy[i];
            let mag = (u[i] * u[i] + v[i] * v[i]).sqrt() * (gx[i] * gx[i] + gy[i] * gy[i]).sqrt();
            (adv.abs(), mag, adv * adv, mag * mag)
        })
        .reduce(|| (0.0, 0.0, 0.0, 0.0), |x, y| (x.0 + y.0, x.1 + y.1, x.2 + y.2, x.3 + y.3));
    (a / b, (a2 / b2).sqrt())
}

/// dE/dt of each damping term, E = ½ Σ|Γ̂|²/k²: (hypo, hyper, both on the forcing shell).
fn dissipation(dns: &Dns) -> (f64, f64, f64) {
    let (ops, p, om) = (dns.ops(), dns.params(), dns.omega());
    let n = ops.n;
    let (mut hypo, mut hyper) = (0.0, 0.0);
    for (i, c) in om.iter().enumerate().take((ops.kmax + 1) * n) {
        let ik2 = ops.inv_k2[i];
        if ik2 == 0.0 {
            continue;
        }
        let k2 = 1.0 / ik2;
        let w = ops.weight(i / n) * c.norm_sqr() * ik2;
        hypo += w * p.nu_hypo / (k2 * k2);
        hyper += w * p.nu_hyper * k2.powi(8);
    }
    let shell: f64 = ops.shell.iter().map(|&(i, w, k2)| w * om[i].norm_sqr() / k2 * ops.lin[i]).sum();
    (hypo, hyper, shell)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::dns::DnsParams;

    #[test]
    fn a_single_shell_mode_is_a_steady_euler_flow_and_a_broadband_field_is_not() {
        // One Fourier mode: U ⟂ ∇Γ everywhere.
        let mut d = Dns::zero(DnsParams::scaled(32)).unwrap();
        d.omega_mut()[3 * 32 + 2] = Complex64::new(1.0, 0.5);
        d.symmetrise();
        assert!(euler_check(&d).alignment < 1e-12);
        let mut b = Dns::zero(DnsParams::scaled(32)).unwrap();
        b.set_random_spectrum(1, 1.0, 10.0, -5.0 / 3.0, 1.0);
        let c = euler_check(&b);
        assert!(c.alignment > 0.2 && c.alignment < 1.0, "{c:?}");
        // Total dissipation 2 Σ L(k) E(k) (the factor ½ of E and the 2 of d|Γ̂|²/dt cancel).
        assert!(c.dissipation_hypo > 0.0 && c.dissipation_hyper > 0.0);
    }
}
