//! N vehicles — plant, estimator, autopilot — in one shared wind field, stepped on a fixed tick.
//! Pure: time is the tick count times dt, never a clock; messages come in and go out as values.

use super::config::{SimConfig, WindConfig};
use super::truth::VehicleTruth;
use crate::autopilot::{self, Autopilot, Event, Outbox};
use crate::vehicle::estimate::Estimator;
use crate::vehicle::{Actuation, Plant};
use crate::wind::dns::state_file::StateFileError;
use crate::wind::{Synthetic, Uniform, WindField};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use nalgebra::{Vector2, Vector3};
use std::path::PathBuf;
use stencil::formation::Point;

/// Why the configured wind field cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum WindError {
    #[error("wind.params: {0}")]
    Params(crate::wind::synthetic::ParamError),
    #[error("wind.state {path}: {error}")]
    State { path: PathBuf, error: StateFileError },
}

/// Why the world cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Wind(#[from] WindError),
    #[error(transparent)]
    Autopilot(#[from] autopilot::AutopilotError),
}

/// The wind field a configuration names.
pub fn wind_field(cfg: &WindConfig) -> Result<Box<dyn WindField>, WindError> {
    Ok(match cfg {
        WindConfig::Uniform { velocity } => {
            Box::new(Uniform { velocity: Point::<2>::new(velocity[0], velocity[1]), time: 0.0 })
        }
        WindConfig::Synthetic { params, realisation } => {
            Box::new(Synthetic::new(params, *realisation).map_err(WindError::Params)?)
        }
        WindConfig::Dns { state, box_m, u_rms_m_s, frozen } => {
            let dns = crate::wind::dns::state_file::load(state, None)
                .map_err(|error| WindError::State { path: state.clone(), error })?;
            let u_rms = (2.0 * dns.energy()).sqrt();
            let scale = crate::wind::dns::SiScale::matching(*box_m, *u_rms_m_s, u_rms);
            let evolution =
                if *frozen { crate::wind::dns::Evolution::Frozen } else { crate::wind::dns::Evolution::Evolving };
            crate::wind::dns::DnsWind::new(dns, evolution, scale, 2).boxed()
        }
    })
}

/// Spawn point of vehicle `i` of `n` on a square grid `spacing` apart (NED, on the ground).
pub fn spawn(i: usize, n: usize, spacing: f64) -> Vector3<f64> {
    let side = (n as f64).sqrt().ceil().max(1.0) as usize;
    Vector3::new((i / side) as f64 * spacing, (i % side) as f64 * spacing, 0.0)
}

/// The simulated world.
pub struct World {
    time: f64,
    dt: f64,
    plants: Vec<Plant>,
    estimators: Vec<Estimator>,
    autopilots: Vec<Box<dyn Autopilot>>,
    wind: Box<dyn WindField>,
    actuation: Vec<Actuation>,
    points: Vec<Point<2>>,
    winds: Vec<Point<2>>,
    events: Vec<(u8, Event)>,
    scratch: Vec<Event>,
}

impl World {
    /// `links` MAVLink links per vehicle (1: onboard only, 2: onboard + GCS).
    pub fn new(cfg: &SimConfig, links: usize) -> Result<Self, WorldError> {
        let n = cfg.vehicles;
        let mut plants = Vec::with_capacity(n);
        let mut estimators = Vec::with_capacity(n);
        let mut autopilots = Vec::with_capacity(n);
        for i in 0..n {
            let origin = spawn(i, n, cfg.spacing);
            plants.push(Plant::new(cfg.plant.clone(), Vector2::new(origin.x, origin.y)));
            estimators.push(Estimator::new(cfg.estimate.clone(), cfg.seed.wrapping_mul(1000).wrapping_add(i as u64)));
            autopilots.push(autopilot::new(&cfg.autopilot, i, links, origin)?);
        }
        let mut w = Self {
            time: 0.0,
            dt: 1.0 / cfg.physics_hz,
            plants,
            estimators,
            autopilots,
            wind: wind_field(&cfg.wind)?,
            actuation: vec![Actuation::OFF; n],
            points: vec![Point::<2>::zeros(); n],
            winds: vec![Point::<2>::zeros(); n],
            events: Vec::new(),
            scratch: Vec::new(),
        };
        for i in 0..n {
            w.estimators[i].update(0.0, &w.plants[i].state);
        }
        w.sample_wind();
        Ok(w)
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    pub fn len(&self) -> usize {
        self.plants.len()
    }

    pub fn is_empty(&self) -> bool {
        self.plants.is_empty()
    }

    pub fn plant(&self, i: usize) -> &Plant {
        &self.plants[i]
    }

    pub fn autopilot(&self, i: usize) -> &dyn Autopilot {
        self.autopilots[i].as_ref()
    }

    fn sample_wind(&mut self) {
        for (p, plant) in self.points.iter_mut().zip(&self.plants) {
            *p = Point::<2>::new(plant.state.pos.x, plant.state.pos.y);
        }
        self.wind.velocity(&self.points, &mut self.winds);
    }

    /// A message for vehicle `i` received on `link` at the current time.
    pub fn handle(&mut self, i: usize, link: usize, header: &MavHeader, msg: &MavMessage, out: &mut Outbox) {
        self.autopilots[i].receive(self.time, link, header, msg, out);
    }

    /// One physics tick for every vehicle.
    pub fn step(&mut self) {
        let (t, dt) = (self.time, self.dt);
        for i in 0..self.plants.len() {
            self.actuation[i] = self.autopilots[i].update(t, dt, self.estimators[i].estimate());
        }
        for i in 0..self.plants.len() {
            let w = Vector2::new(self.winds[i].x, self.winds[i].y);
            self.plants[i].step(dt, w, &self.actuation[i]);
        }
        self.wind.advance(dt);
        self.time = t + dt;
        for i in 0..self.plants.len() {
            self.estimators[i].update(self.time, &self.plants[i].state);
        }
        self.sample_wind();
    }

    /// Streamed messages of vehicle `i` due now.
    pub fn emit(&mut self, i: usize, out: &mut Outbox) {
        self.autopilots[i].emit(self.time, out);
    }

    /// Events since the last call, with the vehicle's system id.
    pub fn drain_events(&mut self) -> Vec<(u8, Event)> {
        for i in 0..self.autopilots.len() {
            self.autopilots[i].drain_events(&mut self.scratch);
            self.events.extend(self.scratch.drain(..).map(|e| ((i + 1) as u8, e)));
        }
        std::mem::take(&mut self.events)
    }

    /// The wind's vorticity on a `cells` × `cells` grid over the square around the vehicles
    /// (their horizontal extent and 40 % on each side, at least 10 m across).
    pub fn wind_grid(&self, cells: usize) -> super::truth::WindGrid {
        let (mut n0, mut n1, mut e0, mut e1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in &self.plants {
            n0 = n0.min(p.state.pos.x);
            n1 = n1.max(p.state.pos.x);
            e0 = e0.min(p.state.pos.y);
            e1 = e1.max(p.state.pos.y);
        }
        if n0 > n1 {
            (n0, n1, e0, e1) = (0.0, 0.0, 0.0, 0.0);
        }
        let span = (n1 - n0).max(e1 - e0).max(10.0) * 1.8;
        let cells = cells.max(1);
        let step = span / cells as f64;
        let (north0, east0) = ((n0 + n1 - span) / 2.0, (e0 + e1 - span) / 2.0);
        let pts: Vec<Point<2>> = (0..cells * cells)
            .map(|k| {
                Point::<2>::new(north0 + ((k / cells) as f64 + 0.5) * step, east0 + ((k % cells) as f64 + 0.5) * step)
            })
            .collect();
        let mut vorticity = vec![0.0; pts.len()];
        self.wind.vorticity(&pts, &mut vorticity);
        let mut u = vec![Point::<2>::zeros(); pts.len()];
        self.wind.velocity(&pts, &mut u);
        let speed_rms = (u.iter().map(|v| v.norm_squared()).sum::<f64>() / u.len() as f64).sqrt();
        let max_abs = vorticity.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        super::truth::WindGrid {
            t: self.time,
            north0,
            east0,
            step,
            rows: cells,
            cols: cells,
            vorticity,
            max_abs,
            speed_rms,
        }
    }

    /// The true state of every vehicle.
    pub fn truth(&self, out: &mut Vec<VehicleTruth>) {
        out.clear();
        for (i, p) in self.plants.iter().enumerate() {
            let s = &p.state;
            out.push(VehicleTruth {
                id: (i + 1) as u8,
                pos: [s.pos.x, s.pos.y, s.pos.z],
                vel: [s.vel.x, s.vel.y, s.vel.z],
                acc: [s.acc.x, s.acc.y, s.acc.z],
                wind: [self.winds[i].x, self.winds[i].y],
                mode: self.autopilots[i].mode_name(),
                armed: self.autopilots[i].is_armed(),
                landed: s.landed,
            });
        }
    }
}
