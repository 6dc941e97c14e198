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
        /// Warn when the gains are outside the closed-loop model's stable region for this
        /// autopilot: px4, ardupilot (GUID_OPTIONS bit 5 unset), ardupilot-ff (bit 5 set).
        #[arg(long)]
        autopilot: Option<stencil::tune::propose::Autopilot>,
    },
    /// Propose gains from the closed-loop model (docs/physics.md, "The closed-loop model"),
    /// for the autopilot's defaults or as identified from a flight log.
    Tune {
        #[arg(long)]
        config: PathBuf,
        #[arg(long, default_value = "px4")]
        autopilot: stencil::tune::propose::Autopilot,
        /// A log of an identification flight: CSV `t,ax_cmd,ay_cmd,x,y,vx,vy`.
        #[arg(long)]
        log: Option<PathBuf>,
        /// The wind's r.m.s. speed at the slots, m/s.
        #[arg(long, default_value_t = 1.0)]
        wind_rms: f64,
        /// The wind's integral length over the ring radius (or the pattern's radius of gyration).
        #[arg(long, default_value_t = 5.0)]
        l_over_r: f64,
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
    /// The swarm live in a browser: positions, slots, the affine fit, |F| and χ, X(t), the
    /// running S_F(r); buttons for floppy/rigid/land when the swarm file names a key
    /// (docs/view.md).
    #[cfg(feature = "view")]
    View {
        #[arg(long)]
        config: PathBuf,
        /// Where the page is served (loopback by default: anyone who can open it can command
        /// a signed swarm through it).
        #[arg(long, default_value = "127.0.0.1:8080")]
        listen: std::net::SocketAddr,
        /// A wind file written by `stencil-sim run --view FILE` (simulation: the true vorticity).
        #[arg(long)]
        wind: Option<PathBuf>,
        /// Also record the flight log (JSON lines, docs/view.md) to this file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Record the flight log (JSON lines, docs/view.md) from the mesh, without the view.
    Record {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many seconds (default: Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// The turbulence probe from a recorded flight: X(t), thrust effort, S_F(r) and its slope,
    /// the implied S_U(r); writes summary.json and pictures to --out.
    Analyze {
        /// The flight log (`stencil view --record` or `stencil record`).
        log: PathBuf,
        #[arg(long, default_value = "analysis")]
        out: PathBuf,
        /// The vehicles' linear drag rate γ (per unit mass, s⁻¹): S_U ≈ S_F / γ².
        #[arg(long)]
        gamma: Option<f64>,
        /// The simulator's ground truth of the same flight (`stencil-sim run --truth`): its
        /// Eulerian S_U at the vehicles, for comparison.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// The truth's time window T0,T1 (simulator seconds; default: all of it).
        #[arg(long, value_delimiter = ',', value_name = "T0,T1")]
        truth_window: Option<Vec<f64>>,
        /// Seconds after each model switch left out of S_F (the switch's transient).
        #[arg(long, default_value_t = 10.0)]
        settle: f64,
        /// Calibrate the implied S_U as S_F / (A_sat γ²), A_sat from a calibration flight
        /// (its `reading.readout.a`; needs --gamma).
        #[arg(long, conflicts_with = "kappa")]
        a_sat: Option<f64>,
        /// Calibrate as S_F / (κ γ |h_X|), κ (s) from a calibration flight, h_X Model B's gain
        /// (needs --gamma). Without --a-sat or --kappa: S_F / γ², uncalibrated.
        #[arg(long)]
        kappa: Option<f64>,
        /// A calm-air probe flight's summary.json (the same swarm flown without wind): its S_F is
        /// the instrument's noise floor, subtracted from Model B's S_F bin by bin before the fit.
        #[arg(long)]
        floor: Option<PathBuf>,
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
        Command::Check { config, autopilot } => check(&config, autopilot),
        Command::Tune { config, autopilot, log, wind_rms, l_over_r } => {
            tune(&config, autopilot, log.as_deref(), wind_rms, l_over_r)
        }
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
        #[cfg(feature = "view")]
        Command::View { config, listen, wind, record, duration } => {
            let file = stencil::config::SwarmFile::load(&config)?;
            let opts = stencil::view::Options { listen, wind, record, duration };
            Ok(stencil::view::run(file, opts, shutdown_signal())?)
        }
        Command::Record { config, out, duration } => record(&config, &out, duration),
        Command::Analyze { log, out, gamma, truth, truth_window, settle, a_sat, kappa, floor } => {
            let window = match truth_window.as_deref() {
                None => None,
                Some([a, b]) => Some((*a, *b)),
                Some(w) => anyhow::bail!("--truth-window takes T0,T1 (two numbers), got {w:?}"),
            };
            analyze(&log, &out, (gamma, a_sat, kappa), settle, truth.as_deref(), window, floor.as_deref())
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

/// Both models' normal modes from a 2-D swarm file (`None` for 3-D patterns).
fn tune_modes(swarm: &stencil::config::AnySwarm) -> Option<[stencil::tune::modes::Modes; 2]> {
    use stencil::formation::Model;
    let stencil::config::AnySwarm::D2(s) = swarm else { return None };
    let of = |m| stencil::tune::modes::Modes::of_formation(s.formation(m), m);
    Some([of(Model::Floppy), of(Model::Rigid)])
}

/// The age of what the stencil acts on, for the model's delay: half the mesh's report period
/// (neighbours' positions) and one control tick (defaults 20 Hz and 50 Hz: 0.045 s).
fn loop_delay(file: &stencil::config::SwarmFile) -> f64 {
    let mesh = file.mesh.as_ref().map_or(20.0, |m| m.rate_hz);
    let control = file.control.as_ref().map_or(50.0, |c| c.rate_hz);
    0.5 / mesh + 1.0 / control
}

fn tune(
    config: &std::path::Path,
    autopilot: stencil::tune::propose::Autopilot,
    log: Option<&std::path::Path>,
    wind_rms: f64,
    l_over_r: f64,
) -> Result<()> {
    use stencil::tune::{identify, model::Wind, propose, report};
    if !(wind_rms.is_finite() && wind_rms >= 0.0 && l_over_r.is_finite() && l_over_r > 0.0) {
        anyhow::bail!("--wind-rms must be ≥ 0 and --l-over-r > 0");
    }
    let (file, swarm) = stencil::config::SwarmFile::open(config)?;
    let [a, b] = tune_modes(&swarm).context("stencil tune models 2-D patterns only")?;
    let mut profile = autopilot.profile();
    profile.air.delay = loop_delay(&file);
    if let Some(path) = log {
        let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
        let samples = identify::parse_log(&text).with_context(|| path.display().to_string())?;
        let r = identify::response(&samples).with_context(|| path.display().to_string())?;
        let n = identify::noise(&samples).with_context(|| path.display().to_string())?;
        println!("identified: lag {:.3} s (τ {:.3} + delay {:.3}), drag {:.3} 1/s, gain {:.3}, fit residual {:.3} m/s; σ {:.3} m, τ_σ {:.2} s", r.lag(), r.tau, r.delay, r.gamma, r.gain, r.residual, n.sigma, n.tau_sigma);
        profile.air.tau = r.lag();
        profile.air.gamma = r.gamma;
        profile.air.sigma = n.sigma;
        profile.air.tau_sigma = n.tau_sigma;
    }
    let c = a.reference.iter().sum::<stencil::formation::Point<2>>() / a.len() as f64;
    let radius = (a.reference.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / a.len() as f64).sqrt();
    let wind = Wind::kolmogorov(wind_rms, l_over_r * radius, radius);
    let (pa, pb) = (propose::propose(&a, &profile, &wind), propose::propose(&b, &profile, &wind));
    print!("{}", report::text(&profile.air, &wind, &pa, &pb));
    Ok(())
}

fn check(config: &std::path::Path, autopilot: Option<stencil::tune::propose::Autopilot>) -> Result<()> {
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
    if let Some((mesh, link)) = file.mesh.as_ref().and_then(|m| m.link_kbps.map(|l| (m, l))) {
        let load = mesh.air_kbps(swarm.len());
        if load > link {
            eprintln!(
                "WARNING: {}: the mesh needs ≈ {load:.0} kbit/s on the air ({} drones, mesh.rate_hz = {}), more than \
                 mesh.link_kbps = {link}: lower the rate, use a broadcast send_to or mesh.far (docs/deploy.md, \"Radio budget\").",
                config.display(),
                swarm.len(),
                mesh.rate_hz
            );
        }
    }
    if file.mesh.is_some() && file.mesh_key()?.is_none() {
        eprintln!(
            "WARNING: {}: the mesh is unsigned — anyone on the network can command this swarm and fake \
             neighbours. Run `stencil keygen --out swarm.key` and set [mesh] key_file = \"swarm.key\" (docs/security.md).",
            config.display()
        );
    }
    if let Some(ap) = autopilot {
        check_gains(config, &file, &swarm, ap);
    }
    Ok(())
}

/// Warns when a model's gains are outside the closed-loop model's stable region (or its 2×
/// margin) for the autopilot's profile.
fn check_gains(
    config: &std::path::Path,
    file: &stencil::config::SwarmFile,
    swarm: &stencil::config::AnySwarm,
    ap: stencil::tune::propose::Autopilot,
) {
    use stencil::tune::propose::{load, MAX_LOAD};
    let Some([a, b]) = tune_modes(swarm) else { return };
    let damping = file.control.as_ref().map(|c| (c.damping.floppy, c.damping.rigid)).unwrap_or_default();
    let air = stencil::tune::model::Airframe { delay: loop_delay(file), ..ap.profile().air };
    for (name, modes, h, c) in [("floppy", &a, file.floppy.h_x, damping.0), ("rigid", &b, file.rigid.h_x, damping.1)] {
        let l = load(modes, &air, h, c);
        if l >= 1.0 {
            eprintln!("WARNING: {}: {name} h_X = {h}, damping {c} is outside the stable region for {ap:?} (stiffest mode at {:.0} % of its limit): it will oscillate; see `stencil tune`", config.display(), 100.0 * l);
        } else if l > MAX_LOAD * 1.01 {
            // (1 %: the snippet rounds the gains, the delayed limit is a bisection)
            eprintln!("warning: {}: {name} h_X = {h}, damping {c} is at {:.0} % of the stability limit for {ap:?} (stencil tune keeps ≤ {:.0} %)", config.display(), 100.0 * l, 100.0 * MAX_LOAD);
        } else {
            println!("{name}: stiffest mode at {:.0} % of its stability limit for {ap:?}", 100.0 * l);
        }
    }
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
    // A new subscription's first status tick may find it short of credit for the autopilot's
    // mode, battery and refusal (docs/protocol.md): a single table listens for three ticks.
    let window = std::time::Duration::from_millis(if once { 1500 } else { 1000 });
    loop {
        g.listen(window);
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
            .map(|d| {
                let why = d.refusal.as_ref().map_or(String::new(), |t| format!(": the autopilot said \"{t}\""));
                match (&d.phase, d.accepted) {
                    (None, _) => format!("{} silent", d.sysid),
                    (Some(p), true) => format!("{} accepted but {p}{why}", d.sysid),
                    (Some(p), false) => format!("{} refused ({p}){why}", d.sysid),
                }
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

fn record(config: &std::path::Path, out: &std::path::Path, duration: Option<f64>) -> Result<()> {
    let (mut g, roster) = ground(config)?;
    let file = stencil::config::SwarmFile::load(config)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s = stop.clone();
    std::thread::spawn(move || {
        if let Ok(rt) = tokio::runtime::Builder::new_current_thread().enable_all().build() {
            rt.block_on(shutdown_signal());
        }
        s.store(true, std::sync::atomic::Ordering::Relaxed);
    });
    let d = duration.map(std::time::Duration::from_secs_f64);
    let n = stencil::probe::record::record(&mut g, &file, &roster, out, d, || {
        stop.load(std::sync::atomic::Ordering::Relaxed)
    })?;
    eprintln!("recorded {n} status samples to {}", out.display());
    Ok(())
}

fn analyze(
    log: &std::path::Path,
    out: &std::path::Path,
    (gamma, a_sat, kappa): (Option<f64>, Option<f64>, Option<f64>),
    settle: f64,
    truth: Option<&std::path::Path>,
    window: Option<(f64, f64)>,
    floor: Option<&std::path::Path>,
) -> Result<()> {
    use stencil::probe::analyze;
    let l = stencil::probe::log::read(log)?;
    let floor = match floor {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}", p.display()))?;
            let f = analyze::floor_of_summary(&v)
                .with_context(|| format!("{}: no rigid.s_f_probe or reading.s_f bins", p.display()))?;
            println!("probe: S_F less the calm-air noise floor of {} ({} bins)", p.display(), f.len());
            f
        }
        None => Vec::new(),
    };
    let a = analyze::analyze(&l, gamma, settle, &floor).with_context(|| format!("{}", log.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let truth_est = match truth {
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?;
            let models = stencil::probe::snapshot::Models::new(&l.swarm)?;
            let w = window.unwrap_or((f64::MIN, f64::MAX));
            let series = analyze::truth_series(&text, w, analyze::pair_range(&models));
            Some((series.estimate(), w, series))
        }
        None => None,
    };
    let h_x = l.swarm.rigid.h_x;
    let calibration = match (gamma, a_sat, kappa) {
        (Some(gamma), Some(a_sat), _) => Some(analyze::Calibration::ASat { a_sat, gamma }),
        (Some(gamma), None, Some(kappa)) => Some(analyze::Calibration::Kappa { kappa, gamma, h_x }),
        (Some(gamma), None, None) => Some(analyze::Calibration::Drag { gamma }),
        (None, None, None) => None,
        (None, ..) => anyhow::bail!("--a-sat and --kappa calibrate with the drag rate: give --gamma too"),
    };
    let calibration = calibration.map(|c| c.validated()).transpose()?;
    let reading = analyze::reading(&a, calibration, truth_est.as_ref().map(|t| &t.2), gamma, Some(h_x));
    let summary = analyze::summary(&a, truth_est.as_ref().map(|(e, w, _)| (e, *w)), reading.as_ref());
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    #[cfg(feature = "view")]
    {
        if let Err(e) = stencil::probe::plots::x_of_t(&out.join("x_t.svg"), &a) {
            eprintln!("stencil: picture x_t.svg: {e}");
        }
        if let Err(e) =
            stencil::probe::plots::structure(&out.join("structure.svg"), &a, truth_est.as_ref().map(|t| &t.0))
        {
            eprintln!("stencil: picture structure.svg: {e}");
        }
    }
    let slope = |s: Option<f64>| s.map_or("–".to_string(), |s| format!("{s:.3}"));
    println!(
        "{}: {} status samples over {:.1} s, {} bots; switches {:?}",
        log.display(),
        a.status_lines,
        a.duration_s,
        a.bots,
        a.switches
    );
    for p in [&a.floppy, &a.rigid] {
        println!(
            "  {:<6} {:>4} samples  X_A {} X_B {} m²  thrust |F|/m mean {} m s⁻²  S_F slope {} ({} bins)",
            p.model,
            p.samples,
            slope(p.x_floppy_mean),
            slope(p.x_rigid_mean),
            slope(p.thrust_mean),
            slope(p.s_f.slope),
            p.s_f.bins.len()
        );
    }
    if let Some((t, ..)) = &truth_est {
        println!(
            "  truth  Eulerian S_U slope {} ({} bins, {} samples); the paper's law: 2/3",
            slope(t.slope),
            t.bins.len(),
            t.samples
        );
    }
    if let Some(r) = &reading {
        for line in analyze::reading_lines(r) {
            println!("  {line}");
        }
    }
    println!("wrote {}", out.display());
    Ok(())
}
