//! Fig. 2: the ring at three times over the vorticity of the flow, Model A (h_X = −1000,
//! V₀ = 0.5) and Model B (h_X = −1, V₀ = 1), λ constant as in the paper's movies.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stencil::formation::Point;

use super::batch::{self, Batch};
use super::plot::{self, Panel};
use super::{
    centroid, fly, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, Meter, SwarmSpec,
};
use crate::plant::PlantParams;
use crate::wind::synthetic::LambdaSpec;
use crate::wind::{SyntheticParams, WindField};

/// One swarm flown once, pictured at t = 0, T/2, T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PanelSpec {
    pub swarm: SwarmSpec,
    pub wind: SyntheticParams,
    pub plant: PlantParams,
    pub steps: usize,
    /// Half-width of the pictured window around the swarm's centre.
    pub half_width: f64,
    /// Vorticity grid points per side.
    pub grid: usize,
}

fn picture(title: String, wind: &dyn WindField, bots: &[Point<2>], ghosts: &[Point<2>], spec: &PanelSpec) -> Panel {
    let c = centroid(bots);
    let (x0, x1, y0, y1) = (c.x - spec.half_width, c.x + spec.half_width, c.y - spec.half_width, c.y + spec.half_width);
    let n = spec.grid;
    let pts: Vec<Point<2>> = (0..n * n)
        .map(|k| {
            let (i, j) = (k % n, k / n);
            Point::<2>::new(x0 + (i as f64 + 0.5) * (x1 - x0) / n as f64, y0 + (j as f64 + 0.5) * (y1 - y0) / n as f64)
        })
        .collect();
    let mut vort = vec![0.0; pts.len()];
    wind.vorticity(&pts, &mut vort);
    Panel { title, extent: (x0, x1, y0, y1), vorticity: vort, nx: n, bots: bots.to_vec(), ghosts: ghosts.to_vec() }
}

/// Flies realisation 0 and pictures it at t = 0, T/2 and T.
pub fn panel(spec: &PanelSpec) -> Result<Vec<Panel>, ExperimentError> {
    let factory = synthetic_factory(&spec.wind);
    let label = spec.swarm.controller.label();
    let meter = Meter::default();
    let mut panels = Vec::new();
    let pattern = spec.swarm.pattern()?;
    let w0 = factory(0)?;
    let ghosts0 = match spec.swarm.build(&pattern)? {
        crate::plant::Controller::NonAffine(s) => s.ghosts().to_vec(),
        _ => vec![],
    };
    panels.push(picture(format!("{label}, t = 0"), w0.as_ref(), pattern.points(), &ghosts0, spec));
    let half = spec.steps / 2;
    fly(
        Flight { swarm: &spec.swarm, plant: &spec.plant, wind: &factory, steps: spec.steps, modes: spec.wind.n_modes },
        0,
        &meter,
        |s, p, w| {
            if s == half || s == spec.steps {
                let t = s as f64 * spec.plant.dt;
                panels.push(picture(format!("{label}, t = {t:.1}"), w, p.positions(), p.ghosts(), spec));
            }
        },
    )?;
    Ok(panels)
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub panels: Vec<PanelSpec>,
}

impl Config {
    pub fn paper() -> Self {
        Self::sized(Common { ensembles: 1, ..Common::paper(1) })
    }

    pub fn quick() -> Self {
        Self::sized(Common { ensembles: 1, steps: 10_000, ..Common::paper(1) })
    }

    pub fn sized(common: Common) -> Self {
        let make = |controller, v0| PanelSpec {
            swarm: SwarmSpec { n_bots: 32, radius: 1.0, controller },
            wind: SyntheticParams { lambda: LambdaSpec::constant(1.0), ..common.synthetic(v0, 20.0) },
            plant: PlantParams { dt: common.dt, ..Default::default() },
            steps: common.steps,
            half_width: 3.0,
            grid: 64,
        };
        let panels =
            vec![make(ControllerSpec::Floppy { h_x: -1000.0 }, 0.5), make(ControllerSpec::Rigid { h_x: -1.0 }, 1.0)];
        Self { common, panels }
    }

    pub fn runs(&self) -> u64 {
        self.panels.len() as u64
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Shot {
    pub controller: ControllerSpec,
    pub title: String,
    /// Final X-free geometry summary: the bots' positions at this time.
    pub bots: Vec<(f64, f64)>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub shots: Vec<Shot>,
    #[serde(skip)]
    pub panels: Vec<Panel>,
}

/// Job j is panel spec j; its outcome the pictures at its times.
impl Batch for Config {
    type Outcome = Vec<Panel>;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.panels.len()
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<Vec<Panel>, ExperimentError> {
        let spec = PanelSpec { steps: self.common.steps, ..self.panels[j].clone() };
        let ps = panel(&spec)?;
        ctx.meter.add(((spec.steps + 1) * spec.swarm.n_bots * spec.wind.n_modes) as u64);
        (ctx.progress)(1);
        Ok(ps)
    }

    fn summarise(&self, outcomes: Vec<Vec<Panel>>) -> Result<Summary, ExperimentError> {
        let mut shots = Vec::new();
        let mut panels = Vec::new();
        for (spec, ps) in self.panels.iter().zip(outcomes) {
            for p in &ps {
                shots.push(Shot {
                    controller: spec.swarm.controller,
                    title: p.title.clone(),
                    bots: p.bots.iter().map(|b| (b.x, b.y)).collect(),
                });
            }
            panels.extend(ps);
        }
        Ok(Summary { config: self.clone(), shots, panels })
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    batch::run_all(cfg, ctx)
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let stem = out.join("snapshots");
    plot::snapshots(&stem, &summary.panels)?;
    Ok(vec![stem.with_extension("png"), stem.with_extension("svg")])
}
