//! `stencil-sim dns`: spin-up of the eq. S19 DNS to a saved state, and (until the lead wires it
//! into `experiment`) the Fig. S7 spectrum experiment.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Subcommand;

use crate::experiments::dns_spectrum;
use crate::wind::dns::{state_file, Dns, DnsParams};

/// Arguments of `stencil-sim dns`.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Integrate from a random start (or `--from` a state) and save the state.
    Spinup(SpinupArgs),
    /// Fig. S7: vorticity picture and energy spectrum with fitted slope (temporary home of
    /// `experiment dns-spectrum`).
    Spectrum(dns_spectrum::Args),
}

/// Arguments of `stencil-sim dns spinup`.
#[derive(Debug, clap::Args)]
pub struct SpinupArgs {
    /// Output state file.
    #[arg(long)]
    pub out: PathBuf,
    /// Grid size; 512 is the seed's run, other sizes use `DnsParams::scaled`.
    #[arg(long, default_value_t = 512)]
    pub n: usize,
    /// TOML file with the full `DnsParams` (overrides `--n`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from this state file instead of a random start.
    #[arg(long)]
    pub from: Option<PathBuf>,
    /// Stop at this DNS time.
    #[arg(long, default_value_t = 1000.0)]
    pub t_end: f64,
    /// Also stop once the mean energy over the last window differs from the previous window's by
    /// less than `--tol` (relative); 0 disables.
    #[arg(long, default_value_t = 0.0)]
    pub stationary_window: f64,
    #[arg(long, default_value_t = 0.02)]
    pub tol: f64,
    /// Log and record E, Z every this much DNS time; checkpoint the state every 10 records.
    #[arg(long, default_value_t = 5.0)]
    pub every: f64,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Spinup(a) => spinup(a),
        Command::Spectrum(a) => {
            let summary = dns_spectrum::run(&a)?;
            println!("{}", serde_json::to_string_pretty(&summary)?);
            Ok(())
        }
    }
}

/// Parameters from `--config` or the preset for `n`.
pub fn params_for(n: usize, config: Option<&PathBuf>) -> anyhow::Result<DnsParams> {
    let p = match config {
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
            toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))?
        }
        None if n == 512 => DnsParams::seed_paper(),
        None => DnsParams::scaled(n),
    };
    p.validate()?;
    Ok(p)
}

fn spinup(a: SpinupArgs) -> anyhow::Result<()> {
    let params = params_for(a.n, a.config.as_ref())?;
    let mut dns = match &a.from {
        Some(path) => state_file::load(path, Some(&params)).with_context(|| format!("loading {}", path.display()))?,
        None => Dns::new(params.clone())?,
    };
    let log_path = a.out.with_extension("energy.csv");
    let mut log = std::fs::File::create(&log_path).with_context(|| format!("creating {}", log_path.display()))?;
    writeln!(log, "time,steps,energy,enstrophy,wall_s")?;
    tracing::info!(
        n = params.n,
        k_inj = params.k_inj,
        eps_inj = params.eps_inj(),
        t0 = dns.time(),
        t_end = a.t_end,
        "spin-up"
    );
    let start = Instant::now();
    let steps0 = dns.steps();
    let mut records: Vec<(f64, f64)> = Vec::new();
    let mut next = dns.time() + a.every;
    loop {
        let target = next.min(a.t_end);
        dns.advance_to(target);
        let (e, z) = (dns.energy(), dns.enstrophy());
        let wall = start.elapsed().as_secs_f64();
        writeln!(log, "{},{},{e:.9e},{z:.9e},{wall:.2}", dns.time(), dns.steps())?;
        log.flush()?;
        records.push((dns.time(), e));
        tracing::info!(
            t = format!("{:.1}", dns.time()),
            steps = dns.steps(),
            dt = dns.cached_step().unwrap_or(0.0),
            energy = e,
            enstrophy = z,
            wall_s = format!("{wall:.1}"),
            "progress"
        );
        if records.len() % 10 == 0 {
            state_file::save(&dns, &a.out)?;
        }
        if dns.time() >= a.t_end - 1e-9 {
            break;
        }
        if a.stationary_window > 0.0 && stationary(&records, a.stationary_window, a.tol) {
            tracing::info!(t = dns.time(), "energy stationary");
            break;
        }
        next += a.every;
    }
    state_file::save(&dns, &a.out)?;
    let wall = start.elapsed().as_secs_f64();
    tracing::info!(
        out = %a.out.display(),
        t = dns.time(),
        steps = dns.steps(),
        wall_s = wall,
        ms_per_step = 1e3 * wall / (dns.steps() - steps0).max(1) as f64,
        "saved"
    );
    Ok(())
}

/// Mean energy over the last `w` of time vs the window before it.
fn stationary(rec: &[(f64, f64)], w: f64, tol: f64) -> bool {
    let Some(&(t_last, _)) = rec.last() else { return false };
    if rec[0].0 > t_last - 2.0 * w {
        return false;
    }
    let mean = |lo: f64, hi: f64| {
        let v: Vec<f64> = rec.iter().filter(|r| r.0 > lo && r.0 <= hi).map(|r| r.1).collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let (a, b) = (mean(t_last - 2.0 * w, t_last - w), mean(t_last - w, t_last));
    (b - a).abs() < tol * b
}
