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
    /// Fly one drone's slot: the companion-computer daemon (one per vehicle).
    Daemon {
        #[arg(long)]
        config: PathBuf,
        /// This drone's slot in the pattern (its system id is the roster's entry).
        #[arg(long, default_value_t = 0)]
        slot: usize,
        /// Override `fcu.link` (e.g. udpin:0.0.0.0:14541, serial:/dev/ttyAMA0:921600).
        #[arg(long)]
        fcu_link: Option<String>,
        /// Override `mesh.bind`.
        #[arg(long)]
        mesh_bind: Option<std::net::SocketAddr>,
        /// Write the daemon's counters here (JSON) every second.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Switch the whole swarm to floppy (Model A) or rigid (Model B).
    Mode {
        model: stencil::formation::Model,
        #[arg(long)]
        config: PathBuf,
        /// Send only to this daemon (the others get it relayed).
        #[arg(long)]
        to: Option<std::net::SocketAddr>,
        #[arg(long, default_value_t = 5.0)]
        timeout: f64,
    },
    /// A live table of the swarm as the mesh sees it.
    Status {
        #[arg(long)]
        config: PathBuf,
        /// Print one table (after a second of listening) and exit.
        #[arg(long)]
        once: bool,
        /// JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The flight sequence over the mesh: arm, takeoff, start (formation), land.
    Swarm {
        command: stencil::daemon::flight::Request,
        #[arg(long)]
        config: PathBuf,
        #[arg(long, default_value_t = 3.0)]
        timeout: f64,
    },
}

fn main() -> Result<()> {
    tracing_subscriber::fmt().with_writer(std::io::stderr).with_env_filter(env_filter()).init();
    match Cli::parse().command {
        Command::Forces { config, positions, model } => forces(&config, &positions, model),
        Command::Check { config } => check(&config),
        Command::Daemon { config, slot, fcu_link, mesh_bind, stats, duration } => {
            let file = stencil::config::SwarmFile::load(&config)?;
            let opts = stencil::daemon::run::Options { slot, fcu_link, mesh_bind, stats, duration };
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            rt.block_on(stencil::daemon::run::run(file, opts))?;
            Ok(())
        }
        Command::Mode { model, config, to, timeout } => mode(&config, model, to, timeout),
        Command::Status { config, once, json } => status(&config, once, json),
        Command::Swarm { command, config, timeout } => swarm(&config, command, timeout),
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

/// The ground station for a swarm file: its mesh addresses and roster size.
fn ground(config: &std::path::Path) -> Result<(stencil::daemon::ground::Ground, usize)> {
    let (file, swarm) = stencil::config::SwarmFile::open(config)?;
    let mesh = file.mesh.as_ref().with_context(|| format!("{}: no [mesh] section", config.display()))?;
    Ok((stencil::daemon::ground::Ground::new(mesh.send_to.clone())?, swarm.len()))
}

fn mode(
    config: &std::path::Path,
    model: stencil::formation::Model,
    to: Option<std::net::SocketAddr>,
    timeout: f64,
) -> Result<()> {
    let (mut g, n) = ground(config)?;
    let (seq, sent_unix, secs, switched) = g.mode(model, to, n, std::time::Duration::from_secs_f64(timeout));
    let line = serde_json::json!({
        "model": model.to_string(), "seq": seq, "switched": switched, "of": n, "seconds": secs, "sent_unix": sent_unix
    });
    println!("{line}");
    if switched < n {
        anyhow::bail!("only {switched} of {n} daemons confirmed {model} within {timeout} s");
    }
    Ok(())
}

fn status(config: &std::path::Path, once: bool, json: bool) -> Result<()> {
    let (mut g, n) = ground(config)?;
    loop {
        g.subscribe();
        g.listen(std::time::Duration::from_secs(1));
        let rows = g.table();
        if json {
            println!("{}", serde_json::to_string(&rows)?);
        } else {
            if !once {
                print!("\x1b[2J\x1b[H");
            }
            println!(
                "{:>4} {:>5} {:>7} {:>4} {:>10} {:>5} {:>8} {:>8} {:>9} {:>9}",
                "slot", "sysid", "model", "seq", "phase", "link", "age_s", "|F|", "chi_i", "X"
            );
            for r in &rows {
                let f = |v: Option<f32>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                println!(
                    "{:>4} {:>5} {:>7} {:>4} {:>10} {:>5} {:>8} {:>8} {:>9} {:>9}",
                    r.sysid.saturating_sub(1),
                    r.sysid,
                    r.model.as_deref().unwrap_or("-"),
                    r.model_seq.map_or("-".into(), |s| s.to_string()),
                    format!("{}{}", r.phase.as_deref().unwrap_or("-"), if r.holding { "*" } else { "" }),
                    if r.fcu_link { "up" } else { "down" },
                    r.position_age_s.map_or("-".into(), |a| format!("{a:.2}")),
                    f(r.force),
                    f(r.chi),
                    f(r.x),
                );
            }
            println!("{} of {n} daemons heard (* = holding: force cannot be computed)", rows.len());
        }
        if once {
            return Ok(());
        }
    }
}

fn swarm(config: &std::path::Path, req: stencil::daemon::flight::Request, timeout: f64) -> Result<()> {
    let (mut g, n) = ground(config)?;
    let acks = g.flight(req, n, std::time::Duration::from_secs_f64(timeout));
    let accepted = acks.values().filter(|r| **r == mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED).count();
    let refused: Vec<u8> = acks
        .iter()
        .filter(|(_, r)| **r != mavlink::dialects::common::MavResult::MAV_RESULT_ACCEPTED)
        .map(|(id, _)| *id)
        .collect();
    println!(
        "{}",
        serde_json::json!({ "command": format!("{req:?}"), "accepted": accepted, "refused": refused, "of": n })
    );
    if accepted < n {
        anyhow::bail!("{accepted} of {n} daemons accepted {req:?} (refused: {refused:?})");
    }
    Ok(())
}
