//! Fig. 4a: the longitudinal structure function of the non-affine forces,
//! S_F(r) = ⟨((Fᵢ − Fⱼ)·r̂ᵢⱼ)²⟩ binned by the pair distance r = |rᵢⱼ| (Model B, R_s = 2, L = 40,
//! N = 128), beside the Eulerian S(r) = ⟨((U(x + r ê) − U(x))·ê)²⟩ of the same flows; and the
//! error ℰ = ⟨(1 − S_F r^(−2/3) / ⟨S_F r^(−2/3)⟩_r)²⟩_r (main text) against |h_X| at several γ.
//!
//! The wind comes from a [`WindFactory`], so another field (e.g. DNS) can be passed to
//! [`run_with`]. Samples are taken every `sample_every` steps in the second half of each run;
//! Eulerian samples use `eulerian_points` random base points (uniform in the swarm's window of
//! half-width 2 R_s around its centre) and random directions.

use std::path::{Path, PathBuf};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stencil::formation::Point;

use super::batch::{self, Batch};
use super::plot::{self, Chart, Series, Style};
use super::{
    centroid, dns_factory, dns_shared, fit_line, fly, fly_shared, synthetic_factory, Common, Context, ControllerSpec,
    ExperimentError, Flight, Run, SharedFlow, SwarmSpec, WindFactory,
};
use crate::plant::{Plant, PlantParams};
use crate::wind::dns::Evolution;
use crate::wind::{SyntheticParams, WindField};

// The fields are this experiment's published summary.json schema (docs/figures/*/summary.json):
// each experiment lists its ring's size and box itself, so that the file reads flat.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    pub box_size: f64,
    pub v0: f64,
    pub gammas: Vec<f64>,
    pub abs_h_x: Vec<f64>,
    pub bins: usize,
    pub sample_every: usize,
    pub eulerian_points: usize,
}

impl Config {
    pub fn paper() -> Self {
        Self {
            common: Common::paper(10),
            n_bots: 128,
            radius: 2.0,
            box_size: 40.0,
            v0: 1.0,
            gammas: vec![1.0, 5.0],
            abs_h_x: vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0],
            bins: 14,
            sample_every: 50,
            eulerian_points: 32,
        }
    }

    pub fn quick() -> Self {
        Self {
            // t = 20 (sampled over t ∈ [10, 20]): 3000 steps sat in the start-up transient.
            common: Common { ensembles: 4, steps: 20_000, ..Common::paper(4) },
            abs_h_x: vec![1.0, 5.0, 20.0, 100.0, 500.0],
            gammas: vec![1.0],
            ..Self::paper()
        }
    }

    pub fn runs(&self) -> u64 {
        (self.gammas.len() * self.abs_h_x.len() * self.common.ensembles) as u64
    }

    /// Log-spaced bin edges from the bots' spacing to the ring's diameter.
    pub fn edges(&self) -> Vec<f64> {
        let lo = 0.9 * std::f64::consts::TAU * self.radius / self.n_bots as f64;
        let hi = 2.0 * self.radius * 1.001;
        (0..=self.bins).map(|i| lo * (hi / lo).powf(i as f64 / self.bins as f64)).collect()
    }

    /// Whether each bin holds a chord 2R_s sin(πm/N) of the reference ring. A bin with none
    /// (e.g. one starting just above a chord) collects only pairs deformed away from their
    /// reference distance, whose force differences are much larger than the rest.
    pub fn chord_bins(&self) -> Vec<bool> {
        let e = self.edges();
        let chords: Vec<f64> = (1..=self.n_bots / 2)
            .map(|m| 2.0 * self.radius * (std::f64::consts::PI * m as f64 / self.n_bots as f64).sin())
            .collect();
        (0..self.bins).map(|i| chords.iter().any(|&c| c >= e[i] && c < e[i + 1])).collect()
    }
}

/// A binned structure function: (r, S(r)) at bins with samples.
pub type Profile = Vec<(f64, f64)>;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub gamma: f64,
    pub abs_h_x: f64,
    pub forces: Profile,
    /// ℰ of S_F against the 2/3 law.
    pub error: f64,
    /// Log-log slope of S_F(r).
    pub slope: f64,
    /// ℰ and slope over the bins holding a reference chord only ([`Config::chord_bins`]).
    pub error_chords: f64,
    pub slope_chords: f64,
    /// The amplitude readout S_F/(γ² S_U), averaged over the chord bins ([`amplitude_ratio`]).
    #[serde(default)]
    pub amplitude: f64,
}

/// How S_F/(γ² S_U) scales with |h_X| at one γ: log–log slope over the grid and the
/// coefficient κ of S_F/(γ² S_U) = κ |h_X|/γ (geometric mean over the cells).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Amplitude {
    pub gamma: f64,
    pub slope_vs_abs_hx: f64,
    pub kappa: f64,
}

/// S_F(r)/(γ² S_U(r)) averaged over the bins both profiles share (the force–flow amplitude
/// ratio; for a ring that cancelled the flow's non-affine part exactly, F = −γU_na, it is 1).
pub fn amplitude_ratio(forces: &Profile, eulerian: &Profile, gamma: f64) -> f64 {
    let r: Vec<f64> = forces
        .iter()
        .filter_map(|(rf, sf)| eulerian.iter().find(|(re, _)| (re - rf).abs() < 1e-9 * rf.abs()).map(|e| sf / e.1))
        .filter(|v| v.is_finite())
        .collect();
    r.iter().sum::<f64>() / r.len().max(1) as f64 / (gamma * gamma)
}

/// The per-γ scaling of the amplitude ratio with |h_X|.
fn amplitudes(cells: &[Cell], gammas: &[f64]) -> Vec<Amplitude> {
    gammas
        .iter()
        .map(|&gamma| {
            let c: Vec<&Cell> = cells.iter().filter(|c| c.gamma == gamma && c.amplitude > 0.0).collect();
            let (x, y): (Vec<f64>, Vec<f64>) = c.iter().map(|c| (c.abs_h_x.ln(), c.amplitude.ln())).unzip();
            let ln_k = c.iter().map(|c| (c.amplitude * gamma / c.abs_h_x).ln()).sum::<f64>() / c.len().max(1) as f64;
            let slope = if x.len() >= 2 { fit_line(&x, &y).slope } else { f64::NAN };
            Amplitude { gamma, slope_vs_abs_hx: slope, kappa: ln_k.exp() }
        })
        .collect()
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Best {
    pub gamma: f64,
    pub best_abs_hx: f64,
    pub error: f64,
    pub slope_forces: f64,
    /// The same choice by ℰ over the chord bins.
    pub best_abs_hx_chords: f64,
    pub error_chords: f64,
    pub slope_chords: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub wind: String,
    pub eulerian: Profile,
    pub slope_eulerian: f64,
    /// ℰ of the Eulerian S(r) itself (how close the flow is to the 2/3 law on these bins).
    pub error_eulerian: f64,
    /// Centres of the bins without a reference chord (left out of `*_chords`).
    pub chordless_bins: Vec<f64>,
    pub slope_eulerian_chords: f64,
    pub error_eulerian_chords: f64,
    /// Per γ: how S_F/(γ² S_U) scales with |h_X|.
    #[serde(default)]
    pub amplitudes: Vec<Amplitude>,
    pub cells: Vec<Cell>,
    pub best: Vec<Best>,
    /// Slope of S_F at the overall best (γ, |h_X|).
    pub slope_forces: f64,
    pub best_abs_hx: f64,
}

/// ℰ = ⟨(1 − S r^(−2/3) / ⟨S r^(−2/3)⟩_r)²⟩_r.
pub fn two_thirds_error(p: &Profile) -> f64 {
    let c: Vec<f64> = p.iter().map(|(r, s)| s * r.powf(-2.0 / 3.0)).collect();
    let m = c.iter().sum::<f64>() / c.len().max(1) as f64;
    c.iter().map(|v| (1.0 - v / m).powi(2)).sum::<f64>() / c.len().max(1) as f64
}

pub(super) fn loglog_slope(p: &Profile) -> f64 {
    let (x, y): (Vec<f64>, Vec<f64>) = p.iter().filter(|q| q.1 > 0.0).map(|(r, s)| (r.ln(), s.ln())).unzip();
    fit_line(&x, &y).slope
}

/// The profile's points in bins marked true (profiles list only bins with samples).
fn select(p: &Profile, edges: &[f64], keep: &[bool]) -> Profile {
    p.iter().filter(|(r, _)| bin_of(edges, *r).is_some_and(|k| keep[k])).copied().collect()
}

pub(super) fn bin_of(edges: &[f64], d: f64) -> Option<usize> {
    if d < edges[0] || d >= edges[edges.len() - 1] {
        return None;
    }
    Some(edges.partition_point(|&e| e <= d) - 1)
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub(super) struct Sums {
    pub(super) s: Vec<f64>,
    pub(super) n: Vec<u64>,
}

impl Sums {
    pub(super) fn new(b: usize) -> Self {
        Self { s: vec![0.0; b], n: vec![0; b] }
    }
    pub(super) fn add(&mut self, o: &Sums) {
        self.s.iter_mut().zip(&o.s).for_each(|(a, b)| *a += b);
        self.n.iter_mut().zip(&o.n).for_each(|(a, b)| *a += b);
    }
    pub(super) fn profile(&self, edges: &[f64]) -> Profile {
        (0..self.s.len())
            .filter(|&i| self.n[i] > 0)
            .map(|i| ((edges[i] * edges[i + 1]).sqrt(), self.s[i] / self.n[i] as f64))
            .collect()
    }
}

/// The synthetic-wind experiment.
pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    run_with(cfg, ctx, &synthetic_factory(&synthetic_wind(cfg)), cfg.common.n_modes, "synthetic")
}

/// The synthetic field of the experiment's V₀, box and modes.
pub fn synthetic_wind(cfg: &Config) -> SyntheticParams {
    cfg.common.synthetic(cfg.v0, cfg.box_size)
}

/// What one run samples: S_F from its bots' forces, S_U at random Eulerian chords near it.
pub(super) struct Sampler<'a> {
    cfg: &'a Config,
    edges: &'a [f64],
    centres: Vec<f64>,
    rng: ChaCha8Rng,
    pub(super) sf: Sums,
    pub(super) se: Sums,
    base: Vec<Point<2>>,
    probe: Vec<Point<2>>,
    u0: Vec<Point<2>>,
    u1: Vec<Point<2>>,
    /// Wind evaluations beyond the bots' own (for the meter).
    extra: u64,
}

impl<'a> Sampler<'a> {
    pub(super) fn new(cfg: &'a Config, edges: &'a [f64], realisation: u64) -> Self {
        let b = cfg.bins;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.common.seed ^ 0x5eed);
        rng.set_stream(realisation);
        Self {
            cfg,
            edges,
            centres: (0..b).map(|i| (edges[i] * edges[i + 1]).sqrt()).collect(),
            rng,
            sf: Sums::new(b),
            se: Sums::new(b),
            base: vec![Point::<2>::zeros(); 1],
            probe: vec![Point::<2>::zeros(); b],
            u0: vec![Point::<2>::zeros(); 1],
            u1: vec![Point::<2>::zeros(); b],
            extra: 0,
        }
    }

    /// After step `s`: samples in the second half, every `sample_every` steps.
    pub(super) fn observe(&mut self, s: usize, p: &Plant, w: &dyn WindField) {
        let (cfg, edges) = (self.cfg, self.edges);
        if 2 * s <= cfg.common.steps || s % cfg.sample_every != 0 {
            return;
        }
        let (x, f) = (p.positions(), p.forces());
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                let d = x[i] - x[j];
                let len = d.norm();
                if let Some(k) = bin_of(edges, len) {
                    self.sf.s[k] += ((f[i] - f[j]).dot(&d) / len).powi(2);
                    self.sf.n[k] += 1;
                }
            }
        }
        let cm = centroid(x);
        for _ in 0..cfg.eulerian_points {
            let hw = 2.0 * cfg.radius;
            self.base[0] = cm + Point::<2>::new(self.rng.random_range(-hw..hw), self.rng.random_range(-hw..hw));
            let th: f64 = self.rng.random_range(0.0..std::f64::consts::TAU);
            let e = Point::<2>::new(th.cos(), th.sin());
            for (q, &rc) in self.probe.iter_mut().zip(&self.centres) {
                *q = self.base[0] + e * rc;
            }
            w.velocity(&self.base, &mut self.u0);
            w.velocity(&self.probe, &mut self.u1);
            for (k, u) in self.u1.iter().enumerate() {
                self.se.s[k] += (u - self.u0[0]).dot(&e).powi(2);
                self.se.n[k] += 1;
            }
            self.extra += (1 + cfg.bins) as u64;
        }
    }
}

/// The (γ index, |h_X| index, realisation) of every run, and what it flies.
pub(super) fn runs_of(cfg: &Config) -> Vec<(usize, usize, Run)> {
    let c = &cfg.common;
    (0..cfg.gammas.len())
        .flat_map(|g| (0..cfg.abs_h_x.len()).flat_map(move |h| (0..c.ensembles as u64).map(move |r| (g, h, r))))
        .map(|(g, h, realisation)| {
            let swarm = SwarmSpec {
                n_bots: cfg.n_bots,
                radius: cfg.radius,
                controller: ControllerSpec::Rigid { h_x: -cfg.abs_h_x[h] },
            };
            let plant = PlantParams { dt: c.dt, gamma: cfg.gammas[g], ..Default::default() };
            (g, h, Run { swarm, plant, realisation })
        })
        .collect()
}

/// Fig. 4b: the experiment in the DNS flow `dns` (unit r.m.s. velocity, a random offset in the
/// periodic box per realisation). Evolving: one solver shared by all runs in lock step
/// ([`fly_shared`]); frozen: each run drifts through the snapshot.
pub fn run_dns(
    cfg: &Config,
    ctx: &Context<'_>,
    dns: crate::wind::dns::Dns,
    evolution: Evolution,
) -> Result<Summary, ExperimentError> {
    match evolution {
        Evolution::Frozen => run_with(cfg, ctx, &dns_factory(dns, evolution, cfg.common.seed), 0, "dns (frozen)"),
        Evolution::Evolving => run_shared(cfg, ctx, dns_shared(dns, cfg.common.seed), 0, "dns (evolving)"),
    }
}

/// The experiment with every run in one shared, evolving flow (`modes` only feeds the meter).
pub fn run_shared(
    cfg: &Config,
    ctx: &Context<'_>,
    flow: SharedFlow,
    modes: usize,
    wind_name: &str,
) -> Result<Summary, ExperimentError> {
    let all: Vec<usize> = (0..runs_of(cfg).len()).collect();
    let outcomes = run_shared_jobs(cfg, ctx, flow, modes, &all)?;
    summarise(cfg, wind_name, outcomes.into_iter().map(|o| o.1).collect())
}

/// The runs `jobs` (indices as in [`Sweep`]) flown together in one shared, evolving flow: a
/// shard of the evolving experiment flies its own runs in its own copy of the (deterministic)
/// flow, so the shards' outcomes are the whole run's.
pub fn run_shared_jobs(
    cfg: &Config,
    ctx: &Context<'_>,
    mut flow: SharedFlow,
    modes: usize,
    jobs: &[usize],
) -> Result<Vec<(usize, Outcome)>, ExperimentError> {
    let edges = cfg.edges();
    let all = runs_of(cfg);
    let runs: Vec<Run> = jobs.iter().map(|&j| all[j].2.clone()).collect();
    let mut samplers: Vec<Sampler<'_>> = runs.iter().map(|r| Sampler::new(cfg, &edges, r.realisation)).collect();
    fly_shared(&runs, &mut flow, cfg.common.steps, modes, ctx.meter, &mut samplers, |o, s, p, w| o.observe(s, p, w))?;
    (ctx.progress)(runs.len() as u64);
    Ok(jobs
        .iter()
        .zip(samplers)
        .map(|(&j, o)| {
            ctx.meter.add(o.extra * modes as u64);
            (j, Outcome { forces: o.sf, eulerian: o.se })
        })
        .collect())
}

/// The experiment in any wind (`modes` only feeds the mode-evaluation meter).
pub fn run_with(
    cfg: &Config,
    ctx: &Context<'_>,
    wind: &WindFactory<'_>,
    modes: usize,
    wind_name: &str,
) -> Result<Summary, ExperimentError> {
    batch::run_all(&Sweep { cfg, wind, modes, wind_name }, ctx)
}

/// The experiment in one wind, as a batch: job j is realisation j mod E of the (γ, |h_X|) cell
/// j div E (cells γ-major), E realisations — the order of [`runs_of`].
pub struct Sweep<'a> {
    pub cfg: &'a Config,
    pub wind: &'a WindFactory<'a>,
    pub modes: usize,
    pub wind_name: &'a str,
}

/// One realisation's sums of the forces' and the flow's structure functions.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Outcome {
    forces: Sums,
    eulerian: Sums,
}

impl Batch for Sweep<'_> {
    type Outcome = Outcome;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.cfg.gammas.len() * self.cfg.abs_h_x.len() * self.cfg.common.ensembles
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<Outcome, ExperimentError> {
        let Sweep { cfg, wind, modes, .. } = *self;
        let edges = cfg.edges();
        let run = runs_of(cfg).swap_remove(j).2;
        let mut o = Sampler::new(cfg, &edges, run.realisation);
        let flight = Flight { swarm: &run.swarm, plant: &run.plant, wind, steps: cfg.common.steps, modes };
        fly(flight, run.realisation, ctx.meter, |s, p, w| o.observe(s, p, w))?;
        ctx.meter.add(o.extra * modes as u64);
        (ctx.progress)(1);
        Ok(Outcome { forces: o.sf, eulerian: o.se })
    }

    fn summarise(&self, outcomes: Vec<Outcome>) -> Result<Summary, ExperimentError> {
        summarise(self.cfg, self.wind_name, outcomes)
    }
}

/// Profiles, ℰ, slopes and the best |h_X| per γ from the runs' sums, in job order ([`Sweep`]).
pub fn summarise(cfg: &Config, wind_name: &str, res: Vec<Outcome>) -> Result<Summary, ExperimentError> {
    let (edges, b, e) = (cfg.edges(), cfg.bins, cfg.common.ensembles);
    let mut eul = Sums::new(b);
    res.iter().for_each(|r| eul.add(&r.eulerian));
    let eulerian = eul.profile(&edges);
    let chords = cfg.chord_bins();
    let eulerian_chords = select(&eulerian, &edges, &chords);
    let mut cells = Vec::new();
    for (g, &gamma) in cfg.gammas.iter().enumerate() {
        for (h, &abs_h_x) in cfg.abs_h_x.iter().enumerate() {
            let mut sf = Sums::new(b);
            let cell = (g * cfg.abs_h_x.len() + h) * e;
            res[cell..cell + e].iter().for_each(|r| sf.add(&r.forces));
            let forces = sf.profile(&edges);
            let kept = select(&forces, &edges, &chords);
            cells.push(Cell {
                gamma,
                abs_h_x,
                error: two_thirds_error(&forces),
                slope: loglog_slope(&forces),
                error_chords: two_thirds_error(&kept),
                slope_chords: loglog_slope(&kept),
                amplitude: amplitude_ratio(&kept, &eulerian_chords, gamma),
                forces,
            });
        }
    }
    let best: Vec<Best> = cfg
        .gammas
        .iter()
        .filter_map(|&gamma| {
            let of = || cells.iter().filter(|c| c.gamma == gamma);
            let a = of().min_by(|a, b| a.error.total_cmp(&b.error))?;
            let b = of().min_by(|a, b| a.error_chords.total_cmp(&b.error_chords))?;
            Some(Best {
                gamma,
                best_abs_hx: a.abs_h_x,
                error: a.error,
                slope_forces: a.slope,
                best_abs_hx_chords: b.abs_h_x,
                error_chords: b.error_chords,
                slope_chords: b.slope_chords,
            })
        })
        .collect();
    let overall = best.iter().min_by(|a, b| a.error.total_cmp(&b.error)).cloned();
    Ok(Summary {
        config: cfg.clone(),
        wind: wind_name.into(),
        slope_eulerian: loglog_slope(&eulerian),
        error_eulerian: two_thirds_error(&eulerian),
        chordless_bins: (0..b).filter(|&i| !chords[i]).map(|i| (edges[i] * edges[i + 1]).sqrt()).collect(),
        slope_eulerian_chords: loglog_slope(&eulerian_chords),
        error_eulerian_chords: two_thirds_error(&eulerian_chords),
        amplitudes: amplitudes(&cells, &cfg.gammas),
        eulerian,
        slope_forces: overall.as_ref().map_or(f64::NAN, |b| b.slope_forces),
        best_abs_hx: overall.as_ref().map_or(f64::NAN, |b| b.best_abs_hx),
        cells,
        best,
    })
}

/// Recomputes the amplitude readout of a stored run from its profiles (no flights).
pub fn reanalyse(old: &Summary) -> Summary {
    let chords = old.config.chord_bins();
    let edges = old.config.edges();
    let eul = select(&old.eulerian, &edges, &chords);
    let mut s = old.clone();
    for c in &mut s.cells {
        c.amplitude = amplitude_ratio(&select(&c.forces, &edges, &chords), &eul, c.gamma);
    }
    s.amplitudes = amplitudes(&s.cells, &s.config.gammas);
    s
}

/// The amplitude readout S_F/(γ² S_U) against |h_X|, one series per γ, log–log.
fn amplitude_chart(summary: &Summary) -> Chart {
    let series = summary
        .amplitudes
        .iter()
        .map(|a| Series {
            label: format!("gamma = {}: slope {:.2}, kappa {:.3}", a.gamma, a.slope_vs_abs_hx, a.kappa),
            points: summary.cells.iter().filter(|c| c.gamma == a.gamma).map(|c| (c.abs_h_x, c.amplitude)).collect(),
            style: Style::LineAndPoints,
        })
        .collect();
    Chart {
        title: format!("{} flow: force / flow amplitude S_F/(gamma^2 S_U), chord bins", summary.wind),
        x_label: "|h_X| (dimensionless)".into(),
        y_label: "S_F / (gamma^2 S_U) (dimensionless)".into(),
        series,
        log_x: true,
        log_y: true,
    }
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let log = |p: &Profile| p.iter().filter(|q| q.1 > 0.0).map(|(r, s)| (r.log10(), s.log10())).collect::<Vec<_>>();
    // Eulerian curve shifted to meet the best force curve at its first bin (shapes compared).
    let mut series = Vec::new();
    for b in &summary.best {
        if let Some(cell) = summary.cells.iter().find(|c| c.gamma == b.gamma && c.abs_h_x == b.best_abs_hx) {
            series.push(Series {
                label: format!("S_F, gamma {} |h_X| {}", b.gamma, b.best_abs_hx),
                points: log(&cell.forces),
                style: Style::Points,
            });
        }
    }
    // Eulerian curve shifted (mean log offset) onto the best force curve: shapes are compared.
    let mut e = log(&summary.eulerian);
    if let Some(first) = series.first() {
        let offsets: Vec<f64> = first
            .points
            .iter()
            .filter_map(|p| e.iter().find(|q| (q.0 - p.0).abs() < 1e-9).map(|q| p.1 - q.1))
            .collect();
        let shift = offsets.iter().sum::<f64>() / offsets.len().max(1) as f64;
        e.iter_mut().for_each(|p| p.1 += shift);
    }
    if let (Some(a), Some(b)) = (e.first().copied(), e.last().copied()) {
        let mid = (a.1 + b.1) / 2.0 - (a.0 + b.0) / 3.0;
        series.push(Series {
            label: "r^(2/3)".into(),
            points: vec![(a.0, mid + 2.0 / 3.0 * a.0), (b.0, mid + 2.0 / 3.0 * b.0)],
            style: Style::Line,
        });
    }
    series.push(Series { label: "Eulerian S(r), shifted".into(), points: e, style: Style::Line });
    // Built in log10 space; drawn on log axes labelled in r and S.
    series.iter_mut().for_each(|s| s.points.iter_mut().for_each(|p| *p = (10f64.powf(p.0), 10f64.powf(p.1))));
    let stem = out.join("structure");
    plot::chart(
        &stem,
        &Chart {
            title: format!(
                "Model B: S_F(r) vs Eulerian (slopes {:.3} / {:.3})",
                summary.slope_forces, summary.slope_eulerian
            ),
            x_label: "pair distance r (dimensionless: R_s = 2 in Fig. 4a, pi/5 of a 2 pi box in Fig. 4b)".into(),
            y_label: "S(r) (dimensionless)".into(),
            series,
            log_x: true,
            log_y: true,
        },
    )?;
    let err: Vec<Series> = summary
        .config
        .gammas
        .iter()
        .map(|&g| Series {
            label: format!("gamma = {g}"),
            points: summary.cells.iter().filter(|c| c.gamma == g).map(|c| (c.abs_h_x, c.error)).collect(),
            style: Style::LineAndPoints,
        })
        .collect();
    let stem_e = out.join("structure_error");
    plot::chart(
        &stem_e,
        &Chart {
            title: "Fig. 4 inset: shape error E vs |h_X|".into(),
            x_label: "|h_X| (dimensionless)".into(),
            y_label: "E (dimensionless)".into(),
            series: err,
            log_x: true,
            log_y: true,
        },
    )?;
    let stem_a = out.join("structure_amplitude");
    plot::chart(&stem_a, &amplitude_chart(summary))?;
    Ok(vec![stem.with_extension("png"), stem_e.with_extension("png"), stem_a.with_extension("png")])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiments::Meter;

    /// Flying every run in lock step through one shared field is the same computation as
    /// flying each run alone through its own copy of that field: identical summaries.
    #[test]
    fn lock_step_flights_in_a_shared_field_equal_separate_flights() {
        use crate::experiments::{synthetic_centred, SharedFlow};
        use crate::wind::{Shifted, Synthetic};
        let cfg = Config {
            common: Common { ensembles: 2, steps: 400, n_modes: 50, ..Common::paper(2) },
            n_bots: 16,
            radius: 1.0,
            box_size: 20.0,
            gammas: vec![1.0, 3.0],
            abs_h_x: vec![2.0, 8.0],
            bins: 6,
            sample_every: 20,
            eulerian_points: 4,
            ..Config::paper()
        };
        let p = synthetic_centred(&SyntheticParams { n_modes: 50, zeta: 20.0, ..Default::default() });
        let offset = |r: u64| Point::<2>::new(0.3 * r as f64, -0.7 * r as f64);
        let factory = |r: u64| -> Result<Box<dyn WindField>, ExperimentError> {
            let inner = Box::new(Synthetic::new(&p, 0)?);
            Ok(Box::new(Shifted { inner, offset: offset(r) }))
        };
        let meter = Meter::default();
        let separate = run_with(&cfg, &Context::silent(&meter), &factory, 50, "synthetic").unwrap();
        let shared = SharedFlow { field: Box::new(Synthetic::new(&p, 0).unwrap()), offset: Box::new(offset) };
        let meter2 = Meter::default();
        let together = run_shared(&cfg, &Context::silent(&meter2), shared, 50, "synthetic").unwrap();
        assert_eq!(separate, together);
        assert_eq!(meter.total(), meter2.total());
        assert!(separate.cells.iter().all(|c| c.forces.len() >= 3), "the runs sampled something");
    }

    /// The evolving DNS: one solver shared by all runs gives the flights that each run's own
    /// evolving copy gives (the flow does not depend on the swarms).
    #[test]
    fn one_shared_evolving_dns_equals_one_solver_per_run() {
        use crate::wind::dns::{Dns, DnsParams};
        let mut dns = Dns::new(DnsParams { n: 32, k_inj: 8.0, nu_hyper: 1e-16, ..DnsParams::seed_paper() }).unwrap();
        dns.set_random_spectrum(2, 1.0, 10.0, -5.0 / 3.0, 1e-2);
        let cfg = Config {
            common: Common { ensembles: 2, steps: 300, ..Common::paper(2) },
            n_bots: 16,
            radius: std::f64::consts::PI / 5.0,
            box_size: std::f64::consts::TAU,
            gammas: vec![1.0],
            abs_h_x: vec![1.0, 4.0],
            bins: 6,
            sample_every: 10,
            eulerian_points: 4,
            ..Config::paper()
        };
        let factory = dns_factory(dns.clone(), Evolution::Evolving, cfg.common.seed);
        let separate = run_with(&cfg, &Context::silent(&Meter::default()), &factory, 0, "dns").unwrap();
        let shared = run_shared(&cfg, &Context::silent(&Meter::default()), dns_shared(dns, 1), 0, "dns").unwrap();
        assert_eq!(separate, shared);
    }

    #[test]
    fn the_amplitude_ratio_averages_shared_bins_over_gamma_squared() {
        let f = vec![(0.1, 8.0), (0.2, 12.0), (0.4, 1.0)];
        let e = vec![(0.1, 1.0), (0.2, 2.0)];
        assert!((amplitude_ratio(&f, &e, 2.0) - (8.0 + 6.0) / 2.0 / 4.0).abs() < 1e-12);
    }

    /// A weakly held ring (relaxation time γ/|h_X| longer than the flow's at the ring) feels
    /// forces S_F ≈ κ γ |h_X| S_U: the ratio grows ∝ |h_X| and depends on |h_X|/γ only.
    #[test]
    fn weak_control_forces_read_the_flow_amplitude_as_abs_hx_over_gamma() {
        let cfg = Config {
            common: Common { ensembles: 2, steps: 20_000, n_modes: 200, ..Common::paper(2) },
            n_bots: 32,
            radius: 1.0,
            box_size: 20.0,
            gammas: vec![1.0, 2.0],
            abs_h_x: vec![1.0, 2.0, 4.0],
            bins: 8,
            ..Config::paper()
        };
        let s = run(&cfg, &Context::silent(&Meter::default())).unwrap();
        let a = |g: f64, h: f64| s.cells.iter().find(|c| c.gamma == g && c.abs_h_x == h).unwrap().amplitude;
        let r = a(1.0, 4.0) / a(1.0, 1.0);
        assert!((2.8..5.5).contains(&r), "×4 in |h_X| gives ×{r}");
        let same = a(2.0, 2.0) / a(1.0, 1.0);
        assert!((0.75..1.33).contains(&same), "|h_X|/γ = 1 at γ = 1 and 2: ratio {same}");
        assert!(s.amplitudes.iter().all(|x| (0.7..1.3).contains(&x.slope_vs_abs_hx)), "{:?}", s.amplitudes);
    }
}
