//! Typed, validated configuration of `stencil-sim json-physics` (TOML; every field has a default).

use crate::multicopter::{ImuParams, MulticopterParams};
pub use crate::sim::config::ConfigError;
use crate::sim::config::{TruthConfig, WindConfig};
use serde::{Deserialize, Serialize};

/// A value out of range in the json-physics configuration.
fn invalid(message: String) -> ConfigError {
    ConfigError::Invalid { what: "json-physics configuration", message }
}

/// Where the instances' sockets are: instance i on `bind:port_base + port_stride·i` (ArduPilot:
/// 9002 + 10·instance); `port_base` 0 = an ephemeral port each (tests).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct JsonEndpoints {
    pub bind: String,
    pub port_base: u16,
    pub port_stride: u16,
}

impl Default for JsonEndpoints {
    fn default() -> Self {
        Self { bind: "127.0.0.1".into(), port_base: 9002, port_stride: 10 }
    }
}

/// Everything `json-physics` needs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct JsonPhysicsConfig {
    /// SITL instances served (instance i flies vehicle i, system id i + 1 by convention).
    pub vehicles: usize,
    /// Spawn grid spacing, m (`sim::world::spawn`).
    pub spacing: f64,
    /// Seeds the IMU noise (per vehicle: seed·1000 + i).
    pub seed: u64,
    /// Largest physics sub-step, s: a longer frame is integrated in equal sub-steps.
    pub max_step: f64,
    /// Step when SITL's frame rate is 0, s.
    pub default_step: f64,
    /// Wall seconds without a packet after which a started instance is dropped from the lock-step.
    pub stall_timeout_s: f64,
    pub multicopter: MulticopterParams,
    pub imu: ImuParams,
    pub wind: WindConfig,
    pub endpoints: JsonEndpoints,
    pub truth: TruthConfig,
}

impl Default for JsonPhysicsConfig {
    fn default() -> Self {
        Self {
            vehicles: 1,
            spacing: 5.0,
            seed: 1,
            max_step: 0.0025,
            default_step: 1.0 / 1200.0,
            stall_timeout_s: 5.0,
            multicopter: MulticopterParams::default(),
            imu: ImuParams::default(),
            wind: WindConfig::default(),
            endpoints: JsonEndpoints::default(),
            truth: TruthConfig { path: None, rate_hz: 50.0 },
        }
    }
}

impl JsonPhysicsConfig {
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        crate::sim::config::read_toml(path)
    }

    /// Checks every range once; everything downstream relies on them.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(invalid(m));
        if self.vehicles == 0 || self.vehicles > 254 {
            return bad(format!("vehicles = {} (1..=254)", self.vehicles));
        }
        if !(self.spacing.is_finite() && self.spacing >= 0.0) {
            return bad(format!("spacing = {} (finite, ≥ 0)", self.spacing));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0 && self.max_step <= 0.01) {
            return bad(format!("max_step = {} (0 < step ≤ 0.01 s)", self.max_step));
        }
        if !(self.default_step.is_finite() && self.default_step > 0.0 && self.default_step <= 0.1) {
            return bad(format!("default_step = {} (0 < step ≤ 0.1 s)", self.default_step));
        }
        if !(self.stall_timeout_s.is_finite() && self.stall_timeout_s > 0.0) {
            return bad(format!("stall_timeout_s = {} (> 0)", self.stall_timeout_s));
        }
        self.multicopter.validate().map_err(|e| invalid(e.to_string()))?;
        for (n, v) in [("gyro_noise", self.imu.gyro_noise), ("accel_noise", self.imu.accel_noise)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("imu.{n} = {v} (finite, ≥ 0)"));
            }
        }
        let ep = &self.endpoints;
        let last = ep.port_base as u64 + ep.port_stride as u64 * (self.vehicles as u64 - 1);
        if ep.port_base != 0 && (last > 65535 || (ep.port_stride == 0 && self.vehicles > 1)) {
            return bad(format!(
                "endpoints: port_base {} + {}·i leaves no room for {} instances",
                ep.port_base, ep.port_stride, self.vehicles
            ));
        }
        if !(self.truth.rate_hz > 0.0 && self.truth.rate_hz.is_finite()) {
            return bad(format!("truth.rate_hz = {} (> 0)", self.truth.rate_hz));
        }
        match &self.wind {
            WindConfig::Synthetic { params, .. } => {
                params.validate().map_err(|e| invalid(format!("wind.params: {e}")))?
            }
            WindConfig::Dns { box_m, u_rms_m_s, .. } if !(*box_m > 0.0 && *u_rms_m_s > 0.0) => {
                return bad(format!("wind: box_m = {box_m}, u_rms_m_s = {u_rms_m_s} (both > 0)"));
            }
            _ => {}
        }
        Ok(())
    }
}

/// The synthetic turbulent field of eqs. S1–S5 in SI scaled to `rms` m/s r.m.s.: box ζ = `box_m`,
/// 200 modes, C = 0.5 m^(4/3) s⁻², the accumulated phase (continuous in time), the field's special
/// origin moved to the box centre away from the vehicles (as `stencil-sim demo` builds its wind).
pub fn turbulent_wind(rms: f64, box_m: f64, seed: u64) -> WindConfig {
    use crate::wind::synthetic::{delta_k, PhaseMode};
    use crate::wind::SyntheticParams;
    let base = SyntheticParams {
        v0: 1.0,
        c: 0.5,
        n_modes: 200,
        zeta: box_m,
        phase: PhaseMode::Accumulated,
        seed,
        offset: [box_m / 2.0, box_m / 2.0],
        ..SyntheticParams::default()
    };
    let k = base.wavenumbers();
    let variance: f64 = k.iter().zip(delta_k(&k)).map(|(k, dk)| base.c * k.powf(-5.0 / 3.0) * dk).sum();
    WindConfig::Synthetic { params: SyntheticParams { v0: rms / variance.sqrt(), ..base }, realisation: 0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_name_their_field() {
        JsonPhysicsConfig::default().validate().unwrap();
        let c = JsonPhysicsConfig { vehicles: 0, ..Default::default() };
        assert!(c.validate().unwrap_err().to_string().contains("vehicles"));
        let mut c = JsonPhysicsConfig { vehicles: 7000, ..Default::default() };
        c.endpoints.port_base = 9002;
        assert!(c.validate().is_err());
        let mut c = JsonPhysicsConfig::default();
        c.multicopter.mass = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("mass"));
        c = JsonPhysicsConfig::default();
        c.imu.gyro_noise = -1.0;
        assert!(c.validate().unwrap_err().to_string().contains("gyro_noise"));
    }

    #[test]
    fn a_toml_file_overrides_only_what_it_names() {
        let c: JsonPhysicsConfig = toml::from_str(
            "vehicles = 4\n[multicopter]\nframe = \"plus\"\n[imu]\ngyro_noise = 0.01\n[wind]\nkind = \"uniform\"\nvelocity = [1.0, 2.0]\n",
        )
        .unwrap();
        c.validate().unwrap();
        assert_eq!(c.vehicles, 4);
        assert_eq!(c.multicopter.frame, crate::multicopter::FrameKind::Plus);
        assert_eq!(c.multicopter.mass, 3.0);
        assert_eq!(c.endpoints.port_base, 9002);
        assert!(toml::from_str::<JsonPhysicsConfig>("vehicle = 4\n").is_err());
    }

    #[test]
    fn the_turbulent_wind_has_the_asked_rms() {
        let WindConfig::Synthetic { params, realisation } = turbulent_wind(1.5, 200.0, 3) else { panic!() };
        let field = crate::wind::Synthetic::new(&params, realisation).unwrap();
        let pts: Vec<_> = (0..400)
            .map(|k| stencil::formation::Point::<2>::new((k % 20) as f64 * 9.0, (k / 20) as f64 * 9.0))
            .collect();
        let mut out = vec![stencil::formation::Point::<2>::zeros(); pts.len()];
        use crate::wind::WindField;
        field.velocity(&pts, &mut out);
        let rms = (out.iter().map(|u| u.norm_squared()).sum::<f64>() / out.len() as f64).sqrt();
        assert!(rms > 0.75 && rms < 3.0, "{rms}");
    }
}
