//! `stencil-sim run`: simulated PX4/ArduPilot multicopters in one wind field, each behind its own
//! MAVLink endpoint. Prints one JSON line with the bound endpoints on stdout, then runs.

use crate::autopilot::Flavour;
use crate::sim::config::{SimConfig, WindConfig};
use crate::sim::runner::{self, RunOptions};
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `stencil-sim run` (boxed: the subcommand enum stays small).
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: Box<RunArgs>,
}

/// The options of `stencil-sim run`. Options override the config file.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// TOML configuration (configs/sim-*.toml); defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Number of vehicles (system ids 1..=N).
    #[arg(long, short = 'n')]
    pub vehicles: Option<usize>,
    /// Autopilot flavour.
    #[arg(long, value_enum)]
    pub autopilot: Option<Flavour>,
    /// Physics rate, Hz.
    #[arg(long)]
    pub physics_hz: Option<f64>,
    /// Seconds until the position estimate is usable (arming refused before).
    #[arg(long)]
    pub readiness_delay: Option<f64>,
    /// Home as LAT,LON,ALT (degrees, degrees, m AMSL).
    #[arg(long, value_parser = super::numbers::<3>, allow_hyphen_values = true)]
    pub home: Option<[f64; 3]>,
    /// Uniform wind NORTH,EAST in m/s.
    #[arg(long, value_parser = super::numbers::<2>, allow_hyphen_values = true)]
    pub wind: Option<[f64; 2]>,
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub endpoints: Box<EndpointArgs>,
    /// Ground-truth JSON-lines file.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Ground-truth state samples per second.
    #[arg(long)]
    pub truth_rate: Option<f64>,
    /// Parameter override NAME=VALUE (repeatable).
    #[arg(long = "param", value_parser = super::name_value)]
    pub params: Vec<(String, f64)>,
    /// Onboard stream rate override MESSAGE=HZ (repeatable), e.g. LOCAL_POSITION_NED=50.
    #[arg(long = "rate", value_parser = super::name_value)]
    pub rates: Vec<(String, f64)>,
    /// Stop after this many simulated seconds.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Simulated seconds per wall second, the emulated autopilots' clock rate (their
    /// time_boot_ms, streams and physics; 0 = as fast as possible).
    #[arg(long, visible_alias = "clock-rate", default_value_t = 1.0)]
    pub speed: f64,
    /// Stop the whole world at simulated time AT s for WALL wall seconds (a stalled
    /// lock-step: no physics, streams or answers), then run on: AT,WALL.
    #[arg(long, value_name = "AT,WALL", value_delimiter = ',')]
    pub pause: Option<Vec<f64>>,
    /// Print a performance report (JSON) at the end; needs --duration.
    #[arg(long)]
    pub bench: bool,
    /// Keep this file rewritten with the wind's true vorticity around the vehicles, for
    /// `stencil view --wind FILE` (docs/view.md).
    #[arg(long, value_name = "FILE")]
    pub view: Option<PathBuf>,
}

/// Endpoint options of `stencil-sim run`.
#[derive(Debug, clap::Args)]
pub struct EndpointArgs {
    /// Onboard link bind address.
    #[arg(long)]
    pub bind: Option<String>,
    /// Onboard listen port of vehicle 0 (vehicle i: +i); 0 = ephemeral.
    #[arg(long)]
    pub listen_port: Option<u16>,
    /// Onboard remote host.
    #[arg(long)]
    pub remote: Option<String>,
    /// Onboard remote port of vehicle 0 (vehicle i: +i); 0 = reply to senders only.
    #[arg(long)]
    pub remote_port: Option<u16>,
    /// No GCS link.
    #[arg(long)]
    pub no_gcs: bool,
    /// GCS link bind port base (0 = ephemeral).
    #[arg(long)]
    pub gcs_port: Option<u16>,
    /// GCS remote as HOST:PORT.
    #[arg(long)]
    pub gcs_remote: Option<String>,
}

/// The configuration: file, then command-line overrides, validated once.
pub fn config(args: &RunArgs) -> anyhow::Result<SimConfig> {
    let mut c = match &args.config {
        Some(p) => SimConfig::from_file(p)?,
        None => SimConfig::default(),
    };
    if let Some(v) = args.vehicles {
        c.vehicles = v;
    }
    if let Some(f) = args.autopilot {
        c.autopilot.flavour = f;
    }
    if let Some(v) = args.physics_hz {
        c.physics_hz = v;
    }
    if let Some(v) = args.readiness_delay {
        c.autopilot.readiness_delay = v;
    }
    if let Some(h) = &args.home {
        c.autopilot.home = crate::autopilot::telemetry::Home { lat: h[0], lon: h[1], alt: h[2] };
    }
    if let Some(w) = &args.wind {
        c.wind = WindConfig::Uniform { velocity: [w[0], w[1]] };
    }
    if let Some(v) = args.seed {
        c.seed = v;
    }
    let ep = &mut c.endpoints;
    let a = &args.endpoints;
    if let Some(v) = &a.bind {
        ep.onboard_bind = v.clone();
    }
    if let Some(v) = a.listen_port {
        ep.onboard_port = v;
    }
    if let Some(v) = &a.remote {
        ep.onboard_remote = v.clone();
    }
    if let Some(v) = a.remote_port {
        ep.onboard_remote_port = v;
    }
    if a.no_gcs {
        ep.gcs = false;
    }
    if let Some(v) = a.gcs_port {
        ep.gcs_port = v;
    }
    if let Some(v) = &a.gcs_remote {
        let (h, p) = v.rsplit_once(':').context("--gcs-remote HOST:PORT")?;
        ep.gcs_remote = h.to_string();
        ep.gcs_remote_port = p.parse().context("--gcs-remote port")?;
    }
    if let Some(p) = &args.truth {
        c.truth.path = Some(p.clone());
    }
    if let Some(r) = args.truth_rate {
        c.truth.rate_hz = r;
    }
    for (k, v) in &args.params {
        c.autopilot.params.insert(k.clone(), *v);
    }
    for (k, v) in &args.rates {
        c.autopilot.rates.insert(k.clone(), *v);
    }
    c.validate()?;
    Ok(c)
}

/// CPU time (user + system) of this process, s, and peak resident memory, bytes (Linux /proc).
fn cpu_and_rss() -> (Option<f64>, Option<u64>) {
    (crate::procstat::cpu_seconds("self"), crate::procstat::memory_bytes("self", "VmHWM"))
}

pub fn main(args: Args) -> anyhow::Result<()> {
    let args = *args.run;
    let cfg = config(&args)?;
    if args.bench && args.duration.is_none() {
        anyhow::bail!("--bench needs --duration");
    }
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        anyhow::bail!("--speed must be ≥ 0 (0: as fast as possible), got {}", args.speed);
    }
    let pause = match args.pause.as_deref() {
        Some(&[at, wall_s]) if at >= 0.0 && (0.0..=3600.0).contains(&wall_s) => Some(runner::Pause { at, wall_s }),
        Some(p) => anyhow::bail!("--pause AT,WALL: AT ≥ 0 s of simulated time, WALL 0 … 3600 wall s, got {p:?}"),
        None => None,
    };
    let opts = RunOptions { duration: args.duration, speed: args.speed, wind_file: args.view.clone(), pause };
    let (vehicles, hz) = (cfg.vehicles, cfg.physics_hz);
    tracing::info!(vehicles, physics_hz = hz, flavour = ?cfg.autopilot.flavour, "stencil-sim run");
    let (cpu0, _) = cpu_and_rss();
    let stats = rt.block_on(runner::run(cfg, opts, |eps| {
        let line = serde_json::json!({ "endpoints": eps });
        println!("{line}");
        use std::io::Write;
        let _ = std::io::stdout().flush();
    }))?;
    if args.bench {
        let (cpu1, rss) = cpu_and_rss();
        let cpu = cpu1.zip(cpu0).map(|(a, b)| a - b);
        let report = serde_json::json!({
            "bench": {
                "vehicles": vehicles,
                "physics_hz": hz,
                "stats": stats,
                "realtime_factor": stats.sim_time / stats.wall_time,
                "local_position_ned_hz_per_vehicle": stats.local_position_ned_out as f64 / stats.sim_time / vehicles as f64,
                "cpu_seconds": cpu,
                "cpu_fraction_of_one_core": cpu.map(|c| c / stats.wall_time),
                "peak_rss_bytes": rss,
            }
        });
        println!("{report}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    /// `--wind 1,2` used to take the next flag as its second value and refuse the line.
    #[test]
    fn wind_and_home_are_one_comma_separated_value_each_negative_ones_too() {
        let c = Cli::try_parse_from(["run", "--wind", "-1,2", "--home", "47.4,8.5,488", "--duration", "0.5"]).unwrap();
        assert_eq!((c.run.wind, c.run.home, c.run.duration), (Some([-1.0, 2.0]), Some([47.4, 8.5, 488.0]), Some(0.5)));
        for bad in ["1", "1,2,3", "1,x", "1,nan"] {
            assert!(Cli::try_parse_from(["run", "--wind", bad]).is_err(), "{bad}");
        }
    }
}
