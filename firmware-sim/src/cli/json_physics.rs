//! `stencil-sim json-physics`: serves N ArduPilot SITL instances (`arducopter --model
//! JSON:127.0.0.1 -I i`) on UDP 9002 + 10·i with 6-DoF multicopters in one shared wind. Prints
//! one JSON line with the bound addresses on stdout, then runs; a JSON line of counters at the end.

use crate::json_physics::config::{turbulent_wind, JsonPhysicsConfig};
use crate::json_physics::{serve, ServeOptions};
use crate::multicopter::FrameKind;
use crate::sim::config::WindConfig;
use std::path::PathBuf;

/// Arguments of `stencil-sim json-physics` (options override the config file).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// TOML configuration; defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// SITL instances to serve (instance i on port base + 10·i).
    #[arg(long, short = 'n')]
    pub vehicles: Option<usize>,
    /// Motor layout (the SITL's FRAME_CLASS 1 with FRAME_TYPE 1 = x, 0 = plus).
    #[arg(long, value_enum)]
    pub frame: Option<Frame>,
    /// Bind address.
    #[arg(long)]
    pub bind: Option<String>,
    /// Port of instance 0 (instance i: + 10·i); 0 = ephemeral ports.
    #[arg(long)]
    pub port_base: Option<u16>,
    /// Spawn grid spacing, m.
    #[arg(long)]
    pub spacing: Option<f64>,
    /// Uniform wind NORTH,EAST, m/s.
    #[arg(long, value_parser = super::numbers::<2>, allow_hyphen_values = true, conflicts_with = "turbulence")]
    pub wind: Option<[f64; 2]>,
    /// The synthetic turbulent field (eqs. S1–S5) with this r.m.s. speed, m/s.
    #[arg(long)]
    pub turbulence: Option<f64>,
    /// Largest eddy (box) of the turbulent field, m.
    #[arg(long, default_value_t = 200.0)]
    pub turbulence_box: f64,
    /// Seed of the turbulent field.
    #[arg(long, default_value_t = 2026)]
    pub wind_seed: u64,
    /// Gyro noise σ, rad/s.
    #[arg(long)]
    pub gyro_noise: Option<f64>,
    /// Accelerometer noise σ, m/s².
    #[arg(long)]
    pub accel_noise: Option<f64>,
    /// Seed of the IMU noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Wall seconds of silence before an instance is dropped from the lock-step.
    #[arg(long)]
    pub stall_timeout: Option<f64>,
    /// Ground-truth JSON-lines file.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Ground-truth state samples per simulated second.
    #[arg(long)]
    pub truth_rate: Option<f64>,
    /// Stop after this many simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
}

/// Motor layout on the command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Frame {
    X,
    Plus,
}

/// The configuration: file, then options, validated once.
pub fn config(a: &Args) -> anyhow::Result<JsonPhysicsConfig> {
    let mut c = match &a.config {
        Some(p) => JsonPhysicsConfig::from_file(p)?,
        None => JsonPhysicsConfig::default(),
    };
    if let Some(v) = a.vehicles {
        c.vehicles = v;
    }
    if let Some(f) = a.frame {
        c.multicopter.frame = match f {
            Frame::X => FrameKind::X,
            Frame::Plus => FrameKind::Plus,
        };
    }
    if let Some(v) = &a.bind {
        c.endpoints.bind = v.clone();
    }
    if let Some(v) = a.port_base {
        c.endpoints.port_base = v;
    }
    if let Some(v) = a.spacing {
        c.spacing = v;
    }
    if let Some(w) = &a.wind {
        c.wind = WindConfig::Uniform { velocity: [w[0], w[1]] };
    }
    if let Some(rms) = a.turbulence {
        if !(rms.is_finite() && rms > 0.0 && a.turbulence_box.is_finite() && a.turbulence_box > 0.0) {
            anyhow::bail!("--turbulence {rms} --turbulence-box {}: both must be > 0", a.turbulence_box);
        }
        c.wind = turbulent_wind(rms, a.turbulence_box, a.wind_seed);
    }
    if let Some(v) = a.gyro_noise {
        c.imu.gyro_noise = v;
    }
    if let Some(v) = a.accel_noise {
        c.imu.accel_noise = v;
    }
    if let Some(v) = a.seed {
        c.seed = v;
    }
    if let Some(v) = a.stall_timeout {
        c.stall_timeout_s = v;
    }
    if let Some(p) = &a.truth {
        c.truth.path = Some(p.clone());
    }
    if let Some(r) = a.truth_rate {
        c.truth.rate_hz = r;
    }
    c.validate()?;
    Ok(c)
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let cfg = config(&args)?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            anyhow::bail!("--duration {d}: must be > 0");
        }
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    tracing::info!(vehicles = cfg.vehicles, frame = ?cfg.multicopter.frame, port_base = cfg.endpoints.port_base, "stencil-sim json-physics");
    let stats = rt.block_on(serve(cfg, ServeOptions { duration: args.duration }, super::print_endpoints))?;
    println!("{}", serde_json::json!({ "stats": stats }));
    Ok(())
}
