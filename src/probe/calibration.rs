//! From the forces' structure function to the flow's: S_U(r) = S_F(r) / C, with the
//! calibration C stated (docs/results.md, "the amplitude readout"). The shape (slope) needs
//! no calibration; the amplitude does:
//! - `drag`: C = γ², the strong-control limit where the force balances the drag on the
//!   non-affine relative velocity, per unit mass (m dv/dt = −γ(v − U) + F);
//! - `a_sat`: C = A_sat γ², the same with the saturated amplitude A_sat of a calibration flight;
//! - `kappa`: C = κ γ |h_X|, the weak-control (relaxation) regime, κ the flow's correlation
//!   time seen by the ring, from a calibration flight.
//!
//! And the calibration itself: A = ⟨S_F/S_U⟩_r / γ² (geometric mean over the bins both hold)
//! from a flight with the simulator's truth, κ = A γ / |h_X|. Pure.

use serde::Serialize;

use super::bootstrap::{BinCi, Bootstrapped, Interval};

/// How S_F is turned into S_U.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Calibration {
    Drag { gamma: f64 },
    ASat { a_sat: f64, gamma: f64 },
    Kappa { kappa: f64, gamma: f64, h_x: f64 },
}

/// A calibration that cannot be used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibrationError {
    #[error("the calibration needs γ > 0 (the vehicles' linear drag rate, s⁻¹), got {0}")]
    Gamma(f64),
    #[error("the calibration constant must be finite and > 0, got {0}")]
    Constant(f64),
    #[error("κ needs h_X ≠ 0 (Model B's gain of the swarm file), got {0}")]
    Gain(f64),
}

impl Calibration {
    /// Checks the numbers once.
    pub fn validated(self) -> Result<Self, CalibrationError> {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        let (gamma, c) = match self {
            Calibration::Drag { gamma } => (gamma, 1.0),
            Calibration::ASat { a_sat, gamma } => (gamma, a_sat),
            Calibration::Kappa { kappa, gamma, h_x } => {
                if !(h_x.is_finite() && h_x != 0.0) {
                    return Err(CalibrationError::Gain(h_x));
                }
                (gamma, kappa)
            }
        };
        if !ok(gamma) {
            return Err(CalibrationError::Gamma(gamma));
        }
        if !ok(c) {
            return Err(CalibrationError::Constant(c));
        }
        Ok(self)
    }

    /// C in S_U = S_F / C (s⁻²).
    pub fn factor(&self) -> f64 {
        match *self {
            Calibration::Drag { gamma } => gamma * gamma,
            Calibration::ASat { a_sat, gamma } => a_sat * gamma * gamma,
            Calibration::Kappa { kappa, gamma, h_x } => kappa * gamma * h_x.abs(),
        }
    }

    pub fn describe(&self) -> String {
        match *self {
            Calibration::Drag { gamma } => format!("S_U = S_F / γ² (drag balance, γ = {gamma} s⁻¹; uncalibrated)"),
            Calibration::ASat { a_sat, gamma } => {
                format!("S_U = S_F / (A_sat γ²), A_sat = {a_sat:.4}, γ = {gamma} s⁻¹")
            }
            Calibration::Kappa { kappa, gamma, h_x } => {
                format!("S_U = S_F / (κ γ |h_X|), κ = {kappa:.4} s, γ = {gamma} s⁻¹, h_X = {h_x} s⁻²")
            }
        }
    }
}

/// S_U implied by S_F under `c`, bin by bin with the intervals scaled alike.
pub fn implied(s_f: &Bootstrapped, c: &Calibration) -> Vec<BinCi> {
    let k = c.factor();
    s_f.bins
        .iter()
        .map(|b| BinCi { r: b.r, s: b.s / k, pairs: b.pairs, ci: Interval { lo: b.ci.lo / k, hi: b.ci.hi / k } })
        .collect()
}

/// The bin of `b` at the r of `a`'s bin: the nearest in log r, within 10 % (the series of one
/// flight share their bins, so the same pairs give the same r).
pub fn same_bin(r: f64, b: &[BinCi]) -> Option<&BinCi> {
    b.iter().filter(|y| (y.r / r).ln().abs() < 0.1).min_by(|p, q| (p.r / r).ln().abs().total_cmp(&(q.r / r).ln().abs()))
}

/// The bins of `a` and `b` at the same r, both positive: (S_a, S_b).
fn matched(a: &[BinCi], b: &[BinCi]) -> Vec<(f64, f64)> {
    a.iter().filter(|x| x.s > 0.0).filter_map(|x| same_bin(x.r, b).filter(|y| y.s > 0.0).map(|y| (x.s, y.s))).collect()
}

/// Geometric mean over the matched bins of S_a / S_b (None: no bin in common).
pub fn ratio(a: &[BinCi], b: &[BinCi]) -> Option<f64> {
    let m = matched(a, b);
    (!m.is_empty()).then(|| (m.iter().map(|(x, y)| (x / y).ln()).sum::<f64>() / m.len() as f64).exp())
}

/// A calibration flight's readout: A = ⟨S_F/S_U⟩ / γ² and κ = A γ / |h_X|.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Readout {
    pub a: f64,
    pub kappa: Option<f64>,
    pub gamma: f64,
    pub bins: usize,
}

pub fn readout(s_f: &Bootstrapped, s_u: &Bootstrapped, gamma: f64, h_x: Option<f64>) -> Option<Readout> {
    let r = ratio(&s_f.bins, &s_u.bins)?;
    let a = r / (gamma * gamma);
    let kappa = h_x.filter(|h| *h != 0.0).map(|h| a * gamma / h.abs());
    Some(Readout { a, kappa, gamma, bins: matched(&s_f.bins, &s_u.bins).len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boot(s: &[(f64, f64)]) -> Bootstrapped {
        Bootstrapped {
            bins: s.iter().map(|&(r, s)| BinCi { r, s, pairs: 1, ci: Interval { lo: 0.5 * s, hi: 2.0 * s } }).collect(),
            slope: None,
            slope_ci: None,
            prefactor: None,
            samples: 1,
            dt_s: 0.5,
            correlation_time_s: 0.5,
            block: 1,
            block_s: 0.5,
            blocks: 1.0,
            resamples: 0,
            seed: 0,
            level: 0.95,
        }
    }

    #[test]
    fn a_calibration_flight_recovers_the_amplitude_and_the_implied_s_u_is_the_truth() {
        let truth = boot(&[(1.0, 0.2), (2.0, 0.32), (4.0, 0.5)]);
        // Forces 3 γ² times the flow's, γ = 2: A = 3, κ = A γ / |h_X| = 3 · 2 / 0.5 = 12.
        let flight = boot(&[(1.0, 2.4), (2.0, 3.84), (4.1, 6.0)]);
        let r = readout(&flight, &truth, 2.0, Some(-0.5)).unwrap();
        assert!((r.a - 3.0).abs() < 1e-12 && (r.kappa.unwrap() - 12.0).abs() < 1e-9 && r.bins == 3, "{r:?}");
        for c in [
            Calibration::ASat { a_sat: r.a, gamma: 2.0 },
            Calibration::Kappa { kappa: r.kappa.unwrap(), gamma: 2.0, h_x: -0.5 },
        ] {
            let u = implied(&flight, &c.validated().unwrap());
            assert!((ratio(&u, &truth.bins).unwrap() - 1.0).abs() < 1e-12, "{c:?}");
            assert!((u[0].ci.hi - 2.0 * u[0].s).abs() < 1e-12);
        }
        // Uncalibrated drag balance: S_F / γ², 3× the truth.
        let u = implied(&flight, &Calibration::Drag { gamma: 2.0 });
        assert!((ratio(&u, &truth.bins).unwrap() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn bad_calibrations_are_refused() {
        assert_eq!(Calibration::Drag { gamma: 0.0 }.validated(), Err(CalibrationError::Gamma(0.0)));
        assert_eq!(
            Calibration::ASat { a_sat: f64::NAN, gamma: 1.0 }.validated().map_err(|e| e.to_string()).unwrap_err(),
            CalibrationError::Constant(f64::NAN).to_string()
        );
        assert_eq!(
            Calibration::Kappa { kappa: 1.0, gamma: 1.0, h_x: 0.0 }.validated(),
            Err(CalibrationError::Gain(0.0))
        );
        assert!(ratio(&boot(&[(1.0, 1.0)]).bins, &boot(&[(5.0, 1.0)]).bins).is_none());
        // Neighbouring bins 30 % apart are not the same bin, either way round.
        let near = boot(&[(9.18, 1.0), (12.0, 2.0)]);
        assert_eq!(same_bin(12.0, &near.bins).map(|b| b.s), Some(2.0));
        assert_eq!(same_bin(9.18, &near.bins).map(|b| b.s), Some(1.0));
        assert!(same_bin(10.6, &near.bins).is_none());
    }
}
