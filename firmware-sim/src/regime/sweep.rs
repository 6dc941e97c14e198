//! The regime map's jobs: every job flies one wind realisation of one point twice, in-process
//! on the simulator's clock (the real daemon cores and autopilot emulation, [`crate::inproc`]):
//! Stencil (Model A, then Model B after `stencil mode rigid`), and per-drone position hold with
//! the autopilot's own gains in the same wind over the same windows; then judges both over the
//! demo's windows. A job that cannot be flown is an outcome with its failure, not an error.

use std::path::Path;

use stencil::config::{AnySwarm, SwarmFile};
use stencil::formation::{Model, Point, Swarm};
use thiserror::Error;

use super::{share, Conditions, Config, Judged, Metrics, Outcome, Summary};
use crate::demo::in_process::prepare_with;
use crate::demo::{judge, sim_config, DemoError, Law, Options as DemoArgs};
use crate::experiments::batch::Batch;
use crate::experiments::{Context, ExperimentError};
use crate::sim::config::WindConfig;
use crate::sim::world::{wind_field, WindError};

const G: f64 = 9.80665;

/// Why one job's flight could not be flown or judged.
#[derive(Debug, Error)]
pub enum SweepFlightError {
    #[error(transparent)]
    Demo(#[from] DemoError),
    #[error(transparent)]
    Sim(#[from] crate::sim::config::ConfigError),
    #[error(transparent)]
    Swarm(#[from] stencil::config::ConfigError),
    #[error(transparent)]
    Wind(#[from] WindError),
    #[error("{0}")]
    Failed(String),
}

type Result<T> = std::result::Result<T, SweepFlightError>;

/// The sweep as a batch of jobs.
pub struct Sweep(pub Config);

impl Batch for Sweep {
    type Outcome = Outcome;
    type Summary = Summary;

    fn jobs(&self) -> usize {
        self.0.jobs()
    }

    fn job(&self, index: usize, ctx: &Context<'_>) -> std::result::Result<Outcome, ExperimentError> {
        let (point, seed) = self.0.job(index);
        let dir = std::env::temp_dir().join(format!("stencil-regime-{}-{index}", std::process::id()));
        let outcome = fly_job(&self.0, &point, seed, &dir).unwrap_or_else(|e| Outcome {
            failure: Some(format!("{e:#}")),
            stencil: Judged { floppy: nan(), rigid: nan(), clamped: f64::NAN },
            hold: Judged { floppy: nan(), rigid: nan(), clamped: f64::NAN },
            share_floppy: f64::NAN,
            share_rigid: f64::NAN,
            wind_at_ring: f64::NAN,
        });
        let _ = std::fs::remove_dir_all(&dir);
        if let Some(why) = &outcome.failure {
            tracing::warn!(job = index, ?point, seed, %why, "regime point not flown");
        }
        (ctx.progress)(1);
        Ok(outcome)
    }

    fn summarise(&self, outcomes: Vec<Outcome>) -> std::result::Result<Summary, ExperimentError> {
        Ok(self.0.summarise(outcomes))
    }
}

fn nan() -> Metrics {
    Metrics {
        x_m2: f64::NAN,
        slot_rms_m: f64::NAN,
        accel_mean: f64::NAN,
        accel_sq_mean: f64::NAN,
        thrust_above_hover: f64::NAN,
        tangles: 0,
    }
}

/// The demo's options for one point.
fn demo_args(c: &Config, p: &Conditions, seed: u64) -> DemoArgs {
    DemoArgs {
        vehicles: p.vehicles,
        radius: p.radius_m,
        speed: p.wind_rms_m_s,
        wind_seed: seed,
        duration: c.floppy_s,
        rigid_duration: Some(c.rigid_s),
        h_floppy: -0.5 * p.gain,
        h_rigid: -0.3 * p.gain,
        damping_floppy: p.damping_per_s,
        damping_rigid: p.damping_per_s,
        affine_c: p.affine_damping_per_s,
        autopilot: c.autopilot,
        in_process: true,
        unsigned: true,
        ..DemoArgs::default()
    }
}

/// One flight of `law` in-process; its samples, milestones and clamped share.
struct Flight {
    samples: Vec<judge::Sample>,
    t_floppy: f64,
    t_switch: f64,
    t_end: f64,
    clamped: f64,
}

fn fly(a: &DemoArgs, law: Law, dir: &Path, until: Option<f64>, cfg: &crate::sim::config::SimConfig) -> Result<Flight> {
    let (mut f, _) = prepare_with(a, law, dir, until, cfg.clone())?;
    let limit = 400.0 + a.duration + a.rigid_duration.unwrap_or(a.duration) + until.unwrap_or(0.0);
    f.run(limit);
    if let Some(why) = f.ground().failure() {
        return Err(SweepFlightError::Failed(format!("{law:?}: {why}")));
    }
    let m = f.ground().milestones.clone();
    let (Some(t_floppy), Some(t_switch), Some(t_end)) = (m.t_floppy, m.t_switch, m.t_end) else {
        return Err(SweepFlightError::Failed(format!("{law:?}: the sequence did not finish by t = {:.1} s", f.time())));
    };
    let stats = f.stats();
    let sum = |k: &str| stats.iter().filter_map(|s| s[k].as_f64()).sum::<f64>();
    let clamped = sum("setpoints_clamped") / sum("setpoints_sent").max(1.0);
    let samples = f
        .truth()
        .0
        .iter()
        .map(|s| {
            let (pos, vel, acc) = crate::inproc::flight::horizontal(s);
            judge::Sample { t: s.t, pos, vel, acc }
        })
        .collect();
    Ok(Flight { samples, t_floppy, t_switch, t_end, clamped })
}

/// The judged numbers of `samples` over one window (also the campaign's, on real firmware).
pub fn metrics(
    swarm: &Swarm<2>,
    model: Model,
    slots: &[Point<2>],
    samples: &[judge::Sample],
    t0: f64,
    t1: f64,
) -> Metrics {
    let (p, _) = judge::phase(swarm, model, slots, samples, t0, t1);
    let (mut sum, mut n) = (0.0, 0usize);
    for s in samples.iter().filter(|s| s.t >= t0 && s.t <= t1) {
        for a in &s.acc {
            sum += (G * G + a.norm_squared()).sqrt() - G;
            n += 1;
        }
    }
    Metrics {
        x_m2: p.x_mean,
        slot_rms_m: p.slot_rms,
        accel_mean: p.accel_mean,
        accel_sq_mean: p.accel_sq_mean,
        thrust_above_hover: sum / n.max(1) as f64,
        tangles: p.tangles,
    }
}

/// The shares of the wind `wind` at the fixed slots over `[t0, t1]`, sampled every 0.25 s.
pub fn shares(
    wind: &WindConfig,
    slots: &[Point<2>],
    t0: f64,
    t1: f64,
) -> std::result::Result<share::Instant, WindError> {
    let mut w = wind_field(wind)?;
    let dt = 0.05;
    let mut u = vec![Point::<2>::zeros(); slots.len()];
    let mut out = Vec::new();
    let mut next = t0;
    while w.time() < t1 {
        if w.time() + 1e-9 >= next {
            w.velocity(slots, &mut u);
            out.push(share::at(slots, &u));
            next += 0.25;
        }
        w.advance(dt);
    }
    Ok(share::mean(&out))
}

fn fly_job(c: &Config, p: &Conditions, seed: u64, dir: &Path) -> Result<Outcome> {
    let a = demo_args(c, p, seed);
    let mut cfg = sim_config::sim_config(&a, &dir.join("truth.jsonl"))?;
    cfg.truth.path = None;
    cfg.wind = super::wind::field(p.wind_rms_m_s, p.l_over_r * p.radius_m, p.radius_m, seed);
    cfg.plant.tau = p.tau_s;
    cfg.estimate.sigma_pos = p.sigma_m;
    cfg.estimate.pos_noise_tau = c.noise_tau_s;
    cfg.seed = seed;
    cfg.autopilot.params.extend(c.autopilot_params.clone());
    cfg.validate()?;
    let st = fly(&a, Law::Stencil, &dir.join("stencil"), None, &cfg)?;
    let hold = fly(&a, Law::PositionHold, &dir.join("hold"), Some(st.t_end), &cfg)?;
    let (_, any) = SwarmFile::open(&dir.join("stencil").join("swarm.toml"))?;
    let AnySwarm::D2(swarm) = any else { return Err(SweepFlightError::Failed("the regime flies a 2-D ring".into())) };
    let centre = sim_config::grid_centre(p.vehicles, a.spacing);
    let centre = Point::<2>::new(centre[0], centre[1]);
    let slots: Vec<Point<2>> = swarm.formation(Model::Floppy).reference().iter().map(|r| r + centre).collect();
    // Windows: A from the later formation to the switch; B settled, 10 s after the switch (or
    // half the rigid phase) to the end — the demo's own windows.
    let a0 = st.t_floppy.max(hold.t_floppy);
    let b0 = st.t_switch + (0.5 * (st.t_end - st.t_switch)).min(10.0);
    let judged = |f: &Flight| Judged {
        floppy: metrics(&swarm, Model::Floppy, &slots, &f.samples, a0, st.t_switch),
        rigid: metrics(&swarm, Model::Rigid, &slots, &f.samples, b0, st.t_end),
        clamped: f.clamped,
    };
    let sa = shares(&cfg.wind, &slots, a0, st.t_switch)?;
    let sb = shares(&cfg.wind, &slots, b0, st.t_end)?;
    Ok(Outcome {
        stencil: judged(&st),
        hold: judged(&hold),
        share_floppy: sa.floppy,
        share_rigid: sb.rigid,
        wind_at_ring: ((sa.total + sb.total) / (2 * slots.len()) as f64).sqrt(),
        failure: None,
    })
}
