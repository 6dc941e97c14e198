//! The seed paper's numerical experiments, one module each, sharing a small core: a swarm
//! ([`SwarmSpec`]) in a wind realisation, stepped by the [`crate::plant`] with an observer.
//!
//! Conventions (all experiments): the ring is centred on the bots' origin, which sits at the
//! centre of the field's box (`offset` = (L/2, L/2)); bots start at their reference positions
//! with v = U; ⟨X⟩ is the time average over the second half of the run (the first half is the
//! transient), then averaged over realisations. Realisation r of a point uses ChaCha8 stream r
//! of the seed, so every controller in one experiment flies the same flows.
//!
//! Each experiment's `Config` and `Summary` are the schema of the summary.json it writes (and
//! of its shards): the ring's fields (`n_bots`, `radius`, `box_size`, …) repeat from one to the
//! next on purpose, flat in every file as the paper's tables give them, rather than nested in a
//! shared struct that would change every published summary's layout.

pub mod batch;
pub mod dns_gap;
pub mod dns_spectrum;
pub mod harmonic;
pub mod modes;
pub mod plot;
pub mod power;
pub mod scaling;
pub mod snapshots;
pub mod structure;

use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};
use stencil::formation::swarm::{FloppySpec, RigidSpec};
use stencil::formation::{FormationError, Harmonic, Model, Pattern, Point, Swarm};

use crate::plant::{Controller, Plant, PlantError, PlantParams};
use crate::wind::dns::{Dns, DnsWind, Evolution, SiScale};
use crate::wind::synthetic::{ParamError, PhaseMode};
use crate::wind::{Shifted, Synthetic, SyntheticParams, WindField};

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    #[error(transparent)]
    Formation(#[from] FormationError),
    #[error(transparent)]
    Plant(#[from] PlantError),
    #[error(transparent)]
    Wind(#[from] ParamError),
    #[error("experiment: {0}")]
    Invalid(String),
    #[error("writing {path}: {message}")]
    Output { path: String, message: String },
}

/// The controller flying the ring.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum ControllerSpec {
    /// Model A, non-affine forces with strength h_X.
    Floppy {
        h_x: f64,
    },
    /// Model B (ghost rings), strength h_X.
    Rigid {
        h_x: f64,
    },
    /// Nearest-neighbour springs of stiffness K (eq. S15).
    Harmonic {
        k: f64,
    },
    None,
}

impl ControllerSpec {
    /// The non-affine controller of `model` with strength h_X.
    pub fn non_affine(model: Model, h_x: f64) -> Self {
        match model {
            Model::Floppy => Self::Floppy { h_x },
            Model::Rigid => Self::Rigid { h_x },
        }
    }

    pub fn label(&self) -> String {
        match self {
            ControllerSpec::Floppy { h_x } => format!("Model A (h_X={h_x})"),
            ControllerSpec::Rigid { h_x } => format!("Model B (h_X={h_x})"),
            ControllerSpec::Harmonic { k } => format!("springs (K={k})"),
            ControllerSpec::None => "no control".into(),
        }
    }
}

/// A ring of `n_bots` of radius `radius` under a controller.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SwarmSpec {
    pub n_bots: usize,
    pub radius: f64,
    pub controller: ControllerSpec,
}

impl SwarmSpec {
    pub fn pattern(&self) -> Result<Pattern<2>, ExperimentError> {
        Ok(Pattern::ring(self.n_bots, self.radius)?)
    }

    pub fn build(&self, pattern: &Pattern<2>) -> Result<Controller, ExperimentError> {
        let swarm = |h_x: f64, model| -> Result<Controller, ExperimentError> {
            let s = Swarm::new(pattern, &FloppySpec { h_x, neighbours: None }, &RigidSpec::with_h_x(h_x), model)?;
            Ok(Controller::NonAffine(Box::new(s)))
        };
        match self.controller {
            ControllerSpec::Floppy { h_x } => swarm(h_x, Model::Floppy),
            ControllerSpec::Rigid { h_x } => swarm(h_x, Model::Rigid),
            ControllerSpec::Harmonic { k } => Ok(Controller::Harmonic(Harmonic::ring(pattern, k)?)),
            ControllerSpec::None => Ok(Controller::None),
        }
    }
}

/// Shared run sizes of an experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Common {
    pub ensembles: usize,
    pub steps: usize,
    pub seed: u64,
    pub dt: f64,
    pub n_modes: usize,
    /// Time phase of the synthetic field (default literal: λω⁰t, jumps at each λ re-draw).
    #[serde(default)]
    pub phase: PhaseMode,
}

impl Common {
    /// The paper's sizes: δt = 0.001, 10⁵ steps, N_k = 500.
    pub fn paper(ensembles: usize) -> Self {
        Self { ensembles, steps: 100_000, seed: 1, dt: 0.001, n_modes: 500, phase: PhaseMode::Literal }
    }

    /// The synthetic field of these modes, seed and phase at r.m.s. V₀ in a box of side ζ.
    pub fn synthetic(&self, v0: f64, zeta: f64) -> SyntheticParams {
        SyntheticParams { v0, n_modes: self.n_modes, zeta, seed: self.seed, phase: self.phase, ..Default::default() }
    }
}

/// Makes wind realisation r (the structure experiment can be handed another field, e.g. DNS).
pub type WindFactory<'a> = dyn Fn(u64) -> Result<Box<dyn WindField>, ExperimentError> + Sync + 'a;

/// Synthetic wind with the box centre at the bots' origin.
pub fn synthetic_centred(params: &SyntheticParams) -> SyntheticParams {
    SyntheticParams { offset: [params.zeta / 2.0, params.zeta / 2.0], ..params.clone() }
}

/// A factory of DNS realisations (Fig. 4b): the spun-up flow, rescaled so that its r.m.s.
/// velocity is 1 (the synthetic runs' scale at V₀ = 1, so the same γ and |h_X| grids apply),
/// seen from a uniformly random offset in its 2π-periodic box for each realisation.
pub fn dns_factory(
    dns: Dns,
    evolution: Evolution,
    seed: u64,
) -> impl Fn(u64) -> Result<Box<dyn WindField>, ExperimentError> + Sync {
    let scale = dns_unit_scale(&dns);
    move |r| {
        let offset = dns_offset(seed, r);
        let inner = DnsWind::new(dns.clone(), evolution, scale, 2).boxed();
        Ok(Box::new(Shifted { inner, offset }) as Box<dyn WindField>)
    }
}

/// The per-realisation offset of [`dns_factory`] and [`dns_shared`] (uniform in the 2π box,
/// ChaCha8 stream r of `seed`), so the frozen and the evolving runs start at the same places.
fn dns_offset(seed: u64, r: u64) -> Point<2> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xd45);
    rng.set_stream(r);
    let tau = std::f64::consts::TAU;
    Point::<2>::new(rng.random_range(0.0..tau), rng.random_range(0.0..tau))
}

/// The DNS scaled to unit r.m.s. velocity (see [`dns_factory`]).
fn dns_unit_scale(dns: &Dns) -> SiScale {
    SiScale { length_m: 1.0, time_s: (2.0 * dns.energy()).sqrt() }
}

/// One evolving field that every run of an experiment flies through in lock step (the flow does
/// not depend on the swarms, so one solver serves them all); realisation r sees it from
/// `offset(r)`.
pub struct SharedFlow {
    pub field: Box<dyn WindField + Sync>,
    pub offset: Box<dyn Fn(u64) -> Point<2> + Sync>,
}

/// Fig. 4b in the evolving DNS: one solver, unit r.m.s. velocity, realisation r at the offset
/// [`dns_factory`] gives it (so a frozen and an evolving run start from the same places).
pub fn dns_shared(dns: Dns, seed: u64) -> SharedFlow {
    let scale = dns_unit_scale(&dns);
    SharedFlow {
        field: Box::new(DnsWind::new(dns, Evolution::Evolving, scale, 2)),
        offset: Box::new(move |r| dns_offset(seed, r)),
    }
}

/// A run's view of a [`SharedFlow`]: U'(r) = U(r + offset). Its `advance` moves only its own
/// clock; the shared field is advanced once per step by [`fly_shared`].
struct View<'a> {
    field: &'a (dyn WindField + Sync),
    offset: Point<2>,
    time: f64,
}

impl View<'_> {
    fn shifted(&self, points: &[Point<2>]) -> Vec<Point<2>> {
        points.iter().map(|p| p + self.offset).collect()
    }
}

impl WindField for View<'_> {
    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, dt: f64) {
        self.time += dt;
        debug_assert_eq!(self.time, self.field.time(), "the shared field leads the runs by one step");
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        self.field.velocity(&self.shifted(points), out);
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        self.field.vorticity(&self.shifted(points), out);
    }
}

/// One run of a lock-step flight: what is flown and its realisation.
#[derive(Clone, Debug)]
pub struct Run {
    pub swarm: SwarmSpec,
    pub plant: PlantParams,
    pub realisation: u64,
}

/// Flies every run through the one `flow` in lock step for `steps` steps (all runs share δt):
/// each step the field is advanced once, then every run steps in parallel and
/// `observe(observer, step, plant, wind)` is called with its own observer (the same contract as
/// [`fly`]). `modes` feeds the meter. Logs its progress every 5 % of the steps.
pub fn fly_shared<O: Send>(
    runs: &[Run],
    flow: &mut SharedFlow,
    steps: usize,
    modes: usize,
    meter: &Meter,
    observers: &mut [O],
    observe: impl Fn(&mut O, usize, &Plant, &dyn WindField) + Sync,
) -> Result<(), ExperimentError> {
    use rayon::prelude::*;
    let Some(dt) = runs.first().map(|r| r.plant.dt) else {
        return Ok(());
    };
    if runs.iter().any(|r| r.plant.dt != dt) || observers.len() != runs.len() {
        return Err(ExperimentError::Invalid("lock-step runs need one δt and one observer each".into()));
    }
    if flow.field.time() != 0.0 {
        return Err(ExperimentError::Invalid("a shared flow starts at time 0".into()));
    }
    let offsets: Vec<Point<2>> = runs.iter().map(|r| (flow.offset)(r.realisation)).collect();
    let mut plants = runs
        .iter()
        .zip(&offsets)
        .map(|(r, &offset)| {
            let pattern = r.swarm.pattern()?;
            let view = View { field: flow.field.as_ref(), offset, time: 0.0 };
            Ok(Plant::new(&r.plant, r.swarm.build(&pattern)?, pattern.points().to_vec(), &view)?)
        })
        .collect::<Result<Vec<Plant>, ExperimentError>>()?;
    let start = std::time::Instant::now();
    for s in 1..=steps {
        let t_prev = flow.field.time();
        flow.field.advance(dt);
        let field = flow.field.as_ref();
        plants.par_iter_mut().zip(observers.par_iter_mut()).zip(offsets.par_iter()).for_each(|((p, o), &offset)| {
            // The run's clock: the same sum of δt as the shared field's.
            let mut view = View { field, offset, time: t_prev };
            p.step(&mut view);
            observe(o, s, p, &view);
        });
        if s * 20 / steps != (s - 1) * 20 / steps {
            tracing::info!(step = s, steps, elapsed_s = start.elapsed().as_secs_f64(), "lock-step flight");
        }
    }
    let bots: usize = runs.iter().map(|r| r.swarm.n_bots).sum();
    meter.add(((steps + 1) * bots * modes) as u64);
    Ok(())
}

/// A factory of synthetic realisations (box-centred).
pub fn synthetic_factory(
    params: &SyntheticParams,
) -> impl Fn(u64) -> Result<Box<dyn WindField>, ExperimentError> + Sync {
    let p = synthetic_centred(params);
    move |r| Ok(Box::new(Synthetic::new(&p, r)?) as Box<dyn WindField>)
}

/// Counts mode evaluations (bots × modes per wind evaluation) across threads.
#[derive(Debug, Default)]
pub struct Meter {
    pub mode_evals: AtomicU64,
}

impl Meter {
    pub fn add(&self, n: u64) {
        self.mode_evals.fetch_add(n, Ordering::Relaxed);
    }

    pub fn total(&self) -> u64 {
        self.mode_evals.load(Ordering::Relaxed)
    }
}

/// What the shell supplies: a progress callback (units: runs finished) and the meter.
pub struct Context<'a> {
    pub progress: &'a (dyn Fn(u64) + Sync),
    pub meter: &'a Meter,
}

impl Context<'_> {
    /// A silent context (tests).
    pub fn silent(meter: &Meter) -> Context<'_> {
        Context { progress: &|_| {}, meter }
    }
}

/// What is flown: the swarm, the plant, the wind, for how long (`modes`: for the meter).
#[derive(Clone, Copy)]
pub struct Flight<'a> {
    pub swarm: &'a SwarmSpec,
    pub plant: &'a PlantParams,
    pub wind: &'a WindFactory<'a>,
    pub steps: usize,
    pub modes: usize,
}

/// Flies one realisation for `steps` steps, calling `observe(step, plant, wind)` after each
/// step (step = 1..=steps). `modes` is the number of wind modes, for the meter.
pub fn fly(
    flight: Flight<'_>,
    realisation: u64,
    meter: &Meter,
    mut observe: impl FnMut(usize, &Plant, &dyn WindField),
) -> Result<(), ExperimentError> {
    let Flight { swarm, plant, wind, steps, modes } = flight;
    let pattern = swarm.pattern()?;
    let mut w = wind(realisation)?;
    let mut p = Plant::new(plant, swarm.build(&pattern)?, pattern.points().to_vec(), w.as_ref())?;
    for s in 1..=steps {
        p.step(w.as_mut());
        observe(s, &p, w.as_ref());
    }
    meter.add(((steps + 1) * swarm.n_bots * modes) as u64);
    Ok(())
}

/// Running mean of a quantity over the second half of a run (the paper's transient choice).
#[derive(Clone, Copy, Debug, Default)]
pub struct SteadyMean {
    sum: f64,
    n: usize,
}

impl SteadyMean {
    pub fn push(&mut self, step: usize, steps: usize, value: f64) {
        if 2 * step > steps {
            self.sum += value;
            self.n += 1;
        }
    }

    pub fn mean(&self) -> f64 {
        self.sum / self.n.max(1) as f64
    }
}

/// Least-squares line y = slope x + intercept and r².
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    pub slope: f64,
    pub intercept: f64,
    pub r2: f64,
}

pub fn fit_line(x: &[f64], y: &[f64]) -> LineFit {
    let n = x.len().max(1) as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 { sxy * sxy / (sxx * syy) } else { 1.0 };
    LineFit { slope, intercept: my - slope * mx, r2 }
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt())
}

/// Centre of mass of points.
pub fn centroid(p: &[Point<2>]) -> Point<2> {
    p.iter().sum::<Point<2>>() / p.len().max(1) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_fit_recovers_a_line() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let f = fit_line(&x, &x.map(|v| 2.0 * v - 1.0));
        assert!((f.slope - 2.0).abs() < 1e-12 && (f.intercept + 1.0).abs() < 1e-12 && (f.r2 - 1.0).abs() < 1e-12);
    }

    #[test]
    fn steady_mean_uses_the_second_half() {
        let mut m = SteadyMean::default();
        (1..=10).for_each(|s| m.push(s, 10, s as f64));
        assert_eq!(m.mean(), 8.0);
    }

    #[test]
    fn dns_realisations_have_unit_rms_velocity_and_differ_by_their_offset() {
        let mut dns = Dns::new(crate::wind::dns::DnsParams::scaled(32)).unwrap();
        dns.set_random_spectrum(3, 1.0, 6.0, -5.0 / 3.0, 2e-3);
        let factory = dns_factory(dns, Evolution::Frozen, 9);
        let pts: Vec<Point<2>> = (0..32)
            .flat_map(|i| (0..32).map(move |j| Point::<2>::new(i as f64, j as f64) * (std::f64::consts::TAU / 32.0)))
            .collect();
        let mut u = vec![Point::<2>::zeros(); pts.len()];
        let mut v = u.clone();
        factory(0).unwrap().velocity(&pts, &mut u);
        factory(1).unwrap().velocity(&pts, &mut v);
        let ms = |w: &[Point<2>]| w.iter().map(|x| x.norm_squared()).sum::<f64>() / w.len() as f64;
        // The grid average of |U|² over the periodic box is 2E: rescaled to 1 whatever the offset.
        assert!((ms(&u) - 1.0).abs() < 0.05, "⟨|U|²⟩ = {}", ms(&u));
        assert!((ms(&v) - 1.0).abs() < 0.05, "⟨|U|²⟩ = {}", ms(&v));
        let same = u.iter().zip(&v).filter(|(a, b)| (*a - *b).norm() < 1e-9).count();
        assert!(same < pts.len() / 10, "realisations sample different parts of the flow");
    }
}
