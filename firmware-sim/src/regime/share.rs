//! The share of the wind's variance at the ring that each model has to fight. In steady drift
//! a vehicle's thrust balances the drag of the wind it is not allowed to follow: position hold
//! follows nothing (a = −γU), Model A follows the ring's global affine motion (its Ω = i±1, i±2
//! neighbourhoods overlap in four points, so the only motions with X = 0 are global affine
//! maps), Model B only its rigid motion (the ghosts' translation and rotation). The fraction of
//! Σ|U|² outside those motions predicts the |a|² ratio against position hold; inertia, lag and
//! position noise are left out, which is what the measured map tests. Pure.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use stencil::formation::Point;

/// Σ|U − fit|² / Σ|U|² for the two models at one instant, with Σ|U|² itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Instant {
    pub floppy: f64,
    pub rigid: f64,
    pub total: f64,
}

/// The least-squares residual of the wind `u` at `ring` after removing the motions whose
/// velocity columns are `basis` (each column: a velocity at every vehicle, x then y).
fn residual(u: &[Point<2>], basis: &DMatrix<f64>) -> f64 {
    let b = DVector::from_iterator(2 * u.len(), u.iter().flat_map(|p| [p.x, p.y]));
    let svd = basis.clone().svd(true, true);
    let Ok(coef) = svd.solve(&b, 1e-12) else { return b.norm_squared() };
    (b - basis * coef).norm_squared()
}

/// Velocity fields of the global affine motions of `ring` (translation, and the four gradient
/// components about the centroid), as columns.
fn affine_basis(ring: &[Point<2>]) -> DMatrix<f64> {
    let c = ring.iter().sum::<Point<2>>() / ring.len().max(1) as f64;
    DMatrix::from_fn(2 * ring.len(), 6, |row, col| {
        let (i, comp) = (row / 2, row % 2);
        let r = ring[i] - c;
        match (col, comp) {
            (0, 0) | (1, 1) => 1.0,
            (2, 0) | (4, 1) => r.x,
            (3, 0) | (5, 1) => r.y,
            _ => 0.0,
        }
    })
}

/// Translation and rotation about the centroid.
fn rigid_basis(ring: &[Point<2>]) -> DMatrix<f64> {
    let c = ring.iter().sum::<Point<2>>() / ring.len().max(1) as f64;
    DMatrix::from_fn(2 * ring.len(), 3, |row, col| {
        let (i, comp) = (row / 2, row % 2);
        let r = ring[i] - c;
        match (col, comp) {
            (0, 0) | (1, 1) => 1.0,
            (2, 0) => -r.y,
            (2, 1) => r.x,
            _ => 0.0,
        }
    })
}

/// The shares at one instant: wind `u` at the vehicles' places `ring`.
pub fn at(ring: &[Point<2>], u: &[Point<2>]) -> Instant {
    let total: f64 = u.iter().map(|p| p.norm_squared()).sum();
    if total == 0.0 {
        return Instant::default();
    }
    Instant { floppy: residual(u, &affine_basis(ring)) / total, rigid: residual(u, &rigid_basis(ring)) / total, total }
}

/// Time-averaged shares: Σ_t residual / Σ_t Σ|U|² (variance-weighted, as the effort averages
/// are), from instants.
pub fn mean(instants: &[Instant]) -> Instant {
    let total: f64 = instants.iter().map(|s| s.total).sum();
    if total == 0.0 {
        return Instant::default();
    }
    let w = |f: fn(&Instant) -> f64| instants.iter().map(|s| f(s) * s.total).sum::<f64>() / total;
    Instant { floppy: w(|s| s.floppy), rigid: w(|s| s.rigid), total: total / instants.len() as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use stencil::formation::Pattern;

    fn ring(n: usize) -> Vec<Point<2>> {
        Pattern::ring(n, 8.0).unwrap().points().iter().map(|p| p + Point::<2>::new(3.0, -2.0)).collect()
    }

    proptest! {
        /// An affine wind costs Model A nothing; a rigid one costs neither model anything; a
        /// shear costs Model B all of itself.
        #[test]
        fn affine_and_rigid_winds_are_free(
            n in 5usize..40, ux in -5.0..5.0f64, uy in -5.0..5.0f64, w in -0.5..0.5f64,
            g in proptest::array::uniform4(-0.3..0.3f64),
        ) {
            let r = ring(n);
            let c = r.iter().sum::<Point<2>>() / n as f64;
            let rigid: Vec<Point<2>> = r.iter().map(|p| Point::<2>::new(ux - w * (p.y - c.y), uy + w * (p.x - c.x))).collect();
            let s = at(&r, &rigid);
            prop_assert!(s.floppy < 1e-12 && s.rigid < 1e-12, "{s:?}");
            let affine: Vec<Point<2>> = r
                .iter()
                .map(|p| Point::<2>::new(ux + g[0] * p.x + g[1] * p.y, uy + g[2] * p.x + g[3] * p.y))
                .collect();
            prop_assert!(at(&r, &affine).floppy < 1e-12);
            // Pure strain about the centroid, orthogonal to translation and rotation.
            let strain: Vec<Point<2>> = r.iter().map(|p| Point::<2>::new(p.x - c.x, -(p.y - c.y))).collect();
            prop_assert!((at(&r, &strain).rigid - 1.0).abs() < 1e-9);
        }

        /// Shares are fractions, Model B's never below Model A's (rigid motions are affine).
        #[test]
        fn shares_are_ordered_fractions(n in 5usize..30, seed in any::<u64>()) {
            let r = ring(n);
            let mut x = seed;
            let mut next = || { x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5 };
            let u: Vec<Point<2>> = (0..n).map(|_| Point::<2>::new(next(), next())).collect();
            let s = at(&r, &u);
            prop_assert!((0.0..=1.0 + 1e-12).contains(&s.floppy) && (0.0..=1.0 + 1e-12).contains(&s.rigid));
            prop_assert!(s.rigid >= s.floppy - 1e-12);
        }
    }

    #[test]
    fn a_wave_shorter_than_the_ring_is_mostly_non_affine() {
        let r = ring(32);
        let k = 2.0 * std::f64::consts::TAU / 16.0;
        let u: Vec<Point<2>> = r.iter().map(|p| Point::<2>::new((k * p.y).sin(), 0.0)).collect();
        let long: Vec<Point<2>> = r.iter().map(|p| Point::<2>::new((0.01 * k * p.y).sin() + 0.3, 0.0)).collect();
        assert!(at(&r, &u).floppy > 0.5, "{:?}", at(&r, &u));
        assert!(at(&r, &long).floppy < 1e-6, "{:?}", at(&r, &long));
        let m = mean(&[at(&r, &u), at(&r, &long)]);
        assert!(m.floppy > 0.0 && m.floppy < at(&r, &u).floppy);
    }
}
