//! The sensor noise of HIL_SENSOR, pure and seeded. Not optional realism: PX4's `sensors` module
//! declares a sensor stale when its value repeats exactly (`DataValidator`: more than 100 equal
//! values in a row, counted over the axes; the magnetometer's voter 1000, i.e. 1.3 s at 250 Hz),
//! and drops it. A noiseless vehicle at rest repeats every field, so PX4 lost the magnetometer
//! 1.36 s after boot (`vehicle_magnetometer` never published again) and refused to arm with
//! "heading estimate not stable" (yaw never aligned); the barometer went the same way (EKF2 fell
//! back to GPS height). The levels are those of PX4's own simulators.

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Standard deviations of white noise per 250 Hz sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseParams {
    /// Gyro, rad/s (Gazebo-classic iris: 1.8665e-4 rad/s/√Hz × √250 Hz).
    pub gyro: f64,
    /// Accelerometer, m/s² (Gazebo-classic iris: 1.86e-3 m/s²/√Hz × √250 Hz).
    pub accel: f64,
    /// Magnetometer per axis (x, y, z), gauss (PX4's `sensor_mag_sim`: 0.02, 0.02, 0.03).
    pub mag: [f64; 3],
    /// Barometer, Pa (PX4's `sensor_baro_sim`: 1 Pa r.m.s.).
    pub baro_pa: f64,
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self { gyro: 0.00295, accel: 0.0294, mag: [0.02, 0.02, 0.03], baro_pa: 1.0 }
    }
}

impl NoiseParams {
    /// No noise (tests that compare exact values).
    pub const ZERO: Self = Self { gyro: 0.0, accel: 0.0, mag: [0.0; 3], baro_pa: 0.0 };

    /// Every σ finite and ≥ 0.
    pub fn is_valid(&self) -> bool {
        [self.gyro, self.accel, self.baro_pa].iter().chain(&self.mag).all(|v| v.is_finite() && *v >= 0.0)
    }
}

/// One sample's additive errors: body FRD for the vectors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SensorErrors {
    pub gyro: Vector3<f64>,
    pub accel: Vector3<f64>,
    pub mag: Vector3<f64>,
    pub baro_pa: f64,
}

/// A seeded source of `SensorErrors` for one instance.
#[derive(Clone, Debug)]
pub struct SensorNoise {
    rng: ChaCha8Rng,
    params: NoiseParams,
}

impl SensorNoise {
    /// `params` must be valid (`NoiseParams::is_valid`; checked by the caller once).
    pub fn new(params: NoiseParams, seed: u64) -> Self {
        Self { rng: ChaCha8Rng::seed_from_u64(seed), params }
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma > 0.0 {
            Normal::new(0.0, sigma).expect("validated sigma").sample(&mut self.rng)
        } else {
            0.0
        }
    }

    /// The errors of the next sample.
    pub fn sample(&mut self) -> SensorErrors {
        let p = self.params;
        let mut v = |s: [f64; 3]| Vector3::new(self.gauss(s[0]), self.gauss(s[1]), self.gauss(s[2]));
        SensorErrors { gyro: v([p.gyro; 3]), accel: v([p.accel; 3]), mag: v(p.mag), baro_pa: self.gauss(p.baro_pa) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_with_the_configured_spread() {
        let (mut a, mut b) = (SensorNoise::new(NoiseParams::default(), 5), SensorNoise::new(NoiseParams::default(), 5));
        let n = 20_000;
        let (mut mz, mut baro) = (0.0, 0.0);
        for _ in 0..n {
            let e = a.sample();
            assert_eq!(e, b.sample());
            mz += e.mag.z * e.mag.z;
            baro += e.baro_pa * e.baro_pa;
        }
        let (mz, baro) = ((mz / n as f64).sqrt(), (baro / n as f64).sqrt());
        assert!((mz - 0.03).abs() < 0.001 && (baro - 1.0).abs() < 0.03, "{mz} {baro}");
        let mut zero = SensorNoise::new(NoiseParams::ZERO, 5);
        assert_eq!(zero.sample(), SensorErrors::default());
        assert!(!NoiseParams { baro_pa: -1.0, ..Default::default() }.is_valid());
    }
}
