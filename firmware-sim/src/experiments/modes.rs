//! Figs. S4/S5: ⟨X⟩ against the number of modes n in the field (kₙ = n k₁, so k_c = 2πn/L),
//! Model B, R_s = 1, N = 32, (h_X, V₀) = (−1, 1), two values of γ; and δX(n) = 1 − ⟨X⟩/X_c,
//! which eq. S18 predicts to fall as n^(−2/3).
//!
//! X_c (the saturation value) is not measurable at finite n; we fit ⟨X⟩(n) = X_c (1 − c n^p)
//! (least squares in X_c and X_c c for each p on a grid, best p kept) and report p as `exponent`.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::plot::{self, Chart, Series, Style};
use super::{
    fit_line, fly, mean_std, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, SteadyMean,
    SwarmSpec,
};
use crate::plant::PlantParams;
use crate::wind::SyntheticParams;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub n_bots: usize,
    pub radius: f64,
    pub box_size: f64,
    pub h_x: f64,
    pub v0: f64,
    pub gammas: Vec<f64>,
    pub modes: Vec<usize>,
}

impl Config {
    pub fn paper() -> Self {
        Self {
            common: Common::paper(50),
            n_bots: 32,
            radius: 1.0,
            box_size: 20.0,
            h_x: -1.0,
            v0: 1.0,
            gammas: vec![1.0, 2.0],
            modes: vec![2, 5, 10, 20, 50, 100, 200, 500],
        }
    }

    pub fn quick() -> Self {
        Self { common: Common { ensembles: 4, steps: 4000, ..Common::paper(4) }, gammas: vec![1.0], ..Self::paper() }
    }

    pub fn runs(&self) -> u64 {
        (self.gammas.len() * self.modes.len() * self.common.ensembles) as u64
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub gamma: f64,
    /// (n, ⟨X⟩, standard error).
    pub points: Vec<(usize, f64, f64)>,
    /// Fitted X_c, c and p of ⟨X⟩ = X_c (1 − c n^p).
    pub x_c: f64,
    pub c: f64,
    pub exponent: f64,
    /// δX(n) = 1 − ⟨X⟩/X_c.
    pub delta_x: Vec<(usize, f64)>,
    /// Log-log slope of δX against n over the points with δX > 0.
    pub delta_x_slope: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    pub curves: Vec<Curve>,
    /// Mean of the curves' fitted exponents (seed: −2/3).
    pub exponent: f64,
}

/// Best (X_c, c, p) of y = X_c (1 − c n^p) over p ∈ [−3, −0.02].
pub fn fit_saturation(n: &[f64], y: &[f64]) -> (f64, f64, f64) {
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    for i in 0..=596 {
        let p = -3.0 + i as f64 * 0.005;
        let x: Vec<f64> = n.iter().map(|v| v.powf(p)).collect();
        let f = fit_line(&x, y);
        let sse: f64 = x.iter().zip(y).map(|(a, b)| (b - f.slope * a - f.intercept).powi(2)).sum();
        if sse < best.0 {
            best = (sse, f.intercept, -f.slope / f.intercept, p);
        }
    }
    (best.1, best.2, best.3)
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    let c = &cfg.common;
    let jobs: Vec<(usize, usize, u64)> = (0..cfg.gammas.len())
        .flat_map(|g| (0..cfg.modes.len()).flat_map(move |m| (0..c.ensembles as u64).map(move |r| (g, m, r))))
        .collect();
    let res: Vec<(usize, usize, f64)> = jobs
        .par_iter()
        .map(|&(g, m, r)| {
            let n_modes = cfg.modes[m];
            let wind = SyntheticParams {
                v0: cfg.v0,
                n_modes,
                zeta: cfg.box_size,
                seed: c.seed,
                phase: c.phase,
                ..Default::default()
            };
            let swarm = SwarmSpec {
                n_bots: cfg.n_bots,
                radius: cfg.radius,
                controller: ControllerSpec::Rigid { h_x: cfg.h_x },
            };
            let plant = PlantParams { dt: c.dt, gamma: cfg.gammas[g], ..Default::default() };
            let mut x = SteadyMean::default();
            fly(
                Flight {
                    swarm: &swarm,
                    plant: &plant,
                    wind: &synthetic_factory(&wind),
                    steps: c.steps,
                    modes: n_modes,
                },
                r,
                ctx.meter,
                |s, p, _| x.push(s, c.steps, p.x()),
            )?;
            (ctx.progress)(1);
            Ok((g, m, x.mean()))
        })
        .collect::<Result<_, ExperimentError>>()?;
    let mut curves = Vec::new();
    for (g, &gamma) in cfg.gammas.iter().enumerate() {
        let points: Vec<(usize, f64, f64)> = cfg
            .modes
            .iter()
            .enumerate()
            .map(|(m, &n)| {
                let xs: Vec<f64> = res.iter().filter(|r| r.0 == g && r.1 == m).map(|r| r.2).collect();
                let (mean, sd) = mean_std(&xs);
                (n, mean, sd / (xs.len().max(2) as f64 - 1.0).sqrt())
            })
            .collect();
        let (nv, yv): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.0 as f64, p.1)).unzip();
        let (x_c, cc, exponent) = fit_saturation(&nv, &yv);
        let delta_x: Vec<(usize, f64)> = points.iter().map(|p| (p.0, 1.0 - p.1 / x_c)).collect();
        let (lx, ly): (Vec<f64>, Vec<f64>) =
            delta_x.iter().filter(|d| d.1 > 0.0).map(|d| ((d.0 as f64).ln(), d.1.ln())).unzip();
        let delta_x_slope = if lx.len() >= 2 { fit_line(&lx, &ly).slope } else { f64::NAN };
        curves.push(Curve { gamma, points, x_c, c: cc, exponent, delta_x, delta_x_slope });
    }
    let exponent = curves.iter().map(|c| c.exponent).sum::<f64>() / curves.len().max(1) as f64;
    Ok(Summary { config: cfg.clone(), curves, exponent })
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let x_series = summary
        .curves
        .iter()
        .map(|c| Series {
            label: format!("gamma = {}", c.gamma),
            points: c.points.iter().map(|p| ((p.0 as f64).log10(), p.1)).collect(),
            style: Style::LineAndPoints,
        })
        .collect();
    let stem_x = out.join("modes_x");
    plot::chart(
        &stem_x,
        &Chart {
            title: "Model B: <X> vs number of modes n".into(),
            x_label: "log10 n".into(),
            y_label: "<X>".into(),
            series: x_series,
        },
    )?;
    let mut d_series: Vec<Series> = summary
        .curves
        .iter()
        .map(|c| Series {
            label: format!("gamma = {} (p = {:.2})", c.gamma, c.exponent),
            points: c.delta_x.iter().filter(|d| d.1 > 0.0).map(|d| ((d.0 as f64).log10(), d.1.log10())).collect(),
            style: Style::Points,
        })
        .collect();
    if let Some(c) = summary.curves.first() {
        if let Some(&(n0, d0)) = c.delta_x.iter().find(|d| d.1 > 0.0) {
            let ref_line = |n: f64| (n.log10(), d0.log10() - 2.0 / 3.0 * (n / n0 as f64).log10());
            let last = *summary.config.modes.last().unwrap_or(&n0) as f64;
            d_series.push(Series {
                label: "n^(-2/3)".into(),
                points: vec![ref_line(n0 as f64), ref_line(last)],
                style: Style::Line,
            });
        }
    }
    let stem_d = out.join("modes_delta_x");
    plot::chart(
        &stem_d,
        &Chart {
            title: format!("delta X = 1 - <X>/X_c (fitted exponent {:.3})", summary.exponent),
            x_label: "log10 n".into(),
            y_label: "log10 delta X".into(),
            series: d_series,
        },
    )?;
    Ok(vec![stem_x.with_extension("png"), stem_d.with_extension("png")])
}
