//! Wind fields the plant flies in. Pure: no I/O, no clocks — a field keeps its own time and is
//! advanced explicitly.

use stencil::formation::Point;

/// A 2-D velocity field U(r, t) with its own clock.
pub trait WindField: Send {
    /// The field's current time.
    fn time(&self) -> f64;
    /// Advances the field's clock (and any internal state) by `dt`.
    fn advance(&mut self, dt: f64);
    /// U at each point at the current time, into `out` (same length as `points`).
    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]);
    /// Vorticity Γ = ẑ·∇×U at each point at the current time (for pictures).
    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]);
}

/// A steady, uniform wind (tests and calm-air runs).
#[derive(Clone, Debug, Default)]
pub struct Uniform {
    pub velocity: Point<2>,
    pub time: f64,
}

impl WindField for Uniform {
    fn time(&self) -> f64 {
        self.time
    }

    fn advance(&mut self, dt: f64) {
        self.time += dt;
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        out[..points.len()].fill(self.velocity);
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        out[..points.len()].fill(0.0);
    }
}

pub mod dns;
pub mod synthetic;
pub use synthetic::{Synthetic, SyntheticParams};
