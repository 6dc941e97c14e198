//! Typed, validated configuration of `stencil-sim run` (configs/sim-*.toml).

use crate::autopilot::AutopilotConfig;
use crate::vehicle::estimate::EstimateConfig;
use crate::vehicle::PlantConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Errors in a configuration file: `stencil-sim run`'s ([`SimConfig`]) and `json-physics`'s
/// (`crate::json_physics::config`), which share its sections.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("reading {0}: {1}")]
    Io(PathBuf, std::io::Error),
    #[error("parsing {0}: {1}")]
    Toml(PathBuf, toml::de::Error),
    /// `what`: which configuration ("configuration", "json-physics configuration").
    #[error("invalid {what}: {message}")]
    Invalid { what: &'static str, message: String },
}

impl ConfigError {
    /// A value out of range in `stencil-sim run`'s configuration.
    pub fn invalid(message: String) -> Self {
        Self::Invalid { what: "configuration", message }
    }
}

/// Reads and parses a TOML configuration file (no validation).
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &std::path::Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io(path.into(), e))?;
    toml::from_str(&text).map_err(|e| ConfigError::Toml(path.into(), e))
}

/// The wind the vehicles fly in. The synthetic turbulent and DNS fields plug in here.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum WindConfig {
    /// Steady uniform wind, m/s (north, east).
    Uniform { velocity: [f64; 2] },
    /// The synthetic turbulent field of eqs. S1–S5 in SI: lengths (ζ, η, offset) in m, C in
    /// m^(4/3) s⁻², so U is in m/s at the vehicles' (north, east) positions. `realisation`
    /// picks the flow (ChaCha8 stream of `params.seed`). For flying, `params.phase =
    /// "accumulated"` keeps U continuous in time (docs/physics.md).
    Synthetic {
        params: crate::wind::SyntheticParams,
        #[serde(default)]
        realisation: u64,
    },
    /// The 2-D DNS flow from a spun-up state (`stencil-sim dns spinup --out FILE`), its 2π box
    /// mapped onto `box_m` metres and its r.m.s. velocity onto `u_rms_m_s`; evolving with the
    /// vehicles unless `frozen`.
    Dns {
        state: PathBuf,
        box_m: f64,
        u_rms_m_s: f64,
        #[serde(default)]
        frozen: bool,
    },
}

impl Default for WindConfig {
    fn default() -> Self {
        WindConfig::Uniform { velocity: [0.0, 0.0] }
    }
}

/// How the onboard link is carried.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Transport {
    /// UDP, as PX4 SITL (`onboard_port + i`).
    #[default]
    Udp,
    /// A TCP server, as ArduPilot SITL's SERIAL0 (`onboard_port + 10·i`, default 5760 + 10·i for
    /// `sim_vehicle.py -I i`): one client at a time, a new connection replaces the old one.
    Tcp,
}

/// UDP endpoints. Vehicle i binds `onboard_bind:onboard_port + i` and sends to
/// `onboard_remote:onboard_remote_port + i`; a port of 0 binds an ephemeral port (base 0 → every
/// vehicle ephemeral) or, for a remote, sends only to whoever spoke last.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EndpointConfig {
    /// UDP (default) or TCP for the onboard link (`onboard_remote*` apply to UDP only).
    pub onboard_transport: Transport,
    pub onboard_bind: String,
    pub onboard_port: u16,
    pub onboard_remote: String,
    pub onboard_remote_port: u16,
    /// A second (GCS) link per vehicle, as PX4 SITL has.
    pub gcs: bool,
    pub gcs_bind: String,
    pub gcs_port: u16,
    pub gcs_remote: String,
    pub gcs_remote_port: u16,
}

impl Default for EndpointConfig {
    fn default() -> Self {
        // PX4 SITL: `mavlink start -u 14580 -o 14540 -m onboard` and `-u 18570 -o 14550` (GCS).
        Self {
            onboard_transport: Transport::Udp,
            onboard_bind: "0.0.0.0".into(),
            onboard_port: 14580,
            onboard_remote: "127.0.0.1".into(),
            onboard_remote_port: 14540,
            gcs: true,
            gcs_bind: "0.0.0.0".into(),
            gcs_port: 18570,
            gcs_remote: "127.0.0.1".into(),
            gcs_remote_port: 14550,
        }
    }
}

/// Ground-truth recording.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TruthConfig {
    /// JSON-lines file; none = no recording.
    pub path: Option<PathBuf>,
    /// State samples per second (events are always written).
    pub rate_hz: f64,
}

/// Everything `stencil-sim run` needs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub vehicles: usize,
    /// Physics rate, Hz (≥ 250 for the real-time claim).
    pub physics_hz: f64,
    pub seed: u64,
    /// Vehicles spawn on a grid this far apart, m.
    pub spacing: f64,
    pub autopilot: AutopilotConfig,
    pub plant: PlantConfig,
    pub estimate: EstimateConfig,
    pub wind: WindConfig,
    pub endpoints: EndpointConfig,
    pub truth: TruthConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            vehicles: 1,
            physics_hz: 250.0,
            seed: 1,
            spacing: 5.0,
            autopilot: AutopilotConfig { readiness_delay: 2.0, ..Default::default() },
            plant: PlantConfig::default(),
            estimate: EstimateConfig::default(),
            wind: WindConfig::default(),
            endpoints: EndpointConfig::default(),
            truth: TruthConfig { path: None, rate_hz: 50.0 },
        }
    }
}

impl SimConfig {
    pub fn from_file(path: &std::path::Path) -> Result<Self, ConfigError> {
        read_toml(path)
    }

    /// Checks ranges once; everything downstream may rely on them.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::invalid(m));
        if self.vehicles == 0 || self.vehicles > 254 {
            return bad(format!("vehicles = {} (1..=254: one MAVLink system id each)", self.vehicles));
        }
        if !(self.physics_hz.is_finite() && self.physics_hz >= 50.0 && self.physics_hz <= 10_000.0) {
            return bad(format!("physics_hz = {} (50..=10000)", self.physics_hz));
        }
        let p = &self.plant;
        for (n, v) in [("gamma", p.gamma), ("gamma_vertical", p.gamma_vertical), ("tau", p.tau)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("plant.{n} = {v}"));
            }
        }
        if p.tau <= 0.0 || p.acc_max_horizontal <= 0.0 || p.acc_max_up <= 0.0 || p.acc_max_down <= 0.0 {
            return bad("plant tau and acceleration limits must be > 0".into());
        }
        let e = &self.estimate;
        if !(e.latency >= 0.0 && e.latency < 1.0 && e.sigma_pos >= 0.0 && e.sigma_vel >= 0.0) {
            return bad(format!("estimate = {e:?}"));
        }
        if !(self.autopilot.readiness_delay >= 0.0 && self.autopilot.readiness_delay.is_finite()) {
            return bad("autopilot.readiness_delay must be ≥ 0".into());
        }
        if !(self.truth.rate_hz > 0.0 && self.truth.rate_hz <= self.physics_hz) {
            return bad(format!("truth.rate_hz = {} (0 < rate ≤ physics_hz)", self.truth.rate_hz));
        }
        let n = self.vehicles as u32;
        let ep = &self.endpoints;
        for (name, base) in [
            ("onboard_port", ep.onboard_port),
            ("onboard_remote_port", ep.onboard_remote_port),
            ("gcs_port", ep.gcs_port),
        ] {
            let stride = if name == "onboard_port" && ep.onboard_transport == Transport::Tcp { 10 } else { 1 };
            if base != 0 && base as u32 + stride * (n - 1) > 65535 {
                return bad(format!("endpoints.{name} = {base} leaves no room for {n} vehicles"));
            }
        }
        if let WindConfig::Synthetic { params, .. } = &self.wind {
            params.validate().map_err(|e| ConfigError::invalid(format!("wind.params: {e}")))?;
        }
        if let WindConfig::Dns { box_m, u_rms_m_s, .. } = &self.wind {
            if !(box_m.is_finite() && *box_m > 0.0 && u_rms_m_s.is_finite() && *u_rms_m_s > 0.0) {
                return bad(format!("wind: box_m = {box_m}, u_rms_m_s = {u_rms_m_s} (both > 0)"));
            }
        }
        if !(self.spacing.is_finite() && self.spacing >= 0.0) {
            return bad("spacing must be ≥ 0".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_configs_parse_and_validate() {
        for name in ["sim-px4.toml", "sim-ardupilot.toml", "sim-bench128.toml"] {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(name);
            let cfg = SimConfig::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
            cfg.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn rejects_bad_values() {
        let mut c = SimConfig { vehicles: 0, ..Default::default() };
        assert!(c.validate().is_err());
        c.vehicles = 3;
        c.physics_hz = f64::NAN;
        assert!(c.validate().is_err());
        c.physics_hz = 250.0;
        c.endpoints.onboard_port = 65534;
        assert!(c.validate().is_err());
        assert!(toml::from_str::<SimConfig>("vehicles = 2\nbogus = 1").is_err());
    }
}
