//! The Verlet-type integrator with Stokes drag of the seed's Supplement §3, eq. S14.
//!
//! r(tₙ₊₁) = r(tₙ) + g δt v(tₙ) + g δt²/(2m) f(tₙ),
//! v(tₙ₊₁) = h v(tₙ) + δt/(2m) (h f(tₙ) + f(tₙ₊₁)),
//! g = 1/(1 + γδt/2m), h = (1 − γδt/2m)/(1 + γδt/2m), f = γU(r, t) + F: the drag −γv is treated
//! by g and h, everything else is in f. f(tₙ₊₁) needs U and F at the new positions.

use stencil::formation::Point;

/// The g and h factors of eq. S14.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Verlet {
    pub dt: f64,
    pub mass: f64,
    pub g: f64,
    pub h: f64,
}

impl Verlet {
    /// Eq. S14's g and h for step `dt`, drag `gamma`, mass `mass`.
    pub fn new(dt: f64, gamma: f64, mass: f64) -> Self {
        let a = gamma * dt / (2.0 * mass);
        Self { dt, mass, g: 1.0 / (1.0 + a), h: (1.0 - a) / (1.0 + a) }
    }

    /// Position half of eq. S14: r ← r + g δt v + g δt²/(2m) f(tₙ).
    #[inline]
    pub fn drift(&self, r: &mut [Point<2>], v: &[Point<2>], f: &[Point<2>]) {
        let (a, b) = (self.g * self.dt, self.g * self.dt * self.dt / (2.0 * self.mass));
        for ((r, v), f) in r.iter_mut().zip(v).zip(f) {
            *r += v * a + f * b;
        }
    }

    /// Velocity half of eq. S14: v ← h v + δt/(2m)(h f(tₙ) + f(tₙ₊₁)).
    #[inline]
    pub fn kick(&self, v: &mut [Point<2>], f_old: &[Point<2>], f_new: &[Point<2>]) {
        let c = self.dt / (2.0 * self.mass);
        for ((v, fo), fnew) in v.iter_mut().zip(f_old).zip(f_new) {
            *v = *v * self.h + (fo * self.h + fnew) * c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_drag_is_velocity_verlet() {
        let v = Verlet::new(0.01, 0.0, 2.0);
        assert_eq!((v.g, v.h), (1.0, 1.0));
        let mut r = [Point::<2>::new(1.0, 0.0)];
        let f = [Point::<2>::new(0.0, 4.0)];
        v.drift(&mut r, &[Point::<2>::new(1.0, 1.0)], &f);
        assert!((r[0] - Point::<2>::new(1.01, 0.01 + 0.0001)).norm() < 1e-15);
    }
}
