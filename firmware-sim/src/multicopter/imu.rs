//! The inertial sensor: true body rates and specific force plus seeded white Gaussian noise.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Noise of the IMU (standard deviations per sample).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuParams {
    /// Gyro noise, rad/s.
    pub gyro_noise: f64,
    /// Accelerometer noise, m/s².
    pub accel_noise: f64,
}

/// One IMU sample in body axes (FRD).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuSample {
    /// Angular rate, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force (what an accelerometer measures: −g when at rest and level), m/s².
    pub accel: Vector3<f64>,
}

/// A seeded noisy IMU.
#[derive(Clone, Debug)]
pub struct Imu {
    rng: ChaCha8Rng,
    gyro: Normal<f64>,
    accel: Normal<f64>,
}

impl Imu {
    /// Noise σ must be finite and ≥ 0 (validated with the configuration).
    pub fn new(params: &ImuParams, seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            gyro: Normal::new(0.0, params.gyro_noise.max(0.0)).expect("validated sigma"),
            accel: Normal::new(0.0, params.accel_noise.max(0.0)).expect("validated sigma"),
        }
    }

    /// A sample of the true rate and specific force.
    pub fn sample(&mut self, gyro: &Vector3<f64>, accel: &Vector3<f64>) -> ImuSample {
        let mut noise =
            |d: &Normal<f64>| Vector3::new(d.sample(&mut self.rng), d.sample(&mut self.rng), d.sample(&mut self.rng));
        let (g, a) = (self.gyro, self.accel);
        ImuSample { gyro: gyro + noise(&g), accel: accel + noise(&a) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_noise_the_imu_is_the_truth() {
        let mut imu = Imu::new(&ImuParams::default(), 7);
        let s = imu.sample(&Vector3::new(0.1, 0.2, 0.3), &Vector3::new(0.0, 0.0, -9.8));
        assert_eq!(s.gyro, Vector3::new(0.1, 0.2, 0.3));
        assert_eq!(s.accel, Vector3::new(0.0, 0.0, -9.8));
    }

    #[test]
    fn noise_has_the_configured_spread_and_is_seeded() {
        let p = ImuParams { gyro_noise: 0.01, accel_noise: 0.5 };
        let (mut a, mut b) = (Imu::new(&p, 3), Imu::new(&p, 3));
        let n = 20_000;
        let mut sq = 0.0;
        for _ in 0..n {
            let s = a.sample(&Vector3::zeros(), &Vector3::zeros());
            assert_eq!(s, b.sample(&Vector3::zeros(), &Vector3::zeros()));
            sq += s.accel.norm_squared();
        }
        let sigma = (sq / (3.0 * n as f64)).sqrt();
        assert!((sigma - 0.5).abs() < 0.01, "{sigma}");
    }
}
