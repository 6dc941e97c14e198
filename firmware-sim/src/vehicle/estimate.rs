//! The autopilot's state estimate as a companion computer sees it: the true state delayed by a
//! fixed latency, with seeded Gaussian noise on position and velocity. Position noise is white
//! by default, or a first-order Gauss–Markov process (`pos_noise_tau`), as a GNSS receiver's
//! error wanders over seconds rather than jumping every tick. Pure.

use super::PlantState;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Noise and latency of the position estimate.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EstimateConfig {
    /// Delay between the true state and the estimate, s.
    pub latency: f64,
    /// Standard deviation of the horizontal and vertical position noise, m.
    pub sigma_pos: f64,
    /// Standard deviation of the velocity noise, m/s.
    pub sigma_vel: f64,
    /// Correlation time of the position noise, s: 0 draws it afresh every tick (white); T > 0
    /// makes it a Gauss–Markov process e ← e·exp(−dt/T) + σ√(1 − exp(−2dt/T))·N(0, 1),
    /// stationary std `sigma_pos`, autocorrelation exp(−|Δt|/T).
    pub pos_noise_tau: f64,
}

impl Default for EstimateConfig {
    fn default() -> Self {
        Self { latency: 0.02, sigma_pos: 0.02, sigma_vel: 0.02, pos_noise_tau: 0.0 }
    }
}

/// What the autopilot believes: a vehicle state as its estimator delivers it (delayed and
/// perturbed), the same quantities as the truth.
pub type Estimate = PlantState;

/// Delays and perturbs the true state.
#[derive(Clone, Debug)]
pub struct Estimator {
    config: EstimateConfig,
    history: VecDeque<(f64, Estimate)>,
    current: Estimate,
    rng: ChaCha8Rng,
    pos_noise: Normal<f64>,
    vel_noise: Normal<f64>,
    /// The Gauss–Markov position error and the time it was last advanced (`pos_noise_tau` > 0).
    wander: Option<(f64, Vector3<f64>)>,
}

impl Estimator {
    pub fn new(config: EstimateConfig, seed: u64) -> Self {
        let pos_noise = Normal::new(0.0, config.sigma_pos.max(0.0)).expect("finite sigma");
        let vel_noise = Normal::new(0.0, config.sigma_vel.max(0.0)).expect("finite sigma");
        Self {
            config,
            history: VecDeque::new(),
            current: Estimate::default(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            pos_noise,
            vel_noise,
            wander: None,
        }
    }

    /// Records the true state at `now` and updates the estimate to the state `latency` ago.
    pub fn update(&mut self, now: f64, truth: &PlantState) {
        let mut e = *truth;
        if self.config.sigma_pos > 0.0 {
            e.pos += self.position_error(now);
        }
        if self.config.sigma_vel > 0.0 && !truth.landed {
            for i in 0..3 {
                e.vel[i] += self.vel_noise.sample(&mut self.rng);
            }
        }
        self.history.push_back((now, e));
        let cutoff = now - self.config.latency;
        while self.history.len() > 1 && self.history[1].0 <= cutoff + 1e-12 {
            self.history.pop_front();
        }
        self.current = self.history[0].1;
    }

    /// The position error at `now`: a fresh draw (white), or the Gauss–Markov error advanced
    /// from its last time (exact discretisation, so the tick length does not change its law).
    fn position_error(&mut self, now: f64) -> Vector3<f64> {
        let mut draw = || Vector3::from_fn(|_, _| self.pos_noise.sample(&mut self.rng));
        let tau = self.config.pos_noise_tau;
        if tau <= 0.0 {
            return draw();
        }
        let e = match self.wander {
            None => draw(),
            Some((t, e)) => {
                let rho = (-(now - t).max(0.0) / tau).exp();
                e * rho + draw() * (1.0 - rho * rho).sqrt()
            }
        };
        self.wander = Some((now, e));
        e
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &Estimate {
        &self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::{Plant, PlantConfig};
    use nalgebra::Vector2;

    #[test]
    fn estimate_is_the_truth_latency_ago() {
        let mut est =
            Estimator::new(EstimateConfig { latency: 0.1, sigma_pos: 0.0, sigma_vel: 0.0, pos_noise_tau: 0.0 }, 1);
        let mut p = Plant::new(PlantConfig::default(), Vector2::zeros());
        let dt = 0.004;
        for k in 0..100 {
            p.state.pos.x = k as f64;
            est.update(k as f64 * dt, &p.state);
        }
        // Newest sample at least 0.1 s old: t = 99·0.004 − 0.1 → k = 74.
        assert_eq!(est.estimate().pos.x, 74.0);
    }

    #[test]
    fn noise_is_seeded_and_has_the_configured_spread() {
        let cfg = EstimateConfig { latency: 0.0, sigma_pos: 0.5, sigma_vel: 0.0, pos_noise_tau: 0.0 };
        let run = |seed| {
            let mut est = Estimator::new(cfg.clone(), seed);
            let p = Plant::new(PlantConfig::default(), Vector2::zeros());
            (0..4000)
                .map(|k| {
                    est.update(k as f64, &p.state);
                    est.estimate().pos.x
                })
                .collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7));
        assert_ne!(a, run(8));
        let var = a.iter().map(|x| x * x).sum::<f64>() / a.len() as f64;
        assert!((var.sqrt() - 0.5).abs() < 0.03, "{}", var.sqrt());
    }

    #[test]
    fn gauss_markov_noise_keeps_its_spread_and_is_correlated_over_its_time() {
        let (tau, dt) = (0.5, 0.004);
        let cfg = EstimateConfig { latency: 0.0, sigma_pos: 0.3, sigma_vel: 0.0, pos_noise_tau: tau };
        let mut est = Estimator::new(cfg, 3);
        let p = Plant::new(PlantConfig::default(), Vector2::zeros());
        let e: Vec<f64> = (0..250_000)
            .map(|k| {
                est.update(k as f64 * dt, &p.state);
                est.estimate().pos.y
            })
            .collect();
        let var = e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64;
        assert!((var.sqrt() - 0.3).abs() < 0.03, "std {}", var.sqrt());
        let lag = (tau / dt) as usize;
        let cov = e.iter().zip(&e[lag..]).map(|(a, b)| a * b).sum::<f64>() / (e.len() - lag) as f64;
        let rho = cov / var;
        assert!((rho - (-1.0f64).exp()).abs() < 0.08, "autocorrelation at lag τ: {rho}");
        let next = e.iter().zip(&e[1..]).map(|(a, b)| a * b).sum::<f64>() / (e.len() - 1) as f64 / var;
        assert!(next > 0.98, "neighbouring ticks are nearly equal: {next}");
    }
}
