//! `stencil`: the command-line shell over the library. Parsing, logging, exit codes only.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "stencil", version, about = "Non-affine formation control for drone swarms")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print, as JSON, the χ and force every bot would get in a configuration.
    Forces {
        /// The swarm file (TOML), as the daemon reads it.
        #[arg(long)]
        config: PathBuf,
        /// `{"positions": [[x, y], …], "ghosts": [...]?}` in slot order.
        #[arg(long)]
        positions: PathBuf,
        /// Evaluate this model instead of the file's initial one.
        #[arg(long)]
        model: Option<stencil::formation::Model>,
    },
    /// Check a swarm file and print a summary of its neighbourhoods.
    Check {
        #[arg(long)]
        config: PathBuf,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt().with_writer(std::io::stderr).with_env_filter(env_filter()).init();
    match Cli::parse().command {
        Command::Forces { config, positions, model } => forces(&config, &positions, model),
        Command::Check { config } => check(&config),
    }
}

fn env_filter() -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into())
}

fn forces(
    config: &std::path::Path,
    positions: &std::path::Path,
    model: Option<stencil::formation::Model>,
) -> Result<()> {
    let (mut file, _) = stencil::config::SwarmFile::open(config)?;
    if let Some(m) = model {
        file.swarm.model = m;
    }
    let swarm = file.build()?;
    let text = std::fs::read_to_string(positions).with_context(|| format!("cannot read {}", positions.display()))?;
    let input: stencil::inspect::PositionsFile =
        serde_json::from_str(&text).with_context(|| format!("{}: not a positions file", positions.display()))?;
    let report = stencil::inspect::report(&swarm, &input).with_context(|| format!("{}", positions.display()))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}

fn check(config: &std::path::Path) -> Result<()> {
    let (file, swarm) = stencil::config::SwarmFile::open(config)?;
    println!(
        "{}: {} bots in {}-D, starts {}, h_X floppy {} rigid {}",
        config.display(),
        swarm.len(),
        swarm.dimension(),
        file.swarm.model,
        file.floppy.h_x,
        file.rigid.h_x
    );
    Ok(())
}
