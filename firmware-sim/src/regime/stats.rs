//! Means over wind realisations with 95 % confidence intervals (Student's t), and ratios of
//! paired flights as geometric means (a ratio's error is multiplicative). Pure.

use serde::{Deserialize, Serialize};

/// A mean with its 95 % interval [lo, hi] over `n` values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ci {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

/// The two-sided 95 % quantile of Student's t with `df` degrees of freedom.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
        2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    match df {
        0 => f64::NAN,
        1..=30 => T[df - 1],
        _ => 1.96 + 2.4 / df as f64,
    }
}

impl Ci {
    /// The mean of the finite `v` and its t interval (NaN bounds for fewer than two values).
    pub fn of(v: &[f64]) -> Self {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self { mean: f64::NAN, lo: f64::NAN, hi: f64::NAN, n };
        }
        let m = v.iter().sum::<f64>() / n as f64;
        let half = if n < 2 {
            f64::NAN
        } else {
            let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
            t975(n - 1) * (var / n as f64).sqrt()
        };
        Self { mean: m, lo: m - half, hi: m + half, n }
    }

    /// The geometric mean of positive ratios with the t interval of their logarithms.
    pub fn ratio(v: &[f64]) -> Self {
        let logs: Vec<f64> = v.iter().filter(|x| x.is_finite() && **x > 0.0).map(|x| x.ln()).collect();
        let c = Self::of(&logs);
        Self { mean: c.mean.exp(), lo: c.lo.exp(), hi: c.hi.exp(), n: c.n }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interval_of_known_samples() {
        let c = Ci::of(&[1.0, 2.0, 3.0, 4.0, f64::NAN]);
        assert_eq!((c.mean, c.n), (2.5, 4));
        // s = √(5/3), half width t(3)·s/2.
        let half = 3.182 * (5.0f64 / 3.0).sqrt() / 2.0;
        assert!((c.hi - 2.5 - half).abs() < 1e-12 && (2.5 - c.lo - half).abs() < 1e-12);
        assert!(Ci::of(&[7.0]).lo.is_nan());
    }

    #[test]
    fn ratios_are_geometric() {
        let c = Ci::ratio(&[2.0, 8.0]);
        assert!((c.mean - 4.0).abs() < 1e-12);
        assert!(c.lo < 4.0 && c.hi > 4.0 && (c.lo * c.hi - 16.0).abs() < 1e-9, "symmetric in log");
        assert_eq!(Ci::ratio(&[-1.0, 0.0]).n, 0);
    }
}
