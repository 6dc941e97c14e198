//! Shell-summed energy spectrum E(k) and its power-law slope.

use super::vorticity::Dns;

/// E(k) for integer shells k = 0..=⌊n/3·√2⌋: the sum of ½|Γ̂_k|²/|k|² over round(|k|) = k, so that
/// Σ_k E(k) is the energy per unit area.
pub fn energy_spectrum(dns: &Dns) -> Vec<f64> {
    let ops = dns.ops();
    let n = ops.n;
    let kmax = ops.kmax;
    let nshell = ((kmax as f64) * std::f64::consts::SQRT_2).ceil() as usize + 2;
    let mut e = vec![0.0; nshell];
    let om = dns.omega();
    for kx in 0..=kmax {
        let w = ops.weight(kx);
        for q in 0..n {
            let i = kx * n + q;
            let ik2 = ops.inv_k2[i];
            if ik2 == 0.0 {
                continue;
            }
            let k = (1.0 / ik2).sqrt();
            e[k.round() as usize] += 0.5 * w * om[i].norm_sqr() * ik2;
        }
    }
    e
}

/// Least-squares slope of log E against log k over shells `k_lo..=k_hi` (shells with E > 0).
/// Returns `None` with fewer than two usable shells.
pub fn fit_slope(spectrum: &[f64], k_lo: usize, k_hi: usize) -> Option<f64> {
    let pts: Vec<(f64, f64)> = (k_lo.max(1)..=k_hi.min(spectrum.len().saturating_sub(1)))
        .filter(|&k| spectrum[k] > 0.0)
        .map(|k| ((k as f64).ln(), spectrum[k].ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let nf = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    Some(sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_exact_power_law() {
        let s: Vec<f64> = (0..100).map(|k| if k == 0 { 0.0 } else { 3.0 * (k as f64).powf(-5.0 / 3.0) }).collect();
        let m = fit_slope(&s, 3, 40).unwrap();
        assert!((m + 5.0 / 3.0).abs() < 1e-12, "{m}");
        assert!(fit_slope(&s, 5, 5).is_none());
    }
}
