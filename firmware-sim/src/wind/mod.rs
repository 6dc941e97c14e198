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

/// A field seen from shifted coordinates: U'(r) = U(r + offset). On a periodic field (the DNS)
/// a random offset per realisation samples a different part of the same flow.
pub struct Shifted {
    pub inner: Box<dyn WindField>,
    pub offset: Point<2>,
}

impl Shifted {
    fn shift(&self, points: &[Point<2>]) -> Vec<Point<2>> {
        points.iter().map(|p| p + self.offset).collect()
    }
}

impl WindField for Shifted {
    fn time(&self) -> f64 {
        self.inner.time()
    }

    fn advance(&mut self, dt: f64) {
        self.inner.advance(dt);
    }

    fn velocity(&self, points: &[Point<2>], out: &mut [Point<2>]) {
        self.inner.velocity(&self.shift(points), out);
    }

    fn vorticity(&self, points: &[Point<2>], out: &mut [f64]) {
        self.inner.vorticity(&self.shift(points), out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Linear;
    impl WindField for Linear {
        fn time(&self) -> f64 {
            0.0
        }
        fn advance(&mut self, _: f64) {}
        fn velocity(&self, p: &[Point<2>], out: &mut [Point<2>]) {
            for (o, q) in out.iter_mut().zip(p) {
                *o = Point::<2>::new(q.y, 0.0);
            }
        }
        fn vorticity(&self, p: &[Point<2>], out: &mut [f64]) {
            out[..p.len()].fill(-1.0);
        }
    }

    #[test]
    fn shifted_field_is_evaluated_at_the_offset_points() {
        let s = Shifted { inner: Box::new(Linear), offset: Point::<2>::new(0.0, 2.5) };
        let mut out = [Point::<2>::zeros(); 1];
        s.velocity(&[Point::<2>::new(1.0, 1.0)], &mut out);
        assert_eq!(out[0], Point::<2>::new(3.5, 0.0));
    }
}
