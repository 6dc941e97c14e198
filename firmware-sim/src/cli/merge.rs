//! `stencil-sim merge DIR|FILE…`: combines the shard files of one sweep (`experiment … --shard
//! I/N`) into the summary.json and figures the unsharded run writes.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::experiment::{shard_file_name, write_summary, Cost, StructureSetup};
use crate::experiments::batch::{assemble, Batch, ShardFile};
use crate::experiments::{self, ExperimentError};

/// Arguments of `stencil-sim merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Shard files, or directories holding `shard-I-of-N.cbor` files.
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output directory of the merged summary and figures (default: results/<experiment>).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The shard files named by `inputs` (directories are searched one level deep), sorted.
fn shard_paths(inputs: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for p in inputs {
        if p.is_dir() {
            for e in std::fs::read_dir(p).with_context(|| format!("reading {}", p.display()))? {
                let path = e?.path();
                let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default();
                if name.starts_with("shard-") && name.ends_with(".cbor") {
                    paths.push(path);
                }
            }
        } else {
            paths.push(p.clone());
        }
    }
    paths.sort();
    anyhow::ensure!(!paths.is_empty(), "no shard files (shard-I-of-N.cbor) in {inputs:?}");
    Ok(paths)
}

fn read(path: &Path) -> anyhow::Result<ShardFile<ciborium::Value>> {
    let f = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    ciborium::from_reader(std::io::BufReader::new(f))
        .map_err(|e| anyhow::anyhow!("{}: not a shard file ({e})", path.display()))
}

/// The shards' outcomes typed as `O`, in job order, with the summed cost.
fn typed<O: DeserializeOwned>(files: Vec<(String, ShardFile<ciborium::Value>)>) -> anyhow::Result<(Vec<O>, Cost)> {
    let mut cost = Cost { threads: 0, wall_seconds: 0.0, mode_evals: 0, shards: Some(files.len()) };
    let mut typed = Vec::with_capacity(files.len());
    for (name, f) in files {
        let ShardFile { format, experiment, config, shard, jobs, wall_seconds, mode_evals, outcomes } = f;
        cost.wall_seconds += wall_seconds;
        cost.mode_evals += mode_evals;
        let outcomes = outcomes
            .into_iter()
            .map(|(j, v)| v.deserialized::<O>().map(|o| (j, o)).map_err(|e| anyhow::anyhow!("{name}: job {j}: {e}")))
            .collect::<anyhow::Result<Vec<_>>>()?;
        typed.push((name, ShardFile { format, experiment, config, shard, jobs, wall_seconds, mode_evals, outcomes }));
    }
    Ok((assemble(typed)?, cost))
}

/// Summarises and writes one experiment's merge.
fn finish<B: Batch>(
    name: &str,
    out: &Path,
    files: Vec<(String, ShardFile<ciborium::Value>)>,
    summarise: impl FnOnce(Vec<B::Outcome>) -> Result<B::Summary, ExperimentError>,
    plot: impl FnOnce(&B::Summary, &Path) -> Result<Vec<PathBuf>, ExperimentError>,
) -> anyhow::Result<()>
where
    B::Summary: Serialize,
{
    let (outcomes, cost) = typed::<B::Outcome>(files)?;
    let summary = summarise(outcomes)?;
    write_summary(name, out, cost, &summary, plot)
}

fn config<T: DeserializeOwned>(first: &ShardFile<ciborium::Value>) -> anyhow::Result<T> {
    serde_json::from_value(first.config.clone()).context("the shards' configuration")
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let paths = shard_paths(&a.inputs)?;
    let files: Vec<(String, ShardFile<ciborium::Value>)> =
        paths.iter().map(|p| Ok((p.display().to_string(), read(p)?))).collect::<anyhow::Result<_>>()?;
    let first = &files[0].1;
    let name = first.experiment.clone();
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&name));
    tracing::info!(experiment = %name, shards = files.len(), of = first.shard.count, "merging");
    use experiments::{harmonic, modes, power, scaling, snapshots, structure};
    match name.as_str() {
        "scaling" => {
            let c: scaling::Config = config(first)?;
            finish::<scaling::Config>(&name, &out, files, |o| c.summarise(o), scaling::plot)
        }
        "power" => {
            let c: power::Config = config(first)?;
            finish::<power::Config>(&name, &out, files, |o| c.summarise(o), power::plot)
        }
        "harmonic" => {
            let c: harmonic::Config = config(first)?;
            finish::<harmonic::Config>(&name, &out, files, |o| c.summarise(o), harmonic::plot)
        }
        "modes" => {
            let c: modes::Config = config(first)?;
            finish::<modes::Config>(&name, &out, files, |o| c.summarise(o), modes::plot)
        }
        "snapshots" => {
            let c: snapshots::Config = config(first)?;
            finish::<snapshots::Config>(&name, &out, files, |o| c.summarise(o), snapshots::plot)
        }
        "structure" => {
            let s: StructureSetup = config(first)?;
            finish::<structure::Sweep<'_>>(
                &name,
                &out,
                files,
                |o| structure::summarise(&s.config, &s.wind, o),
                structure::plot,
            )
        }
        "regime" => {
            let c: crate::regime::Config = config(first)?;
            let sweep = crate::regime::sweep::Sweep(c);
            finish::<crate::regime::sweep::Sweep>(
                &name,
                &out,
                files,
                |o| sweep.summarise(o),
                crate::regime::plot::write,
            )
        }
        other => anyhow::bail!("{}: unknown experiment {other:?}", shard_file_name(first.shard)),
    }
}
