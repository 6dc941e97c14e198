//! `stencil-sim dns`: spin-up of the eq. S19 DNS to a saved state (the Fig. S7 spectrum is
//! `stencil-sim experiment dns-spectrum`, [`crate::experiments::dns_spectrum`]).

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use clap::Subcommand;

use crate::wind::dns::{state_file, Dns, DnsParams, TimeScheme};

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
    /// Printed step-rate report: median wall time of fixed steps on a random k^(−5/3) field.
    StepRate(StepRateArgs),
    /// Accuracy of the off-grid interpolation against the exact Fourier sum, on a saved state.
    InterpCheck(InterpCheckArgs),
    /// How close a saved state is to a steady Euler flow (⟨|U·∇Γ|⟩/⟨|U||∇Γ|⟩) and where its
    /// energy is dissipated (JSON on stdout).
    EulerCheck(EulerCheckArgs),
}

/// Arguments of `stencil-sim dns euler-check`.
#[derive(Debug, clap::Args)]
pub struct EulerCheckArgs {
    /// A saved state (`stencil-sim dns spinup --out FILE`).
    #[arg(long)]
    pub state: PathBuf,
}

/// Arguments of `stencil-sim dns step-rate`.
#[derive(Debug, clap::Args)]
pub struct StepRateArgs {
    #[arg(long, value_delimiter = ',', default_value = "256,512,1024")]
    pub n: Vec<usize>,
    #[arg(long, default_value_t = 30)]
    pub steps: usize,
    #[arg(long, value_enum, default_value_t = Scheme::Rk4)]
    pub scheme: Scheme,
}

/// The time scheme (`wind::dns::TimeScheme`): IF-RK4 (default) or the cheaper IF-RK3 option.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Scheme {
    Rk4,
    Rk3,
}

impl From<Scheme> for TimeScheme {
    fn from(s: Scheme) -> Self {
        match s {
            Scheme::Rk4 => TimeScheme::IfRk4,
            Scheme::Rk3 => TimeScheme::IfRk3,
        }
    }
}

/// Arguments of `stencil-sim dns interp-check`.
#[derive(Debug, clap::Args)]
pub struct InterpCheckArgs {
    #[arg(long)]
    pub state: PathBuf,
    /// Number of random points (and pairs per separation).
    #[arg(long, default_value_t = 400)]
    pub points: usize,
    /// Pair separations for the longitudinal increments (DNS units; default: the Fig. 4b ring's
    /// neighbour spacing 2π(π/5)/128 and multiples up to its diameter).
    #[arg(long, value_delimiter = ',')]
    pub r: Vec<f64>,
}

/// Initial state of a fresh spin-up.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Init {
    Shell,
    Broadband,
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
    /// Random start: `shell` (random phases on the forcing shell only) or `broadband` (random
    /// phases with E(k) ∝ k^(−5/3) on 2 ≤ |k| ≤ k_inj and energy `--init-energy`).
    #[arg(long, value_enum, default_value_t = Init::Shell)]
    pub init: Init,
    #[arg(long, default_value_t = 1e-4)]
    pub init_energy: f64,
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
    /// Time scheme (not stored in the state file: a continuation chooses again).
    #[arg(long, value_enum, default_value_t = Scheme::Rk4)]
    pub scheme: Scheme,
}

pub fn main(args: Args) -> anyhow::Result<()> {
    match args.command {
        Command::Spinup(a) => spinup(a),
        Command::InterpCheck(a) => interp_check(a),
        Command::EulerCheck(a) => {
            let dns = state_file::load(&a.state, None).with_context(|| format!("loading {}", a.state.display()))?;
            let c = crate::wind::dns::diagnostics::euler_check(&dns);
            let out = serde_json::json!({"state": a.state, "time": dns.time(), "energy": dns.energy(), "check": c});
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(())
        }
        Command::StepRate(a) => step_rate(a),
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
        None => {
            let mut d = Dns::new(params.clone())?;
            if let Init::Broadband = a.init {
                d.set_random_spectrum(params.seed, 2.0, params.k_inj + 0.5, -5.0 / 3.0, a.init_energy);
            }
            d
        }
    };
    dns.set_scheme(a.scheme.into());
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
        if target >= a.t_end {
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

fn interp_check(a: InterpCheckArgs) -> anyhow::Result<()> {
    use crate::wind::dns::interp::{exact, Refined};
    use rand::{Rng, SeedableRng};
    let dns = state_file::load(&a.state, None).with_context(|| format!("loading {}", a.state.display()))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let tau = std::f64::consts::TAU;
    let spacing = tau * (std::f64::consts::PI / 5.0) / 128.0;
    let rs = if a.r.is_empty() { vec![spacing, 4.0 * spacing, 16.0 * spacing, 40.0 * spacing] } else { a.r.clone() };
    let base: Vec<[f64; 2]> = (0..a.points).map(|_| [rng.random::<f64>() * tau, rng.random::<f64>() * tau]).collect();
    let dirs: Vec<f64> = (0..a.points).map(|_| rng.random::<f64>() * tau).collect();
    let ex = exact(&dns, &base);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let u_rms = rms(&ex.iter().flat_map(|v| [v[0], v[1]]).collect::<Vec<_>>());
    let mut report = Vec::new();
    for refine in [1usize, 2, 4] {
        let mut sampler = Refined::new(refine);
        sampler.update(&dns);
        let mut got = vec![[0.0; 2]; base.len()];
        sampler.velocity(&base, &mut got);
        let err: Vec<f64> = got.iter().zip(&ex).flat_map(|(g, e)| [g[0] - e[0], g[1] - e[1]]).collect();
        let mut incr = Vec::new();
        for &r in &rs {
            let other: Vec<[f64; 2]> =
                base.iter().zip(&dirs).map(|(p, t)| [p[0] + r * t.cos(), p[1] + r * t.sin()]).collect();
            let ex2 = exact(&dns, &other);
            let mut got2 = vec![[0.0; 2]; other.len()];
            sampler.velocity(&other, &mut got2);
            let long = |u1: &[[f64; 2]], u2: &[[f64; 2]]| -> Vec<f64> {
                u1.iter()
                    .zip(u2)
                    .zip(&dirs)
                    .map(|((a, b), t)| (b[0] - a[0]) * t.cos() + (b[1] - a[1]) * t.sin())
                    .collect()
            };
            let (de, dg) = (long(&ex, &ex2), long(&got, &got2));
            let diff: Vec<f64> = de.iter().zip(&dg).map(|(a, b)| a - b).collect();
            incr.push(serde_json::json!({"r": r, "rms_dul_exact": rms(&de), "rel_err_dul": rms(&diff) / rms(&de)}));
        }
        report.push(serde_json::json!({"refine": refine, "rel_err_u": rms(&err) / u_rms, "increments": incr}));
    }
    let out = serde_json::json!({"state": a.state, "n": dns.params().n, "time": dns.time(), "u_rms": u_rms, "points": a.points, "interpolation": "cubic Lagrange 4x4 on the spectrally refined grid", "results": report});
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}

fn step_rate(a: StepRateArgs) -> anyhow::Result<()> {
    for &n in &a.n {
        let mut d = Dns::zero(params_for(n, None)?)?;
        d.set_random_spectrum(1, 2.0, n as f64 / 4.0, -5.0 / 3.0, 1e-3);
        d.set_scheme(a.scheme.into());
        d.step_fixed(0.01);
        let mut ms: Vec<f64> = (0..a.steps)
            .map(|_| {
                let t = Instant::now();
                d.step_fixed(0.01);
                1e3 * t.elapsed().as_secs_f64()
            })
            .collect();
        ms.sort_by(f64::total_cmp);
        println!(
            "n = {n:5}: median {:.2} ms/step, min {:.2}, max {:.2} ({} steps, {:?}, {} rayon threads)",
            ms[ms.len() / 2],
            ms[0],
            ms[ms.len() - 1],
            a.steps,
            a.scheme,
            rayon::current_num_threads()
        );
    }
    Ok(())
}
