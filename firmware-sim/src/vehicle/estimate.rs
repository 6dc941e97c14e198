//! The autopilot's state estimate as a companion computer sees it: the true state delayed by a
//! fixed latency, with seeded Gaussian noise on position and velocity. Pure.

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
}

impl Default for EstimateConfig {
    fn default() -> Self {
        Self { latency: 0.02, sigma_pos: 0.02, sigma_vel: 0.02 }
    }
}

/// What the autopilot believes.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Estimate {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub acc: Vector3<f64>,
    pub yaw: f64,
    pub landed: bool,
}

/// Delays and perturbs the true state.
#[derive(Clone, Debug)]
pub struct Estimator {
    config: EstimateConfig,
    history: VecDeque<(f64, Estimate)>,
    current: Estimate,
    rng: ChaCha8Rng,
    pos_noise: Normal<f64>,
    vel_noise: Normal<f64>,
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
        }
    }

    /// Records the true state at `now` and updates the estimate to the state `latency` ago.
    pub fn update(&mut self, now: f64, truth: &PlantState) {
        let mut e = Estimate { pos: truth.pos, vel: truth.vel, acc: truth.acc, yaw: truth.yaw, landed: truth.landed };
        if self.config.sigma_pos > 0.0 {
            for i in 0..3 {
                e.pos[i] += self.pos_noise.sample(&mut self.rng);
            }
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
        let mut est = Estimator::new(EstimateConfig { latency: 0.1, sigma_pos: 0.0, sigma_vel: 0.0 }, 1);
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
        let cfg = EstimateConfig { latency: 0.0, sigma_pos: 0.5, sigma_vel: 0.0 };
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
}
