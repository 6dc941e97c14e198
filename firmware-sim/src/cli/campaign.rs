//! `stencil-sim campaign`: the flags into a [`Config`] and [`RunOptions`], then
//! [`crate::campaign::run::run`]; prints the tables (also in the output's summary.md).

use std::path::PathBuf;

use anyhow::Context as _;

use crate::campaign::backend::Firmware;
use crate::campaign::plan::{Backend, Config, Point};
use crate::campaign::run::{run, RunOptions};
use crate::experiments::batch::Shard;

/// Arguments of `stencil-sim campaign`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Vehicles per flight.
    #[arg(long, default_value_t = Config::default().vehicles)]
    pub vehicles: usize,
    /// Ring radius R_s, m.
    #[arg(long, default_value_t = Config::default().radius_m)]
    pub radius: f64,
    /// A point L/R_s,U_rms (repeatable), e.g. `--point 5,1 --point 20,1 --point 5,2`.
    #[arg(long, value_parser = parse_point)]
    pub point: Vec<Point>,
    /// Backends (repeatable): arducopter, px4, emulated-px4, emulated-ardupilot.
    #[arg(long, default_value = "arducopter")]
    pub backend: Vec<String>,
    /// ArduPilot's GUID_OPTIONS, a campaign axis for every ArduPilot backend, e.g. `0,32`.
    #[arg(long, value_delimiter = ',', default_value = "32")]
    pub guid_options: Vec<u32>,
    /// Wind realisations per point (realisation r: wind seed seed + r).
    #[arg(long, default_value_t = Config::default().realisations)]
    pub realisations: usize,
    #[arg(long, default_value_t = Config::default().seed)]
    pub seed: u64,
    /// Seconds flown in each mode.
    #[arg(long, default_value_t = Config::default().floppy_s)]
    pub duration: f64,
    /// h_X of Model A and Model B, s⁻².
    #[arg(long, allow_hyphen_values = true, default_value_t = Config::default().h_floppy)]
    pub h_floppy: f64,
    #[arg(long, allow_hyphen_values = true, default_value_t = Config::default().h_rigid)]
    pub h_rigid: f64,
    /// Non-affine velocity damping of both models, s⁻¹.
    #[arg(long, default_value_t = Config::default().damping_per_s)]
    pub damping: f64,
    /// Model A's affine damping, s⁻¹.
    #[arg(long, default_value_t = Config::default().affine_damping_per_s)]
    pub affine: f64,
    /// Real ArduCopter SITL binary (build/sitl/bin/arducopter, built outside the repository).
    #[arg(long)]
    pub arducopter: Option<PathBuf>,
    /// Its Tools/autotest/default_params/copter.parm (default: from the binary's tree).
    #[arg(long)]
    pub arducopter_defaults: Option<PathBuf>,
    /// Real PX4 SITL binary (build/px4_sitl_default/bin/px4).
    #[arg(long)]
    pub px4: Option<PathBuf>,
    /// Output folder (default results/campaign): one folder per job, summary.json, summary.md.
    #[arg(long, default_value = "results/campaign")]
    pub out: PathBuf,
    /// Fly only shard I of N (jobs j with j mod N = I).
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Fly at most this many jobs (each a Stencil and a hold flight), then summarise.
    #[arg(long)]
    pub max_jobs: Option<usize>,
    /// Fly nothing: summarise these output folders (shards) together into --out; the campaign
    /// is the first folder's.
    #[arg(long, num_args = 1..)]
    pub merge: Vec<PathBuf>,
}

/// `L/R_s,U_rms`.
fn parse_point(s: &str) -> Result<Point, String> {
    let (l, u) = s.split_once(',').ok_or_else(|| format!("{s:?}: expected L/R_s,U_rms, e.g. 5,1"))?;
    let num = |v: &str| v.trim().parse::<f64>().map_err(|e| format!("{v:?}: {e}"));
    Ok(Point { l_over_r: num(l)?, wind_rms_m_s: num(u)? })
}

/// The campaign the flags ask for (every ArduPilot backend once per GUID_OPTIONS value).
pub fn config(a: &Args) -> anyhow::Result<Config> {
    let mut backends = Vec::new();
    for name in &a.backend {
        let ardupilot = matches!(name.as_str(), "arducopter" | "emulated-ardupilot");
        let options: &[u32] = if ardupilot { &a.guid_options } else { &[0] };
        for &g in options {
            let b = Backend::parse(name, g)?;
            if !backends.contains(&b) {
                backends.push(b);
            }
        }
    }
    let c = Config {
        vehicles: a.vehicles,
        radius_m: a.radius,
        points: if a.point.is_empty() { Config::default().points } else { a.point.clone() },
        backends,
        realisations: a.realisations,
        seed: a.seed,
        floppy_s: a.duration,
        rigid_s: a.duration,
        h_floppy: a.h_floppy,
        h_rigid: a.h_rigid,
        damping_per_s: a.damping,
        affine_damping_per_s: a.affine,
        ..Config::default()
    };
    c.validate()?;
    Ok(c)
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let c = match a.merge.first() {
        Some(first) => {
            let path = first.join("campaign.json");
            let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
            serde_json::from_str(&text).with_context(|| format!("{}: not a campaign", path.display()))?
        }
        None => config(&a)?,
    };
    let o = RunOptions {
        out: a.out.clone(),
        shard: a.shard,
        max_jobs: a.max_jobs,
        firmware: Firmware { arducopter: a.arducopter, arducopter_defaults: a.arducopter_defaults, px4: a.px4 },
        merge: a.merge,
    };
    tracing::info!(jobs = c.jobs(), backends = c.backends.len(), points = c.points.len(), "campaign");
    let s = run(&c, &o)?;
    println!("{}", crate::campaign::summary::table(&s));
    println!("{} of {} jobs judged; {}", c.jobs() - s.missing.len(), c.jobs(), o.out.join("summary.json").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        a: Args,
    }

    #[test]
    fn guid_options_are_an_axis_of_the_ardupilot_backends_only() {
        let cli = Cli::parse_from([
            "x",
            "--backend",
            "arducopter",
            "--backend",
            "emulated-px4",
            "--guid-options",
            "0,32",
            "--point",
            "5,1",
            "--point",
            "20,2",
            "--vehicles",
            "5",
        ]);
        let c = config(&cli.a).unwrap();
        assert_eq!(c.backends.len(), 3);
        assert_eq!(c.points[1], Point { l_over_r: 20.0, wind_rms_m_s: 2.0 });
        assert_eq!(c.jobs(), 2 * 3 * c.realisations);
        assert!(parse_point("5").is_err() && parse_point("5,x").is_err());
        let bad = Cli::parse_from(["x", "--backend", "betaflight"]);
        assert!(config(&bad.a).is_err());
    }
}
