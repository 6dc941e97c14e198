//! Non-affine velocity damping (an option of the daemon, not in the paper): the stencil's force
//! applied to the members' *velocities*, F_d,i = −c ∂χ(v)/∂v_i. It resists only non-affine
//! relative motion (Model A: every affine velocity field costs nothing; Model B: every rigid
//! translation and rotation of the swarm), the way the paper's F resists only non-affine
//! displacement. The paper's bots are damped by Stokes drag γ alone; a real airframe with a
//! thrust lag and a loop delay needs this term for any useful stiffness (docs/physics.md).
//!
//! F is linear in the displacements u = r − R, F = h_X K u, so F_d = c K v = (c/h_X) F(R + v s)/s
//! for any s; a short s keeps Model B's (nonlinear) rigid fit in its linear range.

use super::reduced::{CannotCompute, ReducedCache};
use super::{Formation, Ghosts, Point};

/// The lever s, s: R + v·s is the reference moved by 0.1 mm per m/s. A rigid rotation's
/// velocity field moves the points by a rotation *and* a dilation of order (ωs)²; the tiny s
/// keeps that second-order error below 1e-3 of the force scale.
const S: f64 = 1e-4;

impl<const D: usize> Formation<D> {
    /// F_d on bot `i` with damping `c` (s⁻¹ per unit mass, ≥ 0) from the velocities of the
    /// members present (`None`: missing, as in [`Formation::force_on_partial`]). With ghosts
    /// (Model B) the ghosts take the best rigid fit of the moved reference, so a rigid velocity
    /// field of the present members gives no force. Zero when c = 0 or h_X = 0.
    pub fn damping_on_partial(
        &self,
        i: usize,
        velocities: &[Option<Point<D>>],
        c: f64,
        cache: &mut ReducedCache<D>,
    ) -> Result<Point<D>, CannotCompute> {
        let h = self.h_x();
        if c == 0.0 || h == 0.0 {
            return Ok(Point::<D>::zeros());
        }
        let moved: Vec<Option<Point<D>>> =
            velocities.iter().zip(self.reference()).map(|(v, r)| v.map(|v| r + v * S)).collect();
        let ghosts = if self.ghost_reference().is_empty() {
            Vec::new()
        } else {
            let (r, m): (Vec<Point<D>>, Vec<Point<D>>) =
                moved.iter().zip(self.reference()).filter_map(|(m, r)| m.map(|m| (*r, m))).unzip();
            if r.len() <= D {
                return Err(CannotCompute::OwnPositionUnknown { bot: i });
            }
            Ghosts::fit(&r, self.ghost_reference(), &m).positions
        };
        Ok(self.force_on_partial(i, &moved, &ghosts, cache)? * (c / (h.abs() * S)))
    }
}

#[cfg(test)]
mod tests {
    use super::super::swarm::{floppy, rigid, FloppySpec, RigidSpec};
    use super::super::Pattern;
    use super::*;
    use proptest::prelude::*;

    fn ring(n: usize) -> Pattern<2> {
        Pattern::ring(n, 8.0).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn affine_velocities_in_model_a_and_rigid_ones_in_model_b_cost_nothing(
            m in proptest::collection::vec(-1.0f64..1.0, 4), t in proptest::collection::vec(-3.0f64..3.0, 2),
            omega in -0.5f64..0.5, c in 0.01f64..2.0, h in 0.05f64..5.0
        ) {
            let p = ring(16);
            let a = floppy(&p, &FloppySpec { h_x: -h, neighbours: None }).unwrap();
            let b = rigid(&p, &RigidSpec::with_h_x(-h)).unwrap();
            let (mut ca, mut cb) = (ReducedCache::new(), ReducedCache::new());
            let aff: Vec<Option<Point<2>>> = p.points().iter()
                .map(|r| Some(Point::<2>::new(m[0] * r.x + m[1] * r.y + t[0], m[2] * r.x + m[3] * r.y + t[1]))).collect();
            let spin: Vec<Option<Point<2>>> = p.points().iter()
                .map(|r| Some(Point::<2>::new(-omega * r.y + t[0], omega * r.x + t[1]))).collect();
            for i in 0..16 {
                prop_assert!(a.damping_on_partial(i, &aff, c, &mut ca).unwrap().norm() < 1e-9);
                // Exact up to the (ωs)² of the linearisation (see S).
                prop_assert!(b.damping_on_partial(i, &spin, c, &mut cb).unwrap().norm() < 1e-4 * c * (1.0 + (8.0 * omega).powi(2)));
            }
        }

        #[test]
        fn damping_dissipates_and_scales_with_c_not_h(
            noise in proptest::collection::vec(-1.0f64..1.0, 32), c in 0.01f64..2.0, h in 0.05f64..5.0
        ) {
            let p = ring(16);
            let v: Vec<Option<Point<2>>> = (0..16).map(|j| Some(Point::<2>::new(noise[2 * j], noise[2 * j + 1]))).collect();
            for f in [floppy(&p, &FloppySpec { h_x: -h, neighbours: None }).unwrap(), rigid(&p, &RigidSpec::with_h_x(-h)).unwrap()] {
                let mut cache = ReducedCache::new();
                let fd: Vec<Point<2>> = (0..16).map(|i| f.damping_on_partial(i, &v, c, &mut cache).unwrap()).collect();
                // Power of the damping forces on the swarm: never positive.
                let power: f64 = fd.iter().zip(&v).map(|(f, v)| f.dot(&v.unwrap())).sum();
                prop_assert!(power <= 1e-9, "power {power}");
                // Linear in c, independent of h_X.
                let f1 = floppy(&p, &FloppySpec { h_x: -2.0 * h, neighbours: None }).unwrap();
                let g = f1.damping_on_partial(0, &v, 2.0 * c, &mut ReducedCache::new()).unwrap();
                let g0 = floppy(&p, &FloppySpec { h_x: -h, neighbours: None }).unwrap().damping_on_partial(0, &v, c, &mut ReducedCache::new()).unwrap();
                prop_assert!((g - 2.0 * g0).norm() < 1e-6 * (1.0 + g.norm()));
            }
        }
    }

    #[test]
    fn no_damping_is_no_force() {
        let p = ring(8);
        let a = floppy(&p, &FloppySpec { h_x: -1.0, neighbours: None }).unwrap();
        let v = vec![Some(Point::<2>::new(1.0, -2.0)); 8];
        assert_eq!(a.damping_on_partial(3, &v, 0.0, &mut ReducedCache::new()).unwrap(), Point::<2>::zeros());
    }
}
