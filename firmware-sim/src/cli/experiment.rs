//! `stencil-sim experiment <name>`: runs one of the paper's experiments on a rayon pool with a
//! progress bar, writes `summary.json` (results, wall time, achieved mode-evaluation rate) and
//! the figures (SVG and PNG) into `--out`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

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
    figures: Vec<PathBuf>,
    result: &'a S,
}

fn go<S: Serialize>(
    name: &str,
    out: &Path,
    runs: u64,
    threads: usize,
    run: impl FnOnce(&Context<'_>) -> Result<S, ExperimentError>,
    plot: impl FnOnce(&S, &Path) -> Result<Vec<PathBuf>, ExperimentError>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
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
    let ctx = Context { progress: &progress, meter: &meter };
    let result = run(&ctx)?;
    let wall = start.elapsed().as_secs_f64();
    bar.finish();
    let figures = plot(&result, out)?;
    let report = Report {
        experiment: name,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        threads,
        wall_seconds: wall,
        mode_evals: meter.total(),
        mode_eval_rate: meter.total() as f64 / wall.max(1e-9),
        figures: figures.clone(),
        result: &result,
    };
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(
        experiment = name,
        wall_seconds = wall,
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

pub fn main(a: Args) -> anyhow::Result<()> {
    let threads = a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let name = format!("{:?}", a.name).to_lowercase();
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(&name));
    pool.install(|| match a.name {
        Name::Scaling => {
            let mut c =
                if a.quick { experiments::scaling::Config::quick() } else { experiments::scaling::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, |x| experiments::scaling::run(&c, x), experiments::scaling::plot)
        }
        Name::Power => {
            let mut c = if a.quick { experiments::power::Config::quick() } else { experiments::power::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, |x| experiments::power::run(&c, x), experiments::power::plot)
        }
        Name::Harmonic => {
            let mut c =
                if a.quick { experiments::harmonic::Config::quick() } else { experiments::harmonic::Config::paper() };
            apply(&mut c.common, &a);
            go(&name, &out, c.runs(), threads, |x| experiments::harmonic::run(&c, x), experiments::harmonic::plot)
        }
        Name::Structure => {
            if let Some(path) = &a.refit {
                return reanalyse_structure(path, &out);
            }
            let mut c =
                if a.quick { experiments::structure::Config::quick() } else { experiments::structure::Config::paper() };
            if a.wind == Wind::Dns {
                // Fig. 4b: R_s = π/5 in the 2π-periodic DNS box, N = 128.
                c.radius = std::f64::consts::PI / 5.0;
                c.box_size = std::f64::consts::TAU;
                // The optimum sat at the grid's smallest |h_X| = 1 here: extend the grid below it.
                if !a.quick {
                    c.abs_h_x = vec![0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
                }
            }
            apply(&mut c.common, &a);
            match a.wind {
                Wind::Synthetic => go(
                    &name,
                    &out,
                    c.runs(),
                    threads,
                    |x| experiments::structure::run(&c, x),
                    experiments::structure::plot,
                ),
                Wind::Dns => {
                    let state = a.state.as_ref().context("--wind dns needs --state FILE (stencil-sim dns spinup)")?;
                    let dns = crate::wind::dns::state_file::load(state, None)
                        .with_context(|| format!("loading {}", state.display()))?;
                    let evolution = if a.frozen { Evolution::Frozen } else { Evolution::Evolving };
                    let run = |x: &Context<'_>| experiments::structure::run_dns(&c, x, dns, evolution);
                    go(&name, &out, c.runs(), threads, run, experiments::structure::plot)
                }
            }
        }
        Name::DnsSpectrum => {
            let state = a.state.clone().context("dns-spectrum needs --state FILE (stencil-sim dns spinup)")?;
            let args = experiments::dns_spectrum::Args {
                state,
                out: out.clone(),
                samples: a.samples,
                interval: a.interval,
                k_lo: a.k_lo,
                k_hi: a.k_hi,
            };
            let summary = experiments::dns_spectrum::run(&args)?;
            println!("{}", serde_json::to_string_pretty(&summary)?);
            Ok(())
        }
        Name::Modes => {
            if let Some(path) = &a.refit {
                return refit_modes(path, &out, &a);
            }
            let mut c = if a.quick { experiments::modes::Config::quick() } else { experiments::modes::Config::paper() };
            apply(&mut c.common, &a);
            (c.fit_kc_rs, c.bootstrap) = (a.fit_kc_rs, a.bootstrap);
            go(&name, &out, c.runs(), threads, |x| experiments::modes::run(&c, x), experiments::modes::plot)
        }
        Name::Snapshots => {
            let mut c =
                if a.quick { experiments::snapshots::Config::quick() } else { experiments::snapshots::Config::paper() };
            apply(&mut c.common, &a);
            let c = experiments::snapshots::Config::sized(c.common.clone());
            go(&name, &out, c.runs(), threads, |x| experiments::snapshots::run(&c, x), experiments::snapshots::plot)
        }
    })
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
    go("modes", out, 0, 1, |_| Ok(summary), experiments::modes::plot)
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
    go("structure", out, 0, 1, |_| Ok(summary), experiments::structure::plot)
}
