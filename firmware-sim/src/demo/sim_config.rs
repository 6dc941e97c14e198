//! The simulator's side of a demo flight, whichever way it is flown: its configuration from
//! the demo's options, and the spawn grid the ring is flown over.

use std::path::Path;

use super::error::{DemoError, Result};
use super::options::Options;
use crate::autopilot::Flavour;
use crate::sim::config::SimConfig;

/// The simulator configuration of a flight: `--sim-config` or the demo's wind, with the
/// demo's vehicles, autopilot flavour, loopback endpoints and ground-truth file.
pub fn sim_config(a: &Options, truth: &Path) -> Result<SimConfig> {
    let mut cfg = match &a.sim_config {
        Some(p) => SimConfig::from_file(p).map_err(DemoError::lib)?,
        None => SimConfig { wind: super::wind::demo_wind(a.speed, a.radius, a.wind_seed), ..Default::default() },
    };
    cfg.vehicles = a.vehicles;
    cfg.spacing = a.spacing;
    cfg.autopilot.flavour = a.autopilot;
    cfg.autopilot.readiness_delay = cfg.autopilot.readiness_delay.min(2.0);
    // As docs/deploy.md advises: a drone whose daemon died holds where the survivors expect it
    // (PX4's default without RC is Return, straight through the ring).
    if a.autopilot == Flavour::Px4 {
        cfg.autopilot.params.entry("COM_OBL_RC_ACT".into()).or_insert(5.0);
    }
    cfg.endpoints.onboard_bind = "127.0.0.1".into();
    cfg.endpoints.onboard_port = 0;
    cfg.endpoints.onboard_remote_port = 0;
    // The GCS links (`--gcs`) bind ephemeral loopback ports (printed at start) and stream to
    // `--gcs-port` until a ground station speaks, then answer it.
    cfg.endpoints.gcs = a.gcs;
    cfg.endpoints.gcs_bind = "127.0.0.1".into();
    cfg.endpoints.gcs_port = 0;
    cfg.endpoints.gcs_remote = "127.0.0.1".into();
    cfg.endpoints.gcs_remote_port = a.gcs_port;
    cfg.truth.path = Some(truth.to_path_buf());
    cfg.truth.rate_hz = 10.0;
    cfg.validate().map_err(DemoError::lib)?;
    Ok(cfg)
}

/// The centre of the spawn grid (north, east), where the ring is flown.
pub fn grid_centre(n: usize, spacing: f64) -> [f64; 2] {
    let far = (0..n)
        .map(|i| crate::sim::world::spawn(i, n, spacing))
        .fold([0.0f64; 2], |m, p| [m[0].max(p.x), m[1].max(p.y)]);
    [far[0] / 2.0, far[1] / 2.0]
}
