//! The DNS slope gap (issue 25, item 3): why Model B's S_F(r) is flatter than the flow's S_U(r)
//! in the DNS (Fig. 4b: slope 0.51–0.56 at the optimum against the Eulerian 0.72). One cell
//! (γ, |h_X|) of the Fig. 4b set-up, its realisations, and per r bin over the second half:
//! - S_F/γ² of the forces as flown, and of the forces without their breathing mode
//!   (`stencil::probe::breathing`);
//! - the Eulerian S_U (random chords near the ring, as Fig. 4b samples it);
//! - the Lagrangian S_U: the wind at the bots on the same pairs as S_F (the sampling);
//! - S_Ū: the wind at the bots averaged along their paths over the loop's time τ = γ/|h_X|
//!   (exponentially, every step): the time-averaging hypothesis;
//!
//! and per ring mode m (Fourier components of the radial and tangential parts against the slot
//! index): the power ratio ⟨|F_m|²⟩/(γ²⟨|U_m|²⟩), the coherent gain −Re⟨F_m U_m*⟩/(γ⟨|U_m|²⟩)
//! (both 1 where F = −γU in that mode) and ⟨|Ū_m|²⟩/⟨|U_m|²⟩. The flow is not disturbed by the
//! swarm: the plant reads the wind and never writes it (one-way coupling, [`Plant::step`]).

use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};
use stencil::formation::{Model, Point};

use super::structure::{bin_of, loglog_slope, runs_of, Config, Profile, Sampler, Sums};
use super::{centroid, fly, fly_shared, Context, ControllerSpec, ExperimentError, Flight, SharedFlow, WindFactory};
use crate::plant::Plant;
use crate::wind::WindField;

/// Per-mode sums over the samples: |F_m|², |U_m|², Re and Im of F_m U_m*, |Ū_m|² (m = 0 … N/2).
#[derive(Clone, Debug, Default)]
struct ModeSums {
    f: Vec<f64>,
    u: Vec<f64>,
    fu: Vec<f64>,
    fu_im: Vec<f64>,
    ubar: Vec<f64>,
}

impl ModeSums {
    fn new(m: usize) -> Self {
        let z = vec![0.0; m];
        Self { f: z.clone(), u: z.clone(), fu: z.clone(), fu_im: z.clone(), ubar: z }
    }

    fn add(&mut self, o: &ModeSums) {
        for (a, b) in [
            (&mut self.f, &o.f),
            (&mut self.u, &o.u),
            (&mut self.fu, &o.fu),
            (&mut self.fu_im, &o.fu_im),
            (&mut self.ubar, &o.ubar),
        ] {
            a.iter_mut().zip(b).for_each(|(a, b)| *a += b);
        }
    }
}

/// One realisation's observer: Fig. 4b's sampler and the gap's own sums.
struct Gap<'a> {
    base: Sampler<'a>,
    edges: &'a [f64],
    steps: usize,
    every: usize,
    /// dt/τ of the exponential average along the paths.
    alpha: f64,
    ubar: Vec<Point<2>>,
    sl: Sums,
    sbar: Sums,
    snb: Sums,
    modes: ModeSums,
}

impl<'a> Gap<'a> {
    fn new(cfg: &'a Config, edges: &'a [f64], realisation: u64, alpha: f64) -> Self {
        let b = cfg.bins;
        Self {
            base: Sampler::new(cfg, edges, realisation),
            edges,
            steps: cfg.common.steps,
            every: cfg.sample_every,
            alpha,
            ubar: Vec::new(),
            sl: Sums::new(b),
            sbar: Sums::new(b),
            snb: Sums::new(b),
            modes: ModeSums::new(cfg.n_bots / 2 + 1),
        }
    }

    fn observe(&mut self, s: usize, p: &Plant, w: &dyn WindField) {
        self.base.observe(s, p, w);
        let u = p.wind_at_bots();
        if self.ubar.is_empty() {
            self.ubar = u.to_vec();
        }
        self.ubar.iter_mut().zip(u).for_each(|(b, u)| *b += (u - *b) * self.alpha);
        if 2 * s <= self.steps || s % self.every != 0 {
            return;
        }
        let x = p.positions();
        let known: Vec<Option<Point<2>>> = x.iter().copied().map(Some).collect();
        let f: Vec<Option<Point<2>>> = p.forces().iter().copied().map(Some).collect();
        let nb: Vec<Point<2>> = stencil::probe::breathing::without_breathing(&known, &f)
            .into_iter()
            .map(|v| v.unwrap_or_default())
            .collect();
        add_pairs(&mut self.sl, self.edges, x, u);
        add_pairs(&mut self.sbar, self.edges, x, &self.ubar);
        add_pairs(&mut self.snb, self.edges, x, &nb);
        let (fm, um, bm) = (ring_modes(x, p.forces()), ring_modes(x, u), ring_modes(x, &self.ubar));
        let m = &mut self.modes;
        for k in 0..m.f.len() {
            m.f[k] += fm[k].0.norm_sqr() + fm[k].1.norm_sqr();
            m.u[k] += um[k].0.norm_sqr() + um[k].1.norm_sqr();
            let c = fm[k].0 * um[k].0.conj() + fm[k].1 * um[k].1.conj();
            (m.fu[k], m.fu_im[k]) = (m.fu[k] + c.re, m.fu_im[k] + c.im);
            m.ubar[k] += bm[k].0.norm_sqr() + bm[k].1.norm_sqr();
        }
    }
}

/// Adds ((vᵢ − vⱼ)·r̂ᵢⱼ)² of every pair to its bin of `edges`.
fn add_pairs(sums: &mut Sums, edges: &[f64], x: &[Point<2>], v: &[Point<2>]) {
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let d = x[i] - x[j];
            let len = d.norm();
            if let Some(k) = bin_of(edges, len) {
                sums.s[k] += ((v[i] - v[j]).dot(&d) / len).powi(2);
                sums.n[k] += 1;
            }
        }
    }
}

/// (radial, tangential) Fourier coefficients of `v` on the ring at `x`, m = 0 … N/2, against
/// the slot index (phase 2πmi/N), radial and tangential about the centroid.
fn ring_modes(x: &[Point<2>], v: &[Point<2>]) -> Vec<(Complex64, Complex64)> {
    let n = x.len();
    let c = centroid(x);
    let rt: Vec<(f64, f64)> = x
        .iter()
        .zip(v)
        .map(|(p, v)| {
            let e = (p - c).normalize();
            (v.dot(&e), v.dot(&Point::<2>::new(-e.y, e.x)))
        })
        .collect();
    (0..=n / 2)
        .map(|m| {
            rt.iter().enumerate().fold((Complex64::default(), Complex64::default()), |(a, b), (i, (r, t))| {
                let ph = Complex64::from_polar(1.0 / n as f64, -std::f64::consts::TAU * (m * i) as f64 / n as f64);
                (a + ph * r, b + ph * t)
            })
        })
        .collect()
}

/// What the gap run measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GapSummary {
    pub gamma: f64,
    pub abs_h_x: f64,
    pub mass: f64,
    /// "rigid" (Model B, Fig. 4b's) or "floppy" (Model A, no ghosts).
    pub model: String,
    pub tau_s: f64,
    pub realisations: usize,
    pub steps: usize,
    pub wind: String,
    /// Per bin: r, S_F/γ², S_F/γ² without the breathing mode, Eulerian, Lagrangian, S_Ū.
    pub bins: Vec<GapBin>,
    /// Log–log slopes over all bins with samples: the same five curves.
    pub slopes: GapSlopes,
    /// Per ring mode m ≥ 1.
    pub modes: Vec<GapMode>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GapBin {
    pub r: f64,
    pub s_f: f64,
    pub s_f_no_breathing: f64,
    pub eulerian: f64,
    pub lagrangian: f64,
    pub averaged: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GapSlopes {
    pub s_f: f64,
    pub s_f_no_breathing: f64,
    pub eulerian: f64,
    pub lagrangian: f64,
    pub averaged: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GapMode {
    pub m: usize,
    pub power_ratio: f64,
    pub coherent_gain: f64,
    /// Im⟨F_m U_m*⟩/(γ⟨|U_m|²⟩): the part of F in quadrature with U (a lagging response).
    pub quadrature_gain: f64,
    pub averaged_over_instant: f64,
}

/// The flow the cell flies: a frozen field per realisation, or one shared evolving one.
pub enum GapFlow<'a> {
    Frozen(&'a WindFactory<'a>),
    Evolving(SharedFlow),
}

/// What the cell flies beyond Fig. 4b's Model B: the bots' mass (the paper's 1; lighter bots
/// test the inertia hypothesis) and the model (Model A has no ghosts: the ghosts' hypothesis).
#[derive(Clone, Copy, Debug)]
pub struct Variant {
    pub mass: f64,
    pub model: Model,
}

/// Flies the one cell of `cfg` (its first γ and |h_X|) in `flow` as `variant` and sums the
/// gap's curves.
pub fn run(
    cfg: &Config,
    ctx: &Context<'_>,
    flow: GapFlow<'_>,
    wind: &str,
    variant: Variant,
) -> Result<GapSummary, ExperimentError> {
    let edges = cfg.edges();
    let (gamma, h) = (cfg.gammas[0], cfg.abs_h_x[0]);
    let tau = gamma / h;
    let alpha = (cfg.common.dt / tau).min(1.0);
    let mut runs: Vec<_> = runs_of(cfg).into_iter().filter(|(g, k, _)| *g == 0 && *k == 0).map(|r| r.2).collect();
    for r in &mut runs {
        r.plant.mass = variant.mass;
        r.swarm.controller = ControllerSpec::non_affine(variant.model, -h);
    }
    let mut gaps: Vec<Gap<'_>> = runs.iter().map(|r| Gap::new(cfg, &edges, r.realisation, alpha)).collect();
    match flow {
        GapFlow::Frozen(wind) => {
            gaps.par_iter_mut().zip(&runs).try_for_each(|(g, run)| {
                let flight = Flight { swarm: &run.swarm, plant: &run.plant, wind, steps: cfg.common.steps, modes: 0 };
                fly(flight, run.realisation, ctx.meter, |s, p, w| g.observe(s, p, w))?;
                (ctx.progress)(1);
                Ok::<(), ExperimentError>(())
            })?;
        }
        GapFlow::Evolving(mut shared) => {
            fly_shared(&runs, &mut shared, cfg.common.steps, 0, ctx.meter, &mut gaps, |o, s, p, w| o.observe(s, p, w))?;
            (ctx.progress)(runs.len() as u64);
        }
    }
    let mut s = summarise(cfg, &edges, gaps, wind, tau);
    (s.mass, s.model) = (variant.mass, format!("{:?}", variant.model).to_lowercase());
    Ok(s)
}

/// The curves and modes from the realisations' sums.
fn summarise(cfg: &Config, edges: &[f64], gaps: Vec<Gap<'_>>, wind: &str, tau: f64) -> GapSummary {
    let b = cfg.bins;
    let (mut sf, mut se, mut sl, mut sbar, mut snb) =
        (Sums::new(b), Sums::new(b), Sums::new(b), Sums::new(b), Sums::new(b));
    let m = cfg.n_bots / 2 + 1;
    let mut modes = ModeSums::new(m);
    let realisations = gaps.len();
    for g in gaps {
        sf.add(&g.base.sf);
        se.add(&g.base.se);
        sl.add(&g.sl);
        sbar.add(&g.sbar);
        snb.add(&g.snb);
        modes.add(&g.modes);
    }
    let g2 = cfg.gammas[0].powi(2);
    let scaled = |p: Profile| -> Profile { p.into_iter().map(|(r, s)| (r, s / g2)).collect() };
    let (pf, pnb, pe, pl, pb) = (
        scaled(sf.profile(edges)),
        scaled(snb.profile(edges)),
        se.profile(edges),
        sl.profile(edges),
        sbar.profile(edges),
    );
    let at = |p: &Profile, r: f64| p.iter().find(|q| (q.0 - r).abs() < 1e-12).map_or(f64::NAN, |q| q.1);
    let bins = pf
        .iter()
        .map(|&(r, s)| GapBin {
            r,
            s_f: s,
            s_f_no_breathing: at(&pnb, r),
            eulerian: at(&pe, r),
            lagrangian: at(&pl, r),
            averaged: at(&pb, r),
        })
        .collect();
    let slopes = GapSlopes {
        s_f: loglog_slope(&pf),
        s_f_no_breathing: loglog_slope(&pnb),
        eulerian: loglog_slope(&pe),
        lagrangian: loglog_slope(&pl),
        averaged: loglog_slope(&pb),
    };
    let gamma = cfg.gammas[0];
    let modes = (1..m)
        .map(|k| GapMode {
            m: k,
            power_ratio: modes.f[k] / (g2 * modes.u[k]),
            coherent_gain: -modes.fu[k] / (gamma * modes.u[k]),
            quadrature_gain: modes.fu_im[k] / (gamma * modes.u[k]),
            averaged_over_instant: modes.ubar[k] / modes.u[k],
        })
        .collect();
    GapSummary {
        gamma,
        abs_h_x: cfg.abs_h_x[0],
        mass: 1.0,
        model: "rigid".into(),
        tau_s: tau,
        realisations,
        steps: cfg.common.steps,
        wind: wind.into(),
        bins,
        slopes,
        modes,
    }
}

/// The summary as printed: the bins, the slopes and a few modes.
pub fn lines(s: &GapSummary) -> Vec<String> {
    let mut out = vec![format!(
        "DNS gap: {} flow, model {}, γ = {}, |h_X| = {}, mass {} (τ = γ/|h_X| = {:.3}), {} realisations × {} steps, second half",
        s.wind, s.model, s.gamma, s.abs_h_x, s.mass, s.tau_s, s.realisations, s.steps
    )];
    out.push(
        "   r       S_F/γ²     S_F/γ² (no breathing)  Eulerian S_U  Lagrangian S_U  S_Ū (τ-averaged)  S_F/(γ² S_L)"
            .into(),
    );
    for b in &s.bins {
        out.push(format!(
            "  {:6.3}  {:.4e}  {:.4e}            {:.4e}    {:.4e}      {:.4e}        {:.3}",
            b.r,
            b.s_f,
            b.s_f_no_breathing,
            b.eulerian,
            b.lagrangian,
            b.averaged,
            b.s_f / b.lagrangian
        ));
    }
    let q = &s.slopes;
    out.push(format!(
        "  slopes: S_F {:.3}, S_F no breathing {:.3}, Eulerian {:.3}, Lagrangian {:.3}, τ-averaged {:.3}",
        q.s_f, q.s_f_no_breathing, q.eulerian, q.lagrangian, q.averaged
    ));
    out.push("   m   |F_m|²/(γ²|U_m|²)  coherent gain  quadrature  |Ū_m|²/|U_m|²".into());
    for md in s.modes.iter().filter(|md| md.m <= 8 || md.m % 8 == 0) {
        out.push(format!(
            "  {:3}   {:.3}              {:.3}          {:.3}       {:.3}",
            md.m, md.power_ratio, md.coherent_gain, md.quadrature_gain, md.averaged_over_instant
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize) -> Vec<Point<2>> {
        (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / n as f64;
                Point::<2>::new(a.cos(), a.sin())
            })
            .collect()
    }

    /// A radial field cos(3θ) has all its power in m = 3, radial, amplitude ½ (the ± m pair).
    #[test]
    fn a_pure_radial_mode_lands_in_its_own_mode_and_component() {
        let x = ring(16);
        let v: Vec<Point<2>> = x.iter().map(|p| *p * (3.0 * p.y.atan2(p.x)).cos()).collect();
        let m = ring_modes(&x, &v);
        assert_eq!(m.len(), 9);
        for (k, (r, t)) in m.iter().enumerate() {
            let want = if k == 3 { 0.5 } else { 0.0 };
            assert!((r.norm() - want).abs() < 1e-12, "m = {k}: radial {}", r.norm());
            assert!(t.norm() < 1e-12, "m = {k}: tangential {}", t.norm());
        }
    }

    /// A uniform wind has no longitudinal increments; a uniform strain v = s x has
    /// ((vᵢ − vⱼ)·r̂)² = s² r² on every pair.
    #[test]
    fn pair_increments_vanish_for_translation_and_grow_as_r_squared_for_strain() {
        let x = ring(8);
        let edges = [0.1, 1.0, 2.1];
        let mut sums = Sums::new(2);
        add_pairs(&mut sums, &edges, &x, &[Point::<2>::new(0.3, -0.2); 8]);
        assert_eq!(sums.n.iter().sum::<u64>(), 28);
        assert!(sums.s.iter().all(|s| s.abs() < 1e-24));
        let mut sums = Sums::new(2);
        let v: Vec<Point<2>> = x.iter().map(|p| *p * 0.5).collect();
        add_pairs(&mut sums, &edges, &x, &v);
        let mut want = [0.0; 2];
        for i in 0..8 {
            for j in i + 1..8 {
                let r = (x[i] - x[j]).norm();
                want[bin_of(&edges, r).unwrap()] += 0.25 * r * r;
            }
        }
        for (k, (got, want)) in sums.s.iter().zip(want).enumerate() {
            assert!((got - want).abs() < 1e-12, "bin {k}: {got} vs {want}");
        }
    }
}
