//! `stencil`: the command-line shell over the library. Parsing, logging, exit codes only.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "stencil", version, about = "Non-affine formation control for drone swarms")]
struct Cli {
    /// Log lines on stderr: `text` (colour only on a terminal, never with NO_COLOR set) or
    /// `json` (one object per line, for journald and log shippers). Level: RUST_LOG (default info).
    #[arg(long, global = true, value_enum, default_value = "text")]
    log_format: LogFormat,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum LogFormat {
    Text,
    Json,
}

/// Logs to stderr in `format`; ANSI colour only on a terminal and without NO_COLOR.
fn init_logs(format: LogFormat) {
    let b = tracing_subscriber::fmt().with_writer(std::io::stderr).with_env_filter(env_filter());
    match format {
        LogFormat::Json => b.json().init(),
        LogFormat::Text => {
            let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
            b.with_ansi(!no_color && std::io::IsTerminal::is_terminal(&std::io::stderr())).init()
        }
    }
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
        /// Where the signing replay state is kept (overrides `mesh.state_dir`).
        #[arg(long)]
        state_dir: Option<PathBuf>,
        /// Write the daemon's counters here (JSON) every second.
        #[arg(long)]
        stats: Option<PathBuf>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Write a new random swarm signing key (64 hex digits) to a file (mode 0600); name it in
    /// the swarm file as `mesh.key_file`.
    Keygen {
        /// The key file to create (refuses to overwrite).
        #[arg(long)]
        out: PathBuf,
    },
    /// Switch the whole swarm to floppy (Model A) or rigid (Model B); waits until every
    /// daemon's status shows it and fails naming those that did not.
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
    /// The flight sequence over the mesh: arm, takeoff, start (formation), land. Waits until
    /// every drone is there (armed; at altitude; in formation; landed and disarmed), prints each
    /// drone's outcome, and exits non-zero naming those that did not make it.
    Swarm {
        command: stencil::mesh::protocol::Request,
        #[arg(long)]
        config: PathBuf,
        /// Seconds to wait (default 120; with --no-wait 3).
        #[arg(long)]
        timeout: Option<f64>,
        /// Return once every daemon has accepted the command.
        #[arg(long)]
        no_wait: bool,
    },
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_logs(cli.log_format);
    match run(cli.command) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stencil: {e:#}");
            // A bad swarm file (or a bad value in it) is a usage error: exit 2, as clap's own.
            if e.chain().any(|c| c.is::<stencil::config::ConfigError>()) {
                std::process::ExitCode::from(2)
            } else {
                std::process::ExitCode::FAILURE
            }
        }
    }
}

fn run(command: Command) -> Result<()> {
    match command {
        Command::Forces { config, positions, model } => forces(&config, &positions, model),
        Command::Check { config } => check(&config),
        Command::Daemon { config, slot, fcu_link, mesh_bind, state_dir, stats, duration } => {
            let file = stencil::config::SwarmFile::load(&config)?;
            let opts = stencil::daemon::run::Options { slot, fcu_link, mesh_bind, state_dir, stats, duration };
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
            rt.block_on(async {
                let clock = stencil::daemon::run::SystemClock::new();
                stencil::daemon::run::run(file, opts, clock, shutdown_signal()).await
            })?;
            Ok(())
        }
        Command::Keygen { out } => keygen(&out),
        Command::Mode { model, config, to, timeout } => mode(&config, model, to, timeout),
        Command::Status { config, once, json } => status(&config, once, json),
        Command::Swarm { command, config, timeout, no_wait: true } => swarm(&config, command, timeout.unwrap_or(3.0)),
        Command::Swarm { command, config, timeout, no_wait: false } => {
            swarm_wait(&config, command, timeout.unwrap_or(120.0))
        }
    }
}

/// Ctrl-C or SIGTERM (systemd's stop).
async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).ok();
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = async { match term.as_mut() { Some(s) => { s.recv().await; } None => std::future::pending().await } } => {}
    }
}

fn keygen(out: &std::path::Path) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let key =
        stencil::ground::new_key_hex().map_err(|e| anyhow::anyhow!("no randomness from the operating system: {e}"))?;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    writeln!(f, "{key}").with_context(|| format!("cannot write {}", out.display()))?;
    println!(
        "wrote a new swarm key to {}; name it in the swarm file: [mesh] key_file = \"{}\"",
        out.display(),
        out.display()
    );
    Ok(())
}

fn env_filter() -> tracing_subscriber::EnvFilter {
    tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into())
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
    if file.mesh.is_some() && file.mesh_key()?.is_none() {
        eprintln!(
            "WARNING: {}: the mesh is unsigned — anyone on the network can command this swarm and fake \
             neighbours. Run `stencil keygen --out swarm.key` and set [mesh] key_file = \"swarm.key\" (docs/security.md).",
            config.display()
        );
    }
    Ok(())
}

/// The ground station for a swarm file: its mesh addresses, roster and key.
fn ground(config: &std::path::Path) -> Result<(stencil::ground::Ground, Vec<u8>)> {
    let (file, swarm) = stencil::config::SwarmFile::open(config)?;
    let mesh = file.mesh.as_ref().with_context(|| format!("{}: no [mesh] section", config.display()))?;
    let roster = file.roster(swarm.len()).system_ids;
    let g = stencil::ground::Ground::new(mesh.send_to.clone(), roster.clone(), file.mesh_key()?)
        .context("cannot open the ground station's socket")?;
    if !g.signed() {
        eprintln!("warning: unsigned mesh: anyone on the network can command this swarm (docs/security.md)");
    }
    Ok((g, roster))
}

fn mode(
    config: &std::path::Path,
    model: stencil::formation::Model,
    to: Option<std::net::SocketAddr>,
    timeout: f64,
) -> Result<()> {
    let (mut g, roster) = ground(config)?;
    let r = g.mode(model, to, std::time::Duration::from_secs_f64(timeout));
    println!(
        "{}",
        serde_json::json!({
            "model": r.model, "id": r.id, "switched": r.switched.len(), "of": roster.len(),
            "missing": r.missing, "seconds": r.seconds, "sent_unix": r.sent_unix
        })
    );
    if !r.missing.is_empty() {
        anyhow::bail!(
            "{} of {} daemons did not show {model} within {timeout} s: system ids {:?}",
            r.missing.len(),
            roster.len(),
            r.missing
        );
    }
    Ok(())
}

fn status(config: &std::path::Path, once: bool, json: bool) -> Result<()> {
    let (mut g, roster) = ground(config)?;
    loop {
        g.listen(std::time::Duration::from_secs(1));
        let rows = g.table();
        if json {
            println!("{}", serde_json::to_string(&rows)?);
        } else {
            if !once {
                print!("\x1b[2J\x1b[H");
            }
            println!("{}", stencil::ground::table::render(&rows, &roster));
        }
        if once {
            return Ok(());
        }
    }
}

fn swarm_wait(config: &std::path::Path, req: stencil::mesh::protocol::Request, timeout: f64) -> Result<()> {
    let (mut g, _) = ground(config)?;
    let r = g.flight_and_wait(req, std::time::Duration::from_secs_f64(timeout));
    println!("{}", serde_json::to_string(&r)?);
    if !r.all_reached() {
        let failed: Vec<String> = r
            .drones
            .iter()
            .filter(|d| !d.reached)
            .map(|d| match (&d.phase, d.accepted) {
                (None, _) => format!("{} silent", d.sysid),
                (Some(p), true) => format!("{} accepted but {p}", d.sysid),
                (Some(p), false) => format!("{} refused ({p})", d.sysid),
            })
            .collect();
        anyhow::bail!(
            "{} of {} drones reached {} within {timeout} s: {}",
            r.drones.len() - failed.len(),
            r.drones.len(),
            r.goal,
            failed.join(", ")
        );
    }
    Ok(())
}

fn swarm(config: &std::path::Path, req: stencil::mesh::protocol::Request, timeout: f64) -> Result<()> {
    let (mut g, roster) = ground(config)?;
    let r = g.flight(req, std::time::Duration::from_secs_f64(timeout));
    println!(
        "{}",
        serde_json::json!({
            "command": r.command, "accepted": r.accepted.len(), "of": roster.len(),
            "refused": r.refused, "silent": r.silent
        })
    );
    if r.accepted.len() < roster.len() {
        anyhow::bail!(
            "{} of {} daemons accepted {}: refused by {:?}, no answer from {:?}",
            r.accepted.len(),
            roster.len(),
            r.command,
            r.refused,
            r.silent
        );
    }
    Ok(())
}
