//! Figs. S4/S5: ⟨X⟩ against the number of modes n in the field (kₙ = n k₁, so k_c = 2πn/L), and
//! δX(n) = 1 − ⟨X⟩/X_c, which eq. S18 predicts to fall as n^(−2/3).
//!
//! Each curve is a [`Row`]: the model and (V₀, h_X, γ, C, L, R_s, N) of one line of the seed's
//! Table SI (Fig. S5: Model A rows 1–8, Model B rows 1–7) or one of Fig. S4's two curves (Model B,
//! R_s = 1, N = 32, (h_X, V₀) = (−1, 1), C = 0.5, γ ∈ {1, 2}; the seed does not give its γ).
//! Rows with identical parameters (S4's γ = 1 curve is Table SI's Model B row 2) are flown once.
//!
//! X_c (the saturation value) is not measurable at finite n; we fit ⟨X⟩(n) = X_c (1 − c n^p)
//! (least squares in X_c and X_c c for each p on a grid, best p kept). Eq. S18's n^(−2/3) is a
//! tail law (the ring must resolve the field's cut-off, k_c R_s ≫ 1), so the fit that is compared
//! with −2/3 ([`TailFit`]) uses only the n with k_c R_s = 2πn R_s/L ≥ `fit_kc_rs` (default 3:
//! n ≥ 10 for L/R_s = 20, n ≥ 20 for L/R_s = 40), with a parametric bootstrap interval (each
//! point redrawn from N(⟨X⟩, s.e.), refitted); `exponent` is the fit over every n (onset
//! included), kept to show how much the onset pulls it.
//!
//! Beside every row the summary carries the same fit applied to two deterministic mode sums of
//! that row's field (no flight): the total variance Σ E(kₙ)Δkₙ (the V*² of S16/S17, which
//! saturates as n^(−2/3)) and the mean-square velocity difference across the nearest-neighbour
//! spacing a = 2R_s sin(π/N), Σ E(kₙ)Δkₙ (1 − J₀(kₙ a)) (which saturates only once kₙ a ≫ 1).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stencil::formation::Model;

use super::batch::{self, Batch};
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

    /// k_c R_s = 2πn R_s/L of the field with n modes.
    pub fn kc_rs(&self, n: usize) -> f64 {
        std::f64::consts::TAU * n as f64 * self.radius / self.box_size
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
    /// Smallest k_c R_s of the tail fit (the n^(−2/3) law's range).
    #[serde(default = "default_fit_kc_rs")]
    pub fit_kc_rs: f64,
    /// Bootstrap resamples of the tail fit.
    #[serde(default = "default_bootstrap")]
    pub bootstrap: usize,
}

fn default_fit_kc_rs() -> f64 {
    3.0
}

fn default_bootstrap() -> usize {
    1000
}

impl Config {
    /// Fig. S4 (γ = 1, 2) and every Table SI row, n = 2 … 500, 50 realisations.
    pub fn paper() -> Self {
        let mut rows = vec![s4_row(1.0), s4_row(2.0)];
        rows.extend(table_si());
        Self {
            common: Common::paper(50),
            rows,
            modes: vec![2, 5, 10, 20, 50, 100, 200, 500],
            fit_kc_rs: default_fit_kc_rs(),
            bootstrap: default_bootstrap(),
        }
    }

    /// S4 at γ = 1, Table SI rows A1 and B1; 10 realisations of 40 000 steps (t = 40, averaged
    /// over t ∈ [20, 40]; 4000 steps did not reach the steady state).
    pub fn quick() -> Self {
        let t = table_si();
        Self {
            common: Common { ensembles: 10, steps: 40_000, ..Common::paper(10) },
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
    /// The fit over the tail k_c R_s ≥ `fit_kc_rs` (the one compared with −2/3).
    pub tail: Option<TailFit>,
}

/// ⟨X⟩(n) = X_c (1 − c n^p) fitted over the tail only, with a bootstrap interval for p.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TailFit {
    /// Smallest n in the fit.
    pub n_min: usize,
    pub points: usize,
    pub x_c: f64,
    pub exponent: f64,
    /// 2.5 % and 97.5 % bootstrap percentiles of p.
    pub ci: (f64, f64),
    pub resamples: usize,
    /// −2/3 lies inside `ci`.
    pub consistent_with_two_thirds: bool,
    /// δX(n) = 1 − ⟨X⟩/X_c with the tail's X_c, every n (the onset's too).
    pub delta_x: Vec<(usize, f64)>,
}

impl TailFit {
    /// The tail fit of (n, ⟨X⟩, s.e.) points for a row, `None` if fewer than 4 tail points.
    pub fn of(points: &[(usize, f64, f64)], row: &Row, kc_rs: f64, resamples: usize, seed: u64) -> Option<Self> {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let tail: Vec<&(usize, f64, f64)> = points.iter().filter(|p| row.kc_rs(p.0) >= kc_rs - 1e-9).collect();
        if tail.len() < 4 {
            return None;
        }
        let n: Vec<f64> = tail.iter().map(|p| p.0 as f64).collect();
        let y: Vec<f64> = tail.iter().map(|p| p.1).collect();
        let (x_c, _, exponent) = fit_saturation(&n, &y);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xb007);
        let z = Normal::new(0.0, 1.0).expect("unit normal");
        let mut ps: Vec<f64> = (0..resamples)
            .map(|_| {
                let yb: Vec<f64> = tail.iter().map(|p| p.1 + p.2 * z.sample(&mut rng)).collect();
                fit_saturation(&n, &yb).2
            })
            .collect();
        ps.sort_by(f64::total_cmp);
        let q = |f: f64| ps.get(((ps.len() as f64 - 1.0) * f).round() as usize).copied().unwrap_or(f64::NAN);
        let ci = (q(0.025), q(0.975));
        Some(Self {
            n_min: tail[0].0,
            points: tail.len(),
            x_c,
            exponent,
            ci,
            resamples,
            consistent_with_two_thirds: ci.0 <= -2.0 / 3.0 && -2.0 / 3.0 <= ci.1,
            delta_x: points.iter().map(|p| (p.0, 1.0 - p.1 / x_c)).collect(),
        })
    }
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
    /// Mean, min and max of the rows' tail exponents.
    #[serde(default)]
    pub tail_exponent: (f64, f64, f64),
    /// Labels of the rows whose tail interval contains −2/3.
    #[serde(default)]
    pub consistent_rows: Vec<String>,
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

/// Job j is realisation j mod E of mode count (j div E) mod M of distinct flight j div (E M)
/// (E realisations, M mode counts); its outcome is that flight's second-half ⟨X⟩.
impl Batch for Config {
    type Outcome = f64;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.flights().0.len() * self.modes.len() * self.common.ensembles
    }

    fn job(&self, j: usize, ctx: &Context<'_>) -> Result<f64, ExperimentError> {
        let c = &self.common;
        let (e, m_count) = (c.ensembles, self.modes.len());
        let (u, m, r) = (j / (e * m_count), (j / e) % m_count, (j % e) as u64);
        let row = &self.rows[self.flights().0[u]];
        let n_modes = self.modes[m];
        let wind = SyntheticParams { c: row.c, n_modes, ..c.synthetic(row.v0, row.box_size) };
        let controller = ControllerSpec::non_affine(row.model, row.h_x);
        let swarm = SwarmSpec { n_bots: row.n_bots, radius: row.radius, controller };
        let plant = PlantParams { dt: c.dt, gamma: row.gamma, ..Default::default() };
        let mut x = SteadyMean::default();
        let flight =
            Flight { swarm: &swarm, plant: &plant, wind: &synthetic_factory(&wind), steps: c.steps, modes: n_modes };
        fly(flight, r, ctx.meter, |s, p, _| x.push(s, c.steps, p.x()))?;
        (ctx.progress)(1);
        Ok(x.mean())
    }

    fn summarise(&self, res: Vec<f64>) -> Result<Summary, ExperimentError> {
        let (e, m_count) = (self.common.ensembles, self.modes.len());
        let map = self.flights().1;
        let points: Vec<Vec<(usize, f64, f64)>> = (0..self.rows.len())
            .map(|i| {
                let u = map[i];
                self.modes
                    .iter()
                    .enumerate()
                    .map(|(m, &n)| {
                        let start = (u * m_count + m) * e;
                        let xs = &res[start..start + e];
                        let (mean, sd) = mean_std(xs);
                        (n, mean, sd / (xs.len().max(2) as f64 - 1.0).sqrt())
                    })
                    .collect()
            })
            .collect();
        Ok(analyse(self, points))
    }
}

pub fn run(cfg: &Config, ctx: &Context<'_>) -> Result<Summary, ExperimentError> {
    batch::run_all(cfg, ctx)
}

/// Refits a finished run's ⟨X⟩(n) points (e.g. a stored summary.json) with `cfg`'s fit range.
pub fn refit(old: &Summary, fit_kc_rs: f64, bootstrap: usize) -> Summary {
    let cfg = Config { fit_kc_rs, bootstrap, ..old.config.clone() };
    let by_label = |r: &Row| {
        old.curves
            .iter()
            .chain(&old.table_si)
            .find(|c| c.row.label == r.label)
            .map(|c| c.points.clone())
            .unwrap_or_default()
    };
    let points = cfg.rows.iter().map(by_label).collect();
    analyse(&cfg, points)
}

/// The fits of every row from its (n, ⟨X⟩, s.e.) points (`points[i]` belongs to `cfg.rows[i]`).
fn analyse(cfg: &Config, points: Vec<Vec<(usize, f64, f64)>>) -> Summary {
    let (mut curves, mut table) = (Vec::new(), Vec::new());
    for (row, points) in cfg.rows.iter().zip(points) {
        let s = Saturation::of(&points.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
        let tail = TailFit::of(&points, row, cfg.fit_kc_rs, cfg.bootstrap, cfg.common.seed);
        let curve = Curve {
            row: row.clone(),
            points,
            x_c: s.x_c,
            c: s.c,
            exponent: s.exponent,
            delta_x: s.delta_x,
            delta_x_slope: s.delta_x_slope,
            mode_sums: row_mode_sums(row, &cfg.modes),
            tail,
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
            let tails: Vec<&TailFit> = rows.iter().filter_map(|c| c.tail.as_ref()).collect();
            let te = tails.iter().map(|t| t.exponent);
            let tail_exponent = (
                te.clone().sum::<f64>() / tails.len().max(1) as f64,
                te.clone().fold(f64::INFINITY, f64::min),
                te.fold(f64::NEG_INFINITY, f64::max),
            );
            let consistent_rows = rows
                .iter()
                .filter(|c| c.tail.as_ref().is_some_and(|t| t.consistent_with_two_thirds))
                .map(|c| c.row.label.clone())
                .collect();
            Some(ModelExponent {
                tail_exponent,
                consistent_rows,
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
    Summary { config: cfg.clone(), curves, table_si: table, models, exponent }
}

/// δX of a curve with its tail's X_c over the tail, labelled with p and its interval.
fn delta_series(c: &Curve, label: &str) -> Option<Series> {
    let t = c.tail.as_ref()?;
    Some(Series {
        label: format!("{label}: p = {:.2} [{:.2}, {:.2}]", t.exponent, t.ci.0, t.ci.1),
        points: t.delta_x.iter().filter(|d| d.1 > 0.0 && d.0 >= t.n_min).map(|d| (d.0 as f64, d.1)).collect(),
        style: Style::LineAndPoints,
    })
}

/// The onset points (k_c R_s below the fit range) of all curves, as one series.
fn onset_series(curves: &[&Curve], kc_rs: f64) -> Series {
    let points = curves
        .iter()
        .filter_map(|c| c.tail.as_ref())
        .flat_map(|t| t.delta_x.iter().filter(|d| d.1 > 0.0 && d.0 < t.n_min).map(|d| (d.0 as f64, d.1)))
        .collect();
    Series { label: format!("onset, k_c R_s < {kc_rs} (not fitted)"), points, style: Style::Points }
}

/// A n^(−2/3) line through the mean of the curves' first tail δX.
fn two_thirds_line(curves: &[&Curve], modes: &[usize]) -> Option<Series> {
    let firsts: Vec<(f64, f64)> = curves
        .iter()
        .filter_map(|c| c.tail.as_ref())
        .filter_map(|t| t.delta_x.iter().find(|d| d.0 >= t.n_min && d.1 > 0.0).map(|d| (d.0 as f64, d.1)))
        .collect();
    let x0 = firsts.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
    let y0 = (firsts.iter().map(|f| f.1.ln()).sum::<f64>() / firsts.len().max(1) as f64).exp();
    let last = *modes.iter().max()? as f64;
    (!firsts.is_empty()).then(|| Series {
        label: "n^(-2/3)".into(),
        points: vec![(x0, y0), (last, y0 * (last / x0).powf(-2.0 / 3.0))],
        style: Style::Line,
    })
}

/// δX against n for some curves: tails, onsets, and the n^(−2/3) line, log–log.
fn delta_chart(title: String, curves: &[&Curve], cfg: &Config, label: impl Fn(&Curve) -> String) -> Chart {
    let mut series: Vec<Series> = curves.iter().filter_map(|c| delta_series(c, &label(c))).collect();
    series.push(onset_series(curves, cfg.fit_kc_rs));
    series.extend(two_thirds_line(curves, &cfg.modes));
    Chart {
        title,
        x_label: "number of modes n (k_c = 2 pi n / L)".into(),
        y_label: "delta X = 1 - <X>/X_c (dimensionless)".into(),
        series,
        log_x: true,
        log_y: true,
    }
}

pub fn plot(summary: &Summary, out: &Path) -> Result<Vec<PathBuf>, ExperimentError> {
    let cfg = &summary.config;
    let kc = cfg.fit_kc_rs;
    let mut files = Vec::new();
    if !summary.curves.is_empty() {
        let x_series = summary
            .curves
            .iter()
            .map(|c| Series {
                label: format!("gamma = {}", c.row.gamma),
                points: c.points.iter().map(|p| (p.0 as f64, p.1)).collect(),
                style: Style::LineAndPoints,
            })
            .collect();
        let stem_x = out.join("modes_x");
        let chart = Chart {
            title: "Fig. S4, Model B: <X> vs number of modes n".into(),
            x_label: "number of modes n".into(),
            y_label: "<X> (dimensionless)".into(),
            series: x_series,
            log_x: true,
            ..Default::default()
        };
        plot::chart(&stem_x, &chart)?;
        let refs: Vec<&Curve> = summary.curves.iter().collect();
        let title = format!("Fig. S4 curves: delta X, tail fit k_c R_s >= {kc}");
        let stem_d = out.join("modes_delta_x");
        plot::chart(&stem_d, &delta_chart(title, &refs, cfg, |c| format!("gamma = {}", c.row.gamma)))?;
        files.extend([stem_x.with_extension("png"), stem_d.with_extension("png")]);
    }
    for m in &summary.models {
        let rows: Vec<&Curve> = summary.table_si.iter().filter(|c| c.row.model == m.model).collect();
        let (tag, name) = match m.model {
            Model::Floppy => ("a", "Model A"),
            Model::Rigid => ("b", "Model B"),
        };
        let title = format!("Fig. S5{tag}, {name}: delta X, tail k_c R_s >= {kc} (mean p = {:.2})", m.tail_exponent.0);
        let stem = out.join(format!("modes_s5_{tag}"));
        plot::chart(&stem, &delta_chart(title, &rows, cfg, |c| c.row.label.clone()))?;
        files.push(stem.with_extension("png"));
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// ⟨X⟩ = X_c (1 − c n^p) on the paper's n, with a different law over the onset n < 10.
    fn law(x_c: f64, c: f64, p: f64, se: f64) -> Vec<(usize, f64, f64)> {
        Config::paper()
            .modes
            .iter()
            .map(|&n| (n, x_c * (1.0 - c * (n as f64).powf(p)) * if n < 10 { 0.3 } else { 1.0 }, se))
            .collect()
    }

    #[test]
    fn the_tail_fit_ignores_the_onset_and_its_interval_covers_the_law() {
        let row = s4_row(1.0);
        let pts = law(1e-3, 0.9, -2.0 / 3.0, 2e-6);
        let t = TailFit::of(&pts, &row, 3.0, 400, 1).unwrap();
        assert_eq!((t.n_min, t.points), (10, 5 + 1));
        assert!((t.exponent + 2.0 / 3.0).abs() < 0.01, "p = {}", t.exponent);
        assert!(t.consistent_with_two_thirds, "ci {:?}", t.ci);
        // The all-n fit is pulled away by the onset, as in the issue.
        let all = Saturation::of(&pts.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
        assert!((all.exponent + 2.0 / 3.0).abs() > 0.1, "all-n p = {}", all.exponent);
    }

    #[test]
    fn a_law_far_from_two_thirds_is_reported_inconsistent() {
        let t = TailFit::of(&law(1e-3, 0.9, -0.25, 1e-6), &s4_row(1.0), 3.0, 200, 1).unwrap();
        assert!(!t.consistent_with_two_thirds && t.ci.1 < -0.2 && t.ci.0 > -0.3, "ci {:?}", t.ci);
    }

    #[test]
    fn the_fit_range_follows_k_c_r_s() {
        let t = table_si();
        // B5: L/R_s = 40 needs n ≥ 20; A8: L = 40, R_s = 2 is L/R_s = 20, n ≥ 10.
        assert_eq!(TailFit::of(&law(1.0, 0.5, -0.6, 1e-4), &t[12], 3.0, 10, 1).unwrap().n_min, 20);
        assert_eq!(TailFit::of(&law(1.0, 0.5, -0.6, 1e-4), &t[7], 3.0, 10, 1).unwrap().n_min, 10);
    }

    proptest! {
        #[test]
        fn exact_tail_data_give_back_their_exponent(p in -1.5f64..-0.2, c in 0.1f64..0.95, x_c in 1e-6f64..1.0) {
            let t = TailFit::of(&law(x_c, c, p, 0.0), &s4_row(1.0), 3.0, 5, 3).unwrap();
            prop_assert!((t.exponent - p).abs() <= 0.0051, "fitted {} for {}", t.exponent, p);
            prop_assert!((t.x_c / x_c - 1.0).abs() < 0.02);
        }
    }
}
