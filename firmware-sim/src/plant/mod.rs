//! The plant: N point bots of mass m with Stokes drag γ toward the wind U(rᵢ, t) plus a
//! controller force Fᵢ (main text eq. 2), integrated with eq. S14 ([`verlet`]).
//!
//! One step, tₙ → tₙ₊₁: positions drift with f(tₙ); Model B's ghosts are moved rigidly with the
//! swarm's motion at tₙ (`advance_ghosts`, main text); the wind's clock is advanced; U and F are
//! evaluated at the new positions to give f(tₙ₊₁) = γU + F; velocities are kicked. Observables
//! at tₙ₊₁ (X, Fᵢ, Fᵢ·vᵢ, kinetic energy, tangling) are then read off the plant.

pub mod tangle;
pub mod verlet;

use serde::{Deserialize, Serialize};
use stencil::formation::{Evaluation, Harmonic, Point, Swarm};

use crate::wind::WindField;
pub use tangle::ring_self_intersects;
pub use verlet::Verlet;

/// Initial velocity of the bots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InitialVelocity {
    /// vᵢ(0) = U(rᵢ, 0): the bots start drifting with the air (default; no initial drag kick).
    #[default]
    Wind,
    /// vᵢ(0) = 0.
    Zero,
}

/// Integration parameters (paper units; the paper: δt = 0.001, m = 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantParams {
    pub dt: f64,
    /// Stokes drag coefficient γ.
    pub gamma: f64,
    pub mass: f64,
    #[serde(default)]
    pub initial_velocity: InitialVelocity,
}

impl Default for PlantParams {
    fn default() -> Self {
        Self { dt: 0.001, gamma: 1.0, mass: 1.0, initial_velocity: InitialVelocity::Wind }
    }
}

/// A parameter that failed validation.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlantError {
    #[error("plant: {what} must be {rule}, got {got}")]
    Parameter { what: &'static str, rule: &'static str, got: f64 },
    #[error("plant: {bots} bots but the controller is for {controller}")]
    Size { bots: usize, controller: usize },
}

impl PlantParams {
    pub fn validate(&self) -> Result<(), PlantError> {
        let check = |what, ok: bool, got| {
            if ok {
                Ok(())
            } else {
                Err(PlantError::Parameter { what, rule: "finite and > 0", got })
            }
        };
        check("dt", self.dt.is_finite() && self.dt > 0.0, self.dt)?;
        check("mass", self.mass.is_finite() && self.mass > 0.0, self.mass)?;
        if !(self.gamma.is_finite() && self.gamma >= 0.0) {
            return Err(PlantError::Parameter { what: "gamma", rule: "finite and >= 0", got: self.gamma });
        }
        Ok(())
    }
}

/// What produces the bots' own force Fᵢ.
#[derive(Clone, Debug)]
pub enum Controller {
    /// No active force.
    None,
    /// Non-affine forces, Model A or B (eq. S11); Model B's ghosts move with the swarm.
    NonAffine(Box<Swarm<2>>),
    /// Nearest-neighbour springs (eq. S15).
    Harmonic(Harmonic<2>),
}

impl Controller {
    fn size(&self) -> Option<usize> {
        match self {
            Controller::None => None,
            Controller::NonAffine(s) => Some(s.active().len()),
            Controller::Harmonic(_) => None,
        }
    }
}

/// The bots' state and the forces on them.
#[derive(Clone, Debug)]
pub struct Plant {
    verlet: Verlet,
    gamma: f64,
    controller: Controller,
    pos: Vec<Point<2>>,
    vel: Vec<Point<2>>,
    /// Wind at the bots, U(rᵢ, t).
    wind: Vec<Point<2>>,
    /// Controller forces Fᵢ.
    force: Vec<Point<2>>,
    /// Total non-drag force f = γU + F at the current time, and the previous one.
    f: Vec<Point<2>>,
    f_old: Vec<Point<2>>,
    eval: Evaluation<2>,
    old_pos: Vec<Point<2>>,
    x: f64,
    steps: u64,
}

impl Plant {
    /// Bots at `positions` at the wind's current time; velocities per `params.initial_velocity`.
    pub fn new(
        params: &PlantParams,
        controller: Controller,
        positions: Vec<Point<2>>,
        wind: &dyn WindField,
    ) -> Result<Self, PlantError> {
        params.validate()?;
        if let Some(n) = controller.size() {
            if n != positions.len() {
                return Err(PlantError::Size { bots: positions.len(), controller: n });
            }
        }
        let n = positions.len();
        let mut plant = Self {
            verlet: Verlet::new(params.dt, params.gamma, params.mass),
            gamma: params.gamma,
            controller,
            pos: positions,
            vel: vec![Point::<2>::zeros(); n],
            wind: vec![Point::<2>::zeros(); n],
            force: vec![Point::<2>::zeros(); n],
            f: vec![Point::<2>::zeros(); n],
            f_old: vec![Point::<2>::zeros(); n],
            eval: Evaluation::default(),
            old_pos: vec![Point::<2>::zeros(); n],
            x: 0.0,
            steps: 0,
        };
        plant.evaluate_forces(wind);
        if params.initial_velocity == InitialVelocity::Wind {
            plant.vel.copy_from_slice(&plant.wind);
        }
        Ok(plant)
    }

    /// U, F, f = γU + F (and X) at the current positions and wind time.
    fn evaluate_forces(&mut self, wind: &dyn WindField) {
        wind.velocity(&self.pos, &mut self.wind);
        match &self.controller {
            Controller::None => self.force.iter_mut().for_each(|f| *f = Point::<2>::zeros()),
            Controller::NonAffine(swarm) => {
                swarm.evaluate(&self.pos, &mut self.eval);
                self.force.copy_from_slice(&self.eval.force);
                self.x = self.eval.x;
            }
            Controller::Harmonic(springs) => {
                springs.forces(&self.pos, &mut self.eval.force);
                self.force.copy_from_slice(&self.eval.force);
            }
        }
        for ((f, u), a) in self.f.iter_mut().zip(&self.wind).zip(&self.force) {
            *f = u * self.gamma + a;
        }
    }

    /// One step of eq. S14; advances `wind` by δt too.
    pub fn step(&mut self, wind: &mut dyn WindField) {
        let dt = self.verlet.dt;
        self.old_pos.copy_from_slice(&self.pos);
        self.verlet.drift(&mut self.pos, &self.vel, &self.f);
        if let Controller::NonAffine(swarm) = &mut self.controller {
            swarm.advance_ghosts(&self.old_pos, &self.vel, dt);
        }
        wind.advance(dt);
        std::mem::swap(&mut self.f, &mut self.f_old);
        self.evaluate_forces(wind);
        self.verlet.kick(&mut self.vel, &self.f_old, &self.f);
        self.steps += 1;
    }

    /// Overrides the velocities (e.g. an initial condition); f is unchanged (it needs no v).
    pub fn set_velocities(&mut self, v: &[Point<2>]) {
        self.vel.copy_from_slice(v);
    }

    pub fn positions(&self) -> &[Point<2>] {
        &self.pos
    }

    pub fn velocities(&self) -> &[Point<2>] {
        &self.vel
    }

    /// Controller forces Fᵢ at the current time.
    pub fn forces(&self) -> &[Point<2>] {
        &self.force
    }

    /// U(rᵢ, t) at the bots.
    pub fn wind_at_bots(&self) -> &[Point<2>] {
        &self.wind
    }

    /// Global non-affinity X (non-affine controller only; 0 otherwise).
    pub fn x(&self) -> f64 {
        self.x
    }

    /// χᵢ of the last evaluation (non-affine controller only).
    pub fn chi(&self) -> &[f64] {
        &self.eval.chi
    }

    /// Power of each bot's own force, Fᵢ·vᵢ.
    pub fn power(&self) -> impl Iterator<Item = f64> + '_ {
        self.force.iter().zip(&self.vel).map(|(f, v)| f.dot(v))
    }

    /// Total kinetic energy Σ ½ m vᵢ².
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.verlet.mass * self.vel.iter().map(|v| v.norm_squared()).sum::<f64>()
    }

    /// Does the ring (bots in order) cross itself?
    pub fn tangled(&self) -> bool {
        ring_self_intersects(&self.pos)
    }

    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Model B's current ghost positions (empty otherwise).
    pub fn ghosts(&self) -> &[Point<2>] {
        match &self.controller {
            Controller::NonAffine(s) => s.ghosts(),
            _ => &[],
        }
    }

    pub fn steps(&self) -> u64 {
        self.steps
    }

    pub fn verlet(&self) -> &Verlet {
        &self.verlet
    }
}

/// The simple case in one value: a plant and the wind it flies in.
pub struct World<W: WindField> {
    pub plant: Plant,
    pub wind: W,
}

impl<W: WindField> World<W> {
    pub fn new(
        params: &PlantParams,
        controller: Controller,
        positions: Vec<Point<2>>,
        wind: W,
    ) -> Result<Self, PlantError> {
        Ok(Self { plant: Plant::new(params, controller, positions, &wind)?, wind })
    }

    pub fn step(&mut self) {
        self.plant.step(&mut self.wind);
    }

    pub fn time(&self) -> f64 {
        self.wind.time()
    }
}
