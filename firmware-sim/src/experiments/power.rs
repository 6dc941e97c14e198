//! Fig. S6: the power of the non-affine forces, Fᵢ·vᵢ, averaged over realisations at each time
//! and histogrammed over bots and the steady half of the run; the swarm's kinetic energy (inset).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::plot::{self, Chart, Series, Style};
use super::{fly, mean_std, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, SwarmSpec};
use crate::plant::PlantParams;
use crate::wind::SyntheticParams;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    pub name: String,
    pub controller: ControllerSpec,
    pub v0: f64,
    pub gamma: f64,
    /// The seed's (mean, std) of the histogram, for comparison.
    pub seed_mean_std: (f64, f64),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    pub box_size: f64,
    pub bins: usize,
    pub cases: Vec<Case>,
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
        Self { common: Common::paper(200), n_bots: 32, radius: 1.0, box_size: 20.0, bins: 60, cases }
    }

    pub fn quick() -> Self {
        Self { common: Common { ensembles: 8, steps: 4000, ..Common::paper(8) }, ..Self::paper() }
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
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub cases: Vec<CaseResult>,
}

struct Acc {
    power: Vec<f64>,
    ke: Vec<f64>,
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    let c = &cfg.common;
    let n = cfg.n_bots;
    let mut out = Vec::new();
    for case in &cfg.cases {
        let wind = SyntheticParams {
            v0: case.v0,
            n_modes: c.n_modes,
            zeta: cfg.box_size,
            seed: c.seed,
            phase: c.phase,
            ..Default::default()
        };
        let factory = synthetic_factory(&wind);
        let swarm = SwarmSpec { n_bots: n, radius: cfg.radius, controller: case.controller };
        let plant = PlantParams { dt: c.dt, gamma: case.gamma, ..Default::default() };
        let acc = (0..c.ensembles as u64)
            .into_par_iter()
            .try_fold(
                || Acc { power: vec![0.0; n * c.steps], ke: vec![0.0; c.steps] },
                |mut acc, r| {
                    fly(
                        Flight { swarm: &swarm, plant: &plant, wind: &factory, steps: c.steps, modes: c.n_modes },
                        r,
                        ctx.meter,
                        |s, p, _| {
                            let row = &mut acc.power[(s - 1) * n..s * n];
                            for (a, pw) in row.iter_mut().zip(p.power()) {
                                *a += pw;
                            }
                            acc.ke[s - 1] += p.kinetic_energy();
                        },
                    )?;
                    (ctx.progress)(1);
                    Ok::<_, ExperimentError>(acc)
                },
            )
            .try_reduce(
                || Acc { power: vec![0.0; n * c.steps], ke: vec![0.0; c.steps] },
                |mut a, b| {
                    a.power.iter_mut().zip(&b.power).for_each(|(x, y)| *x += y);
                    a.ke.iter_mut().zip(&b.ke).for_each(|(x, y)| *x += y);
                    Ok(a)
                },
            )?;
        let e = c.ensembles as f64;
        let half = c.steps / 2;
        let values: Vec<f64> = acc.power[half * n..].iter().map(|v| v / e).collect();
        let (mean, std) = mean_std(&values);
        let ke: Vec<f64> = acc.ke.iter().map(|v| v / e).collect();
        let q = |a: usize, b: usize| ke[a..b].iter().sum::<f64>() / (b - a).max(1) as f64;
        let (q3, q4) = (q(half, 3 * c.steps / 4), q(3 * c.steps / 4, c.steps));
        let every = (c.steps / 500).max(1);
        out.push(CaseResult {
            case: case.clone(),
            mean,
            std,
            histogram: histogram(&values, cfg.bins),
            kinetic_energy: ke.iter().enumerate().step_by(every).map(|(i, k)| ((i + 1) as f64 * c.dt, *k)).collect(),
            ke_steady: q(half, c.steps),
            ke_drift: (q4 - q3) / q3.abs().max(1e-300),
        });
    }
    Ok(Summary { config: cfg.clone(), cases: out })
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
        let stem = out.join(format!("power_{}", r.case.name.to_lowercase()));
        plot::chart(
            &stem,
            &Chart {
                title: format!("{}: F.v histogram (mean {:.3e}, std {:.3e})", r.case.controller.label(), r.mean, r.std),
                x_label: "ensemble-averaged F_i . v_i".into(),
                y_label: "density".into(),
                series: vec![Series {
                    label: "histogram".into(),
                    points: r.histogram.clone(),
                    style: Style::LineAndPoints,
                }],
            },
        )?;
        files.push(stem.with_extension("png"));
        let stem = out.join(format!("power_{}_kinetic", r.case.name.to_lowercase()));
        plot::chart(
            &stem,
            &Chart {
                title: format!("{}: total kinetic energy", r.case.controller.label()),
                x_label: "t".into(),
                y_label: "sum 1/2 m v^2".into(),
                series: vec![Series { label: "KE".into(), points: r.kinetic_energy.clone(), style: Style::Line }],
            },
        )?;
        files.push(stem.with_extension("png"));
    }
    Ok(files)
}
