//! Figs. S4/S5: ⟨X⟩ against the number of modes n in the field (kₙ = n k₁, so k_c = 2πn/L), and
//! δX(n) = 1 − ⟨X⟩/X_c, which eq. S18 predicts to fall as n^(−2/3).
//!
//! Each curve is a [`Row`]: the model and (V₀, h_X, γ, C, L, R_s, N) of one line of the seed's
//! Table SI (Fig. S5: Model A rows 1–8, Model B rows 1–7) or one of Fig. S4's two curves (Model B,
//! R_s = 1, N = 32, (h_X, V₀) = (−1, 1), C = 0.5, γ ∈ {1, 2}; the seed does not give its γ).
//! Rows with identical parameters (S4's γ = 1 curve is Table SI's Model B row 2) are flown once.
//!
//! X_c (the saturation value) is not measurable at finite n; we fit ⟨X⟩(n) = X_c (1 − c n^p)
//! (least squares in X_c and X_c c for each p on a grid, best p kept) and report p as `exponent`.
//!
//! Beside every row the summary carries the same fit applied to two deterministic mode sums of
//! that row's field (no flight): the total variance Σ E(kₙ)Δkₙ (the V*² of S16/S17, which
//! saturates as n^(−2/3)) and the mean-square velocity difference across the nearest-neighbour
//! spacing a = 2R_s sin(π/N), Σ E(kₙ)Δkₙ (1 − J₀(kₙ a)) (which saturates only once kₙ a ≫ 1).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use stencil::formation::Model;

use super::plot::{self, Chart, Series, Style};
use super::{
    fit_line, fly, mean_std, synthetic_factory, Common, Context, ControllerSpec, ExperimentError, Flight, SteadyMean,
    SwarmSpec,
};
use crate::plant::PlantParams;
use crate::wind::synthetic::{delta_k, kolmogorov};
use crate::wind::SyntheticParams;

/// Which figure a row belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Figure {
    /// Fig. S4's ⟨X⟩(n) curves.
    S4,
    /// Fig. S5 / Table SI.
    TableSi,
}

/// One curve: a model and its (V₀, h_X, γ, C, L, R_s, N).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub figure: Figure,
    /// e.g. "A1" (Table SI, Model A, row 1) or "S4 gamma=2".
    pub label: String,
    pub model: Model,
    pub v0: f64,
    pub h_x: f64,
    pub gamma: f64,
    pub c: f64,
    pub box_size: f64,
    pub radius: f64,
    pub n_bots: usize,
}

impl Row {
    /// Same flight (everything but the figure and label).
    fn same_flight(&self, o: &Row) -> bool {
        (self.model, self.v0, self.h_x, self.gamma, self.c, self.box_size, self.radius, self.n_bots)
            == (o.model, o.v0, o.h_x, o.gamma, o.c, o.box_size, o.radius, o.n_bots)
    }

    /// Nearest-neighbour spacing of the ring, 2R_s sin(π/N).
    pub fn spacing(&self) -> f64 {
        2.0 * self.radius * (std::f64::consts::PI / self.n_bots as f64).sin()
    }
}

/// Table SI as printed: (V₀, −h_X, γ, C, L, r, N) per row.
const TABLE_SI_A: [(f64, f64, f64, f64, f64, f64, usize); 8] = [
    (0.2, 600.0, 1.0, 0.5, 20.0, 1.0, 32),
    (0.6, 600.0, 1.0, 0.5, 20.0, 1.0, 32),
    (0.2, 800.0, 1.0, 0.5, 20.0, 1.0, 32),
    (0.6, 800.0, 1.0, 0.5, 20.0, 1.0, 32),
    (0.2, 600.0, 5.0, 0.5, 20.0, 1.0, 32),
    (0.2, 600.0, 1.0, 1.0, 20.0, 1.0, 32),
    (0.2, 800.0, 1.0, 1.0, 40.0, 1.0, 32),
    (0.2, 800.0, 1.0, 1.0, 40.0, 2.0, 128),
];
const TABLE_SI_B: [(f64, f64, f64, f64, f64, f64, usize); 7] = [
    (1.0, 1.0, 1.0, 1.0, 20.0, 1.0, 32),
    (1.0, 1.0, 1.0, 0.5, 20.0, 1.0, 32),
    (1.0, 1.0, 5.0, 1.0, 20.0, 1.0, 32),
    (1.0, 3.0, 2.0, 0.5, 20.0, 1.0, 32),
    (1.0, 1.0, 1.0, 1.0, 40.0, 1.0, 32),
    (1.0, 1.0, 1.0, 1.0, 40.0, 2.0, 32),
    (1.0, 1.0, 1.0, 1.0, 40.0, 2.0, 128),
];

/// The rows of Table SI (Model A rows 1–8, then Model B rows 1–7).
pub fn table_si() -> Vec<Row> {
    let row = |model, prefix: &str, i: usize, r: &(f64, f64, f64, f64, f64, f64, usize)| Row {
        figure: Figure::TableSi,
        label: format!("{prefix}{}", i + 1),
        model,
        v0: r.0,
        h_x: -r.1,
        gamma: r.2,
        c: r.3,
        box_size: r.4,
        radius: r.5,
        n_bots: r.6,
    };
    let a = TABLE_SI_A.iter().enumerate().map(|(i, r)| row(Model::Floppy, "A", i, r));
    a.chain(TABLE_SI_B.iter().enumerate().map(|(i, r)| row(Model::Rigid, "B", i, r))).collect()
}

/// Fig. S4's curve at γ: Model B, R_s = 1, N = 32, (h_X, V₀) = (−1, 1), C = 0.5, L = 20.
pub fn s4_row(gamma: f64) -> Row {
    Row {
        figure: Figure::S4,
        label: format!("S4 gamma={gamma}"),
        model: Model::Rigid,
        v0: 1.0,
        h_x: -1.0,
        gamma,
        c: 0.5,
        box_size: 20.0,
        radius: 1.0,
        n_bots: 32,
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Config {
    pub common: Common,
    pub rows: Vec<Row>,
    pub modes: Vec<usize>,
}

impl Config {
    /// Fig. S4 (γ = 1, 2) and every Table SI row, n = 2 … 500, 50 realisations.
    pub fn paper() -> Self {
        let mut rows = vec![s4_row(1.0), s4_row(2.0)];
        rows.extend(table_si());
        Self { common: Common::paper(50), rows, modes: vec![2, 5, 10, 20, 50, 100, 200, 500] }
    }

    /// S4 at γ = 1, Table SI rows A1 and B1; 4 realisations of 4000 steps.
    pub fn quick() -> Self {
        let t = table_si();
        Self {
            common: Common { ensembles: 4, steps: 4000, ..Common::paper(4) },
            rows: vec![s4_row(1.0), t[0].clone(), t[8].clone()],
            ..Self::paper()
        }
    }

    /// Indices of the distinct flights and, per row, which flight it reads.
    fn flights(&self) -> (Vec<usize>, Vec<usize>) {
        let mut unique: Vec<usize> = Vec::new();
        let map = self
            .rows
            .iter()
            .enumerate()
            .map(|(i, r)| match unique.iter().position(|&u| self.rows[u].same_flight(r)) {
                Some(p) => p,
                None => {
                    unique.push(i);
                    unique.len() - 1
                }
            })
            .collect();
        (unique, map)
    }

    pub fn runs(&self) -> u64 {
        (self.flights().0.len() * self.modes.len() * self.common.ensembles) as u64
    }
}

/// The saturation fit of one ⟨·⟩(n) curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Saturation {
    /// Fitted X_c, c and p of y = X_c (1 − c n^p).
    pub x_c: f64,
    pub c: f64,
    pub exponent: f64,
    /// δ(n) = 1 − y/X_c.
    pub delta_x: Vec<(usize, f64)>,
    /// Log-log slope of δ against n over the points with δ > 0.
    pub delta_x_slope: f64,
}

impl Saturation {
    pub fn of(points: &[(usize, f64)]) -> Self {
        let (nv, yv): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.0 as f64, p.1)).unzip();
        let (x_c, c, exponent) = fit_saturation(&nv, &yv);
        let delta_x: Vec<(usize, f64)> = points.iter().map(|p| (p.0, 1.0 - p.1 / x_c)).collect();
        let (lx, ly): (Vec<f64>, Vec<f64>) =
            delta_x.iter().filter(|d| d.1 > 0.0).map(|d| ((d.0 as f64).ln(), d.1.ln())).unzip();
        let delta_x_slope = if lx.len() >= 2 { fit_line(&lx, &ly).slope } else { f64::NAN };
        Self { x_c, c, exponent, delta_x, delta_x_slope }
    }
}

/// The two deterministic mode sums of a row's field at each n (see the module doc), each against
/// its n → ∞ limit (the sum to 4 n_max plus the tail ∫ C k^(−5/3) dk beyond, where 1 − J₀ ≈ 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModeSums {
    /// Nearest-neighbour spacing a = 2R_s sin(π/N).
    pub spacing: f64,
    /// k_c a at the largest n.
    pub kc_spacing_max: f64,
    /// Exponent of the saturation fit to Σ E Δk (the V*² of S16), as for ⟨X⟩.
    pub variance_exponent: f64,
    /// Log-log slope of 1 − V*²(n)/V*²(∞) over the row's n.
    pub variance_delta_slope: f64,
    /// Log-log slope of 1 − S_a(n)/S_a(∞), S_a = Σ E Δk (1 − J₀(k a)), over the row's n.
    pub neighbour_delta_slope: f64,
    /// S_a(n_max)/S_a(∞): how saturated the velocity difference across a neighbour spacing is.
    pub neighbour_saturation: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Curve {
    pub row: Row,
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
    pub mode_sums: ModeSums,
}

/// Per model over its Table SI rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelExponent {
    pub model: Model,
    pub rows: usize,
    /// Mean of the rows' fitted exponents (seed: −2/3).
    pub exponent: f64,
    pub exponent_min: f64,
    pub exponent_max: f64,
    /// Mean of the rows' δX log-log slopes.
    pub delta_x_slope: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub config: Config,
    /// Fig. S4's curves.
    pub curves: Vec<Curve>,
    /// Table SI's rows (Fig. S5).
    pub table_si: Vec<Curve>,
    /// Per model, over its Table SI rows.
    pub models: Vec<ModelExponent>,
    /// Mean fitted exponent over all Table SI rows (or the S4 curves if there are none); seed −2/3.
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

/// J₀(x) = (1/π) ∫₀^π cos(x sin θ) dθ (midpoint rule, exact to ~1e−12 for x ≲ 200).
pub fn bessel_j0(x: f64) -> f64 {
    let m = 400 + (4.0 * x.abs()) as usize;
    let h = std::f64::consts::PI / m as f64;
    (0..m).map(|i| (x * ((i as f64 + 0.5) * h).sin()).cos()).sum::<f64>() / m as f64
}

/// (Σ E Δk, Σ E Δk (1 − J₀(k d))) of the field with n linear modes in a box L.
pub fn mode_sums(c: f64, box_size: f64, n: usize, d: f64) -> (f64, f64) {
    let p = SyntheticParams { c, n_modes: n, zeta: box_size, ..Default::default() };
    let k = p.wavenumbers();
    let dk = delta_k(&k);
    k.iter().zip(&dk).fold((0.0, 0.0), |(v, s), (&k, &d_k)| {
        let e = kolmogorov(c, k) * d_k;
        (v + e, s + e * (1.0 - bessel_j0(k * d)))
    })
}

pub fn row_mode_sums(row: &Row, modes: &[usize]) -> ModeSums {
    let a = row.spacing();
    let n_max = modes.iter().copied().max().unwrap_or(1);
    let big = 4 * n_max;
    let (v_big, s_big) = mode_sums(row.c, row.box_size, big, a);
    let tail = 1.5 * row.c * (std::f64::consts::TAU * big as f64 / row.box_size).powf(-2.0 / 3.0);
    let (v_inf, s_inf) = (v_big + tail, s_big + tail);
    let sums: Vec<(usize, f64, f64)> = modes
        .iter()
        .map(|&n| {
            let (v, s) = mode_sums(row.c, row.box_size, n, a);
            (n, v, s)
        })
        .collect();
    let slope = |f: &dyn Fn(&(usize, f64, f64)) -> f64| {
        let (x, y): (Vec<f64>, Vec<f64>) =
            sums.iter().map(|s| ((s.0 as f64).ln(), f(s))).filter(|p| p.1 > 0.0).map(|p| (p.0, p.1.ln())).unzip();
        if x.len() >= 2 {
            fit_line(&x, &y).slope
        } else {
            f64::NAN
        }
    };
    let var = Saturation::of(&sums.iter().map(|s| (s.0, s.1)).collect::<Vec<_>>());
    ModeSums {
        spacing: a,
        kc_spacing_max: std::f64::consts::TAU * n_max as f64 / row.box_size * a,
        variance_exponent: var.exponent,
        variance_delta_slope: slope(&|s| 1.0 - s.1 / v_inf),
        neighbour_delta_slope: slope(&|s| 1.0 - s.2 / s_inf),
        neighbour_saturation: sums.last().map_or(f64::NAN, |s| s.2 / s_inf),
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    let c = &cfg.common;
    let (unique, map) = cfg.flights();
    let jobs: Vec<(usize, usize, u64)> = (0..unique.len())
        .flat_map(|u| (0..cfg.modes.len()).flat_map(move |m| (0..c.ensembles as u64).map(move |r| (u, m, r))))
        .collect();
    let res: Vec<(usize, usize, f64)> = jobs
        .par_iter()
        .map(|&(u, m, r)| {
            let row = &cfg.rows[unique[u]];
            let n_modes = cfg.modes[m];
            let wind = SyntheticParams {
                v0: row.v0,
                c: row.c,
                n_modes,
                zeta: row.box_size,
                seed: c.seed,
                phase: c.phase,
                ..Default::default()
            };
            let controller = ControllerSpec::non_affine(row.model, row.h_x);
            let swarm = SwarmSpec { n_bots: row.n_bots, radius: row.radius, controller };
            let plant = PlantParams { dt: c.dt, gamma: row.gamma, ..Default::default() };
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
            Ok((u, m, x.mean()))
        })
        .collect::<Result<_, ExperimentError>>()?;
    let (mut curves, mut table) = (Vec::new(), Vec::new());
    for (i, row) in cfg.rows.iter().enumerate() {
        let u = map[i];
        let points: Vec<(usize, f64, f64)> = cfg
            .modes
            .iter()
            .enumerate()
            .map(|(m, &n)| {
                let xs: Vec<f64> = res.iter().filter(|r| r.0 == u && r.1 == m).map(|r| r.2).collect();
                let (mean, sd) = mean_std(&xs);
                (n, mean, sd / (xs.len().max(2) as f64 - 1.0).sqrt())
            })
            .collect();
        let s = Saturation::of(&points.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
        let curve = Curve {
            row: row.clone(),
            points,
            x_c: s.x_c,
            c: s.c,
            exponent: s.exponent,
            delta_x: s.delta_x,
            delta_x_slope: s.delta_x_slope,
            mode_sums: row_mode_sums(row, &cfg.modes),
        };
        match row.figure {
            Figure::S4 => curves.push(curve),
            Figure::TableSi => table.push(curve),
        }
    }
    let models: Vec<ModelExponent> = [Model::Floppy, Model::Rigid]
        .into_iter()
        .filter_map(|model| {
            let rows: Vec<&Curve> = table.iter().filter(|c| c.row.model == model).collect();
            if rows.is_empty() {
                return None;
            }
            let n = rows.len() as f64;
            let ex = rows.iter().map(|c| c.exponent);
            Some(ModelExponent {
                model,
                rows: rows.len(),
                exponent: ex.clone().sum::<f64>() / n,
                exponent_min: ex.clone().fold(f64::INFINITY, f64::min),
                exponent_max: ex.fold(f64::NEG_INFINITY, f64::max),
                delta_x_slope: rows.iter().map(|c| c.delta_x_slope).sum::<f64>() / n,
            })
        })
        .collect();
    let pool = if table.is_empty() { &curves } else { &table };
    let exponent = pool.iter().map(|c| c.exponent).sum::<f64>() / pool.len().max(1) as f64;
    Ok(Summary { config: cfg.clone(), curves, table_si: table, models, exponent })
}

fn delta_series(c: &Curve, label: String) -> Series {
    Series {
        label,
        points: c.delta_x.iter().filter(|d| d.1 > 0.0).map(|d| ((d.0 as f64).log10(), d.1.log10())).collect(),
        style: Style::LineAndPoints,
    }
}

/// A n^(−2/3) line through the mean of the curves' first positive δX (log space).
fn two_thirds_line(curves: &[&Curve], modes: &[usize]) -> Option<Series> {
    let firsts: Vec<(f64, f64)> = curves
        .iter()
        .filter_map(|c| c.delta_x.iter().find(|d| d.1 > 0.0).map(|d| ((d.0 as f64).log10(), d.1.log10())))
        .collect();
    let (x0, y0) = firsts.first().map(|f| (f.0, firsts.iter().map(|f| f.1).sum::<f64>() / firsts.len() as f64))?;
    let last = (*modes.iter().max()? as f64).log10();
    Some(Series {
        label: "n^(-2/3)".into(),
        points: vec![(x0, y0), (last, y0 - 2.0 / 3.0 * (last - x0))],
        style: Style::Line,
    })
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let modes = &summary.config.modes;
    let mut files = Vec::new();
    if !summary.curves.is_empty() {
        let x_series = summary
            .curves
            .iter()
            .map(|c| Series {
                label: format!("gamma = {}", c.row.gamma),
                points: c.points.iter().map(|p| ((p.0 as f64).log10(), p.1)).collect(),
                style: Style::LineAndPoints,
            })
            .collect();
        let stem_x = out.join("modes_x");
        plot::chart(
            &stem_x,
            &Chart {
                title: "Fig. S4, Model B: <X> vs number of modes n".into(),
                x_label: "log10 n".into(),
                y_label: "<X>".into(),
                series: x_series,
            },
        )?;
        let refs: Vec<&Curve> = summary.curves.iter().collect();
        let mut d_series: Vec<Series> = summary
            .curves
            .iter()
            .map(|c| delta_series(c, format!("gamma = {} (p = {:.2})", c.row.gamma, c.exponent)))
            .collect();
        d_series.extend(two_thirds_line(&refs, modes));
        let stem_d = out.join("modes_delta_x");
        plot::chart(
            &stem_d,
            &Chart {
                title: "Fig. S4 curves: delta X = 1 - <X>/X_c".into(),
                x_label: "log10 n".into(),
                y_label: "log10 delta X".into(),
                series: d_series,
            },
        )?;
        files.extend([stem_x.with_extension("png"), stem_d.with_extension("png")]);
    }
    for m in &summary.models {
        let rows: Vec<&Curve> = summary.table_si.iter().filter(|c| c.row.model == m.model).collect();
        let mut series: Vec<Series> =
            rows.iter().map(|c| delta_series(c, format!("{} (p = {:.2})", c.row.label, c.exponent))).collect();
        series.extend(two_thirds_line(&rows, modes));
        let (tag, name) = match m.model {
            Model::Floppy => ("a", "Model A"),
            Model::Rigid => ("b", "Model B"),
        };
        let stem = out.join(format!("modes_s5_{tag}"));
        plot::chart(
            &stem,
            &Chart {
                title: format!("Fig. S5{tag}, {name}: delta X vs n, Table SI rows (mean p = {:.3})", m.exponent),
                x_label: "log10 n".into(),
                y_label: "log10 delta X".into(),
                series,
            },
        )?;
        files.push(stem.with_extension("png"));
    }
    Ok(files)
}
