//! Fig. S6: the power of the non-affine forces, Fᵢ·vᵢ, averaged over realisations at each time
//! and histogrammed over bots and the steady half of the run; the swarm's kinetic energy (inset).
//!
//! The seed says only "each power term at any given time is averaged over 200 ensembles and then
//! the histogram is obtained of this time series". Three readings of "power term" are reported
//! ([`Norm`]): per bot (Fᵢ·vᵢ, histogrammed over bots and time, the figure), the swarm total
//! Σᵢ Fᵢ·vᵢ and the swarm mean (1/N) Σᵢ Fᵢ·vᵢ (histogrammed over time). The std of an ensemble
//! mean falls as 1/√(realisations), so each is also given at several realisation counts
//! (the first `count` realisations), to compare with the seed at its own count.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::batch::{self, Batch};
use super::plot::{self, Chart, Series, Style};
use super::{fly, mean_std, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, SwarmSpec};
use crate::plant::PlantParams;
use crate::wind::synthetic::PhaseMode;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub name: String,
    pub controller: ControllerSpec,
    pub v0: f64,
    pub gamma: f64,
    /// The seed's (mean, std) of the histogram, for comparison.
    pub seed_mean_std: (f64, f64),
}

// The fields are this experiment's published summary.json schema (docs/figures/*/summary.json):
// each experiment lists its ring's size and box itself, so that the file reads flat.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    pub box_size: f64,
    pub bins: usize,
    pub cases: Vec<Case>,
    /// Realisation counts at which the stds are also reported (capped at `ensembles`).
    #[serde(default)]
    pub counts: Vec<usize>,
}

impl Config {
    /// The seed's: A h_X = −1000, V₀ = 0.1, γ = 1; B h_X = −2, V₀ = 1, γ = 1; 200 realisations.
    pub fn paper() -> Self {
        let cases = vec![
            Case {
                name: "A".into(),
                controller: ControllerSpec::Floppy { h_x: -1000.0 },
                v0: 0.1,
                gamma: 1.0,
                seed_mean_std: (-0.24e-3, 0.2963e-3),
            },
            Case {
                name: "B".into(),
                controller: ControllerSpec::Rigid { h_x: -2.0 },
                v0: 1.0,
                gamma: 1.0,
                seed_mean_std: (-0.0013, 0.14),
            },
        ];
        let counts = vec![10, 20, 50, 100, 200];
        Self { common: Common::paper(200), n_bots: 32, radius: 1.0, box_size: 20.0, bins: 60, cases, counts }
    }

    pub fn quick() -> Self {
        // A stationary protocol: the literal field's kinetic energy is still falling at t = 20
        // (−65 % from the 3rd to the 4th quarter), the accumulated phase's is steady. t = 20
        // (histogram over t ∈ [10, 20]); 32 realisations show the 1/√count fall.
        let common = Common { ensembles: 32, steps: 20_000, phase: PhaseMode::Accumulated, ..Common::paper(32) };
        Self { common, counts: vec![4, 8, 16, 32], ..Self::paper() }
    }

    /// The counts in increasing order, capped at `ensembles`, always ending at `ensembles`.
    fn count_steps(&self) -> Vec<usize> {
        let e = self.common.ensembles;
        let mut c: Vec<usize> = self.counts.iter().copied().filter(|&c| c > 0 && c < e).collect();
        c.sort_unstable();
        c.dedup();
        c.push(e);
        c
    }

    pub fn runs(&self) -> u64 {
        (self.cases.len() * self.common.ensembles) as u64
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    pub case: Case,
    /// Mean and standard deviation of the histogrammed ensemble-averaged Fᵢ·vᵢ.
    pub mean: f64,
    pub std: f64,
    /// Histogram: bin centres and normalised densities.
    pub histogram: Vec<(f64, f64)>,
    /// Ensemble-mean total kinetic energy Σ½mv² at sampled times (t, KE).
    pub kinetic_energy: Vec<(f64, f64)>,
    /// Mean KE over the second half, and its relative change between the third and fourth
    /// quarters (a steady state has ≈ 0).
    pub ke_steady: f64,
    pub ke_drift: f64,
    /// (mean, std) of the three normalisations at each realisation count.
    #[serde(default)]
    pub by_count: Vec<CountStats>,
}

/// Which "power term" is averaged over realisations before the histogram (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Norm {
    /// Per bot Fᵢ·vᵢ, over bots and the second half (the histogram's).
    pub per_bot: (f64, f64),
    /// Σᵢ Fᵢ·vᵢ over the second half.
    pub swarm_total: (f64, f64),
    /// (1/N) Σᵢ Fᵢ·vᵢ over the second half.
    pub swarm_mean: (f64, f64),
}

/// The normalisations' (mean, std) when only the first `count` realisations are averaged.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CountStats {
    pub count: usize,
    pub stats: Norm,
}

/// (mean, std) of the three normalisations of an ensemble-mean power array (steps × bots).
pub fn norms(mean_power: &[f64], n_bots: usize) -> Norm {
    let totals: Vec<f64> = mean_power.chunks(n_bots).map(|r| r.iter().sum()).collect();
    let means: Vec<f64> = totals.iter().map(|t| t / n_bots as f64).collect();
    Norm { per_bot: mean_std(mean_power), swarm_total: mean_std(&totals), swarm_mean: mean_std(&means) }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub cases: Vec<CaseResult>,
}

/// Sums over a block of realisations of Fᵢ·vᵢ over the second half (steps × bots) and of the
/// kinetic energy (every step).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Acc {
    power: Vec<f64>,
    ke: Vec<f64>,
}

impl Acc {
    fn add(&mut self, b: &Acc) {
        self.power.iter_mut().zip(&b.power).for_each(|(x, y)| *x += y);
        self.ke.iter_mut().zip(&b.ke).for_each(|(x, y)| *x += y);
    }
}

/// Realisations per job at most: a job sums its block in realisation order, so that the sums
/// (and the summary) do not depend on how the jobs were scheduled or sharded.
const BLOCK: usize = 25;

impl Config {
    /// The jobs: (case, first realisation, end) blocks that never straddle a reported count.
    fn blocks(&self) -> Vec<(usize, usize, usize)> {
        let mut jobs = Vec::new();
        for case in 0..self.cases.len() {
            let mut start = 0;
            for end in self.count_steps() {
                for a in (start..end).step_by(BLOCK) {
                    jobs.push((case, a, (a + BLOCK).min(end)));
                }
                start = end;
            }
        }
        jobs
    }
}

/// Job j is a block of one case's realisations ([`BLOCK`] at most); its outcome their sums.
impl Batch for Config {
    type Outcome = Acc;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.blocks().len()
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<Acc, ExperimentError> {
        let (c, n) = (&self.common, self.n_bots);
        let (case, start, end) = self.blocks()[j];
        let case = &self.cases[case];
        let wind = c.synthetic(case.v0, self.box_size);
        let factory = synthetic_factory(&wind);
        let swarm = SwarmSpec { n_bots: n, radius: self.radius, controller: case.controller };
        let plant = PlantParams { dt: c.dt, gamma: case.gamma, ..Default::default() };
        let flight = Flight { swarm: &swarm, plant: &plant, wind: &factory, steps: c.steps, modes: c.n_modes };
        let half = c.steps / 2;
        let mut acc = Acc { power: vec![0.0; n * (c.steps - half)], ke: vec![0.0; c.steps] };
        for r in start..end {
            fly(flight, r as u64, ctx.meter, |s, p, _| {
                if s > half {
                    let row = &mut acc.power[(s - 1 - half) * n..(s - half) * n];
                    row.iter_mut().zip(p.power()).for_each(|(a, pw)| *a += pw);
                }
                acc.ke[s - 1] += p.kinetic_energy();
            })?;
            (ctx.progress)(1);
        }
        Ok(acc)
    }

    fn summarise(&self, outcomes: Vec<Acc>) -> Result<Summary, ExperimentError> {
        let (c, n) = (&self.common, self.n_bots);
        let blocks = self.blocks();
        let mut out = Vec::new();
        for (i, case) in self.cases.iter().enumerate() {
            let half = c.steps / 2;
            let mut acc = Acc { power: vec![0.0; n * (c.steps - half)], ke: vec![0.0; c.steps] };
            let mut by_count = Vec::new();
            let counts = self.count_steps();
            for (&(_, _, end), part) in blocks.iter().zip(&outcomes).filter(|(b, _)| b.0 == i) {
                acc.add(part);
                if counts.contains(&end) {
                    let mean: Vec<f64> = acc.power.iter().map(|v| v / end as f64).collect();
                    by_count.push(CountStats { count: end, stats: norms(&mean, n) });
                }
            }
            out.push(case_result(self, case, &acc, by_count));
        }
        Ok(Summary { config: self.clone(), cases: out })
    }
}

/// A case's result from its sums over all realisations.
fn case_result(cfg: &Config, case: &Case, acc: &Acc, by_count: Vec<CountStats>) -> CaseResult {
    let c = &cfg.common;
    let half = c.steps / 2;
    let e = c.ensembles as f64;
    let values: Vec<f64> = acc.power.iter().map(|v| v / e).collect();
    let (mean, std) = mean_std(&values);
    let ke: Vec<f64> = acc.ke.iter().map(|v| v / e).collect();
    let q = |a: usize, b: usize| ke[a..b].iter().sum::<f64>() / (b - a).max(1) as f64;
    let (q3, q4) = (q(half, 3 * c.steps / 4), q(3 * c.steps / 4, c.steps));
    let every = (c.steps / 500).max(1);
    CaseResult {
        case: case.clone(),
        mean,
        std,
        histogram: histogram(&values, cfg.bins),
        kinetic_energy: ke.iter().enumerate().step_by(every).map(|(i, k)| ((i + 1) as f64 * c.dt, *k)).collect(),
        ke_steady: q(half, c.steps),
        ke_drift: (q4 - q3) / q3.abs().max(1e-300),
        by_count,
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    batch::run_all(cfg, ctx)
}

/// Normalised histogram (density integrates to 1) over [min, max] in `bins` bins.
pub fn histogram(v: &[f64], bins: usize) -> Vec<(f64, f64)> {
    let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if v.is_empty() || hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return vec![(lo, 1.0)];
    }
    let w = (hi - lo) / bins as f64;
    let mut h = vec![0usize; bins];
    for &x in v {
        h[(((x - lo) / w) as usize).min(bins - 1)] += 1;
    }
    h.iter().enumerate().map(|(i, &c)| (lo + (i as f64 + 0.5) * w, c as f64 / (v.len() as f64 * w))).collect()
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut files = Vec::new();
    for r in &summary.cases {
        let tag = r.case.name.to_lowercase();
        let label = r.case.controller.label();
        let stem = out.join(format!("power_{tag}"));
        let title = format!("Fig. S6, {label}: histogram (mean {:.3e}, std {:.3e})", r.mean, r.std);
        let series = vec![Series {
            label: "per bot, second half".into(),
            points: r.histogram.clone(),
            style: Style::LineAndPoints,
        }];
        let x_label =
            format!("F_i . v_i averaged over {} realisations (dimensionless)", summary.config.common.ensembles);
        plot::chart(
            &stem,
            &Chart {
                title,
                x_label,
                y_label: "probability density (dimensionless)".into(),
                series,
                ..Default::default()
            },
        )?;
        files.push(stem.with_extension("png"));
        let stem = out.join(format!("power_{tag}_kinetic"));
        let series =
            vec![Series { label: "ensemble mean".into(), points: r.kinetic_energy.clone(), style: Style::Line }];
        let title = format!("Fig. S6 inset, {label}: kinetic energy");
        let (x_label, y_label) = ("t (dimensionless)".into(), "sum_i m v_i^2 / 2 (dimensionless)".into());
        plot::chart(&stem, &Chart { title, x_label, y_label, series, log_y: true, ..Default::default() })?;
        files.push(stem.with_extension("png"));
        if r.by_count.len() > 1 {
            let stem = out.join(format!("power_{tag}_std"));
            plot::chart(&stem, &std_chart(r))?;
            files.push(stem.with_extension("png"));
        }
    }
    Ok(files)
}

/// The std of each normalisation against the realisation count, with the seed's std at 200.
fn std_chart(r: &CaseResult) -> Chart {
    let pick = |f: fn(&Norm) -> (f64, f64)| -> Vec<(f64, f64)> {
        r.by_count.iter().map(|c| (c.count as f64, f(&c.stats).1)).collect()
    };
    let first = r.by_count[0];
    let sqrt_line = r
        .by_count
        .iter()
        .map(|c| (c.count as f64, first.stats.per_bot.1 * (first.count as f64 / c.count as f64).sqrt()))
        .collect();
    let series = vec![
        Series { label: "per bot".into(), points: pick(|n| n.per_bot), style: Style::LineAndPoints },
        Series { label: "swarm total".into(), points: pick(|n| n.swarm_total), style: Style::LineAndPoints },
        Series { label: "swarm mean".into(), points: pick(|n| n.swarm_mean), style: Style::LineAndPoints },
        Series { label: "1/sqrt(count), through per bot".into(), points: sqrt_line, style: Style::Line },
        Series {
            label: "seed (200 realisations)".into(),
            points: vec![(200.0, r.case.seed_mean_std.1)],
            style: Style::Points,
        },
    ];
    Chart {
        title: format!("Fig. S6, {}: std of the ensemble-mean power", r.case.controller.label()),
        x_label: "realisations averaged".into(),
        y_label: "std of F.v (dimensionless)".into(),
        series,
        log_x: true,
        log_y: true,
    }
}
