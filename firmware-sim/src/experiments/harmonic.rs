//! Fig. S3: a ring held by nearest-neighbour springs (eq. S15, K = 500) tangles in the V₀ = 1.1
//! flow; Models A and B fly the same realisations for comparison.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::batch::{self, Batch};
use super::plot;
use super::snapshots::{panel, PanelSpec};
use super::{fly, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, SwarmSpec};
use crate::plant::PlantParams;
use crate::wind::SyntheticParams;

// The fields are this experiment's published summary.json schema (docs/figures/*/summary.json):
// each experiment lists its ring's size and box itself, so that the file reads flat.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    pub box_size: f64,
    pub v0: f64,
    pub gamma: f64,
    pub controllers: Vec<ControllerSpec>,
    /// Tangling is checked every this many steps.
    pub check_every: usize,
}

impl Config {
    /// K = 500 springs vs Model A (h_X = −1000) and Model B (h_X = −1), V₀ = 1.1, γ = 1.
    pub fn paper() -> Self {
        Self {
            common: Common::paper(50),
            n_bots: 32,
            radius: 1.0,
            box_size: 20.0,
            v0: 1.1,
            gamma: 1.0,
            controllers: vec![
                ControllerSpec::Harmonic { k: 500.0 },
                ControllerSpec::Floppy { h_x: -1000.0 },
                ControllerSpec::Rigid { h_x: -1.0 },
            ],
            check_every: 10,
        }
    }

    pub fn quick() -> Self {
        Self { common: Common { ensembles: 8, steps: 10_000, ..Common::paper(8) }, ..Self::paper() }
    }

    pub fn runs(&self) -> u64 {
        (self.controllers.len() * self.common.ensembles) as u64
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerResult {
    pub controller: ControllerSpec,
    /// Fraction of realisations whose ring ever crossed itself.
    pub tangled_fraction: f64,
    /// Fraction of realisations tangled at the end of the run.
    pub tangled_at_end: f64,
    /// Fraction of checked times at which the ring was tangled (all realisations).
    pub time_fraction_tangled: f64,
    /// Time of the first crossing: mean and median over the realisations that tangled.
    pub first_tangle_mean: Option<f64>,
    pub first_tangle_median: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub controllers: Vec<ControllerResult>,
}

/// One realisation of one controller: when it first tangled and how often.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct One {
    first: Option<f64>,
    at_end: bool,
    tangled_checks: usize,
    checks: usize,
}

pub fn wind(cfg: &Config) -> SyntheticParams {
    cfg.common.synthetic(cfg.v0, cfg.box_size)
}

/// Job j is realisation j mod ensembles of controller j div ensembles.
impl Batch for Config {
    type Outcome = One;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.controllers.len() * self.common.ensembles
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<One, ExperimentError> {
        let c = &self.common;
        let (i, r) = (j / c.ensembles, (j % c.ensembles) as u64);
        let factory = synthetic_factory(&wind(self));
        let plant = PlantParams { dt: c.dt, gamma: self.gamma, ..Default::default() };
        let swarm = SwarmSpec { n_bots: self.n_bots, radius: self.radius, controller: self.controllers[i] };
        let mut one = One { first: None, at_end: false, tangled_checks: 0, checks: 0 };
        let flight = Flight { swarm: &swarm, plant: &plant, wind: &factory, steps: c.steps, modes: c.n_modes };
        fly(flight, r, ctx.meter, |s, p, _| {
            if s % self.check_every == 0 || s == c.steps {
                let t = p.tangled();
                one.checks += 1;
                if t {
                    one.tangled_checks += 1;
                    one.first.get_or_insert(s as f64 * c.dt);
                }
                if s == c.steps {
                    one.at_end = t;
                }
            }
        })?;
        (ctx.progress)(1);
        Ok(one)
    }

    fn summarise(&self, all: Vec<One>) -> Result<Summary, ExperimentError> {
        let e = self.common.ensembles;
        let controllers = self
            .controllers
            .iter()
            .enumerate()
            .map(|(i, &controller)| {
                let runs = &all[i * e..(i + 1) * e];
                let n = runs.len().max(1) as f64;
                let mut firsts: Vec<f64> = runs.iter().filter_map(|o| o.first).collect();
                firsts.sort_by(f64::total_cmp);
                let checks: usize = runs.iter().map(|o| o.checks).sum();
                ControllerResult {
                    controller,
                    tangled_fraction: firsts.len() as f64 / n,
                    tangled_at_end: runs.iter().filter(|o| o.at_end).count() as f64 / n,
                    time_fraction_tangled: runs.iter().map(|o| o.tangled_checks).sum::<usize>() as f64
                        / checks.max(1) as f64,
                    first_tangle_mean: (!firsts.is_empty()).then(|| firsts.iter().sum::<f64>() / firsts.len() as f64),
                    first_tangle_median: firsts.get(firsts.len() / 2).copied(),
                }
            })
            .collect();
        Ok(Summary { config: self.clone(), controllers })
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    batch::run_all(cfg, ctx)
}

/// The springs' ring in realisation 0 at t = 0, T/2 and T over the vorticity (Fig. S3).
pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let cfg = &summary.config;
    let Some(&springs) = cfg.controllers.first() else { return Ok(vec![]) };
    let spec = PanelSpec {
        swarm: SwarmSpec { n_bots: cfg.n_bots, radius: cfg.radius, controller: springs },
        wind: wind(cfg),
        plant: PlantParams { dt: cfg.common.dt, gamma: cfg.gamma, ..Default::default() },
        steps: cfg.common.steps,
        half_width: 3.0 * cfg.radius,
        grid: 80,
    };
    let panels = panel(&spec)?;
    let stem = out.join("harmonic_snapshots");
    plot::snapshots(&stem, &panels)?;
    Ok(vec![stem.with_extension("png"), stem.with_extension("svg")])
}
