//! Fig. 3: ⟨X⟩ against V₀²γ/|h_X| for Model A and Model B, with a straight-line fit per model.
//!
//! The figure's own table is not in the transcribed text; the grid spans Table SI and the other
//! quoted parameter sets (A: V₀ 0.1–0.6, |h_X| 600–1000, γ 1 and 5; B: V₀ 0.5–1, |h_X| 1–3, γ 1–5).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stencil::formation::Model;

use super::batch::{self, Batch};
use super::plot::{self, Chart, Series, Style};
use super::{
    fit_line, fly, mean_std, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, LineFit,
    SteadyMean, SwarmSpec,
};
use crate::plant::PlantParams;

/// One point of the grid.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridPoint {
    pub model: Model,
    pub v0: f64,
    pub h_x: f64,
    pub gamma: f64,
}

impl GridPoint {
    /// The scaling variable V₀²γ/|h_X|.
    pub fn s(&self) -> f64 {
        self.v0 * self.v0 * self.gamma / self.h_x.abs()
    }
}

// The fields are this experiment's published summary.json schema (docs/figures/*/summary.json):
// each experiment lists its ring's size and box itself, so that the file reads flat.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    /// Box L = ζ in units of R_s.
    pub box_size: f64,
    pub grid: Vec<GridPoint>,
}

fn grid(quick: bool) -> Vec<GridPoint> {
    let p = |model, v0, h: f64, gamma| GridPoint { model, v0, h_x: -h, gamma };
    let mut g = Vec::new();
    if quick {
        for (v0, h, gm) in [(0.2, 600.0, 1.0), (0.6, 600.0, 1.0), (0.4, 1000.0, 1.0), (0.2, 600.0, 5.0)] {
            g.push(p(Model::Floppy, v0, h, gm));
        }
        for (v0, h, gm) in [(1.0, 1.0, 1.0), (0.5, 1.0, 1.0), (1.0, 3.0, 1.0), (1.0, 3.0, 2.0)] {
            g.push(p(Model::Rigid, v0, h, gm));
        }
        return g;
    }
    for v0 in [0.2, 0.4, 0.6] {
        for h in [600.0, 800.0, 1000.0] {
            g.push(p(Model::Floppy, v0, h, 1.0));
        }
        g.push(p(Model::Floppy, v0, 600.0, 5.0));
    }
    for v0 in [0.5, 1.0] {
        for h in [1.0, 2.0, 3.0] {
            g.push(p(Model::Rigid, v0, h, 1.0));
        }
    }
    for (v0, h, gm) in
        [(1.0, 1.0, 2.0), (1.0, 3.0, 2.0), (1.0, 1.0, 5.0), (1.0, 3.0, 5.0), (0.5, 1.0, 2.0), (0.5, 3.0, 2.0)]
    {
        g.push(p(Model::Rigid, v0, h, gm));
    }
    g
}

impl Config {
    /// Paper size: 12 points per model, 50 realisations, 10⁵ steps.
    pub fn paper() -> Self {
        Self { common: Common::paper(50), n_bots: 32, radius: 1.0, box_size: 20.0, grid: grid(false) }
    }

    /// About a minute on 2 cores: 4 points per model, 20 realisations of 20 000 steps (t = 20,
    /// averaged over t ∈ [10, 20]; 4000 steps sat in the literal field's start-up, t ∈ [2, 4],
    /// where ⟨X⟩ is not yet linear in V₀²γ/|h_X|).
    pub fn quick() -> Self {
        let common = Common { ensembles: 20, steps: 20_000, ..Common::paper(20) };
        Self { common, grid: grid(true), ..Self::paper() }
    }

    pub fn runs(&self) -> u64 {
        (self.grid.len() * self.common.ensembles) as u64
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    pub point: GridPoint,
    pub s: f64,
    /// ⟨X⟩: second-half time average, mean over realisations.
    pub mean_x: f64,
    /// Standard error of that mean over realisations.
    pub std_err: f64,
    /// Fraction of realisations in which the ring ever crossed itself (checked every 10 steps).
    pub tangled_fraction: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFit {
    pub model: Model,
    #[serde(flatten)]
    pub fit: LineFit,
    /// Fit through the origin, ⟨X⟩ = a s (the leading-order law).
    pub slope_through_origin: f64,
    pub points: Vec<PointResult>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub models: Vec<ModelFit>,
}

/// One realisation of one grid point: ⟨X⟩ over the second half, and whether it ever tangled.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Outcome {
    pub mean_x: f64,
    pub tangled: bool,
}

/// Job j is realisation j mod ensembles of grid point j div ensembles.
impl Batch for Config {
    type Outcome = Outcome;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.grid.len() * self.common.ensembles
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<Outcome, ExperimentError> {
        let c = &self.common;
        let (gp, r) = (self.grid[j / c.ensembles], (j % c.ensembles) as u64);
        let wind = c.synthetic(gp.v0, self.box_size);
        let controller = ControllerSpec::non_affine(gp.model, gp.h_x);
        let swarm = SwarmSpec { n_bots: self.n_bots, radius: self.radius, controller };
        let plant = PlantParams { dt: c.dt, gamma: gp.gamma, ..Default::default() };
        let (mut x, mut tangled) = (SteadyMean::default(), false);
        let flight =
            Flight { swarm: &swarm, plant: &plant, wind: &synthetic_factory(&wind), steps: c.steps, modes: c.n_modes };
        fly(flight, r, ctx.meter, |s, p, _| {
            x.push(s, c.steps, p.x());
            if s % 10 == 0 && !tangled {
                tangled = p.tangled();
            }
        })?;
        (ctx.progress)(1);
        Ok(Outcome { mean_x: x.mean(), tangled })
    }

    fn summarise(&self, outcomes: Vec<Outcome>) -> Result<Summary, ExperimentError> {
        let e = self.common.ensembles;
        let mut models = Vec::new();
        for model in [Model::Floppy, Model::Rigid] {
            let points: Vec<PointResult> = (0..self.grid.len())
                .filter(|&i| self.grid[i].model == model)
                .map(|i| {
                    let runs = &outcomes[i * e..(i + 1) * e];
                    let xs: Vec<f64> = runs.iter().map(|o| o.mean_x).collect();
                    let tangled = runs.iter().filter(|o| o.tangled).count();
                    let (m, sd) = mean_std(&xs);
                    PointResult {
                        point: self.grid[i],
                        s: self.grid[i].s(),
                        mean_x: m,
                        std_err: sd / (xs.len().max(2) as f64 - 1.0).sqrt(),
                        tangled_fraction: tangled as f64 / xs.len().max(1) as f64,
                    }
                })
                .collect();
            if points.is_empty() {
                continue;
            }
            let (s, x): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.s, p.mean_x)).unzip();
            let through = s.iter().zip(&x).map(|(a, b)| a * b).sum::<f64>() / s.iter().map(|a| a * a).sum::<f64>();
            models.push(ModelFit { model, fit: fit_line(&s, &x), slope_through_origin: through, points });
        }
        Ok(Summary { config: self.clone(), models })
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    batch::run_all(cfg, ctx)
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let mut files = Vec::new();
    for m in &summary.models {
        let name = if m.model == Model::Floppy { "scaling_model_a" } else { "scaling_model_b" };
        let pts: Vec<(f64, f64)> = m.points.iter().map(|p| (p.s, p.mean_x)).collect();
        let (lo, hi) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
        let line = vec![(lo, m.fit.slope * lo + m.fit.intercept), (hi, m.fit.slope * hi + m.fit.intercept)];
        let chart = Chart {
            title: format!("{} : <X> vs V0^2 gamma/|h_X| (slope {:.3e}, r2 {:.3})", m.model, m.fit.slope, m.fit.r2),
            x_label: "V0^2 gamma / |h_X| (dimensionless)".into(),
            y_label: "<X>, second-half mean (dimensionless)".into(),
            series: vec![
                Series { label: "simulation".into(), points: pts, style: Style::Points },
                Series { label: "linear fit".into(), points: line, style: Style::Line },
            ],
            ..Default::default()
        };
        let stem = out.join(name);
        plot::chart(&stem, &chart)?;
        files.push(stem.with_extension("png"));
        files.push(stem.with_extension("svg"));
    }
    Ok(files)
}
