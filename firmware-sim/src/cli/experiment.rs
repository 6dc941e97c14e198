//! `stencil-sim experiment <name>`: runs one of the paper's experiments on a rayon pool with a
//! progress bar, writes `summary.json` (results, wall time, achieved mode-evaluation rate) and
//! the figures (SVG and PNG) into `--out`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::experiments::batch::{self, Batch, Shard, ShardFile};
use crate::experiments::structure::Sweep;
use crate::experiments::{self, Common, Context, ExperimentError, Meter};
use crate::wind::dns::Evolution;
use crate::wind::synthetic::PhaseMode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Name {
    /// Fig. 3: ⟨X⟩ vs V₀²γ/|h_X|, both models.
    Scaling,
    /// Fig. S6: histogram of the non-affine power Fᵢ·vᵢ.
    Power,
    /// Fig. S3: harmonic springs vs Models A and B, tangling.
    Harmonic,
    /// Fig. 4a: structure function of the forces vs the Eulerian one.
    Structure,
    /// Figs. S4/S5: ⟨X⟩ and δX vs the number of modes.
    Modes,
    /// Fig. 2: rings over the vorticity at three times.
    Snapshots,
    /// Fig. S7: the DNS's vorticity and energy spectrum with the fitted slope (needs --state).
    DnsSpectrum,
    /// Fig. 4b's slope gap: one cell (--gap-gamma, --gap-h-x) in the DNS (needs --state), S_F
    /// per r bin beside the Eulerian, Lagrangian and path-averaged S_U, and per ring mode.
    DnsGap,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Wind {
    /// The synthetic kinematic field of eqs. S1–S5.
    Synthetic,
    /// The 2-D DNS of eq. S19, from a spun-up state (--state); `structure` only (Fig. 4b).
    Dns,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Phase {
    Literal,
    Accumulated,
}

/// Arguments of `stencil-sim experiment`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Which experiment.
    #[arg(value_enum)]
    pub name: Name,
    /// Realisations per point (default: the paper's, or the quick size with --quick).
    #[arg(long)]
    pub ensembles: Option<usize>,
    /// Steps per run (paper: 100000).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Seed of the flow realisations.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Modes N_k of the synthetic field (paper: 500; `modes` varies it itself).
    #[arg(long)]
    pub modes: Option<usize>,
    /// Time step (paper: 0.001).
    #[arg(long)]
    pub dt: Option<f64>,
    /// Time phase of the synthetic field: literal (λω⁰t, the default) or accumulated (smooth).
    #[arg(long, value_enum)]
    pub phase: Option<Phase>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory (default: results/<name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Small sizes: seconds to a few minutes.
    #[arg(long)]
    pub quick: bool,
    /// The flow: synthetic (default) or dns (`structure`: Fig. 4b).
    #[arg(long, value_enum, default_value_t = Wind::Synthetic)]
    pub wind: Wind,
    /// A spun-up DNS state (`stencil-sim dns spinup --out FILE`), for --wind dns and dns-spectrum.
    #[arg(long)]
    pub state: Option<PathBuf>,
    /// --wind dns: freeze the flow at the state instead of evolving it with the swarm.
    #[arg(long)]
    pub frozen: bool,
    /// dns-spectrum: spectra averaged, the state advanced --interval between them.
    #[arg(long, default_value_t = 10)]
    pub samples: usize,
    /// dns-spectrum: DNS time between averaged spectra.
    #[arg(long, default_value_t = 10.0)]
    pub interval: f64,
    /// dns-spectrum: fit range in k (default k_inj/26 to k_inj/3).
    #[arg(long)]
    pub k_lo: Option<usize>,
    #[arg(long)]
    pub k_hi: Option<usize>,
    /// modes: smallest k_c R_s of the tail fit compared with −2/3 (3: n ≥ 10 at L/R_s = 20).
    #[arg(long, default_value_t = 3.0)]
    pub fit_kc_rs: f64,
    /// modes: bootstrap resamples of the tail fit's interval.
    #[arg(long, default_value_t = 1000)]
    pub bootstrap: usize,
    /// modes: refit a stored run's summary.json (no flights) with --fit-kc-rs / --bootstrap;
    /// structure: recompute its amplitude readout S_F/(γ² S_U) from the stored profiles.
    #[arg(long)]
    pub refit: Option<PathBuf>,
    /// Run only shard I of N (0 ≤ I < N: the jobs j with j mod N = I) and write
    /// `shard-I-of-N.cbor` into --out instead of the summary; `stencil-sim merge` combines the
    /// shards into the summary and figures of the whole run (docs/sweeps.md).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// dns-gap: the cell's γ (Fig. 4b's optimum: 1 with |h_X| 0.5, 5 with 1).
    #[arg(long, default_value_t = 1.0)]
    pub gap_gamma: f64,
    /// dns-gap: the cell's |h_X|.
    #[arg(long, default_value_t = 0.5)]
    pub gap_h_x: f64,
    /// dns-gap: the bots' mass (the paper's 1; lighter: the inertia hypothesis).
    #[arg(long, default_value_t = 1.0)]
    pub gap_mass: f64,
    /// dns-gap: fly Model A (no ghosts) instead of Fig. 4b's Model B: the ghosts' hypothesis.
    #[arg(long)]
    pub gap_floppy: bool,
}

fn apply(common: &mut Common, a: &Args) {
    if let Some(e) = a.ensembles {
        common.ensembles = e;
    }
    if let Some(s) = a.steps {
        common.steps = s;
    }
    if let Some(s) = a.seed {
        common.seed = s;
    }
    if let Some(m) = a.modes {
        common.n_modes = m;
    }
    if let Some(dt) = a.dt {
        common.dt = dt;
    }
    if let Some(p) = a.phase {
        common.phase = match p {
            Phase::Literal => PhaseMode::Literal,
            Phase::Accumulated => PhaseMode::Accumulated,
        };
    }
}

#[derive(Serialize)]
struct Report<'a, S: Serialize> {
    experiment: &'a str,
    command: String,
    threads: usize,
    wall_seconds: f64,
    mode_evals: u64,
    /// Mode evaluations (bots × modes, plus Eulerian probes) per wall-clock second.
    mode_eval_rate: f64,
    /// Merged from this many shards (`stencil-sim merge`; wall time and evaluations summed).
    #[serde(skip_serializing_if = "Option::is_none")]
    shards: Option<usize>,
    figures: Vec<PathBuf>,
    result: &'a S,
}

/// How a run went: its wall time and mode evaluations, and the shard count of a merge.
pub struct Cost {
    pub threads: usize,
    pub wall_seconds: f64,
    pub mode_evals: u64,
    pub shards: Option<usize>,
}

/// Plots the result and writes `summary.json` into `out`.
pub fn write_summary<S: Serialize>(
    name: &str,
    out: &Path,
    cost: Cost,
    result: &S,
    plot: impl FnOnce(&S, &Path) -> Result<Vec<PathBuf>, ExperimentError>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let figures = plot(result, out)?;
    let report = Report {
        experiment: name,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        threads: cost.threads,
        wall_seconds: cost.wall_seconds,
        mode_evals: cost.mode_evals,
        mode_eval_rate: cost.mode_evals as f64 / cost.wall_seconds.max(1e-9),
        shards: cost.shards,
        figures: figures.clone(),
        result,
    };
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(
        experiment = name,
        wall_seconds = cost.wall_seconds,
        mode_eval_rate = report.mode_eval_rate,
        summary = %path.display(),
        "experiment done"
    );
    println!("{}", path.display());
    for f in figures {
        println!("{}", f.display());
    }
    Ok(())
}

/// Runs `work` with a progress bar over `runs` realisations; its result, wall time and meter.
fn metered<T>(
    name: &str,
    runs: u64,
    work: impl FnOnce(&Context<'_>) -> Result<T, ExperimentError>,
) -> anyhow::Result<(T, f64, u64)> {
    let bar = ProgressBar::new(runs);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} runs (eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(name.to_string());
    let meter = Meter::default();
    // Without a terminal the bar is hidden: log every ~5 % instead.
    let quiet = bar.is_hidden();
    let start = Instant::now();
    let progress = |n: u64| {
        bar.inc(n);
        let done = bar.position();
        if quiet && (done * 20 / runs.max(1) != (done - n) * 20 / runs.max(1) || done == runs) {
            tracing::info!(experiment = name, done, runs, elapsed_s = start.elapsed().as_secs_f64(), "progress");
        }
    };
    let result = work(&Context { progress: &progress, meter: &meter })?;
    bar.finish();
    Ok((result, start.elapsed().as_secs_f64(), meter.total()))
}

/// The whole experiment, or with `shard` only that shard's jobs, written as a shard file.
#[allow(clippy::too_many_arguments)]
pub(crate) fn go<B: Batch>(
    name: &str,
    out: &Path,
    runs: u64,
    threads: usize,
    shard: Option<Shard>,
    config: serde_json::Value,
    batch: &B,
    plot: impl FnOnce(&B::Summary, &Path) -> Result<Vec<PathBuf>, ExperimentError>,
) -> anyhow::Result<()>
where
    B::Summary: Serialize,
{
    let Some(shard) = shard else {
        let (result, wall_seconds, mode_evals) = metered(name, runs, |x| batch::run_all(batch, x))?;
        let cost = Cost { threads, wall_seconds, mode_evals, shards: None };
        return write_summary(name, out, cost, &result, plot);
    };
    let jobs = batch.jobs();
    let mine = shard.jobs(jobs).count();
    let runs = runs * mine as u64 / jobs.max(1) as u64;
    let done = metered(name, runs, |x| batch::run_shard(batch, shard, x))?;
    write_shard(name, out, shard, jobs, config, done)
}

/// Writes a shard's outcomes (with their wall time and mode evaluations) as `shard-I-of-N.cbor`.
fn write_shard<O: Serialize>(
    name: &str,
    out: &Path,
    shard: Shard,
    jobs: usize,
    config: serde_json::Value,
    (outcomes, wall_seconds, mode_evals): (Vec<(usize, O)>, f64, u64),
) -> anyhow::Result<()> {
    let mine = outcomes.len();
    let file = ShardFile {
        format: batch::FORMAT.into(),
        experiment: name.into(),
        config,
        shard,
        jobs,
        wall_seconds,
        mode_evals,
        outcomes,
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = out.join(shard_file_name(shard));
    let w =
        std::io::BufWriter::new(std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?);
    ciborium::into_writer(&file, w).with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(experiment = name, shard = %format!("{}/{}", shard.index, shard.count), jobs = mine, wall_seconds, file = %path.display(), "shard done");
    println!("{}", path.display());
    Ok(())
}

/// `shard-I-of-N.cbor`.
pub fn shard_file_name(shard: Shard) -> String {
    format!("shard-{}-of-{}.cbor", shard.index, shard.count)
}

fn json<T: Serialize>(v: &T) -> anyhow::Result<serde_json::Value> {
    Ok(serde_json::to_value(v)?)
}

/// What a structure sweep's shards carry as configuration: the experiment's and the wind's name.
#[derive(Serialize, serde::Deserialize)]
pub struct StructureSetup {
    pub config: experiments::structure::Config,
    pub wind: String,
}

pub fn main(a: Args) -> anyhow::Result<()> {
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let name = format!("{:?}", a.name).to_lowercase();
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&name));
    let sh = a.shard;
    pool.install(|| match a.name {
        Name::Scaling => {
            let mut c =
                if a.quick { experiments::scaling::Config::quick() } else { experiments::scaling::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, sh, json(&c)?, &c, experiments::scaling::plot)
        }
        Name::Power => {
            let mut c = if a.quick { experiments::power::Config::quick() } else { experiments::power::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, sh, json(&c)?, &c, experiments::power::plot)
        }
        Name::Harmonic => {
            let mut c =
                if a.quick { experiments::harmonic::Config::quick() } else { experiments::harmonic::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, sh, json(&c)?, &c, experiments::harmonic::plot)
        }
        Name::Structure => structure(&a, &Run { name: &name, out: &out, threads, shard: sh }),
        Name::DnsSpectrum => dns_spectrum(&a, &out),
        Name::DnsGap => dns_gap(&a, &name, &out, threads),
        Name::Modes => {
            if let Some(path) = &a.refit {
                return refit_modes(path, &out, &a);
            }
            let mut c = if a.quick { experiments::modes::Config::quick() } else { experiments::modes::Config::paper() };
            apply(&mut c.common, &a);
            (c.fit_kc_rs, c.bootstrap) = (a.fit_kc_rs, a.bootstrap);
            go(&name, &out, c.runs(), threads, sh, json(&c)?, &c, experiments::modes::plot)
        }
        Name::Snapshots => {
            let mut c =
                if a.quick { experiments::snapshots::Config::quick() } else { experiments::snapshots::Config::paper() };
            apply(&mut c.common, &a);
            let c = experiments::snapshots::Config::sized(c.common.clone());
            go(&name, &out, c.runs(), threads, sh, json(&c)?, &c, experiments::snapshots::plot)
        }
    })
}

/// Where and how an experiment runs.
struct Run<'a> {
    name: &'a str,
    out: &'a Path,
    threads: usize,
    shard: Option<Shard>,
}

/// Fig. 4: the structure sweep in the synthetic wind or the DNS (frozen or evolving).
fn structure(a: &Args, r: &Run<'_>) -> anyhow::Result<()> {
    if let Some(path) = &a.refit {
        return reanalyse_structure(path, r.out);
    }
    let mut c = if a.quick { experiments::structure::Config::quick() } else { experiments::structure::Config::paper() };
    if a.wind == Wind::Dns {
        // Fig. 4b: R_s = π/5 in the 2π-periodic DNS box, N = 128.
        c.radius = std::f64::consts::PI / 5.0;
        c.box_size = std::f64::consts::TAU;
        // The optimum sat at the grid's smallest |h_X| = 1 here: extend the grid below it.
        if !a.quick {
            c.abs_h_x = vec![0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
        }
    }
    apply(&mut c.common, a);
    let plot = experiments::structure::plot;
    let setup = |wind: &str| json(&StructureSetup { config: c.clone(), wind: wind.into() });
    let go_with = |factory: &experiments::WindFactory<'_>, modes: usize, wind: &'static str| {
        let sweep = Sweep { cfg: &c, wind: factory, modes, wind_name: wind };
        go(r.name, r.out, c.runs(), r.threads, r.shard, setup(wind)?, &sweep, plot)
    };
    if a.wind == Wind::Synthetic {
        let wind = experiments::structure::synthetic_wind(&c);
        return go_with(&experiments::synthetic_factory(&wind), c.common.n_modes, "synthetic");
    }
    let state = a.state.as_ref().context("--wind dns needs --state FILE (stencil-sim dns spinup)")?;
    let dns =
        crate::wind::dns::state_file::load(state, None).with_context(|| format!("loading {}", state.display()))?;
    if a.frozen {
        return go_with(&experiments::dns_factory(dns, Evolution::Frozen, c.common.seed), 0, "dns (frozen)");
    }
    structure_evolving(&c, r, dns, setup("dns (evolving)")?)
}

/// Fig. 4b in the evolving DNS: every run in lock step through one shared flow.
fn structure_evolving(
    c: &experiments::structure::Config,
    r: &Run<'_>,
    dns: crate::wind::dns::Dns,
    setup: serde_json::Value,
) -> anyhow::Result<()> {
    let (wind, seed) = ("dns (evolving)", c.common.seed);
    let flow = || experiments::dns_shared(dns.clone(), seed);
    let Some(shard) = r.shard else {
        let work = |x: &Context<'_>| experiments::structure::run_shared(c, x, flow(), 0, wind);
        let (result, wall_seconds, mode_evals) = metered(r.name, c.runs(), work)?;
        let cost = Cost { threads: r.threads, wall_seconds, mode_evals, shards: None };
        return write_summary(r.name, r.out, cost, &result, experiments::structure::plot);
    };
    let jobs = c.gammas.len() * c.abs_h_x.len() * c.common.ensembles;
    let mine: Vec<usize> = shard.jobs(jobs).collect();
    let work = |x: &Context<'_>| experiments::structure::run_shared_jobs(c, x, flow(), 0, &mine);
    let done = metered(r.name, mine.len() as u64, work)?;
    write_shard(r.name, r.out, shard, jobs, setup, done)
}

/// Fig. 4b's slope gap in one cell: Fig. 4b's set-up (R_s = π/5, N = 128, the DNS state).
fn dns_gap(a: &Args, name: &str, out: &Path, threads: usize) -> anyhow::Result<()> {
    use experiments::dns_gap::{self, GapFlow};
    let mut c = experiments::structure::Config::paper();
    (c.radius, c.box_size) = (std::f64::consts::PI / 5.0, std::f64::consts::TAU);
    (c.gammas, c.abs_h_x) = (vec![a.gap_gamma], vec![a.gap_h_x]);
    apply(&mut c.common, a);
    let state = a.state.as_ref().context("dns-gap needs --state FILE (stencil-sim dns spinup)")?;
    let dns =
        crate::wind::dns::state_file::load(state, None).with_context(|| format!("loading {}", state.display()))?;
    let seed = c.common.seed;
    let frozen = experiments::dns_factory(dns.clone(), Evolution::Frozen, seed);
    let model = if a.gap_floppy { stencil::formation::Model::Floppy } else { stencil::formation::Model::Rigid };
    let variant = dns_gap::Variant { mass: a.gap_mass, model };
    let work = |x: &Context<'_>| {
        if a.frozen {
            dns_gap::run(&c, x, GapFlow::Frozen(&frozen), "dns (frozen)", variant)
        } else {
            let flow = GapFlow::Evolving(experiments::dns_shared(dns.clone(), seed));
            dns_gap::run(&c, x, flow, "dns (evolving)", variant)
        }
    };
    let (result, wall_seconds, mode_evals) = metered(name, c.common.ensembles as u64, work)?;
    dns_gap::lines(&result).iter().for_each(|l| println!("{l}"));
    let cost = Cost { threads, wall_seconds, mode_evals, shards: None };
    write_summary(name, out, cost, &result, |_, _| Ok(Vec::new()))
}

/// Fig. S7: one integration of one flow, its spectrum and slope.
fn dns_spectrum(a: &Args, out: &Path) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.shard.is_none(),
        "dns-spectrum is one integration of one flow in time; it has no independent jobs to shard"
    );
    let state = a.state.clone().context("dns-spectrum needs --state FILE (stencil-sim dns spinup)")?;
    let args = experiments::dns_spectrum::Params {
        state,
        out: out.to_path_buf(),
        samples: a.samples,
        interval: a.interval,
        k_lo: a.k_lo,
        k_hi: a.k_hi,
    };
    let summary = experiments::dns_spectrum::run(&args)?;
    println!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}

/// `experiment modes --refit FILE`: the tail fit of a stored run, written as a new summary.
fn refit_modes(path: &Path, out: &Path, a: &Args) -> anyhow::Result<()> {
    #[derive(serde::Deserialize)]
    struct Stored {
        result: experiments::modes::Summary,
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let stored: Stored = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let summary = experiments::modes::refit(&stored.result, a.fit_kc_rs, a.bootstrap);
    let cost = Cost { threads: 1, wall_seconds: 0.0, mode_evals: 0, shards: None };
    write_summary("modes", out, cost, &summary, experiments::modes::plot)
}

/// `experiment structure --refit FILE`: the amplitude readout of a stored run.
fn reanalyse_structure(path: &Path, out: &Path) -> anyhow::Result<()> {
    #[derive(serde::Deserialize)]
    struct Stored {
        result: experiments::structure::Summary,
    }
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let stored: Stored = serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let summary = experiments::structure::reanalyse(&stored.result);
    let cost = Cost { threads: 1, wall_seconds: 0.0, mode_evals: 0, shards: None };
    write_summary("structure", out, cost, &summary, experiments::structure::plot)
}
