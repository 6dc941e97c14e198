//! `stencil-sim regime`: the regime map (docs/results.md, "Where Stencil beats position hold").
//! Parses the sweep's flags into a [`Config`] and runs its jobs ([`crate::regime::sweep`]),
//! sharded like the experiments (`--shard I/N`, `stencil-sim merge`).

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use super::experiment::go;
use super::{number, ArgError};
use crate::experiments::batch::Shard;
use crate::regime::sweep::Sweep;
use crate::regime::{self, Axis, Config};

/// Arguments of `stencil-sim regime`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The small map (3 × 3 points, 2 realisations, 20 s phases; a few minutes).
    #[arg(long)]
    pub quick: bool,
    /// Wind realisations per point.
    #[arg(long)]
    pub realisations: Option<usize>,
    /// Seconds flown in each mode.
    #[arg(long)]
    pub duration: Option<f64>,
    /// The map's axes and values, e.g. `--x length=0.5,1,2,5 --y wind=0.5,2,5`.
    #[arg(long, value_parser = parse_axis)]
    pub x: Option<(Axis, Vec<f64>)>,
    #[arg(long, value_parser = parse_axis)]
    pub y: Option<(Axis, Vec<f64>)>,
    /// Lines through the base point (repeatable), e.g. `--line tau=0.05,0.5`; `--no-lines` for none.
    #[arg(long, value_parser = parse_axis)]
    pub line: Vec<(Axis, Vec<f64>)>,
    #[arg(long)]
    pub no_lines: bool,
    /// Correlation time of the position noise, s (0: white).
    #[arg(long)]
    pub noise_tau: Option<f64>,
    /// Seed of the first realisation's wind (realisation r: seed + r).
    #[arg(long)]
    pub seed: Option<u64>,
    #[arg(long, value_enum)]
    pub autopilot: Option<crate::autopilot::Flavour>,
    /// An autopilot parameter for every vehicle, NAME=VALUE (repeatable), e.g.
    /// `--param GUID_OPTIONS=32` (ArduPilot: acceleration targets as pure feed-forward).
    #[arg(long, value_parser = super::name_value)]
    pub param: Vec<(String, f64)>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory (default: results/regime).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only shard I of N and write `shard-I-of-N.cbor` (merge with `stencil-sim merge`).
    #[arg(long)]
    pub shard: Option<Shard>,
}

/// `AXIS=v1,v2,…`.
fn parse_axis(s: &str) -> Result<(Axis, Vec<f64>), ArgError> {
    let (name, values) = s.split_once('=').ok_or_else(|| ArgError::Shape(s.to_string(), "AXIS=v1,v2,…"))?;
    let axis = Axis::ALL.into_iter().find(|a| a.name().eq_ignore_ascii_case(name.trim())).ok_or_else(|| {
        let names: Vec<&str> = Axis::ALL.iter().map(|a| a.name()).collect();
        ArgError::UnknownAxis(name.to_string(), names.join(", "))
    })?;
    let values = values.split(',').map(number).collect::<Result<Vec<_>, _>>()?;
    if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
        return Err(ArgError::NotFinite(s.to_string()));
    }
    Ok((axis, values))
}

/// The sweep the arguments ask for.
pub fn config(a: &Args) -> Result<Config> {
    let mut c = if a.quick { Config::quick() } else { Config::full() };
    if let Some(r) = a.realisations {
        c.realisations = r;
    }
    if let Some(d) = a.duration {
        (c.floppy_s, c.rigid_s) = (d, d);
    }
    if let Some(x) = &a.x {
        c.map[0] = x.clone();
    }
    if let Some(y) = &a.y {
        c.map[1] = y.clone();
    }
    if a.no_lines {
        c.lines.clear();
    }
    if !a.line.is_empty() {
        c.lines = a.line.clone();
    }
    if let Some(t) = a.noise_tau {
        c.noise_tau_s = t;
    }
    if let Some(s) = a.seed {
        c.seed = s;
    }
    if let Some(f) = a.autopilot {
        c.autopilot = f;
    }
    c.autopilot_params.extend(a.param.iter().cloned());
    if c.map[0].0 == c.map[1].0 {
        bail!("the map's two axes must differ");
    }
    c.validate()?;
    Ok(c)
}

pub fn main(a: Args) -> Result<()> {
    let c = config(&a)?;
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results/regime"));
    let points = c.points().len();
    tracing::info!(points, realisations = c.realisations, jobs = c.jobs(), threads, "regime map");
    let sweep = Sweep(c.clone());
    let config = serde_json::to_value(&c).context("the sweep's configuration")?;
    pool.install(|| go("regime", &out, c.jobs() as u64, threads, a.shard, config, &sweep, regime::plot::write))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_and_params_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_axis("length=0.5,2").unwrap(), (Axis::Length, vec![0.5, 2.0]));
        assert_eq!(parse_axis("Wind=1").unwrap(), (Axis::Wind, vec![1.0]));
        for bad in ["length", "speed=1", "tau=", "tau=1,x", "tau=inf"] {
            assert!(parse_axis(bad).is_err(), "{bad}");
        }
        assert_eq!(crate::cli::name_value("GUID_OPTIONS=32").unwrap(), ("GUID_OPTIONS".into(), 32.0));
        for bad in ["GUID_OPTIONS", "=3", "X=nan"] {
            assert!(crate::cli::name_value(bad).is_err(), "{bad}");
        }
    }
}
