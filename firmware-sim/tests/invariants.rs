//! Property tests: invariants of the wind and the tangle detector.

use proptest::prelude::*;
use stencil::formation::Point;
use stencil_sim::plant::ring_self_intersects;
use stencil_sim::wind::{Synthetic, SyntheticParams};

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// U is linear in V₀ and divergence-free anywhere, for any realisation.
    #[test]
    fn wind_is_linear_in_v0_and_divergence_free(seed in 0u64..1000, x in -30.0f64..30.0, y in -30.0f64..30.0, v0 in 0.1f64..3.0) {
        let base = SyntheticParams { n_modes: 64, seed, ..Default::default() };
        let one = Synthetic::new(&base, 0).unwrap();
        let scaled = Synthetic::new(&SyntheticParams { v0, ..base }, 0).unwrap();
        let p = Point::<2>::new(x, y);
        prop_assert!((scaled.velocity_at(&p) - one.velocity_at(&p) * v0).norm() < 1e-10 * (1.0 + v0));
        let h = 1e-5;
        let dx = (scaled.velocity_at(&(p + Point::<2>::new(h, 0.0))).x - scaled.velocity_at(&(p - Point::<2>::new(h, 0.0))).x) / (2.0 * h);
        let dy = (scaled.velocity_at(&(p + Point::<2>::new(0.0, h))).y - scaled.velocity_at(&(p - Point::<2>::new(0.0, h))).y) / (2.0 * h);
        prop_assert!((dx + dy).abs() < 1e-6 * (1.0 + dx.abs() + dy.abs()));
    }

    /// Crossing or not does not depend on where the ring is or how it is turned.
    #[test]
    fn tangling_is_invariant_under_rigid_motion(
        pts in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 5..14),
        angle in 0.0f64..std::f64::consts::TAU,
        shift in (-5.0f64..5.0, -5.0f64..5.0),
    ) {
        let ring: Vec<Point<2>> = pts.iter().map(|&(x, y)| Point::<2>::new(x, y)).collect();
        let (c, s) = (angle.cos(), angle.sin());
        let moved: Vec<Point<2>> =
            ring.iter().map(|p| Point::<2>::new(c * p.x - s * p.y + shift.0, s * p.x + c * p.y + shift.1)).collect();
        prop_assert_eq!(ring_self_intersects(&ring), ring_self_intersects(&moved));
    }
}
