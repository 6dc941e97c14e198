//! `stencil-sim`: parses arguments, sets up logging, dispatches to `stencil_sim::cli`.

use clap::{Parser, Subcommand};
use stencil_sim::cli;

#[derive(Parser)]
#[command(name = "stencil-sim", version, about = "Turbulent-wind plant, simulated autopilots, paper experiments")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The localhost swarm demo: N simulated vehicles, N `stencil daemon`s, floppy → rigid.
    Demo(cli::demo::Args),
    /// Run one of the paper's batch experiments.
    Experiment(cli::experiment::Args),
    /// The regime map: Stencil against per-drone position hold over wind, length, lag, noise….
    Regime(cli::regime::Args),
    /// Combine the shard files of a sharded experiment into its summary and figures.
    Merge(cli::merge::Args),
    /// Real firmware (or the emulation) with Stencil and with its own position hold, paired.
    Campaign(cli::campaign::Args),
    /// Simulate N autopilots (PX4/ArduPilot flavour) behind MAVLink endpoints.
    Run(cli::run::Args),
    /// 2-D direct numerical simulation: spin-up and state files.
    Dns(cli::dns::Args),
    /// ArduPilot SITL's JSON external physics: 6-DoF multicopters for N instances in one wind.
    JsonPhysics(cli::json_physics::Args),
    /// PX4's simulator_mavlink (HIL): real PX4 (none_iris) on 6-DoF multicopters in one wind.
    Px4Hil(cli::px4_hil::Args),
}

fn main() -> std::process::ExitCode {
    let command = Cli::parse().command;
    // A regime sweep flies hundreds of daemon cores in this process, and the scripted ground's
    // retries make their routine refusals ("not ready yet") thousands of lines a minute; a
    // flight that fails is reported by the sweep itself.
    let default =
        if matches!(command, Command::Regime(_)) { "info,stencil::daemon=error,stencil::mesh=error" } else { "info" };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| default.into());
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    tracing_subscriber::fmt().with_writer(std::io::stderr).with_ansi(ansi).with_env_filter(filter).init();
    let result = match command {
        Command::Experiment(a) => cli::experiment::main(a),
        Command::Merge(a) => cli::merge::main(a),
        Command::Regime(a) => cli::regime::main(a),
        Command::Campaign(a) => cli::campaign::main(a),
        Command::Run(a) => cli::run::main(a),
        Command::Demo(a) => cli::demo::main(a),
        Command::Dns(a) => cli::dns::main(a),
        Command::JsonPhysics(a) => cli::json_physics::main(a),
        Command::Px4Hil(a) => cli::px4_hil::main(a),
    };
    // The project's rule for binaries: `{:#}`, a clean exit code, never a backtrace.
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stencil-sim: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
