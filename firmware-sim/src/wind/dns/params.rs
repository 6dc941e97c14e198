//! Parameters of the 2-D DNS (Supplement §7), validated once.

use serde::{Deserialize, Serialize};

/// How the forcing of eq. S19 is normalised on the injection shell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ForcingNorm {
    /// The literal S19 form f̂_k = f_0 Γ̂_k / Σ_shell |Γ̂_k|². Energy input
    /// ε = f_0 Σ_shell(|Γ̂_k|²/k²) / Σ_shell|Γ̂_k|², equal to f_0/k_inj² to within the shell's
    /// width (|k| ∈ [k_inj − ½, k_inj + ½): ±0.8 % at k_inj = 130). Default (reproduction).
    #[default]
    Literal,
    /// f̂_k = (f_0/k_inj²) Γ̂_k / Σ_shell(|Γ̂_k|²/k²): injects exactly ε = f_0/k_inj².
    ExactEnergy,
    /// Not S19's form: white-in-time Gaussian forcing with random phases on the shell, amplitude
    /// fixed so the mean energy input is ε = f_0/k_inj² (added after each step, Euler–Maruyama;
    /// the noise is drawn from (seed, step number), so restarts stay bit-identical).
    RandomPhase,
}

/// Solver parameters. Lengths and times in the DNS's own units (box 2π).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DnsParams {
    /// Grid points per side (a power of two).
    pub n: usize,
    /// Hypo-viscosity ν_i (damping rate ν_i/k⁴).
    pub nu_hypo: f64,
    /// Hyper-viscosity ν_u (damping rate ν_u k¹⁶).
    pub nu_hyper: f64,
    /// Forcing shell |k| ∈ [k_inj − ½, k_inj + ½).
    pub k_inj: f64,
    /// Forcing amplitude f_0 (enstrophy injection rate; ε_inj = f_0/k_inj²).
    pub f0: f64,
    /// Forcing normalisation.
    #[serde(default)]
    pub forcing: ForcingNorm,
    /// Width of the forcing band: |k| ∈ [k_inj − w/2, k_inj + w/2). The literal reading of
    /// Σ_{k=k_inj} is the integer shell, w = 1 (default); wider bands are an option.
    #[serde(default = "default_shell_width")]
    pub shell_width: f64,
    /// Advective CFL number: dt·max(|u|+|v|)/dx ≤ cfl.
    pub cfl: f64,
    /// Largest time step.
    pub dt_max: f64,
    /// Seed of the random initial vorticity on the forcing shell.
    pub seed: u64,
}

fn default_shell_width() -> f64 {
    1.0
}

/// Invalid DNS parameters.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamsError {
    #[error("grid size n = {0} must be a power of two ≥ 16")]
    Grid(usize),
    #[error("forcing band k_inj = {k_inj} must lie in [1, n/3 − width/2] = [1, {max}] (2/3 dealiasing), width in (0, k_inj)")]
    Shell { k_inj: f64, max: f64 },
    #[error("{name} = {value} must be finite and ≥ 0")]
    Negative { name: &'static str, value: f64 },
    #[error("cfl = {0} must be in (0, 1.5]")]
    Cfl(f64),
    #[error("dt_max = {0} must be finite and > 0")]
    DtMax(f64),
}

impl DnsParams {
    /// The seed paper's run: 512², ν_i = 0.5, ν_u = 1e−35, k_inj = 130, f_0 = 0.05.
    pub fn seed_paper() -> Self {
        Self {
            n: 512,
            nu_hypo: 0.5,
            nu_hyper: 1e-35,
            k_inj: 130.0,
            f0: 0.05,
            forcing: ForcingNorm::Literal,
            shell_width: 1.0,
            cfl: 0.8,
            dt_max: 0.1,
            seed: 1,
        }
    }

    /// The seed run rescaled to an `n` grid: k_inj ∝ n and ν_u ∝ n⁻¹⁶, so the forcing shell and the
    /// hyper-viscous cut-off sit at the same fraction of the dealiased range (ν_u k¹⁶ is unchanged at
    /// k/k_inj fixed); ν_i and f_0 are kept (so ε_inj = f_0/k_inj² grows as n⁻²).
    pub fn scaled(n: usize) -> Self {
        let s = Self::seed_paper();
        let r = n as f64 / s.n as f64;
        Self { n, k_inj: (s.k_inj * r).round(), nu_hyper: s.nu_hyper * r.powi(-16), ..s }
    }

    /// Checks the parameters once.
    pub fn validate(&self) -> Result<(), ParamsError> {
        if self.n < 16 || !self.n.is_power_of_two() {
            return Err(ParamsError::Grid(self.n));
        }
        let max = (self.n / 3) as f64 - 0.5 * self.shell_width;
        if !(self.k_inj >= 1.0 && self.k_inj <= max && self.shell_width > 0.0 && self.shell_width < self.k_inj) {
            return Err(ParamsError::Shell { k_inj: self.k_inj, max });
        }
        for (name, value) in [("nu_hypo", self.nu_hypo), ("nu_hyper", self.nu_hyper), ("f0", self.f0)] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ParamsError::Negative { name, value });
            }
        }
        if !(self.cfl > 0.0 && self.cfl <= 1.5) {
            return Err(ParamsError::Cfl(self.cfl));
        }
        if !(self.dt_max.is_finite() && self.dt_max > 0.0) {
            return Err(ParamsError::DtMax(self.dt_max));
        }
        Ok(())
    }

    /// Nominal energy injection rate ε_inj = f_0 / k_inj².
    pub fn eps_inj(&self) -> f64 {
        self.f0 / (self.k_inj * self.k_inj)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_is_valid_and_matches_paper_eps() {
        let p = DnsParams::seed_paper();
        p.validate().unwrap();
        // Supplement §7: ε_inj = 2.96·10⁻⁶.
        assert!((p.eps_inj() - 2.96e-6).abs() < 0.005e-6);
    }

    #[test]
    fn shipped_configs_parse_and_validate() {
        let lit: DnsParams = toml::from_str(include_str!("../../../configs/dns/seed-literal-512.toml")).unwrap();
        assert_eq!(lit, DnsParams::seed_paper());
        for text in [
            include_str!("../../../configs/dns/random-phase-512.toml"),
            include_str!("../../../configs/dns/random-phase-256.toml"),
        ] {
            let p: DnsParams = toml::from_str(text).unwrap();
            p.validate().unwrap();
            assert_eq!(p.forcing, ForcingNorm::RandomPhase);
        }
    }

    #[test]
    fn rejects_bad_values() {
        let p = DnsParams::seed_paper();
        assert_eq!(DnsParams { n: 500, ..p.clone() }.validate(), Err(ParamsError::Grid(500)));
        assert!(matches!(DnsParams { k_inj: 171.0, ..p.clone() }.validate(), Err(ParamsError::Shell { .. })));
        assert!(matches!(DnsParams { f0: -1.0, ..p.clone() }.validate(), Err(ParamsError::Negative { .. })));
        assert_eq!(DnsParams { cfl: 0.0, ..p.clone() }.validate(), Err(ParamsError::Cfl(0.0)));
        assert!(DnsParams::scaled(256).validate().is_ok());
        assert_eq!(DnsParams::scaled(256).k_inj, 65.0);
    }
}
